//! The compaction curve: the held points of a compression, and what a tablet engineer reads
//! off them.
//!
//! A held point is a row recorded with the upper punch at rest after a hold
//! ([`PressRow::is_held`](crate::press::PressRow::is_held): `converged` in [`crate::press::Phase::Compression`]): the
//! contacts' dashpots are idle and the bed has shed most of the stress it carries while the
//! punch moves. It is the record's own check, not the material's quasi-static curve: on the
//! way to a stop the granules yield under that stress, and the hold relaxes the bed beneath
//! them, so a held curve depends on the loading rate and the hold's length. The default
//! press's sits about a tenth under a loading slow enough for its moving rows to read its
//! held ones (docs/press.md, "The held curve against slow loading"); `examples/loading_rate`
//! measures a scene's. [`CompactionCurve`] keeps the held points in the order they were
//! recorded and answers the questions every study asks of them:
//!
//! | question | method | rule |
//! |---|---|---|
//! | relative density at a pressure | [`CompactionCurve::density_at`] | linear between the two held points of the first segment that spans the pressure |
//! | pressure at a relative density | [`CompactionCurve::pressure_at`] | linear between the two held points of the first segment that spans the density |
//! | pressure at a density, averaged | [`CompactionCurve::pressure_at_density_fit`] | one `ln P - D` line through the points in a density window ([`fits::pressure_at_density`]) |
//! | Heckel yield pressure | [`CompactionCurve::heckel`], [`CompactionCurve::heckel_below`] | [`fits::heckel_fit_auto`] |
//! | Kawakita constants | [`CompactionCurve::kawakita`] | [`fits::kawakita_fit`] |
//! | pressure at a relative density, for comparing other rows | [`CompactionCurve::pressure_at_log`] | linear in `ln P` between the two held points of the first segment that spans the density |
//! | how far the rows recorded with the punch moving are from the held curve | [`MovingRowExcess::of_rows`] | each such row's punch pressure over [`CompactionCurve::pressure_at_log`] at its density |
//! | the same against another record's curve (a slower loading) | [`MovingRowExcess::against`] | each such row's punch pressure over the other curve's [`CompactionCurve::pressure_at_log`] at its density |
//! | the work of compaction: the force-displacement loop's areas | [`CompactionWork::of_rows`] | trapezoids along the held loading curve, over every compression row, and over the unloading |
//!
//! "First segment that spans" reads the curve as recorded: the held points of one stroke rise
//! in both pressure and density, and a value crossed twice (a point scattered below its
//! predecessor) is read where it is first reached. Nothing is extrapolated: a value outside the
//! held points gives `None`.
//!
//! ```
//! use rapier_powder::curve::CompactionCurve;
//! let curve = CompactionCurve::from_points([(50.0, 0.70), (100.0, 0.80), (200.0, 0.90)]);
//! assert!((curve.density_at(150.0).unwrap() - 0.85).abs() < 1e-12);
//! assert!((curve.pressure_at(0.75).unwrap() - 75.0).abs() < 1e-12);
//! assert_eq!(curve.density_at(300.0), None);
//! ```

pub mod fits;
mod work;

pub use work::CompactionWork;

use fits::{HeckelFit, KawakitaFit};

/// One held point: the punch pressure and the compact's relative density with the punch at
/// rest, and the granules' mean `alpha` there when the curve came from a press record.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct HeldPoint {
    /// Upper punch pressure, MPa.
    pub pressure_mpa: f64,
    /// Relative density (solid volume over the volume between the punches).
    pub relative_density: f64,
    /// The granules' mass-weighted mean `alpha` (`None` for a measured curve): what
    /// `calibrate::search` maps one material's curve onto another's by.
    #[serde(default)]
    pub mean_alpha: Option<f64>,
}

/// The held points of one compression, in the order recorded.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct CompactionCurve {
    points: Vec<HeldPoint>,
}

impl CompactionCurve {
    /// A curve from `(pressure MPa, relative density)` pairs, in the order given.
    pub fn from_points(points: impl IntoIterator<Item = (f64, f64)>) -> CompactionCurve {
        CompactionCurve {
            points: points
                .into_iter()
                .map(|(pressure_mpa, relative_density)| HeldPoint {
                    pressure_mpa,
                    relative_density,
                    mean_alpha: None,
                })
                .collect(),
        }
    }

    /// A curve from held points, in the order given.
    pub fn from_held(points: impl IntoIterator<Item = HeldPoint>) -> CompactionCurve {
        CompactionCurve {
            points: points.into_iter().collect(),
        }
    }

    /// The held points, in the order recorded.
    pub fn points(&self) -> &[HeldPoint] {
        &self.points
    }

    /// The last held point (the end of the stroke), if any.
    pub fn last(&self) -> Option<HeldPoint> {
        self.points.last().copied()
    }

    /// The number of held points.
    pub fn len(&self) -> usize {
        self.points.len()
    }

    /// True when the curve holds no point.
    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }

    /// The points as `(pressure MPa, relative density)` pairs, the form [`fits`] takes.
    pub fn pairs(&self) -> Vec<(f64, f64)> {
        self.points
            .iter()
            .map(|p| (p.pressure_mpa, p.relative_density))
            .collect()
    }

    /// The same curve keeping only the points with `0 < P <= p_max`.
    pub fn below(&self, p_max: f64) -> CompactionCurve {
        CompactionCurve {
            points: self
                .points
                .iter()
                .copied()
                .filter(|p| p.pressure_mpa > 0.0 && p.pressure_mpa <= p_max)
                .collect(),
        }
    }

    /// The relative density at `pressure_mpa`, linear between the held points of the first
    /// segment whose pressures span it; `None` outside the held points.
    pub fn density_at(&self, pressure_mpa: f64) -> Option<f64> {
        interpolate(
            self.points
                .iter()
                .map(|p| (p.pressure_mpa, p.relative_density)),
            pressure_mpa,
        )
    }

    /// The punch pressure at `relative_density`, MPa, linear between the held points of the
    /// first segment whose densities span it; `None` outside the held points.
    pub fn pressure_at(&self, relative_density: f64) -> Option<f64> {
        interpolate(
            self.points
                .iter()
                .map(|p| (p.relative_density, p.pressure_mpa)),
            relative_density,
        )
    }

    /// The punch pressure at `relative_density`, MPa, linear in `ln P` between the held points
    /// of the first segment whose densities span it (points with `P > 0` only: a compact's
    /// pressure grows about exponentially with density); `None` outside the held points.
    pub fn pressure_at_log(&self, relative_density: f64) -> Option<f64> {
        interpolate(
            self.points
                .iter()
                .filter(|p| p.pressure_mpa > 0.0)
                .map(|p| (p.relative_density, p.pressure_mpa.ln())),
            relative_density,
        )
        .map(f64::exp)
    }

    /// The pressure at `relative_density`, MPa, on one `ln P - D` line fitted through the
    /// points with `range.0 <= D <= range.1` ([`fits::pressure_at_density`]).
    pub fn pressure_at_density_fit(&self, relative_density: f64, range: (f64, f64)) -> Option<f64> {
        fits::pressure_at_density(&self.pairs(), relative_density, range)
    }

    /// The Heckel fit over an automatically chosen window ([`fits::heckel_fit_auto`]).
    pub fn heckel(&self) -> Option<HeckelFit> {
        fits::heckel_fit_auto(&self.pairs())
    }

    /// The Heckel fit ([`Self::heckel`]) of the points with `0 < P <= p_max`.
    pub fn heckel_below(&self, p_max: f64) -> Option<HeckelFit> {
        self.below(p_max).heckel()
    }

    /// The Kawakita fit with fill density `d0` over the pressures in `range_mpa`
    /// ([`fits::kawakita_fit`]).
    pub fn kawakita(&self, d0: f64, range_mpa: (f64, f64)) -> Option<KawakitaFit> {
        fits::kawakita_fit(&self.pairs(), d0, range_mpa)
    }
}

/// How far the compression rows recorded with the punch moving (or holding, before the point
/// is converged: `converged = false`) read from the record's own held curve: each row's
/// punch pressure over the held curve's at the row's density
/// ([`CompactionCurve::pressure_at_log`]). A rate-independent material gives 1 at every row.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct MovingRowExcess {
    /// The smallest relative density a row must have to be compared, -.
    pub min_density: f64,
    /// Rows compared (within the held points' densities and at `min_density` or more).
    pub rows: usize,
    /// Rows at `min_density` or more outside the held points' densities (not compared).
    pub outside: usize,
    /// The median ratio of a row's punch pressure to the held curve's, -.
    pub median_ratio: f64,
    /// The largest ratio, -.
    pub max_ratio: f64,
    /// The relative density of the row with the largest ratio, -.
    pub max_at_density: f64,
    /// The smallest ratio, -.
    pub min_ratio: f64,
    /// Rows whose ratio is more than 10% from 1.
    pub beyond_10_percent: usize,
}

/// `y` at `x`, linear on the first segment of `points` (pairs `(x, y)`) with `x0 <= x <= x1`
/// and `x1 > x0`.
fn interpolate(points: impl Iterator<Item = (f64, f64)>, x: f64) -> Option<f64> {
    let mut previous: Option<(f64, f64)> = None;
    for (x1, y1) in points {
        if let Some((x0, y0)) = previous
            && x0 <= x
            && x <= x1
            && x1 > x0
        {
            return Some(y0 + (y1 - y0) * (x - x0) / (x1 - x0));
        }
        previous = Some((x1, y1));
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn interpolation_reads_the_first_spanning_segment_and_never_extrapolates() {
        // The third point scatters below the second: 0.78 is first reached between the first
        // two points.
        let c =
            CompactionCurve::from_points([(50.0, 0.70), (100.0, 0.80), (90.0, 0.79), (200.0, 0.9)]);
        assert_eq!(c.pressure_at(0.75), Some(75.0));
        assert!((c.pressure_at(0.85).unwrap() - 150.0).abs() < 1e-9);
        assert_eq!(
            c.density_at(95.0),
            Some(0.7 + (0.8 - 0.7) * (95.0 - 50.0) / (100.0 - 50.0))
        );
        assert_eq!(c.density_at(40.0), None);
        assert_eq!(c.pressure_at(0.95), None);
        assert_eq!(CompactionCurve::default().density_at(1.0), None);
    }

    #[test]
    fn log_interpolation_is_linear_in_ln_p() {
        let c = CompactionCurve::from_points([(0.0, 0.3), (10.0, 0.6), (1000.0, 0.8)]);
        assert!((c.pressure_at_log(0.7).unwrap() - 100.0).abs() < 1e-9);
        // The zero-pressure point is left out: nothing below the first positive one.
        assert_eq!(c.pressure_at_log(0.5), None);
    }

    #[test]
    fn below_keeps_positive_pressures_up_to_the_bound() {
        let c = CompactionCurve::from_points([(0.0, 0.5), (50.0, 0.7), (100.0, 0.8)]);
        assert_eq!(c.below(50.0).pairs(), vec![(50.0, 0.7)]);
    }
}
