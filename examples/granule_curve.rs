//! Material-point driver: one granule along a load / hold / unload / reload pressure path.
//!
//! Before running a full press, calibrate a material on a single granule. This drives
//! [`GranuleState`] through a prescribed history of the dimensionless pressure
//! `p = F / (4 pi r^2 Y)` (no Rapier world, no contacts) and writes the curve of the relative
//! density `alpha` against the averaged pressure. It takes well under a second.
//!
//! ```text
//! cargo run --release --example granule_curve
//! cargo run --release --example granule_curve -- --material assets/materials/exponential/mcc.ron --compare-hardening
//! cargo run --release --example granule_curve -- --fix "fix powder all powder/update elastic_dilation yes"
//! cargo run --release --example granule_curve -- --p-max 0.02 --steps 500 --dt 1e-4
//! cargo run --release --example granule_curve -- --path assets/paths/my_path.ron --out out/my_run
//! ```
//!
//! Inputs (paths are relative to the working directory, so run from the crate root):
//! - the pressure path: `--path FILE.ron` (default `assets/paths/load_unload_reload.ron`, whose
//!   comments explain the format and units), or `--p-max`, `--steps`, `--dt` to build the
//!   same four-segment path without a file;
//! - the material: `--material FILE.ron` (default `assets/materials/default.ron`);
//! - the settings: `--settings FILE.ron` or `--fix "fix powder all powder/update ..."`
//!   (default: `Settings::default()`, the manual page's defaults);
//! - `--compare-hardening` runs the path once per hardening model instead of only the
//!   settings' `use_hardening`.
//!
//! Outputs in `--out` (default `out/granule_curve/`): `granule_curve.csv` (one row per step,
//! step 0 being the unloaded granule), or `granule_curve_<model>.csv` per model with
//! `--compare-hardening`, and `alpha_vs_pressure.png`.
//!
//! Exit status: 0 on success; 2 on any bad input (file, fix line, material, path, flag), with
//! the message on stderr and no output file written.
//!
//! What to look for on the plot:
//! - loading (the averaged pressure passes its all-time maximum `pressure.max`) raises alpha
//!   with slope `c`, the (hardened) compressibility;
//! - unloading is flat: compaction is plastic. With `elastic_dilation yes` the granule goes
//!   down a reversible branch of slope `d c` instead (d the dilatability), a small drop;
//! - reloading retraces that branch up to the previous maximum, then rejoins the virgin
//!   loading curve.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use clap::Parser;
use rapier_powder::report::{LinePlot, Mark, write_csv};
use rapier_powder::{GranuleState, Hardening, LawParams, Material, PowderError, Settings};
use serde::{Deserialize, Serialize};

/// The default path file, used when neither `--path` nor the path flags are given.
const DEFAULT_PATH_FILE: &str = "assets/paths/load_unload_reload.ron";

/// The longest path this driver keeps in memory (every row is stored before anything is
/// written, so that a failed run leaves no partial files).
const MAX_STEPS: u64 = 1_000_000;

/// Drive one granule through a pressure path and write alpha against pressure.
#[derive(Debug, Parser)]
#[command(name = "granule_curve", allow_negative_numbers = true)]
struct Cli {
    /// Pressure path (RON) [default: assets/paths/load_unload_reload.ron].
    #[arg(long, value_name = "FILE", conflicts_with_all = ["p_max", "steps", "dt"])]
    path: Option<PathBuf>,

    /// Build the path from flags: load to 0.6 * P, hold, unload to 0, reload to P
    /// (dimensionless pressure) [default: 0.01].
    #[arg(long, value_name = "P", value_parser = positive_finite)]
    p_max: Option<f64>,

    /// Steps of each of the four segments of the built path [default: 1000].
    #[arg(
        long,
        value_name = "N",
        value_parser = clap::value_parser!(u64).range(1..=MAX_STEPS / 4)
    )]
    steps: Option<u64>,

    /// Time step of the built path, s [default: 1e-4].
    #[arg(long, value_name = "SECONDS", value_parser = positive_finite)]
    dt: Option<f64>,

    /// Granule material (RON).
    #[arg(
        long,
        value_name = "FILE",
        default_value = "assets/materials/default.ron"
    )]
    material: PathBuf,

    /// Settings (RON) [default: Settings::default()].
    #[arg(long, value_name = "FILE", conflicts_with = "fix")]
    settings: Option<PathBuf>,

    /// Settings as the DEM command line, e.g. "fix powder all powder/update use_hardening yes".
    #[arg(long, value_name = "LINE")]
    fix: Option<String>,

    /// Run the path once per hardening model (no, base, exponent, exponential).
    #[arg(long)]
    compare_hardening: bool,

    /// Output directory.
    #[arg(long, value_name = "DIR", default_value = "out/granule_curve")]
    out: PathBuf,
}

/// A flag value that must be a finite number > 0.
fn positive_finite(text: &str) -> Result<f64, String> {
    match text.parse::<f64>() {
        Ok(x) if x.is_finite() && x > 0.0 => Ok(x),
        _ => Err("expected a finite number > 0".to_string()),
    }
}

/// Everything that stops this driver; each message names the file, field or flag.
#[derive(Debug, thiserror::Error)]
enum DriverError {
    /// The library's own errors: files, RON, the fix line, settings ranges, output files.
    /// (Boxed, as below: `PowderError` is large and this travels through every `?`.)
    #[error(transparent)]
    Powder(Box<PowderError>),
    /// A material out of range, or missing a field, for the chosen settings.
    #[error("{}: {source}", file.display())]
    Material {
        file: PathBuf,
        #[source]
        source: Box<PowderError>,
    },
    /// A path file that parses but does not make sense.
    #[error("{}: {source}", file.display())]
    Path {
        file: PathBuf,
        #[source]
        source: PathError,
    },
    /// An update that failed (it cannot for a validated material and finite pressures).
    #[error("step {step}: {source}")]
    Step {
        step: u64,
        #[source]
        source: Box<PowderError>,
    },
    /// `--compare-hardening` with a material that none of the models accepts.
    #[error("no hardening model accepts this material and settings (see the messages above)")]
    NoModel,
}

impl From<PowderError> for DriverError {
    fn from(error: PowderError) -> DriverError {
        DriverError::Powder(Box::new(error))
    }
}

/// What is wrong with a pressure path.
#[derive(Debug, thiserror::Error)]
enum PathError {
    #[error("path.dt = {0} is out of range: allowed (0, inf) s")]
    Dt(f64),
    #[error("path.segments is empty: give at least one segment `(to: p, steps: N)`")]
    NoSegments,
    #[error(
        "path.segments[{index}].to = {value} is not finite: a pressure must be a finite number"
    )]
    Pressure { index: usize, value: f64 },
    #[error("path.segments[{index}].steps = 0 is out of range: allowed [1, {MAX_STEPS}]")]
    ZeroSteps { index: usize },
    #[error("the path has {total} steps in total: allowed at most {MAX_STEPS}")]
    TooLong { total: u64 },
}

/// A pressure path: piecewise linear in the dimensionless pressure, starting at p = 0.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct PressurePath {
    /// Time step, s.
    dt: f64,
    /// The vertices after p = 0, each reached in its number of steps.
    segments: Vec<Segment>,
}

/// One straight piece of the path: from the previous vertex to `to` in `steps` steps.
#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(deny_unknown_fields)]
struct Segment {
    /// Pressure at the end of the segment, dimensionless.
    to: f64,
    /// Number of steps, >= 1.
    steps: u64,
}

impl PressurePath {
    /// Load to 0.6 p_max, hold, unload to 0, reload to p_max (past the first peak): the
    /// path of `assets/paths/load_unload_reload.ron` with its defaults.
    fn load_hold_unload_reload(p_max: f64, steps: u64, dt: f64) -> PressurePath {
        let first_peak = 0.6 * p_max;
        let segment = |to| Segment { to, steps };
        PressurePath {
            dt,
            segments: vec![
                segment(first_peak),
                segment(first_peak),
                segment(0.0),
                segment(p_max),
            ],
        }
    }

    /// Reads a path file; the RON and I/O errors are the library's, so they read the same.
    fn from_ron_file(file: &Path) -> Result<PressurePath, DriverError> {
        let path: PressurePath = rapier_powder::config::ron_from_file(file)?;
        path.validate().map_err(|source| DriverError::Path {
            file: file.to_path_buf(),
            source,
        })?;
        Ok(path)
    }

    /// dt > 0 and finite, at least one segment, finite pressures, steps >= 1, not too long.
    fn validate(&self) -> Result<(), PathError> {
        if !(self.dt.is_finite() && self.dt > 0.0) {
            return Err(PathError::Dt(self.dt));
        }
        if self.segments.is_empty() {
            return Err(PathError::NoSegments);
        }
        for (index, segment) in self.segments.iter().enumerate() {
            if !segment.to.is_finite() {
                return Err(PathError::Pressure {
                    index,
                    value: segment.to,
                });
            }
            if segment.steps == 0 {
                return Err(PathError::ZeroSteps { index });
            }
        }
        let total = self.total_steps();
        if total > MAX_STEPS {
            return Err(PathError::TooLong { total });
        }
        Ok(())
    }

    fn total_steps(&self) -> u64 {
        self.segments
            .iter()
            .fold(0u64, |sum, s| sum.saturating_add(s.steps))
    }

    /// The instantaneous pressure `p_this` of steps 1, 2, ... (step 0 is p = 0).
    fn pressures(&self) -> impl Iterator<Item = f64> + '_ {
        let starts = std::iter::once(0.0).chain(self.segments.iter().map(|s| s.to));
        starts.zip(&self.segments).flat_map(|(from, segment)| {
            (1..=segment.steps).map(move |k| {
                let f = k as f64 / segment.steps as f64;
                // Written as a weighted mean so it stays finite for any finite vertices.
                from * (1.0 - f) + segment.to * f
            })
        })
    }
}

/// One CSV row: the granule's state after a step.
#[derive(Debug, Clone, Copy, Serialize)]
struct Row {
    step: u64,
    time_s: f64,
    /// The instantaneous pressure fed to the law this step.
    p_this: f64,
    alpha: f64,
    alpha_target: f64,
    pressure_average: f64,
    pressure_max_lower: f64,
    pressure_max: f64,
}

impl Row {
    fn new(step: u64, dt: f64, p_this: f64, granule: &GranuleState) -> Row {
        let pressure = granule.pressure();
        Row {
            step,
            time_s: step as f64 * dt,
            p_this,
            alpha: granule.alpha(),
            alpha_target: granule.alpha_target(),
            pressure_average: pressure.average,
            pressure_max_lower: pressure.max_lower,
            pressure_max: pressure.max,
        }
    }
}

/// The result of one run: which model, and every row.
struct Curve {
    hardening: Hardening,
    rows: Vec<Row>,
}

impl Curve {
    fn label(&self) -> String {
        format!("use_hardening {}", self.hardening.keyword())
    }

    /// The largest alpha and the step where it was first reached.
    fn max_alpha(&self) -> (f64, u64) {
        self.rows
            .iter()
            .fold((f64::NEG_INFINITY, 0), |(best, at), r| {
                if r.alpha > best {
                    (r.alpha, r.step)
                } else {
                    (best, at)
                }
            })
    }
}

fn main() -> ExitCode {
    // clap prints its own message and exits with status 2 on a bad flag.
    let cli = Cli::parse();
    match run(&cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(error) => {
            eprintln!("granule_curve: error: {error}");
            ExitCode::from(2)
        }
    }
}

/// Reads every input, runs the path (once per model with `--compare-hardening`), and only
/// then writes the files.
fn run(cli: &Cli) -> Result<(), DriverError> {
    let path = pressure_path(cli)?;
    let material = Material::from_ron_file(&cli.material)?;
    let settings = settings(cli)?;

    let curves = if cli.compare_hardening {
        compare_hardening(&path, &material, &cli.material, &settings)?
    } else {
        let params =
            LawParams::new(&material, &settings).map_err(|source| DriverError::Material {
                file: cli.material.clone(),
                source: Box::new(source),
            })?;
        vec![Curve {
            hardening: settings.use_hardening,
            rows: run_path(&path, &material, &params)?,
        }]
    };

    let written = write_outputs(&cli.out, &curves, cli.compare_hardening)?;
    print_summary(cli, &path, &settings, &curves, &written);
    Ok(())
}

/// The path from `--path`, from the flags, or from the default file.
fn pressure_path(cli: &Cli) -> Result<PressurePath, DriverError> {
    if let Some(file) = &cli.path {
        return PressurePath::from_ron_file(file);
    }
    if cli.p_max.is_none() && cli.steps.is_none() && cli.dt.is_none() {
        return PressurePath::from_ron_file(Path::new(DEFAULT_PATH_FILE));
    }
    // The flags are range-checked by clap; the validation also bounds the total length.
    let path = PressurePath::load_hold_unload_reload(
        cli.p_max.unwrap_or(0.01),
        cli.steps.unwrap_or(1000),
        cli.dt.unwrap_or(1e-4),
    );
    path.validate().map_err(|source| DriverError::Path {
        file: PathBuf::from("--p-max/--steps/--dt"),
        source,
    })?;
    Ok(path)
}

/// The settings from `--settings`, `--fix`, or the defaults (all validated).
fn settings(cli: &Cli) -> Result<Settings, DriverError> {
    let settings = match (&cli.settings, &cli.fix) {
        (Some(file), _) => Settings::from_ron_file(file)?,
        (None, Some(line)) => Settings::from_fix_command(line)?,
        (None, None) => Settings::default(),
    };
    Ok(settings)
}

/// One run per hardening model, the other settings unchanged. A model that the material
/// does not support (a missing `hardening`, or `compression_exponent` with `non_linear`) is
/// reported and skipped.
fn compare_hardening(
    path: &PressurePath,
    material: &Material,
    material_file: &Path,
    settings: &Settings,
) -> Result<Vec<Curve>, DriverError> {
    let mut curves = Vec::new();
    for hardening in Hardening::ALL {
        let model = Settings {
            use_hardening: hardening,
            ..*settings
        };
        match LawParams::new(material, &model) {
            Ok(params) => curves.push(Curve {
                hardening,
                rows: run_path(path, material, &params)?,
            }),
            Err(error) => eprintln!(
                "granule_curve: skipping use_hardening {}: {}: {error}",
                hardening.keyword(),
                material_file.display()
            ),
        }
    }
    if curves.is_empty() {
        return Err(DriverError::NoModel);
    }
    Ok(curves)
}

/// Drives a fresh granule along the path. Row 0 is the unloaded granule (alpha = alpha_min,
/// all pressures 0); row k is the state after the k-th update.
fn run_path(
    path: &PressurePath,
    material: &Material,
    params: &LawParams,
) -> Result<Vec<Row>, DriverError> {
    let mut granule = GranuleState::new(material);
    let mut rows = Vec::with_capacity(path.total_steps() as usize + 1);
    rows.push(Row::new(0, path.dt, 0.0, &granule));
    for (step, p_this) in (1..).zip(path.pressures()) {
        // One update of the law: average the pressure, compact if it exceeds the all-time
        // maximum (or move along the elastic branch), then relax alpha toward its target.
        granule
            .step(p_this, path.dt, params)
            .map_err(|source| DriverError::Step {
                step,
                source: Box::new(source),
            })?;
        rows.push(Row::new(step, path.dt, p_this, &granule));
    }
    Ok(rows)
}

/// Writes one CSV per curve and the plot. On a failure it removes what it wrote, so a run
/// either writes every file or none.
fn write_outputs(
    out: &Path,
    curves: &[Curve],
    per_model: bool,
) -> Result<Vec<PathBuf>, DriverError> {
    std::fs::create_dir_all(out).map_err(|source| PowderError::Io {
        path: out.to_path_buf(),
        source,
    })?;
    let mut written = Vec::new();
    let result = write_files(out, curves, per_model, &mut written);
    if result.is_err() {
        for file in &written {
            let _ = std::fs::remove_file(file);
        }
    }
    result.map(|()| written)
}

fn write_files(
    out: &Path,
    curves: &[Curve],
    per_model: bool,
    written: &mut Vec<PathBuf>,
) -> Result<(), DriverError> {
    for curve in curves {
        let name = if per_model {
            format!("granule_curve_{}.csv", curve.hardening.keyword())
        } else {
            "granule_curve.csv".to_string()
        };
        let file = out.join(name);
        written.push(file.clone());
        write_csv(&file, &curve.rows)?;
    }

    // alpha against the averaged pressure: the pressure the law actually compares with its
    // maximum, so the plastic and elastic branches show as straight pieces of slope c, d c.
    let mut plot = LinePlot::new(
        "One granule: relative density along the pressure path",
        "averaged pressure p = F / (4 pi r^2 Y)",
        "alpha",
    );
    for curve in curves {
        let points = curve
            .rows
            .iter()
            .map(|r| (r.pressure_average, r.alpha))
            .collect();
        plot = plot.with(&curve.label(), points, Mark::Line);
    }
    let file = out.join("alpha_vs_pressure.png");
    written.push(file.clone());
    plot.write_png(&file)?;
    Ok(())
}

fn print_summary(
    cli: &Cli,
    path: &PressurePath,
    settings: &Settings,
    curves: &[Curve],
    written: &[PathBuf],
) {
    let steps = path.total_steps();
    println!(
        "granule_curve: {steps} steps of {} s ({} s), material {}",
        path.dt,
        steps as f64 * path.dt,
        cli.material.display()
    );
    println!("  settings: {}", settings.to_fix_command());
    if cli.compare_hardening && settings.use_hardening != Hardening::No {
        println!(
            "  (--compare-hardening runs every model; use_hardening {} of the settings is one of them)",
            settings.use_hardening.keyword()
        );
    }
    for curve in curves {
        let (max_alpha, at) = curve.max_alpha();
        // Never empty: row 0 is the unloaded granule.
        let Some(last) = curve.rows.last() else {
            continue;
        };
        println!(
            "  {:<26} final alpha {:.6} at averaged p {:.4e}, max alpha {:.6} (step {at})",
            curve.label(),
            last.alpha,
            last.pressure_average,
            max_alpha
        );
    }
    for file in written {
        println!("  wrote {}", file.display());
    }
}
