//! The search: where in the plausible range of each fitted parameter the measured curve lies,
//! found through the law instead of the press.
//!
//! A pressed fill's held points carry the bed's state at rest: punch pressure `P`, relative
//! density `D` and the granules' mean `alpha`. Another material reaches the same bed (the same
//! granule shrink, so the same packing) where its granules reach the same shrink, at the
//! pressure its law needs for that, in the ratio of the two laws' pressures
//! ([`mapped_curve`]):
//!
//! | held point of the pressed material | the same point mapped onto a candidate |
//! |---|---|
//! | mean `alpha`, shrink `s = (alpha_min / alpha)^beta` | `alpha' = alpha_min' s^(-1 / beta')`, the same shrink |
//! | relative density `D` | `D alpha_min' / alpha_min` (the same bed volume, the candidate's solid) |
//! | punch pressure `P` | `P p'(alpha') / p(alpha)` |
//!
//! where `p(alpha)` is the dimensionless pressure a granule needs to reach `alpha` under the
//! continuous law `d alpha / dp = c(alpha)` on monotonic loading ([`law_pressure`]) and `beta`
//! the radius mapping's exponent ([`crate::coupling::RadiusMapping::beta`]). The map is exact
//! for the pressed material itself and holds for another as far as the bed's structure at a
//! given shrink, and the ratio of a granule's pressure to the punch's there, do not depend on
//! the material; the nearer the two materials, the better it holds. [`search`] reads the
//! map's residual ([`mapped_residual`]) over grids of every fitted parameter's range
//! ([`SearchRange`]) and returns the best. `calibrate` presses that point and maps from it
//! (and from the presses near it) again, so the map it searches with is read ever nearer the
//! answer; docs/calibration.md has the rounds and what they recover.

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::{Parameter, Residual, residual_of_fills};
use crate::config::{Hardening, Material, Settings};
use crate::coupling::RadiusMapping;
use crate::curve::{CompactionCurve, HeldPoint};
use crate::error::PowderError;
use crate::law::LawParams;

/// Intervals of the quadrature of [`law_pressure`] over `omega` in [0, 1]: the trapezoid rule's
/// relative error on `exp(h omega)` is about `(h / N)^2 / 12`, 3e-6 at `h` 12.
pub const LAW_QUADRATURE_INTERVALS: usize = 2048;

/// The dimensionless pressure a granule of `params` needs to reach each of `alphas` from
/// `alpha_min` on monotonic loading, under the continuous law:
/// `p(alpha) = (1 - alpha_min) integral_0^omega d omega' / c(omega')`, by the trapezoid rule
/// over [`LAW_QUADRATURE_INTERVALS`] intervals, linear between the nodes. Infinite where the
/// compressibility reaches 0 before `omega` (a hardened granule that no pressure densifies
/// further) and for `alpha >= 1` when `c(1)` is 0; 0 at or below `alpha_min`.
pub fn law_pressure(params: &LawParams, alphas: &[f64]) -> Vec<f64> {
    let table = LawPressureTable::new(params);
    alphas.iter().map(|&a| table.at(params.omega(a))).collect()
}

/// `p(omega)` at the quadrature's nodes.
struct LawPressureTable {
    p: Vec<f64>,
}

impl LawPressureTable {
    fn new(params: &LawParams) -> LawPressureTable {
        let n = LAW_QUADRATURE_INTERVALS;
        let span = 1.0 - params.alpha_min();
        let dw = 1.0 / n as f64;
        let inv = |k: usize| {
            let c = params.compressibility(k as f64 * dw);
            if c > 0.0 { 1.0 / c } else { f64::INFINITY }
        };
        let mut p = Vec::with_capacity(n + 1);
        p.push(0.0);
        let mut previous = inv(0);
        let mut sum = 0.0;
        for k in 1..=n {
            let next = inv(k);
            sum += 0.5 * (previous + next) * dw * span;
            p.push(sum);
            previous = next;
        }
        LawPressureTable { p }
    }

    fn at(&self, omega: f64) -> f64 {
        let n = LAW_QUADRATURE_INTERVALS;
        let x = omega.clamp(0.0, 1.0) * n as f64;
        let k = (x.floor() as usize).min(n - 1);
        let t = x - k as f64;
        let (a, b) = (self.p[k], self.p[k + 1]);
        if t == 0.0 {
            a
        } else if !b.is_finite() {
            f64::INFINITY
        } else {
            a + t * (b - a)
        }
    }
}

/// What the map between two materials needs of the scene: the law's settings and the radius
/// mapping.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MapScene<'a> {
    /// The law's settings (the hardening model).
    pub settings: &'a Settings,
    /// The radius mapping.
    pub radius_mapping: &'a RadiusMapping,
}

/// A pressed point a search maps from: its material and its fills' held curves (with their
/// mean `alpha`, [`CompactionCurve::from_rows`]).
#[derive(Debug, Clone, Copy)]
pub struct Reference<'a> {
    /// The material pressed.
    pub material: &'a Material,
    /// Its fills' held curves.
    pub fills: &'a [CompactionCurve],
}

/// A reference's held points with what every map from them needs: `(point, alpha, p(alpha))`.
struct Prepared {
    alpha_min: f64,
    beta: f64,
    fills: Vec<Vec<(HeldPoint, f64, f64)>>,
}

impl Prepared {
    fn new(reference: &Reference, scene: MapScene) -> Result<Prepared, PowderError> {
        let params = LawParams::new(reference.material, scene.settings)?;
        let a0 = params.alpha_min();
        let table = LawPressureTable::new(&params);
        let fills = reference
            .fills
            .iter()
            .map(|curve| {
                curve
                    .points()
                    .iter()
                    .filter_map(|h| {
                        let a = h.mean_alpha.filter(|&a| a > a0 && a < 1.0)?;
                        let p = table.at(params.omega(a));
                        (p > 0.0 && p.is_finite()).then_some((*h, a, p))
                    })
                    .collect()
            })
            .collect();
        Ok(Prepared {
            alpha_min: a0,
            beta: scene.radius_mapping.beta(a0),
            fills,
        })
    }

    /// Every reference prepared, in order.
    fn all(references: &[Reference], scene: MapScene) -> Result<Vec<Prepared>, PowderError> {
        references.iter().map(|r| Prepared::new(r, scene)).collect()
    }
}

/// The candidate's side of a map: its law's pressures and its radius mapping.
struct Target {
    params: LawParams,
    table: LawPressureTable,
    beta: f64,
}

impl Target {
    fn new(candidate: &Material, scene: MapScene) -> Result<Target, PowderError> {
        let params = LawParams::new(candidate, scene.settings)?;
        Ok(Target {
            table: LawPressureTable::new(&params),
            beta: scene.radius_mapping.beta(params.alpha_min()),
            params,
        })
    }

    /// One prepared fill mapped onto this candidate (module docs: the rule; [`mapped_curve`]:
    /// what is dropped).
    fn map(&self, from: &Prepared, fill: &[(HeldPoint, f64, f64)]) -> CompactionCurve {
        let (a0, a1) = (from.alpha_min, self.params.alpha_min());
        let mut points: Vec<HeldPoint> = fill
            .iter()
            .filter_map(|&(h, a, p_from)| {
                // The same shrink: (a0 / a)^b0 = (a1 / a')^b1.
                let a_to = if self.beta > 0.0 {
                    a1 * (a / a0).powf(from.beta / self.beta)
                } else {
                    a1 + (a - a0) * (1.0 - a1) / (1.0 - a0)
                };
                if a_to >= 1.0 {
                    return None;
                }
                let p_to = self.table.at(self.params.omega(a_to));
                let pressure_mpa = h.pressure_mpa * (p_to / p_from);
                (p_to > 0.0 && pressure_mpa.is_finite()).then_some(HeldPoint {
                    pressure_mpa,
                    relative_density: h.relative_density * (a1 / a0),
                    mean_alpha: Some(a_to),
                })
            })
            .collect();
        points.sort_by(|x, y| x.pressure_mpa.total_cmp(&y.pressure_mpa));
        let mut top = f64::NEG_INFINITY;
        for h in &mut points {
            top = top.max(h.relative_density);
            h.relative_density = top;
        }
        CompactionCurve::from_held(points)
    }

    /// Every fill of every reference mapped onto this candidate, in order.
    fn map_all(&self, references: &[Prepared]) -> Vec<CompactionCurve> {
        references
            .iter()
            .flat_map(|r| r.fills.iter().map(move |f| self.map(r, f)))
            .collect()
    }
}

/// One fill's held curve of `reference` mapped onto `candidate` (module docs: the rule).
/// Points without a mean `alpha`, at or below `alpha_min`, or that the candidate cannot reach
/// (a law pressure of 0 or infinity, `alpha' >= 1`) are dropped; the rest are sorted by
/// pressure, their densities made non-decreasing (each the largest up to it). Errors on a
/// material the settings reject.
pub fn mapped_curve(
    curve: &CompactionCurve,
    reference: &Material,
    candidate: &Material,
    scene: MapScene,
) -> Result<CompactionCurve, PowderError> {
    let from = Prepared::new(
        &Reference {
            material: reference,
            fills: std::slice::from_ref(curve),
        },
        scene,
    )?;
    Ok(Target::new(candidate, scene)?.map(&from, &from.fills[0]))
}

/// The residual against `measured` of every fill of `references` mapped onto `candidate`
/// ([`mapped_curve`]), their mean read as the fills' mean is ([`residual_of_fills`]): pooled
/// over several pressed points near the candidate, the map's curve carries the scatter of
/// all their fills together.
pub fn mapped_residual(
    measured: &CompactionCurve,
    references: &[Reference],
    candidate: &Material,
    scene: MapScene,
) -> Result<Residual, PowderError> {
    let prepared = Prepared::all(references, scene)?;
    let mapped = Target::new(candidate, scene)?.map_all(&prepared);
    Ok(residual_of_fills(measured, &mapped))
}

/// The step of [`mapped_jacobian`]'s central differences, in the coordinates: 0.02 (2% in
/// `c0`, `h`), wide enough that the map's curve (linear between held points) moves smoothly.
pub const JACOBIAN_STEP: f64 = 0.02;

/// The Jacobian of the map's densities at the measured pressures in the parameters'
/// coordinates at `coordinates`, by central differences of [`JACOBIAN_STEP`]: one row per
/// measured point, one column per parameter. The map is smooth where the press is chaotic, so
/// its slopes stand in for the press's. A candidate the settings reject is an error.
pub fn mapped_jacobian(
    measured: &CompactionCurve,
    references: &[Reference],
    base: &Material,
    scene: MapScene,
    parameters: &[Parameter],
    coordinates: &[f64],
) -> Result<Vec<Vec<f64>>, PowderError> {
    let prepared = Prepared::all(references, scene)?;
    let at = |u: &[f64]| -> Result<Vec<f64>, PowderError> {
        let mut material = *base;
        for (p, &x) in parameters.iter().zip(u) {
            p.set(&mut material, p.value(x));
        }
        let mapped = Target::new(&material, scene)?.map_all(&prepared);
        Ok(residual_of_fills(measured, &mapped).simulated)
    };
    let mut columns = Vec::with_capacity(parameters.len());
    for j in 0..parameters.len() {
        let mut up = coordinates.to_vec();
        let mut down = coordinates.to_vec();
        up[j] += JACOBIAN_STEP;
        down[j] -= JACOBIAN_STEP;
        let (a, b) = (at(&up)?, at(&down)?);
        columns.push(
            a.iter()
                .zip(&b)
                .map(|(a, b)| (a - b) / (2.0 * JACOBIAN_STEP))
                .collect::<Vec<f64>>(),
        );
    }
    Ok((0..measured.len())
        .map(|i| columns.iter().map(|c| c[i]).collect())
        .collect())
}

/// The range a search covers for one parameter, in the parameter's own units; the grid is even
/// in its coordinate ([`Parameter::coordinate`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SearchRange {
    /// The parameter.
    pub parameter: Parameter,
    /// The lowest value searched.
    pub low: f64,
    /// The highest value searched.
    pub high: f64,
}

impl SearchRange {
    /// The plausible range of `parameter` under the hardening model `hardening` (for a
    /// material of Young's modulus near 8 GPa, whose granules read a dimensionless pressure of
    /// about 0.03 at 200 MPa):
    ///
    /// | parameter | model | range | why |
    /// |---|---|---|---|
    /// | `compressibility` | `exponential` | 1-100,000 | MCC is 689; 10 to 10,000 spans the powders of the field, a decade beyond either end a curve no powder makes |
    /// | `compressibility` | `no`, `base` | 0.1-10,000 | `alpha` gains `c0 p`: 0.4 over 0.03 is 13 |
    /// | `compressibility` | `exponent` | 1.5-100,000 | `c0^(1 - h omega)` needs `c0 > 1` |
    /// | `hardening` | `exponential` | 0.05-12 | `c` falls by `e^-h` from loose to dense; below 0.05 it is `no` |
    /// | `hardening` | `base` | 0.01-1 | `c` falls from `c0` to `c0 (1 - h)`; the material allows at most 1 |
    /// | `hardening` | `exponent` | 0.01-1 | `c` falls from `c0` to `c0^(1 - h)`; the material allows at most 1 |
    /// | `alpha_min` | any | 0.3-0.8 | a granule's porosity before compaction |
    pub fn plausible(parameter: Parameter, hardening: Hardening) -> SearchRange {
        let (low, high) = match (parameter, hardening) {
            (Parameter::Compressibility, Hardening::Exponential) => (1.0, 1e5),
            (Parameter::Compressibility, Hardening::Exponent) => (1.5, 1e5),
            (Parameter::Compressibility, _) => (0.1, 1e4),
            (Parameter::Hardening, Hardening::Exponential) => (0.05, 12.0),
            (Parameter::Hardening, _) => (0.01, 1.0),
            (Parameter::AlphaMin, _) => (0.3, 0.8),
        };
        SearchRange {
            parameter,
            low,
            high,
        }
    }

    /// Checks `0 < low < high` (and `high < 1` for `alpha_min`); the error names the parameter.
    pub fn validate(&self) -> Result<(), PowderError> {
        let top = if self.parameter == Parameter::AlphaMin {
            1.0
        } else {
            f64::INFINITY
        };
        if !(self.low > 0.0 && self.low < self.high && self.high < top) {
            return Err(PowderError::OutOfRange {
                field: format!("search range of {}: low", self.parameter.name()).into(),
                value: self.low,
                allowed: format!("0 < low < high = {} < {top}", self.high).into(),
            });
        }
        Ok(())
    }
}

/// The grids' spacings in the coordinates: 0.1 (10% in `c0`, `h`) over the ranges, then each
/// finer one within [`SEARCH_ZOOM`] steps of the one before's best (the last to 0.1%).
pub const SEARCH_STEPS: [f64; 3] = [0.1, 0.01, 0.001];

/// A finer grid spans this many of the coarser grid's steps either side of its best: 2, so
/// that a best along a narrow valley, where the coarser grid's nodes straddle it, is followed.
pub const SEARCH_ZOOM: f64 = 2.0;

/// One point a search read.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SearchCandidate {
    /// Its coordinates ([`Parameter::coordinate`]).
    pub coordinates: Vec<f64>,
    /// The mapped fills' residual rms (relative density); infinite where the map leaves no
    /// point.
    pub rms: f64,
}

/// A search's result.
#[derive(Debug, Clone, PartialEq)]
pub struct SearchResult {
    /// The best candidate's parameter values.
    pub values: Vec<(Parameter, f64)>,
    /// The best candidate's coordinates.
    pub coordinates: Vec<f64>,
    /// Its residual rms through the map.
    pub rms: f64,
    /// Every candidate read, the coarsest grid's first.
    pub candidates: Vec<SearchCandidate>,
}

/// Searches `ranges` for the parameters whose map of `references`' fills
/// ([`mapped_residual`]) follows `measured` best: a grid of each of [`SEARCH_STEPS`] in every
/// coordinate, the first over the ranges and each next within [`SEARCH_ZOOM`] steps of the
/// best so far,
/// each grid's candidates on rayon's threads. A candidate's material is `base` with the
/// parameters set; one the settings reject, or whose map leaves a fill without a point, reads
/// an infinite residual. Errors on a bad range, no reference, or a reference the settings
/// reject.
pub fn search(
    measured: &CompactionCurve,
    references: &[Reference],
    base: &Material,
    scene: MapScene,
    ranges: &[SearchRange],
) -> Result<SearchResult, PowderError> {
    for r in ranges {
        r.validate()?;
    }
    if references.is_empty() {
        return Err(PowderError::OutOfRange {
            field: "search: number of pressed references".into(),
            value: 0.0,
            allowed: "[1, inf)".into(),
        });
    }
    let prepared = Prepared::all(references, scene)?;
    let bounds: Vec<(f64, f64)> = ranges
        .iter()
        .map(|r| {
            (
                r.parameter.coordinate(r.low),
                r.parameter.coordinate(r.high),
            )
        })
        .collect();
    let read = |u: Vec<f64>| {
        let mut material = *base;
        for (r, &x) in ranges.iter().zip(&u) {
            r.parameter.set(&mut material, r.parameter.value(x));
        }
        let rms = match Target::new(&material, scene) {
            Ok(target) => {
                let mapped = target.map_all(&prepared);
                if mapped.iter().any(|c| c.is_empty()) {
                    f64::INFINITY
                } else {
                    residual_of_fills(measured, &mapped).rms
                }
            }
            Err(_) => f64::INFINITY,
        };
        SearchCandidate {
            coordinates: u,
            rms,
        }
    };
    let best = |c: &[SearchCandidate]| {
        c.iter()
            .min_by(|a, b| a.rms.total_cmp(&b.rms))
            .cloned()
            .expect("a grid holds at least one point")
    };
    let mut candidates: Vec<SearchCandidate> = Vec::new();
    let mut around = bounds.clone();
    for (i, &step) in SEARCH_STEPS.iter().enumerate() {
        if i > 0 {
            let previous = SEARCH_ZOOM * SEARCH_STEPS[i - 1];
            let at = best(&candidates).coordinates;
            around = at
                .iter()
                .zip(&bounds)
                .map(|(&x, &(lo, hi))| ((x - previous).max(lo), (x + previous).min(hi)))
                .collect();
        }
        let read_grid: Vec<SearchCandidate> =
            grid(&around, step).into_par_iter().map(read).collect();
        candidates.extend(read_grid);
    }
    let found = best(&candidates);
    Ok(SearchResult {
        values: ranges
            .iter()
            .zip(&found.coordinates)
            .map(|(r, &x)| (r.parameter, r.parameter.value(x)))
            .collect(),
        coordinates: found.coordinates.clone(),
        rms: found.rms,
        candidates,
    })
}

/// The points of an even grid over `bounds` (each from its low end, its last node at or
/// below the high end, and the high end itself).
fn grid(bounds: &[(f64, f64)], step: f64) -> Vec<Vec<f64>> {
    let axes: Vec<Vec<f64>> = bounds
        .iter()
        .map(|&(lo, hi)| {
            let n = ((hi - lo) / step).floor() as usize;
            let mut axis: Vec<f64> = (0..=n).map(|k| lo + k as f64 * step).collect();
            if hi - axis[n] > 1e-9 * step {
                axis.push(hi);
            }
            axis
        })
        .collect();
    let mut points = vec![Vec::new()];
    for axis in &axes {
        points = points
            .iter()
            .flat_map(|p| {
                axis.iter().map(move |&x| {
                    let mut q = p.clone();
                    q.push(x);
                    q
                })
            })
            .collect();
    }
    points
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::law::closed_form;

    fn material(c0: f64, h: f64) -> Material {
        Material {
            alpha_min: 0.5,
            compressibility: c0,
            dilatability: Some(0.05),
            hardening: Some(h),
            compression_exponent: Some(2.0),
            youngs_modulus: 8e9,
            solid_density: 1560.0,
            ..Material::default()
        }
    }

    fn settings(use_hardening: Hardening) -> Settings {
        Settings {
            use_hardening,
            ..Settings::default()
        }
    }

    #[test]
    fn the_law_pressure_inverts_the_closed_forms() {
        for (c0, h) in [(689.0, 6.49), (50.0, 0.1), (5000.0, 12.0)] {
            let params =
                LawParams::new(&material(c0, h), &settings(Hardening::Exponential)).unwrap();
            for p in [1e-5, 1e-3, 0.02] {
                let a = closed_form::exponential_hardening_alpha(p, 0.5, c0, h);
                if a >= 1.0 {
                    continue;
                }
                let got = law_pressure(&params, &[a])[0];
                assert!(
                    (got / p - 1.0).abs() < 1e-4,
                    "exponential {c0} {h} {p}: {got}"
                );
            }
        }
        let params = LawParams::new(&material(20.0, 0.5), &settings(Hardening::Base)).unwrap();
        for p in [1e-3, 0.01, 0.03] {
            let a = closed_form::base_hardening_alpha(p, 0.5, 20.0, 0.5);
            let got = law_pressure(&params, &[a])[0];
            assert!((got / p - 1.0).abs() < 1e-4, "base {p}: {got}");
        }
        let params = LawParams::new(&material(20.0, 0.5), &settings(Hardening::No)).unwrap();
        let got = law_pressure(&params, &[0.6, 0.5, 0.4]);
        assert!((got[0] - 0.1 / 20.0).abs() < 1e-12, "{got:?}");
        assert_eq!(&got[1..], &[0.0, 0.0]);
        // Base hardening at h = 1 stops at omega = 1: no pressure reaches it.
        let params = LawParams::new(&material(20.0, 1.0), &settings(Hardening::Base)).unwrap();
        let got = law_pressure(&params, &[0.99, 1.0]);
        assert!(got[0].is_finite() && got[1].is_infinite(), "{got:?}");
    }

    fn curve() -> CompactionCurve {
        CompactionCurve::from_held(
            [(5.0, 0.5, 0.6), (40.0, 0.7, 0.75), (150.0, 0.9, 0.86)].map(|(p, d, a)| HeldPoint {
                pressure_mpa: p,
                relative_density: d,
                mean_alpha: Some(a),
            }),
        )
    }

    /// [`bed_of`] MCC (c0 689, h 6.49).
    fn bed() -> CompactionCurve {
        bed_of(&material(689.0, 6.49), &settings(Hardening::Exponential))
    }

    fn scene_parts() -> (Settings, RadiusMapping) {
        (
            settings(Hardening::Exponential),
            RadiusMapping::Jammed { phi_jam: 0.45 },
        )
    }

    #[test]
    fn a_material_maps_onto_itself_and_a_softer_one_reaches_the_bed_sooner() {
        let (s, m) = scene_parts();
        let scene = MapScene {
            settings: &s,
            radius_mapping: &m,
        };
        let mcc = material(689.0, 6.49);
        let same = mapped_curve(&curve(), &mcc, &mcc, scene).unwrap();
        assert_eq!(same.pairs(), curve().pairs());
        // Twice the compressibility halves every pressure of the exponential law.
        let soft = mapped_curve(&curve(), &mcc, &material(1378.0, 6.49), scene).unwrap();
        for (a, b) in soft.pairs().iter().zip(curve().pairs()) {
            assert!((a.0 / b.0 - 0.5).abs() < 1e-9 && a.1 == b.1, "{a:?} {b:?}");
        }
        // Another alpha_min: the same shrink, the candidate's solid.
        let mut looser = mcc;
        looser.alpha_min = 0.4;
        let mapped = mapped_curve(&curve(), &mcc, &looser, scene).unwrap();
        assert_eq!(mapped.len(), 3);
        for (a, b) in mapped.points().iter().zip(curve().points()) {
            assert!((a.relative_density - b.relative_density * 0.8).abs() < 1e-12);
            let shrink = |alpha: f64, a0: f64| (a0 / alpha).powf(m.beta(a0));
            assert!(
                (shrink(a.mean_alpha.unwrap(), 0.4) - shrink(b.mean_alpha.unwrap(), 0.5)).abs()
                    < 1e-12
            );
        }
    }

    /// A bed of `reference` under `settings` whose punch pressure is the law's over 1.3 (in
    /// units of 8 GPa) and whose density is the jammed mapping's: held points from alpha 0.55
    /// to 0.88.
    fn bed_of(reference: &Material, settings: &Settings) -> CompactionCurve {
        let params = LawParams::new(reference, settings).unwrap();
        let beta = RadiusMapping::Jammed { phi_jam: 0.45 }.beta(0.5);
        CompactionCurve::from_held((0..12).map(|k| {
            let a = 0.55 + 0.03 * k as f64;
            HeldPoint {
                pressure_mpa: law_pressure(&params, &[a])[0] * 8e9 / 1.3 / 1e6,
                relative_density: 0.45 * 0.5f64.powf(1.0 - 3.0 * beta) * a.powf(3.0 * beta),
                mean_alpha: Some(a),
            }
        }))
    }

    #[test]
    fn every_hardening_model_finds_the_material_its_map_made() {
        let mapping = RadiusMapping::Jammed { phi_jam: 0.45 };
        // (model, non_linear, reference (c0, h), target (c0, h)).
        let cases = [
            (Hardening::No, false, (15.0, 0.0), (40.0, 0.0)),
            (Hardening::Base, false, (20.0, 0.5), (8.0, 0.8)),
            (Hardening::Base, true, (20.0, 0.5), (8.0, 0.8)),
            (Hardening::Exponent, false, (50.0, 0.5), (200.0, 0.8)),
            (Hardening::Exponent, true, (50.0, 0.5), (200.0, 0.8)),
            (Hardening::Exponential, false, (689.0, 6.49), (150.0, 2.0)),
            (Hardening::Exponential, true, (689.0, 2.0), (1500.0, 3.0)),
        ];
        for (model, non_linear, (c0, h), (tc0, th)) in cases {
            let settings = Settings {
                use_hardening: model,
                non_linear,
                ..Settings::default()
            };
            let scene = MapScene {
                settings: &settings,
                radius_mapping: &mapping,
            };
            let mut parameters = vec![Parameter::Compressibility];
            if model != Hardening::No {
                parameters.push(Parameter::Hardening);
            }
            let at = |c0: f64, h: f64| {
                let mut m = material(c0, h);
                if model == Hardening::No {
                    m.hardening = None;
                }
                m
            };
            let (reference, target) = (at(c0, h), at(tc0, th));
            let fills = [bed_of(&reference, &settings)];
            let measured = mapped_curve(&fills[0], &reference, &target, scene).unwrap();
            assert_eq!(measured.len(), 12, "{model:?} {non_linear}");
            let ranges: Vec<SearchRange> = parameters
                .iter()
                .map(|&p| SearchRange::plausible(p, model))
                .collect();
            let refs = [Reference {
                material: &reference,
                fills: &fills,
            }];
            let found = search(&measured, &refs, &reference, scene, &ranges).unwrap();
            let want = [tc0, th];
            for ((p, v), w) in found.values.iter().zip(want) {
                assert!(
                    (v / w - 1.0).abs() < 0.02,
                    "{model:?} non_linear {non_linear}: {} {v} against {w}, rms {}",
                    p.name(),
                    found.rms
                );
            }
        }
    }

    #[test]
    fn pooled_references_map_onto_a_candidate_as_one_mean() {
        let (s, m) = scene_parts();
        let scene = MapScene {
            settings: &s,
            radius_mapping: &m,
        };
        let (a, b) = (material(689.0, 6.49), material(800.0, 6.0));
        let target = material(700.0, 6.3);
        let fa = [bed()];
        let fb = [bed_of(&b, &s)];
        let measured = mapped_curve(&bed(), &a, &target, scene).unwrap();
        let pooled = mapped_residual(
            &measured,
            &[
                Reference {
                    material: &a,
                    fills: &fa,
                },
                Reference {
                    material: &b,
                    fills: &fb,
                },
            ],
            &target,
            scene,
        )
        .unwrap();
        let curves = [
            mapped_curve(&fa[0], &a, &target, scene).unwrap(),
            mapped_curve(&fb[0], &b, &target, scene).unwrap(),
        ];
        assert_eq!(pooled, residual_of_fills(&measured, &curves));
        assert_eq!(pooled.spread.len(), 12);
    }

    #[test]
    fn the_search_finds_the_material_the_map_made() {
        let (s, m) = scene_parts();
        let scene = MapScene {
            settings: &s,
            radius_mapping: &m,
        };
        let mcc = material(689.0, 6.49);
        let target = material(150.0, 2.0);
        let measured = mapped_curve(&bed(), &mcc, &target, scene).unwrap();
        assert_eq!(measured.len(), 12);
        let ranges = [
            SearchRange::plausible(Parameter::Compressibility, Hardening::Exponential),
            SearchRange::plausible(Parameter::Hardening, Hardening::Exponential),
        ];
        let bed = [bed()];
        let reference = [Reference {
            material: &mcc,
            fills: &bed,
        }];
        let found = search(&measured, &reference, &mcc, scene, &ranges).unwrap();
        assert!(found.rms < 1e-3, "{:?}", (found.values, found.rms));
        let c0 = found.values[0].1;
        let h = found.values[1].1;
        assert!(
            (c0 / 150.0 - 1.0).abs() < 0.02 && (h / 2.0 - 1.0).abs() < 0.02,
            "{c0} {h}"
        );
        let coarse = (ranges[0].parameter.coordinate(1e5) / SEARCH_STEPS[0]).floor() as usize + 1;
        assert!(found.candidates.len() > coarse * 10);
        let bad = SearchRange {
            parameter: Parameter::AlphaMin,
            low: 0.5,
            high: 1.2,
        };
        let e = search(&measured, &reference, &mcc, scene, &[bad])
            .unwrap_err()
            .to_string();
        assert!(e.contains("alpha_min") && e.contains("1.2"), "{e}");
    }
}
