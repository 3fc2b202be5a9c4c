//! Tabletability: a series of tablets pressed to several pressures, each ejected, rested and
//! broken in a diametral (Brazilian) test.
//!
//! ```sh
//! cargo run --release --example tabletability -- --out out/tabletability
//! cargo run --release --example tabletability -- --pressures 50,100,200,300 --granules 500 --out out/tab500
//! cargo run --release --example tabletability -- --pressures 100,150,200 --time-step-factor 0.5 --out out/tab_dt
//! ```
//!
//! Each tablet presses `--config` (its material must bond: `material.bond_strength_pa`, or
//! `--bond-strength-mpa`) to `compression.target_pressure_mpa` = each of `--pressures` (its
//! density target raised to 0.99, so that the stroke ends on the pressure), the runs sharing
//! rayon's threads. Per tablet: the largest held punch pressure, the in-die
//! relative density there, the tablet's out-of-die relative density, its diametral tensile
//! strength `2 F / (pi d t)`, the ejection force, the residual radial die-wall force and the
//! capping index.
//!
//! Writes into `--out` (default `out/tabletability/`): `tabletability.csv` (one row a tablet),
//! `summary.json` (the rows and the Ryshkewitch-Duckworth fit
//! `sigma_t = sigma_0 exp(-k_b (1 - D))` of strength against out-of-die relative density,
//! with its strength at D 0.7, 0.85 and 0.9), and three plots: `compressibility.png` (D
//! against P), `tabletability.png` (sigma_t against P) and `compactibility.png` (sigma_t
//! against D, with the fit). Exit status 2 on bad input, with the message on stderr.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

use clap::Parser;
use rapier_powder::PowderError;
use rapier_powder::curve::fits::{RyshkewitchFit, ryshkewitch_fit};
use rapier_powder::press::{Press, PressConfig};
use rapier_powder::report::{LinePlot, Mark, write_csv};
use rayon::prelude::*;
use serde::Serialize;

#[path = "shared/material.rs"]
mod material;
use material::apply_material;

/// Press a series of tablets and break each; fit strength against density.
#[derive(Parser, Debug)]
#[command(version, about)]
struct Args {
    /// The scene (RON); its material must bond.
    #[arg(long, default_value = "assets/punch_press.ron")]
    config: PathBuf,
    /// Press with this material (RON, as `Material::from_ron_file` reads it) instead of the
    /// scene's; it must bond (or pass --bond-strength-mpa).
    #[arg(long)]
    material: Option<PathBuf>,
    /// Target punch pressures, MPa, comma separated.
    #[arg(long, value_delimiter = ',', default_value = "50,100,150,200,250,300")]
    pressures: Vec<f64>,
    /// Scale the scene to this many granules (`PressConfig::with_granule_count`).
    #[arg(long)]
    granules: Option<usize>,
    /// Tablets per pressure, from fills of consecutive seeds (`granules.seed`, +1, ...), in
    /// [1, 64]: a single tablet's strength scatters by some 15-25%.
    #[arg(long, default_value_t = 1)]
    fills: usize,
    /// The material's bond strength, MPa (replaces the scene's).
    #[arg(long)]
    bond_strength_mpa: Option<f64>,
    /// Each diametral platen's speed, mm/s (replaces the scene's).
    #[arg(long)]
    platen_speed_mm_per_s: Option<f64>,
    /// Scale the time step by this factor (`PressConfig::scale_time_step`: every phase as long
    /// in time, the punch as fast), for a convergence check.
    #[arg(long)]
    time_step_factor: Option<f64>,
    /// Output folder.
    #[arg(long, default_value = "out/tabletability")]
    out: PathBuf,
}

/// The densities the fitted strength is reported at.
const DENSITIES: [f64; 3] = [0.7, 0.85, 0.9];

/// One tablet: `tabletability.csv`'s row.
#[derive(Debug, Clone, Serialize)]
struct Tablet {
    target_pressure_mpa: f64,
    seed: u64,
    pressure_mpa: f64,
    in_die_relative_density: f64,
    relative_density: f64,
    tensile_strength_mpa: f64,
    broke: bool,
    intact_mass_fraction: f64,
    out_of_die_recovery_percent: f64,
    ejection_force_n: Option<f64>,
    residual_radial_wall_force_n: Option<f64>,
    capping_index: Option<f64>,
    steps: usize,
    wall_s: f64,
}

#[derive(Debug, Serialize)]
struct Summary {
    granules: usize,
    bond_strength_pa: Option<f64>,
    ryshkewitch_duckworth: Option<RyshkewitchFit>,
    /// `(D, sigma_t MPa)` from the fit.
    fitted_strength_mpa: Vec<(f64, f64)>,
    tablets: Vec<Tablet>,
    wall_time_s: f64,
}

fn press(config: PressConfig, target: f64) -> Result<Tablet, PowderError> {
    let started = Instant::now();
    let seed = config.granules.seed;
    let mut press = Press::new(config)?;
    let o = press.run(|_, _| {})?;
    let t = o.tablet.ok_or_else(|| PowderError::MissingField {
        field: "material.bond_strength_pa",
        because: "because a tablet's strength needs bonds".into(),
    })?;
    Ok(Tablet {
        target_pressure_mpa: target,
        seed,
        pressure_mpa: o.max_punch_pressure_mpa,
        in_die_relative_density: o.max_relative_density,
        relative_density: t.relative_density,
        tensile_strength_mpa: t.tensile_strength_mpa.unwrap_or(0.0),
        broke: t.broke.unwrap_or(false),
        intact_mass_fraction: t.intact_mass_fraction,
        out_of_die_recovery_percent: t.out_of_die_recovery_percent,
        ejection_force_n: o.ejection_force_n,
        residual_radial_wall_force_n: o.residual_radial_wall_force_n,
        capping_index: o.capping_index,
        steps: o.steps,
        wall_s: started.elapsed().as_secs_f64(),
    })
}

fn main() -> ExitCode {
    let args = Args::parse();
    match run(&args) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("tabletability: {e}");
            ExitCode::from(2)
        }
    }
}

fn run(args: &Args) -> Result<(), Box<dyn std::error::Error>> {
    let mut base = PressConfig::from_ron_file(&args.config)?;
    if let Some(file) = &args.material {
        apply_material(&mut base, file)?.announce(&args.config);
    }
    if let Some(n) = args.granules {
        base = base
            .scaled_to(n)
            .map_err(|e| format!("--granules {n}: {e}"))?;
    }
    if let Some(mpa) = args.bond_strength_mpa {
        base.material.bond_strength_pa = Some(1e6 * mpa);
    }
    if let Some(v) = args.platen_speed_mm_per_s {
        base.phases.diametral_speed_mm_per_s = v;
    }
    if let Some(f) = args.time_step_factor {
        if !(f > 0.0 && f <= 1.0) {
            return Err(format!("--time-step-factor {f}: allowed (0, 1]").into());
        }
        base.scale_time_step(f);
    }
    if !base.material.bonds() {
        return Err(format!(
            "{}: material.bond_strength_pa is not set: a tablet's strength needs bonds (or pass --bond-strength-mpa)",
            args.material.as_ref().unwrap_or(&args.config).display()
        )
        .into());
    }
    base.phases.diametral = true;
    if args.pressures.is_empty() {
        return Err("--pressures: give at least one (two or more for a fit)".into());
    }
    if !(1..=64).contains(&args.fills) {
        return Err(format!("--fills {}: allowed [1, 64]", args.fills).into());
    }
    let mut configs = Vec::new();
    for (&p, k) in args
        .pressures
        .iter()
        .flat_map(|p| (0..args.fills as u64).map(move |k| (p, k)))
    {
        let mut c = base.clone();
        c.granules.seed = base.granules.seed.wrapping_add(k);
        c.compression.target_pressure_mpa = p;
        // Each tablet ends on its pressure: the scene's density target (0.95 by default)
        // would stop the stroke short of 250 MPa and more.
        c.compression.target_relative_density = c.compression.target_relative_density.max(0.99);
        c.validate().map_err(|e| format!("--pressures {p}: {e}"))?;
        configs.push((c, p));
    }
    let started = Instant::now();
    eprintln!(
        "tabletability: {} tablets of {} granules on {} threads",
        configs.len(),
        base.granules.count,
        rayon::current_num_threads()
    );
    let mut tablets = configs
        .into_par_iter()
        .map(|(c, p)| press(c, p))
        .collect::<Result<Vec<_>, _>>()?;
    tablets.sort_by(|a, b| {
        (a.target_pressure_mpa, a.seed)
            .partial_cmp(&(b.target_pressure_mpa, b.seed))
            .unwrap_or(std::cmp::Ordering::Equal)
    });

    // A fit needs tablets pressed to two pressures at least (fills of one pressure differ in
    // density by their scatter only).
    let mut pressures: Vec<f64> = tablets.iter().map(|t| t.target_pressure_mpa).collect();
    pressures.dedup();
    let fit = (pressures.len() >= 2)
        .then(|| {
            ryshkewitch_fit(
                &tablets
                    .iter()
                    .filter(|t| t.broke)
                    .map(|t| (t.relative_density, t.tensile_strength_mpa))
                    .collect::<Vec<_>>(),
            )
        })
        .flatten();
    let summary = Summary {
        granules: base.granules.count,
        bond_strength_pa: base.material.bond_strength_pa,
        ryshkewitch_duckworth: fit,
        fitted_strength_mpa: fit
            .map(|f| DENSITIES.iter().map(|&d| (d, f.strength_at(d))).collect())
            .unwrap_or_default(),
        tablets,
        wall_time_s: started.elapsed().as_secs_f64(),
    };
    std::fs::create_dir_all(&args.out)?;
    write_csv(&args.out.join("tabletability.csv"), &summary.tablets)?;
    std::fs::write(
        args.out.join("summary.json"),
        serde_json::to_string_pretty(&summary)?,
    )?;
    plots(&args.out, &summary)?;
    print(&summary, &args.out);
    Ok(())
}

fn plots(out: &std::path::Path, s: &Summary) -> Result<(), PowderError> {
    let series = |f: &dyn Fn(&Tablet) -> (f64, f64)| s.tablets.iter().map(f).collect::<Vec<_>>();
    LinePlot::new(
        "Compressibility",
        "compaction pressure (MPa)",
        "tablet relative density (out of die)",
    )
    .with(
        "tablets",
        series(&|t| (t.pressure_mpa, t.relative_density)),
        Mark::Dots,
    )
    .with(
        "in die, at the pressure",
        series(&|t| (t.pressure_mpa, t.in_die_relative_density)),
        Mark::Dots,
    )
    .write_png(&out.join("compressibility.png"))?;
    LinePlot::new(
        "Tabletability",
        "compaction pressure (MPa)",
        "diametral tensile strength (MPa)",
    )
    .with(
        "tablets",
        series(&|t| (t.pressure_mpa, t.tensile_strength_mpa)),
        Mark::Dots,
    )
    .write_png(&out.join("tabletability.png"))?;
    let mut compactibility = LinePlot::new(
        "Compactibility",
        "tablet relative density (out of die)",
        "diametral tensile strength (MPa)",
    )
    .with(
        "tablets",
        series(&|t| (t.relative_density, t.tensile_strength_mpa)),
        Mark::Dots,
    );
    if let Some(f) = &s.ryshkewitch_duckworth {
        let lo = s
            .tablets
            .iter()
            .map(|t| t.relative_density)
            .fold(f64::INFINITY, f64::min);
        let hi = s
            .tablets
            .iter()
            .map(|t| t.relative_density)
            .fold(0.0, f64::max);
        let line = (0..=20)
            .map(|k| lo + (hi - lo) * k as f64 / 20.0)
            .map(|d| (d, f.strength_at(d)))
            .collect();
        compactibility = compactibility.with(
            &format!(
                "Ryshkewitch-Duckworth: sigma_0 {:.1} MPa, k_b {:.2}, R2 {:.3}",
                f.sigma_0_mpa, f.k_b, f.r_squared
            ),
            line,
            Mark::Line,
        );
    }
    compactibility.write_png(&out.join("compactibility.png"))
}

fn print(s: &Summary, out: &std::path::Path) {
    println!(
        "tabletability: {} granules, bond strength {} MPa, {:.0} s",
        s.granules,
        s.bond_strength_pa.map_or(0.0, |b| 1e-6 * b),
        s.wall_time_s
    );
    println!("  P (MPa)   D in die   D tablet   sigma_t (MPa)   intact   ejection (N)   capping");
    for t in &s.tablets {
        println!(
            "  {:7.1}   {:8.3}   {:8.3}   {:13.2}{}   {:6.3}   {:12.1}   {:7.2}",
            t.pressure_mpa,
            t.in_die_relative_density,
            t.relative_density,
            t.tensile_strength_mpa,
            if t.broke { " " } else { "*" },
            t.intact_mass_fraction,
            t.ejection_force_n.unwrap_or(f64::NAN),
            t.capping_index.unwrap_or(f64::NAN),
        );
    }
    let mut targets: Vec<f64> = s.tablets.iter().map(|t| t.target_pressure_mpa).collect();
    targets.dedup();
    for &target in &targets {
        let at: Vec<&Tablet> = s
            .tablets
            .iter()
            .filter(|t| t.target_pressure_mpa == target)
            .collect();
        if at.len() > 1 {
            let mean =
                |f: &dyn Fn(&Tablet) -> f64| at.iter().map(|t| f(t)).sum::<f64>() / at.len() as f64;
            let (d, st) = (
                mean(&|t| t.relative_density),
                mean(&|t| t.tensile_strength_mpa),
            );
            let var = at
                .iter()
                .map(|t| (t.tensile_strength_mpa - st).powi(2))
                .sum::<f64>()
                / (at.len() - 1) as f64;
            println!(
                "  {} tablets at {target} MPa: D {d:.3}, sigma_t {st:.2} +- {:.2} MPa (standard error)",
                at.len(),
                (var / at.len() as f64).sqrt()
            );
        }
    }
    if s.tablets.iter().any(|t| !t.broke) {
        println!("  * did not break within the test's travel: not fitted");
    }
    match &s.ryshkewitch_duckworth {
        Some(f) => {
            println!(
                "  Ryshkewitch-Duckworth: sigma_0 {:.2} MPa, k_b {:.2}, R2 {:.3} ({} tablets)",
                f.sigma_0_mpa, f.k_b, f.r_squared, f.points
            );
            for (d, st) in &s.fitted_strength_mpa {
                println!("    sigma_t at D {d:.2}: {st:.2} MPa");
            }
        }
        None => println!(
            "  Ryshkewitch-Duckworth: no fit (fewer than two broken tablets, or strength not rising with D)"
        ),
    }
    println!("  results in {}", out.display());
}
