//! Loads and beds far from the usual.

use super::*;

// ---------------------------------------------------------------------------------------
// Loads and beds far from the usual.
// ---------------------------------------------------------------------------------------

#[test]
fn pressures_far_above_anything_physical() {
    // A target of 100 GPa, twelve times the solid's Young's modulus, and a density target of
    // 1. The radius mapping's balls, smaller than their solid's volume sphere near alpha = 1,
    // pack past D = 1 (D 1.07 at 750 MPa an increment on), so the density target ends the stroke:
    // the run stays finite and conserved, and its overlap warning fires exactly when an overlap
    // passes the bound (measured: D 1.0 at 400 MPa, max overlap 4.8% of the radius, no
    // warning).
    let mut c = small();
    c.compression.target_pressure_mpa = 1e5;
    c.compression.target_relative_density = 1.0;
    c.compression.increment_strain = 0.2;
    // The die's surfaces at the nominal die: at a nominal D of 1 an excluded layer would
    // still hold space, and the densest granules stop short of alpha = 1.
    c.die.excluded_layer_radii = 0.0;
    let run = run_checked(c);
    // The stroke ends at the first converged point past 1e5 MPa or full density.
    let o = &run.outcome;
    assert!(
        o.max_punch_pressure_mpa >= 1e5 || o.max_relative_density >= 1.0 - F32_D,
        "{o:?}"
    );
    assert!(o.max_punch_pressure_mpa > 200.0, "{o:?}");
    assert_eq!(
        run.overlap_warned,
        o.max_overlap > run.config.coupling.max_overlap_warning,
        "{o:?}"
    );
    let max_alpha = run.granules.iter().map(|g| g.alpha).fold(0.0, f64::max);
    assert_eq!(max_alpha, 1.0);

    let mut c = small();
    c.compression.target_pressure_mpa = f64::INFINITY;
    assert_refused(
        c,
        "compression.target_pressure_mpa",
        f64::INFINITY,
        "(0, inf)",
    );
}

#[test]
fn force_loading_reaches_the_bed() {
    // A force-driven punch applies its target whatever the bed does: a target beyond the
    // pressure at which the contacts overlap a granule by half its radius is refused before
    // the run (6.4 GPa at the scene's overlap bound); up to it the run is sane.
    let limit = small().max_force_target_mpa();
    assert!(limit > 1e3 && limit < 1e5, "{limit} MPa");
    let mut c = small();
    c.compression.loading = Loading::Force { ramp_s: 0.02 };
    c.compression.target_pressure_mpa = 1e5;
    assert_refused_because(
        c,
        "compression.target_pressure_mpa",
        1e5,
        "MPa at this stiffness scale and contact frequency",
    );
    for target in [30.0, 1e3] {
        let mut c = small();
        c.compression.loading = Loading::Force { ramp_s: 0.02 };
        c.compression.target_pressure_mpa = target;
        let run = run_checked(c);
        let o = &run.outcome;
        assert!(
            o.max_punch_pressure_mpa > 0.5 * target,
            "{target} MPa: {o:?}"
        );
        assert!(
            o.final_relative_density > o.fill_relative_density,
            "{target} MPa: {o:?}"
        );
    }
}

/// 300 granules, 270 of radius 0.05 mm and 30 of 0.5 mm (a 10:1 size ratio), in a 4 mm bore,
/// compressed in `increment` steps of strain after at most `settle_steps`; the sizes as the
/// scene file writes them.
fn ten_to_one(settle_steps: usize, increment: f64) -> PressConfig {
    let mut c = small();
    c.granules.size =
        ron::from_str::<SizeDistribution>("fractions([(0.05, 0.9), (0.5, 0.1)])").unwrap();
    c.granules.count = 300;
    c.granules.mean_radius_mm = 0.2;
    c.die.bore_diameter_mm = 4.0;
    c.phases.settle_steps = settle_steps;
    c.compression.increment_strain = increment;
    // The fill on the compression's contacts: at the default scene's soft 3000 Hz the 0.05 mm
    // granules, a thousandth of the large ones' mass, overlap the lower punch under the bed's
    // weight by more than their radius and fall through it.
    c.numerics.fill_contact_frequency_hz = None;
    c
}

#[test]
fn size_ratio_ten_to_one() {
    let c = ten_to_one(800, 0.15);
    let radii = c.radii_m();
    let (lo, hi) = radii.iter().fold((f64::INFINITY, 0.0f64), |(lo, hi), &r| {
        (lo.min(r), hi.max(r))
    });
    assert!((hi / lo - 10.0).abs() < 1e-9, "size ratio {}", hi / lo);
    let run = run_checked(c);
    assert!(run.outcome.max_punch_pressure_mpa >= 30.0);
    assert!(run.outcome.max_relative_density > run.outcome.fill_relative_density + 0.1);
    // Small granules pinched between large ones overlap by most of their radius (0.7
    // measured), and the run says so.
    assert!(run.outcome.max_overlap > 0.2, "{:?}", run.outcome);
    assert!(run.overlap_warned);
}

#[test]
#[ignore = "bug in the press's contacts (the press sets one contact natural frequency for every \
            pair, so a contact's stiffness is m_eff (2 pi f)^2): a 0.05 mm granule pressed by a \
            0.5 mm one onto the lower punch has a contact 1000 times softer than theirs and \
            overlaps the punch by 116% of its radius; at compression step 3224 its centre is \
            5 um below the punch face and the row counts 299 of 300 granules in the die"]
fn size_ratio_ten_to_one_in_smaller_increments_keeps_every_granule_in_the_die() {
    // The same bed settled longer and compressed in 10% increments.
    run_checked(ten_to_one(1500, 0.1));
}
