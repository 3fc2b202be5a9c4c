//! Calibrate a material from a measured in-die curve: a search of the hardening parameters'
//! plausible ranges through the law, then rounds that press the search's best on a small
//! calibration scene and search again from the presses near it, until the held curve matches.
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
//! `hardening` (only `compressibility` under `use_hardening: no`; and `alpha_min` with `--fit
//! alpha_min`) of the scene's material (or `--material`'s) on `--scene` (default
//! `assets/calibration_scene.ron`), with the scene's hardening model, pressed to the measured
//! curve's highest pressure, to the least rms difference in relative density at the measured
//! pressures. A press presses `--fills` fills of the scene (default 4) and reads their mean
//! density at each measured pressure: one small bed's curve is one chaotic realisation of its
//! fill. Each press fills the die afresh (granule seeds from the scene's on, `fills` more at
//! each press).
//!
//! The search (`rapier_powder::calibrate::search`) maps a press's held points onto any other
//! material through the law and reads the map's residual on grids over each parameter's range
//! (`--range NAME=LOW:HIGH`, default the plausible range of the scene's model); the first round
//! maps from the start, later rounds from the presses within 0.12 of the newest, until the
//! search's best is a point already pressed with the star about it (`fit.rs`), at most
//! `--max-rounds` presses past the start.
//!
//! Writes to `--out`:
//! - `material.ron`: the fitted material (`Material::from_ron_file` reads it);
//! - `fit.csv`: `pressure_mpa, measured_relative_density, simulated_relative_density,
//!   simulated_spread` (the fills' mean and their standard deviation);
//! - `fit.png`: the two curves and their Heckel plots;
//! - `evaluations.csv`: every press and every search candidate, its parameters and residual;
//! - `summary.json`: the parameters with their standard errors and correlation, the residual,
//!   the fills' spread, the rounds, the verdict.
//!
//! `--emit-jobs DIR` writes the presses as jobs for a batch scheduler instead (`jobs.rs`: a
//! scene file per press, whose job presses all its fills, and `DIR/manifest.txt`, one shell
//! command a line); `--collect DIR` reads their results and writes the next round's job or,
//! once the fit has settled, the fit: the same fit as in-process (`fit.rs` says why).
//! docs/calibration.md has the recoveries and the shipped materials' fits.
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
