//! The study's outputs: `table.csv`, `table.md` (with its notes) and `curves.csv`.

use std::path::Path;

use rapier_powder::press::PressConfig;
use rapier_powder::report::write_csv;
use serde::Serialize;

use crate::args::Args;
use crate::figure::{self, TradePoint};
use crate::measure::{Measured, held_rows, median, residual_force};

/// Relative densities at which the punch pressures are compared.
pub const DENSITIES: [f64; 3] = [0.6, 0.7, 0.8];
/// Punch pressures at which the relative densities are compared, MPa.
pub const PRESSURES: [f64; 3] = [25.0, 50.0, 100.0];

/// A row of `table.csv`. `None` is a blank cell.
#[derive(Serialize)]
pub struct TableRow {
    pub variant: String,
    pub change: String,
    pub wall_time_median_s: f64,
    pub wall_time_min_s: f64,
    pub wall_time_max_s: f64,
    pub repeats: usize,
    pub steps: usize,
    #[serde(rename = "p_at_d0.6_mpa")]
    pub p_at_d06: Option<f64>,
    #[serde(rename = "p_at_d0.7_mpa")]
    pub p_at_d07: Option<f64>,
    #[serde(rename = "p_at_d0.8_mpa")]
    pub p_at_d08: Option<f64>,
    #[serde(rename = "p_err_at_d0.6_pct")]
    pub p_err_d06: Option<f64>,
    #[serde(rename = "p_err_at_d0.7_pct")]
    pub p_err_d07: Option<f64>,
    #[serde(rename = "p_err_at_d0.8_pct")]
    pub p_err_d08: Option<f64>,
    pub d_at_25_mpa: Option<f64>,
    pub d_at_50_mpa: Option<f64>,
    pub d_at_100_mpa: Option<f64>,
    pub d_err_at_25_mpa: Option<f64>,
    pub d_err_at_50_mpa: Option<f64>,
    pub d_err_at_100_mpa: Option<f64>,
    pub heckel_py_mpa: Option<f64>,
    pub heckel_r_squared: Option<f64>,
    pub heckel_range_lo_mpa: Option<f64>,
    pub heckel_range_hi_mpa: Option<f64>,
    pub heckel_py_err_pct: Option<f64>,
    /// The same fit on the converged points at or below the target pressure only.
    pub heckel_py_to_target_mpa: Option<f64>,
    pub heckel_py_to_target_err_pct: Option<f64>,
    pub max_overlap_pct: f64,
    pub residual_force_after_dwell_pct: Option<f64>,
    pub combined_err_pct: Option<f64>,
    pub max_punch_pressure_mpa: f64,
    pub final_relative_density: f64,
    pub stiffness_scale: f64,
}

pub fn table_rows(measured: &[Measured], target_mpa: f64) -> Vec<TableRow> {
    let reference = measured.iter().find(|m| m.name == "reference");
    let ref_curve = reference.map(|m| &m.curve);
    let ref_py = ref_curve
        .and_then(|c| c.heckel())
        .map(|h| h.yield_pressure_mpa);
    let ref_py_to_target = ref_curve
        .and_then(|c| c.heckel_below(target_mpa))
        .map(|h| h.yield_pressure_mpa);
    measured
        .iter()
        .map(|m| {
            let curve = &m.curve;
            let p_at = DENSITIES.map(|d| curve.pressure_at(d));
            let p_err = DENSITIES.map(|d| {
                let p = curve.pressure_at(d)?;
                let pr = ref_curve?.pressure_at(d)?;
                Some(100.0 * (p / pr - 1.0))
            });
            let d_at = PRESSURES.map(|p| curve.density_at(p));
            let d_err = PRESSURES.map(|p| Some(curve.density_at(p)? - ref_curve?.density_at(p)?));
            let h = curve.heckel();
            let ht = curve.heckel_below(target_mpa).map(|h| h.yield_pressure_mpa);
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
                stiffness_scale: o.stiffness_scale,
            }
        })
        .collect()
}

/// A cell: the value with `prec` decimals (signed when `signed`), blank when absent.
pub fn cell(x: Option<f64>, prec: usize, signed: bool) -> String {
    match x {
        Some(v) if signed => format!("{v:+.prec$}"),
        Some(v) => format!("{v:.prec$}"),
        None => String::new(),
    }
}

pub fn markdown(base: &PressConfig, rows: &[TableRow], notes: &[String], args: &Args) -> String {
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
            "\nIs the reference converged? On this one fill {} at D = 0.6-0.8 (converged: \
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
pub struct CurvePoint<'a> {
    pub variant: &'a str,
    pub step: usize,
    pub punch_pressure_mpa: f64,
    pub relative_density: f64,
    pub compact_height_mm: f64,
    pub upper_force_n: f64,
    pub lower_force_n: f64,
    pub wall_friction_n: f64,
    pub radial_wall_pressure_mpa: f64,
    pub mean_alpha: f64,
    pub max_alpha: f64,
    pub max_overlap: f64,
    pub mean_overlap: f64,
    pub granules_in_die: usize,
}

pub fn write_outputs(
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
            held_rows(&m.rows).map(|r| CurvePoint {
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

    let trade: Vec<TradePoint> = rows
        .iter()
        .map(|r| TradePoint {
            variant: r.variant.clone(),
            wall_time_median_s: r.wall_time_median_s,
            combined_err_pct: r.combined_err_pct,
        })
        .collect();
    figure::error_vs_time(&trade, &out.join("error_vs_time.png"))?;
    let series: Vec<(String, Vec<(f64, f64)>)> = measured
        .iter()
        .map(|m| (m.name.clone(), m.curve.pairs()))
        .collect();
    figure::curves(&series, 2.0 * target, &out.join("curves.png"))?;
    Ok(md)
}

/// What the table's figures themselves call for: converged points far above the target,
/// Heckel fits that found no window, overlaps past the press's 5% bound.
pub fn data_notes(measured: &[Measured], rows: &[TableRow], target_mpa: f64) -> Vec<String> {
    let mut notes = Vec::new();
    let jumps: Vec<String> = measured
        .iter()
        .filter_map(|m| {
            let top = m
                .curve
                .points()
                .iter()
                .max_by(|a, b| a.pressure_mpa.total_cmp(&b.pressure_mpa))?;
            let (p, d) = (top.pressure_mpa, top.relative_density);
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
