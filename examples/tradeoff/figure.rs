//! The study's figures: `error_vs_time.png` and `curves.png`.

use std::path::Path;

use rapier_powder::report::{LinePlot, Mark};

use crate::measure::Measured;
use crate::table::TableRow;

/// The combined error of every variant against its median wall time.
pub fn error_vs_time(rows: &[TableRow], path: &Path) -> Result<(), Box<dyn std::error::Error>> {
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
    for r in rows {
        if let Some(e) = r.combined_err_pct {
            plot = plot.with(&r.variant, vec![(r.wall_time_median_s, e)], Mark::Dots);
        }
    }
    plot.write_png(path)?;
    Ok(())
}

/// The converged curves of the travel-per-step, time-step and resize-tolerance variants,
/// points above `clip` (MPa) left out.
pub fn curves(
    measured: &[Measured],
    clip: f64,
    path: &Path,
) -> Result<(), Box<dyn std::error::Error>> {
    // Converged points far above the target (a jammed bed's last increment) would squash the
    // axis: they are left out of the figure and kept in curves.csv.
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
        let pd = m
            .curve
            .pairs()
            .into_iter()
            .filter(|&(p, _)| p <= clip)
            .collect();
        curves = curves.with(&m.name, pd, Mark::Line);
    }
    curves.write_png(path)?;
    Ok(())
}
