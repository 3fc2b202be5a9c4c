//! The material and the law's time scales at their extremes.

use super::*;

// ---------------------------------------------------------------------------------------
// The material at its extremes.
// ---------------------------------------------------------------------------------------

#[test]
fn alpha_min_near_zero() {
    // Granules at 1% of the solid density shrink to 17% of their radius at alpha = 1
    // (beta = 0.391 for phi_jam 0.45): 30% increments keep the stroke to a few thousand steps.
    let mut c = small();
    c.material.alpha_min = 0.01;
    c.compression.increment_strain = 0.3;
    let run = run_checked(c);
    let o = &run.outcome;
    assert!(o.max_punch_pressure_mpa >= 30.0, "{o:?}");
    // the compact densifies many times over (fill 0.005 -> 0.08, measured)
    assert!(
        o.max_relative_density > 4.0 * o.fill_relative_density,
        "{o:?}"
    );
    // the most loaded granules compact tens of times over (to 0.37, measured at 30 MPa)
    let max_alpha = run.granules.iter().map(|g| g.alpha).fold(0.0, f64::max);
    assert!(max_alpha > 20.0 * 0.01, "max alpha {max_alpha} {o:?}");
}

#[test]
fn alpha_min_near_one() {
    // beta = 26.8 for alpha_min 0.99 (phi_jam 0.45): the radius is very sensitive to alpha,
    // which has only 1% to go, and shrinks to 76% of r0 at alpha = 1: the stroke reaches the
    // density target (0.95) before the pressure target, and ends on it (a stroke that ran an
    // increment past its target would read D 1.05 at 12 MPa: balls smaller than their
    // solid's volume sphere, as the mapping intends, pack past D = 1).
    let mut c = small();
    c.material.alpha_min = 0.99;
    let target_density = c.compression.target_relative_density;
    let run = run_checked(c);
    let o = &run.outcome;
    assert!(
        o.max_punch_pressure_mpa >= 30.0 || o.max_relative_density >= target_density - F32_D,
        "{o:?}"
    );
    assert!(
        o.max_relative_density > o.fill_relative_density + 0.1,
        "{o:?}"
    );
}

#[test]
fn incompressible_granules_never_change() {
    let mut c = small();
    c.material.compressibility = 0.0;
    let run = run_checked(c);
    // c0 = 0: every branch's increment is 0, so alpha and the radius stay exactly as
    // registered, however high the load (here far past the target: a rigid bed).
    for g in &run.granules {
        assert_eq!(g.alpha, 0.5, "{g:?}");
        assert_eq!(g.radius, g.initial_radius, "{g:?}");
    }
    let o = &run.outcome;
    assert!(o.max_punch_pressure_mpa >= 30.0, "{o:?}");
    // only the contacts' overlap densifies the compact
    assert!(
        o.max_relative_density < o.fill_relative_density + 0.1,
        "{o:?}"
    );
}

#[test]
fn extremely_compressible_granules_reach_full_density_and_carry_rising_load() {
    // c0 = 1e4 without hardening: alpha jumps to 1 at a dimensionless pressure of 5e-5
    // (0.4 MPa); the fully compacted granules then carry a load that keeps rising.
    let mut c = small();
    c.material.compressibility = 1e4;
    c.settings.use_hardening = Hardening::No;
    c.compression.target_pressure_mpa = 200.0;
    // The stroke ends on the pressure target, not on the default density target (0.95),
    // which the rigid bed meets at 180-190 MPa.
    c.compression.target_relative_density = 0.98;
    let run = run_checked(c);
    let loading = converged(&run.rows);
    let curve: Vec<(f64, f64)> = loading
        .iter()
        .map(|r| (r.punch_pressure_mpa, r.max_alpha))
        .collect();
    let first_full = loading
        .iter()
        .position(|r| r.max_alpha == 1.0)
        .expect("some granule reaches alpha = 1");
    let p_full = loading[first_full].punch_pressure_mpa;
    let p_end = loading.last().unwrap().punch_pressure_mpa;
    assert!(
        p_end > p_full && p_end >= 200.0,
        "load after full compaction: {p_full} -> {p_end} MPa; (pressure, max alpha): {curve:?}"
    );
    // Fully compacted granules stay so under the rising load, to the elastic branch's give:
    // with elastic dilation on, a granule whose pressure dips by dp dilates by d c dp, and
    // at d c = 0.05 x 1e4 = 500 a force chain's flicker of 1e-8 Y reads 5e-6 (measured:
    // 0.999997 at one held point).
    for r in &loading[first_full..] {
        assert!(
            r.max_alpha >= 1.0 - 1e-5,
            "step {}: max alpha {}",
            r.step,
            r.max_alpha
        );
    }
    assert!(run.outcome.max_relative_density > run.outcome.fill_relative_density + 0.2);
}

#[test]
fn hardening_coefficient_zero_is_no_hardening() {
    // Base hardening with h = 0 computes c0 (1 - 0 omega) = c0 exactly: the run is the run
    // without hardening, to the bit.
    let mut base = small();
    base.settings.use_hardening = Hardening::Base;
    base.material.hardening = Some(0.0);
    let mut none = small();
    none.settings.use_hardening = Hardening::No;
    let (base, none) = (run_checked(base), run_checked(none));
    assert!(base.rows == none.rows, "h = 0 differs from no hardening");
    assert!(base.outcome.max_punch_pressure_mpa >= 30.0);
}

#[test]
fn largest_hardening_coefficients() {
    // The exponent model's largest h, 1: c falls from c0 to 1 as omega goes to 1.
    let mut c = small();
    c.settings.use_hardening = Hardening::Exponent;
    c.material.hardening = Some(1.0);
    let run = run_checked(c);
    assert!(
        run.outcome.max_punch_pressure_mpa >= 30.0,
        "{:?}",
        run.outcome
    );
    assert!(run.outcome.max_relative_density > run.outcome.fill_relative_density + 0.1);

    // The exponential model takes any finite h: with f64::MAX, c = c0 / e at omega = 0 and
    // exp(-inf) = 0 as soon as a granule has compacted at all, so alpha barely moves.
    let mut c = small();
    c.settings.use_hardening = Hardening::Exponential;
    c.material.hardening = Some(f64::MAX);
    let run = run_checked(c);
    assert!(run.outcome.max_punch_pressure_mpa >= 30.0);
    let max_alpha = run.granules.iter().map(|g| g.alpha).fold(0.0, f64::max);
    assert!(max_alpha < 0.51, "max alpha {max_alpha}");

    // Just past the base and exponent models' range.
    for model in [Hardening::Base, Hardening::Exponent] {
        let mut c = small();
        c.settings.use_hardening = model;
        c.material.hardening = Some(1.0f64.next_up());
        assert_refused(c, "material.hardening", 1.0f64.next_up(), "[0, 1]");
    }
    let mut c = small();
    c.settings.use_hardening = Hardening::Exponential;
    c.material.hardening = Some(f64::INFINITY);
    assert_refused(c, "material.hardening", f64::INFINITY, "[0, inf)");
}

#[test]
fn compression_exponent_tiny_and_huge() {
    // Base hardening, non-linear, h = 1: c = c0 (1 - omega^n).
    // n = 5e-324: omega^n is 0 at omega = 0 and 1 for any omega > 0, so a granule compacts
    // once and then never again.
    let mut c = small();
    c.settings.non_linear = true;
    c.material.compression_exponent = Some(5e-324);
    let run = run_checked(c);
    assert!(run.outcome.max_punch_pressure_mpa >= 30.0);
    let max_alpha = run.granules.iter().map(|g| g.alpha).fold(0.0, f64::max);
    assert!(max_alpha < 0.51, "max alpha {max_alpha}");

    // n = 1e300: omega^n underflows to 0 below omega = 1, so c = c0: no hardening.
    let mut c = small();
    c.settings.non_linear = true;
    c.material.compression_exponent = Some(1e300);
    let run = run_checked(c);
    assert!(run.outcome.max_punch_pressure_mpa >= 30.0);
    assert!(run.outcome.max_relative_density > run.outcome.fill_relative_density + 0.1);

    for n in [0.0, f64::INFINITY] {
        let mut c = small();
        c.settings.non_linear = true;
        c.material.compression_exponent = Some(n);
        assert_refused(c, "material.compression_exponent", n, "(0, inf)");
    }
}

// ---------------------------------------------------------------------------------------
// The law's time scales.
// ---------------------------------------------------------------------------------------

#[test]
fn relaxation_and_averaging_times_zero() {
    // The scene's own settings have both times 0 (instant relaxation, no averaging); with
    // slow_compression on, a zero relaxation time still means an unbounded rate, so the run is
    // the same to the bit.
    let base = small();
    assert_eq!(base.settings.alpha_relaxation_time, 0.0);
    assert_eq!(base.settings.pressure_avg_time, 0.0);
    let mut slow = base.clone();
    slow.settings.slow_compression = true;
    let (base, slow) = (run_checked(base), run_checked(slow));
    assert!(
        base.rows == slow.rows,
        "slow compression with tau = 0 differs"
    );
    let loading = converged(&base.rows);
    for w in loading.windows(2) {
        assert!(w[1].relative_density > w[0].relative_density);
    }
    assert!(base.outcome.max_punch_pressure_mpa >= 30.0);
    assert!(base.outcome.elastic_recovery_percent.unwrap() > 0.0);
}

#[test]
fn relaxation_time_far_longer_than_the_run() {
    // With slow_compression alpha moves by at most dt / tau per step: over the whole run
    // (about 3,000 steps of 1e-4 s) that is 3e-7 of alpha.
    let mut c = small();
    c.settings.alpha_relaxation_time = 1e6;
    c.settings.slow_compression = true;
    let run = run_checked(c);
    let bound = run.law_steps as f64 * run.config.numerics.dt_s / 1e6;
    for g in &run.granules {
        assert!(
            // (plus the round-off of adding ~1e-10 to 0.5 once per step)
            g.alpha - 0.5 <= bound + 1e-13,
            "alpha {} moved more than {bound}",
            g.alpha
        );
    }
    assert!(
        run.granules.iter().any(|g| g.alpha_target > 0.6),
        "targets still follow the load"
    );
    assert!(run.outcome.max_punch_pressure_mpa >= 30.0);
}

#[test]
fn pressure_average_far_longer_than_the_run() {
    // w = dt / tau = 1e-10: after k steps the average is at most k w max|p_this|.
    let mut c = small();
    c.settings.pressure_avg_time = 1e6;
    let run = run_checked(c);
    let w = run.config.numerics.dt_s / 1e6;
    let bound = run.law_steps as f64 * w * run.max_abs_p_this;
    for g in &run.granules {
        assert!(
            g.pressure.average.abs() <= bound * (1.0 + 1e-9),
            "average {} above {bound}",
            g.pressure.average
        );
        assert!(g.alpha < 0.5 + 1e-3, "alpha {}", g.alpha);
    }
    assert!(run.max_abs_p_this > 0.0);
    assert!(run.outcome.max_punch_pressure_mpa >= 30.0);

    let mut c = small();
    c.settings.pressure_avg_time = f64::INFINITY;
    assert_refused(c, "settings.pressure_avg_time", f64::INFINITY, "[0, inf)");
    let mut c = small();
    c.settings.alpha_relaxation_time = -5e-324;
    assert_refused(c, "settings.alpha_relaxation_time", -5e-324, "[0, inf)");
}
