//! What a press record says as a curve: its held points ([`CompactionCurve::from_rows`]), how
//! far its moving rows read from them ([`MovingRowExcess::of_rows`]), and the work of its
//! force-displacement loop ([`CompactionWork::of_rows`]). The types are the `curve` module's,
//! which knows nothing of the press; this file reads the press's rows into them.

use super::{Phase, PressRow};
use crate::curve::{CompactionCurve, CompactionWork, HeldPoint, MovingRowExcess};

impl CompactionCurve {
    /// The held points of a press record ([`PressRow::is_held`]), in the order recorded, with
    /// their mean `alpha`.
    pub fn from_rows(rows: &[PressRow]) -> CompactionCurve {
        CompactionCurve::from_held(rows.iter().filter(|r| r.is_held()).map(|r| HeldPoint {
            pressure_mpa: r.punch_pressure_mpa,
            relative_density: r.relative_density,
            mean_alpha: Some(r.mean_alpha),
        }))
    }
}

impl MovingRowExcess {
    /// The compression rows with `converged = false` and a relative density of at least
    /// `min_density`, against the held curve of the same record; `None` when no row can be
    /// compared (fewer than two held points, or none of the rows within their densities).
    pub fn of_rows(rows: &[PressRow], min_density: f64) -> Option<MovingRowExcess> {
        MovingRowExcess::against(rows, &CompactionCurve::from_rows(rows), min_density)
    }

    /// The same rows against another record's curve, `reference` (a slower loading of the same
    /// scene, say): each row's punch pressure over `reference`'s at the row's density. `None`
    /// when no row lies within `reference`'s held densities.
    pub fn against(
        rows: &[PressRow],
        reference: &CompactionCurve,
        min_density: f64,
    ) -> Option<MovingRowExcess> {
        let mut ratios = Vec::new();
        let mut outside = 0;
        for r in rows.iter().filter(|r| {
            r.phase == Phase::Compression && !r.converged && r.relative_density >= min_density
        }) {
            match reference.pressure_at_log(r.relative_density) {
                Some(held) => ratios.push((r.punch_pressure_mpa / held, r.relative_density)),
                None => outside += 1,
            }
        }
        if ratios.is_empty() {
            return None;
        }
        ratios.sort_by(|a, b| a.0.total_cmp(&b.0));
        let n = ratios.len();
        let median_ratio = if n % 2 == 1 {
            ratios[n / 2].0
        } else {
            0.5 * (ratios[n / 2 - 1].0 + ratios[n / 2].0)
        };
        Some(MovingRowExcess {
            min_density,
            rows: n,
            outside,
            median_ratio,
            max_ratio: ratios[n - 1].0,
            max_at_density: ratios[n - 1].1,
            min_ratio: ratios[0].0,
            beyond_10_percent: ratios.iter().filter(|r| (r.0 - 1.0).abs() > 0.1).count(),
        })
    }
}

impl CompactionWork {
    /// The work of a record; `None` without a compression row, a held point or an unloading
    /// row, or when a force or position is not finite.
    pub fn of_rows(rows: &[PressRow]) -> Option<CompactionWork> {
        let compression: Vec<&PressRow> = rows
            .iter()
            .filter(|r| r.phase == Phase::Compression)
            .collect();
        let first = compression.first()?;
        let start = first.upper_punch_mm;
        let held = std::iter::once((start, 0.0)).chain(
            compression
                .iter()
                .filter(|r| r.is_held())
                .map(|r| (r.upper_punch_mm, r.upper_force_n)),
        );
        let held: Vec<(f64, f64)> = held.collect();
        if held.len() < 2 {
            return None;
        }
        let recorded: Vec<(f64, f64)> = compression
            .iter()
            .map(|r| (r.upper_punch_mm, r.upper_force_impulse_n))
            .collect();
        let last_dwell = rows.iter().rev().find(|r| r.phase == Phase::Dwell);
        let unloading: Vec<(f64, f64)> = last_dwell
            .into_iter()
            .chain(rows.iter().filter(|r| r.phase == Phase::Unloading))
            .map(|r| (r.upper_punch_mm, r.upper_force_n))
            .collect();
        if !rows.iter().any(|r| r.phase == Phase::Unloading) {
            return None;
        }
        // Downward travel does positive work on the compact; the rise gives it back.
        let loading_j = work_j(&held, -1.0);
        let loading_recorded_j = work_j(&recorded, -1.0);
        let elastic_j = work_j(&unloading, 1.0);
        let w = CompactionWork {
            loading_j,
            loading_recorded_j,
            elastic_j,
            net_j: loading_j - elastic_j,
            elastic_fraction: elastic_j / loading_j,
        };
        [
            w.loading_j,
            w.loading_recorded_j,
            w.elastic_j,
            w.elastic_fraction,
        ]
        .iter()
        .all(|v| v.is_finite())
        .then_some(w)
    }
}

/// `sign x integral of F dx`, J, by trapezoids over `(x mm, F N)` in order.
fn work_j(points: &[(f64, f64)], sign: f64) -> f64 {
    sign * 1e-3
        * points
            .windows(2)
            .map(|w| 0.5 * (w[0].1 + w[1].1) * (w[1].0 - w[0].0))
            .sum::<f64>()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(phase: Phase, converged: bool, x: f64, f: f64) -> PressRow {
        PressRow {
            step: 0,
            time_s: 0.0,
            phase,
            converged,
            upper_punch_mm: x,
            lower_punch_mm: 0.0,
            upper_force_n: f,
            lower_force_n: 0.0,
            punch_pressure_mpa: 0.0,
            upper_force_impulse_n: 2.0 * f,
            lower_force_impulse_n: 0.0,
            punch_pressure_impulse_mpa: 0.0,
            radial_wall_force_n: 0.0,
            radial_wall_pressure_mpa: 0.0,
            wall_friction_n: 0.0,
            compact_height_mm: 0.0,
            relative_density: 0.5,
            mean_alpha: 0.5,
            min_alpha: 0.5,
            max_alpha: 0.5,
            max_overlap: 0.0,
            mean_overlap: 0.0,
            granules_in_die: 1,
        }
    }

    /// A linear loading to 1 kN over 2 mm (1 J), held, then a linear unloading over 0.1 mm
    /// (0.05 J): the closed-form triangles.
    #[test]
    fn triangles_give_their_areas() {
        let rows = [
            row(Phase::Compression, false, 10.0, 0.0),
            row(Phase::Compression, false, 9.0, 500.0),
            row(Phase::Compression, true, 9.0, 500.0),
            row(Phase::Compression, false, 8.0, 1000.0),
            row(Phase::Compression, true, 8.0, 1000.0),
            row(Phase::Dwell, false, 8.0, 1000.0),
            row(Phase::Unloading, false, 8.05, 500.0),
            row(Phase::Unloading, false, 8.1, 0.0),
        ];
        let w = CompactionWork::of_rows(&rows).unwrap();
        assert!((w.loading_j - 1.0).abs() < 1e-12, "{w:?}");
        assert!((w.loading_recorded_j - 2.0).abs() < 1e-12, "{w:?}");
        assert!((w.elastic_j - 0.05).abs() < 1e-12, "{w:?}");
        assert!((w.net_j - 0.95).abs() < 1e-12, "{w:?}");
        assert!((w.elastic_fraction - 0.05).abs() < 1e-12, "{w:?}");
        assert_eq!(CompactionWork::of_rows(&rows[..5]), None);
    }
}
