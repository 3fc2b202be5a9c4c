//! The punch press on a small scene (300 granules): densification, force balance, hardening,
//! elastic recovery, conservation through every phase, and the example end to end.
#![cfg(feature = "report")]
#![cfg_attr(feature = "f64", allow(clippy::unnecessary_cast))]

use rapier_powder::Hardening;
use rapier_powder::press::{
    Loading, Phase, Press, PressConfig, PressOutcome, PressRow, TARGET_PRESSURE_AIM,
};

/// The base-hardening scene (`assets/punch_press_base.ron`: the default scene's die, fill,
/// contacts and phases with a Heckel law per granule, `use_hardening base`, at 1e-4 s and 20
/// mm/s) with 300 granules and a short stroke to 60 MPa. The figures these tests quote were
/// measured on it; the default (MCC) scene's curve is `tests/convergence.rs`'s.
fn small() -> PressConfig {
    let mut c =
        PressConfig::from_ron_file("assets/punch_press_base.ron").expect("base-hardening scene");
    c.granules.count = 300;
    // A 5 mm bore keeps 300 granules a bed about ten diameters deep.
    c.die.bore_diameter_mm = 5.0;
    // The die's surfaces at the nominal die: the bounds below were measured on it (with the
    // default layer the f64 build reads the ejection ratio 1.5 and no hardening excess at
    // D 0.4); `the_die_surfaces_stand_the_excluded_layer_outside_the_nominal_die` sets its own.
    c.die.excluded_layer_radii = 0.0;
    c.die.height_mm = 12.0;
    c.compression.target_pressure_mpa = 60.0;
    c.compression.increment_strain = 0.08;
    // Half the default scene's Heckel step, so that the short stroke holds five or more
    // points (at 0.2 the f64 build held three before 60 MPa).
    c.compression.increment_heckel = 0.1;
    c.phases.dwell_steps = 150;
    c.phases.ejection = false;
    c.record_every = 1;
    c
}

fn run(config: PressConfig) -> (PressOutcome, Vec<PressRow>, Press) {
    let mut press = Press::new(config).expect("scene builds");
    let n = press.powder.len();
    let mass = press.powder.totals().mass;
    let outcome = press
        .run(|p, phase| {
            // Mass and granule count hold at every step of every phase.
            assert_eq!(p.powder.len(), n, "granule lost in {phase:?}");
            assert_eq!(p.powder.totals().mass, mass, "mass changed in {phase:?}");
        })
        .expect("run");
    let rows = press.rows().to_vec();
    (outcome, rows, press)
}

fn converged_loading(rows: &[PressRow]) -> Vec<&PressRow> {
    rows.iter().filter(|r| r.is_held()).collect()
}

/// What every compaction to 60 MPa must show, whatever the scene's law: the held points
/// densify monotonically from the fill (mean alpha with them), no granule leaves the die
/// before ejection, the loads balance at the end of the dwell (upper = lower + wall friction,
/// within 2%), the frictional wall carries load while the punch moves, and the tablet
/// recovers on unloading (elastic dilation on).
fn densifies_balances_and_recovers_on(outcome: &PressOutcome, rows: &[PressRow]) {
    // Densification: the converged loading points rise monotonically from the fill value.
    let loading = converged_loading(rows);
    assert!(loading.len() >= 4, "{} converged points", loading.len());
    for w in loading.windows(2) {
        assert!(w[1].relative_density > w[0].relative_density);
        assert!(w[1].mean_alpha >= w[0].mean_alpha);
    }
    let last = loading.last().unwrap();
    assert!(last.relative_density > outcome.fill_relative_density + 0.1);
    assert!(last.mean_alpha > 0.55);
    assert!(outcome.max_punch_pressure_mpa >= 60.0);

    // No granule leaves the die before ejection.
    for r in rows {
        assert_eq!(
            r.granules_in_die, 300,
            "a granule left the die at step {}",
            r.step
        );
    }

    // Force balance at the end of the dwell: the upper punch's load goes to the lower punch
    // and, by wall friction, to the die wall. The sum of the three, over the upper force, is
    // the unbalanced part (bed weight at scale s, dashpot residue): within 2%.
    let end = rows
        .iter()
        .rfind(|r| r.phase == Phase::Dwell)
        .expect("dwell rows");
    eprintln!(
        "end of dwell: upper {:.2} N, lower {:.2} N, wall friction {:.2} N",
        end.upper_force_n, end.lower_force_n, end.wall_friction_n
    );
    let residual =
        (end.upper_force_n - end.lower_force_n - end.wall_friction_n) / end.upper_force_n;
    assert!(residual.abs() < 0.02, "force balance residual {residual}");
    // While the punch moves the frictional wall carries part of the load (downward). At rest
    // Rapier's friction, which has no tangential spring, relaxes: the dwell's residue is small.
    let moving_wall_load = rows
        .iter()
        .filter(|r| r.phase == Phase::Compression && !r.converged && r.punch_pressure_mpa > 20.0)
        .map(|r| r.wall_friction_n / r.upper_force_n.max(1e-12))
        .fold(f64::NEG_INFINITY, f64::max);
    eprintln!("largest wall share of the punch load while moving: {moving_wall_load:.3}");
    // (measured: 0.19 of the punch load at wall friction 0.25 on both scenes)
    assert!(moving_wall_load > 0.003, "a frictional wall carries load");

    // Elastic recovery with elastic_dilation on.
    let recovery = outcome.elastic_recovery_percent.expect("unloading ran");
    eprintln!("elastic recovery {recovery:.2}%");
    assert!(recovery > 0.5, "recovery {recovery}%");
}

#[test]
fn the_default_scene_densifies_balances_and_recovers() {
    // The default (MCC) scene shrunk as `small` shrinks the base one: its law and numerics
    // (5e-5 s, the strain rate 20 /s, deceleration 90), the same checks. Where the stroke lands against
    // its target is the base scene's test below: on this curve the secant's extrapolation
    // misses by more (52 -> 81 MPa for the 60 MPa target, one fill).
    let mut c = PressConfig::from_ron_file("assets/punch_press.ron").expect("default scene");
    // Bonds off: the bounds below were measured unbonded.
    c.material.bond_strength_pa = None;
    let base = small();
    c.granules = base.granules.clone();
    c.die = base.die.clone();
    c.compression.target_pressure_mpa = base.compression.target_pressure_mpa;
    c.compression.increment_strain = base.compression.increment_strain;
    c.compression.increment_heckel = base.compression.increment_heckel;
    c.phases.dwell_steps = base.phases.dwell_steps;
    c.phases.ejection = false;
    c.record_every = 1;
    let (outcome, rows, _) = run(c);
    densifies_balances_and_recovers_on(&outcome, &rows);
}

/// A feed frame is wall while the granules settle and is gone before compression: the fill
/// is the fill of a die as tall as die and frame (bit for bit: the same walls), nothing
/// leaves the shorter die before the ejection, no fixed collider stands above it, and the
/// ejection pushes the tablet out over the die's height alone.
#[test]
fn a_feed_frame_fills_like_a_die_as_tall_and_is_cut_away_before_compression() {
    let mut tall = small();
    tall.phases.ejection = true;
    tall.phases.dwell_steps = 20;
    tall.record_every = 10;
    assert_eq!((tall.die.height_mm, tall.die.feed_frame_mm), (12.0, 0.0));
    let mut framed = tall.clone();
    framed.die.height_mm = 5.0;
    framed.die.feed_frame_mm = 7.0;
    let (tall_outcome, tall_rows, _) = run(tall);
    let (outcome, rows, press) = run(framed);
    assert_eq!(
        outcome.fill_relative_density, tall_outcome.fill_relative_density,
        "the same walls while filling"
    );
    let n = outcome.granules.0;
    assert_eq!(outcome.granules, (n, n));
    for r in rows.iter().filter(|r| r.phase != Phase::Ejection) {
        assert_eq!(r.granules_in_die, n, "{:?} at step {}", r.phase, r.step);
    }
    for (_, co) in press.world.colliders.iter() {
        let fixed = co
            .parent()
            .is_some_and(|b| press.world.bodies[b].is_fixed());
        if fixed {
            let top = co.compute_aabb().maxs.y as f64;
            assert!(
                top <= 5e-3 * (1.0 + 1e-5),
                "a wall collider reaches {top} m"
            );
        }
    }
    // Both tablets end above their die: the lower punch stops within one ejection step of it.
    let lower_end = |rows: &[PressRow]| rows.last().expect("rows").lower_punch_mm;
    assert!(
        (5.0..5.1).contains(&lower_end(&rows)),
        "{}",
        lower_end(&rows)
    );
    assert!(
        (12.0..12.1).contains(&lower_end(&tall_rows)),
        "{}",
        lower_end(&tall_rows)
    );
    assert!(outcome.ejection_force_n.is_some_and(|f| f > 0.0));
}

/// Strain-rate loading moves the punch at the rate times the compact height: at cruise the
/// travel per step is `per_s h dt` exactly, so it is fastest over the loose bed.
#[test]
fn strain_rate_loading_moves_the_punch_at_the_rate_times_the_height() {
    let mut c = small();
    let per_s = 10.0;
    c.compression.loading = Loading::StrainRate { per_s };
    c.compression.target_pressure_mpa = 20.0;
    c.phases.dwell = false;
    c.phases.unloading = false;
    let dt = c.numerics.dt_s;
    let (_, rows, _) = run(c);
    let moving: Vec<(f64, f64)> = rows
        .windows(2)
        .filter(|w| {
            w[0].phase == Phase::Compression
                && w[1].phase == Phase::Compression
                && w[1].step == w[0].step + 1
        })
        .map(|w| {
            let travel = w[0].upper_punch_mm - w[1].upper_punch_mm;
            let height = w[0].upper_punch_mm - w[0].lower_punch_mm;
            (travel, travel / (height * dt))
        })
        .collect();
    let fastest_rate = moving.iter().map(|m| m.1).fold(0.0, f64::max);
    assert!(
        (fastest_rate - per_s).abs() < 1e-9 * per_s,
        "the largest travel per step over height x dt is {fastest_rate} /s"
    );
    let quarter = moving.len() / 4;
    let fastest = |m: &[(f64, f64)]| m.iter().map(|m| m.0).fold(0.0, f64::max);
    let (early, late) = (
        fastest(&moving[..quarter]),
        fastest(&moving[moving.len() - quarter..]),
    );
    assert!(
        early > 1.3 * late,
        "the punch crosses the loose bed faster: {early} against {late} mm a step"
    );
}

#[test]
fn densifies_balances_and_recovers() {
    let (outcome, rows, _) = run(small());
    densifies_balances_and_recovers_on(&outcome, &rows);
    let loading = converged_loading(&rows);
    let last = loading.last().unwrap();
    // The stroke ends on its 60 MPa target, not up to an increment (8% of the height) past
    // it: the last increment is aimed 2% past the target by a secant from the held point
    // before it (`ln P` against `D`, the steeper of the secants to the two points before
    // that), shortened when the secant says a full increment
    // would go further, so it lands within the scatter of single held points on 300 granules
    // and the secant's error (the f32 build lands at 63.1 MPa after a 3.3% step from 56.3).
    let before = loading[loading.len() - 2];
    let (p_before, p_last) = (before.punch_pressure_mpa, last.punch_pressure_mpa);
    let strain = 1.0 - last.compact_height_mm / before.compact_height_mm;
    eprintln!(
        "last held points: {p_before:.1} -> {p_last:.1} MPa (target 60), last strain {strain:.4}"
    );
    assert!(
        p_before < 60.0 && (60.0..72.0).contains(&p_last),
        "{p_before} -> {p_last}"
    );
    // The secant's density, from the held points the press saw before the last increment
    // (the steeper of the secants from the latest to the two before it), against a full
    // increment's (the height x 0.92, or the scene's Heckel step where that goes further).
    let slope = loading[loading.len().saturating_sub(4)..loading.len() - 2]
        .iter()
        .map(|a| {
            (p_before / a.punch_pressure_mpa).ln() / (before.relative_density - a.relative_density)
        })
        .fold(f64::NEG_INFINITY, f64::max);
    let aim = (1.0 + TARGET_PRESSURE_AIM) * 60.0;
    let d_secant = before.relative_density + (aim / p_before).ln() / slope;
    let heckel_step = small().compression.increment_heckel;
    let d_full = (before.relative_density / 0.92)
        .max(1.0 - (1.0 - before.relative_density) * (-heckel_step).exp());
    eprintln!(
        "secant aims at D {d_secant:.4}, a full increment reaches {d_full:.4}, landed at {:.4}",
        last.relative_density
    );
    if d_secant < d_full {
        // Shortened onto the secant's density (to the f32 round-off of the positions).
        assert!(
            (last.relative_density - d_secant).abs() < 1e-4 * d_secant,
            "last increment not shortened onto the secant: D {} against {d_secant}",
            last.relative_density
        );
    } else {
        // A full increment, to the stop tolerance (3e-5 of the height).
        assert!(
            (last.relative_density - d_full).abs() < 1e-4 * d_full,
            "a full increment to D {d_full} landed at {} (strain {strain})",
            last.relative_density
        );
    }
}

/// A stroke that spends its step budget short of its targets holds where the punch stands
/// and says so: no row's punch travels more than the approach's own travel a step (a jump onto
/// the stop would press the rest of an increment in one step, a pressure spike and a held
/// point far off the curve), the record ends on a held point, and the outcome marks the
/// budget spent. The same scene given steps enough reaches its target without the mark.
#[test]
fn a_compression_out_of_steps_holds_where_it_stands_and_says_so() {
    let mut short = small();
    short.phases.dwell = false;
    short.phases.unloading = false;
    let (full, full_rows, _) = run(short.clone());
    assert!(!full.compression_budget_spent, "{full:?}");
    let held = converged_loading(&full_rows).len();
    // Spent between the first and the last held point: mid-approach, most likely.
    let steps = full_rows
        .iter()
        .filter(|r| r.phase == Phase::Compression)
        .count();
    short.compression.max_steps = steps / 2;
    let (cut, rows, _) = run(short);
    assert!(cut.compression_budget_spent, "{cut:?}");
    let compression: Vec<&PressRow> = rows
        .iter()
        .filter(|r| r.phase == Phase::Compression)
        .collect();
    let last = compression.last().expect("compression rows");
    assert!(last.converged, "the record ends on a held point: {last:?}");
    let points = converged_loading(&rows).len();
    assert!(
        points >= 1 && points < held,
        "{points} of {held} held points"
    );
    // Displacement loading at `speed` mm/s: at most `speed x dt` a step.
    let Loading::Displacement { speed_mm_per_s } = small().compression.loading else {
        panic!("the base scene loads at a speed");
    };
    let travel = speed_mm_per_s * small().numerics.dt_s;
    for pair in compression.windows(2) {
        let step = pair[0].upper_punch_mm - pair[1].upper_punch_mm;
        assert!(
            step <= travel * (1.0 + 1e-6) + 1e-9,
            "step {}: the punch moved {step} mm, more than {travel} mm",
            pair[1].step
        );
    }
}

#[test]
fn increments_take_the_larger_of_the_strain_and_the_heckel_step() {
    // Strain 0.08 and Heckel step 0.1 cross at D = 0.52: below it the Heckel step is the
    // larger increment, above it the strain; the stroke to 150 MPa passes both.
    let mut c = small();
    c.compression.target_pressure_mpa = 150.0;
    c.compression.increment_heckel = 0.1;
    c.phases.dwell = false;
    c.phases.unloading = false;
    let (_, rows, _) = run(c);
    let held = converged_loading(&rows);
    let heckel = |r: &PressRow| (1.0 / (1.0 - r.relative_density)).ln();
    let height = |r: &PressRow| r.upper_punch_mm - r.lower_punch_mm;
    let (mut by_heckel, mut by_strain) = (0, 0);
    // The last increment may be shortened onto the target pressure: all the others advance
    // by the larger of the two steps, so both are at least met and one exactly (to the
    // approach's last travel, `stop_tolerance` of the height: 1e-4 in strain, 1e-3 in the
    // Heckel coordinate, whose slope is 1 / (1 - D)).
    for w in held.windows(2).take(held.len().saturating_sub(2)) {
        let strain = 1.0 - height(w[1]) / height(w[0]);
        let step = heckel(w[1]) - heckel(w[0]);
        assert!(
            strain >= 0.08 - 1e-4,
            "strain {strain} at D {}",
            w[0].relative_density
        );
        assert!(
            step >= 0.1 - 1e-3,
            "Heckel step {step} at D {}",
            w[0].relative_density
        );
        if (step - 0.1).abs() < 1e-3 {
            by_heckel += 1;
            assert!(
                w[0].relative_density < 0.53,
                "Heckel step at D {}",
                w[0].relative_density
            );
        } else {
            assert!(
                (strain - 0.08).abs() < 1e-4,
                "strain {strain}, Heckel step {step}"
            );
            by_strain += 1;
            assert!(
                w[0].relative_density > 0.51,
                "strain step at D {}",
                w[0].relative_density
            );
        }
    }
    assert!(
        by_heckel >= 3 && by_strain >= 3,
        "{by_heckel} Heckel and {by_strain} strain steps"
    );
}

#[test]
fn frictionless_wall_passes_the_whole_load() {
    let mut c = small();
    c.friction.granule_wall = 0.0;
    c.phases.unloading = false;
    let (_, rows, _) = run(c);
    let end = rows.iter().rfind(|r| r.phase == Phase::Dwell).unwrap();
    let gap = (end.upper_force_n - end.lower_force_n) / end.upper_force_n;
    assert!(
        gap.abs() < 0.02,
        "upper {} lower {}",
        end.upper_force_n,
        end.lower_force_n
    );
    assert!(end.wall_friction_n.abs() < 0.02 * end.upper_force_n);
}

#[test]
fn hardening_needs_more_force_and_plastic_granules_do_not_recover() {
    // The same stroke (a fixed number of increments, no pressure target) with and without
    // hardening, elastic dilation off.
    let stroke = |hardening: Hardening| {
        let mut c = small();
        c.settings.use_hardening = hardening;
        c.settings.elastic_dilation = false;
        c.compression.target_pressure_mpa = 1e9;
        c.compression.target_relative_density = 0.42;
        c.phases.dwell = false;
        run(c)
    };
    // The scene's own hardening model against none.
    let model = small().settings.use_hardening;
    assert_ne!(model, Hardening::No);
    let (hard, hard_rows, _) = stroke(model);
    let (soft, soft_rows, _) = stroke(Hardening::No);
    let at = |rows: &[PressRow], d: f64| {
        converged_loading(rows)
            .iter()
            .find(|r| r.relative_density >= d)
            .map(|r| r.punch_pressure_mpa)
            .expect("density reached")
    };
    // Both strokes end on the density target (the last increment is cut there), to the
    // approach's last travel (`stop_tolerance`, 3e-5 of the height).
    for rows in [&hard_rows, &soft_rows] {
        let end = converged_loading(rows).last().unwrap().relative_density;
        assert!(
            (end - 0.42).abs() < 1e-4 * 0.42,
            "stroke ended at D = {end}"
        );
    }
    let d = 0.4;
    let (ph, ps) = (at(&hard_rows, d), at(&soft_rows, d));
    assert!(ph > ps, "hardening {ph} MPa vs none {ps} MPa at D = {d}");
    // Without elastic dilation the granules give nothing back: what recovery there is comes
    // from the contact springs alone (see `elastic_dilation_adds_recovery`).
    for o in [hard, soft] {
        let r = o.elastic_recovery_percent.unwrap();
        eprintln!("plastic recovery {r:.2}%");
        assert!(r.abs() < SPRINGBACK_PERCENT, "plastic recovery {r}%");
    }
}

/// The largest in-die recovery of a compact whose granules give nothing back: the contact
/// springs' and the bed's own springback. At the overlap bound `Pi = 5e-2` a physical
/// contact is a spring of stiffness `Y r / Pi`; the 2-4 granule thick tablets of these tests
/// spring back 0.9-2.2% (0.1-0.3% with contacts ten times stiffer against the load,
/// `Pi = 5e-3`, whose dynamics are too slow for a converged curve).
const SPRINGBACK_PERCENT: f64 = 2.5;

#[test]
fn elastic_dilation_adds_recovery() {
    // A tenfold dilatability (d = 0.5, the preset's 0.05 gives back less than the springs'
    // scatter): the elastic branch's slope d c is then a tenth of the plastic one's.
    let recovery = |elastic_dilation: bool| {
        let mut c = small();
        c.material.dilatability = Some(0.5);
        c.settings.elastic_dilation = elastic_dilation;
        let (o, _, _) = run(c);
        o.elastic_recovery_percent.expect("unloading ran")
    };
    let (on, off) = (recovery(true), recovery(false));
    eprintln!("in-die recovery: elastic dilation on {on:.2}%, off {off:.2}%");
    assert!(off > 0.0 && off < SPRINGBACK_PERCENT, "off: {off}%");
    // The granules' own elastic branch (slope d c) gives back several times the springs'.
    assert!(on > 3.0 * off, "on {on}% vs off {off}%");
}

#[test]
fn springback_without_elastic_dilation_vanishes_as_the_contacts_stiffen() {
    // With elastic dilation off the granules give nothing back, so the in-die recovery is the
    // contact springs' (a numerical compliance, not the material's): four times stiffer
    // contacts at the same stiffness scale (frequency x 2, dt / 2 so a substep resolves them as
    // it does the default ones) must give back well under what the default ones do. Measured on this scene,
    // seeds 1 / 2: 0.49 / 0.53% at the default stiffness, 0.23 / 0.24% at x 4, 0.137 / 0.138%
    // at x 16 (about k^-0.45): "about 0" in the limit of stiff contacts. (The f64 build: 0.50
    // and 0.28% for seed 1.) A springback that did not come from the springs would not move.
    let recovery = |k: f64| {
        let mut c = small();
        c.settings.elastic_dilation = false;
        c.scale_contact_stiffness(k, true);
        let (o, _, _) = run(c);
        o.elastic_recovery_percent.expect("unloading ran")
    };
    let (default, stiff) = (recovery(1.0), recovery(4.0));
    eprintln!("springback, elastic dilation off: {default:.3}% default, {stiff:.3}% at k x 4");
    assert!(default > 0.0 && default < SPRINGBACK_PERCENT, "{default}%");
    assert!(
        stiff > 0.0 && stiff < 0.7 * default,
        "{stiff}% vs {default}%"
    );
}

#[test]
fn example_runs_end_to_end_and_its_files_parse() {
    let exe = std::env::current_exe()
        .unwrap()
        .parent()
        .and_then(|p| p.parent())
        .map(|p| p.join("examples").join("punch_press"))
        .unwrap();
    if !exe.exists() {
        // `cargo test` builds the examples; a filtered `cargo test --test press` does not.
        let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
        let built = std::process::Command::new(cargo)
            .args(["build", "--example", "punch_press"])
            .status()
            .unwrap();
        assert!(built.success() && exe.exists(), "{} missing", exe.display());
    }
    let out = std::env::temp_dir().join(format!("rapier_powder_press_{}", std::process::id()));
    let config =
        std::env::temp_dir().join(format!("rapier_powder_press_{}.ron", std::process::id()));
    let mut c = small();
    c.granules.count = 200;
    c.die.bore_diameter_mm = 4.0;
    c.compression.target_pressure_mpa = 30.0;
    c.record_every = 20;
    c.phases.ejection = true;
    std::fs::write(
        &config,
        ron::ser::to_string_pretty(&c, ron::ser::PrettyConfig::default()).unwrap(),
    )
    .unwrap();
    let run = std::process::Command::new(&exe)
        .args(["--quiet", "--vtk-every", "2000", "--config"])
        .arg(&config)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert!(
        run.status.success(),
        "punch_press failed: {}",
        String::from_utf8_lossy(&run.stderr)
    );
    let csv = std::fs::read_to_string(out.join("compaction.csv")).unwrap();
    let mut reader = csv::Reader::from_reader(csv.as_bytes());
    let rows: Vec<PressRow> = reader.deserialize().collect::<Result<_, _>>().unwrap();
    assert!(rows.iter().any(|r| r.phase == Phase::Ejection));
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["granules"], 200);
    assert!(summary["outcome"]["ejection_force_n"].as_f64().unwrap() >= 0.0);
    // The moving rows' comparison with the held curve is written (null: no row at D >= 0.55
    // within the held points, as on this 30 MPa stroke).
    assert!(summary.get("moving_rows").is_some(), "{summary}");
    // Every step is charged to one phase, in run order, within the run's wall time.
    let phases = summary["phases"].as_array().expect("phases");
    let names: Vec<&str> = phases
        .iter()
        .map(|c| c["phase"].as_str().unwrap())
        .collect();
    assert_eq!(
        names,
        ["fill", "compression", "dwell", "unloading", "ejection"]
    );
    let steps: u64 = phases.iter().map(|c| c["steps"].as_u64().unwrap()).sum();
    assert_eq!(steps, summary["steps"].as_u64().unwrap());
    let charged: f64 = phases
        .iter()
        .map(|c| c["wall_time_s"].as_f64().unwrap())
        .inspect(|&t| assert!(t > 0.0))
        .sum();
    assert!(charged <= summary["wall_time_s"].as_f64().unwrap());
    for png in [
        "density_vs_pressure.png",
        "heckel.png",
        "force_vs_displacement.png",
    ] {
        let bytes = std::fs::read(out.join(png)).unwrap();
        assert_eq!(&bytes[1..4], b"PNG", "{png}");
    }
    let vtk = std::fs::read_dir(out.join("vtk")).unwrap().count();
    assert!(vtk >= 1);

    // A bad scene: one clear error naming the field, exit status 2, no output folder left.
    let bad = std::env::temp_dir().join(format!("rapier_powder_bad_{}.ron", std::process::id()));
    std::fs::write(&bad, "(granules: (count: 0))").unwrap();
    let bad_out = out.with_extension("bad");
    let o = std::process::Command::new(&exe)
        .args(["--quiet", "--config"])
        .arg(&bad)
        .arg("--out")
        .arg(&bad_out)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("granules.count"), "{err}");
    assert!(!bad_out.exists());
    let _ = std::fs::remove_dir_all(&out);
    let _ = std::fs::remove_file(&config);
    let _ = std::fs::remove_file(&bad);
}

#[test]
fn scenes_that_cannot_make_a_compact_are_refused() {
    // 300 granules of 0.3 mm in a 10 mm bore settle to about one layer.
    let mut c = PressConfig::from_ron_file("assets/punch_press.ron").unwrap();
    c.granules.count = 300;
    let e = c.validate().unwrap_err().to_string();
    assert!(
        e.contains("granules.count") && e.contains("4 granule diameters"),
        "{e}"
    );
    // Granules as wide as the bore.
    let mut c = PressConfig::from_ron_file("assets/punch_press.ron").unwrap();
    c.granules.mean_radius_mm = 3.0;
    let e = c.validate().unwrap_err().to_string();
    assert!(e.contains("largest diameter"), "{e}");
    // Too many granules for the die.
    let mut c = PressConfig::from_ron_file("assets/punch_press.ron").unwrap();
    c.granules.count = 20_000;
    let e = c.validate().unwrap_err().to_string();
    assert!(e.contains("die.feed_frame_mm"), "{e}");
}

/// The ejection force is the wall's friction on the stress the tablet keeps against it, and
/// this model keeps none once unloaded (granules without cohesion, Rapier's friction without
/// a tangential spring: the compact relaxes on the retracting punch). Undamped, the wall then
/// resists only the tablet's acceleration over the start ramp, an inertial load that halves
/// when the ramp doubles; Rapier's damping, which acts on the absolute velocity, would add a
/// drag on the moving tablet that the punch reads as friction.
#[test]
fn the_ejection_force_is_the_start_inertia_of_a_tablet_without_residual_wall_stress() {
    let eject = |accel_steps: usize, damping_per_s: f64| {
        let mut c = small();
        c.phases.ejection = true;
        c.phases.ejection_accel_steps = accel_steps;
        c.numerics.ejection_damping_per_s = damping_per_s;
        let (outcome, rows, _) = run(c);
        // Every granule leaves the die, and only by the ejection.
        assert!(
            rows.iter()
                .filter(|r| r.phase != Phase::Ejection)
                .all(|r| r.granules_in_die == 300)
        );
        assert_eq!(rows.last().expect("rows").granules_in_die, 0);
        let max_radial_n = rows
            .iter()
            .filter(|r| r.phase == Phase::Compression)
            .map(|r| r.radial_wall_force_n)
            .fold(0.0, f64::max);
        (outcome, max_radial_n)
    };
    let (short, max_radial_n) = eject(30, 0.0);
    let (long, _) = eject(60, 0.0);
    let (damped, _) = eject(60, 2000.0);
    let force = |o: &PressOutcome| o.ejection_force_n.expect("ejection ran");
    // The stress left on the wall after unloading: none to speak of, to the resolution of
    // the wall's springs (its reading). In f32 they resolve an overlap to the spacing of
    // positions 5 mm from the origin, 4.7e-10 m, about 0.2 N (physical) a contact at the
    // wall's static spring: measured 0.28 N against 785 N under load; the f64 build reads
    // 3.6e-5 N against 477 N.
    let residual = short.residual_radial_wall_force_n.expect("unloading ran");
    let resolution = if cfg!(feature = "f64") { 1e-6 } else { 1e-3 };
    assert!(
        residual.abs() < resolution * max_radial_n,
        "residual radial force {residual} N against {max_radial_n} N under load"
    );
    // Inertia: twice the ramp, half the acceleration and half the load (7.98 against 4.16 N).
    let ratio = force(&short) / force(&long);
    assert!(
        (1.6..2.4).contains(&ratio),
        "ejection force over 30 / 60 steps: {} / {} N",
        force(&short),
        force(&long)
    );
    // The damping's drag dwarfs it (35.8 N).
    assert!(
        force(&damped) > 3.0 * force(&long),
        "damped {} N, undamped {} N",
        force(&damped),
        force(&long)
    );
}

#[test]
fn scaling_the_time_step_keeps_every_phase_as_long_in_time_and_the_punch_as_fast() {
    let base = PressConfig::from_ron_file("assets/punch_press.ron").unwrap();
    let mut fine = base.clone();
    fine.scale_time_step(0.5);
    let (b, f) = (&base.compression, &fine.compression);
    assert_eq!(fine.numerics.dt_s, 0.5 * base.numerics.dt_s);
    // Steps times dt: the start, each stop, each hold and the dwell last as long.
    assert_eq!(f.decel_steps, 2 * b.decel_steps);
    assert_eq!(f.accel_steps.unwrap(), 2 * b.accel_steps.unwrap());
    assert_eq!(f.hold_steps, 2 * b.hold_steps);
    assert_eq!(fine.phases.dwell_steps, 2 * base.phases.dwell_steps);
    // The approach's last travel per step over dt: as fast. The loading itself is a speed.
    assert_eq!(f.stop_tolerance, 0.5 * b.stop_tolerance);
    assert_eq!(f.loading, b.loading);
    // The fill and an ejection at its own time step are untouched.
    assert_eq!(fine.numerics.fill_dt_s, base.numerics.fill_dt_s);
    assert_eq!(fine.phases.settle_steps, base.phases.settle_steps);
    assert!(base.numerics.ejection_dt_s.is_some());
    assert_eq!(
        fine.phases.ejection_accel_steps,
        base.phases.ejection_accel_steps
    );
    // An ejection at the compression's time step starts as long in time too.
    let mut shared = base.clone();
    shared.numerics.ejection_dt_s = None;
    shared.scale_time_step(0.5);
    assert_eq!(
        shared.phases.ejection_accel_steps,
        2 * base.phases.ejection_accel_steps
    );
    fine.validate().expect("the halved scene is valid");
}

/// The excluded layer: every die surface stands `excluded_layer_radii` mean granule radii
/// outside the nominal die (the staves' faces at the bore radius plus the layer, the punch
/// faces the layer below and above their nominal heights), and a layer of 0 is the nominal die.
#[test]
fn the_die_surfaces_stand_the_excluded_layer_outside_the_nominal_die() {
    for layer_radii in [0.0, 0.17, 0.5] {
        let mut c = small();
        c.die.excluded_layer_radii = layer_radii;
        let layer = 1e-3 * layer_radii * c.granules.mean_radius_mm;
        let bore_r = 0.5e-3 * c.die.bore_diameter_mm;
        let press = Press::new(c).expect("scene builds");
        let (mut staves, mut punch_faces) = (0, Vec::new());
        for (_, co) in press.world.colliders.iter() {
            let Some(body) = co.parent().map(|b| &press.world.bodies[b]) else {
                continue;
            };
            let at = co.translation();
            if body.is_fixed() {
                let half = co.shape().as_cuboid().expect("a stave").half_extents;
                let face = (at.x as f64).hypot(at.z as f64) - half.x as f64;
                let tol = 1e-6 * bore_r;
                assert!(
                    (face - (bore_r + layer)).abs() < tol,
                    "layer {layer_radii}: a stave's face at {face} m"
                );
                staves += 1;
            } else if body.is_kinematic() {
                let cyl = co.shape().as_cylinder().expect("a punch");
                let (y, half) = (at.y as f64, cyl.half_height as f64);
                punch_faces.push(if y < 0.0 { y + half } else { y - half });
                let r = cyl.radius as f64;
                assert!((r - 0.995 * (bore_r + layer)).abs() < 1e-6 * bore_r, "{r}");
            }
        }
        assert_eq!(staves, 48);
        punch_faces.sort_by(f64::total_cmp);
        assert_eq!(punch_faces.len(), 2);
        assert!(
            (punch_faces[0] + layer).abs() < 1e-9,
            "layer {layer_radii}: the lower punch face at {} m",
            punch_faces[0]
        );
    }
}
