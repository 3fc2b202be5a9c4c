//! Compaction-curve fits used by tablet engineers: Heckel, Kawakita, and the
//! Ryshkewitch-Duckworth compactibility law.
//!
//! A compaction curve is a list of `(P, D)` pairs: the compaction pressure `P` in MPa and the
//! relative density `D` (solid fraction, `0 < D < 1`) reached at that pressure.
//!
//! # Least squares
//!
//! [`linear_fit`] fits `y = m x + c` to points `(x_i, y_i)` by ordinary least squares:
//!
//! ```text
//! m = S_xy / S_xx,    c = ȳ - m x̄,
//! S_xx = Σ (x_i - x̄)²,  S_xy = Σ (x_i - x̄)(y_i - ȳ),  S_yy = Σ (y_i - ȳ)²,
//! R² = 1 - SS_res / S_yy = S_xy² / (S_xx S_yy)   (R² = 1 when S_yy = 0: the fit is exact).
//! ```
//!
//! # Heckel
//!
//! The Heckel equation treats densification as a first-order process in the pore fraction
//! `1 - D`:
//!
//! ```text
//! ln(1 / (1 - D)) = K P + A,     yield pressure  P_y = 1 / K.
//! ```
//!
//! [`heckel_fit`] fits `y = ln(1 / (1 - D))` against `P` over a pressure window chosen by the
//! caller; [`heckel_fit_auto`] chooses the window itself (the rule is given on that function).
//! A low `P_y` means a plastic (ductile) powder; a high one, a hard or brittle one.
//!
//! # Kawakita
//!
//! The Kawakita equation describes the engineering volume strain `C`:
//!
//! ```text
//! C = (V0 - V) / V0 = a b P / (1 + b P),
//! linearised:   P / C = P / a + 1 / (a b),
//! ```
//!
//! so the slope of `P / C` against `P` is `1 / a` and its intercept is `1 / (a b)`:
//! `a = 1 / slope`, `b = slope / intercept`. With relative densities, `V ∝ 1 / D`, so
//! `C = 1 - D0 / D`, where `D0` is the relative density at `P = 0` (the die fill). `a` is the
//! limiting strain (the initial porosity available to compaction) and `1 / b` the pressure at
//! which half of it is reached.
//!
//! # Ryshkewitch-Duckworth
//!
//! Tensile strength falls exponentially with porosity:
//!
//! ```text
//! sigma_t = sigma_0 exp(-k_b (1 - D)),   linearised:  ln sigma_t = ln sigma_0 - k_b (1 - D),
//! ```
//!
//! `sigma_0` the strength at zero porosity, `k_b` the bonding capacity. [`ryshkewitch_fit`]
//! fits `ln sigma_t` against `1 - D` by least squares; `R²` is that of the linearised fit.
//!
//! Every fit returns `None` instead of a meaningless number: too few points, non-finite data,
//! or fitted parameters outside their physical sign (`K <= 0`, `a <= 0`, `b <= 0`).

/// A straight line `y = slope x + intercept` fitted by least squares.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct LinearFit {
    /// `m` in `y = m x + c`.
    pub slope: f64,
    /// `c` in `y = m x + c`.
    pub intercept: f64,
    /// The coefficient of determination `R² = S_xy² / (S_xx S_yy)`, in `[0, 1]`.
    pub r_squared: f64,
    /// How many points were fitted.
    pub points: usize,
}

/// Fits `y = slope x + intercept` to `points` by ordinary least squares.
///
/// Returns `None` when any coordinate is not finite or when fewer than two distinct `x`
/// values are given (the slope is then undefined). When every `y` is equal the fit is exact
/// and `r_squared` is 1.
pub fn linear_fit(points: &[(f64, f64)]) -> Option<LinearFit> {
    if points
        .iter()
        .any(|&(x, y)| !(x.is_finite() && y.is_finite()))
    {
        return None;
    }
    let &(x0, _) = points.first()?;
    if !points.iter().any(|&(x, _)| x != x0) {
        return None;
    }
    let n = points.len() as f64;
    let x_mean = points.iter().map(|p| p.0).sum::<f64>() / n;
    let y_mean = points.iter().map(|p| p.1).sum::<f64>() / n;
    let (mut sxx, mut sxy, mut syy) = (0.0, 0.0, 0.0);
    for &(x, y) in points {
        let (dx, dy) = (x - x_mean, y - y_mean);
        sxx += dx * dx;
        sxy += dx * dy;
        syy += dy * dy;
    }
    if !(sxx > 0.0 && sxx.is_finite() && sxy.is_finite() && syy.is_finite()) {
        return None;
    }
    let slope = sxy / sxx;
    let intercept = y_mean - slope * x_mean;
    let r_squared = if syy > 0.0 {
        (sxy * sxy / (sxx * syy)).clamp(0.0, 1.0)
    } else {
        1.0
    };
    Some(LinearFit {
        slope,
        intercept,
        r_squared,
        points: points.len(),
    })
}

/// A Heckel fit `ln(1 / (1 - D)) = K P + A` of a compaction curve.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct HeckelFit {
    /// The yield pressure `P_y = 1 / K`, MPa.
    pub yield_pressure_mpa: f64,
    /// The Heckel slope `K`, 1/MPa.
    pub k_per_mpa: f64,
    /// The Heckel intercept `A` (dimensionless).
    pub a: f64,
    /// `R²` of the linear fit of `ln(1 / (1 - D))` against `P`.
    pub r_squared: f64,
    /// The lowest and highest pressure among the fitted points, MPa.
    pub pressure_range_mpa: (f64, f64),
    /// How many points were fitted.
    pub points: usize,
}

/// Fits the Heckel equation `ln(1 / (1 - D)) = K P + A` to `curve`, a list of
/// `(pressure MPa, relative density)` pairs, using the points with `range_mpa.0 <= P <=
/// range_mpa.1` and `0 < D < 1`.
///
/// The range bounds may be infinite (`(0.0, f64::INFINITY)` takes every point). Returns
/// `None` when the curve holds a non-finite number, the range is NaN or reversed, fewer than
/// two distinct pressures are left, or the fitted slope `K` is not positive (no yield
/// pressure).
pub fn heckel_fit(curve: &[(f64, f64)], range_mpa: (f64, f64)) -> Option<HeckelFit> {
    let (lo, hi) = range_mpa;
    if lo.is_nan() || hi.is_nan() || lo > hi || !curve_is_finite(curve) {
        return None;
    }
    let selected: Vec<(f64, f64)> = curve
        .iter()
        .copied()
        .filter(|&(p, d)| p >= lo && p <= hi && d > 0.0 && d < 1.0)
        .collect();
    heckel_of(&selected)
}

/// The pressure at relative density `density` read off a fit of `ln P = m D + c` to the
/// points of `curve` (`(pressure MPa, relative density)` pairs) with `range.0 <= D <= range.1`
/// and `P > 0`: the compaction curve is close to exponential in D above the
/// rearrangement region, and one line through several held points averages the scatter a
/// small bed gives single points (force chains forming and giving way).
///
/// Returns `None` when the curve holds a non-finite number, the range is NaN or reversed,
/// fewer than three points are left, or `density` is outside the range (no extrapolation).
pub fn pressure_at_density(curve: &[(f64, f64)], density: f64, range: (f64, f64)) -> Option<f64> {
    let (lo, hi) = range;
    if lo.is_nan() || hi.is_nan() || lo > hi || !curve_is_finite(curve) {
        return None;
    }
    if !(density >= lo && density <= hi) {
        return None;
    }
    let selected: Vec<(f64, f64)> = curve
        .iter()
        .filter(|&&(p, d)| p > 0.0 && d >= lo && d <= hi)
        .map(|&(p, d)| (d, p.ln()))
        .collect();
    if selected.len() < 3 {
        return None;
    }
    let fit = linear_fit(&selected)?;
    Some((fit.slope * density + fit.intercept).exp())
}

/// The fewest held points a Heckel window holds when the curve has that many.
pub const HECKEL_MIN_POINTS: usize = 4;

/// Fits the Heckel equation over a pressure window chosen automatically.
///
/// The rule, deterministic for a given curve:
///
/// 1. Keep the points with `P >= 0` and `0 < D < 1`; let `P_max` be their highest pressure
///    and `n` the number of them at `P >= 0.10 P_max`.
/// 2. The candidate windows are `[f_lo P_max, f_hi P_max]` with `f_lo` in
///    `{0.10, 0.15, ..., 0.50}` and `f_hi` in `{0.60, 0.65, ..., 1.00}`, keeping only those
///    that cover at least 40% of the pressure span `[0, P_max]` (`f_hi - f_lo >= 0.40`) and
///    hold at least `max(4, ceil(n / 2))` points with distinct pressures (all `n` when fewer;
///    none below 3): a window holds most of the curve, never a chosen few.
/// 3. Each candidate is fitted with [`heckel_fit`]; the one with the highest `R²` wins. The
///    candidates are visited from the widest to the narrowest (equal widths: lowest `f_lo`
///    first), and a later one replaces the best so far only when its `R²` is higher by more
///    than `1e-12`, so on exactly linear data the widest linear window is kept.
///
/// The low end excludes the particle-rearrangement region of low pressures, which is not
/// linear in Heckel coordinates; the high end may drop the last points when the curve bends
/// near full density. The press's `heckel.png` marks the points outside the window. Returns
/// `None` when no candidate window can be fitted (for instance fewer than 3 usable points, or
/// non-finite data).
pub fn heckel_fit_auto(curve: &[(f64, f64)]) -> Option<HeckelFit> {
    if !curve_is_finite(curve) {
        return None;
    }
    let usable: Vec<(f64, f64)> = curve
        .iter()
        .copied()
        .filter(|&(p, d)| p >= 0.0 && d > 0.0 && d < 1.0)
        .collect();
    let p_max = usable.iter().map(|p| p.0).fold(f64::NEG_INFINITY, f64::max);
    if p_max <= 0.0 {
        return None;
    }
    let above: Vec<(f64, f64)> = usable
        .iter()
        .copied()
        .filter(|&(p, _)| p >= 0.1 * p_max)
        .collect();
    let n = distinct_pressures(&above);
    let min_points = HECKEL_MIN_POINTS.max(n.div_ceil(2)).min(n).max(3);
    // Window bounds in percent of P_max, widest first, then lowest start first.
    let mut windows: Vec<(u32, u32)> = (10..=50)
        .step_by(5)
        .flat_map(|lo| (60..=100).step_by(5).map(move |hi| (lo, hi)))
        .filter(|&(lo, hi)| hi - lo >= 40)
        .collect();
    windows.sort_by_key(|&(lo, hi)| (std::cmp::Reverse(hi - lo), lo));

    let mut best: Option<HeckelFit> = None;
    for (lo_pct, hi_pct) in windows {
        let lo = p_max * f64::from(lo_pct) / 100.0;
        let hi = p_max * f64::from(hi_pct) / 100.0;
        let selected: Vec<(f64, f64)> = usable
            .iter()
            .copied()
            .filter(|&(p, _)| p >= lo && p <= hi)
            .collect();
        if distinct_pressures(&selected) < min_points {
            continue;
        }
        let Some(fit) = heckel_of(&selected) else {
            continue;
        };
        if best.is_none_or(|b| fit.r_squared > b.r_squared + 1e-12) {
            best = Some(fit);
        }
    }
    best
}

/// A Kawakita fit `C = a b P / (1 + b P)` of a compaction curve.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct KawakitaFit {
    /// The limiting volume strain `a` (dimensionless): `a = 1 / slope` of `P / C` against `P`.
    pub a: f64,
    /// The Kawakita `b`, 1/MPa: `b = slope / intercept`; `1 / b` is the pressure at which
    /// `C = a / 2`.
    pub b_per_mpa: f64,
    /// `R²` of the linear fit of `P / C` against `P`.
    pub r_squared: f64,
    /// How many points were fitted.
    pub points: usize,
}

/// Fits the Kawakita equation `P / C = P / a + 1 / (a b)` to `curve`, a list of
/// `(pressure MPa, relative density)` pairs, with the volume strain `C = 1 - d0 / D` and `d0`
/// the relative density at zero pressure (the die fill).
///
/// Uses the points with `range_mpa.0 <= P <= range_mpa.1`, `P > 0` and `C > 0`. Returns `None`
/// when the curve or `d0` holds a non-finite number, `d0 <= 0`, the range is NaN or reversed,
/// fewer than two distinct pressures are left, or the fitted `a` or `b` is not positive.
pub fn kawakita_fit(curve: &[(f64, f64)], d0: f64, range_mpa: (f64, f64)) -> Option<KawakitaFit> {
    let (lo, hi) = range_mpa;
    if lo.is_nan() || hi.is_nan() || lo > hi || !curve_is_finite(curve) {
        return None;
    }
    if !(d0.is_finite() && d0 > 0.0) {
        return None;
    }
    let transformed: Vec<(f64, f64)> = curve
        .iter()
        .filter(|&&(p, d)| p >= lo && p <= hi && p > 0.0 && d > 0.0)
        .filter_map(|&(p, d)| {
            let c = 1.0 - d0 / d;
            (c > 0.0).then_some((p, p / c))
        })
        .collect();
    let line = linear_fit(&transformed)?;
    if !(line.slope > 0.0 && line.intercept > 0.0) {
        return None;
    }
    let a = 1.0 / line.slope;
    let b = line.slope / line.intercept;
    (a.is_finite() && b.is_finite()).then_some(KawakitaFit {
        a,
        b_per_mpa: b,
        r_squared: line.r_squared,
        points: line.points,
    })
}

/// True when every pressure and density of the curve is finite.
fn curve_is_finite(curve: &[(f64, f64)]) -> bool {
    curve.iter().all(|&(p, d)| p.is_finite() && d.is_finite())
}

/// How many distinct pressures the points hold.
fn distinct_pressures(points: &[(f64, f64)]) -> usize {
    let mut p: Vec<f64> = points.iter().map(|q| q.0).collect();
    p.sort_by(f64::total_cmp);
    p.dedup();
    p.len()
}

/// The Heckel fit of points already selected (finite, `0 < D < 1`).
fn heckel_of(selected: &[(f64, f64)]) -> Option<HeckelFit> {
    // ln(1 / (1 - D)) = -ln(1 - D), computed as -ln_1p(-D) to keep precision at small D.
    let transformed: Vec<(f64, f64)> = selected.iter().map(|&(p, d)| (p, -(-d).ln_1p())).collect();
    let line = linear_fit(&transformed)?;
    if line.slope <= 0.0 {
        return None;
    }
    let p_lo = selected.iter().map(|q| q.0).fold(f64::INFINITY, f64::min);
    let p_hi = selected
        .iter()
        .map(|q| q.0)
        .fold(f64::NEG_INFINITY, f64::max);
    Some(HeckelFit {
        yield_pressure_mpa: 1.0 / line.slope,
        k_per_mpa: line.slope,
        a: line.intercept,
        r_squared: line.r_squared,
        pressure_range_mpa: (p_lo, p_hi),
        points: line.points,
    })
}

/// A Ryshkewitch-Duckworth fit `sigma_t = sigma_0 exp(-k_b (1 - D))` of tensile strength
/// against relative density.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct RyshkewitchFit {
    /// The tensile strength at zero porosity `sigma_0`, MPa.
    pub sigma_0_mpa: f64,
    /// The bonding capacity `k_b` (dimensionless).
    pub k_b: f64,
    /// `R²` of the linear fit of `ln sigma_t` against `1 - D`.
    pub r_squared: f64,
    /// How many points were fitted.
    pub points: usize,
}

impl RyshkewitchFit {
    /// The fitted tensile strength at relative density `d`, MPa.
    pub fn strength_at(&self, d: f64) -> f64 {
        self.sigma_0_mpa * (-self.k_b * (1.0 - d)).exp()
    }
}

/// Fits `sigma_t = sigma_0 exp(-k_b (1 - D))` to `(relative density, tensile strength MPa)`
/// pairs with `0 < D < 1` and `sigma_t > 0`. Returns `None` when a number is not finite,
/// fewer than two distinct densities are left, or the strength does not fall with porosity
/// (`k_b <= 0`).
pub fn ryshkewitch_fit(points: &[(f64, f64)]) -> Option<RyshkewitchFit> {
    if !curve_is_finite(points) {
        return None;
    }
    let linear: Vec<(f64, f64)> = points
        .iter()
        .filter(|&&(d, s)| d > 0.0 && d < 1.0 && s > 0.0)
        .map(|&(d, s)| (1.0 - d, s.ln()))
        .collect();
    let fit = linear_fit(&linear)?;
    let k_b = -fit.slope;
    (k_b > 0.0).then_some(RyshkewitchFit {
        sigma_0_mpa: fit.intercept.exp(),
        k_b,
        r_squared: fit.r_squared,
        points: fit.points,
    })
}
