//! The checked press run and the small scene the tests share.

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
            // A bonded material's tablet phases, after the ejection.
            "intact_mass_fraction" | "out_of_die_recovery_percent" | "tablet" => {
                !(config.phases.ejection && config.material.bonds())
            }
            "tensile_strength_mpa" | "capping_index" => {
                !(config.phases.ejection && config.material.bonds() && config.phases.diametral)
            }
            "bonds_under_load" | "bonds" => !config.material.bonds(),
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
    assert!(o.stiffness_scale > 0.0, "{o:?}");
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
