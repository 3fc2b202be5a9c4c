//! Compaction-curve fits recover known parameters from synthetic curves: Heckel (fixed and
//! automatic window), Kawakita and plain least squares; degenerate inputs give `None`.
#![cfg(feature = "report")]

use rapier_powder::report::fits::{
    HECKEL_MIN_POINTS, heckel_fit, heckel_fit_auto, kawakita_fit, linear_fit, pressure_at_density,
};

/// Relative difference `|a - b| / |b|`.
fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs()
}

/// The Heckel curve `D = 1 - exp(-(P / P_y + A))` sampled every `step` MPa over `[lo, hi]`,
/// plus `extra(P)` added to `ln(1 / (1 - D))`.
fn heckel_curve(
    p_y: f64,
    a: f64,
    (lo, hi, step): (f64, f64, f64),
    extra: impl Fn(f64) -> f64,
) -> Vec<(f64, f64)> {
    let n = ((hi - lo) / step).round() as usize;
    (0..=n)
        .map(|i| {
            let p = lo + step * i as f64;
            (p, 1.0 - (-(p / p_y + a + extra(p))).exp())
        })
        .collect()
}

/// A deterministic pseudo-random number in `[-1, 1)` (xorshift64*).
fn noise(state: &mut u64) -> f64 {
    *state ^= *state >> 12;
    *state ^= *state << 25;
    *state ^= *state >> 27;
    let r = state.wrapping_mul(0x2545_F491_4F6C_DD1D);
    (r >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
}

#[test]
fn heckel_recovers_yield_pressure_exactly() {
    let curve = heckel_curve(100.0, 0.6, (10.0, 250.0, 5.0), |_| 0.0);
    let fit = heckel_fit(&curve, (10.0, 250.0)).expect("fit");
    assert!(rel(fit.yield_pressure_mpa, 100.0) < 1e-9, "{fit:?}");
    assert!(rel(fit.k_per_mpa, 0.01) < 1e-9, "{fit:?}");
    assert!(rel(fit.a, 0.6) < 1e-9, "{fit:?}");
    assert!((fit.r_squared - 1.0).abs() < 1e-12, "{fit:?}");
    assert_eq!(fit.points, curve.len());
    assert_eq!(fit.pressure_range_mpa, (10.0, 250.0));

    // A sub-range takes only its points.
    let part = heckel_fit(&curve, (50.0, 100.0)).expect("fit");
    assert_eq!(part.points, 11);
    assert_eq!(part.pressure_range_mpa, (50.0, 100.0));
    assert!(rel(part.yield_pressure_mpa, 100.0) < 1e-9, "{part:?}");
}

#[test]
fn heckel_skips_points_outside_zero_one() {
    let mut curve = heckel_curve(100.0, 0.6, (10.0, 250.0, 10.0), |_| 0.0);
    curve.push((260.0, 1.0));
    curve.push((270.0, 1.2));
    curve.push((0.0, 0.0));
    let fit = heckel_fit(&curve, (0.0, f64::INFINITY)).expect("fit");
    assert_eq!(fit.points, 25);
    assert!(rel(fit.yield_pressure_mpa, 100.0) < 1e-9, "{fit:?}");
}

#[test]
fn heckel_auto_skips_the_nonlinear_low_pressure_part() {
    // Rearrangement below 30 MPa: extra densification that fades smoothly at 30 MPa.
    let bend = |p: f64| {
        if p < 30.0 {
            0.3 * (1.0 - p / 30.0).powi(2)
        } else {
            0.0
        }
    };
    let curve = heckel_curve(100.0, 0.6, (0.0, 250.0, 5.0), bend);

    // Fitting everything is biased by the bend...
    let all = heckel_fit(&curve, (0.0, 250.0)).expect("fit");
    assert!(rel(all.yield_pressure_mpa, 100.0) > 0.02, "{all:?}");

    // ...the automatic window is not.
    let auto = heckel_fit_auto(&curve).expect("fit");
    assert!(rel(auto.yield_pressure_mpa, 100.0) < 0.02, "{auto:?}");
    assert!(auto.pressure_range_mpa.0 >= 25.0, "{auto:?}");
    let (lo, hi) = auto.pressure_range_mpa;
    assert!(hi - lo >= 0.4 * 250.0 - 5.0, "{auto:?}");
    assert!(auto.r_squared > 0.999_999, "{auto:?}");

    // Deterministic.
    assert_eq!(heckel_fit_auto(&curve), Some(auto));
}

#[test]
fn heckel_auto_on_a_linear_curve_keeps_the_widest_window() {
    let curve = heckel_curve(80.0, 0.4, (0.0, 200.0, 2.0), |_| 0.0);
    let auto = heckel_fit_auto(&curve).expect("fit");
    assert!(rel(auto.yield_pressure_mpa, 80.0) < 1e-9, "{auto:?}");
    assert_eq!(auto.pressure_range_mpa, (20.0, 200.0));
}

/// The window holds at least four points and half of those above a tenth of the top
/// pressure, on a record of ten held points whose top two read denser than a Heckel line
/// (a three-point window below them fits with R2 1.000).
#[test]
fn heckel_auto_fits_most_of_the_curve() {
    let pressures: [f64; 10] = [
        2.7, 10.5, 21.6, 38.8, 58.4, 84.7, 115.1, 163.1, 199.0, 203.7,
    ];
    let curve: Vec<(f64, f64)> = pressures
        .iter()
        .map(|&p| {
            let top: f64 = if p > 180.0 {
                0.08 * (p - 180.0) / 20.0
            } else {
                0.0
            };
            (p, 1.0 - (-(p / 120.0 + 0.9 + top)).exp())
        })
        .collect();
    let fit = heckel_fit_auto(&curve).expect("fit");
    // Seven points at 20.4 MPa or more: four at least.
    assert!(fit.points >= HECKEL_MIN_POINTS, "{fit:?}");
    // The widest window on the Heckel line: the six points up to 163 MPa, the bent top out.
    assert_eq!(fit.pressure_range_mpa, (21.6, 163.1), "{fit:?}");
    assert!((fit.yield_pressure_mpa - 120.0).abs() < 1e-9, "{fit:?}");
}

#[test]
fn kawakita_recovers_a_and_b() {
    let (a, b, d0) = (0.6, 0.05, 0.35);
    let curve: Vec<(f64, f64)> = (0..=50)
        .map(|i| {
            let p = 5.0 * i as f64;
            let c = a * b * p / (1.0 + b * p);
            (p, d0 / (1.0 - c))
        })
        .collect();
    let fit = kawakita_fit(&curve, d0, (0.0, 250.0)).expect("fit");
    assert!(rel(fit.a, a) < 1e-9, "{fit:?}");
    assert!(rel(fit.b_per_mpa, b) < 1e-9, "{fit:?}");
    assert!((fit.r_squared - 1.0).abs() < 1e-12, "{fit:?}");
    // P = 0 (C = 0) is left out.
    assert_eq!(fit.points, 50);
}

#[test]
fn linear_fit_on_noisy_data() {
    let mut state = 0x9E37_79B9_7F4A_7C15;
    let points: Vec<(f64, f64)> = (0..100)
        .map(|i| {
            let x = i as f64 * 0.1;
            (x, 2.0 * x + 1.0 + 0.5 * noise(&mut state))
        })
        .collect();
    let fit = linear_fit(&points).expect("fit");
    assert!(fit.r_squared < 1.0 && fit.r_squared > 0.9, "{fit:?}");
    assert!((fit.slope - 2.0).abs() < 0.1, "{fit:?}");
    assert!((fit.intercept - 1.0).abs() < 0.3, "{fit:?}");
    assert_eq!(fit.points, 100);

    let exact = linear_fit(&[(0.0, 1.0), (1.0, 3.0), (2.0, 5.0)]).expect("fit");
    assert_eq!(
        (exact.slope, exact.intercept, exact.r_squared),
        (2.0, 1.0, 1.0)
    );
    let flat = linear_fit(&[(0.0, 4.0), (1.0, 4.0)]).expect("fit");
    assert_eq!(
        (flat.slope, flat.intercept, flat.r_squared),
        (0.0, 4.0, 1.0)
    );
}

#[test]
fn degenerate_inputs_give_none() {
    let nan = f64::NAN;
    let inf = f64::INFINITY;

    assert_eq!(linear_fit(&[]), None);
    assert_eq!(linear_fit(&[(1.0, 2.0)]), None);
    assert_eq!(linear_fit(&[(1.0, 2.0), (1.0, 3.0), (1.0, 4.0)]), None);
    assert_eq!(linear_fit(&[(0.0, 1.0), (nan, 2.0), (2.0, 3.0)]), None);
    assert_eq!(linear_fit(&[(0.0, 1.0), (1.0, inf), (2.0, 3.0)]), None);

    let good = heckel_curve(100.0, 0.6, (10.0, 250.0, 10.0), |_| 0.0);
    assert_eq!(heckel_fit(&[], (0.0, 300.0)), None);
    assert_eq!(heckel_fit(&good[..1], (0.0, 300.0)), None);
    assert_eq!(heckel_fit(&good, (nan, 300.0)), None);
    assert_eq!(heckel_fit(&good, (300.0, 0.0)), None);
    assert_eq!(heckel_fit(&good, (1000.0, 2000.0)), None);
    let mut with_nan = good.clone();
    with_nan[3].1 = nan;
    assert_eq!(heckel_fit(&with_nan, (0.0, 300.0)), None);
    assert_eq!(heckel_fit_auto(&with_nan), None);
    assert_eq!(heckel_fit_auto(&[]), None);
    assert_eq!(heckel_fit_auto(&good[..1]), None);
    // Densities falling with pressure: no yield pressure.
    let falling: Vec<(f64, f64)> = good.iter().map(|&(p, d)| (p, 1.5 - d)).collect();
    assert_eq!(heckel_fit(&falling, (0.0, 300.0)), None);

    let d0 = 0.35;
    let kawakita: Vec<(f64, f64)> = (1..=20)
        .map(|i| {
            let p = 10.0 * i as f64;
            (p, d0 / (1.0 - 0.03 * p / (1.0 + 0.05 * p)))
        })
        .collect();
    assert!(kawakita_fit(&kawakita, d0, (0.0, 300.0)).is_some());
    assert_eq!(kawakita_fit(&[], d0, (0.0, 300.0)), None);
    assert_eq!(kawakita_fit(&kawakita[..1], d0, (0.0, 300.0)), None);
    assert_eq!(kawakita_fit(&kawakita, nan, (0.0, 300.0)), None);
    assert_eq!(kawakita_fit(&kawakita, 0.0, (0.0, 300.0)), None);
    // The fill density above every density: no point has C > 0.
    assert_eq!(kawakita_fit(&kawakita, 0.99, (0.0, 300.0)), None);
    let mut k_nan = kawakita.clone();
    k_nan[0].0 = nan;
    assert_eq!(kawakita_fit(&k_nan, d0, (0.0, 300.0)), None);
}

#[test]
fn pressure_at_density_reads_an_exponential_curve_exactly_and_averages_scatter() {
    // P = 5 exp(4 D): ln P is linear in D, so the fit is exact at any D in the range.
    let exact: Vec<(f64, f64)> = (0..20)
        .map(|i| {
            let d = 0.6 + 0.02 * i as f64;
            (5.0 * (4.0 * d).exp(), d)
        })
        .collect();
    for d in [0.7, 0.8, 0.9] {
        let p = pressure_at_density(&exact, d, (0.65, 0.95)).unwrap();
        assert!(rel(p, 5.0 * (4.0 * d).exp()) < 1e-12, "D {d}: {p}");
    }
    // Multiplicative scatter of +-10% around the same curve: one point is off by up to 10%,
    // the line through 16 of them by much less.
    let mut state = 7u64;
    let noisy: Vec<(f64, f64)> = exact
        .iter()
        .map(|&(p, d)| (p * (1.0 + 0.1 * noise(&mut state)), d))
        .collect();
    let p = pressure_at_density(&noisy, 0.8, (0.65, 0.95)).unwrap();
    assert!(rel(p, 5.0 * 3.2f64.exp()) < 0.04, "{p}");
    // No extrapolation, too few points, bad data: None.
    assert_eq!(pressure_at_density(&exact, 0.99, (0.65, 0.95)), None);
    assert_eq!(pressure_at_density(&exact[..2], 0.61, (0.6, 0.62)), None);
    assert_eq!(
        pressure_at_density(&[(f64::NAN, 0.8)], 0.8, (0.7, 0.9)),
        None
    );
    assert_eq!(pressure_at_density(&exact, 0.8, (0.9, 0.7)), None);
    // Points at zero or negative pressure (a hold that lost its load) are left out.
    let mut with_zero = exact.clone();
    with_zero.push((0.0, 0.8));
    assert_eq!(
        pressure_at_density(&with_zero, 0.8, (0.65, 0.95)),
        pressure_at_density(&exact, 0.8, (0.65, 0.95))
    );
}
