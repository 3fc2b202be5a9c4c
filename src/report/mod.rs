//! Results as files: CSV tables and PNG line plots.
//!
//! Drivers and examples call these; the library itself never prints. Plots are drawn with
//! `plotters` on its bitmap backend with the DejaVu Sans font embedded (pure Rust: no system
//! font library is needed), so they render the same on any machine.

use std::path::{Path, PathBuf};
use std::sync::Once;

use plotters::prelude::*;
use serde::Serialize;

use crate::error::PowderError;

/// The Heckel and Kawakita fits ([`crate::curve::fits`], re-exported here).
pub use crate::curve::fits;
pub mod vtk;

/// Writes `rows` as a CSV file with a header taken from the row type's field names.
pub fn write_csv<T: Serialize>(path: &Path, rows: &[T]) -> Result<(), PowderError> {
    let fail = |e: csv::Error| PowderError::Output {
        path: path.to_path_buf(),
        message: e.to_string(),
    };
    let mut writer = csv::Writer::from_path(path).map_err(fail)?;
    for row in rows {
        writer.serialize(row).map_err(fail)?;
    }
    writer.flush().map_err(|source| PowderError::Io {
        path: path.to_path_buf(),
        source,
    })
}

/// How a series is drawn.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mark {
    /// A polyline through the points.
    Line,
    /// A dot at each point.
    Dots,
    /// A polyline with a dot at each point (one legend entry for a curve of measured points).
    LineDots,
}

/// One named curve of a plot.
#[derive(Debug, Clone)]
pub struct Series {
    /// The legend label.
    pub label: String,
    /// The points, in drawing order.
    pub points: Vec<(f64, f64)>,
    /// Line or dots.
    pub mark: Mark,
}

/// A line plot of one or more series, written as a PNG.
#[derive(Debug, Clone)]
pub struct LinePlot {
    /// The title above the chart.
    pub title: String,
    /// The x axis label.
    pub x_label: String,
    /// The y axis label.
    pub y_label: String,
    /// The curves.
    pub series: Vec<Series>,
    /// Image size in pixels. Defaults to 900 x 600.
    pub size: (u32, u32),
    /// Both axes reach 0 (a force against displacement starts at the origin). Defaults to
    /// false: the axes cover the points only.
    pub from_origin: bool,
    /// The legend's corner. Defaults to the lower right.
    pub legend: Legend,
}

/// The corner a plot's legend sits in.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Legend {
    /// Lower right (a rising curve leaves it free).
    #[default]
    LowerRight,
    /// Upper left (a curve that rises late leaves it free).
    UpperLeft,
}

impl LinePlot {
    /// An empty plot with these labels, 900 x 600 pixels.
    pub fn new(title: &str, x_label: &str, y_label: &str) -> LinePlot {
        LinePlot {
            title: title.into(),
            x_label: x_label.into(),
            y_label: y_label.into(),
            series: Vec::new(),
            size: (900, 600),
            from_origin: false,
            legend: Legend::LowerRight,
        }
    }

    /// The same plot with its legend in `corner`.
    pub fn legend_at(mut self, corner: Legend) -> LinePlot {
        self.legend = corner;
        self
    }

    /// The same plot with both axes reaching 0.
    pub fn from_origin(mut self) -> LinePlot {
        self.from_origin = true;
        self
    }

    /// Adds a curve.
    pub fn with(mut self, label: &str, points: Vec<(f64, f64)>, mark: Mark) -> LinePlot {
        self.series.push(Series {
            label: label.into(),
            points,
            mark,
        });
        self
    }

    /// Draws the plot into a PNG file at `path`.
    pub fn write_png(&self, path: &Path) -> Result<(), PowderError> {
        LinePlot::write_row_png(std::slice::from_ref(self), path)
    }

    /// Draws `plots` side by side, left to right, into one PNG file at `path`: each panel
    /// takes its plot's size, so the image is their widths summed by the tallest height.
    pub fn write_row_png(plots: &[LinePlot], path: &Path) -> Result<(), PowderError> {
        register_font();
        let fail = |message: String| PowderError::Output {
            path: PathBuf::from(path),
            message,
        };
        let width = plots.iter().map(|p| p.size.0).sum::<u32>().max(1);
        let height = plots.iter().map(|p| p.size.1).max().unwrap_or(1);
        let root = BitMapBackend::new(path, (width, height)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| fail(e.to_string()))?;
        let mut x0 = 0i32;
        for plot in plots {
            let area = root.clone().shrink((x0, 0), plot.size);
            plot.draw(&area).map_err(fail)?;
            x0 += plot.size.0 as i32;
        }
        root.present().map_err(|e| fail(e.to_string()))
    }

    /// Draws the plot onto one drawing area.
    fn draw(
        &self,
        root: &DrawingArea<BitMapBackend<'_>, plotters::coord::Shift>,
    ) -> Result<(), String> {
        let fail = |message: String| message;
        let (x_range, y_range) = self.ranges();
        let mut chart = ChartBuilder::on(root)
            .caption(&self.title, ("sans-serif", 24))
            .margin(16)
            .x_label_area_size(48)
            .y_label_area_size(72)
            .build_cartesian_2d(x_range, y_range)
            .map_err(|e| fail(e.to_string()))?;
        chart
            .configure_mesh()
            .x_desc(&self.x_label)
            .y_desc(&self.y_label)
            .label_style(("sans-serif", 15))
            .axis_desc_style(("sans-serif", 17))
            .draw()
            .map_err(|e| fail(e.to_string()))?;
        for (i, s) in self.series.iter().enumerate() {
            let color = Palette99::pick(i).to_rgba();
            let points = s
                .points
                .iter()
                .copied()
                .filter(|(x, y)| x.is_finite() && y.is_finite());
            let dots = |points: Vec<(f64, f64)>| {
                points
                    .into_iter()
                    .map(move |p| Circle::new(p, 3, color.filled()))
            };
            let points: Vec<(f64, f64)> = points.collect();
            let drawn = match s.mark {
                Mark::Line | Mark::LineDots => {
                    if s.mark == Mark::LineDots {
                        chart
                            .draw_series(dots(points.clone()))
                            .map_err(|e| fail(e.to_string()))?;
                    }
                    chart.draw_series(LineSeries::new(points, color.stroke_width(2)))
                }
                Mark::Dots => chart.draw_series(dots(points)),
            }
            .map_err(|e| fail(e.to_string()))?;
            let mark = s.mark;
            drawn.label(&s.label).legend(move |(x, y)| {
                // A line for a curve, a dot for points, both for a curve of points (an
                // empty path or a zero-radius dot where one is left out).
                let line = if mark == Mark::Dots {
                    vec![]
                } else {
                    vec![(x, y), (x + 20, y)]
                };
                let dot = if mark == Mark::Line { 0 } else { 3 };
                EmptyElement::at((0, 0))
                    + PathElement::new(line, color.stroke_width(3))
                    + Circle::new((x + 10, y), dot, color.filled())
            });
        }
        if self.series.len() > 1 || self.series.iter().any(|s| !s.label.is_empty()) {
            chart
                .configure_series_labels()
                .background_style(WHITE.mix(0.85))
                .border_style(BLACK)
                .label_font(("sans-serif", 15))
                .position(match self.legend {
                    Legend::LowerRight => SeriesLabelPosition::LowerRight,
                    Legend::UpperLeft => SeriesLabelPosition::UpperLeft,
                })
                .draw()
                .map_err(|e| fail(e.to_string()))?;
        }
        Ok(())
    }

    /// Axis ranges covering every finite point, padded by 4%.
    fn ranges(&self) -> (std::ops::Range<f64>, std::ops::Range<f64>) {
        let mut lo = (f64::INFINITY, f64::INFINITY);
        let mut hi = (f64::NEG_INFINITY, f64::NEG_INFINITY);
        if self.from_origin {
            lo = (0.0, 0.0);
            hi = (0.0, 0.0);
        }
        for &(x, y) in self.series.iter().flat_map(|s| s.points.iter()) {
            if x.is_finite() && y.is_finite() {
                lo = (lo.0.min(x), lo.1.min(y));
                hi = (hi.0.max(x), hi.1.max(y));
            }
        }
        let pad = |a: f64, b: f64| {
            if !(a.is_finite() && b.is_finite()) {
                return 0.0..1.0;
            }
            let span = if b > a { b - a } else { a.abs().max(1.0) };
            (a - 0.04 * span)..(b + 0.04 * span)
        };
        (pad(lo.0, hi.0), pad(lo.1, hi.1))
    }
}

/// Makes the embedded DejaVu Sans plotters' `sans-serif` font (once per process), so a plot
/// of one's own draws its text without a system font library; the library's plots call it
/// themselves.
pub fn register_font() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        // The embedded font is a valid TrueType file, so this cannot fail; if it ever did,
        // text would be missing from the plot but the plot would still be written.
        let _ = plotters::style::register_font(
            "sans-serif",
            FontStyle::Normal,
            dejavu::sans::regular(),
        );
    });
}
