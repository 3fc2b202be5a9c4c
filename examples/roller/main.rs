//! A roller driven across a layer of compactable granules in a tray.
//!
//! ```sh
//! cargo run --release --example roller -- --out out/roller
//! cargo run --release --example roller -- --quick --line-load 60 --vtk-every 500 --out out/roller_quick
//! ```
//!
//! The tray (a fixed floor and four walls) holds a layer of MCC-like granules, balls and
//! cubes, settled under gravity; two aluminium boxes rest on its rim and a steel ball on the
//! layer in a corner (ordinary rigid bodies: the law never touches them). A steel roller, a
//! dynamic cylinder across the track under a physical line load, rolls along the middle of
//! the tray and is lifted off. Writes to `--out`:
//! - `density_map.csv`: the layer's relative density on square cells (`x_mm` along the
//!   track, `z_mm` across), after the pass and once settled;
//! - `profile.csv`: along the track, the layer under the roller's length and beside it;
//! - `density_map.png`: the map coloured by relative density, the track outlined;
//! - `summary.json`: the scene, its numerics, the densities under and beside the track,
//!   the roller's sinkage and load, conservation figures, wall time;
//! - with `--vtk-every N`, `vtk/granules_<step>.vtk` snapshots for ParaView.
//!
//! The scene and its numbers are in `scene.rs` (docs/roller.md has a run's figures). Bad
//! arguments are errors naming the argument, its value and the allowed range (exit status 2,
//! no output written).
// With `f64`, Rapier's `Real` is `f64` and the casts to it are no-ops.
#![cfg_attr(feature = "f64", allow(clippy::unnecessary_cast))]

use std::process::ExitCode;

use clap::Parser;

mod app;
mod measure;
mod scene;

fn main() -> ExitCode {
    let args = app::Args::parse();
    match app::run(&args) {
        Ok(outcome) => {
            app::print_summary(&outcome.summary, &args.out);
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("roller: {e}");
            ExitCode::from(2)
        }
    }
}
