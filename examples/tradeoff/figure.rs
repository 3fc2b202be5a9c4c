//! The study's figures: `error_vs_time.png` (every variant's combined error against its wall
//! time, each point labelled with its variant, the Pareto front marked) and `curves.png` (the
//! held curves of the travel-per-step, time-step and resize-tolerance variants). `--redraw`
//! draws both again from `table.csv` and `curves.csv`.

use std::error::Error;
use std::path::Path;

use plotters::prelude::*;
use plotters::style::text_anchor;
use rapier_powder::report::{LinePlot, Mark, register_font};
use serde::Deserialize;

/// One variant's point of `error_vs_time.png`: the `table.csv` columns of those names.
#[derive(Debug, Clone, Deserialize)]
pub struct TradePoint {
    pub variant: String,
    pub wall_time_median_s: f64,
    pub combined_err_pct: Option<f64>,
}

/// One row of `curves.csv`, the columns `curves.png` needs.
#[derive(Debug, Deserialize)]
struct CurveCsvPoint {
    variant: String,
    punch_pressure_mpa: f64,
    relative_density: f64,
}

/// The variants `curves.png` draws.
const CURVE_VARIANTS: [&str; 8] = [
    "reference",
    "reference_half",
    "default",
    "travel_x2",
    "travel_half",
    "dt_half",
    "resize_tol_0",
    "resize_tol_1e-3",
];

/// Image size of both figures, pixels.
const SIZE: (u32, u32) = (1200, 800);
/// Point labels' font size, pixels.
const LABEL_PX: u32 = 13;

/// `--redraw DIR`: `DIR/error_vs_time.png` from `DIR/table.csv` and, when `DIR/curves.csv`
/// is there, `DIR/curves.png` from it, curve points above `clip` MPa left out; the files
/// drawn.
pub fn redraw(dir: &Path, clip: f64) -> Result<Vec<&'static str>, Box<dyn Error>> {
    let read = |name: &str| {
        let path = dir.join(name);
        csv::Reader::from_path(&path).map_err(|e| format!("{}: {e}", path.display()))
    };
    let points = read("table.csv")?
        .deserialize()
        .collect::<Result<Vec<TradePoint>, _>>()
        .map_err(|e| format!("{}: {e}", dir.join("table.csv").display()))?;
    error_vs_time(&points, &dir.join("error_vs_time.png"))?;
    if !dir.join("curves.csv").exists() {
        return Ok(vec!["error_vs_time.png"]);
    }
    let rows = read("curves.csv")?
        .deserialize()
        .collect::<Result<Vec<CurveCsvPoint>, _>>()
        .map_err(|e| format!("{}: {e}", dir.join("curves.csv").display()))?;
    // One series per variant, in the order of their first row.
    let mut series: Vec<(String, Vec<(f64, f64)>)> = Vec::new();
    for r in rows {
        let point = (r.punch_pressure_mpa, r.relative_density);
        match series.iter_mut().find(|(name, _)| *name == r.variant) {
            Some((_, points)) => points.push(point),
            None => series.push((r.variant, vec![point])),
        }
    }
    curves(&series, clip, &dir.join("curves.png"))?;
    Ok(vec!["error_vs_time.png", "curves.png"])
}

/// The held curves `(P MPa, D)` of [`CURVE_VARIANTS`] among `series`, points above `clip` MPa
/// left out (a jammed bed's last increment would squash the axis; `curves.csv` keeps them).
pub fn curves(
    series: &[(String, Vec<(f64, f64)>)],
    clip: f64,
    path: &Path,
) -> Result<(), Box<dyn Error>> {
    let mut plot = LinePlot::new(
        &format!(
            "Converged compaction curves (points above {clip:.0} MPa not drawn: see curves.csv)"
        ),
        "upper punch pressure (MPa)",
        "relative density",
    );
    plot.size = SIZE;
    for (name, points) in series {
        if CURVE_VARIANTS.contains(&name.as_str()) {
            let kept = points.iter().copied().filter(|&(p, _)| p <= clip).collect();
            plot = plot.with(name, kept, Mark::Line);
        }
    }
    plot.write_png(path)?;
    Ok(())
}

/// The points no other point beats in both wall time and error (at most as slow and as far
/// from the reference, and better in one of the two), as indices sorted by wall time.
fn pareto_front(points: &[(f64, f64)]) -> Vec<usize> {
    let beats = |a: (f64, f64), b: (f64, f64)| a.0 <= b.0 && a.1 <= b.1 && (a.0 < b.0 || a.1 < b.1);
    let mut front: Vec<usize> = (0..points.len())
        .filter(|&i| !points.iter().any(|&q| beats(q, points[i])))
        .collect();
    front.sort_by(|&a, &b| points[a].0.total_cmp(&points[b].0));
    front
}

/// The top of the error axis: the largest error, unless the largest few stand more than twice
/// as high as the next (then they are drawn on the axis's top edge, their values in their
/// labels); 15% headroom.
fn error_axis_top(errors: &[f64]) -> f64 {
    let mut e: Vec<f64> = errors.to_vec();
    e.sort_by(|a, b| b.total_cmp(a));
    let mut i = 0;
    while i + 1 < e.len() && i < e.len() / 4 && e[i + 1] > 0.0 && e[i] > 2.0 * e[i + 1] {
        i += 1;
    }
    let top = e.get(i).copied().unwrap_or(1.0);
    if top > 0.0 { 1.15 * top } else { 1.0 }
}

/// A rectangle in pixels: left, top, right, bottom.
type Rect = (i32, i32, i32, i32);

fn overlaps(a: Rect, b: Rect) -> bool {
    a.0 < b.2 && b.0 < a.2 && a.1 < b.3 && b.1 < a.3
}

/// Where a label of `size` pixels goes beside the point at `p`: the first place, nearest
/// first, that stays inside `area` and clear of `taken` (other labels, the markers, the
/// legend); with whether it is far enough to need a leader line back to the point.
fn place_label(p: (i32, i32), size: (i32, i32), area: Rect, taken: &[Rect]) -> (Rect, bool) {
    let (w, h) = size;
    let gap = 7;
    let mut candidates = vec![
        ((p.0 + gap, p.1 - h / 2), false),
        ((p.0 - gap - w, p.1 - h / 2), false),
        ((p.0 - w / 2, p.1 - gap - h), false),
        ((p.0 - w / 2, p.1 + gap), false),
    ];
    for k in 1..=12 {
        for sign in [-1, 1] {
            let y = p.1 - h / 2 + sign * k * (h + 2);
            candidates.push(((p.0 + 3 * gap, y), true));
            candidates.push(((p.0 - 3 * gap - w, y), true));
        }
    }
    let rect = |(x, y): (i32, i32)| (x, y, x + w, y + h);
    let inside = |r: Rect| r.0 >= area.0 && r.1 >= area.1 && r.2 <= area.2 && r.3 <= area.3;
    candidates
        .iter()
        .map(|&(at, lead)| (rect(at), lead))
        .find(|&(r, _)| inside(r) && !taken.iter().any(|&t| overlaps(r, t)))
        .unwrap_or((rect(candidates[0].0), false))
}

/// `error_vs_time.png`: the combined error of every variant against its median wall time
/// (log axis), each point labelled with its variant; the Pareto front (the fastest setting at
/// each error) drawn as red squares joined by a line.
pub fn error_vs_time(points: &[TradePoint], path: &Path) -> Result<(), Box<dyn Error>> {
    register_font();
    let pts: Vec<(&str, f64, f64)> = points
        .iter()
        .filter_map(|p| {
            Some((
                p.variant.as_str(),
                p.wall_time_median_s,
                p.combined_err_pct?,
            ))
        })
        .filter(|&(_, t, e)| t > 0.0 && t.is_finite() && e.is_finite())
        .collect();
    let te: Vec<(f64, f64)> = pts.iter().map(|&(_, t, e)| (t, e)).collect();
    let front = pareto_front(&te);
    let errors: Vec<f64> = te.iter().map(|p| p.1).collect();
    let y_top = error_axis_top(&errors);
    let t_lo = te.iter().map(|p| p.0).fold(f64::INFINITY, f64::min);
    let t_hi = te.iter().map(|p| p.0).fold(0.0, f64::max);
    let (t_lo, t_hi) = if t_lo.is_finite() && t_hi > 0.0 {
        (t_lo / 1.3, t_hi * 1.3)
    } else {
        (1.0, 10.0)
    };
    // Errors past the axis sit just under its top edge.
    let drawn = |e: f64| if e > y_top { 0.97 * y_top } else { e };

    let root = BitMapBackend::new(path, SIZE).into_drawing_area();
    root.fill(&WHITE)?;
    let mut chart = ChartBuilder::on(&root)
        .caption(
            "Combined error against wall time (error: max |dP| at D = 0.6, 0.7, 0.8 vs reference)",
            ("sans-serif", 24),
        )
        .margin(16)
        .x_label_area_size(48)
        .y_label_area_size(72)
        .build_cartesian_2d((t_lo..t_hi).log_scale(), -0.03 * y_top..y_top)?;
    chart
        .configure_mesh()
        .x_desc("wall time, median (s, log scale)")
        // The log axis's own labels start at the first power of ten: ticks of its own below.
        .x_label_formatter(&|_| String::new())
        .disable_x_mesh()
        .y_desc("combined error (%)")
        .label_style(("sans-serif", 15))
        .axis_desc_style(("sans-serif", 17))
        .draw()?;

    let (xr, yr) = chart.plotting_area().get_pixel_range();
    let area: Rect = (xr.start, yr.start, xr.end, yr.end);
    let tick_font = ("sans-serif", 15)
        .into_font()
        .color(&BLACK)
        .pos(text_anchor::Pos::new(
            text_anchor::HPos::Center,
            text_anchor::VPos::Top,
        ));
    for decade in [0.1, 1.0, 10.0, 100.0, 1000.0] {
        for m in [1.0, 2.0, 3.0, 5.0, 7.0] {
            let t = m * decade;
            if t < t_lo || t > t_hi {
                continue;
            }
            chart.draw_series(LineSeries::new(
                [(t, -0.03 * y_top), (t, y_top)],
                BLACK.mix(0.12).stroke_width(1),
            ))?;
            let x = chart.backend_coord(&(t, 0.0)).0;
            root.draw(&Text::new(
                format!("{t}"),
                (x, area.3 + 6),
                tick_font.clone(),
            ))?;
        }
    }

    let zero = RGBColor(150, 150, 150);
    let front_colour = RGBColor(200, 30, 30);
    let dot_colour = RGBColor(30, 70, 150);
    chart.draw_series(LineSeries::new(
        [(t_lo, 0.0), (t_hi, 0.0)],
        zero.stroke_width(2),
    ))?;
    chart.draw_series(LineSeries::new(
        front.iter().map(|&i| (te[i].0, drawn(te[i].1))),
        front_colour.stroke_width(2),
    ))?;
    for (i, &(t, e)) in te.iter().enumerate() {
        let at = (t, drawn(e));
        if front.contains(&i) {
            chart.draw_series(std::iter::once(
                EmptyElement::at(at) + Rectangle::new([(-5, -5), (5, 5)], front_colour.filled()),
            ))?;
        } else if e > y_top {
            chart.draw_series(std::iter::once(TriangleMarker::new(
                at,
                6,
                dot_colour.filled(),
            )))?;
        } else {
            chart.draw_series(std::iter::once(Circle::new(at, 4, dot_colour.filled())))?;
        }
    }

    // The legend, in the first corner of the plot whose box holds no point.
    let pixels: Vec<(i32, i32)> = te
        .iter()
        .map(|&(t, e)| chart.backend_coord(&(t, drawn(e))))
        .collect();
    let legend_font = ("sans-serif", 15).into_font().color(&BLACK);
    let entries: [(&str, RGBColor); 3] = [
        ("a variant, labelled with its name", dot_colour),
        (
            "Pareto front: the fastest setting at each error",
            front_colour,
        ),
        ("0 %: the reference, by definition", zero),
    ];
    let line_h = 22;
    let legend_w = entries
        .iter()
        .map(|(text, _)| {
            root.estimate_text_size(text, &legend_font)
                .map_or(400, |s| s.0 as i32)
        })
        .max()
        .unwrap_or(400)
        + 52;
    let legend_h = line_h * entries.len() as i32 + 12;
    let pad = 10;
    let corners = [
        (area.2 - pad - legend_w, area.1 + pad),
        (area.0 + pad, area.1 + pad),
        (area.2 - pad - legend_w, area.3 - pad - legend_h - 20),
        (area.0 + pad, area.3 - pad - legend_h - 20),
    ];
    let holds_no_point = |&(x, y): &(i32, i32)| {
        let r = (x - 8, y - 8, x + legend_w + 8, y + legend_h + 8);
        !pixels
            .iter()
            .any(|&p| overlaps(r, (p.0, p.1, p.0 + 1, p.1 + 1)))
    };
    let (lx, ly) = corners
        .iter()
        .copied()
        .find(holds_no_point)
        .unwrap_or(corners[0]);
    let legend: Rect = (lx, ly, lx + legend_w, ly + legend_h);
    root.draw(&Rectangle::new(
        [(legend.0, legend.1), (legend.2, legend.3)],
        WHITE.mix(0.9).filled(),
    ))?;
    root.draw(&Rectangle::new(
        [(legend.0, legend.1), (legend.2, legend.3)],
        BLACK.stroke_width(1),
    ))?;
    for (k, (text, colour)) in entries.iter().enumerate() {
        let y = ly + 6 + line_h * k as i32 + line_h / 2;
        let x = lx + 10;
        match k {
            0 => root.draw(&Circle::new((x + 14, y), 4, colour.filled()))?,
            1 => {
                root.draw(&PathElement::new(
                    vec![(x, y), (x + 28, y)],
                    colour.stroke_width(2),
                ))?;
                root.draw(&Rectangle::new(
                    [(x + 9, y - 5), (x + 19, y + 5)],
                    colour.filled(),
                ))?;
            }
            _ => root.draw(&PathElement::new(
                vec![(x, y), (x + 28, y)],
                colour.stroke_width(2),
            ))?,
        }
        root.draw(&Text::new(
            *text,
            (x + 40, y),
            legend_font.pos(text_anchor::Pos::new(
                text_anchor::HPos::Left,
                text_anchor::VPos::Center,
            )),
        ))?;
    }

    // Labels: the front's first (they matter most), then from the top of the plot down.
    let label_font = ("sans-serif", LABEL_PX).into_font().color(&BLACK);
    let mut taken: Vec<Rect> = pixels
        .iter()
        .map(|&(x, y)| (x - 6, y - 6, x + 6, y + 6))
        .collect();
    taken.push(legend);
    // The front's line too, as small boxes every few pixels along it.
    for w in front.windows(2) {
        let (a, b) = (pixels[w[0]], pixels[w[1]]);
        let steps = ((b.0 - a.0).abs().max((b.1 - a.1).abs()) / 4).max(1);
        for s in 0..=steps {
            let x = a.0 + (b.0 - a.0) * s / steps;
            let y = a.1 + (b.1 - a.1) * s / steps;
            taken.push((x - 2, y - 2, x + 2, y + 2));
        }
    }
    let mut order: Vec<usize> = (0..te.len()).collect();
    order.sort_by(|&a, &b| {
        let on = |i: usize| !front.contains(&i);
        on(a).cmp(&on(b)).then(te[b].1.total_cmp(&te[a].1))
    });
    for i in order {
        let (name, _, e) = pts[i];
        let text = if e > y_top {
            format!("{name} ({e:.0} %)")
        } else {
            name.to_string()
        };
        let (w, h) = root.estimate_text_size(&text, &label_font)?;
        let (r, lead) = place_label(pixels[i], (w as i32, h as i32), area, &taken);
        if lead {
            let end_x = if r.0 > pixels[i].0 { r.0 - 2 } else { r.2 + 2 };
            root.draw(&PathElement::new(
                vec![pixels[i], (end_x, (r.1 + r.3) / 2)],
                RGBColor(120, 120, 120).stroke_width(1),
            ))?;
        }
        root.draw(&Text::new(text, (r.0, r.1), label_font.clone()))?;
        taken.push(r);
    }
    root.present()?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_front_keeps_what_nothing_beats() {
        // (4, 28) fastest; (7, 24) beaten by (6, 16); (24, 0) the exact one; (50, 12) beaten.
        let points = [
            (7.0, 24.0),
            (4.0, 28.0),
            (24.0, 0.0),
            (6.0, 16.0),
            (50.0, 12.0),
        ];
        assert_eq!(pareto_front(&points), vec![1, 3, 2]);
    }

    #[test]
    fn one_outlier_is_drawn_on_the_edge() {
        assert!((error_axis_top(&[181.0, 40.0, 28.0, 24.0, 16.0, 0.0]) - 46.0).abs() < 1e-9);
        assert!((error_axis_top(&[40.0, 28.0, 24.0]) - 46.0).abs() < 1e-9);
    }
}
