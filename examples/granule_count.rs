//! Granule-count study: one scene scaled to several granule counts, several fills each, the
//! held curve's pressures at three densities.
//!
//! ```sh
//! cargo run --release --example granule_count
//! cargo run --release --example granule_count -- --granules 1000,2000,4000 --fills 4 --out out/granule_count
//! cargo run --release --example granule_count -- --material out/calibrate/material.ron
//! ```
//!
//! Each count `N` presses `PressConfig::with_granule_count(N)` of `--config` (bore, die height
//! and feed frame scaled by `(N / the scene's N)^(1/3)`, the same granules and strain rate)
//! from `--fills` fills (granule seeds `seed`, `seed + 1`, ...). The runs share rayon's
//! threads, the largest first. Per run the held points give `P` at D 0.7, 0.8 and 0.9 (linear
//! in `ln P` between held points, `CompactionCurve::pressure_at_log`) and D at 100 and 200 MPa.
//!
//! Writes `granule_count.csv` (one row per run) into `--out` (default `out/granule_count/`),
//! and prints per count the fills' mean, its standard error and the change against the
//! scene's own count. Exit status 2 on bad input, with the message on stderr.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

use clap::Parser;
use rapier_powder::PowderError;
use rapier_powder::curve::CompactionCurve;
use rapier_powder::press::{Press, PressConfig};
use rapier_powder::report::write_csv;
use rayon::prelude::*;
use serde::Serialize;

#[path = "shared/fills.rs"]
mod fills;
use fills::{check_fills, mean_se, pressure_cell};
#[path = "shared/material.rs"]
mod material;
use material::apply_material;

/// Press one scene at several granule counts and fills; print P at D 0.7 / 0.8 / 0.9.
#[derive(Parser, Debug)]
#[command(version, about)]
struct Args {
    /// The scene (RON).
    #[arg(long, default_value = "assets/punch_press.ron")]
    config: PathBuf,
    /// Granule counts, comma separated.
    #[arg(long, value_delimiter = ',', default_value = "1000,2000,4000,8000")]
    granules: Vec<usize>,
    /// Press with this material (RON, as `Material::from_ron_file` reads it) instead of the
    /// scene's.
    #[arg(long)]
    material: Option<PathBuf>,
    /// Fills per count, in [1, 64].
    #[arg(long, default_value_t = 4)]
    fills: usize,
    /// Output folder.
    #[arg(long, default_value = "out/granule_count")]
    out: PathBuf,
}

/// The densities the pressures are read at.
const DENSITIES: [f64; 3] = [0.7, 0.8, 0.9];
/// The pressures the densities are read at, MPa.
const PRESSURES_MPA: [f64; 2] = [100.0, 200.0];

/// One run: `granule_count.csv`'s row (empty where the held curve does not reach).
#[derive(Debug, Clone, Serialize)]
struct Run {
    granules: usize,
    seed: u64,
    bore_mm: f64,
    p_at_d070_mpa: Option<f64>,
    p_at_d080_mpa: Option<f64>,
    p_at_d090_mpa: Option<f64>,
    d_at_100_mpa: Option<f64>,
    d_at_200_mpa: Option<f64>,
    held_points: usize,
    steps: usize,
    wall_s: f64,
}

impl Run {
    fn pressures(&self) -> [Option<f64>; 3] {
        [self.p_at_d070_mpa, self.p_at_d080_mpa, self.p_at_d090_mpa]
    }
}

fn press(config: PressConfig) -> Result<Run, PowderError> {
    let start = Instant::now();
    let (granules, seed, bore_mm) = (
        config.granules.count,
        config.granules.seed,
        config.die.bore_diameter_mm,
    );
    let mut press = Press::new(config)?;
    press.run(|_, _| {})?;
    let curve = CompactionCurve::from_rows(press.rows());
    let p = DENSITIES.map(|d| curve.pressure_at_log(d));
    let d = PRESSURES_MPA.map(|p| curve.density_at(p));
    Ok(Run {
        granules,
        seed,
        bore_mm,
        p_at_d070_mpa: p[0],
        p_at_d080_mpa: p[1],
        p_at_d090_mpa: p[2],
        d_at_100_mpa: d[0],
        d_at_200_mpa: d[1],
        held_points: curve.len(),
        steps: press.steps(),
        wall_s: start.elapsed().as_secs_f64(),
    })
}

fn run(args: &Args) -> Result<(), String> {
    check_fills(args.fills)?;
    if args.granules.is_empty() {
        return Err("--granules: give at least one count".into());
    }
    let mut base = PressConfig::from_ron_file(&args.config)
        .map_err(|e| format!("--config {}: {e}", args.config.display()))?;
    if let Some(file) = &args.material {
        apply_material(&mut base, file)
            .map_err(|e| e.to_string())?
            .announce(&args.config);
    }
    // The compaction curve is the study's subject: bonds off (pending while the bed is
    // pressed, they leave it within 0.5% in D, docs/tablet.md), and no tablet phases.
    base.material.bond_strength_pa = None;
    let mut scenes = Vec::new();
    for &n in &args.granules {
        for k in 0..args.fills as u64 {
            let mut c = base.clone();
            c.granules.seed = base.granules.seed.wrapping_add(k);
            let c = c.scaled_to(n).map_err(|e| format!("--granules {n}: {e}"))?;
            scenes.push(c);
        }
    }
    // The largest runs first, so the last ones to finish are short.
    scenes.sort_by_key(|c| std::cmp::Reverse(c.granules.count));
    eprintln!(
        "{} runs ({} counts x {} fills) on {} threads",
        scenes.len(),
        args.granules.len(),
        args.fills,
        rayon::current_num_threads()
    );
    let mut runs: Vec<Run> = scenes
        .into_par_iter()
        .map(|c| {
            let r = press(c);
            if let Ok(r) = &r {
                eprintln!(
                    "  {} granules, seed {}: {:.1} s",
                    r.granules, r.seed, r.wall_s
                );
            }
            r
        })
        .collect::<Result<_, _>>()
        .map_err(|e| e.to_string())?;
    runs.sort_by_key(|r| (r.granules, r.seed));
    std::fs::create_dir_all(&args.out).map_err(|e| format!("--out {}: {e}", args.out.display()))?;
    write_csv(&args.out.join("granule_count.csv"), &runs).map_err(|e| e.to_string())?;

    let own = base.granules.count;
    let reference: [Option<f64>; 3] = std::array::from_fn(|i| {
        mean_se(
            runs.iter()
                .filter(|r| r.granules == own)
                .map(|r| r.pressures()[i]),
        )
        .map(|m| m.0)
    });
    println!(
        "{}: P at D 0.7 / 0.8 / 0.9, mean of the fills +- standard error (change against {own} granules)",
        args.config.display()
    );
    println!(
        "| granules | fills | P at D 0.7 | P at D 0.8 | P at D 0.9 | D at 100 / 200 MPa | wall time, one run |"
    );
    println!("|---:|---:|---:|---:|---:|---|---:|");
    let mut counts = args.granules.clone();
    counts.sort_unstable();
    counts.dedup();
    for n in counts {
        let of_n: Vec<&Run> = runs.iter().filter(|r| r.granules == n).collect();
        let cell = |i: usize| {
            pressure_cell(
                of_n.iter().map(|r| r.pressures()[i]),
                of_n.len(),
                reference[i].filter(|_| n != own),
            )
        };
        let density = |i: usize| {
            mean_se(of_n.iter().map(|r| {
                if i == 0 {
                    r.d_at_100_mpa
                } else {
                    r.d_at_200_mpa
                }
            }))
            .map_or("-".to_string(), |m| format!("{:.3}", m.0))
        };
        let wall = mean_se(of_n.iter().map(|r| Some(r.wall_s))).map_or(0.0, |m| m.0);
        println!(
            "| {n} | {} | {} | {} | {} | {} / {} | {wall:.0} s |",
            of_n.len(),
            cell(0),
            cell(1),
            cell(2),
            density(0),
            density(1)
        );
    }
    println!("runs in {}", args.out.join("granule_count.csv").display());
    Ok(())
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
