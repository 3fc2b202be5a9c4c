//! The bonded tablet after compaction: ejected in one piece, its ejection force the die
//! wall's friction on the stress it keeps, its out-of-die size and its diametral strength.
//! The default (MCC) scene scaled to 400 granules with bonds of 60 MPa, pressed to 150 MPa;
//! the same scene with bonds off keeps none of it.
#![cfg(feature = "report")]

use approx::assert_relative_eq;
use rapier_powder::press::{Phase, Press, PressConfig, PressOutcome};

fn bonded(granule_wall_friction: f64, diametral: bool) -> (PressOutcome, Press) {
    let mut c = PressConfig::default().with_granule_count(400);
    c.material.bond_strength_pa = Some(6e7);
    c.friction.granule_wall = granule_wall_friction;
    c.compression.target_pressure_mpa = 150.0;
    c.phases.diametral = diametral;
    c.record_every = 1;
    let mut press = Press::new(c).expect("scene builds");
    let outcome = press.run(|_, _| {}).expect("run");
    (outcome, press)
}

#[test]
fn a_bonded_tablet_leaves_the_die_whole_and_its_ejection_force_is_wall_friction() {
    let (o, press) = bonded(0.25, true);
    let t = o.tablet.expect("a bonded material's tablet phases ran");
    assert!(t.intact_mass_fraction >= 0.99, "{t:?}");
    assert_eq!(o.intact_mass_fraction, Some(t.intact_mass_fraction));
    // The unloaded compact keeps a radial stress on the wall, and while it is pushed out
    // the wall resists with its friction coefficient times the radial load.
    let residual = o.residual_radial_wall_force_n.unwrap();
    assert!(residual > 1.0, "{residual} N");
    let ejection = o.ejection_force_n.unwrap();
    let peak = press
        .rows()
        .iter()
        .filter(|r| r.phase == Phase::Ejection)
        .max_by(|a, b| (-a.wall_friction_n).total_cmp(&-b.wall_friction_n))
        .expect("ejection rows");
    assert_relative_eq!(-peak.wall_friction_n, ejection, max_relative = 1e-12);
    assert_relative_eq!(
        -peak.wall_friction_n / peak.radial_wall_force_n,
        0.25,
        max_relative = 0.1
    );
    // Out of the die: a little thicker and wider than in it, and less dense.
    assert!(t.out_of_die_recovery_percent > 0.0 && t.out_of_die_recovery_percent < 10.0);
    assert!(t.out_of_die_diameter_recovery_percent > 0.0, "{t:?}");
    assert!(t.relative_density < o.max_relative_density, "{t:?}");
    // The diametral test broke it: its peak is the record's, and the strength follows.
    assert_eq!(t.broke, Some(true));
    let rows = press.diametral_rows();
    let f = t.diametral_peak_force_n.unwrap();
    assert!(
        rows.iter().any(|r| r.force_n >= f),
        "the peak is a mean of recorded loads"
    );
    let sigma = 2.0 * f / (std::f64::consts::PI * t.diameter_mm * t.thickness_mm);
    assert_relative_eq!(t.tensile_strength_mpa.unwrap(), sigma, max_relative = 1e-12);
    assert!(sigma > 0.5, "{sigma} MPa");
    assert!(rows.last().unwrap().bonds < rows[0].bonds, "bonds broke");
    let capping = o.capping_index.unwrap();
    assert!(capping > 0.0 && capping.is_finite());
}

#[test]
fn without_wall_friction_the_ejection_force_falls_below_a_tenth() {
    let (with, _) = bonded(0.25, false);
    let (without, _) = bonded(0.0, false);
    let (a, b) = (
        with.ejection_force_n.unwrap(),
        without.ejection_force_n.unwrap(),
    );
    assert!(a > 1.0, "{a} N");
    assert!(b < 0.1 * a, "{b} N against {a} N");
    // Without friction the compact still keeps its radial stress: it is the friction, not
    // the stress, that goes.
    assert!(without.residual_radial_wall_force_n.unwrap() > 1.0);
    assert_eq!(without.tablet.unwrap().tensile_strength_mpa, None);
}

#[test]
fn an_unbonded_material_runs_no_tablet_phases() {
    let mut c = PressConfig::default().with_granule_count(300);
    c.material.bond_strength_pa = None;
    c.compression.target_pressure_mpa = 60.0;
    let mut press = Press::new(c).expect("scene builds");
    let o = press.run(|_, _| {}).expect("run");
    assert!(o.tablet.is_none() && o.intact_mass_fraction.is_none());
    assert!(o.tensile_strength_mpa.is_none() && o.capping_index.is_none());
    assert!(press.diametral_rows().is_empty());
    assert!(press.rows().iter().all(|r| r.phase != Phase::Rest));
    assert!(press.world.impulse_joints.is_empty());
}
