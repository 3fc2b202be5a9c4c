//! The rows a press records with the punch moving, against its held curve.
//!
//! A row recorded while the punch moves reads more than the held curve at the same relative
//! density ([`MovingRowExcess`]). The excess is the simulated bed's rate-dependent stress, not
//! the coupled update's lag: it falls with the punch speed, and across a hold the pressure
//! relaxes onto the held curve while no granule yields (the bed rearranges at constant
//! granule sizes). docs/press.md, "Moving rows", has the measurements on the default scene.
//!
//! The scene: the default scene scaled to 250 granules (`with_granule_count`), loaded to
//! 100 MPa, no dwell, unloading or ejection.

use rapier_powder::curve::MovingRowExcess;
use rapier_powder::press::{Phase, Press, PressConfig, PressRow};

/// The compared rows start at this relative density (the default record's summary's).
const MIN_DENSITY: f64 = 0.55;

fn small() -> PressConfig {
    let mut c = PressConfig::default().with_granule_count(250);
    // Bonds off: the figures below were measured unbonded.
    c.material.bond_strength_pa = None;
    c.compression.target_pressure_mpa = 100.0;
    c.phases.dwell = false;
    c.phases.unloading = false;
    c.phases.ejection = false;
    c.record_every = 2;
    c
}

/// The small scene's record at the default speed, run once for every test of this file.
fn default_rows() -> &'static [PressRow] {
    static ROWS: std::sync::OnceLock<Vec<PressRow>> = std::sync::OnceLock::new();
    ROWS.get_or_init(|| run(small()))
}

fn run(config: PressConfig) -> Vec<PressRow> {
    let mut press = Press::new(config).expect("valid scene");
    press.run(|_, _| {}).expect("the press runs");
    press.rows().to_vec()
}

fn excess(rows: &[PressRow]) -> MovingRowExcess {
    MovingRowExcess::of_rows(rows, MIN_DENSITY).expect("moving rows within the held curve")
}

/// The excess is a rate effect: at a quarter of the default strain rate (the approach's
/// last travel a step shortened alike) the moving rows' excess over the held curve shrinks,
/// the largest most (measured: the median's to 0.80, the largest's to 0.35 of the default's).
/// At the default speed the record is not rate-independent (it would read 1).
#[test]
fn the_moving_rows_excess_falls_with_the_punch_speed() {
    use rapier_powder::press::Loading;
    let base = small();
    let mut slow = base.clone();
    let Loading::StrainRate { per_s } = base.compression.loading else {
        panic!("the default scene loads at a strain rate");
    };
    slow.compression.loading = Loading::StrainRate { per_s: per_s / 4.0 };
    slow.compression.stop_tolerance = base.compression.stop_tolerance / 4.0;
    let (a, b) = (excess(default_rows()), excess(&run(slow)));
    eprintln!("default speed: {a:?}\nquarter speed: {b:?}");
    assert!(a.median_ratio > 1.1, "{a:?}");
    let median = (b.median_ratio - 1.0) / (a.median_ratio - 1.0);
    let largest = (b.max_ratio - 1.0) / (a.max_ratio - 1.0);
    assert!(
        median < 0.9 && largest < 0.5,
        "at a quarter of the speed the excess is {median:.2} (median) and {largest:.2} \
         (largest) of the default's"
    );
}

/// Across each hold the punch pressure falls from the moving rows' level onto the held
/// curve (measured: by 17-48%) while the granules' mean alpha stays put (within 1.2e-4): the
/// relaxation is the bed's rearrangement, not the law's yield.
#[test]
fn a_hold_relaxes_the_bed_without_the_granules_yielding() {
    let rows = default_rows();
    let compression: Vec<&PressRow> = rows
        .iter()
        .filter(|r| r.phase == Phase::Compression)
        .collect();
    let mut holds = 0;
    for (i, held) in compression.iter().enumerate() {
        if !held.is_held() || held.relative_density < MIN_DENSITY {
            continue;
        }
        // The hold: the rows at the held point's punch position.
        let start = compression[..i]
            .iter()
            .rposition(|r| r.upper_punch_mm != held.upper_punch_mm)
            .map_or(0, |k| k + 1);
        let first = compression[start];
        let drop = 1.0 - held.punch_pressure_mpa / first.punch_pressure_mpa;
        let yielded = held.mean_alpha - first.mean_alpha;
        eprintln!(
            "D {:.3}: pressure -{:.1}% over the hold, mean alpha {:+.1e}",
            held.relative_density,
            100.0 * drop,
            yielded
        );
        holds += 1;
        assert!(drop > 0.1, "D {}: {drop}", held.relative_density);
        assert!(
            yielded.abs() < 5e-4,
            "D {}: mean alpha moved {yielded:e} over the hold",
            held.relative_density
        );
    }
    assert!(holds >= 3, "{holds} held points at D >= {MIN_DENSITY}");
}

/// The punches read the contact springs, as the law does: a moving row's
/// `punch_pressure_mpa` is the springs' force and `punch_pressure_impulse_mpa` the solver's,
/// which also carries the dashpot's share of the moving contacts (measured on this scene:
/// a median 2.3% more, up to 8%), and a held row reads the two alike (within 0.5% at
/// D >= 0.55, the bed still settling). A record that went back to the impulses would read
/// them equal in motion.
#[test]
fn the_punches_read_the_springs_and_the_impulse_columns_the_dashpot_too() {
    let rows = default_rows();
    let mut moving = Vec::new();
    for r in rows
        .iter()
        .filter(|r| r.phase == Phase::Compression && r.relative_density >= MIN_DENSITY)
    {
        assert!(r.punch_pressure_mpa > 0.0, "{r:?}");
        let ratio = r.punch_pressure_impulse_mpa / r.punch_pressure_mpa;
        if r.is_held() {
            assert!(
                (ratio - 1.0).abs() < 1e-2,
                "held at D {:.3}: impulse {:.2} against spring {:.2} MPa",
                r.relative_density,
                r.punch_pressure_impulse_mpa,
                r.punch_pressure_mpa
            );
        } else {
            moving.push(ratio);
        }
    }
    moving.sort_by(f64::total_cmp);
    let median = moving[moving.len() / 2];
    eprintln!(
        "{} moving rows: impulse over spring median {median:.4}, range {:.4}-{:.4}",
        moving.len(),
        moving[0],
        moving[moving.len() - 1]
    );
    assert!(moving.len() >= 20, "{} moving rows", moving.len());
    assert!(
        median > 1.005 && median < 1.1,
        "the moving rows' impulse over spring reading: median {median:.4}"
    );
}

/// Against another record's curve each row is read over that curve: against the record's
/// own held points the result is `of_rows`' exactly, and against those points at twice the
/// pressure every ratio halves (the slower loading a study compares with reads in MPa, so a
/// curve in other units or of another scene would show at once).
#[test]
fn rows_against_another_curve_are_read_over_that_curve() {
    use rapier_powder::curve::CompactionCurve;
    let rows = default_rows();
    let own = CompactionCurve::from_rows(rows);
    assert_eq!(
        MovingRowExcess::against(rows, &own, MIN_DENSITY),
        MovingRowExcess::of_rows(rows, MIN_DENSITY)
    );
    let doubled = CompactionCurve::from_points(
        own.points()
            .iter()
            .map(|p| (2.0 * p.pressure_mpa, p.relative_density)),
    );
    let (a, b) = (
        excess(rows),
        MovingRowExcess::against(rows, &doubled, MIN_DENSITY).expect("rows within the curve"),
    );
    assert_eq!(a.rows, b.rows);
    for (x, y) in [
        (a.median_ratio, b.median_ratio),
        (a.max_ratio, b.max_ratio),
        (a.min_ratio, b.min_ratio),
    ] {
        assert!((x - 2.0 * y).abs() <= 1e-12 * x, "{a:?} against {b:?}");
    }
}
