//! What every figure shares: the bundled font, rendering to PNG or SVG in memory and
//! writing atomically, the coordinate whose ticks are exactly the axis's, minor ticks, and
//! legends.

use std::path::Path;
use std::sync::Once;

use plotters::coord::Shift;
use plotters::coord::ranged1d::{DefaultFormatting, KeyPointHint};
use plotters::prelude::*;

use super::*;
use crate::error::{QcarError, Result};

pub(super) static FONT: &[u8] = include_bytes!("../../../assets/DejaVuSans.ttf");
pub(super) static REGISTER: Once = Once::new();

pub(super) fn ensure_font() {
    REGISTER.call_once(|| {
        // The bundled font is known to parse; a failure would only lose the text.
        let _ = plotters::style::register_font("sans-serif", FontStyle::Normal, FONT);
    });
}

/// Draws the minor ticks of log axes as short inward marks on the bottom and left
/// edges of `chart` (plotters draws only its key points' ticks).
pub(super) fn draw_minor_ticks<DB: DrawingBackend>(
    chart: &mut ChartContext<'_, DB, Cartesian2d<Ticked, Ticked>>,
    (x, y): (&Axis, &Axis),
) -> Result<()> {
    let (xr, yr) = (chart.x_range(), chart.y_range());
    let (xt, yt) = (ticks(x, xr.start, xr.end), ticks(y, yr.start, yr.end));
    let (dx, dy) = (0.012 * (xr.end - xr.start), 0.015 * (yr.end - yr.start));
    let mark = BLACK.stroke_width(1);
    let mut lines: Vec<PathElement<(f64, f64)>> = Vec::new();
    for c in minor_ticks(x, xr.start, xr.end, &xt) {
        lines.push(PathElement::new(
            vec![(c, yr.start), (c, yr.start + dy)],
            mark,
        ));
    }
    for c in minor_ticks(y, yr.start, yr.end, &yt) {
        lines.push(PathElement::new(
            vec![(xr.start, c), (xr.start + dx, c)],
            mark,
        ));
    }
    chart.draw_series(lines).map_err(draw_err)?;
    Ok(())
}

/// A linear coordinate over `lo..hi` whose ticks are exactly `ticks` (plotters'
/// own f64 coordinate picks its ticks itself).
#[derive(Debug, Clone, PartialEq)]
pub(super) struct Ticked {
    lo: f64,
    hi: f64,
    ticks: Vec<f64>,
}

impl Ticked {
    pub(super) fn new(lo: f64, hi: f64, ticks: Vec<f64>) -> Self {
        Ticked { lo, hi, ticks }
    }
}

impl Ranged for Ticked {
    type FormatOption = DefaultFormatting;
    type ValueType = f64;

    fn map(&self, value: &f64, limit: (i32, i32)) -> i32 {
        let t = (value - self.lo) / (self.hi - self.lo);
        let length = (limit.1 - limit.0) as f64;
        if !t.is_finite() || length == 0.0 {
            return limit.1;
        }
        limit.0 + (length * t + 1e-3).floor() as i32
    }

    fn key_points<Hint: KeyPointHint>(&self, hint: Hint) -> Vec<f64> {
        if hint.weight().allow_light_points() {
            Vec::new()
        } else {
            self.ticks.clone()
        }
    }

    fn range(&self) -> std::ops::Range<f64> {
        self.lo..self.hi
    }
}

/// `c` mixed with white: `share` of `c` (a light tint of it).
pub(super) fn tint(c: RGBColor, share: f64) -> RGBColor {
    let mix = |v: u8| (255.0 - share * (255.0 - v as f64)).round() as u8;
    RGBColor(mix(c.0), mix(c.1), mix(c.2))
}

pub(super) fn draw_err(e: impl std::fmt::Display) -> QcarError {
    QcarError::Plot(e.to_string())
}

/// Something that draws itself on any plotters backend.
pub(super) trait Figure {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<()>;
}

/// Draws `figure` into memory and writes it to `path` atomically, as PNG or SVG by the
/// extension.
pub(super) fn render(path: &Path, (w, h): (u32, u32), figure: &impl Figure) -> Result<()> {
    ensure_font();
    let format = Format::of(path)
        .ok_or_else(|| QcarError::Plot(format!("{}: not a .png or .svg file", path.display())))?;
    let bytes = match format {
        Format::Png => {
            let mut buf = vec![255u8; (w * h * 3) as usize];
            {
                let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
                root.fill(&WHITE).map_err(draw_err)?;
                figure.draw(&root)?;
                root.present().map_err(draw_err)?;
            }
            let img = image::RgbImage::from_raw(w, h, buf)
                .ok_or_else(|| QcarError::Plot("image buffer has the wrong size".into()))?;
            let mut png = std::io::Cursor::new(Vec::new());
            img.write_to(&mut png, image::ImageFormat::Png)
                .map_err(|e| QcarError::Plot(format!("{}: {e}", path.display())))?;
            png.into_inner()
        }
        Format::Svg => {
            let mut svg = String::new();
            {
                let root = SVGBackend::with_string(&mut svg, (w, h)).into_drawing_area();
                root.fill(&WHITE).map_err(draw_err)?;
                figure.draw(&root)?;
                root.present().map_err(draw_err)?;
            }
            svg.into_bytes()
        }
    };
    crate::output::write_atomic(path, &bytes)
}

/// How a legend entry is drawn.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) enum Swatch {
    /// A line in a style.
    Line(RGBColor, Style),
    /// A filled square (a colour of a map or raster).
    Fill(RGBColor),
    /// An empty square (cells without a value).
    Empty,
    /// A marker: a filled circle with a black ring.
    Marker(RGBColor),
    /// No swatch: a line of explanation.
    Text,
}

/// Width of a legend column for these entries, pixels.
pub(super) fn legend_width(entries: &[(String, Swatch)]) -> u32 {
    let longest = entries
        .iter()
        .map(|(n, _)| typeset(n).chars().count())
        .max()
        .unwrap_or(0);
    (40 + 7 * longest as u32).clamp(120, 340)
}

/// The legend entries of a panel, in drawing order, each name once.
pub(super) fn panel_entries(panel: &Panel) -> Vec<(String, Swatch)> {
    let mut entries: Vec<(String, Swatch)> = Vec::new();
    let mut add = |name: &str, swatch: Swatch| {
        if !name.is_empty() && !entries.iter().any(|(n, _)| n == name) {
            entries.push((name.to_string(), swatch));
        }
    };
    for b in &panel.bands {
        add(&b.name, Swatch::Fill(tint(b.color, 0.3)));
    }
    for a in &panel.areas {
        add(&a.name, Swatch::Fill(tint(a.color, 0.25)));
    }
    for s in &panel.series {
        add(&s.name, Swatch::Line(s.color, s.style));
    }
    for m in &panel.markers {
        add(&m.name, Swatch::Line(m.color, Style::Dotted));
    }
    for k in &panel.key {
        add(k, Swatch::Text);
    }
    entries
}

/// Draws `entries` top-down in `area` (beside the data, never on it).
pub(super) fn draw_legend<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    entries: &[(String, Swatch)],
    top: i32,
) -> Result<()> {
    let style = ("sans-serif", 13).into_font().color(&BLACK);
    for (k, (name, swatch)) in entries.iter().enumerate() {
        let y = top + 20 * k as i32;
        let (x0, x1) = (6, 28);
        match *swatch {
            Swatch::Line(color, Style::Points | Style::Dots) => {
                area.draw(&Circle::new((17, y), 4, color.filled()))
                    .map_err(draw_err)?;
            }
            Swatch::Line(color, Style::Rings) => {
                area.draw(&Circle::new((17, y), 5, color.stroke_width(2)))
                    .map_err(draw_err)?;
            }
            Swatch::Line(color, Style::Line) => {
                area.draw(&PathElement::new(
                    vec![(x0, y), (x1, y)],
                    color.stroke_width(2),
                ))
                .map_err(draw_err)?;
            }
            Swatch::Line(color, style) => {
                let (dash, gap) = if style == Style::Dashed {
                    (6, 4)
                } else {
                    (2, 3)
                };
                let mut x = x0;
                while x < x1 {
                    let e = (x + dash).min(x1);
                    area.draw(&PathElement::new(
                        vec![(x, y), (e, y)],
                        color.stroke_width(2),
                    ))
                    .map_err(draw_err)?;
                    x = e + gap;
                }
            }
            Swatch::Fill(color) => {
                area.draw(&Rectangle::new(
                    [(x0 + 4, y - 6), (x1 - 4, y + 6)],
                    color.filled(),
                ))
                .map_err(draw_err)?;
            }
            Swatch::Empty => {
                area.draw(&Rectangle::new([(x0 + 4, y - 6), (x1 - 4, y + 6)], BLACK))
                    .map_err(draw_err)?;
            }
            Swatch::Marker(color) => {
                area.draw(&Circle::new((17, y), 7, color.filled()))
                    .map_err(draw_err)?;
                area.draw(&Circle::new((17, y), 7, BLACK.stroke_width(2)))
                    .map_err(draw_err)?;
            }
            Swatch::Text => {}
        }
        let x = if *swatch == Swatch::Text { 6 } else { 34 };
        area.draw(&Text::new(typeset(name), (x, y - 7), style.clone()))
            .map_err(draw_err)?;
    }
    Ok(())
}
