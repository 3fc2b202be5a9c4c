//! Loading-rate study: one scene pressed at several strain rates and hold lengths, several
//! fills each; the held curve and the moving rows against the slowest loading.
//!
//! ```sh
//! cargo run --release --example loading_rate
//! cargo run --release --example loading_rate -- --granules 250 --rates 20,5,1,0.35 --holds 20,60 --fills 4
//! ```
//!
//! Each run presses `--config` (scaled to `--granules` as `PressConfig::with_granule_count`
//! does) at the strain rate `r` of `--rates` (`loading: strain_rate(per_s: r)`, 1/s) with
//! `hold_steps` from `--holds`. The approach's least travel per step is `stop_tolerance` of
//! the height, so a rate below `stop_tolerance / dt_s` would run at that floor: each run's
//! `stop_tolerance` is the scene's or `r x dt_s`, whichever is smaller. Everything else is the
//! scene's. The reference is the slowest rate at the first hold length listed, fill by fill
//! (the same granule seed).
//!
//! Per run: P at the three `--densities` (D 0.7, 0.8 and 0.9 by default) off the held points (linear in `ln P` between them,
//! `CompactionCurve::pressure_at_log`), the moving rows at D >= 0.55 over the run's own held
//! curve and over the reference's (`MovingRowExcess`), steps and wall time. Writes
//! `loading_rate.csv` (one row per run) into `--out` (default `out/loading_rate/`) and prints
//! the fills' means, the pressures' standard errors and their change against the reference.
//! Exit status 2 on bad input, with the message on stderr.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

use clap::Parser;
use rapier_powder::PowderError;
use rapier_powder::curve::{CompactionCurve, MovingRowExcess};
use rapier_powder::press::{Loading, Press, PressConfig, PressRow};
use rapier_powder::report::write_csv;
use rayon::prelude::*;
use serde::Serialize;

#[path = "shared/fills.rs"]
mod fills;
use fills::{check_fills, mean_se, pressure_cell};

/// Press one scene at several strain rates and hold lengths; print the held curve and the
/// moving rows against the slowest loading.
#[derive(Parser, Debug)]
#[command(version, about)]
struct Args {
    /// The scene (RON); its loading must be `strain_rate`.
    #[arg(long, default_value = "assets/punch_press.ron")]
    config: PathBuf,
    /// Granule count (the scene scaled to it); the scene's own when omitted.
    #[arg(long)]
    granules: Option<usize>,
    /// Strain rates, 1/s, comma separated; the slowest is the reference.
    #[arg(long, value_delimiter = ',', default_value = "20,5,1,0.35")]
    rates: Vec<f64>,
    /// Hold lengths in steps, comma separated; the first is the reference's.
    #[arg(long, value_delimiter = ',', default_value = "20")]
    holds: Vec<usize>,
    /// The three relative densities the held curves' pressures are read at, comma separated.
    #[arg(long, value_delimiter = ',', default_value = "0.7,0.8,0.9")]
    densities: Vec<f64>,
    /// Fills per setting, in [1, 64].
    #[arg(long, default_value_t = 4)]
    fills: usize,
    /// Output folder.
    #[arg(long, default_value = "out/loading_rate")]
    out: PathBuf,
}

/// The least relative density of a compared moving row (the press's summary uses the same).
const MOVING_ROWS_MIN_DENSITY: f64 = 0.55;

/// One run's setting.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Setting {
    rate_per_s: f64,
    hold_steps: usize,
}

/// One run: `loading_rate.csv`'s row (empty where a curve does not reach).
#[derive(Debug, Clone, Serialize)]
struct Run {
    granules: usize,
    rate_per_s: f64,
    hold_steps: usize,
    seed: u64,
    stop_tolerance: f64,
    d1: f64,
    p_at_d1_mpa: Option<f64>,
    d2: f64,
    p_at_d2_mpa: Option<f64>,
    d3: f64,
    p_at_d3_mpa: Option<f64>,
    moving_over_own_median: Option<f64>,
    moving_over_own_max: Option<f64>,
    moving_over_reference_median: Option<f64>,
    moving_over_reference_max: Option<f64>,
    held_points: usize,
    steps: usize,
    wall_s: f64,
    #[serde(skip)]
    rows: Vec<PressRow>,
}

impl Run {
    fn pressures(&self) -> [Option<f64>; 3] {
        [self.p_at_d1_mpa, self.p_at_d2_mpa, self.p_at_d3_mpa]
    }
}

fn press(config: PressConfig, setting: Setting, densities: [f64; 3]) -> Result<Run, PowderError> {
    let start = Instant::now();
    let (granules, seed) = (config.granules.count, config.granules.seed);
    let stop_tolerance = config.compression.stop_tolerance;
    let mut press = Press::new(config)?;
    press.run(|_, _| {})?;
    let rows = press.rows().to_vec();
    let curve = CompactionCurve::from_rows(&rows);
    let p = densities.map(|d| curve.pressure_at_log(d));
    let own = MovingRowExcess::of_rows(&rows, MOVING_ROWS_MIN_DENSITY);
    Ok(Run {
        granules,
        rate_per_s: setting.rate_per_s,
        hold_steps: setting.hold_steps,
        seed,
        stop_tolerance,
        d1: densities[0],
        p_at_d1_mpa: p[0],
        d2: densities[1],
        p_at_d2_mpa: p[1],
        d3: densities[2],
        p_at_d3_mpa: p[2],
        moving_over_own_median: own.map(|m| m.median_ratio),
        moving_over_own_max: own.map(|m| m.max_ratio),
        moving_over_reference_median: None,
        moving_over_reference_max: None,
        held_points: curve.len(),
        steps: press.steps(),
        wall_s: start.elapsed().as_secs_f64(),
        rows,
    })
}

/// The runs' settings and scenes, checked.
fn scenes(args: &Args) -> Result<(Vec<(PressConfig, Setting)>, Setting), String> {
    check_fills(args.fills)?;
    if let Some(r) = args.rates.iter().find(|r| !(r.is_finite() && **r > 0.0)) {
        return Err(format!(
            "--rates: {r} is out of range: allowed (0, inf) 1/s"
        ));
    }
    if args.densities.len() != 3 || args.densities.iter().any(|d| !(*d > 0.0 && *d < 1.0)) {
        return Err(format!(
            "--densities = {:?}: give three relative densities in (0, 1)",
            args.densities
        ));
    }
    if args.rates.is_empty() || args.holds.is_empty() {
        return Err("--rates and --holds: give at least one value each".into());
    }
    let mut base = PressConfig::from_ron_file(&args.config)
        .map_err(|e| format!("--config {}: {e}", args.config.display()))?;
    // The compaction curve is the study's subject: bonds off (docs/tablet.md).
    base.material.bond_strength_pa = None;
    if !matches!(base.compression.loading, Loading::StrainRate { .. }) {
        return Err(format!(
            "--config {}: compression.loading must be strain_rate(per_s: ...) to vary the rate",
            args.config.display()
        ));
    }
    if let Some(n) = args.granules {
        base = base
            .scaled_to(n)
            .map_err(|e| format!("--granules {n}: {e}"))?;
    }
    let slowest = args.rates.iter().copied().fold(f64::INFINITY, f64::min);
    let reference = Setting {
        rate_per_s: slowest,
        hold_steps: args.holds[0],
    };
    let mut settings = Vec::new();
    for &rate_per_s in &args.rates {
        for &hold_steps in &args.holds {
            let s = Setting {
                rate_per_s,
                hold_steps,
            };
            if !settings.contains(&s) {
                settings.push(s);
            }
        }
    }
    let mut out = Vec::new();
    for s in settings {
        for k in 0..args.fills as u64 {
            let mut c = base.clone();
            c.granules.seed = base.granules.seed.wrapping_add(k);
            c.compression.loading = Loading::StrainRate {
                per_s: s.rate_per_s,
            };
            c.compression.hold_steps = s.hold_steps;
            c.compression.stop_tolerance = c
                .compression
                .stop_tolerance
                .min(s.rate_per_s * c.numerics.dt_s);
            c.validate().map_err(|e| {
                format!("rate {} /s, hold {} steps: {e}", s.rate_per_s, s.hold_steps)
            })?;
            out.push((c, s));
        }
    }
    Ok((out, reference))
}

fn run(args: &Args) -> Result<(), String> {
    let (mut scenes, reference) = scenes(args)?;
    let densities = [args.densities[0], args.densities[1], args.densities[2]];
    // The slowest runs first, so the last ones to finish are short.
    scenes.sort_by(|a, b| a.1.rate_per_s.total_cmp(&b.1.rate_per_s));
    eprintln!(
        "{} runs ({} rates x {} holds x {} fills) on {} threads",
        scenes.len(),
        args.rates.len(),
        args.holds.len(),
        args.fills,
        rayon::current_num_threads()
    );
    let mut runs: Vec<Run> = scenes
        .into_par_iter()
        .map(|(c, s)| {
            let r = press(c, s, densities);
            if let Ok(r) = &r {
                eprintln!(
                    "  {} /s, hold {}, seed {}: {} steps, {:.1} s",
                    r.rate_per_s, r.hold_steps, r.seed, r.steps, r.wall_s
                );
            }
            r
        })
        .collect::<Result<_, _>>()
        .map_err(|e| e.to_string())?;
    // Each run's moving rows against the reference run of the same fill.
    let curves: Vec<(u64, CompactionCurve)> = runs
        .iter()
        .filter(|r| r.rate_per_s == reference.rate_per_s && r.hold_steps == reference.hold_steps)
        .map(|r| (r.seed, CompactionCurve::from_rows(&r.rows)))
        .collect();
    for r in &mut runs {
        if let Some((_, curve)) = curves.iter().find(|(seed, _)| *seed == r.seed) {
            let m = MovingRowExcess::against(&r.rows, curve, MOVING_ROWS_MIN_DENSITY);
            r.moving_over_reference_median = m.map(|m| m.median_ratio);
            r.moving_over_reference_max = m.map(|m| m.max_ratio);
        }
    }
    runs.sort_by(|a, b| {
        b.rate_per_s
            .total_cmp(&a.rate_per_s)
            .then(a.hold_steps.cmp(&b.hold_steps))
            .then(a.seed.cmp(&b.seed))
    });
    std::fs::create_dir_all(&args.out).map_err(|e| format!("--out {}: {e}", args.out.display()))?;
    write_csv(&args.out.join("loading_rate.csv"), &runs).map_err(|e| e.to_string())?;
    print_table(args, &runs, reference);
    println!("runs in {}", args.out.join("loading_rate.csv").display());
    Ok(())
}

fn print_table(args: &Args, runs: &[Run], reference: Setting) {
    let of = |s: Setting| -> Vec<&Run> {
        runs.iter()
            .filter(|r| r.rate_per_s == s.rate_per_s && r.hold_steps == s.hold_steps)
            .collect()
    };
    let reference_p: [Option<f64>; 3] = std::array::from_fn(|i| {
        mean_se(of(reference).iter().map(|r| r.pressures()[i])).map(|m| m.0)
    });
    let granules = runs.first().map_or(0, |r| r.granules);
    let d = &args.densities;
    println!(
        "{}, {granules} granules: the held curve's P at D {} / {} / {} (mean of the fills +- standard error, change against {} /s with holds of {} steps) and the moving rows at D >= 0.55 over the run's own held curve and over the reference's (median / largest, mean of the fills)",
        args.config.display(),
        d[0],
        d[1],
        d[2],
        reference.rate_per_s,
        reference.hold_steps
    );
    println!(
        "| strain rate | hold | fills | P at D {} | P at D {} | P at D {} | moving / own held | moving / reference | steps | wall time, one run |",
        d[0], d[1], d[2]
    );
    println!("|---:|---:|---:|---:|---:|---:|---|---|---:|---:|");
    let mut seen: Vec<Setting> = Vec::new();
    for r in runs {
        let s = Setting {
            rate_per_s: r.rate_per_s,
            hold_steps: r.hold_steps,
        };
        if seen.contains(&s) {
            continue;
        }
        seen.push(s);
        let group = of(s);
        let cell = |i: usize| {
            pressure_cell(
                group.iter().map(|r| r.pressures()[i]),
                group.len(),
                reference_p[i].filter(|_| s != reference),
            )
        };
        let ratio = |median: fn(&Run) -> Option<f64>, max: fn(&Run) -> Option<f64>| match (
            mean_se(group.iter().map(|r| median(r))),
            mean_se(group.iter().map(|r| max(r))),
        ) {
            (Some(a), Some(b)) => format!("{:.2} / {:.2}", a.0, b.0),
            _ => "-".to_string(),
        };
        let mean =
            |f: fn(&Run) -> f64| group.iter().map(|r| f(r)).sum::<f64>() / group.len() as f64;
        println!(
            "| {} /s | {} | {} | {} | {} | {} | {} | {} | {:.0} | {:.0} s |",
            s.rate_per_s,
            s.hold_steps,
            group.len(),
            cell(0),
            cell(1),
            cell(2),
            ratio(|r| r.moving_over_own_median, |r| r.moving_over_own_max),
            ratio(
                |r| r.moving_over_reference_median,
                |r| r.moving_over_reference_max
            ),
            mean(|r| r.steps as f64),
            mean(|r| r.wall_s),
        );
    }
}

fn main() -> ExitCode {
    let args = Args::parse();
    match run(&args) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(2)
        }
    }
}
