//! Jobs for a batch scheduler: one scene file per evaluation, a manifest of shell commands,
//! and their results read back.
//!
//! A jobs folder `DIR` holds:
//!
//! | file | what it holds |
//! |---|---|
//! | `calibration.ron` | the calibration: measured curve, scene, parameters, optimiser settings |
//! | `jobs.csv` | one row per job: its number and the point's coordinates (exact, shortest round-trip) |
//! | `jobs/NNNN.ron` | the job's scene, with the point's material and its first fill's granule seed (a scene file `punch_press --config` also runs) |
//! | `results/NNNN.csv` | the held points of the job's fills, `seed,pressure_mpa,relative_density,mean_alpha`, written by the job |
//! | `manifest.txt` | one shell command a line, for the jobs still without a result |
//!
//! A job is one evaluation: all its fills (the scene's granule seed and the `fills - 1` after
//! it, `rapier_powder::calibrate::fill_scenes`), pressed on the job's cores. Each command runs
//! `calibrate --run-job DIR/jobs/NNNN.ron --fills N --result DIR/results/NNNN.csv` with
//! absolute paths, so a Slurm array (`sed -n "${SLURM_ARRAY_TASK_ID}p" manifest.txt | sh`)
//! or GNU parallel (`parallel < manifest.txt`) runs the lines as they are, from any folder, on
//! any node that sees `DIR` and the executable. `--collect DIR` reads the results and either
//! writes the next round's jobs and manifest or, once the optimiser has finished, the fit.

use std::path::{Path, PathBuf};

use rapier_powder::calibrate::press_fills;
use rapier_powder::curve::{CompactionCurve, HeldPoint};
use rapier_powder::press::PressConfig;
use rapier_powder::report::write_csv;
use serde::{Deserialize, Serialize};

use crate::fit::{self, Cache, FitSpec, Step};

/// Everything `--collect` needs, written by `--emit-jobs`.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Calibration {
    /// Where the measured curve came from (for the summary).
    pub measured_file: String,
    /// Where the scene came from (for the summary).
    pub scene_file: String,
    /// The measured curve.
    pub measured: Vec<(f64, f64)>,
    /// The calibration scene, the starting material in it.
    pub scene: PressConfig,
    /// The optimiser.
    pub spec: FitSpec,
    /// Fills pressed per evaluation, their mean fitted.
    pub fills: usize,
}

impl Calibration {
    /// The measured curve.
    pub fn measured_curve(&self) -> CompactionCurve {
        CompactionCurve::from_points(self.measured.iter().copied())
    }

    /// The fit's next step against `cache` ([`fit::next`] with this calibration's fit, curve,
    /// scene and fills).
    pub fn next(&self, cache: &mut Cache) -> Result<Step, Box<dyn std::error::Error>> {
        fit::next(
            &self.spec,
            cache,
            &self.measured_curve(),
            &self.scene,
            self.fills,
        )
    }
}

/// The program each manifest line starts with: the calibrate executable, or another that
/// takes the same `--run-job SCENE --result FILE`.
pub fn default_runner() -> Result<String, Box<dyn std::error::Error>> {
    Ok(quote(&std::env::current_exe()?))
}

/// A path quoted for `sh`.
fn quote(path: &Path) -> String {
    format!("'{}'", path.display().to_string().replace('\'', r"'\''"))
}

/// One job's row of `jobs.csv`.
#[derive(Debug, Clone, Serialize, Deserialize)]
struct JobRow {
    job: usize,
    coordinates: String,
}

fn job_name(job: usize) -> String {
    format!("{job:04}")
}

/// Runs one job: presses the scene's `fills` fills (on rayon's threads) and writes their held
/// points (atomically: a partial file never looks like a result).
pub fn run_job(
    scene: &Path,
    fills: usize,
    result: &Path,
) -> Result<(), Box<dyn std::error::Error>> {
    let config = PressConfig::from_ron_file(scene)?;
    let curves = press_fills(&config, fills)?;
    write_fills(result, config.granules.seed, &curves)
}

/// One row of a job's result: a held point of the fill with granule seed `seed`.
#[derive(Debug, Serialize, Deserialize)]
struct FillPoint {
    seed: u64,
    pressure_mpa: f64,
    relative_density: f64,
    mean_alpha: Option<f64>,
}

/// Writes the fills' held points as `seed,pressure_mpa,relative_density,mean_alpha` (shortest
/// round-trip floats), the fills in order from `first_seed`.
pub fn write_fills(
    path: &Path,
    first_seed: u64,
    fills: &[CompactionCurve],
) -> Result<(), Box<dyn std::error::Error>> {
    let rows: Vec<FillPoint> = (0u64..)
        .zip(fills)
        .flat_map(|(k, curve)| {
            curve.points().iter().map(move |p| FillPoint {
                seed: first_seed.wrapping_add(k),
                pressure_mpa: p.pressure_mpa,
                relative_density: p.relative_density,
                mean_alpha: p.mean_alpha,
            })
        })
        .collect();
    let partial = path.with_extension("csv.partial");
    write_csv(&partial, &rows)?;
    std::fs::rename(&partial, path)?;
    Ok(())
}

/// Reads a job's result: `fills` curves, one per seed in the order written.
fn read_fills(
    path: &Path,
    fills: usize,
) -> Result<Vec<CompactionCurve>, Box<dyn std::error::Error>> {
    let mut reader = csv::Reader::from_path(path)?;
    let mut seeds: Vec<u64> = Vec::new();
    let mut curves: Vec<Vec<HeldPoint>> = Vec::new();
    for row in reader.deserialize::<FillPoint>() {
        let p = row.map_err(|e| format!("{}: {e}", path.display()))?;
        if seeds.last() != Some(&p.seed) {
            seeds.push(p.seed);
            curves.push(Vec::new());
        }
        if let Some(curve) = curves.last_mut() {
            curve.push(HeldPoint {
                pressure_mpa: p.pressure_mpa,
                relative_density: p.relative_density,
                mean_alpha: p.mean_alpha,
            });
        }
    }
    if curves.len() != fills {
        return Err(format!(
            "{}: holds {} fills (seeds {seeds:?}), but the calibration presses {fills} per \
             evaluation (--fills {fills})",
            path.display(),
            curves.len()
        )
        .into());
    }
    Ok(curves.into_iter().map(CompactionCurve::from_held).collect())
}

/// A job: its number and the point's coordinates.
type Job = (usize, Vec<f64>);

fn read_jobs(dir: &Path) -> Result<Vec<Job>, Box<dyn std::error::Error>> {
    let path = dir.join("jobs.csv");
    if !path.exists() {
        return Ok(Vec::new());
    }
    let mut reader = csv::Reader::from_path(&path)?;
    let mut jobs = Vec::new();
    for row in reader.deserialize::<JobRow>() {
        let row = row.map_err(|e| format!("{}: {e}", path.display()))?;
        let u = row
            .coordinates
            .split(' ')
            .map(str::parse::<f64>)
            .collect::<Result<Vec<f64>, _>>()
            .map_err(|e| format!("{}: job {}: {e}", path.display(), row.job))?;
        jobs.push((row.job, u));
    }
    Ok(jobs)
}

/// Writes `calibration.ron` into a new (or empty) jobs folder.
pub fn create(dir: &Path, calibration: &Calibration) -> Result<(), Box<dyn std::error::Error>> {
    if dir.join("calibration.ron").exists() {
        return Err(format!(
            "{} already holds a calibration: --collect it, or emit into a new folder",
            dir.display()
        )
        .into());
    }
    std::fs::create_dir_all(dir.join("jobs"))?;
    std::fs::create_dir_all(dir.join("results"))?;
    let text = ron::ser::to_string_pretty(calibration, ron::ser::PrettyConfig::default())?;
    std::fs::write(dir.join("calibration.ron"), text)?;
    Ok(())
}

/// What a round of `--collect` (or `--emit-jobs`) came to.
pub enum Round {
    /// New jobs written: their number, and the manifest.
    Emitted { jobs: usize, manifest: PathBuf },
    /// The fit finished: the fit, the calibration and the results read.
    Finished {
        fit: Box<fit::FitResult>,
        calibration: Box<Calibration>,
        cache: Cache,
    },
}

/// Reads the jobs folder's results and writes the next round's jobs, or finishes.
/// `runner` starts each manifest line ([`default_runner`]).
pub fn advance(dir: &Path, runner: &str) -> Result<Round, Box<dyn std::error::Error>> {
    let dir = std::path::absolute(dir)?;
    let calibration: Calibration =
        rapier_powder::config::ron_from_file(&dir.join("calibration.ron"))?;
    let jobs = read_jobs(&dir)?;
    let mut cache = Cache::default();
    let mut pending: Vec<(usize, Vec<f64>)> = Vec::new();
    for (job, u) in &jobs {
        let result = dir.join("results").join(format!("{}.csv", job_name(*job)));
        if result.exists() {
            cache.insert(u.clone(), read_fills(&result, calibration.fills)?);
        } else {
            pending.push((*job, u.clone()));
        }
    }
    let batch = match calibration.next(&mut cache)? {
        Step::Done(fit) => {
            return Ok(Round::Finished {
                fit: Box::new(fit),
                calibration: Box::new(calibration),
                cache,
            });
        }
        Step::Evaluate(batch) => batch,
    };
    if let Some((job, _)) = pending
        .iter()
        .find(|(_, u)| batch.iter().any(|press| &press.u == u))
    {
        return Err(format!(
            "job {} has no result yet ({}): run the commands of {} first",
            job_name(*job),
            dir.join("results")
                .join(format!("{}.csv", job_name(*job)))
                .display(),
            dir.join("manifest.txt").display()
        )
        .into());
    }
    let first = jobs.iter().map(|(j, _)| j + 1).max().unwrap_or(0);
    let mut rows = String::new();
    if jobs.is_empty() {
        rows.push_str("job,coordinates\n");
    }
    for (next_job, press) in (first..).zip(&batch) {
        let u = &press.u;
        let scene = crate::app::press_scene(&calibration, u, press.seed)?;
        let file = dir.join("jobs").join(format!("{}.ron", job_name(next_job)));
        let text = ron::ser::to_string_pretty(&scene, ron::ser::PrettyConfig::default())?;
        std::fs::write(&file, text)?;
        let coordinates: Vec<String> = u.iter().map(|x| format!("{x:?}")).collect();
        rows.push_str(&format!("{next_job},{}\n", coordinates.join(" ")));
        pending.push((next_job, u.clone()));
    }
    use std::io::Write;
    std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(dir.join("jobs.csv"))?
        .write_all(rows.as_bytes())?;
    let manifest: String = pending
        .iter()
        .map(|(job, _)| {
            let name = job_name(*job);
            format!(
                "{runner} --run-job {} --fills {} --result {}\n",
                quote(&dir.join("jobs").join(format!("{name}.ron"))),
                calibration.fills,
                quote(&dir.join("results").join(format!("{name}.csv")))
            )
        })
        .collect();
    let path = dir.join("manifest.txt");
    std::fs::write(&path, manifest)?;
    Ok(Round::Emitted {
        jobs: batch.len(),
        manifest: path,
    })
}
