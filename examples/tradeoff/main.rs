//! The trade, measured: what each numerical knob of the punch press costs in wall time and
//! buys in accuracy.
//!
//! ```sh
//! cargo run --release --example tradeoff
//! cargo run --release --example tradeoff -- --quick --repeats 1
//! cargo run --release --example tradeoff -- --only default,travel_half,dt_half --repeats 1
//! cargo run --release --example tradeoff -- --fills 48 --out out/reference_fills
//! cargo run --release --example tradeoff -- --redraw out/tradeoff
//! ```
//!
//! Measured results (the study's table and figure, the reference over 48 fills, run times):
//! `docs/tradeoff.md`.
//!
//! # What it measures
//!
//! The punch press runs on a small scene, once per *variant*: the scene with one knob changed
//! (a named closure that edits the [`PressConfig`]). Every run is compared with the
//! `reference` run on the compaction curve read from its converged points (the punch at rest
//! after each stop-and-go hold, `converged = true` in the press's rows), and timed.
//!
//! The scene is `--config` (default `assets/punch_press.ron`) overridden to 300 granules,
//! a 5 mm bore and a 12 mm die, compressed to 250 MPa or a relative density of 0.93 (whichever
//! comes first), with a 200-step dwell and neither unloading nor ejection. `--quick` uses a
//! cheaper scene for a fast check of the pipeline: 150 granules, 3.5 mm bore, 10 mm die,
//! target 120 MPa (at 60 MPa it ends near D = 0.57, below every density the pressures are
//! compared at; at 120 MPa its errors at D = 0.8 and its densities at 100 MPa may still be
//! blank).
//!
//! # The reference
//!
//! `reference` is the finest setting: the punch travel per step divided by 4 (speed / 4, the
//! start, deceleration and hold steps x 4, so that each stop covers the same strain in four
//! times the steps) and `coupling.resize_tolerance` 0 (every collider follows its radius at
//! every step). Two variants halve its steps again: `reference_half` its travel per step (the
//! punch at half the speed, at the same time step) and `reference_dt_half` its time step
//! (every phase as long in time, the punch as fast: [`PressConfig::scale_time_step`]). How far
//! each moves it is how far the reference is from converged in that step (converged: under
//! 1%).
//!
//! One fill cannot say that: a 300-granule bed's held points scatter by 10-15% as force
//! chains form and give way, and halving a step gives another sequence of them. `--fills N`
//! runs `reference` and each `--against` variant (default `reference_half,reference_dt_half`;
//! any variant, the presets' `default` and `travel_x2` too) on N fills (seeds
//! `granules.seed` onwards, two presses at a time, each on one thread), and writes
//! `reference_fills.csv` (each run's steps and measures), `reference_fills_curves.csv` (every
//! run's held points) and `reference_fills.md`: for each measure (the pressure interpolated
//! at D 0.6, 0.7 and 0.8 and read off a `ln P - D` line through the held points with
//! 0.6 <= D <= 0.95 at 0.7 and 0.8; the density at 25, 50, 100 and 200 MPa; the Heckel yield
//! pressure), the change of the mean over the fills with its standard error (from the fills'
//! paired differences) and the paired differences' spread.
//!
//! # Variants
//!
//! | variant | change from the scene |
//! |---|---|
//! | `reference`, `reference_half`, `reference_dt_half` | above |
//! | `default` | none |
//! | `travel_x2`, `travel_half` | speed x 2 / x 0.5, deceleration and hold steps / 2 / x 2 |
//! | `relief_1` | `coupling.relief_factor` 1 (the return mapping's full relief of a granule and its neighbours shrinking alike; the default is 0.5) |
//! | `heckel_step_off` | `compression.increment_heckel` 0: a stop every `increment_strain` of the height, however loose the bed |
//! | `dt_half` | `numerics.dt_s` / 2 by [`PressConfig::scale_time_step`]: start, deceleration, hold and dwell steps x 2 and the approach's last travel per step / 2, every phase as long in time at the same speed (so the travel per step halves too) |
//! | `substeps_2`, `substeps_8` | `numerics.substeps` 2 / 8 (Rapier's solver iterations, `num_solver_iterations`) |
//! | `pgs_iterations_4` | `numerics.pgs_iterations` 4 (Rapier's `num_internal_pgs_iterations`, 1 by default: Gauss-Seidel iterations within a substep) |
//! | `stiffness_x2`, `stiffness_half` | `numerics.contact_frequency_hz` x / / sqrt 2 (contact stiffness x 2 / / 2) at the `default` run's stiffness scale |
//! | `granules_150`, `granules_600` | fewer / more granules of the same sizes in the same die (the die raised if the loose column needs it; a count the die refuses is replaced by the nearest one it accepts, and the row named after it) |
//! | `pressure_avg_1ms`, `relaxation_1ms` | `settings.pressure_avg_time` / `settings.alpha_relaxation_time` 1e-3 s (without `slow_compression` the relaxation time limits only the elastic dilation) |
//! | `slow_compression_1ms`, `slow_compression_10ms` | `settings.slow_compression` yes with `alpha_relaxation_time` 1e-3 / 1e-2 s: alpha follows its target by at most `dt / alpha_relaxation_time` a step, compacting too |
//! | `resize_tol_0`, `resize_tol_1e-3` | `coupling.resize_tolerance` 0 / 1e-3 |
//! | `serial`, `rayon` | `coupling.parallel_threshold` `usize::MAX` / 0: the law on one thread or on rayon's pool |
//!
//! Rapier's precision is a build feature, not a variant: the table is the precision the
//! example was built with (`f32` by default; `--no-default-features --features f64,report`
//! builds on `rapier3d-f64`), and its notes say which. Running it in both builds gives the
//! f32-against-f64 comparison (`docs/performance.md`).
//!
//! # Columns
//!
//! `table.csv` (every figure, blank where not defined) and `table.md` (printed at the end):
//!
//! | column | definition |
//! |---|---|
//! | wall time | median over `--repeats` runs of building the press and running it, s (the physics is deterministic, so every other column comes from the first run) |
//! | steps | Rapier steps of the run, fill and settle included |
//! | P@D0.8 | punch pressure at relative density 0.8, MPa, interpolated linearly between the converged points |
//! | ΔP@D | `100 (P(D) / P_ref(D) - 1)` at D = 0.6, 0.7, 0.8, %: blank when the converged points of either run do not span D |
//! | ΔD@P | `D(P) - D_ref(P)` at P = 25, 50, 100 MPa (absolute), `D(P)` interpolated on the converged points at the first crossing of P (on a bed this small the converged pressure is not monotone in D: force chains give way) |
//! | Py, ΔPy | Heckel yield pressure of the converged points ([`CompactionCurve::heckel`](rapier_powder::curve::CompactionCurve::heckel)), MPa, and `100 (Py / Py_ref - 1)`, %; blank when no window fits (`table.csv` adds `heckel_py_to_target_mpa`, the same fit on the points at or below the target pressure) |
//! | max overlap | `PressOutcome::max_overlap`: the largest contact overlap over compression and dwell, moving punch included, % of the radius |
//! | residual | upper punch force at the end of the dwell over that at its start (the converged point the compression ended on, taken the step before the dwell's first), % |
//! | combined | `max |ΔP|` over the three densities, % (blank when none is defined) |
//!
//! `table.md` ends with the variants' exact settings and notes: what could not be run, and
//! what the figures call for (converged points far above the target, Heckel fits that found
//! no window, overlaps past 5%). `curves.csv` holds every run's converged points (pressure,
//! density, forces, alpha, overlaps, granules in the die). `error_vs_time.png` plots the
//! combined error against the median wall time (log axis), each point labelled with its
//! variant, the Pareto front (the points no other beats in both wall time and error: the
//! fastest setting at each error) as red squares joined by a line, and an error more than
//! twice the next largest on the axis's top edge with its value in its label. `curves.png`
//! draws the converged curves of the travel-per-step, time-step and resize-tolerance variants
//! (points above twice the target pressure left out of the figure, not of the CSV).
//! `--redraw DIR` draws both figures again from a finished study's `table.csv` and
//! `curves.csv` (`curves.png` only if `curves.csv` is there), without running a press.
//!
//! Results go to a scratch folder next to `--out` (default `out/tradeoff/`) that replaces
//! `--out` only when everything succeeded. Presses run one at a time. Exit status 2 with one
//! error line on bad input (scene file, `--only` name, `--repeats 0`, a `--redraw` folder
//! without `table.csv`).
//!
//! | file | what it holds |
//! |---|---|
//! | `args.rs` | the command line, the small scene |
//! | `variants.rs` | the variants and their edits |
//! | `measure.rs` | running the variants; the held rows, the dwell's residual force |
//! | `table.rs` | `table.csv`, `table.md`, `curves.csv` |
//! | `figure.rs` | `error_vs_time.png`, `curves.png`, `--redraw` |
//! | `fills.rs` | `--fills` |

mod args;
mod figure;
mod fills;
mod measure;
mod table;
mod variants;

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use clap::Parser;
use rapier_powder::press::PressConfig;

use crate::args::{Args, scene};
use crate::fills::reference_over_fills;
use crate::measure::measure_all;
use crate::table::write_outputs;
use crate::variants::variants;

fn main() -> ExitCode {
    let args = Args::parse();
    match run(&args) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("tradeoff: {e}");
            ExitCode::from(2)
        }
    }
}

fn run(args: &Args) -> Result<(), Box<dyn std::error::Error>> {
    if args.repeats == 0 {
        return Err("--repeats must be at least 1".into());
    }
    let base = scene(args)?;
    if let Some(dir) = &args.redraw {
        let drawn = figure::redraw(dir, 2.0 * base.compression.target_pressure_mpa)?;
        println!("{} redrawn in {}", drawn.join(" and "), dir.display());
        return Ok(());
    }
    if let Some(fills) = args.fills {
        return reference_over_fills(args, &base, fills);
    }
    let mut notes = Vec::new();
    let mut list = variants(&base);
    if let Some(only) = &args.only {
        let mut keep = vec![false; list.len()];
        keep[0] = true; // the reference: every error column needs it
        for name in only {
            let name = name.trim();
            let Some(i) = list.iter().position(|v| v.key == name || v.name == name) else {
                let known: Vec<&str> = list.iter().map(|v| v.key).collect();
                return Err(format!(
                    "--only: unknown variant `{name}` (known: {})",
                    known.join(", ")
                )
                .into());
            };
            keep[i] = true;
        }
        if !only.iter().any(|n| n.trim() == "reference") {
            notes.push("the reference was added to --only: every error column needs it".into());
        }
        let mut k = keep.into_iter();
        list.retain(|_| k.next().unwrap_or(false));
    }
    notes.extend(list.iter().filter_map(|v| v.note.clone()));
    // Every variant's scene is checked before anything runs.
    let configs: Vec<PressConfig> = list
        .iter()
        .map(|v| {
            let mut c = base.clone();
            (v.apply)(&mut c);
            c.validate()
                .map(|()| c)
                .map_err(|e| format!("variant {}: {e}", v.name))
        })
        .collect::<Result<_, _>>()?;

    let scratch = scratch_dir(&args.out);
    let _ = std::fs::remove_dir_all(&scratch);
    std::fs::create_dir_all(&scratch)?;
    let result = measure_all(args, &list, &configs, &mut notes);
    let measured = match result {
        Ok(m) => m,
        Err(e) => {
            let _ = std::fs::remove_dir_all(&scratch);
            return Err(e);
        }
    };
    let scale_of = |name: &str| {
        measured
            .iter()
            .find(|m| m.name == name)
            .map(|m| m.outcome.stiffness_scale)
    };
    if let Some(s) = scale_of("default") {
        for name in ["stiffness_x2", "stiffness_half"] {
            if let Some(k) = scale_of(name) {
                notes.push(format!(
                    "{name}: stiffness scale {k:.6e} against the default run's {s:.6e} ({})",
                    if k == s { "equal" } else { "DIFFERENT" }
                ));
            }
        }
    }
    notes.push(format!(
        "f32 vs f64 Rapier: this table is {}; precision is a build feature, so the other \
         table comes from another build (`--no-default-features --features f64,report` for \
         f64; docs/performance.md compares both)",
        if cfg!(feature = "f64") {
            "f64 (rapier3d-f64)"
        } else {
            "f32 (rapier3d)"
        }
    ));
    notes.push(format!(
        "serial vs rayon: coupling.parallel_threshold switches the law only (the gather and \
         Rapier stay serial); the scene's {} granules are below the default threshold of \
         2048, so `default` already runs serial",
        base.granules.count
    ));
    if args.quick {
        notes.push(
            "--quick scene (150 granules, 3.5 mm bore, 10 mm die, 120 MPa): a pipeline check, \
             not the study"
                .into(),
        );
    }
    let written = write_outputs(&scratch, &base, &measured, &notes, args);
    let table = match written {
        Ok(t) => t,
        Err(e) => {
            let _ = std::fs::remove_dir_all(&scratch);
            return Err(e);
        }
    };
    publish(&scratch, &args.out)?;
    println!("{table}");
    println!("results in {}", args.out.display());
    Ok(())
}

/// Puts the finished scratch folder in `out`'s place; the previous result goes only then.
pub fn publish(scratch: &Path, out: &Path) -> std::io::Result<()> {
    let _ = std::fs::remove_dir_all(out);
    if let Some(parent) = out.parent() {
        std::fs::create_dir_all(parent)?;
    }
    std::fs::rename(scratch, out)
}

pub fn scratch_dir(out: &Path) -> PathBuf {
    let name = out
        .file_name()
        .map_or("tradeoff".into(), |n| n.to_string_lossy().into_owned());
    out.with_file_name(format!(".{name}.partial"))
}
