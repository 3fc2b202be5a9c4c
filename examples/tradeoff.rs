//! The trade, measured: what each numerical knob of the punch press costs in wall time and
//! buys in accuracy.
//!
//! ```sh
//! cargo run --release --example tradeoff
//! cargo run --release --example tradeoff -- --quick --repeats 1
//! cargo run --release --example tradeoff -- --only default,travel_half,dt_half --repeats 1
//! cargo run --release --example tradeoff -- --fills 48 --out out/reference_fills
//! ```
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
//! each moves it is how far the reference is from converged in that step (the issue asks for
//! under 1%).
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
//! paired differences) and the paired differences' spread. The reference and its two
//! halvings take about 54 s a fill on two cores (48 fills in about 43 minutes; with
//! `default,travel_x2` as well, 48 minutes, session 11).
//!
//! # Variants
//!
//! | variant | change from the scene |
//! |---|---|
//! | `reference`, `reference_half`, `reference_dt_half` | above |
//! | `default` | none |
//! | `travel_x2`, `travel_half` | speed x 2 / x 0.5, deceleration and hold steps / 2 / x 2 |
//! | `relief_1` | `coupling.relief_factor` 1 (the return mapping's relief of a granule and its neighbours shrinking alike, the default before 0.5) |
//! | `heckel_step_off` | `compression.increment_heckel` 0: a stop every `increment_strain` of the height, however loose the bed |
//! | `dt_half` | `numerics.dt_s` / 2 by [`PressConfig::scale_time_step`]: start, deceleration, hold and dwell steps x 2 and the approach's last travel per step / 2, every phase as long in time at the same speed (so the travel per step halves too) |
//! | `substeps_2`, `substeps_8` | `numerics.substeps` 2 / 8 (Rapier's solver iterations, `num_solver_iterations`) |
//! | `pgs_iterations_4` | `numerics.pgs_iterations` 4 (Rapier's `num_internal_pgs_iterations`, 1 by default: Gauss-Seidel iterations within a substep) |
//! | `stiffness_x2`, `stiffness_half` | `numerics.contact_frequency_hz` x / / sqrt 2 (contact stiffness x 2 / / 2) at the `default` run's force scale |
//! | `granules_150`, `granules_600` | fewer / more granules of the same sizes in the same die (the die raised if the loose column needs it; a count the die refuses is replaced by the nearest one it accepts, and the row named after it) |
//! | `pressure_avg_1ms`, `relaxation_1ms` | `settings.pressure_avg_time` / `settings.alpha_relaxation_time` 1e-3 s (without `slow_compression` the relaxation time limits only the elastic dilation) |
//! | `slow_compression_1ms`, `slow_compression_10ms` | `settings.slow_compression` yes with `alpha_relaxation_time` 1e-3 / 1e-2 s: alpha follows its target by at most `dt / alpha_relaxation_time` a step, compacting too |
//! | `resize_tol_0`, `resize_tol_1e-3` | `coupling.resize_tolerance` 0 / 1e-3 |
//! | `serial`, `rayon` | `coupling.parallel_threshold` `usize::MAX` / 0: the law on one thread or on rayon's pool |
//!
//! Rapier's precision is a build feature, not a variant: the table is the precision the
//! example was built with (`f32` by default; `--no-default-features --features f64,report`
//! builds on `rapier3d-f64`), and its notes say which. Running it in both builds gives the
//! f32-against-f64 comparison (README, "Cargo features").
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
//! | Py, ΔPy | Heckel yield pressure of the converged points ([`heckel_fit_auto`]), MPa, and `100 (Py / Py_ref - 1)`, %; blank when no window fits (`table.csv` adds `heckel_py_to_target_mpa`, the same fit on the points at or below the target pressure) |
//! | max overlap | `PressOutcome::max_overlap`: the largest contact overlap over compression and dwell, moving punch included, % of the radius |
//! | residual | upper punch force at the end of the dwell over that at its start (the converged point the compression ended on, taken the step before the dwell's first), % |
//! | combined | `max |ΔP|` over the three densities, % (blank when none is defined) |
//!
//! `table.md` ends with the variants' exact settings and notes: what could not be run, and
//! what the figures call for (converged points far above the target, Heckel fits that found
//! no window, overlaps past 5%). `curves.csv` holds every run's converged points (pressure,
//! density, forces, alpha, overlaps, granules in the die); `error_vs_time.png` plots the
//! combined error against the median wall time, one series per variant, and `curves.png` the
//! converged curves of the travel-per-step, time-step and resize-tolerance variants (points
//! above twice the target pressure left out of the figure, not of the CSV).
//!
//! On the 2-core development machine the full study takes about 5 minutes per repeat (15 with
//! the default `--repeats 3`), `--quick --repeats 1` under 3.
//!
//! Results go to a scratch folder next to `--out` (default `out/tradeoff/`) that replaces
//! `--out` only when everything succeeded. Presses run one at a time. Exit status 2 with one
//! error line on bad input (scene file, `--only` name, `--repeats 0`).

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

use clap::Parser;
use indicatif::{ProgressBar, ProgressStyle};
use rapier_powder::press::{Loading, Phase, Press, PressConfig, PressOutcome, PressRow};
use rapier_powder::report::fits::{HeckelFit, heckel_fit_auto, pressure_at_density};
use rapier_powder::report::{LinePlot, Mark, write_csv};
use serde::Serialize;

/// Run the punch press across its numerical knobs and compare every run with a reference.
#[derive(Parser, Debug)]
#[command(version, about)]
struct Args {
    /// The scene (RON) the small scene is derived from.
    #[arg(long, default_value = "assets/punch_press.ron")]
    config: PathBuf,
    /// Output folder.
    #[arg(long, default_value = "out/tradeoff")]
    out: PathBuf,
    /// Runs of each variant; the wall time column is their median.
    #[arg(long, default_value_t = 3)]
    repeats: usize,
    /// Run only these variants (comma-separated names; the reference always runs).
    #[arg(long, value_delimiter = ',')]
    only: Option<Vec<String>>,
    /// A cheaper scene for a fast check: 150 granules, 3.5 mm bore, 10 mm die, 120 MPa.
    #[arg(long)]
    quick: bool,
    /// No progress bar.
    #[arg(long)]
    quiet: bool,
    /// Instead of the study: the reference's own convergence over this many fills (seeds
    /// `granules.seed` onwards), `reference` and each `--against` variant on each, two presses
    /// at a time; writes `reference_fills.csv` and `reference_fills.md`.
    #[arg(long)]
    fills: Option<usize>,
    /// With `--fills`: the variants compared with `reference` on every fill (comma-separated).
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "reference_half,reference_dt_half"
    )]
    against: Vec<String>,
}

/// Relative densities at which the punch pressures are compared.
const DENSITIES: [f64; 3] = [0.6, 0.7, 0.8];
/// Punch pressures at which the relative densities are compared, MPa.
const PRESSURES: [f64; 3] = [25.0, 50.0, 100.0];

/// One knob setting: a name, what it changes, and the edit.
struct Variant {
    /// The name `--only` takes.
    key: &'static str,
    /// The name in the table (the key, or the granule count actually run).
    name: String,
    change: String,
    /// What the table's notes should say about it.
    note: Option<String>,
    apply: Box<dyn Fn(&mut PressConfig)>,
}

impl Variant {
    fn new(
        key: &'static str,
        change: String,
        apply: impl Fn(&mut PressConfig) + 'static,
    ) -> Variant {
        Variant {
            key,
            name: key.into(),
            change,
            note: None,
            apply: Box::new(apply),
        }
    }
}

/// What one variant measured (its first run) and its wall times.
struct Measured {
    name: String,
    change: String,
    outcome: PressOutcome,
    rows: Vec<PressRow>,
    wall_s: Vec<f64>,
}

/// A row of `table.csv`. `None` is a blank cell.
#[derive(Serialize)]
struct TableRow {
    variant: String,
    change: String,
    wall_time_median_s: f64,
    wall_time_min_s: f64,
    wall_time_max_s: f64,
    repeats: usize,
    steps: usize,
    #[serde(rename = "p_at_d0.6_mpa")]
    p_at_d06: Option<f64>,
    #[serde(rename = "p_at_d0.7_mpa")]
    p_at_d07: Option<f64>,
    #[serde(rename = "p_at_d0.8_mpa")]
    p_at_d08: Option<f64>,
    #[serde(rename = "p_err_at_d0.6_pct")]
    p_err_d06: Option<f64>,
    #[serde(rename = "p_err_at_d0.7_pct")]
    p_err_d07: Option<f64>,
    #[serde(rename = "p_err_at_d0.8_pct")]
    p_err_d08: Option<f64>,
    d_at_25_mpa: Option<f64>,
    d_at_50_mpa: Option<f64>,
    d_at_100_mpa: Option<f64>,
    d_err_at_25_mpa: Option<f64>,
    d_err_at_50_mpa: Option<f64>,
    d_err_at_100_mpa: Option<f64>,
    heckel_py_mpa: Option<f64>,
    heckel_r_squared: Option<f64>,
    heckel_range_lo_mpa: Option<f64>,
    heckel_range_hi_mpa: Option<f64>,
    heckel_py_err_pct: Option<f64>,
    /// The same fit on the converged points at or below the target pressure only.
    heckel_py_to_target_mpa: Option<f64>,
    heckel_py_to_target_err_pct: Option<f64>,
    max_overlap_pct: f64,
    residual_force_after_dwell_pct: Option<f64>,
    combined_err_pct: Option<f64>,
    max_punch_pressure_mpa: f64,
    final_relative_density: f64,
    force_scale: f64,
}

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

/// The small scene the study runs on.
fn scene(args: &Args) -> Result<PressConfig, Box<dyn std::error::Error>> {
    let mut c = PressConfig::from_ron_file(&args.config)?;
    if args.quick {
        c.granules.count = 150;
        c.die.bore_diameter_mm = 3.5;
        c.die.height_mm = 10.0;
        c.die.feed_frame_mm = 0.0;
        c.compression.target_pressure_mpa = 120.0;
    } else {
        c.granules.count = 300;
        c.die.bore_diameter_mm = 5.0;
        c.die.height_mm = 12.0;
        c.die.feed_frame_mm = 0.0;
        c.compression.target_pressure_mpa = 250.0;
    }
    c.compression.target_relative_density = 0.93;
    c.phases.dwell = true;
    c.phases.dwell_steps = 200;
    c.phases.unloading = false;
    c.phases.ejection = false;
    if !c.compression.loading.is_kinematic() {
        return Err(format!(
            "{}: the study needs a kinematic punch (compression.loading: displacement(...) or \
             strain_rate(...))",
            args.config.display()
        )
        .into());
    }
    c.validate()?;
    Ok(c)
}

/// Sets the granule count, raising the die when the loose column needs it.
fn set_count(c: &mut PressConfig, n: usize) {
    c.granules.count = n;
    let volume: f64 = c
        .radii_m()
        .iter()
        .map(|r| 4.0 / 3.0 * std::f64::consts::PI * r.powi(3))
        .sum();
    let bore_r = 0.5e-3 * c.die.bore_diameter_mm;
    // The press's own rule: the loose column (solid fraction 0.3 of balls) must fit.
    let column_mm = 1e3 * volume / 0.3 / (std::f64::consts::PI * bore_r * bore_r);
    if column_mm > c.die.height_mm {
        c.die.height_mm = (1.05 * column_mm * 2.0).ceil() / 2.0;
    }
}

/// The punch's speed, or its strain rate, times `k`, in words.
fn speed_of(c: &PressConfig, k: f64) -> String {
    match c.compression.loading {
        Loading::Displacement { speed_mm_per_s } => format!("speed {} mm/s", speed_mm_per_s * k),
        Loading::StrainRate { per_s } => format!("strain rate {} /s", per_s * k),
        Loading::Force { .. } => "force-driven".into(),
    }
}

/// The variants, in run order.
fn variants(base: &PressConfig) -> Vec<Variant> {
    let (decel, hold) = (base.compression.decel_steps, base.compression.hold_steps);
    let tol = base.compression.stop_tolerance;
    let travel = |k: f64| {
        format!(
            "{}, decel {} and hold {} steps, stop tolerance {:e} (travel per step x {k})",
            speed_of(base, k),
            ((decel as f64 / k).round() as usize).max(1),
            ((hold as f64 / k).round() as usize).max(1),
            tol * k
        )
    };
    // `PressConfig::scale_time_step(0.5)` after `scale_travel(k)`, in words (read off the
    // scaled scene itself).
    let time_step_halved = |k: f64| {
        let mut c = base.clone();
        c.scale_travel(k);
        c.scale_time_step(0.5);
        let p = &c.compression;
        format!(
            "dt {:e} s, start {}, decel {}, hold {}, dwell {} steps, stop tolerance {:e} (time \
             step / 2: every phase as long in time, the punch as fast)",
            c.numerics.dt_s,
            p.accel_steps.unwrap_or(p.decel_steps),
            p.decel_steps,
            p.hold_steps,
            c.phases.dwell_steps,
            p.stop_tolerance
        )
    };
    // The default run's force scale (from the overlap bound when the scene says 0), which
    // the stiffness variants keep.
    let scale = base.force_scale();
    let f = base.numerics.contact_frequency_hz;
    let sqrt2 = 2f64.sqrt();

    let mut list = vec![
        Variant::new(
            "reference",
            format!("{}, resize_tolerance 0", travel(0.25)),
            |c| {
                c.scale_travel(0.25);
                c.coupling.resize_tolerance = 0.0;
            },
        ),
        Variant::new(
            "reference_half",
            format!("{}, resize_tolerance 0", travel(0.125)),
            |c| {
                c.scale_travel(0.125);
                c.coupling.resize_tolerance = 0.0;
            },
        ),
        Variant::new(
            "reference_dt_half",
            format!(
                "{}, resize_tolerance 0, then {}",
                travel(0.25),
                time_step_halved(0.25)
            ),
            |c| {
                c.scale_travel(0.25);
                c.coupling.resize_tolerance = 0.0;
                c.scale_time_step(0.5);
            },
        ),
        Variant::new("default", "the scene as it is".into(), |_| {}),
        Variant::new("travel_x2", travel(2.0), |c| c.scale_travel(2.0)),
        Variant::new("travel_half", travel(0.5), |c| c.scale_travel(0.5)),
        Variant::new(
            "relief_1",
            "coupling.relief_factor 1 (the relief of a granule and its neighbours shrinking alike)"
                .into(),
            |c| c.coupling.relief_factor = 1.0,
        ),
        Variant::new(
            "heckel_step_off",
            format!(
                "compression.increment_heckel 0 (a stop every {} of the height)",
                base.compression.increment_strain
            ),
            |c| c.compression.increment_heckel = 0.0,
        ),
        Variant::new("dt_half", time_step_halved(1.0), |c| c.scale_time_step(0.5)),
        Variant::new("substeps_2", "numerics.substeps 2".into(), |c| {
            c.numerics.substeps = 2
        }),
        Variant::new("substeps_8", "numerics.substeps 8".into(), |c| {
            c.numerics.substeps = 8
        }),
        Variant::new(
            "pgs_iterations_4",
            "numerics.pgs_iterations 4 (Rapier's Gauss-Seidel iterations a substep)".into(),
            |c| c.numerics.pgs_iterations = 4,
        ),
        Variant::new(
            "stiffness_x2",
            format!(
                "contact frequency {:.0} Hz (k x 2), force_scale {scale:.4e}",
                f * sqrt2
            ),
            |c| c.scale_contact_stiffness(2.0, false),
        ),
        Variant::new(
            "stiffness_half",
            format!(
                "contact frequency {:.0} Hz (k / 2), force_scale {scale:.4e}",
                f / sqrt2
            ),
            move |c| {
                c.numerics.contact_frequency_hz /= sqrt2;
                c.coupling.force_scale = scale;
            },
        ),
    ];
    for (key, n) in [("granules_150", 150usize), ("granules_600", 600)] {
        let mut c = base.clone();
        set_count(&mut c, n);
        let (name, count, note) = match c.validate() {
            Ok(()) => (key.to_string(), n, None),
            Err(e) => {
                // The nearest count the die accepts, searched toward the scene's own.
                let step: isize = if n < base.granules.count { 1 } else { -1 };
                let mut m = n as isize;
                let accepted = loop {
                    m += step;
                    let mut t = base.clone();
                    set_count(&mut t, m as usize);
                    if t.validate().is_ok() || m as usize == base.granules.count {
                        break m as usize;
                    }
                };
                let note = format!(
                    "{key}: refused by the scene's validation ({e}); run with {accepted} \
                     granules instead, the nearest count the die accepts, as granules_{accepted}"
                );
                (format!("granules_{accepted}"), accepted, Some(note))
            }
        };
        set_count(&mut c, count);
        let raised = if c.die.height_mm > base.die.height_mm {
            format!(", die raised to {} mm", c.die.height_mm)
        } else {
            String::new()
        };
        list.push(Variant {
            key,
            name,
            change: format!("{count} granules{raised}"),
            note,
            apply: Box::new(move |c| set_count(c, count)),
        });
    }
    list.extend([
        Variant::new(
            "pressure_avg_1ms",
            "settings.pressure_avg_time 1e-3 s".into(),
            |c| c.settings.pressure_avg_time = 1e-3,
        ),
        Variant::new(
            "relaxation_1ms",
            "settings.alpha_relaxation_time 1e-3 s".into(),
            |c| c.settings.alpha_relaxation_time = 1e-3,
        ),
        Variant::new(
            "slow_compression_1ms",
            "settings.slow_compression yes, alpha_relaxation_time 1e-3 s (alpha moves by at most \
             dt / 1 ms a step, compacting too)"
                .into(),
            |c| {
                c.settings.slow_compression = true;
                c.settings.alpha_relaxation_time = 1e-3;
            },
        ),
        Variant::new(
            "slow_compression_10ms",
            "settings.slow_compression yes, alpha_relaxation_time 1e-2 s".into(),
            |c| {
                c.settings.slow_compression = true;
                c.settings.alpha_relaxation_time = 1e-2;
            },
        ),
        Variant::new("resize_tol_0", "coupling.resize_tolerance 0".into(), |c| {
            c.coupling.resize_tolerance = 0.0
        }),
        Variant::new(
            "resize_tol_1e-3",
            "coupling.resize_tolerance 1e-3".into(),
            |c| c.coupling.resize_tolerance = 1e-3,
        ),
        Variant::new(
            "serial",
            "coupling.parallel_threshold usize::MAX (law on one thread)".into(),
            |c| c.coupling.parallel_threshold = usize::MAX,
        ),
        Variant::new(
            "rayon",
            format!(
                "coupling.parallel_threshold 0 (law on rayon's pool, {} threads)",
                rayon::current_num_threads()
            ),
            |c| c.coupling.parallel_threshold = 0,
        ),
    ]);
    list
}

fn run(args: &Args) -> Result<(), Box<dyn std::error::Error>> {
    if args.repeats == 0 {
        return Err("--repeats must be at least 1".into());
    }
    let base = scene(args)?;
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
            .map(|m| m.outcome.force_scale)
    };
    if let Some(s) = scale_of("default") {
        for name in ["stiffness_x2", "stiffness_half"] {
            if let Some(k) = scale_of(name) {
                notes.push(format!(
                    "{name}: force scale {k:.6e} against the default run's {s:.6e} ({})",
                    if k == s { "equal" } else { "DIFFERENT" }
                ));
            }
        }
    }
    notes.push(format!(
        "f32 vs f64 Rapier: this table is {}; precision is a build feature, so the other \
         table comes from another build (`--no-default-features --features f64,report` for \
         f64; README compares both)",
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

/// Runs every variant `--repeats` times, one press at a time, in rounds (all variants, then
/// all again), so a slow spell of the machine spreads over the variants instead of hitting
/// one.
fn measure_all(
    args: &Args,
    list: &[Variant],
    configs: &[PressConfig],
    notes: &mut Vec<String>,
) -> Result<Vec<Measured>, Box<dyn std::error::Error>> {
    let total = (list.len() * args.repeats) as u64;
    let bar = if args.quiet {
        ProgressBar::hidden()
    } else {
        ProgressBar::new(total)
    };
    bar.set_style(ProgressStyle::with_template(
        "{elapsed_precise} [{bar:30}] {pos}/{len} runs  {msg}",
    )?);
    let mut measured: Vec<Option<Measured>> = list.iter().map(|_| None).collect();
    for round in 0..args.repeats {
        for (i, (v, config)) in list.iter().zip(configs).enumerate() {
            let label = format!("{} (run {}/{})", v.name, round + 1, args.repeats);
            bar.set_message(label.clone());
            let started = Instant::now();
            let mut press = Press::new(config.clone()).map_err(|e| format!("{}: {e}", v.name))?;
            let outcome = press
                .run(|press, phase| {
                    if press.steps().is_multiple_of(1000) {
                        bar.set_message(format!("{label}: step {} {phase:?}", press.steps()));
                    }
                })
                .map_err(|e| format!("{}: {e}", v.name))?;
            let wall = started.elapsed().as_secs_f64();
            match &mut measured[i] {
                None => {
                    measured[i] = Some(Measured {
                        name: v.name.clone(),
                        change: v.change.clone(),
                        outcome,
                        rows: press.rows().to_vec(),
                        wall_s: vec![wall],
                    });
                }
                Some(m) => {
                    if m.outcome != outcome || m.rows.as_slice() != press.rows() {
                        notes.push(format!(
                            "{}: run {} differs from run 1 (the physics columns are run 1's)",
                            v.name,
                            round + 1
                        ));
                    }
                    m.wall_s.push(wall);
                }
            }
            bar.inc(1);
        }
    }
    bar.finish_and_clear();
    Ok(measured.into_iter().flatten().collect())
}

/// The converged compression points as `(D, P)`, in the order recorded.
fn converged(rows: &[PressRow]) -> Vec<(f64, f64)> {
    rows.iter()
        .filter(|r| r.phase == Phase::Compression && r.converged)
        .map(|r| (r.relative_density, r.punch_pressure_mpa))
        .collect()
}

/// Linear interpolation of `y` at `x` on the first segment of `points` that spans it.
fn interpolate(points: &[(f64, f64)], x: f64) -> Option<f64> {
    points.windows(2).find_map(|w| {
        let ((x0, y0), (x1, y1)) = (w[0], w[1]);
        (x0 <= x && x <= x1 && x1 > x0).then(|| y0 + (y1 - y0) * (x - x0) / (x1 - x0))
    })
}

/// Upper punch force at the end of the dwell over that at its start, %.
fn residual_force(rows: &[PressRow]) -> Option<f64> {
    // The compression's last row is its last converged point, measured with the punch at
    // rest the step before the dwell's first; the dwell ends with a forced row.
    let start = rows
        .iter()
        .rfind(|r| r.phase == Phase::Compression && r.converged)?;
    let end = rows.iter().rfind(|r| r.phase == Phase::Dwell)?;
    (start.upper_force_n > 0.0).then(|| 100.0 * end.upper_force_n / start.upper_force_n)
}

/// The Heckel fit of the converged points with `0 < P <= p_max` ([`heckel_of_curve`]).
fn heckel(rows: &[PressRow], p_max: f64) -> Option<HeckelFit> {
    heckel_of_curve(&converged(rows), p_max)
}

/// The Heckel fit of held points `(D, P)` with `0 < P <= p_max`.
fn heckel_of_curve(curve: &[(f64, f64)], p_max: f64) -> Option<HeckelFit> {
    let pd: Vec<(f64, f64)> = curve
        .iter()
        .filter(|&&(_, p)| p > 0.0 && p <= p_max)
        .map(|&(d, p)| (p, d))
        .collect();
    heckel_fit_auto(&pd)
}

fn median(xs: &[f64]) -> f64 {
    let mut v = xs.to_vec();
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

fn table_rows(measured: &[Measured], target_mpa: f64) -> Vec<TableRow> {
    let reference = measured.iter().find(|m| m.name == "reference");
    let ref_dp = reference.map(|m| converged(&m.rows)).unwrap_or_default();
    let ref_pd: Vec<(f64, f64)> = ref_dp.iter().map(|&(d, p)| (p, d)).collect();
    let ref_py = reference
        .and_then(|m| heckel(&m.rows, f64::INFINITY))
        .map(|h| h.yield_pressure_mpa);
    let ref_py_to_target = reference
        .and_then(|m| heckel(&m.rows, target_mpa))
        .map(|h| h.yield_pressure_mpa);
    measured
        .iter()
        .map(|m| {
            let dp = converged(&m.rows);
            let pd: Vec<(f64, f64)> = dp.iter().map(|&(d, p)| (p, d)).collect();
            let p_at = DENSITIES.map(|d| interpolate(&dp, d));
            let p_err = DENSITIES.map(|d| {
                let p = interpolate(&dp, d)?;
                let pr = interpolate(&ref_dp, d)?;
                Some(100.0 * (p / pr - 1.0))
            });
            let d_at = PRESSURES.map(|p| interpolate(&pd, p));
            let d_err = PRESSURES.map(|p| Some(interpolate(&pd, p)? - interpolate(&ref_pd, p)?));
            let h = heckel(&m.rows, f64::INFINITY);
            let ht = heckel(&m.rows, target_mpa).map(|h| h.yield_pressure_mpa);
            let combined = p_err.iter().flatten().map(|e| e.abs()).reduce(f64::max);
            let o = &m.outcome;
            TableRow {
                variant: m.name.clone(),
                change: m.change.clone(),
                wall_time_median_s: median(&m.wall_s),
                wall_time_min_s: m.wall_s.iter().copied().fold(f64::INFINITY, f64::min),
                wall_time_max_s: m.wall_s.iter().copied().fold(0.0, f64::max),
                repeats: m.wall_s.len(),
                steps: o.steps,
                p_at_d06: p_at[0],
                p_at_d07: p_at[1],
                p_at_d08: p_at[2],
                p_err_d06: p_err[0],
                p_err_d07: p_err[1],
                p_err_d08: p_err[2],
                d_at_25_mpa: d_at[0],
                d_at_50_mpa: d_at[1],
                d_at_100_mpa: d_at[2],
                d_err_at_25_mpa: d_err[0],
                d_err_at_50_mpa: d_err[1],
                d_err_at_100_mpa: d_err[2],
                heckel_py_mpa: h.map(|h| h.yield_pressure_mpa),
                heckel_r_squared: h.map(|h| h.r_squared),
                heckel_range_lo_mpa: h.map(|h| h.pressure_range_mpa.0),
                heckel_range_hi_mpa: h.map(|h| h.pressure_range_mpa.1),
                heckel_py_err_pct: h
                    .zip(ref_py)
                    .map(|(h, r)| 100.0 * (h.yield_pressure_mpa / r - 1.0)),
                heckel_py_to_target_mpa: ht,
                heckel_py_to_target_err_pct: ht
                    .zip(ref_py_to_target)
                    .map(|(h, r)| 100.0 * (h / r - 1.0)),
                max_overlap_pct: 100.0 * o.max_overlap,
                residual_force_after_dwell_pct: residual_force(&m.rows),
                combined_err_pct: combined,
                max_punch_pressure_mpa: o.max_punch_pressure_mpa,
                final_relative_density: o.final_relative_density,
                force_scale: o.force_scale,
            }
        })
        .collect()
}

/// A cell: the value with `prec` decimals (signed when `signed`), blank when absent.
fn cell(x: Option<f64>, prec: usize, signed: bool) -> String {
    match x {
        Some(v) if signed => format!("{v:+.prec$}"),
        Some(v) => format!("{v:.prec$}"),
        None => String::new(),
    }
}

fn markdown(base: &PressConfig, rows: &[TableRow], notes: &[String], args: &Args) -> String {
    let mut s = String::new();
    let reference = rows.iter().find(|r| r.variant == "reference");
    s.push_str(&format!(
        "Errors against `reference` = the finest setting: {}. Scene: {} granules, {} mm bore, \
         {} mm die, to {} MPa or D = {}, dwell {} steps. Wall time: median of {} run(s).\n\n",
        reference.map_or("(not run)", |r| r.change.as_str()),
        base.granules.count,
        base.die.bore_diameter_mm,
        base.die.height_mm,
        base.compression.target_pressure_mpa,
        base.compression.target_relative_density,
        base.phases.dwell_steps,
        args.repeats,
    ));
    s.push_str(
        "| variant | wall (s) | steps | P@D0.8 (MPa) | ΔP@D0.6 (%) | ΔP@D0.7 (%) | ΔP@D0.8 (%) \
         | ΔD@25 MPa | ΔD@50 MPa | ΔD@100 MPa | Py (MPa) | ΔPy (%) | max overlap (%) \
         | residual F after dwell (%) | combined (%) |\n",
    );
    s.push_str("|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n");
    for r in rows {
        s.push_str(&format!(
            "| {} | {:.1} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {:.2} | {} | {} |\n",
            r.variant,
            r.wall_time_median_s,
            r.steps,
            cell(r.p_at_d08, 1, false),
            cell(r.p_err_d06, 2, true),
            cell(r.p_err_d07, 2, true),
            cell(r.p_err_d08, 2, true),
            cell(r.d_err_at_25_mpa, 4, true),
            cell(r.d_err_at_50_mpa, 4, true),
            cell(r.d_err_at_100_mpa, 4, true),
            cell(r.heckel_py_mpa, 1, false),
            cell(r.heckel_py_err_pct, 2, true),
            r.max_overlap_pct,
            cell(r.residual_force_after_dwell_pct, 2, false),
            cell(r.combined_err_pct, 2, false),
        ));
    }
    s.push_str("\nVariants:\n\n");
    for r in rows {
        s.push_str(&format!("- `{}`: {}\n", r.variant, r.change));
    }
    let halvings: Vec<String> = [
        ("reference_half", "its travel per step"),
        ("reference_dt_half", "its time step"),
    ]
    .iter()
    .filter_map(|(key, what)| {
        let r = rows.iter().find(|r| r.variant == *key)?;
        Some(format!(
            "halving {what} changes the punch pressure by up to {} %",
            cell(r.combined_err_pct, 2, false)
        ))
    })
    .collect();
    if !halvings.is_empty() {
        s.push_str(&format!(
            "\nIs the reference converged? On this one fill {} at D = 0.6-0.8 (the issue wants \
             under 1 %); one fill's held points scatter by 10-15%, so the answer is the mean \
             over fills: `--fills N`.\n",
            halvings.join(", ")
        ));
    }
    s.push_str("\nNotes:\n\n");
    for n in notes {
        s.push_str(&format!("- {n}\n"));
    }
    s
}

/// One row of `curves.csv`.
#[derive(Serialize)]
struct CurvePoint<'a> {
    variant: &'a str,
    step: usize,
    punch_pressure_mpa: f64,
    relative_density: f64,
    compact_height_mm: f64,
    upper_force_n: f64,
    lower_force_n: f64,
    wall_friction_n: f64,
    radial_wall_pressure_mpa: f64,
    mean_alpha: f64,
    max_alpha: f64,
    max_overlap: f64,
    mean_overlap: f64,
    granules_in_die: usize,
}

fn write_outputs(
    out: &Path,
    base: &PressConfig,
    measured: &[Measured],
    notes: &[String],
    args: &Args,
) -> Result<String, Box<dyn std::error::Error>> {
    let target = base.compression.target_pressure_mpa;
    let rows = table_rows(measured, target);
    write_csv(&out.join("table.csv"), &rows)?;
    let mut notes = notes.to_vec();
    notes.extend(data_notes(measured, &rows, target));
    let md = markdown(base, &rows, &notes, args);
    std::fs::write(out.join("table.md"), &md)?;

    let points: Vec<CurvePoint> = measured
        .iter()
        .flat_map(|m| {
            m.rows
                .iter()
                .filter(|r| r.phase == Phase::Compression && r.converged)
                .map(|r| CurvePoint {
                    variant: &m.name,
                    step: r.step,
                    punch_pressure_mpa: r.punch_pressure_mpa,
                    relative_density: r.relative_density,
                    compact_height_mm: r.compact_height_mm,
                    upper_force_n: r.upper_force_n,
                    lower_force_n: r.lower_force_n,
                    wall_friction_n: r.wall_friction_n,
                    radial_wall_pressure_mpa: r.radial_wall_pressure_mpa,
                    mean_alpha: r.mean_alpha,
                    max_alpha: r.max_alpha,
                    max_overlap: r.max_overlap,
                    mean_overlap: r.mean_overlap,
                    granules_in_die: r.granules_in_die,
                })
        })
        .collect();
    write_csv(&out.join("curves.csv"), &points)?;

    let mut plot = LinePlot::new(
        "Combined error against wall time (error: max |dP| at D = 0.6, 0.7, 0.8 vs reference)",
        "wall time, median (s)",
        "combined error (%)",
    );
    plot.size = (1200, 800);
    // The zero line runs past the slowest run so that the legend (drawn in the lower right)
    // sits beside the points instead of on them.
    let t_max = rows
        .iter()
        .map(|r| r.wall_time_median_s)
        .fold(0.0, f64::max);
    plot = plot.with(
        "0 % (the reference, by definition)",
        vec![(0.0, 0.0), (1.35 * t_max, 0.0)],
        Mark::Line,
    );
    for r in &rows {
        if let Some(e) = r.combined_err_pct {
            plot = plot.with(&r.variant, vec![(r.wall_time_median_s, e)], Mark::Dots);
        }
    }
    plot.write_png(&out.join("error_vs_time.png"))?;

    // Converged points far above the target (a jammed bed's last increment) would squash the
    // axis: they are left out of the figure and kept in curves.csv.
    let clip = 2.0 * target;
    let mut curves = LinePlot::new(
        &format!(
            "Converged compaction curves (points above {clip:.0} MPa not drawn: see curves.csv)"
        ),
        "upper punch pressure (MPa)",
        "relative density",
    );
    curves.size = (1200, 800);
    for m in measured.iter().filter(|m| {
        matches!(
            m.name.as_str(),
            "reference"
                | "reference_half"
                | "default"
                | "travel_x2"
                | "travel_half"
                | "dt_half"
                | "resize_tol_0"
                | "resize_tol_1e-3"
        )
    }) {
        let pd = converged(&m.rows)
            .into_iter()
            .filter(|&(_, p)| p <= clip)
            .map(|(d, p)| (p, d))
            .collect();
        curves = curves.with(&m.name, pd, Mark::Line);
    }
    curves.write_png(&out.join("curves.png"))?;
    Ok(md)
}

/// What the table's figures themselves call for: converged points far above the target,
/// Heckel fits that found no window, overlaps past the press's 5% bound.
fn data_notes(measured: &[Measured], rows: &[TableRow], target_mpa: f64) -> Vec<String> {
    let mut notes = Vec::new();
    let jumps: Vec<String> = measured
        .iter()
        .filter_map(|m| {
            let dp = converged(&m.rows);
            let &(d, p) = dp.iter().max_by(|a, b| a.1.total_cmp(&b.1))?;
            (p > 2.0 * target_mpa).then(|| format!("{} {p:.0} MPa at D {d:.3}", m.name))
        })
        .collect();
    if !jumps.is_empty() {
        notes.push(format!(
            "converged points above twice the {target_mpa:.0} MPa target (the compression stops \
             at the first converged point past the target; one 6% increment took these runs \
             from below it to): {}",
            jumps.join(", ")
        ));
    }
    let no_fit: Vec<&str> = rows
        .iter()
        .filter(|r| r.heckel_py_mpa.is_none())
        .map(|r| r.variant.as_str())
        .collect();
    if !no_fit.is_empty() {
        notes.push(format!(
            "Py blank: heckel_fit_auto found no window of 3 or more converged points (its \
             windows are fractions of the largest pressure, which the last point sets): {}; \
             table.csv's heckel_py_to_target_mpa fits the points at or below the target only",
            no_fit.join(", ")
        ));
    }
    let over: Vec<String> = rows
        .iter()
        .filter(|r| r.max_overlap_pct > 5.0)
        .map(|r| format!("{} {:.1}%", r.variant, r.max_overlap_pct))
        .collect();
    if !over.is_empty() {
        notes.push(format!(
            "max overlap above the 5% bound: {}",
            over.join(", ")
        ));
    }
    notes
}

/// What a `--fills` measure reads off one run's held points.
#[derive(Clone, Copy)]
enum Quantity {
    /// The pressure at this density, interpolated between two held points, MPa.
    PressureAt(f64),
    /// The pressure at this density off one `ln P - D` line through the held points with
    /// `FILL_FIT_RANGE.0 <= D <= FILL_FIT_RANGE.1` ([`pressure_at_density`], as
    /// `tests/convergence.rs` reads its curve), MPa.
    PressureFitAt(f64),
    /// The density at this pressure (MPa), interpolated at its first crossing, as the study's
    /// `ΔD@P`.
    DensityAt(f64),
    /// The Heckel yield pressure of all the held points ([`heckel_fit_auto`]), MPa.
    HeckelPy,
}

/// What `--fills` compares: its CSV column and the quantity.
const FILL_MEASURES: [(&str, Quantity); 10] = [
    ("p_at_d0.6_mpa", Quantity::PressureAt(0.6)),
    ("p_at_d0.7_mpa", Quantity::PressureAt(0.7)),
    ("p_at_d0.8_mpa", Quantity::PressureAt(0.8)),
    ("p_fit_at_d0.7_mpa", Quantity::PressureFitAt(0.7)),
    ("p_fit_at_d0.8_mpa", Quantity::PressureFitAt(0.8)),
    ("d_at_25_mpa", Quantity::DensityAt(25.0)),
    ("d_at_50_mpa", Quantity::DensityAt(50.0)),
    ("d_at_100_mpa", Quantity::DensityAt(100.0)),
    ("d_at_200_mpa", Quantity::DensityAt(200.0)),
    ("heckel_py_mpa", Quantity::HeckelPy),
];
/// The held points the `--fills` line goes through: above the loose bed's rearrangement, up
/// to the stroke's end (D 0.84-0.91 on the study scene).
const FILL_FIT_RANGE: (f64, f64) = (0.6, 0.95);

/// The [`FILL_MEASURES`] of one run's held points `(D, P)`; `None` where the curve does not
/// reach the density or pressure, or no Heckel window fits.
fn fill_measures(curve: &[(f64, f64)]) -> [Option<f64>; FILL_MEASURES.len()] {
    let pd: Vec<(f64, f64)> = curve.iter().map(|&(d, p)| (p, d)).collect();
    FILL_MEASURES.map(|(_, q)| match q {
        Quantity::PressureAt(d) => interpolate(curve, d),
        Quantity::PressureFitAt(d) => pressure_at_density(&pd, d, FILL_FIT_RANGE),
        Quantity::DensityAt(p) => interpolate(&pd, p),
        Quantity::HeckelPy => heckel_of_curve(curve, f64::INFINITY).map(|h| h.yield_pressure_mpa),
    })
}

/// A held point of one fill's run.
#[derive(Serialize)]
struct FillCurvePoint {
    seed: u64,
    variant: &'static str,
    relative_density: f64,
    punch_pressure_mpa: f64,
}

/// Steps, the [`FILL_MEASURES`] and the held curve `(D, P)` of one run.
type FillRun = (usize, [Option<f64>; FILL_MEASURES.len()], Vec<(f64, f64)>);

/// How one variant's mean over the fills differs from the reference's, for one measure.
struct MeanChange {
    fills: usize,
    reference: f64,
    other: f64,
    /// `100 (mean other / mean reference - 1)`, %.
    change: f64,
    /// Its standard error from the fills' paired differences, %.
    standard_error: f64,
    /// The paired differences' standard deviation over the mean reference, %.
    spread: f64,
}

/// The change of the mean over the fills where both runs define the measure (at least two).
fn mean_change(pairs: &[(f64, f64)]) -> Option<MeanChange> {
    if pairs.len() < 2 {
        return None;
    }
    let n = pairs.len() as f64;
    let mean = |f: &dyn Fn(&(f64, f64)) -> f64| pairs.iter().map(f).sum::<f64>() / n;
    let (reference, other) = (mean(&|p| p.0), mean(&|p| p.1));
    // The two runs of a fill share their bed: the standard error comes from the paired
    // differences.
    let mean_diff = other - reference;
    let var = pairs
        .iter()
        .map(|p| (p.1 - p.0 - mean_diff).powi(2))
        .sum::<f64>()
        / (n - 1.0);
    Some(MeanChange {
        fills: pairs.len(),
        reference,
        other,
        change: 100.0 * (other / reference - 1.0),
        standard_error: 100.0 * (var / n).sqrt() / reference,
        spread: 100.0 * var.sqrt() / reference,
    })
}

/// `--fills N`: `reference` and each of `--against` on N fills, the change of the mean of each
/// [`FILL_MEASURES`] with its standard error. A single fill's trajectory is chaotic (halving
/// the step gives another sequence of force-chain collapses), so the reference's convergence
/// is a statement about the mean over fills.
fn reference_over_fills(
    args: &Args,
    base: &PressConfig,
    fills: usize,
) -> Result<(), Box<dyn std::error::Error>> {
    if fills < 2 {
        return Err(format!(
            "--fills must be at least 2 (a standard error needs two), got {fills}"
        )
        .into());
    }
    let list = variants(base);
    let pick = |key: &str| {
        list.iter().find(|v| v.key == key.trim()).ok_or_else(|| {
            let keys: Vec<&str> = list.iter().map(|v| v.key).collect();
            format!("--against: no variant {key:?} (one of {})", keys.join(", "))
        })
    };
    // Index 0 is the reference, then `--against` in its order.
    let mut chosen = vec![pick("reference")?];
    for key in &args.against {
        let v = pick(key)?;
        if chosen.iter().any(|c| c.key == v.key) {
            return Err(format!("--against: {:?} is the reference or listed twice", v.key).into());
        }
        chosen.push(v);
    }
    if chosen.len() < 2 {
        return Err("--against: name at least one variant to compare with the reference".into());
    }
    let seeds: Vec<u64> = (0..fills as u64).map(|k| base.granules.seed + k).collect();
    // Every run's scene is checked before anything runs.
    let mut tasks = Vec::new();
    for &seed in &seeds {
        for v in &chosen {
            let mut c = base.clone();
            c.granules.seed = seed;
            (v.apply)(&mut c);
            c.validate()
                .map_err(|e| format!("{} seed {seed}: {e}", v.key))?;
            tasks.push(c);
        }
    }
    let bar = if args.quiet {
        ProgressBar::hidden()
    } else {
        ProgressBar::new(tasks.len() as u64)
    };
    bar.set_style(ProgressStyle::with_template(
        "{elapsed_precise} [{bar:30}] {pos}/{len} runs  {msg}",
    )?);
    let press_at = |c: &PressConfig| -> Result<FillRun, String> {
        let mut press = Press::new(c.clone()).map_err(|e| e.to_string())?;
        press.run(|_, _| {}).map_err(|e| e.to_string())?;
        let curve = converged(press.rows());
        Ok((press.steps(), fill_measures(&curve), curve))
    };
    // Two presses at a time (one per core of the development machine), each whole run on
    // one thread, so a fill's figures do not depend on the thread count.
    let next = std::sync::atomic::AtomicUsize::new(0);
    let slots: Vec<std::sync::Mutex<Option<Result<FillRun, String>>>> =
        tasks.iter().map(|_| std::sync::Mutex::new(None)).collect();
    std::thread::scope(|s| {
        for _ in 0..2 {
            s.spawn(|| {
                loop {
                    let i = next.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                    let Some(c) = tasks.get(i) else { break };
                    let r = press_at(c);
                    let failed = r.is_err();
                    *slots[i].lock().expect("a result slot") = Some(r);
                    bar.inc(1);
                    if failed {
                        // The other worker stops at its next run.
                        next.store(tasks.len(), std::sync::atomic::Ordering::Relaxed);
                    }
                }
            });
        }
    });
    let mut results = Vec::with_capacity(tasks.len());
    for slot in slots {
        match slot.into_inner().expect("a result slot") {
            Some(r) => results.push(r?),
            None => return Err("a run did not finish".into()),
        }
    }
    bar.finish_and_clear();
    // One fill's runs, in `chosen`'s order.
    let per_fill: Vec<&[FillRun]> = results.chunks(chosen.len()).collect();

    let cell = |x: Option<f64>| x.map_or(String::new(), |x| x.to_string());
    let mut table = vec![
        ["seed", "variant", "steps"]
            .into_iter()
            .map(String::from)
            .chain(FILL_MEASURES.iter().map(|(name, _)| name.to_string()))
            .collect::<Vec<String>>(),
    ];
    let mut curves = Vec::new();
    for (seed, runs) in seeds.iter().zip(&per_fill) {
        for (v, (steps, measures, curve)) in chosen.iter().zip(runs.iter()) {
            table.push(
                [seed.to_string(), v.key.to_string(), steps.to_string()]
                    .into_iter()
                    .chain(measures.iter().map(|&m| cell(m)))
                    .collect(),
            );
            curves.extend(curve.iter().map(|&(d, p)| FillCurvePoint {
                seed: *seed,
                variant: v.key,
                relative_density: d,
                punch_pressure_mpa: p,
            }));
        }
    }

    let mean_steps = |k: usize| per_fill.iter().map(|r| r[k].0 as f64).sum::<f64>() / fills as f64;
    let mut md = format!(
        "# The reference over {fills} fills (seeds {}-{})\n\n`reference` ({:.0} steps a fill on \
         average): {}.\n",
        seeds[0],
        seeds[seeds.len() - 1],
        mean_steps(0),
        chosen[0].change,
    );
    for (k, v) in chosen.iter().enumerate().skip(1) {
        md.push_str(&format!(
            "\n## `{}` against `reference`\n\n`{}` ({:.0} steps a fill on average): {}.\n\n\
             | measure | fills | mean, reference | mean, `{}` | change of the mean | standard \
             error | fill to fill, paired (sd) |\n|---|---|---|---|---|---|---|\n",
            v.key,
            v.key,
            mean_steps(k),
            v.change,
            v.key
        ));
        for (m, (label, _)) in FILL_MEASURES.iter().enumerate() {
            let pairs: Vec<(f64, f64)> = per_fill
                .iter()
                .filter_map(|r| r[0].1[m].zip(r[k].1[m]))
                .collect();
            match mean_change(&pairs) {
                Some(c) => md.push_str(&format!(
                    "| {label} | {} | {:.4} | {:.4} | {:+.2}% | {:.2}% | {:.1}% |\n",
                    c.fills, c.reference, c.other, c.change, c.standard_error, c.spread
                )),
                None => md.push_str(&format!("| {label} | {} | | | | | |\n", pairs.len())),
            }
        }
    }
    let (lo, hi) = FILL_FIT_RANGE;
    md.push_str(&format!(
        "\nThe change of the mean is `100 (mean / mean of the reference - 1)` over the fills where \
         both runs define the measure; its standard error comes from the fills' paired \
         differences, whose standard deviation (over the reference's mean) is the last column. \
         `p_at` interpolates between two held points, `p_fit` reads one `ln P - D` line through \
         the held points with {lo} <= D <= {hi}, `d_at` interpolates the density at the first \
         held crossing of the pressure, `heckel_py` is the Heckel fit of all the held points.\n",
    ));
    let scratch = scratch_dir(&args.out);
    let _ = std::fs::remove_dir_all(&scratch);
    std::fs::create_dir_all(&scratch)?;
    let written = write_csv(&scratch.join("reference_fills.csv"), &table)
        .and_then(|()| write_csv(&scratch.join("reference_fills_curves.csv"), &curves))
        .map_err(|e| e.to_string())
        .and_then(|()| {
            std::fs::write(scratch.join("reference_fills.md"), &md).map_err(|e| e.to_string())
        });
    if let Err(e) = written {
        let _ = std::fs::remove_dir_all(&scratch);
        return Err(e.into());
    }
    publish(&scratch, &args.out)?;
    println!("{md}");
    println!("results in {}", args.out.display());
    Ok(())
}

/// Puts the finished scratch folder in `out`'s place (the earlier result goes only now).
fn publish(scratch: &Path, out: &Path) -> std::io::Result<()> {
    let _ = std::fs::remove_dir_all(out);
    if let Some(parent) = out.parent() {
        std::fs::create_dir_all(parent)?;
    }
    std::fs::rename(scratch, out)
}

fn scratch_dir(out: &Path) -> PathBuf {
    let name = out
        .file_name()
        .map_or("tradeoff".into(), |n| n.to_string_lossy().into_owned());
    out.with_file_name(format!(".{name}.partial"))
}
