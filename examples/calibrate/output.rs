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

/// One row of `evaluations.csv`: an evaluation (its fills' press runs), its parameters and
/// residual.
#[derive(Serialize)]
struct EvaluationRow {
    /// The run's place on the optimiser's path (1 first), none for a speculative run the
    /// path never took.
    path_order: Option<usize>,
    compressibility: Option<f64>,
    hardening: Option<f64>,
    alpha_min: Option<f64>,
    residual_rms: f64,
    residual_max_abs: f64,
    /// The rms over the measured pressures of the fills' spread.
    fill_spread_rms: f64,
    /// Held points over the fills.
    held_points: usize,
}

/// `summary.json`.
#[derive(Serialize)]
pub struct Summary {
    /// The measured curve's file.
    pub measured_file: String,
    /// The calibration scene's file.
    pub scene_file: String,
    /// The fitted parameters' values, by name.
    pub parameters: Vec<(String, f64)>,
    /// Their starting values.
    pub start: Vec<(String, f64)>,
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
    /// Evaluations made (speculative ones included).
    pub evaluations: usize,
    /// Evaluations the optimiser's path used.
    pub evaluations_used: usize,
    /// Press runs made: every evaluation's fills.
    pub press_runs: usize,
    /// Nelder-Mead iterations.
    pub iterations: u64,
    /// Why the optimiser stopped.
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

    let mut ordered: Vec<(Option<usize>, &Vec<f64>, &Vec<CompactionCurve>)> = cache
        .entries
        .iter()
        .map(|(k, (u, fills))| (result.used.iter().position(|x| x == k), u, fills))
        .collect();
    ordered.sort_by_key(|(order, _, _)| order.unwrap_or(usize::MAX));
    let evaluations: Vec<EvaluationRow> = ordered
        .into_iter()
        .map(|(order, u, fills)| {
            let values = fit::values(&calibration.spec, u);
            let get = |name: &str| {
                values
                    .iter()
                    .find(|(p, _)| p.name() == name)
                    .map(|&(_, v)| v)
            };
            let r = residual_of_fills(&measured, fills);
            EvaluationRow {
                path_order: order.map(|o| o + 1),
                compressibility: get("compressibility"),
                hardening: get("hardening"),
                alpha_min: get("alpha_min"),
                residual_rms: r.rms,
                residual_max_abs: r.max_abs,
                fill_spread_rms: spread(&r).0,
                held_points: fills.iter().map(CompactionCurve::len).sum(),
            }
        })
        .collect();
    write_csv(&out.join("evaluations.csv"), &evaluations)?;

    let summary = Summary {
        measured_file: calibration.measured_file.clone(),
        scene_file: calibration.scene_file.clone(),
        parameters: result
            .values
            .iter()
            .map(|(p, v)| (p.name().to_string(), *v))
            .collect(),
        start: calibration
            .spec
            .parameters
            .iter()
            .zip(&calibration.spec.start)
            .map(|(p, v)| (p.name().to_string(), *v))
            .collect(),
        residual_rms: r.rms,
        residual_max_abs: r.max_abs,
        fills: calibration.fills,
        fill_spread_rms: spread_rms,
        fill_spread_max: spread_max,
        evaluations: cache.len(),
        evaluations_used: result.used.len(),
        press_runs: cache.press_runs(),
        iterations: result.iterations,
        termination: result.termination.clone(),
        verdict: fit_verdict(
            r.rms,
            spread_rms,
            calibration.fills,
            best_span(calibration, cache, result),
        ),
        wall_time_s,
    };
    std::fs::write(
        out.join("summary.json"),
        serde_json::to_string_pretty(&summary)?,
    )?;
    Ok(summary)
}

/// The largest span in one coordinate of the `parameters + 1` best points on the optimiser's
/// path (the simplex it ended on, or near it); `None` when no fit ran (`--press-only`).
fn best_span(calibration: &Calibration, cache: &Cache, result: &FitResult) -> Option<f64> {
    if result.iterations == 0 {
        return None;
    }
    let measured = calibration.measured_curve();
    let mut path: Vec<(f64, &Vec<f64>)> = result
        .used
        .iter()
        .filter_map(|k| cache.entries.get(k))
        .map(|(u, fills)| (residual_of_fills(&measured, fills).rms, u))
        .collect();
    path.sort_by(|a, b| a.0.total_cmp(&b.0));
    let n = calibration.spec.parameters.len();
    let best = &path[..path.len().min(n + 1)];
    (0..n)
        .map(|i| {
            let (lo, hi) = best
                .iter()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), p| {
                    (lo.min(p.1[i]), hi.max(p.1[i]))
                });
            hi - lo
        })
        .reduce(f64::max)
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
    for ((name, v), (_, v0)) in summary.parameters.iter().zip(&summary.start) {
        println!("  {name:<16} {v:.4} (start {v0})");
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
        "  evaluations      {} ({} on the optimiser's path), {} press runs, {} iterations (the optimiser: {})",
        summary.evaluations,
        summary.evaluations_used,
        summary.press_runs,
        summary.iterations,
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
