//! Calibrate a material from a measured in-die curve: the press run on a small calibration
//! scene, its hardening parameters moved by Nelder-Mead until the held curve matches.
//!
//! ```sh
//! cargo run --release --example calibrate -- --measured assets/measured/default_scene_mcc.csv --out out/calibrate
//! cargo run --release --example calibrate -- --measured FILE.csv --out DIR --fit alpha_min --material assets/materials/dcpd.ron
//! cargo run --release --example calibrate -- --measured FILE.csv --emit-jobs JOBS   # then run JOBS/manifest.txt
//! cargo run --release --example calibrate -- --collect JOBS --out DIR                # until it writes the fit
//! ```
//!
//! `--measured FILE.csv`: columns `pressure_mpa,relative_density` (the loading branch, in-die;
//! other columns ignored; `#` lines are comments). The fit moves `compressibility` and
//! `hardening` (and `alpha_min` with `--fit alpha_min`) of the scene's material (or
//! `--material`'s) on `--scene` (default `assets/calibration_scene.ron`), pressed to the
//! measured curve's highest pressure, to the least rms difference in relative density at the
//! measured pressures. An evaluation presses `--fills` fills of the scene (default 4: the
//! granule seeds from the scene's on) and fits their mean density at each measured pressure:
//! one small bed's curve is one chaotic realisation of its fill. Each Nelder-Mead batch of
//! evaluations runs its fills' press runs on all cores.
//!
//! Writes to `--out`:
//! - `material.ron`: the fitted material (`Material::from_ron_file` reads it);
//! - `fit.csv`: `pressure_mpa, measured_relative_density, simulated_relative_density,
//!   simulated_spread` (the fills' mean and their standard deviation);
//! - `fit.png`: the two curves and their Heckel plots;
//! - `evaluations.csv`: every evaluation's parameters and residual;
//! - `summary.json`: the parameters, the residual, the fills' spread, the number of
//!   evaluations and press runs.
//!
//! `--emit-jobs DIR` writes the press runs as jobs for a batch scheduler instead
//! (`jobs.rs`: a scene file per evaluation, whose job presses all its fills, and
//! `DIR/manifest.txt`, one shell command a line); `--collect
//! DIR` reads their results and writes the next round or, once the optimiser has finished,
//! the fit: the same fit as in-process (`fit.rs` says why). docs/calibration.md has the
//! shipped materials' fits.
// With `f64`, Rapier's `Real` is `f64` and the casts to it are no-ops.
#![cfg_attr(feature = "f64", allow(clippy::unnecessary_cast))]

use std::process::ExitCode;

use clap::Parser;

mod app;
mod fit;
mod jobs;
mod output;

fn main() -> ExitCode {
    let args = app::Args::parse();
    match app::run(&args) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("calibrate: {e}");
            ExitCode::from(2)
        }
    }
}
