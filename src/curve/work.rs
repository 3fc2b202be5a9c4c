//! The work of compaction: the areas of the upper punch's force-displacement loop.

use crate::press::{Phase, PressRow};

/// The upper punch's work on the compact, J, from a press record: the areas of its force
/// against displacement.
///
/// ```text
/// loading_j           integral of F dx along the held loading curve: from the compression's
///                     first row (force taken as 0) through each held point, trapezoids
/// loading_recorded_j  the same over every compression row with the solver's force
///                     (springs and dashpots): what the punch did at this loading rate,
///                     the rate-dependent stress included
/// elastic_j           integral of F dx over the unloading: from the dwell's last row as the
///                     punch rises, the work the compact gives back
/// net_j               loading_j - elastic_j: the work the compact keeps
/// elastic_fraction    elastic_j / loading_j
/// ```
///
/// `F` is the upper punch force (`upper_force_n`, N) and `x` its travel (mm, taken to m); a
/// dwell does no work. The held curve is the record's check of the bed at rest, the recorded
/// work is what the simulated punch spent; the gap between them is the rate-dependent stress
/// the moving rows carry (`curve::MovingRowExcess`). Johnson's "work of compaction" in
/// tabletting is the net work; the elastic fraction is the compact's elastic recovery in energy.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct CompactionWork {
    /// Work along the held loading curve, J.
    pub loading_j: f64,
    /// Work over every compression row, the solver's force, J.
    pub loading_recorded_j: f64,
    /// Work given back by the unloading, J.
    pub elastic_j: f64,
    /// `loading_j - elastic_j`, J.
    pub net_j: f64,
    /// `elastic_j / loading_j`, -.
    pub elastic_fraction: f64,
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
