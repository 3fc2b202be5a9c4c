//! The punch press: one tablet compacted in a cylindrical die, from fill to ejection.
//!
//! ```sh
//! cargo run --release --example punch_press
//! cargo run --release --example punch_press -- --config assets/punch_press.ron --out out/punch_press --granules 500 --vtk-every 200
//! cargo run --release --example punch_press -- --material assets/materials/exponential/mcc.ron
//! ```
//!
//! `--material FILE.ron` presses the scene with that material (the `material.ron` that
//! `calibrate` writes, say); the summary names the file and the scene it was fitted on, and
//! warns when that is not the scene pressed.
//!
//! Writes to `--out` (default `out/punch_press/`):
//! - `compaction.csv`: one row per recorded step (the `converged` column marks the rows
//!   recorded with the punch at rest after a hold: those are the converged points);
//! - `summary.json`: final and maximum values, Heckel and Kawakita fits, the work of compaction
//!   (`work`: `CompactionWork`), elastic recovery,
//!   ejection force, counts, wall time, the steps and wall time of each phase (`phases`:
//!   where a run's time goes, to see what a speed knob can save), and `moving_rows`: the
//!   rows recorded before a point converged, at D >= 0.55, against the held curve at the
//!   same density (`MovingRowExcess`);
//! - `density_vs_pressure.png` (the held points and the fill), `heckel.png` (the held points
//!   in and outside the fit's window, its line and R2 as the summary prints them),
//!   `force_vs_displacement.png` (the upper punch's loop: held loading points, dwell and
//!   unloading, titled with the net and elastic work; beside it the ejection), `ejection.png`;
//!   rows recorded with the punch moving read the bed's rate-dependent stress and are left
//!   out of the plots;
//! - with `--vtk-every N`, `vtk/granules_<step>.vtk` snapshots for ParaView (Glyph by radius).

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

use clap::Parser;
use indicatif::{ProgressBar, ProgressStyle};
use rapier_powder::curve::{CompactionCurve, CompactionWork, MovingRowExcess};
use rapier_powder::press::{DiametralRow, Phase, Press, PressConfig, PressOutcome, PressRow};
use rapier_powder::report::fits::{HeckelFit, KawakitaFit};
use rapier_powder::report::vtk::write_granules_vtk;
use rapier_powder::report::{Legend, LinePlot, Mark, write_csv};
use serde::Serialize;

#[path = "shared/material.rs"]
mod material;
use material::{MaterialSource, apply_material};

/// Simulate one tablet on a punch-press scene and write its compaction record.
#[derive(Parser, Debug)]
#[command(version, about)]
struct Args {
    /// The scene (RON).
    #[arg(long, default_value = "assets/punch_press.ron")]
    config: PathBuf,
    /// Output folder.
    #[arg(long, default_value = "out/punch_press")]
    out: PathBuf,
    /// Press with this material (RON, as `Material::from_ron_file` reads it) instead of the
    /// scene's.
    #[arg(long)]
    material: Option<PathBuf>,
    /// Number of granules: the scene scaled to it (`PressConfig::with_granule_count`: bore,
    /// die height and feed frame by `(N / the scene's N)^(1/3)`, the same granule sizes and
    /// strain rate), to check a curve's convergence in granule count.
    #[arg(long)]
    granules: Option<usize>,
    /// Write a VTK snapshot every this many steps.
    #[arg(long)]
    vtk_every: Option<usize>,
    /// No progress bar (for scripts and tests).
    #[arg(long)]
    quiet: bool,
}

/// The smallest relative density of the moving rows `summary.json` compares with the held
/// curve: below it the bed is loose and the rows read many times the held curve.
const MOVING_ROWS_MIN_DENSITY: f64 = 0.55;

/// `summary.json`.
#[derive(Serialize)]
struct Summary {
    /// The material file pressed (`--material`), and where its header says it was fitted;
    /// `null` for the scene's own material.
    material: Option<MaterialSource>,
    outcome: PressOutcome,
    heckel: Option<HeckelFit>,
    kawakita: Option<KawakitaFit>,
    /// The work of compaction: the force-displacement loop's areas (`CompactionWork`).
    work: Option<CompactionWork>,
    /// Relative density at 100 and 200 MPa on the converged loading curve (interpolated).
    density_at_100_mpa: Option<f64>,
    density_at_200_mpa: Option<f64>,
    /// The compression rows recorded before a point converged (the punch moving, or holding
    /// while the bed relaxes) at D >= 0.55, against the held curve at the same density.
    moving_rows: Option<MovingRowExcess>,
    granules: usize,
    steps: usize,
    wall_time_s: f64,
    /// Steps and wall time of each phase, in run order (the scene's build is the rest of
    /// `wall_time_s`).
    phases: Vec<PhaseCost>,
}

/// What one phase cost.
#[derive(Serialize, Debug, Clone, Copy)]
struct PhaseCost {
    phase: Phase,
    steps: usize,
    wall_time_s: f64,
}

fn main() -> ExitCode {
    let args = Args::parse();
    match run(&args) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("punch_press: {e}");
            ExitCode::from(2)
        }
    }
}

fn run(args: &Args) -> Result<(), Box<dyn std::error::Error>> {
    let mut config = PressConfig::from_ron_file(&args.config)?;
    let material = match &args.material {
        Some(file) => Some(apply_material(&mut config, file)?),
        None => None,
    };
    if let Some(n) = args.granules {
        config = config
            .scaled_to(n)
            .map_err(|e| format!("--granules {n}: {e}"))?;
    }
    if let Some(m) = &material {
        m.announce(&args.config);
    }
    if args.vtk_every == Some(0) {
        return Err("--vtk-every must be at least 1".into());
    }
    let started = Instant::now();
    let mut press = Press::new(config)?;

    // Write into a scratch folder and move it into place only when the run succeeded, so a
    // failed run never leaves files that look like results.
    let scratch = scratch_dir(&args.out);
    let _ = std::fs::remove_dir_all(&scratch);
    std::fs::create_dir_all(scratch.join("vtk"))?;

    let bar = if args.quiet {
        ProgressBar::hidden()
    } else {
        ProgressBar::new_spinner()
    };
    bar.set_style(ProgressStyle::with_template(
        "{spinner} {elapsed} step {pos} {msg}",
    )?);
    let mut phases = Vec::new();
    let result = simulate(&mut press, &bar, args.vtk_every, &scratch, &mut phases);
    bar.finish_and_clear();
    let outcome = match result {
        Ok(o) => o,
        Err(e) => {
            let _ = std::fs::remove_dir_all(&scratch);
            return Err(e);
        }
    };

    let rows = press.rows();
    // Fits and figures use the converged points only (the punch at rest after a hold): while
    // the punch moves, the bed carries a rate-dependent stress that relaxes at a hold
    // (`moving_rows` in summary.json; docs/press.md, "Moving rows").
    let loading = CompactionCurve::from_rows(rows).below(f64::INFINITY);
    let heckel = loading.heckel();
    let kawakita = loading.kawakita(
        outcome.fill_relative_density,
        (0.0, outcome.max_punch_pressure_mpa),
    );
    let summary = Summary {
        material,
        density_at_100_mpa: loading.density_at(100.0),
        density_at_200_mpa: loading.density_at(200.0),
        moving_rows: MovingRowExcess::of_rows(rows, MOVING_ROWS_MIN_DENSITY),
        granules: outcome.granules.1,
        steps: outcome.steps,
        wall_time_s: started.elapsed().as_secs_f64(),
        phases,
        outcome,
        heckel,
        kawakita,
        work: CompactionWork::of_rows(rows),
    };
    write_outputs(&scratch, rows, &summary)?;
    write_tablet_outputs(&scratch, rows, press.diametral_rows())?;
    if args.vtk_every.is_none() {
        let _ = std::fs::remove_dir(scratch.join("vtk"));
    }
    let _ = std::fs::remove_dir_all(&args.out);
    if let Some(parent) = args.out.parent() {
        std::fs::create_dir_all(parent)?;
    }
    std::fs::rename(&scratch, &args.out)?;
    print_summary(&summary, &args.out);
    Ok(())
}

/// Runs every enabled phase with a progress bar and VTK snapshots, and counts each phase's
/// steps and wall time into `phases`.
fn simulate(
    press: &mut Press,
    bar: &ProgressBar,
    vtk_every: Option<usize>,
    out: &Path,
    phases: &mut Vec<PhaseCost>,
) -> Result<PressOutcome, Box<dyn std::error::Error>> {
    let mut vtk_error = None;
    let mut snapshot = |press: &Press| {
        let (pos, rad, alpha, p) = press.granule_snapshot();
        let file = out
            .join("vtk")
            .join(format!("granules_{:07}.vtk", press.steps()));
        if let Err(e) = write_granules_vtk(&file, &pos, &rad, &alpha, &p) {
            vtk_error.get_or_insert(e);
        }
    };
    let mut clock = Instant::now();
    let outcome = press.run(|press, phase| {
        // Each step is charged to the phase it ran in (the call comes after the step).
        let now = Instant::now();
        let dt = (now - clock).as_secs_f64();
        clock = now;
        match phases.last_mut() {
            Some(c) if c.phase == phase => {
                c.steps += 1;
                c.wall_time_s += dt;
            }
            _ => phases.push(PhaseCost {
                phase,
                steps: 1,
                wall_time_s: dt,
            }),
        }
        bar.set_position(press.steps() as u64);
        bar.set_message(format!("{phase:?}"));
        if vtk_every.is_some_and(|n| press.steps().is_multiple_of(n)) {
            snapshot(press);
        }
    })?;
    if vtk_every.is_some() {
        snapshot(press);
    }
    match vtk_error {
        Some(e) => Err(e.into()),
        None => Ok(outcome),
    }
}

fn scratch_dir(out: &Path) -> PathBuf {
    let name = out
        .file_name()
        .map_or("punch_press".into(), |n| n.to_string_lossy().into_owned());
    out.with_file_name(format!(".{name}.partial"))
}

fn write_outputs(
    out: &Path,
    rows: &[PressRow],
    summary: &Summary,
) -> Result<(), Box<dyn std::error::Error>> {
    write_csv(&out.join("compaction.csv"), rows)?;
    std::fs::write(
        out.join("summary.json"),
        serde_json::to_string_pretty(summary)?,
    )?;

    let converged = CompactionCurve::from_rows(rows).pairs();
    LinePlot::new(
        "Relative density against punch pressure",
        "upper punch pressure (MPa)",
        "relative density",
    )
    // The held points only: while the punch moves it reads the bed's rate-dependent stress
    // (rows with `converged = false` in the CSV), which would dwarf the curve.
    .with(
        "held points (punch at rest after each increment)",
        converged,
        Mark::LineDots,
    )
    .with(
        "fill (before the punch touches)",
        vec![(0.0, summary.outcome.fill_relative_density)],
        Mark::Dots,
    )
    .write_png(&out.join("density_vs_pressure.png"))?;
    heckel_plot(summary.heckel.as_ref(), rows).write_png(&out.join("heckel.png"))?;
    LinePlot::write_row_png(
        &force_displacement_plots(rows, summary.work.as_ref()),
        &out.join("force_vs_displacement.png"),
    )?;
    Ok(())
}

/// The Heckel plot: the held points the fit window holds, the others, and the fit's line
/// across its window, labelled as the summary prints it.
fn heckel_plot(fit: Option<&HeckelFit>, rows: &[PressRow]) -> LinePlot {
    let points: Vec<(f64, f64)> = CompactionCurve::from_rows(rows)
        .points()
        .iter()
        .filter(|h| h.relative_density < 1.0)
        .map(|h| (h.pressure_mpa, (1.0 / (1.0 - h.relative_density)).ln()))
        .collect();
    let plot = LinePlot::new(
        "Heckel plot of the held points",
        "upper punch pressure (MPa)",
        "ln(1 / (1 - D))",
    );
    let Some(h) = fit else {
        return plot.with("held points", points, Mark::Dots).from_origin();
    };
    let (lo, hi) = h.pressure_range_mpa;
    let (inside, outside): (Vec<_>, Vec<_>) =
        points.into_iter().partition(|&(p, _)| p >= lo && p <= hi);
    plot.with(
        &format!(
            "held points fitted ({lo:.0}-{hi:.0} MPa, {} points)",
            h.points
        ),
        inside,
        Mark::Dots,
    )
    .with("held points outside the window", outside, Mark::Dots)
    .with(
        &format!(
            "Heckel line: Py = {:.0} MPa, A = {:.3}, R2 = {:.4}",
            h.yield_pressure_mpa, h.a, h.r_squared
        ),
        vec![(lo, h.k_per_mpa * lo + h.a), (hi, h.k_per_mpa * hi + h.a)],
        Mark::Line,
    )
    .from_origin()
}

/// `force_vs_displacement.png`: the upper punch's loop (held loading points, the dwell, the
/// unloading), the top of the stroke where the loop opens, and the ejection (the wall's
/// friction load against the lower punch's travel).
fn force_displacement_plots(rows: &[PressRow], work: Option<&CompactionWork>) -> [LinePlot; 3] {
    let start = rows
        .iter()
        .find(|r| r.phase == Phase::Compression)
        .map_or(0.0, |r| r.upper_punch_mm);
    let travel = |r: &PressRow| (start - r.upper_punch_mm, r.upper_force_n);
    // The held points only on the loading branch: a row recorded with the punch moving reads
    // the bed's rate-dependent stress, up to several times the held curve at the same
    // density (summary.json's `moving_rows`).
    let loading: Vec<(f64, f64)> = std::iter::once((0.0, 0.0))
        .chain(rows.iter().filter(|r| r.is_held()).map(travel))
        .collect();
    let dwell: Vec<(f64, f64)> = rows
        .iter()
        .filter(|r| r.phase == Phase::Dwell)
        .map(travel)
        .collect();
    // The unloading until the punch leaves the compact (its first row at zero force).
    let mut unloading: Vec<(f64, f64)> = Vec::new();
    for (x, f) in rows
        .iter()
        .rev()
        .find(|r| r.phase == Phase::Dwell)
        .into_iter()
        .chain(rows.iter().filter(|r| r.phase == Phase::Unloading))
        .map(travel)
    {
        unloading.push((x, f));
        if f <= 0.0 {
            break;
        }
    }
    // The top of the stroke, where the loop opens: five times the unloading's travel.
    let top = unloading.first().map_or(0.0, |p| p.0);
    let recovered = top - unloading.last().map_or(top, |p| p.0);
    let from = top - (5.0 * recovered).max(0.01 * top);
    let zoom = |points: &[(f64, f64)]| clip_from(points, from);
    let title = match work {
        Some(w) => format!(
            "Upper punch: net work {:.2} J, elastic {:.2} J ({:.1}%)",
            w.net_j,
            w.elastic_j,
            100.0 * w.elastic_fraction
        ),
        None => "Upper punch force against its travel".into(),
    };
    let x_label = "upper punch travel from the compression's start (mm)";
    let compaction = LinePlot::new(&title, x_label, "upper punch force (N)")
        .with(
            "loading: held points (punch at rest)",
            loading.clone(),
            Mark::LineDots,
        )
        .with("dwell (punch held)", dwell.clone(), Mark::LineDots)
        .with(
            "unloading (punch rising), to zero force",
            unloading.clone(),
            Mark::LineDots,
        )
        .from_origin()
        .legend_at(Legend::UpperLeft);
    let loop_top = LinePlot::new(
        "The top of the stroke: dwell and elastic recovery",
        x_label,
        "upper punch force (N)",
    )
    .with("loading: held points", zoom(&loading), Mark::LineDots)
    .with("dwell", dwell, Mark::LineDots)
    .with("unloading", unloading, Mark::LineDots)
    .legend_at(Legend::UpperLeft);
    let ejection: Vec<&PressRow> = rows.iter().filter(|r| r.phase == Phase::Ejection).collect();
    let profile: Vec<(f64, f64)> = ejection
        .first()
        .map(|first| {
            ejection
                .iter()
                .map(|r| (r.lower_punch_mm - first.lower_punch_mm, -r.wall_friction_n))
                .collect()
        })
        .unwrap_or_default();
    let ejection = LinePlot::new(
        "Ejection: the die wall's friction on the tablet",
        "lower punch travel (mm)",
        "ejection force (N)",
    )
    .with("wall friction load", profile, Mark::Line)
    .from_origin();
    [compaction, loop_top, ejection]
}

/// The points of a polyline from `x0` on, starting with the point interpolated at `x0`.
fn clip_from(points: &[(f64, f64)], x0: f64) -> Vec<(f64, f64)> {
    let mut out = Vec::new();
    for w in points.windows(2) {
        let ((xa, fa), (xb, fb)) = (w[0], w[1]);
        if xa < x0 && xb >= x0 {
            out.push((x0, fa + (fb - fa) * (x0 - xa) / (xb - xa)));
        }
        if xb >= x0 {
            out.push((xb, fb));
        }
    }
    out
}

/// The ejection profile (`ejection.png`: the wall's friction load against the lower punch's
/// travel) and, after a diametral test, `diametral.csv` and `diametral.png`.
fn write_tablet_outputs(
    out: &Path,
    rows: &[PressRow],
    diametral: &[DiametralRow],
) -> Result<(), Box<dyn std::error::Error>> {
    let ejection: Vec<&PressRow> = rows.iter().filter(|r| r.phase == Phase::Ejection).collect();
    if let Some(first) = ejection.first() {
        let profile: Vec<(f64, f64)> = ejection
            .iter()
            .map(|r| (r.lower_punch_mm - first.lower_punch_mm, -r.wall_friction_n))
            .collect();
        LinePlot::new(
            "Ejection: the die wall's friction on the tablet",
            "lower punch travel (mm)",
            "ejection force (N)",
        )
        .with("wall friction load", profile, Mark::Line)
        .write_png(&out.join("ejection.png"))?;
    }
    if !diametral.is_empty() {
        write_csv(&out.join("diametral.csv"), diametral)?;
        let curve: Vec<(f64, f64)> = diametral
            .iter()
            .map(|r| (2.0 * r.platen_travel_mm, r.force_n))
            .collect();
        LinePlot::new(
            "Diametral compression of the ejected tablet",
            "platen closure (mm)",
            "diametral force (N)",
        )
        .with("mean platen load", curve, Mark::Line)
        .write_png(&out.join("diametral.png"))?;
    }
    Ok(())
}

fn print_summary(s: &Summary, out: &Path) {
    let o = &s.outcome;
    println!(
        "punch press: {} granules, {} steps, {:.1} s",
        s.granules, s.steps, s.wall_time_s
    );
    if let Some(m) = &s.material {
        println!("  material                     {}", m.describe());
    }
    if o.compression_budget_spent {
        println!(
            "  the compression spent its step budget (compression.max_steps) short of its targets: the record ends at the last held point"
        );
    }
    println!(
        "  fill relative density        {:.3}",
        o.fill_relative_density
    );
    if let Some(d) = s.density_at_100_mpa {
        println!("  relative density at 100 MPa  {d:.3}");
    }
    if let Some(d) = s.density_at_200_mpa {
        println!("  relative density at 200 MPa  {d:.3}");
    }
    println!(
        "  max punch pressure           {:.1} MPa (D = {:.3})",
        o.max_punch_pressure_mpa, o.max_relative_density
    );
    if let Some(h) = &s.heckel {
        println!(
            "  Heckel yield pressure        {:.0} MPa (R2 {:.4}, {:.0}-{:.0} MPa)",
            h.yield_pressure_mpa, h.r_squared, h.pressure_range_mpa.0, h.pressure_range_mpa.1
        );
    }
    if let Some(k) = &s.kawakita {
        println!(
            "  Kawakita a, b                {:.3}, {:.4} /MPa",
            k.a, k.b_per_mpa
        );
    }
    println!(
        "  radial/axial stress ratio    {:.2}",
        o.stress_ratio_at_max
    );
    if let Some(r) = o.elastic_recovery_percent {
        println!("  in-die elastic recovery      {r:.1} %");
    }
    if let Some(w) = &s.work {
        println!(
            "  work of compaction           {:.2} J net, {:.2} J elastic ({:.1}% of {:.2} J along the held curve; the punch spent {:.2} J at this rate)",
            w.net_j,
            w.elastic_j,
            100.0 * w.elastic_fraction,
            w.loading_j,
            w.loading_recorded_j
        );
    }
    if let Some(f) = o.residual_radial_wall_force_n {
        println!("  residual radial wall force   {f:.2} N");
    }
    if let Some(f) = o.ejection_force_n {
        println!("  ejection force               {f:.1} N");
    }
    if let Some(t) = &o.tablet {
        println!(
            "  intact mass fraction         {:.3}",
            t.intact_mass_fraction
        );
        println!(
            "  out-of-die recovery          {:.2} % thickness, {:.2} % diameter",
            t.out_of_die_recovery_percent, t.out_of_die_diameter_recovery_percent
        );
        if let (Some(st), Some(f)) = (t.tensile_strength_mpa, t.diametral_peak_force_n) {
            println!(
                "  tensile strength             {st:.2} MPa (peak {f:.1} N, d {:.2} mm, t {:.2} mm{})",
                t.diameter_mm,
                t.thickness_mm,
                if t.broke == Some(true) {
                    ""
                } else {
                    ", did not break"
                }
            );
        }
        if let Some(c) = o.capping_index {
            println!("  capping index                {c:.2}");
        }
        if let (Some(l), Some(b)) = (o.bonds_under_load, o.bonds) {
            println!(
                "  bonds                        {} formed, {} broken under load; {} standing at the end ({} broken in all: {} tension, {} shear, {} range, {} parted)",
                l.formed,
                l.broken(),
                b.standing,
                b.broken(),
                b.broken_tension,
                b.broken_shear,
                b.broken_range,
                b.parted
            );
        }
    }
    println!(
        "  max overlap / radius         {:.2} %",
        100.0 * o.max_overlap
    );
    if let Some(m) = &s.moving_rows {
        println!(
            "  moving rows, D >= {:.2}       {:.2}x the held curve (median), up to {:.2}x (D = {:.3}); {} of {} beyond 10%",
            m.min_density,
            m.median_ratio,
            m.max_ratio,
            m.max_at_density,
            m.beyond_10_percent,
            m.rows
        );
    }
    let phases: Vec<String> = s
        .phases
        .iter()
        .map(|c| format!("{:?} {} steps {:.1} s", c.phase, c.steps, c.wall_time_s).to_lowercase())
        .collect();
    println!("  phases                       {}", phases.join(", "));
    println!("  results in {}", out.display());
}
