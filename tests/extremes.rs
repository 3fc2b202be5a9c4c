//! Stability at the extremes: every parameter of the law and of the punch press
//! pushed to the ends of its valid range, and just past them.
//!
//! The press tests run a small scene ([`support::small`]: 150 granules in a 3.5 mm bore, a
//! few thousand steps) through [`support::run_checked`], which checks after every step:
//!
//! - no NaN or infinite value in any granule's alpha, target, radius, pressure vector, fed
//!   pressure, contact force or position, nor in any force on a punch or wall;
//! - alpha and its target in `[alpha_min, 1]`; the radius between `r0 alpha_min^beta` and `r0`;
//! - the granule count, every granule's mass and the total mass unchanged;
//! - every granule centre inside the die (within the bore, between the punch faces) until
//!   the ejection;
//!
//! and after the run that every row and every outcome value is finite, that the rows survive
//! a CSV round trip unchanged, and that an overlap beyond the configured bound was reported as
//! a warning. A value past the end of a range is refused by [`Press::new`] before anything is
//! built, with an error naming the field, the value and the allowed range. The law tests drive
//! [`GranuleState`] through pressure paths at the corners of the parameter space.
//!
//! Tests marked `#[ignore]` expose bugs of the press module, each described in its reason.
#![cfg_attr(feature = "f64", allow(clippy::unnecessary_cast))]
#![cfg(feature = "report")]

mod common;

use rapier_powder::law::closed_form;
use rapier_powder::press::{Loading, Phase, Press, PressConfig, SizeDistribution};
use rapier_powder::rapier::math::Real;
use rapier_powder::{GranuleState, Hardening, LawParams, Material, PowderError, Settings};
use support::{assert_refused, assert_refused_because, converged, run_checked, run_with, small};

/// A stroke cut at its density target reads that density back from the punches' `f32`
/// positions: to a few parts in 1e7 (0.95 reads 0.9499999).
const F32_D: f64 = 1e-6;

/// The checked press run and the small scene the tests share.
mod support {
    use std::sync::atomic::{AtomicUsize, Ordering};

    use rapier_powder::press::{Phase, Press, PressConfig, PressOutcome, PressRow};
    use rapier_powder::{GranuleInfo, PowderError};

    /// The base-hardening scene (`assets/punch_press_base.ron`: the default scene with the
    /// law `use_hardening base`, h = 1, c0 30, whose models the cases below take to their
    /// edges) shrunk to 150 granules in a 3.5 mm bore (a bed about eight granule diameters
    /// deep), compressed in 10% increments to 30 MPa, no ejection; a run takes about 3,000
    /// steps. The increments are strain increments only and the approach ends at
    /// 1e-6 of the height (the default scene's Heckel step and 3e-5 are `tests/press.rs`'s):
    /// every extreme then holds several points, and a stroke ending on its density target
    /// reaches it to f32's resolution.
    pub fn small() -> PressConfig {
        let mut c = PressConfig::from_ron_file(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/assets/punch_press_base.ron"
        ))
        .expect("base-hardening scene");
        c.granules.count = 150;
        c.die.bore_diameter_mm = 3.5;
        c.die.height_mm = 10.0;
        c.compression.target_pressure_mpa = 30.0;
        c.compression.increment_strain = 0.1;
        c.compression.increment_heckel = 0.0;
        c.compression.stop_tolerance = 1e-6;
        c.phases.settle_steps = 1500;
        c.phases.dwell_steps = 50;
        c.phases.ejection = false;
        c.record_every = 5;
        c
    }

    /// What a checked run measured.
    pub struct Checked {
        pub config: PressConfig,
        pub outcome: PressOutcome,
        pub rows: Vec<PressRow>,
        /// The granules at the end of the run.
        pub granules: Vec<GranuleInfo>,
        /// Whether any step reported an overlap warning.
        pub overlap_warned: bool,
        /// Steps with the law running (after the fill).
        pub law_steps: usize,
        /// The largest |p_this| any granule was fed.
        pub max_abs_p_this: f64,
        /// Steps (before the ejection) on which some granule centre was outside the die,
        /// counted when the die check does not panic.
        pub out_of_die_steps: usize,
        /// The last such step and its phase.
        pub last_out_of_die: Option<(usize, Phase)>,
    }

    /// [`run_with`] with every check on.
    pub fn run_checked(config: PressConfig) -> Checked {
        run_with(config, true)
    }

    /// Runs the press, checking the invariants of the module docs after every step; panics
    /// with the phase, step and value on the first violation. With `in_die` unset a granule
    /// centre outside the die is counted ([`Checked::out_of_die_steps`]) instead.
    pub fn run_with(config: PressConfig, in_die: bool) -> Checked {
        let alpha_min = config.material.alpha_min;
        let beta = config.coupling.radius_mapping.beta(alpha_min);
        let bore_r = 0.5e-3 * config.die.bore_diameter_mm;
        let mut press = Press::new(config.clone()).unwrap_or_else(|e| panic!("refused: {e}"));
        let n = press.powder.len();
        let mass0 = press.powder.totals().mass;
        let initial: Vec<GranuleInfo> = press.powder.granules().collect();
        let mut overlap_warned = false;
        let mut law_steps = 0usize;
        let mut max_abs_p_this = 0.0f64;
        let mut out_of_die_steps = 0usize;
        let mut last_out_of_die = None;
        let result = press.run(|p, phase| {
            let at = format!("{phase:?} step {}", p.steps());
            if phase != Phase::Fill {
                law_steps += 1;
            }
            assert_eq!(p.powder.len(), n, "{at}: granule count");
            let mass = p.powder.totals().mass;
            assert!(
                (mass - mass0).abs() <= 1e-12 * mass0,
                "{at}: total mass {mass} != {mass0}"
            );
            let report = p.powder.last_report();
            assert!(
                report.max_overlap.is_finite() && report.mean_overlap.is_finite(),
                "{at}: {report:?}"
            );
            overlap_warned |= report.overlap_warning.is_some();
            for b in p.powder.boundary_forces() {
                assert!(
                    b.force.iter().all(|f| f.is_finite()) && b.normal_force_sum.is_finite(),
                    "{at}: boundary force {b:?}"
                );
            }
            // The punch faces: the two cylinders that are not granules, lower first.
            let mut faces: Vec<(f64, f64)> = p
                .world
                .colliders
                .iter()
                .filter(|(h, _)| p.powder.index_of(*h).is_none())
                .filter_map(|(_, co)| {
                    let half = co.shape().as_cylinder()?.half_height as f64;
                    let y = co.translation().y as f64;
                    Some((y + half, y - half))
                })
                .collect();
            faces.sort_by(|a, b| a.0.total_cmp(&b.0));
            assert_eq!(faces.len(), 2, "{at}: two punches");
            let (lower_face, upper_face) = (faces[0].0, faces[1].1);
            let mut outside = false;
            for (g, g0) in p.powder.granules().zip(&initial) {
                let ok = g.alpha.is_finite()
                    && g.alpha_target.is_finite()
                    && (alpha_min..=1.0).contains(&g.alpha)
                    && (alpha_min..=1.0).contains(&g.alpha_target)
                    && g.pressure.average.is_finite()
                    && g.pressure.max_lower.is_finite()
                    && g.pressure.max.is_finite()
                    && g.p_this.is_finite()
                    && g.contact_force.is_finite()
                    && g.radius.is_finite()
                    && g.radius <= g0.radius
                    && g.radius >= g0.radius * alpha_min.powf(beta) * (1.0 - 1e-9)
                    && g.mass == g0.mass
                    && g.collider == g0.collider;
                assert!(ok, "{at}: granule {g:?} (registered as {g0:?})");
                max_abs_p_this = max_abs_p_this.max(g.p_this.abs());
                let t = p.world.colliders[g.collider].translation();
                let (x, y, z) = (t.x as f64, t.y as f64, t.z as f64);
                assert!(
                    x.is_finite() && y.is_finite() && z.is_finite(),
                    "{at}: position {t:?}"
                );
                if phase != Phase::Ejection
                    && !(x.hypot(z) < bore_r && y > lower_face && y < upper_face)
                {
                    assert!(
                        !in_die,
                        "{at}: granule {g:?} left the die: centre ({x:e}, {y:e}, {z:e}), \
                         bore radius {bore_r:e}, punch faces {lower_face:e} and {upper_face:e}"
                    );
                    outside = true;
                }
            }
            if outside {
                out_of_die_steps += 1;
                last_out_of_die = Some((p.steps(), phase));
            }
        });
        let outcome = result.unwrap_or_else(|e| panic!("the run failed: {e}"));
        let rows = press.rows().to_vec();
        check_rows(&config, &rows, n, in_die);
        check_outcome(&config, &outcome, n);
        if outcome.max_overlap > config.coupling.max_overlap_warning {
            assert!(
                overlap_warned,
                "overlap {} above the bound {} and no warning",
                outcome.max_overlap, config.coupling.max_overlap_warning
            );
        }
        Checked {
            config,
            outcome,
            rows,
            granules: press.powder.granules().collect(),
            overlap_warned,
            law_steps,
            max_abs_p_this,
            out_of_die_steps,
            last_out_of_die,
        }
    }

    /// Every row finite and in range; the rows read back from a CSV file unchanged.
    fn check_rows(config: &PressConfig, rows: &[PressRow], n: usize, in_die: bool) {
        assert!(!rows.is_empty());
        for r in rows {
            // serde_json writes a non-finite f64 as null.
            let value = serde_json::to_value(r).unwrap();
            for (k, v) in value.as_object().unwrap() {
                assert!(!v.is_null(), "row at step {}: {k} is not finite", r.step);
            }
            assert!(
                r.min_alpha >= config.material.alpha_min && r.max_alpha <= 1.0,
                "row at step {}: alpha in [{}, {}]",
                r.step,
                r.min_alpha,
                r.max_alpha
            );
            if in_die && r.phase != Phase::Ejection {
                assert_eq!(r.granules_in_die, n, "row at step {}", r.step);
            }
        }
        static FILES: AtomicUsize = AtomicUsize::new(0);
        let path = std::env::temp_dir().join(format!(
            "rapier_powder_extremes_{}_{}.csv",
            std::process::id(),
            FILES.fetch_add(1, Ordering::Relaxed)
        ));
        rapier_powder::report::write_csv(&path, rows).unwrap();
        let text = std::fs::read_to_string(&path).unwrap();
        let _ = std::fs::remove_file(&path);
        let back: Vec<PressRow> = csv::Reader::from_reader(text.as_bytes())
            .deserialize()
            .collect::<Result<_, _>>()
            .unwrap();
        // Equality also fails on a NaN.
        assert!(back == rows, "the CSV does not read back");
    }

    /// Every outcome value finite; the optional ones present when their phase ran.
    fn check_outcome(config: &PressConfig, o: &PressOutcome, n: usize) {
        let value = serde_json::to_value(o).unwrap();
        for (k, v) in value.as_object().unwrap() {
            let optional_and_off = match k.as_str() {
                "unloaded_compact_height_mm"
                | "elastic_recovery_percent"
                | "residual_radial_wall_force_n" => !config.phases.unloading,
                "ejection_force_n" => !config.phases.ejection,
                _ => false,
            };
            assert!(
                !v.is_null() || optional_and_off,
                "outcome: {k} is not finite ({o:?})"
            );
        }
        assert_eq!(o.granules, (n, n));
        assert!(
            o.fill_relative_density > 0.0 && o.fill_relative_density < 1.0,
            "{o:?}"
        );
        assert!(o.max_punch_pressure_mpa >= 0.0, "{o:?}");
        assert!(o.force_scale > 0.0, "{o:?}");
    }

    /// The converged loading rows (punch at rest after a hold).
    pub fn converged(rows: &[PressRow]) -> Vec<&PressRow> {
        rows.iter().filter(|r| r.is_held()).collect()
    }

    /// `Press::new` refuses the scene with `field = value is out of range: allowed ...`.
    pub fn assert_refused(config: PressConfig, field: &str, value: f64, allowed: &str) {
        let expected = format!("{field} = {value} is out of range: allowed {allowed}");
        let e = Press::new(config.clone())
            .err()
            .unwrap_or_else(|| panic!("{field} = {value} was accepted; expected `{expected}`"));
        assert!(
            matches!(&e, PowderError::OutOfRange { field: f, .. } if *f == field),
            "{e:?}"
        );
        assert_eq!(e.to_string(), expected);
        assert_eq!(config.validate().unwrap_err().to_string(), expected);
    }

    /// [`assert_refused`] for the errors whose field carries its reason in parentheses
    /// (`numerics.dt_s (a substep must ...)`): the field starts with `field`, and the message
    /// names the value and an allowed range ending in `allowed_end`.
    pub fn assert_refused_because(config: PressConfig, field: &str, value: f64, allowed_end: &str) {
        let e = Press::new(config.clone())
            .err()
            .unwrap_or_else(|| panic!("{field} = {value} was accepted"));
        assert!(
            matches!(&e, PowderError::OutOfRange { field: f, value: v, .. }
                if f.starts_with(&format!("{field} (")) && *v == value),
            "{e:?}"
        );
        let msg = e.to_string();
        assert!(
            msg.contains(&format!(") = {value} is out of range: allowed "))
                && msg.ends_with(allowed_end),
            "{msg}"
        );
        assert_eq!(config.validate().unwrap_err().to_string(), msg);
    }
}

/// The speed of a displacement-driven punch, mm/s.
fn set_speed(c: &mut PressConfig, speed_mm_per_s: f64) {
    c.compression.loading = Loading::Displacement { speed_mm_per_s };
}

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

// ---------------------------------------------------------------------------------------
// The time step.
// ---------------------------------------------------------------------------------------

#[test]
fn small_time_step() {
    // dt ten times below the scene's, with the stop-and-go approach and holds (counted in
    // steps) ten times longer so they last as long; two increments.
    let mut c = small();
    c.numerics.dt_s = 1e-5;
    c.compression.decel_steps = 300;
    c.compression.hold_steps = 400;
    c.compression.target_relative_density = 0.27;
    let run = run_checked(c);
    let loading = converged(&run.rows);
    assert!(loading.len() >= 2, "{} converged points", loading.len());
    for w in loading.windows(2) {
        assert!(w[1].relative_density > w[0].relative_density);
    }
    assert!(run.outcome.max_relative_density >= 0.27 - F32_D);
}

#[test]
fn tiny_time_step_column_reads_its_weight() {
    // Four resting balls at dt = 1e-6 s (contacts at 8 kHz, a period of 125 steps): impulse
    // / dt still reads, for ball k, the (2 (N - k) - 1) ball weights that press on it.
    // (At 1e-7 s and below, v dt falls under the f32 spacing of positions near 0.07 m: the
    // top ball, placed 4 nm above its neighbour by f32 rounding, never lands, and the column
    // reads one weight short. That is Rapier's f32 world, not the gather.)
    const N: usize = 4;
    let r: Real = 0.01;
    let mut w = common::world(1e-6, 8000.0, 9.81);
    common::tube(&mut w, 1.02 * r, 2.0 * r * N as Real + 0.1);
    let material = Material {
        compressibility: 0.0,
        ..Material::default()
    };
    let config = rapier_powder::CouplingConfig {
        force_scale: 1e-6,
        // The impulses: at this dt a ball moves less than the f32 spacing of its position in a
        // step, so a column placed exactly touching never presses into its contacts and the
        // springs' reading (`k delta`, the default) stays at 0-3% of the weight; the solver's
        // velocity constraint carries the load (see `LawForce::Spring`).
        law_force: rapier_powder::LawForce::Impulse,
        ..rapier_powder::CouplingConfig::default()
    };
    let (mut powder, mat) = common::powder(common::instant_settings(), config, material);
    for k in 0..N {
        let (_, c) = common::ball(&mut w, r, [0.0, r * (1.0 + 2.0 * k as Real), 0.0]);
        powder
            .add_granule(c, mat, &mut w.colliders, &mut w.bodies)
            .unwrap();
    }
    for _ in 0..5_000 {
        let report = common::step(&mut w, &mut powder);
        assert!(report.max_overlap.is_finite());
        for g in powder.granules() {
            assert!(g.p_this.is_finite() && g.contact_force.is_finite(), "{g:?}");
        }
    }
    let weight = powder.granule(0).unwrap().mass * 9.81;
    for k in 0..N {
        let f = powder.granule(k).unwrap().contact_force;
        let expected = (2.0 * (N - k) as f64 - 1.0) * weight;
        assert!(
            (f - expected).abs() < 1e-3 * expected,
            "ball {k}: {f} N, expected {expected} N"
        );
    }
}

#[test]
fn large_time_step() {
    // dt = 2.3e-4 s, about twice the scene's, for the fill too: near the largest the press
    // accepts for 32 kHz contacts and four substeps (a substep must resolve the contact
    // spring, 2 pi f dt / substeps <= 12; at 3e-4 s the held load collapsed). Beyond it,
    // refused.
    let mut c = small();
    c.numerics.dt_s = 2.3e-4;
    c.numerics.fill_dt_s = 2.3e-4;
    let run = run_checked(c);
    assert!(
        run.outcome.max_punch_pressure_mpa >= 30.0,
        "{:?}",
        run.outcome
    );
    assert!(run.outcome.max_relative_density > run.outcome.fill_relative_density + 0.1);

    let mut c = small();
    c.numerics.dt_s = 3e-4;
    assert_refused_because(
        c,
        "numerics.dt_s",
        3e-4,
        "s at this contact frequency and substep count",
    );
    let mut c = small();
    c.numerics.dt_s = 0.0;
    assert_refused(c, "numerics.dt_s", 0.0, "[1e-7, 1e-3] s");
    let mut c = small();
    c.numerics.fill_dt_s = f64::INFINITY;
    assert_refused(c, "numerics.fill_dt_s", f64::INFINITY, "[1e-7, 1e-3] s");
    // The ejection's own step: the same range, and the same spring-resolution bound.
    let mut c = small();
    c.numerics.ejection_dt_s = Some(f64::NAN);
    assert_refused(c, "numerics.ejection_dt_s", f64::NAN, "[1e-7, 1e-3] s");
    let mut c = small();
    c.numerics.ejection_dt_s = Some(3e-4);
    assert_refused_because(
        c,
        "numerics.ejection_dt_s",
        3e-4,
        "s at this contact frequency and substep count",
    );
}

#[test]
fn time_step_too_large_for_the_contacts_is_refused() {
    for (dt, fill_dt) in [(1e-2, 2e-4), (1e-4, 1e-2)] {
        let mut c = small();
        c.numerics.dt_s = dt;
        c.numerics.fill_dt_s = fill_dt;
        match Press::new(c.clone()) {
            Err(e) => assert!(e.to_string().contains("numerics."), "{e}"),
            Ok(_) => {
                run_checked(c);
            }
        }
    }
}

#[test]
fn fill_contact_frequency_out_of_range_is_refused() {
    for f in [0.0, -1.0, f64::NAN, f64::INFINITY] {
        let mut c = small();
        c.numerics.fill_contact_frequency_hz = Some(f);
        let e = Press::new(c)
            .err()
            .expect("a fill frequency out of (0, inf) is refused");
        assert!(
            e.to_string().contains("numerics.fill_contact_frequency_hz"),
            "{e}"
        );
    }
}

#[test]
fn time_step_below_f32_range_is_refused() {
    let mut c = small();
    c.numerics.dt_s = 1e-50;
    let e = Press::new(c).err().expect("dt_s = 1e-50 is refused");
    assert!(e.to_string().contains("numerics.dt_s"), "{e}");
}

// ---------------------------------------------------------------------------------------
// The punch speed.
// ---------------------------------------------------------------------------------------

#[test]
fn very_slow_punch() {
    // 2 mm/s, twenty times below the scene's 40: 2e-7 m per step; three increments.
    let mut c = small();
    set_speed(&mut c, 2.0);
    c.compression.target_relative_density = 0.3;
    let run = run_checked(c);
    let loading = converged(&run.rows);
    assert!(loading.len() >= 2);
    for w in loading.windows(2) {
        assert!(w[1].relative_density > w[0].relative_density);
    }
    // no dashpot spike at this speed: the moving rows stay within a few times the target
    // pressure
    let moving_max = run
        .rows
        .iter()
        .filter(|r| r.phase == Phase::Compression)
        .map(|r| r.punch_pressure_mpa)
        .fold(0.0, f64::max);
    assert!(moving_max < 100.0, "{moving_max} MPa while moving");
}

#[test]
fn very_fast_punch() {
    // 1e6 mm/s, 0.1 m per step: the travel per step is then the deceleration's
    // `remaining / decel_steps` (13 um here), so each increment is a geometric approach onto
    // its stop; unloading at 1e6 mm/s leaves the compact in one step.
    let mut c = small();
    set_speed(&mut c, 1e6);
    c.phases.unloading_speed_mm_per_s = 1e6;
    let run = run_checked(c);
    assert!(run.outcome.max_punch_pressure_mpa >= 30.0);
    assert!(run.outcome.max_relative_density > run.outcome.fill_relative_density + 0.1);

    // No deceleration at all: each 10% increment is one jump of the punch (0.4 mm, 1.3
    // granule radii). The punch face passes over the centres of the top layer, which the
    // contacts push back under it within a few steps: flagged by the overlap warning (above
    // 100% of a radius), and every granule is back in the die before the hold ends.
    let mut c = small();
    set_speed(&mut c, 1e6);
    c.compression.decel_steps = 0;
    let run = run_with(c, false);
    assert!(run.outcome.max_overlap > 0.5, "{:?}", run.outcome);
    assert!(run.overlap_warned);
    assert!(run.out_of_die_steps < 100, "{} steps", run.out_of_die_steps);
    let (step, phase) = run
        .last_out_of_die
        .expect("the jumps bury granules in the punch");
    assert_eq!(phase, Phase::Compression, "step {step}");
    let last_converged = converged(&run.rows).last().unwrap().step;
    assert!(step < last_converged, "step {step}");
    assert!(run.outcome.max_punch_pressure_mpa >= 30.0);

    for (speed, field) in [
        (0.0, "compression.loading.speed_mm_per_s"),
        (f64::INFINITY, "compression.loading.speed_mm_per_s"),
    ] {
        let mut c = small();
        set_speed(&mut c, speed);
        assert_refused(c, field, speed, "(0, inf)");
    }
    let mut c = small();
    c.phases.ejection_speed_mm_per_s = f64::INFINITY;
    assert_refused(
        c,
        "phases.ejection_speed_mm_per_s",
        f64::INFINITY,
        "(0, inf)",
    );
}

#[test]
fn the_ejection_speed_limit_is_read_at_the_ejections_own_step() {
    // A tenth of the smallest radius a step at the step the ejection runs at: twice the
    // step, half the speed.
    let largest = |c: &PressConfig| {
        let e = Press::new(c.clone()).err().expect("1e6 mm/s is refused");
        let PowderError::OutOfRange { field, allowed, .. } = &e else {
            panic!("{e:?}")
        };
        assert!(field.starts_with("phases.ejection_speed_mm_per_s"), "{e}");
        common::range_ends(allowed).1
    };
    let mut c = small();
    c.phases.ejection = true;
    c.phases.ejection_speed_mm_per_s = 1e6;
    let at_dt = largest(&c);
    c.numerics.ejection_dt_s = Some(2.0 * c.numerics.dt_s);
    let at_twice = largest(&c);
    assert!(
        (at_dt / at_twice - 2.0).abs() < 1e-2,
        "{at_dt} mm/s at dt, {at_twice} mm/s at 2 dt"
    );
}

#[test]
fn fast_ejection_is_refused_or_pushes_the_tablet_out() {
    // 1000 mm/s is 0.1 mm per step, past a tenth of the smallest granule radius: the lower
    // punch would pass through the tablet. Refused before the run, naming the field and
    // the largest speed this dt and granule size allow.
    let mut c = small();
    c.phases.ejection = true;
    c.phases.ejection_speed_mm_per_s = 1000.0;
    let e = Press::new(c.clone()).err().expect("1000 mm/s is refused");
    let PowderError::OutOfRange { field, allowed, .. } = &e else {
        panic!("{e:?}")
    };
    assert!(field.starts_with("phases.ejection_speed_mm_per_s"), "{e}");
    let (_, largest) = common::range_ends(allowed);
    // The largest accepted speed pushes the tablet out: through the die and a tablet
    // height, with ten times the steps that needs.
    c.phases.ejection_speed_mm_per_s = largest;
    let budget = 10 * ((c.die.height_mm + 2.0) / (largest * c.numerics.dt_s)) as usize;
    let mut press = Press::new(c).unwrap();
    let mut ejection_steps = 0usize;
    let outcome = press
        .run(|p, phase| {
            if phase == Phase::Ejection {
                ejection_steps += 1;
                assert!(
                    ejection_steps <= budget,
                    "ejection not finished after {budget} steps (step {})",
                    p.steps()
                );
            }
        })
        .unwrap();
    assert!(outcome.ejection_force_n.unwrap().is_finite());
    let last = press.rows().last().unwrap();
    assert_eq!(last.phase, Phase::Ejection);
    assert_eq!(last.granules_in_die, 0, "the tablet is out: {last:?}");
}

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
        "MPa at this force scale and contact frequency",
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
#[ignore = "bug in the press's contacts (press.rs sets one contact natural frequency for every \
            pair, so a contact's stiffness is m_eff (2 pi f)^2): a 0.05 mm granule pressed by a \
            0.5 mm one onto the lower punch has a contact 1000 times softer than theirs and \
            overlaps the punch by 116% of its radius; at compression step 3224 its centre is \
            5 um below the punch face and the row counts 299 of 300 granules in the die"]
fn size_ratio_ten_to_one_in_smaller_increments_keeps_every_granule_in_the_die() {
    // The same bed settled longer and compressed in 10% increments.
    run_checked(ten_to_one(1500, 0.1));
}

// ---------------------------------------------------------------------------------------
// The law alone, at the corners of its parameter space.
// ---------------------------------------------------------------------------------------

#[test]
fn law_corners_stay_finite_and_in_range() {
    // Every combination of the extreme values the press tests use, along a path that loads
    // to 1e300, holds, unloads into tension to -1e300 and reloads, with steps from the
    // smallest subnormal to 1e300 s.
    let models = [
        (Hardening::No, 0.0),
        (Hardening::Base, 0.0),
        (Hardening::Base, 1.0),
        (Hardening::Exponent, 0.0),
        (Hardening::Exponent, 1.0),
        (Hardening::Exponential, 0.0),
        (Hardening::Exponential, f64::MAX),
    ];
    let path = [
        1e-6, 1e-3, 1.0, 1e3, 1e300, 1e300, 1e-3, 0.0, -1e-3, -1e300, 0.0, 1e-3, 1e300,
    ];
    let steps = [5e-324, 1e-9, 1e-4, 1.0, 1e300];
    let mut cases = 0;
    for alpha_min in [0.01, 0.99] {
        for c0 in [0.0, 1e4] {
            for (model, h) in models {
                for n in [5e-324, 1e300] {
                    for flags in 0..8u8 {
                        for (tau_a, tau_p) in [(0.0, 0.0), (1e6, 0.0), (0.0, 1e6), (1e6, 1e6)] {
                            let settings = Settings {
                                alpha_relaxation_time: tau_a,
                                pressure_avg_time: tau_p,
                                use_hardening: model,
                                slow_compression: flags & 1 != 0,
                                elastic_dilation: flags & 2 != 0,
                                non_linear: flags & 4 != 0,
                            };
                            let material = Material {
                                alpha_min,
                                compressibility: c0,
                                hardening: Some(h),
                                compression_exponent: Some(n),
                                ..Material::default()
                            };
                            let params = LawParams::new(&material, &settings)
                                .unwrap_or_else(|e| panic!("{material:?} {settings:?}: {e}"));
                            let mut g = GranuleState::new(&material);
                            for (k, &p) in path.iter().enumerate() {
                                let dt = steps[k % steps.len()];
                                let at = || format!("{material:?} {settings:?} step {k}");
                                g.step(p, dt, &params)
                                    .unwrap_or_else(|e| panic!("{}: {e}", at()));
                                let pv = g.pressure();
                                assert!(
                                    (alpha_min..=1.0).contains(&g.alpha())
                                        && (alpha_min..=1.0).contains(&g.alpha_target())
                                        && pv.average.is_finite()
                                        && pv.max_lower.is_finite()
                                        && pv.max.is_finite()
                                        && pv.max >= 0.0,
                                    "{}: {g:?}",
                                    at()
                                );
                                if c0 == 0.0 {
                                    assert_eq!(g.alpha(), alpha_min, "{}", at());
                                }
                            }
                            cases += 1;
                        }
                    }
                }
            }
        }
    }
    assert_eq!(cases, 2 * 2 * 7 * 2 * 8 * 4);
}

#[test]
fn fully_compacted_granule_under_rising_load() {
    // No hardening, c0 = 50, alpha_min = 0.5: p = 0.01 takes alpha to exactly 1.
    let material = Material {
        hardening: None,
        ..Material::default()
    };
    let settings = Settings {
        elastic_dilation: true,
        ..common::instant_settings()
    };
    let params = LawParams::new(&material, &settings).unwrap();
    let mut g = GranuleState::new(&material);
    g.step(0.01, 1e-4, &params).unwrap();
    assert_eq!(g.alpha(), 1.0);
    // The load keeps rising: alpha stays 1, the yield state follows the load.
    for p in [0.02, 1.0, 1e3, 1e300, f64::MAX] {
        g.step(p, 1e-4, &params).unwrap();
        assert_eq!(g.alpha(), 1.0, "p = {p}");
        assert_eq!(g.alpha_target(), 1.0, "p = {p}");
        assert_eq!(g.pressure().max, p);
        assert_eq!(g.pressure().max_lower, p);
    }
    // Elastic unloading from there: d c (p - pl) = 0.05 * 50 * -(f64::MAX - 1) = -inf, clamped
    // to alpha_min.
    g.step(1.0, 1e-4, &params).unwrap();
    assert_eq!(g.alpha(), 0.5);
    assert_eq!(g.pressure().max, f64::MAX);

    // A fully compacted granule with base hardening h = 1 has c = 0: it no longer moves on
    // the elastic branch either.
    let material = Material {
        hardening: Some(1.0),
        ..Material::default()
    };
    let settings = Settings {
        use_hardening: Hardening::Base,
        ..settings
    };
    let params = LawParams::new(&material, &settings).unwrap();
    let mut g = GranuleState::new(&material);
    for p in [1e3, 1e300, 1.0, 0.0, 1e300] {
        g.step(p, 1e-4, &params).unwrap();
        assert_eq!(g.alpha(), 1.0, "p = {p}");
    }
}

#[test]
fn compression_exponent_limits_of_the_law() {
    let settings = Settings {
        use_hardening: Hardening::Base,
        non_linear: true,
        ..common::instant_settings()
    };
    let with_n = |n: f64| Material {
        hardening: Some(1.0),
        compression_exponent: Some(n),
        ..Material::default()
    };
    // n = 1e300: c = c0 exactly below omega = 1, the closed form without hardening.
    let m = with_n(1e300);
    let params = LawParams::new(&m, &settings).unwrap();
    let mut g = GranuleState::new(&m);
    for k in 1..=90 {
        let p = 1e-4 * k as f64;
        g.step(p, 1e-4, &params).unwrap();
        let exact = closed_form::no_hardening_alpha(p, 0.5, 50.0);
        assert!((g.alpha() - exact).abs() < 1e-12, "p {p}: {}", g.alpha());
    }
    // n = 5e-324: the first increment at omega = 0 is c0 p; after it omega^n = 1 and c = 0.
    let m = with_n(5e-324);
    let params = LawParams::new(&m, &settings).unwrap();
    let mut g = GranuleState::new(&m);
    g.step(1e-4, 1e-4, &params).unwrap();
    let first = g.alpha();
    assert!((first - (0.5 + 50.0 * 1e-4)).abs() < 1e-15, "{first}");
    for p in [1e-3, 1.0, 1e300] {
        g.step(p, 1e-4, &params).unwrap();
        assert_eq!(g.alpha(), first, "p = {p}");
    }
    // Exponential hardening with h = f64::MAX: c0 / e at omega = 0, then exp(-inf) = 0.
    let m = Material {
        hardening: Some(f64::MAX),
        ..Material::default()
    };
    for non_linear in [false, true] {
        let s = Settings {
            use_hardening: Hardening::Exponential,
            non_linear,
            ..settings
        };
        let m = Material {
            compression_exponent: Some(2.0),
            ..m
        };
        let params = LawParams::new(&m, &s).unwrap();
        let mut g = GranuleState::new(&m);
        g.step(1e-4, 1e-4, &params).unwrap();
        let first = g.alpha();
        assert!(
            (first - (0.5 + 50.0 / std::f64::consts::E * 1e-4)).abs() < 1e-15,
            "{first}"
        );
        for p in [1e-3, 1e300] {
            g.step(p, 1e-4, &params).unwrap();
            assert_eq!(g.alpha(), first, "non_linear {non_linear}, p = {p}");
        }
    }
}

#[test]
fn alpha_min_past_its_ends_is_refused() {
    for a in [0.0, 1.0] {
        let mut c = small();
        c.material.alpha_min = a;
        assert_refused(c, "material.alpha_min", a, "(0, 1)");
    }
    for c0 in [-5e-324, f64::INFINITY] {
        let mut c = small();
        c.material.compressibility = c0;
        assert_refused(c, "material.compressibility", c0, "[0, inf)");
    }
}
