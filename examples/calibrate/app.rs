//! The command line and its four routes: in-process fit, `--emit-jobs`, `--collect`,
//! `--run-job`.

use std::path::{Path, PathBuf};
use std::time::Instant;

use clap::{Parser, ValueEnum};
use indicatif::{ProgressBar, ProgressStyle};
use rapier_powder::Material;
use rapier_powder::calibrate::search::SearchRange;
use rapier_powder::calibrate::{
    MAX_FILLS, Parameter, evaluation_scene, press_fills, read_measured_csv,
};
use rapier_powder::config::Hardening;
use rapier_powder::curve::CompactionCurve;
use rapier_powder::press::PressConfig;

use crate::fit::{self, Cache, FitSpec, Step};
use crate::jobs::{self, Calibration, Round};
use crate::output;

/// A parameter `--fit` adds to `compressibility` and `hardening`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Extra {
    /// `alpha_min`, the uncompressed granule's relative density.
    #[value(name = "alpha_min")]
    AlphaMin,
}

/// `--fills` by default: one fill of the calibration scene scatters by about 0.006 rms in
/// relative density about the fills' mean, the mean of 4 by half that (docs/calibration.md).
pub const DEFAULT_FILLS: usize = 4;

/// Fit a material's hardening to a measured in-die curve on a calibration scene.
#[derive(Parser, Debug, Clone)]
#[command(version, about)]
pub struct Args {
    /// The measured loading curve (CSV with columns pressure_mpa,relative_density).
    #[arg(long, required_unless_present_any = ["collect", "run_job"])]
    pub measured: Option<PathBuf>,
    /// Output folder of the fit (with `--collect`: defaults to DIR/fit).
    #[arg(long, required_unless_present_any = ["emit_jobs", "collect", "run_job"])]
    pub out: Option<PathBuf>,
    /// The calibration scene (RON).
    #[arg(long, default_value = "assets/calibration_scene.ron")]
    pub scene: PathBuf,
    /// The starting material (RON); its other fields are kept. Defaults to the scene's.
    #[arg(long)]
    pub material: Option<PathBuf>,
    /// Fit this parameter too.
    #[arg(long, value_enum)]
    pub fit: Vec<Extra>,
    /// Fills pressed per evaluation (granule seeds: the scene's and the ones after it), their
    /// mean curve fitted, in [1, 256]. With `--run-job`: the fills the job presses.
    #[arg(long, default_value_t = DEFAULT_FILLS)]
    pub fills: usize,
    /// Presses after the start at most, in [1, 100]: each round presses the search's best.
    #[arg(long, default_value_t = 20)]
    pub max_rounds: usize,
    /// The range searched for a parameter, as NAME=LOW:HIGH (compressibility, hardening,
    /// alpha_min), instead of its plausible range under the scene's hardening model
    /// (`rapier_powder::calibrate::search::SearchRange::plausible`). Repeatable.
    #[arg(long, value_name = "NAME=LOW:HIGH")]
    pub range: Vec<String>,
    /// Write the press runs as jobs into this folder instead of running them.
    #[arg(long, conflicts_with_all = ["collect", "run_job"])]
    pub emit_jobs: Option<PathBuf>,
    /// Read the results of a jobs folder: the next round's jobs, or the fit.
    #[arg(long, conflicts_with_all = ["run_job", "measured"])]
    pub collect: Option<PathBuf>,
    /// Run one job's scene (a manifest line does this).
    #[arg(long, requires = "result")]
    pub run_job: Option<PathBuf>,
    /// The job's result file (with `--run-job`).
    #[arg(long)]
    pub result: Option<PathBuf>,
    /// Press the starting material's fills once and write the files of that one evaluation
    /// (its residual, the fills' mean and spread at each measured pressure), without fitting:
    /// how much the scene scatters at this many fills.
    #[arg(long, conflicts_with_all = ["emit_jobs", "collect", "run_job"])]
    pub press_only: bool,
    /// No progress bar (for scripts and tests).
    #[arg(long)]
    pub quiet: bool,
}

type AnyError = Box<dyn std::error::Error>;

/// Runs the command.
pub fn run(args: &Args) -> Result<(), AnyError> {
    if let (Some(scene), Some(result)) = (&args.run_job, &args.result) {
        check_fills(args.fills)?;
        return jobs::run_job(scene, args.fills, result);
    }
    if let Some(dir) = &args.collect {
        return collect(dir, args.out.clone(), &jobs::default_runner()?, args.quiet);
    }
    let calibration = setup(args)?;
    if let Some(dir) = &args.emit_jobs {
        jobs::create(dir, &calibration)?;
        return collect(dir, args.out.clone(), &jobs::default_runner()?, args.quiet);
    }
    let out = args.out.clone().ok_or("--out is required")?;
    let started = Instant::now();
    let (result, cache) = if args.press_only {
        press_start(&calibration)?
    } else {
        fit_in_process(&calibration, args.quiet)?
    };
    let summary = output::write(
        &out,
        &calibration,
        &cache,
        &result,
        started.elapsed().as_secs_f64(),
    )?;
    if !args.quiet {
        output::print(&summary, &out);
    }
    Ok(())
}

/// An argument's range check: the error names the flag, the value and the range.
fn in_range(name: &str, ok: bool, value: String, allowed: &str) -> Result<(), AnyError> {
    if ok {
        Ok(())
    } else {
        Err(format!("--{name} = {value} is out of range: allowed {allowed}").into())
    }
}

fn check_fills(fills: usize) -> Result<(), AnyError> {
    in_range(
        "fills",
        (1..=MAX_FILLS).contains(&fills),
        fills.to_string(),
        &format!("[1, {MAX_FILLS}]"),
    )
}

/// The calibration the arguments describe, checked.
pub fn setup(args: &Args) -> Result<Calibration, AnyError> {
    check_fills(args.fills)?;
    in_range(
        "max-rounds",
        (1..=100).contains(&args.max_rounds),
        args.max_rounds.to_string(),
        "[1, 100]",
    )?;
    let measured_file = args.measured.as_ref().ok_or("--measured is required")?;
    let measured = read_measured_csv(measured_file)?;
    let mut scene = PressConfig::from_ron_file(&args.scene)?;
    if let Some(path) = &args.material {
        scene.material = Material::from_ron_file(path)?;
        scene.validate()?;
    }
    let hardening = scene.settings.use_hardening;
    // Without hardening the material has no `hardening` to fit.
    let mut parameters = vec![Parameter::Compressibility];
    if hardening != Hardening::No {
        parameters.push(Parameter::Hardening);
    }
    if args.fit.contains(&Extra::AlphaMin) {
        parameters.push(Parameter::AlphaMin);
    }
    let mut ranges: Vec<SearchRange> = parameters
        .iter()
        .map(|&p| SearchRange::plausible(p, hardening))
        .collect();
    for text in &args.range {
        let range = parse_range(text)?;
        let slot = ranges
            .iter_mut()
            .find(|r| r.parameter == range.parameter)
            .ok_or_else(|| {
                format!(
                    "--range {text}: {} is not fitted (fitted: {})",
                    range.parameter.name(),
                    parameters
                        .iter()
                        .map(|p| p.name())
                        .collect::<Vec<_>>()
                        .join(", ")
                )
            })?;
        *slot = range;
    }
    let start: Vec<f64> = parameters.iter().map(|p| p.get(&scene.material)).collect();
    for (p, &v) in parameters.iter().zip(&start) {
        let ok = v > 0.0 && (*p != Parameter::AlphaMin || v < 1.0);
        in_range(
            "material",
            ok,
            format!("{} {v}", p.name()),
            "a starting value > 0 (alpha_min below 1)",
        )?;
    }
    Ok(Calibration {
        measured_file: measured_file.display().to_string(),
        scene_file: args.scene.display().to_string(),
        measured: measured.pairs(),
        scene,
        spec: FitSpec {
            parameters,
            start,
            ranges,
            max_rounds: args.max_rounds,
        },
        fills: args.fills,
    })
}

/// `NAME=LOW:HIGH` as a search range; the error names the flag and what is wrong.
fn parse_range(text: &str) -> Result<SearchRange, AnyError> {
    let bad = |why: &str| {
        format!("--range {text}: {why} (expected NAME=LOW:HIGH, e.g. hardening=0.5:20)")
    };
    let (name, bounds) = text.split_once('=').ok_or_else(|| bad("no `=`"))?;
    let parameter = [
        Parameter::Compressibility,
        Parameter::Hardening,
        Parameter::AlphaMin,
    ]
    .into_iter()
    .find(|p| p.name() == name.trim())
    .ok_or_else(|| bad("the name is not compressibility, hardening or alpha_min"))?;
    let (low, high) = bounds.split_once(':').ok_or_else(|| bad("no `:`"))?;
    let number = |x: &str| {
        x.trim()
            .parse::<f64>()
            .ok()
            .filter(|v| v.is_finite())
            .ok_or_else(|| bad(&format!("`{x}` is not a finite number")))
    };
    let range = SearchRange {
        parameter,
        low: number(low)?,
        high: number(high)?,
    };
    range.validate()?;
    Ok(range)
}

/// One evaluation: the calibration scene at point `u`, pressed from each fill (granule seeds
/// from `seed`, on rayon's threads).
pub fn evaluate(
    calibration: &Calibration,
    u: &[f64],
    seed: u64,
) -> Result<Vec<CompactionCurve>, AnyError> {
    Ok(press_fills(
        &press_scene(calibration, u, seed)?,
        calibration.fills,
    )?)
}

/// The scene of one press: the calibration scene at point `u`, its first fill's granule seed
/// `seed`.
pub fn press_scene(
    calibration: &Calibration,
    u: &[f64],
    seed: u64,
) -> Result<PressConfig, AnyError> {
    let mut config = evaluation_scene(
        &calibration.scene,
        &calibration.measured_curve(),
        &fit::values(&calibration.spec, u),
    )?;
    config.granules.seed = seed;
    Ok(config)
}

/// `--press-only`: the start's evaluation, as a fit that stopped there.
pub fn press_start(calibration: &Calibration) -> Result<(fit::FitResult, Cache), AnyError> {
    let u = fit::start(&calibration.spec);
    let fills = evaluate(calibration, &u, calibration.scene.granules.seed)?;
    let rms =
        rapier_powder::calibrate::residual_of_fills(&calibration.measured_curve(), &fills).rms;
    let mut cache = Cache::default();
    cache.insert(u.clone(), fills);
    let result = fit::FitResult {
        values: fit::values(&calibration.spec, &u),
        rms,
        rounds: Vec::new(),
        used: vec![fit::key(&u)],
        coordinates: u,
        termination: "the start pressed only (--press-only)".into(),
        last_move: None,
        uncertainty: None,
    };
    Ok((result, cache))
}

/// The fit in this process: each round's press, its fills on rayon's threads.
pub fn fit_in_process(
    calibration: &Calibration,
    quiet: bool,
) -> Result<(fit::FitResult, Cache), AnyError> {
    let bar = if quiet {
        ProgressBar::hidden()
    } else {
        ProgressBar::new_spinner()
    };
    bar.set_style(ProgressStyle::with_template(
        "{spinner} {elapsed} {pos} press runs {msg}",
    )?);
    let mut cache = Cache::default();
    let result = loop {
        let batch = match calibration.next(&mut cache)? {
            Step::Done(r) => break r,
            Step::Evaluate(batch) => batch,
        };
        bar.set_message(format!(
            "(press {} of at most {}, {} fills)",
            cache.len() + 1,
            calibration.spec.max_rounds + 1,
            calibration.fills
        ));
        for press in batch {
            let fills = evaluate(calibration, &press.u, press.seed)?;
            bar.inc(calibration.fills as u64);
            cache.insert(press.u, fills);
        }
    };
    bar.finish_and_clear();
    Ok((result, cache))
}

/// A round of `--collect`: the next jobs, or the fit written to `out` (default `DIR/fit`).
pub fn collect(
    dir: &Path,
    out: Option<PathBuf>,
    runner: &str,
    quiet: bool,
) -> Result<(), AnyError> {
    let started = Instant::now();
    match jobs::advance(dir, runner)? {
        Round::Emitted { jobs, manifest } => {
            if !quiet {
                println!(
                    "calibrate: {jobs} new jobs; run the commands of {} (one a line), then \
                     `--collect {}`",
                    manifest.display(),
                    dir.display()
                );
            }
        }
        Round::Finished {
            fit,
            calibration,
            cache,
        } => {
            let out = out.unwrap_or_else(|| dir.join("fit"));
            let summary = output::write(
                &out,
                &calibration,
                &cache,
                &fit,
                started.elapsed().as_secs_f64(),
            )?;
            if !quiet {
                output::print(&summary, &out);
            }
        }
    }
    Ok(())
}
