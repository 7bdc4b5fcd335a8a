//! PNG plots with plotters: line and scatter panels, heatmaps and label rasters.
//!
//! Text uses the DejaVu Sans font bundled in `assets/`, so plots render the same on a
//! machine without any system fonts. Images are drawn into memory, encoded as PNG and
//! written atomically (temporary file, then rename). Log axes are drawn as linear axes
//! in log10 of the value, labelled with the values.

use std::path::Path;
use std::sync::Once;

use plotters::coord::Shift;
use plotters::prelude::*;

use crate::error::{QcarError, Result};

static FONT: &[u8] = include_bytes!("../../assets/DejaVuSans.ttf");
static REGISTER: Once = Once::new();

fn ensure_font() {
    REGISTER.call_once(|| {
        // The bundled font is known to parse; a failure would only lose the text.
        let _ = plotters::style::register_font("sans-serif", FontStyle::Normal, FONT);
    });
}

/// Distinct colours for series and labels.
pub const PALETTE: [RGBColor; 10] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(255, 127, 14),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
    RGBColor(188, 189, 34),
    RGBColor(23, 190, 207),
];

/// A plot axis.
#[derive(Debug, Clone, PartialEq)]
pub struct Axis {
    /// Label with unit.
    pub label: String,
    /// Logarithmic.
    pub log: bool,
}

impl Axis {
    /// A linear axis.
    pub fn linear(label: impl Into<String>) -> Self {
        Axis {
            label: label.into(),
            log: false,
        }
    }

    /// A logarithmic axis.
    pub fn log(label: impl Into<String>) -> Self {
        Axis {
            label: label.into(),
            log: true,
        }
    }

    fn map(&self, v: f64) -> Option<f64> {
        if self.log {
            (v > 0.0 && v.is_finite()).then(|| v.log10())
        } else {
            v.is_finite().then_some(v)
        }
    }
}

/// Tick text for `v` on an axis whose ticks are about `step` apart: enough decimals to
/// tell neighbouring ticks apart, scientific notation for very large or small values.
fn tick_label(v: f64, step: f64) -> String {
    let a = v.abs();
    if a < 1e-12 * step.abs().max(1e-300) || a == 0.0 {
        return "0".into();
    }
    if !(1e-3..1e5).contains(&a) {
        let digits = ((a / step.abs().max(1e-300)).log10().ceil().max(1.0) as usize).min(8);
        return format!("{v:.digits$e}", digits = digits.saturating_sub(1).max(1));
    }
    let decimals = (-(step.abs().max(1e-300)).log10()).ceil().clamp(0.0, 10.0) as usize;
    format!("{v:.decimals$}")
}

/// Tick text of a value on `axis` with linear-space tick spacing `step` (for a log axis,
/// the spacing is in log10 and the labels show about three significant digits).
fn axis_tick(axis: &Axis, v: f64, step: f64) -> String {
    if axis.log {
        let x = 10f64.powf(v);
        tick_label(x, x * 0.01)
    } else {
        tick_label(v, step)
    }
}

/// How a series is drawn.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Style {
    /// A solid line.
    Line,
    /// A dashed line.
    Dashed,
    /// Dots.
    Points,
    /// Small dots (for thousands of points).
    Dots,
}

/// One data series.
#[derive(Debug, Clone, PartialEq)]
pub struct Series {
    /// Legend entry.
    pub name: String,
    /// Points `(x, y)`.
    pub points: Vec<(f64, f64)>,
    /// Colour.
    pub color: RGBColor,
    /// Drawing style.
    pub style: Style,
}

/// One panel of x-y data.
#[derive(Debug, Clone, PartialEq)]
pub struct Panel {
    /// Caption.
    pub title: String,
    /// Horizontal axis.
    pub x: Axis,
    /// Vertical axis.
    pub y: Axis,
    /// Data.
    pub series: Vec<Series>,
    /// Vertical marker lines at these x values (e.g. jumps), with a legend name.
    pub markers: Vec<(f64, String)>,
}

fn draw_err(e: impl std::fmt::Display) -> QcarError {
    QcarError::Plot(e.to_string())
}

/// Renders into memory and writes a PNG atomically.
fn render(
    path: &Path,
    (w, h): (u32, u32),
    draw: impl FnOnce(&DrawingArea<BitMapBackend<'_>, Shift>) -> Result<()>,
) -> Result<()> {
    ensure_font();
    let mut buf = vec![255u8; (w * h * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
        root.fill(&WHITE).map_err(draw_err)?;
        draw(&root)?;
        root.present().map_err(draw_err)?;
    }
    let img = image::RgbImage::from_raw(w, h, buf)
        .ok_or_else(|| QcarError::Plot("image buffer has the wrong size".into()))?;
    let mut png = std::io::Cursor::new(Vec::new());
    img.write_to(&mut png, image::ImageFormat::Png)
        .map_err(|e| QcarError::Plot(format!("{}: {e}", path.display())))?;
    super::write_atomic(path, png.get_ref())
}

fn bounds(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) = values.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
        (a.min(v), b.max(v))
    });
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    let pad = if hi > lo { 0.04 * (hi - lo) } else { 0.5 };
    (lo - pad, hi + pad)
}

fn draw_panel(area: &DrawingArea<BitMapBackend<'_>, Shift>, panel: &Panel) -> Result<()> {
    let mapped: Vec<Vec<(f64, f64)>> = panel
        .series
        .iter()
        .map(|s| {
            s.points
                .iter()
                .filter_map(|&(x, y)| Some((panel.x.map(x)?, panel.y.map(y)?)))
                .collect()
        })
        .collect();
    let (x0, x1) = bounds(mapped.iter().flatten().map(|p| p.0));
    let (y0, y1) = bounds(mapped.iter().flatten().map(|p| p.1));
    let mut chart = ChartBuilder::on(area)
        .caption(&panel.title, ("sans-serif", 20))
        .margin(12)
        .x_label_area_size(44)
        .y_label_area_size(70)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(draw_err)?;
    let (xa, ya) = (panel.x.clone(), panel.y.clone());
    let (xs, ys) = ((x1 - x0) / 10.0, (y1 - y0) / 10.0);
    chart
        .configure_mesh()
        .x_desc(&panel.x.label)
        .y_desc(&panel.y.label)
        .x_label_formatter(&|v| axis_tick(&xa, *v, xs))
        .y_label_formatter(&|v| axis_tick(&ya, *v, ys))
        .label_style(("sans-serif", 14))
        .axis_desc_style(("sans-serif", 16))
        .light_line_style(RGBColor(235, 235, 235))
        .draw()
        .map_err(draw_err)?;
    for (s, pts) in panel.series.iter().zip(&mapped) {
        let color = s.color;
        let anno = match s.style {
            Style::Line => chart
                .draw_series(LineSeries::new(pts.iter().copied(), color.stroke_width(2)))
                .map_err(draw_err)?,
            Style::Dashed => chart
                .draw_series(DashedLineSeries::new(
                    pts.iter().copied(),
                    8,
                    6,
                    color.stroke_width(2),
                ))
                .map_err(draw_err)?,
            Style::Points => chart
                .draw_series(pts.iter().map(|&p| Circle::new(p, 3, color.filled())))
                .map_err(draw_err)?,
            Style::Dots => chart
                .draw_series(pts.iter().map(|&p| Pixel::new(p, color)))
                .map_err(draw_err)?,
        };
        if !s.name.is_empty() {
            anno.label(s.name.clone()).legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 18, y)], color.stroke_width(3))
            });
        }
    }
    for (k, (x, name)) in panel.markers.iter().enumerate() {
        if let Some(xm) = panel.x.map(*x) {
            let color = RGBColor(0, 0, 0);
            let anno = chart
                .draw_series(DashedLineSeries::new(
                    [(xm, y0), (xm, y1)],
                    3,
                    4,
                    color.stroke_width(1),
                ))
                .map_err(draw_err)?;
            if k == 0 && !name.is_empty() {
                anno.label(name.clone()).legend(move |(x, y)| {
                    PathElement::new(vec![(x + 9, y - 6), (x + 9, y + 6)], color)
                });
            }
        }
    }
    if panel.series.iter().any(|s| !s.name.is_empty()) {
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font(("sans-serif", 14))
            .position(SeriesLabelPosition::UpperRight)
            .draw()
            .map_err(draw_err)?;
    }
    Ok(())
}

/// Writes `panels` stacked vertically into one PNG of `size` pixels.
pub fn line_plots(path: &Path, size: (u32, u32), panels: &[Panel]) -> Result<()> {
    render(path, size, |root| {
        let areas = root.split_evenly((panels.len().max(1), 1));
        for (area, panel) in areas.iter().zip(panels) {
            draw_panel(area, panel)?;
        }
        Ok(())
    })
}

/// Cell edges around centres `c` (geometric midpoints on a log axis).
fn edges(axis: &Axis, c: &[f64]) -> Vec<f64> {
    let m: Vec<f64> = c.iter().map(|&v| axis.map(v).unwrap_or(0.0)).collect();
    let n = m.len();
    if n == 1 {
        return vec![m[0] - 0.5, m[0] + 0.5];
    }
    let mut e = Vec::with_capacity(n + 1);
    e.push(m[0] - 0.5 * (m[1] - m[0]));
    for w in m.windows(2) {
        e.push(0.5 * (w[0] + w[1]));
    }
    e.push(m[n - 1] + 0.5 * (m[n - 1] - m[n - 2]));
    e
}

/// Viridis-like colour ramp for `t` in [0, 1].
fn ramp(t: f64) -> RGBColor {
    const STOPS: [(f64, [f64; 3]); 5] = [
        (0.0, [68.0, 1.0, 84.0]),
        (0.25, [59.0, 82.0, 139.0]),
        (0.5, [33.0, 145.0, 140.0]),
        (0.75, [94.0, 201.0, 98.0]),
        (1.0, [253.0, 231.0, 37.0]),
    ];
    let t = t.clamp(0.0, 1.0);
    let k = STOPS.iter().rposition(|s| s.0 <= t).unwrap_or(0).min(3);
    let (a, b) = (STOPS[k], STOPS[k + 1]);
    let s = (t - a.0) / (b.0 - a.0);
    let c: [u8; 3] = std::array::from_fn(|i| (a.1[i] + s * (b.1[i] - a.1[i])).round() as u8);
    RGBColor(c[0], c[1], c[2])
}

/// A heatmap of `values[iy * xs.len() + ix]` over cell centres `xs`, `ys`, with a colour
/// bar labelled `value_label`. NaN cells stay white. With `log_values`, colours follow
/// log10 of the values.
#[allow(clippy::too_many_arguments)]
pub fn heatmap(
    path: &Path,
    size: (u32, u32),
    title: &str,
    x: &Axis,
    y: &Axis,
    xs: &[f64],
    ys: &[f64],
    values: &[f64],
    value_label: &str,
    log_values: bool,
) -> Result<()> {
    let tv = |v: f64| {
        if log_values {
            (v > 0.0).then(|| v.log10())
        } else {
            v.is_finite().then_some(v)
        }
    };
    let (lo, hi) = values
        .iter()
        .filter_map(|&v| tv(v))
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
            (a.min(v), b.max(v))
        });
    let (lo, hi) = if lo.is_finite() {
        if hi > lo {
            (lo, hi)
        } else {
            (lo - 0.5, hi + 0.5)
        }
    } else {
        (0.0, 1.0)
    };
    let ex = edges(x, xs);
    let ey = edges(y, ys);
    render(path, size, |root| {
        let (main, bar) = root.split_horizontally(size.0 - 120);
        let mut chart = ChartBuilder::on(&main)
            .caption(title, ("sans-serif", 20))
            .margin(12)
            .x_label_area_size(44)
            .y_label_area_size(70)
            .build_cartesian_2d(ex[0]..ex[ex.len() - 1], ey[0]..ey[ey.len() - 1])
            .map_err(draw_err)?;
        let (xa, ya) = (x.clone(), y.clone());
        let x_step = (ex[ex.len() - 1] - ex[0]) / 10.0;
        let y_step = (ey[ey.len() - 1] - ey[0]) / 10.0;
        chart
            .configure_mesh()
            .disable_mesh()
            .x_desc(&x.label)
            .y_desc(&y.label)
            .x_label_formatter(&|v| axis_tick(&xa, *v, x_step))
            .y_label_formatter(&|v| axis_tick(&ya, *v, y_step))
            .label_style(("sans-serif", 14))
            .axis_desc_style(("sans-serif", 16))
            .draw()
            .map_err(draw_err)?;
        let nx = xs.len();
        chart
            .draw_series(values.iter().enumerate().filter_map(|(k, &v)| {
                let t = (tv(v)? - lo) / (hi - lo);
                let (ix, iy) = (k % nx, k / nx);
                Some(Rectangle::new(
                    [(ex[ix], ey[iy]), (ex[ix + 1], ey[iy + 1])],
                    ramp(t).filled(),
                ))
            }))
            .map_err(draw_err)?;
        // Colour bar.
        let mut cb = ChartBuilder::on(&bar)
            .margin_top(40)
            .margin_bottom(56)
            .margin_right(8)
            .y_label_area_size(60)
            .build_cartesian_2d(0.0..1.0, lo..hi)
            .map_err(draw_err)?;
        cb.configure_mesh()
            .disable_mesh()
            .disable_x_axis()
            .y_desc(value_label)
            .y_label_formatter(&|v| {
                if log_values {
                    let x = 10f64.powf(*v);
                    tick_label(x, x * 0.01)
                } else {
                    tick_label(*v, (hi - lo) / 10.0)
                }
            })
            .label_style(("sans-serif", 12))
            .axis_desc_style(("sans-serif", 14))
            .draw()
            .map_err(draw_err)?;
        let steps = 100;
        cb.draw_series((0..steps).map(|i| {
            let a = lo + (hi - lo) * i as f64 / steps as f64;
            let b = lo + (hi - lo) * (i + 1) as f64 / steps as f64;
            Rectangle::new(
                [(0.0, a), (1.0, b)],
                ramp(i as f64 / (steps - 1) as f64).filled(),
            )
        }))
        .map_err(draw_err)?;
        Ok(())
    })
}

/// A raster of categorical labels `labels[j * width + i]` (row `j = 0` at the bottom)
/// over the rectangle `x_range` x `y_range`, coloured from [`PALETTE`], with a legend of
/// `names` (label `k` is `names[k]`).
#[allow(clippy::too_many_arguments)]
pub fn label_raster(
    path: &Path,
    size: (u32, u32),
    title: &str,
    x: &Axis,
    y: &Axis,
    x_range: (f64, f64),
    y_range: (f64, f64),
    width: usize,
    labels: &[usize],
    names: &[String],
) -> Result<()> {
    let height = labels.len() / width.max(1);
    render(path, size, |root| {
        let mut chart = ChartBuilder::on(root)
            .caption(title, ("sans-serif", 20))
            .margin(12)
            .x_label_area_size(44)
            .y_label_area_size(80)
            .build_cartesian_2d(x_range.0..x_range.1, y_range.0..y_range.1)
            .map_err(draw_err)?;
        chart
            .configure_mesh()
            .disable_mesh()
            .x_desc(&x.label)
            .y_desc(&y.label)
            .x_label_formatter(&|v| tick_label(*v, (x_range.1 - x_range.0) / 10.0))
            .y_label_formatter(&|v| tick_label(*v, (y_range.1 - y_range.0) / 10.0))
            .label_style(("sans-serif", 14))
            .axis_desc_style(("sans-serif", 16))
            .draw()
            .map_err(draw_err)?;
        let dx = (x_range.1 - x_range.0) / width.max(1) as f64;
        let dy = (y_range.1 - y_range.0) / height.max(1) as f64;
        chart
            .draw_series(labels.iter().enumerate().map(|(k, &l)| {
                let (i, j) = ((k % width) as f64, (k / width) as f64);
                let x0 = x_range.0 + i * dx;
                let y0 = y_range.0 + j * dy;
                Rectangle::new(
                    [(x0, y0), (x0 + dx, y0 + dy)],
                    PALETTE[l % PALETTE.len()].filled(),
                )
            }))
            .map_err(draw_err)?;
        for (k, name) in names.iter().enumerate() {
            let color = PALETTE[k % PALETTE.len()];
            chart
                .draw_series(std::iter::empty::<Circle<(f64, f64), i32>>())
                .map_err(draw_err)?
                .label(name.clone())
                .legend(move |(x, y)| {
                    Rectangle::new([(x, y - 6), (x + 12, y + 6)], color.filled())
                });
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.9))
            .border_style(BLACK)
            .label_font(("sans-serif", 14))
            .position(SeriesLabelPosition::UpperRight)
            .draw()
            .map_err(draw_err)?;
        Ok(())
    })
}
