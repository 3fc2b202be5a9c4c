//! The fit's files: `material.ron`, `fit.csv`, `fit.png`, `evaluations.csv`, `summary.json`.

use std::path::Path;

use rapier_powder::calibrate::{
    FitVerdict, Residual, evaluation_scene, fit_verdict, residual_of_fills,
};
use rapier_powder::curve::CompactionCurve;
use rapier_powder::report::{LinePlot, Mark, write_csv};
use serde::Serialize;

use crate::fit::{self, Cache, FitResult};
use crate::jobs::Calibration;

/// One row of `fit.csv`.
#[derive(Serialize)]
struct FitRow {
    pressure_mpa: f64,
    measured_relative_density: f64,
    simulated_relative_density: f64,
    simulated_spread: f64,
}

/// One row of `evaluations.csv`: a press (an evaluation: its fills' press runs) or a search
/// candidate read through the map, its parameters and residual.
#[derive(Serialize)]
struct EvaluationRow {
    /// `press` or `search`.
    stage: &'static str,
    /// The press's place on the fit's path (0 the start), or the round whose search read the
    /// candidate (1 first).
    round: usize,
    compressibility: Option<f64>,
    hardening: Option<f64>,
    alpha_min: Option<f64>,
    /// A press's residual rms against the measured curve, or a candidate's through the map
    /// (infinite where the map left a fill without a point).
    residual_rms: f64,
    /// A press's largest `|D_sim - D|`.
    residual_max_abs: Option<f64>,
    /// A press's fills' spread, rms over the measured pressures.
    fill_spread_rms: Option<f64>,
    /// A press's held points over its fills.
    held_points: Option<usize>,
}

/// One fitted parameter in `summary.json`.
#[derive(Serialize)]
pub struct FittedParameter {
    /// Its name in a material file.
    pub name: String,
    /// The fitted value.
    pub value: f64,
    /// Its starting value.
    pub start: f64,
    /// The range searched.
    pub range: (f64, f64),
    /// The standard error of its coordinate (`ln c0`, `ln h`: the relative error; `logit
    /// alpha_min`), from the residual's curvature at the fit.
    pub standard_error: Option<f64>,
    /// The value one standard error below and above (the coordinate's interval mapped back).
    pub interval: Option<(f64, f64)>,
}

/// A standard error in a coordinate above which the summary says the curve does not pin the
/// parameter down: 0.1, 10% in `c0` or `h`.
pub const UNDETERMINED_ERROR: f64 = 0.1;

/// One round in `summary.json`.
#[derive(Serialize)]
pub struct RoundSummary {
    /// Presses pooled.
    pub pooled: usize,
    /// The search's best values.
    pub best: Vec<(String, f64)>,
    /// Its residual rms through the map.
    pub map_rms: f64,
    /// Candidates read.
    pub candidates: usize,
}

/// `summary.json`.
#[derive(Serialize)]
pub struct Summary {
    /// The measured curve's file.
    pub measured_file: String,
    /// The calibration scene's file.
    pub scene_file: String,
    /// The scene's hardening model.
    pub use_hardening: String,
    /// The fitted parameters: value, start, range, standard error.
    pub parameters: Vec<FittedParameter>,
    /// The correlation of the fitted coordinates at the fit, row by row (`None` when the curve
    /// does not determine them).
    pub correlation: Option<Vec<Vec<f64>>>,
    /// The residual's rms and largest value (relative density).
    pub residual_rms: f64,
    /// Largest `|D_sim - D|`.
    pub residual_max_abs: f64,
    /// Fills pressed per evaluation.
    pub fills: usize,
    /// The scene's own noise at the fit: the fills' spread (standard deviation of one fill's
    /// density about their mean), rms over the measured pressures.
    pub fill_spread_rms: f64,
    /// Its largest value at one measured pressure.
    pub fill_spread_max: f64,
    /// Evaluations made (points pressed, the start included).
    pub evaluations: usize,
    /// Press runs made: every evaluation's fills.
    pub press_runs: usize,
    /// The rounds: each search's pool and best.
    pub rounds: Vec<RoundSummary>,
    /// Candidates the searches read through the map.
    pub search_candidates: usize,
    /// Why the fit stopped.
    pub termination: String,
    /// Whether the fit converged (`rapier_powder::calibrate::fit_verdict`), why, and what to
    /// try when it did not.
    pub verdict: FitVerdict,
    /// Wall time of this command, s.
    pub wall_time_s: f64,
}

/// Writes the fit's files into `out` and returns the summary.
pub fn write(
    out: &Path,
    calibration: &Calibration,
    cache: &Cache,
    result: &FitResult,
    wall_time_s: f64,
) -> Result<Summary, Box<dyn std::error::Error>> {
    std::fs::create_dir_all(out)?;
    let measured = calibration.measured_curve();
    let (_, best) = cache
        .entries
        .get(&fit::key(&result.coordinates))
        .ok_or("the best point has no evaluation")?;
    let r = residual_of_fills(&measured, best);
    let (spread_rms, spread_max) = spread(&r);

    let scene = evaluation_scene(&calibration.scene, &measured, &result.values)?;
    let names: Vec<String> = result
        .values
        .iter()
        .map(|(p, v)| format!("{} {v:.4}", p.name()))
        .collect();
    let header = format!(
        "// Fitted by `cargo run --release --example calibrate` to {} on {} ({}, the mean of {} \
         fills):\n\
         // {}; residual rms {:.4}, largest {:.4} in relative density, {} press runs.\n\
         // Read it with the scene's settings (use_hardening {}).\n",
        calibration.measured_file,
        calibration.scene_file,
        calibration.scene.settings.use_hardening.keyword(),
        calibration.fills,
        names.join(", "),
        r.rms,
        r.max_abs,
        cache.press_runs(),
        calibration.scene.settings.use_hardening.keyword(),
    );
    let body = ron::ser::to_string_pretty(&scene.material, ron::ser::PrettyConfig::default())?;
    std::fs::write(out.join("material.ron"), format!("{header}{body}\n"))?;

    let rows: Vec<FitRow> = measured
        .points()
        .iter()
        .zip(r.simulated.iter().zip(&r.spread))
        .map(|(m, (&s, &sd))| FitRow {
            pressure_mpa: m.pressure_mpa,
            measured_relative_density: m.relative_density,
            simulated_relative_density: s,
            simulated_spread: sd,
        })
        .collect();
    write_csv(&out.join("fit.csv"), &rows)?;
    plot(&out.join("fit.png"), &measured, best, &r)?;

    let named = |values: &[(rapier_powder::calibrate::Parameter, f64)], name: &str| {
        values
            .iter()
            .find(|(p, _)| p.name() == name)
            .map(|&(_, v)| v)
    };
    let mut evaluations: Vec<EvaluationRow> = Vec::new();
    for (order, k) in result.used.iter().enumerate() {
        let Some((u, fills)) = cache.entries.get(k) else {
            continue;
        };
        let values = fit::values(&calibration.spec, u);
        let r = residual_of_fills(&measured, fills);
        evaluations.push(EvaluationRow {
            stage: "press",
            round: order,
            compressibility: named(&values, "compressibility"),
            hardening: named(&values, "hardening"),
            alpha_min: named(&values, "alpha_min"),
            residual_rms: r.rms,
            residual_max_abs: Some(r.max_abs),
            fill_spread_rms: Some(spread(&r).0),
            held_points: Some(fills.iter().map(CompactionCurve::len).sum()),
        });
    }
    for (i, round) in result.rounds.iter().enumerate() {
        for c in &round.candidates {
            let values = fit::values(&calibration.spec, &c.coordinates);
            evaluations.push(EvaluationRow {
                stage: "search",
                round: i + 1,
                compressibility: named(&values, "compressibility"),
                hardening: named(&values, "hardening"),
                alpha_min: named(&values, "alpha_min"),
                residual_rms: c.rms,
                residual_max_abs: None,
                fill_spread_rms: None,
                held_points: None,
            });
        }
    }
    write_csv(&out.join("evaluations.csv"), &evaluations)?;

    let errors = result.uncertainty.as_ref().map(|u| &u.standard_errors);
    let parameters = calibration
        .spec
        .parameters
        .iter()
        .enumerate()
        .map(|(i, p)| {
            let value = result.values[i].1;
            let se = errors.map(|e| e[i]);
            let x = result.coordinates[i];
            FittedParameter {
                name: p.name().to_string(),
                value,
                start: calibration.spec.start[i],
                range: (
                    calibration.spec.ranges[i].low,
                    calibration.spec.ranges[i].high,
                ),
                standard_error: se,
                interval: se.map(|e| (p.value(x - e), p.value(x + e))),
            }
        })
        .collect();
    let rounds = result
        .rounds
        .iter()
        .map(|r| RoundSummary {
            pooled: r.pooled,
            best: fit::values(&calibration.spec, &r.best)
                .into_iter()
                .map(|(p, v)| (p.name().to_string(), v))
                .collect(),
            map_rms: r.map_rms,
            candidates: r.candidates.len(),
        })
        .collect();
    let summary = Summary {
        measured_file: calibration.measured_file.clone(),
        scene_file: calibration.scene_file.clone(),
        use_hardening: calibration
            .scene
            .settings
            .use_hardening
            .keyword()
            .to_string(),
        parameters,
        correlation: result.uncertainty.as_ref().map(|u| u.correlation.clone()),
        residual_rms: r.rms,
        residual_max_abs: r.max_abs,
        fills: calibration.fills,
        fill_spread_rms: spread_rms,
        fill_spread_max: spread_max,
        evaluations: cache.len(),
        press_runs: cache.press_runs(),
        rounds,
        search_candidates: result.rounds.iter().map(|r| r.candidates.len()).sum(),
        termination: result.termination.clone(),
        verdict: fit_verdict(r.rms, spread_rms, calibration.fills, result.last_move),
        wall_time_s,
    };
    std::fs::write(
        out.join("summary.json"),
        serde_json::to_string_pretty(&summary)?,
    )?;
    Ok(summary)
}

/// The fills' spread: its rms over the measured pressures and its largest value.
fn spread(r: &Residual) -> (f64, f64) {
    let n = r.spread.len().max(1) as f64;
    let rms = (r.spread.iter().map(|s| s * s).sum::<f64>() / n).sqrt();
    (rms, r.spread.iter().copied().fold(0.0, f64::max))
}

/// `fit.png`: the two curves, and their Heckel plots, side by side: the measured points, the
/// fills' mean at the measured pressures and every fill's held points.
fn plot(
    path: &Path,
    measured: &CompactionCurve,
    fills: &[CompactionCurve],
    r: &Residual,
) -> Result<(), Box<dyn std::error::Error>> {
    let heckel = |points: &[(f64, f64)]| -> Vec<(f64, f64)> {
        points
            .iter()
            .filter(|(p, d)| *p > 0.0 && *d < 1.0)
            .map(|&(p, d)| (p, (1.0 / (1.0 - d)).ln()))
            .collect()
    };
    let meas = measured.pairs();
    let sim: Vec<(f64, f64)> = meas
        .iter()
        .zip(&r.simulated)
        .map(|(&(p, _), &d)| (p, d))
        .collect();
    let held: Vec<(f64, f64)> = fills.iter().flat_map(CompactionCurve::pairs).collect();
    let mean_label = format!("simulated (mean of {} fills)", fills.len());
    let curves = LinePlot::new(
        &format!("Relative density: fit rms {:.4}", r.rms),
        "upper punch pressure (MPa)",
        "relative density",
    )
    .with("measured", meas.clone(), Mark::Dots)
    .with(&mean_label, sim.clone(), Mark::Line)
    .with("the fills' held points", held.clone(), Mark::Dots);
    let heckels = LinePlot::new(
        "Heckel plots",
        "upper punch pressure (MPa)",
        "ln(1 / (1 - D))",
    )
    .with("measured", heckel(&meas), Mark::Dots)
    .with(&mean_label, heckel(&sim), Mark::Line)
    .with("the fills' held points", heckel(&held), Mark::Dots);
    LinePlot::write_row_png(&[curves, heckels], path)?;
    Ok(())
}

/// Prints the summary.
pub fn print(summary: &Summary, out: &Path) {
    println!(
        "calibrate: {} on {}",
        summary.measured_file, summary.scene_file
    );
    println!("  use_hardening    {}", summary.use_hardening);
    for p in &summary.parameters {
        let error = match (p.standard_error, p.interval) {
            (Some(e), Some((lo, hi))) => {
                let note = if e > UNDETERMINED_ERROR {
                    ": the curve does not pin it down"
                } else {
                    ""
                };
                format!(", standard error {e:.3} in its coordinate ({lo:.4} to {hi:.4}){note}")
            }
            _ => ", standard error unknown: the curve does not determine it".into(),
        };
        println!(
            "  {:<16} {:.4} (start {}, searched {} to {}){error}",
            p.name, p.value, p.start, p.range.0, p.range.1
        );
    }
    if let Some(c) = &summary.correlation {
        for (i, row) in c.iter().enumerate() {
            for (j, rho) in row.iter().enumerate().skip(i + 1) {
                println!(
                    "  correlation      {} and {}: {rho:+.3}",
                    summary.parameters[i].name, summary.parameters[j].name
                );
            }
        }
    }
    println!(
        "  residual         rms {:.4}, largest {:.4} (relative density)",
        summary.residual_rms, summary.residual_max_abs
    );
    println!(
        "  fills            {} per evaluation; their spread at the fit rms {:.4}, largest {:.4}",
        summary.fills, summary.fill_spread_rms, summary.fill_spread_max
    );
    println!(
        "  evaluations      {} presses ({} press runs), {} rounds, {} search candidates through the law ({})",
        summary.evaluations,
        summary.press_runs,
        summary.rounds.len(),
        summary.search_candidates,
        summary.termination
    );
    println!("  verdict          {}", summary.verdict.reason);
    if let Some(advice) = &summary.verdict.advice {
        println!("  what to try      {advice}");
    }
    println!("  wall time        {:.1} s", summary.wall_time_s);
    println!("  results in {}", out.display());
    println!(
        "  press it with    cargo run --release --example punch_press -- --material {} \
         (another scene than {} reads it differently: docs/calibration.md)",
        out.join("material.ron").display(),
        summary.scene_file
    );
}
