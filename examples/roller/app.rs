//! The roller example's command line, run and output files (the scene is in `scene.rs`).
//! `tests/roller.rs` includes this file to run the example end to end.

use std::error::Error;
use std::path::{Path, PathBuf};
use std::time::Instant;

use clap::Parser;
use indicatif::{ProgressBar, ProgressStyle};
use plotters::prelude::*;
use rapier_powder::report::vtk::write_granules_vtk;
use rapier_powder::report::{register_font, write_csv};
use serde::Serialize;

use crate::measure::{Cell, Strip, Zone};
use crate::scene::{Numerics, Roller, RollerScene, Stage};

/// A roller driven across a layer of compactable granules in a tray: writes the layer's
/// density map, a profile along the track, a PNG of the map and a summary.
#[derive(Parser, Debug, Clone)]
#[command(version, about)]
pub struct Args {
    /// Output folder (replaced when the run succeeds; untouched when it fails).
    #[arg(long, default_value = "out/roller")]
    pub out: PathBuf,
    /// A small tray (a few hundred granules, a short track): for tests and a first look.
    #[arg(long)]
    pub quick: bool,
    /// Physical line load on the roller, N per mm of its length (> 0; default: the scene's, 30).
    #[arg(long)]
    pub line_load: Option<f64>,
    /// Drive speed along the track, mm/s (> 0; default: the scene's).
    #[arg(long)]
    pub speed: Option<f64>,
    /// Side of the density map's square cells, mm (from one granule diameter to half the
    /// tray's width; default: two granule diameters).
    #[arg(long)]
    pub cell_mm: Option<f64>,
    /// Seed of the granules' placement.
    #[arg(long)]
    pub seed: Option<u64>,
    /// Write a VTK snapshot of the granules every this many steps (>= 1), and at the end.
    #[arg(long)]
    pub vtk_every: Option<usize>,
    /// No progress bar (for scripts and tests).
    #[arg(long)]
    pub quiet: bool,
}

/// One row of `density_map.csv`.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct MapRow {
    /// Cell centre along the track, mm.
    pub x_mm: f64,
    /// Cell centre across the track, mm (0 on the track's centre line).
    pub z_mm: f64,
    /// The column's relative density implied by the radius mapping (see `Cell`).
    pub relative_density: f64,
    /// Granules whose centres lie in the column.
    pub granules: usize,
    /// Mass-weighted mean alpha of those granules.
    pub mean_alpha: f64,
    /// Solid volume over the column's volume up to the local height.
    pub column_density: f64,
    /// The layer's local height, mm.
    pub height_mm: f64,
    /// The relative density of the same cell when the layer had settled, before the roller.
    pub settled_relative_density: f64,
    /// Granules in the cell when the layer had settled.
    pub settled_granules: usize,
}

/// One row of `profile.csv`: the cells of one position along the track, under the roller's
/// length and beside it (beyond its ends by a cell), summed.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct ProfileRow {
    /// Position along the track, mm.
    pub x_mm: f64,
    /// Under the track: relative density after the pass.
    pub under_relative_density: f64,
    /// Under the track: relative density once settled.
    pub under_settled: f64,
    /// Beside the track: relative density after the pass.
    pub beside_relative_density: f64,
    /// Beside the track: relative density once settled.
    pub beside_settled: f64,
    /// Under the track: mean alpha after the pass.
    pub under_mean_alpha: f64,
    /// Beside the track: mean alpha after the pass.
    pub beside_mean_alpha: f64,
    /// Under the track: column density (solid over column volume) after the pass.
    pub under_column_density: f64,
    /// Beside the track: column density after the pass.
    pub beside_column_density: f64,
    /// Under the track: granules after the pass.
    pub under_granules: usize,
    /// Under the track: granules once settled.
    pub under_settled_granules: usize,
    /// Beside the track: granules after the pass.
    pub beside_granules: usize,
    /// Beside the track: granules once settled.
    pub beside_settled_granules: usize,
}

/// A strip of the layer before and after the pass.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct Change {
    /// Once settled, before the roller.
    pub settled: Strip,
    /// After the pass, the roller lifted off.
    pub after: Strip,
}

/// An ordinary body's record in the summary.
#[derive(Debug, Clone, Serialize)]
pub struct OrdinaryRecord {
    /// Its name.
    pub name: String,
    /// Its mass, kg.
    pub mass_kg: f64,
    /// Whether its collider's shape and mass are bit for bit what the scene built.
    pub unchanged: bool,
}

/// `summary.json`.
#[derive(Debug, Clone, Serialize)]
pub struct Summary {
    /// The scene's knobs.
    pub scene: RollerScene,
    /// The compaction numbers derived for it.
    pub numerics: Numerics,
    /// Granules at the start and at the end.
    pub granules: (usize, usize),
    /// Cube granules (the rest are balls).
    pub cuboids: usize,
    /// Total granule mass at the start and at the end, kg.
    pub mass_kg: (f64, f64),
    /// Steps of each stage, in run order.
    pub stage_steps: Vec<(Stage, usize)>,
    /// Steps in all.
    pub steps: usize,
    /// Wall time of the run, s.
    pub wall_time_s: f64,
    /// The roller's centre along the track at the start and the end of the drive, mm.
    pub roller_travel_mm: (f64, f64),
    /// How far the roller sank below where it was placed on the layer, mm (largest over the
    /// drive).
    pub roller_sink_mm: f64,
    /// The mean physical line load the layer carried over the drive, N/mm, from the solver's
    /// impulses on the roller (the load at equilibrium: the scene's line load). In f32 the
    /// contact springs would read the cubes sunk into the cylinder, whose overlaps parry
    /// misses at this scale (docs/roller.md).
    pub roller_mean_reaction_n_per_mm: f64,
    /// Under the track (cells wholly under the roller's length, within its travel).
    pub under: Change,
    /// Beside the track (cells beyond the roller's ends by a cell, within its travel).
    pub beside: Change,
    /// Whole-layer mean alpha at the end.
    pub mean_alpha: f64,
    /// Largest contact overlap over the granule radius once the roller was on.
    pub max_overlap: f64,
    /// Steps whose overlap passed the coupling's warning bound (5% of the radius).
    pub overlap_warning_steps: usize,
    /// The ordinary rigid bodies.
    pub ordinary: Vec<OrdinaryRecord>,
    /// The density map's cell side, mm.
    pub cell_mm: f64,
}

/// What a run leaves for its caller (the test reads the scene's final state).
#[allow(dead_code)] // the example prints the summary; tests/roller.rs reads the rest
pub struct Outcome {
    /// The summary written to `summary.json`.
    pub summary: Summary,
    /// The scene at the end.
    pub roller: Roller,
    /// The density map once settled.
    pub settled: Vec<Cell>,
    /// The density map after the pass.
    pub after: Vec<Cell>,
}

/// The scene the arguments ask for, validated.
pub fn scene_of(args: &Args) -> Result<(RollerScene, f64), Box<dyn Error>> {
    let mut scene = if args.quick {
        RollerScene::quick()
    } else {
        RollerScene::default()
    };
    if let Some(q) = args.line_load {
        scene.line_load_n_per_mm = q;
    }
    if let Some(v) = args.speed {
        scene.roller_speed_mm_per_s = v;
    }
    if let Some(s) = args.seed {
        scene.seed = s;
    }
    scene.validate().map_err(|e| {
        e.replace("line_load_n_per_mm", "--line-load")
            .replace("roller_speed_mm_per_s", "--speed")
    })?;
    let d = 2.0 * scene.granule_radius_mm;
    let cell = args.cell_mm.unwrap_or(2.0 * d);
    let cell_max = 0.5 * scene.tray_width_mm;
    if !(cell.is_finite() && cell >= d && cell <= cell_max) {
        return Err(
            format!("--cell-mm = {cell} is out of range: allowed [{d}, {cell_max}] mm").into(),
        );
    }
    if args.vtk_every == Some(0) {
        return Err("--vtk-every = 0 is out of range: allowed [1, inf)".into());
    }
    Ok((scene, cell))
}

/// Runs the scene and writes every output into `args.out` (through a scratch folder renamed
/// into place at the end, so a failed run leaves no files that look like results).
pub fn run(args: &Args) -> Result<Outcome, Box<dyn Error>> {
    let (scene, cell_mm) = scene_of(args)?;
    let started = Instant::now();
    let scratch = scratch_dir(&args.out);
    let _ = std::fs::remove_dir_all(&scratch);
    std::fs::create_dir_all(&scratch)?;
    let result = simulate(scene, cell_mm, args, &scratch, started);
    let outcome = match result {
        Ok(o) => o,
        Err(e) => {
            let _ = std::fs::remove_dir_all(&scratch);
            return Err(e);
        }
    };
    let _ = std::fs::remove_dir_all(&args.out);
    if let Some(parent) = args.out.parent() {
        std::fs::create_dir_all(parent)?;
    }
    std::fs::rename(&scratch, &args.out)?;
    Ok(outcome)
}

fn simulate(
    scene: RollerScene,
    cell_mm: f64,
    args: &Args,
    out: &Path,
    started: Instant,
) -> Result<Outcome, Box<dyn Error>> {
    let mut roller = Roller::new(scene)?;
    let start_totals = roller.powder.totals();
    let bar = if args.quiet {
        ProgressBar::hidden()
    } else {
        ProgressBar::new(roller.planned_steps() as u64)
    };
    bar.set_style(ProgressStyle::with_template(
        "{bar:40} {pos}/{len} steps, {msg}, {elapsed} (eta {eta})",
    )?);
    if args.vtk_every.is_some() {
        std::fs::create_dir_all(out.join("vtk"))?;
    }
    let mut vtk_error = None;
    let snapshot = |r: &Roller, vtk_error: &mut Option<Box<dyn Error>>| {
        let (pos, rad, alpha, p) = r.snapshot();
        let file = out.join("vtk").join(format!("granules_{:07}.vtk", r.steps));
        if let Err(e) = write_granules_vtk(&file, &pos, &rad, &alpha, &p) {
            vtk_error.get_or_insert(e.into());
        }
    };
    let mut settled = None;
    let mut stage_steps: Vec<(Stage, usize)> = Vec::new();
    let mut travel = (f64::NAN, f64::NAN);
    let mut lowest = f64::INFINITY;
    let mut planned = roller.planned_steps();
    roller.run(|r| {
        match stage_steps.last_mut() {
            Some((s, n)) if *s == r.stage => *n += 1,
            _ => {
                if r.stage == Stage::Relax {
                    // The settling stopped early: the bar's length follows.
                    planned = planned - r.scene.settle_steps + r.steps - 1;
                    bar.set_length(planned as u64);
                }
                stage_steps.push((r.stage, 1));
            }
        }
        if r.stage == Stage::Press && settled.is_none() {
            // The first step with the roller on: the map of the settled layer is the one
            // before it (one step of the roller's approach does not move the layer).
            settled = Some(r.density_map(cell_mm));
        }
        if r.stage == Stage::Roll {
            let c = r.roller_centre();
            if travel.0.is_nan() {
                travel.0 = 1e3 * c[0];
            }
            travel.1 = 1e3 * c[0];
            lowest = lowest.min(c[1]);
        }
        bar.set_position(r.steps as u64);
        let stage = format!("{:?}", r.stage).to_lowercase();
        match r.stage {
            Stage::Press | Stage::Roll => bar.set_message(format!(
                "{stage}, the layer carries {:.1} N/mm",
                r.roller_reaction_n_per_mm()
            )),
            _ => bar.set_message(stage),
        }
        if args.vtk_every.is_some_and(|n| r.steps.is_multiple_of(n)) {
            snapshot(r, &mut vtk_error);
        }
    })?;
    bar.finish_and_clear();
    if args.vtk_every.is_some() {
        snapshot(&roller, &mut vtk_error);
    }
    if let Some(e) = vtk_error {
        return Err(e);
    }
    let settled = settled.ok_or("the roller never went on")?;
    let after = roller.density_map(cell_mm);
    let end_totals = roller.powder.totals();
    let strip = |map: &[Cell], zone: Zone| {
        Strip::of(map.iter().filter(|c| roller.zone(c, cell_mm) == zone))
    };
    let summary = Summary {
        scene,
        numerics: roller.numerics,
        granules: (start_totals.granules, end_totals.granules),
        cuboids: roller.cuboids,
        mass_kg: (start_totals.mass, end_totals.mass),
        stage_steps,
        steps: roller.steps,
        wall_time_s: started.elapsed().as_secs_f64(),
        roller_travel_mm: travel,
        roller_sink_mm: 1e3 * (roller.roller_start_y - lowest),
        roller_mean_reaction_n_per_mm: roller.roll_reaction.0
            / roller.roll_reaction.1.max(1) as f64
            / scene.roller_length_mm,
        under: Change {
            settled: strip(&settled, Zone::Under),
            after: strip(&after, Zone::Under),
        },
        beside: Change {
            settled: strip(&settled, Zone::Beside),
            after: strip(&after, Zone::Beside),
        },
        mean_alpha: end_totals.mean_alpha,
        max_overlap: roller.max_overlap,
        overlap_warning_steps: roller.overlap_warnings,
        ordinary: roller
            .ordinary
            .iter()
            .map(|o| OrdinaryRecord {
                name: o.name.to_string(),
                mass_kg: roller.world.colliders[o.collider].mass() as f64,
                unchanged: roller.ordinary_unchanged(o),
            })
            .collect(),
        cell_mm,
    };
    write_outputs(out, &roller, &settled, &after, &summary)?;
    Ok(Outcome {
        summary,
        roller,
        settled,
        after,
    })
}

fn scratch_dir(out: &Path) -> PathBuf {
    let name = out
        .file_name()
        .map_or("roller".into(), |n| n.to_string_lossy().into_owned());
    out.with_file_name(format!(".{name}.partial"))
}

fn write_outputs(
    out: &Path,
    roller: &Roller,
    settled: &[Cell],
    after: &[Cell],
    summary: &Summary,
) -> Result<(), Box<dyn Error>> {
    let rows: Vec<MapRow> = after
        .iter()
        .zip(settled)
        .map(|(c, s)| MapRow {
            x_mm: c.x_mm,
            z_mm: c.z_mm,
            relative_density: c.relative_density,
            granules: c.granules,
            mean_alpha: c.mean_alpha,
            column_density: c.column_density,
            height_mm: c.height_mm,
            settled_relative_density: s.relative_density,
            settled_granules: s.granules,
        })
        .collect();
    write_csv(&out.join("density_map.csv"), &rows)?;

    let cell = summary.cell_mm;
    let mut xs: Vec<f64> = after.iter().map(|c| c.x_mm).collect();
    xs.dedup_by(|a, b| (*a - *b).abs() < 1e-9);
    let profile: Vec<ProfileRow> =
        xs.iter()
            .map(|&x| {
                let pick = |map: &[Cell], zone: Zone| {
                    Strip::of(map.iter().filter(|c| {
                        (c.x_mm - x).abs() < 1e-9 && roller.zone_across(c, cell) == zone
                    }))
                };
                let (u, b) = (pick(after, Zone::Under), pick(after, Zone::Beside));
                let (us, bs) = (pick(settled, Zone::Under), pick(settled, Zone::Beside));
                ProfileRow {
                    x_mm: x,
                    under_relative_density: u.relative_density,
                    under_settled: us.relative_density,
                    beside_relative_density: b.relative_density,
                    beside_settled: bs.relative_density,
                    under_mean_alpha: u.mean_alpha,
                    beside_mean_alpha: b.mean_alpha,
                    under_column_density: u.column_density,
                    beside_column_density: b.column_density,
                    under_granules: u.granules,
                    under_settled_granules: us.granules,
                    beside_granules: b.granules,
                    beside_settled_granules: bs.granules,
                }
            })
            .collect();
    write_csv(&out.join("profile.csv"), &profile)?;
    std::fs::write(
        out.join("summary.json"),
        serde_json::to_string_pretty(summary)?,
    )?;
    draw_map(&out.join("density_map.png"), roller, after, summary)?;
    Ok(())
}

/// A perceptually ordered colour map (viridis, by its nine stops), `t` in [0, 1].
fn viridis(t: f64) -> RGBColor {
    const STOPS: [(u8, u8, u8); 9] = [
        (68, 1, 84),
        (71, 44, 122),
        (59, 81, 139),
        (44, 113, 142),
        (33, 144, 141),
        (39, 173, 129),
        (92, 200, 99),
        (170, 220, 50),
        (253, 231, 37),
    ];
    let t = t.clamp(0.0, 1.0) * (STOPS.len() - 1) as f64;
    let i = (t.floor() as usize).min(STOPS.len() - 2);
    let f = t - i as f64;
    let mix = |a: u8, b: u8| (a as f64 + f * (b as f64 - a as f64)).round() as u8;
    let (a, b) = (STOPS[i], STOPS[i + 1]);
    RGBColor(mix(a.0, b.0), mix(a.1, b.1), mix(a.2, b.2))
}

/// The map of the layer coloured by relative density, with a colour bar and the track's
/// outline.
fn draw_map(
    path: &Path,
    roller: &Roller,
    cells: &[Cell],
    summary: &Summary,
) -> Result<(), Box<dyn Error>> {
    register_font();
    let s = &summary.scene;
    let (hl, hw) = (0.5 * s.tray_length_mm, 0.5 * s.tray_width_mm);
    let filled: Vec<&Cell> = cells.iter().filter(|c| c.granules > 0).collect();
    let lo = filled
        .iter()
        .map(|c| c.relative_density)
        .fold(f64::INFINITY, f64::min);
    let hi = filled
        .iter()
        .map(|c| c.relative_density)
        .fold(f64::NEG_INFINITY, f64::max);
    let (lo, hi) = if lo.is_finite() && hi > lo {
        ((lo * 50.0).floor() / 50.0, (hi * 50.0).ceil() / 50.0)
    } else {
        (0.0, 1.0)
    };
    let width = 1100u32;
    let plot_w = 900u32;
    let height = (140.0 + (plot_w as f64 - 100.0) * s.tray_width_mm / s.tray_length_mm) as u32;
    let root = BitMapBackend::new(path, (width, height.max(360))).into_drawing_area();
    root.fill(&WHITE)?;
    let (left, right) = root.split_horizontally(plot_w);
    let mut chart = ChartBuilder::on(&left)
        .caption(
            format!(
                "Relative density of the layer after one pass ({:.0} N/mm, {:.0} mm/s)",
                s.line_load_n_per_mm, s.roller_speed_mm_per_s
            ),
            ("sans-serif", 22),
        )
        .margin(12)
        .x_label_area_size(48)
        .y_label_area_size(60)
        .build_cartesian_2d(-hl..hl, -hw..hw)?;
    chart
        .configure_mesh()
        .disable_mesh()
        .x_desc("along the track, x (mm)")
        .y_desc("across the track, z (mm)")
        .label_style(("sans-serif", 15))
        .axis_desc_style(("sans-serif", 17))
        .draw()?;
    let cell = summary.cell_mm;
    let (cx, cz) = (
        s.tray_length_mm / (s.tray_length_mm / cell).round().max(1.0),
        s.tray_width_mm / (s.tray_width_mm / cell).round().max(1.0),
    );
    chart.draw_series(cells.iter().map(|c| {
        let colour = if c.granules > 0 {
            viridis((c.relative_density - lo) / (hi - lo)).filled()
        } else {
            RGBColor(220, 220, 220).filled()
        };
        Rectangle::new(
            [
                (c.x_mm - 0.5 * cx, c.z_mm - 0.5 * cz),
                (c.x_mm + 0.5 * cx, c.z_mm + 0.5 * cz),
            ],
            colour,
        )
    }))?;
    // The track: the roller's footprint swept from its start to its end.
    let (a, b) = s.track_mm();
    let (r, half) = (s.roller_radius_mm, 0.5 * s.roller_length_mm);
    let (a, b) = (
        summary.roller_travel_mm.0.min(a),
        summary.roller_travel_mm.1.max(b),
    );
    let track = [
        (a - 0.5 * r, -half),
        (b + 0.5 * r, -half),
        (b + 0.5 * r, half),
        (a - 0.5 * r, half),
        (a - 0.5 * r, -half),
    ];
    chart
        .draw_series(std::iter::once(PathElement::new(
            track.to_vec(),
            RED.stroke_width(3),
        )))?
        .label("roller track")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], RED.stroke_width(3)));
    // The ordinary steel ball in its corner.
    for o in roller.ordinary.iter().filter(|o| o.name == "steel_ball") {
        let p = roller.world.bodies[o.body].translation();
        chart
            .draw_series(std::iter::once(Circle::new(
                (1e3 * p.x as f64, 1e3 * p.z as f64),
                8,
                WHITE.stroke_width(3),
            )))?
            .label("steel ball (not a granule)")
            .legend(|(x, y)| Circle::new((x + 10, y), 6, BLACK.stroke_width(2)));
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font(("sans-serif", 15))
        .position(SeriesLabelPosition::UpperLeft)
        .draw()?;

    // The colour bar.
    let mut bar = ChartBuilder::on(&right)
        .margin_top(60)
        .margin_bottom(60)
        .margin_right(20)
        .top_x_label_area_size(18)
        .y_label_area_size(70)
        .caption("relative density", ("sans-serif", 16))
        .build_cartesian_2d(0.0..1.0, lo..hi)?;
    bar.configure_mesh()
        .disable_mesh()
        .disable_x_axis()
        .label_style(("sans-serif", 15))
        .y_label_formatter(&|v| format!("{v:.2}"))
        .draw()?;
    let n = 100;
    bar.draw_series((0..n).map(|k| {
        let (v0, v1) = (
            lo + (hi - lo) * k as f64 / n as f64,
            lo + (hi - lo) * (k + 1) as f64 / n as f64,
        );
        Rectangle::new(
            [(0.0, v0), (1.0, v1)],
            viridis((k as f64 + 0.5) / n as f64).filled(),
        )
    }))?;
    root.present()?;
    Ok(())
}

/// Prints the run's figures.
pub fn print_summary(s: &Summary, out: &Path) {
    println!(
        "roller: {} granules ({} cubes), {} steps, {:.1} s",
        s.granules.0, s.cuboids, s.steps, s.wall_time_s
    );
    println!(
        "  line load {:.1} N/mm, carried {:.1} N/mm on average over the drive; sank {:.2} mm",
        s.scene.line_load_n_per_mm, s.roller_mean_reaction_n_per_mm, s.roller_sink_mm
    );
    for (name, c) in [
        ("under the track", &s.under),
        ("beside the track", &s.beside),
    ] {
        println!(
            "  {name:17} relative density {:.3} -> {:.3}, mean alpha {:.3} -> {:.3}, granules {} -> {}",
            c.settled.relative_density,
            c.after.relative_density,
            c.settled.mean_alpha,
            c.after.mean_alpha,
            c.settled.granules,
            c.after.granules
        );
    }
    println!(
        "  max overlap {:.2} % of the radius ({} steps warned)",
        100.0 * s.max_overlap,
        s.overlap_warning_steps
    );
    println!("  results in {}", out.display());
}
