//! Plots with plotters, as PNG or SVG (the file's extension decides): line and scatter
//! panels, continuous heatmaps, maps of integer quantities and label rasters.
//!
//! What makes them publishable: log axes tick at 1, 2 and 5 of every decade; every axis
//! writes all its ticks in one number format; integer quantities get discrete colours
//! with one legend entry per value; legends stand beside the data, never on it; cells
//! without a value are white and the legend says why. Text uses the DejaVu Sans font
//! bundled in `assets/`, so plots render the same on a machine without system fonts.
//! Images are drawn in memory and written atomically (temporary file, then rename). Log
//! axes are drawn as linear axes in log10 of the value, labelled with the values.

use std::path::{Path, PathBuf};
use std::sync::Once;

use plotters::coord::Shift;
use plotters::coord::ranged1d::{DefaultFormatting, KeyPointHint};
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

/// Distinct colours for series and labels (Tableau 10).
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

/// Grey of cells without a value on a signed scale (where white is zero).
const NO_VALUE_GREY: RGBColor = RGBColor(200, 200, 200);

/// Grey of reference curves and transient points.
pub const GREY: RGBColor = RGBColor(150, 150, 150);

/// An image format.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    /// PNG raster.
    Png,
    /// SVG vector graphics.
    Svg,
}

impl Format {
    /// The format a path's extension names (`.png`, `.svg`, any case); `None` otherwise.
    pub fn of(path: &Path) -> Option<Format> {
        let ext = path.extension()?.to_string_lossy().to_lowercase();
        match ext.as_str() {
            "png" => Some(Format::Png),
            "svg" => Some(Format::Svg),
            _ => None,
        }
    }

    /// `png` or `svg`.
    pub fn extension(&self) -> &'static str {
        match self {
            Format::Png => "png",
            Format::Svg => "svg",
        }
    }
}

/// Where the figures of a study go: a stem and a format, from one path (`map.svg`). A
/// study with one figure writes it at the path itself; one with several writes
/// `<stem><suffix>.<ext>` for each (`map_attractors.svg`, ...).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Figures {
    stem: PathBuf,
    format: Format,
}

impl Figures {
    /// Figures named after `path`, in the format of its extension (the error names the
    /// field `plot`).
    pub fn new(path: &Path) -> Result<Self> {
        let format = Format::of(path).ok_or_else(|| {
            QcarError::invalid("plot", path.display(), "a file name ending in .png or .svg")
        })?;
        Ok(Figures {
            stem: path.with_extension(""),
            format,
        })
    }

    /// Figures named after `prefix`, the default of a study written under a prefix; a
    /// prefix without a file name (`.`, `out/`) names them `fallback` in that folder, as
    /// the study's other outputs.
    pub fn beside(prefix: &Path, fallback: &str, format: Format) -> Self {
        let named =
            prefix.file_name().is_some() && !prefix.as_os_str().to_string_lossy().ends_with('/');
        Figures {
            stem: if named {
                prefix.to_path_buf()
            } else {
                prefix.join(fallback)
            },
            format,
        }
    }

    /// The format.
    pub fn format(&self) -> Format {
        self.format
    }

    /// The file of the figure with `suffix` (`""`: the study's only figure).
    pub fn path(&self, suffix: &str) -> PathBuf {
        let name = self
            .stem
            .file_name()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default();
        self.stem
            .with_file_name(format!("{name}{suffix}.{}", self.format.extension()))
    }
}

/// Figure text as a journal sets it: the code's ASCII names become their symbols
/// (`phi0` φ₀, `mu` μ, `lambda` λ, `x1` x₁, `v2` v₂, `F_t` Fₜ, `m/s^2` m/s², `>=` ≥),
/// whole words only, so `multipliers` keeps its `mu`. Applied to every
/// caption, axis label and legend entry as it is drawn, so the CSVs keep their ASCII
/// names and the figures their symbols.
pub fn typeset(text: &str) -> String {
    const WORDS: [(&str, &str); 9] = [
        ("phi0", "φ₀"),
        ("mu", "μ"),
        ("lambda", "λ"),
        ("x1", "x₁"),
        ("x2", "x₂"),
        ("v1", "v₁"),
        ("v2", "v₂"),
        ("F_t", "Fₜ"),
        ("omega", "ω"),
    ];
    let text = text
        .replace("^2", "²")
        .replace("^-1", "⁻¹")
        .replace(">=", "≥")
        .replace("<=", "≤");
    let mut out = String::with_capacity(text.len());
    let mut rest = text.as_str();
    let word_char = |c: char| c.is_alphanumeric() || c == '_';
    while let Some(c) = rest.chars().next() {
        if word_char(c) {
            let end = rest.find(|c: char| !word_char(c)).unwrap_or(rest.len());
            let word = &rest[..end];
            out.push_str(
                WORDS
                    .iter()
                    .find(|(from, _)| *from == word)
                    .map_or(word, |(_, to)| to),
            );
            rest = &rest[end..];
        } else {
            out.push(c);
            rest = &rest[c.len_utf8()..];
        }
    }
    out
}

/// `n` in Unicode superscript digits (`-12` ⁻¹²).
fn superscript(n: i32) -> String {
    const DIGITS: [char; 10] = ['⁰', '¹', '²', '³', '⁴', '⁵', '⁶', '⁷', '⁸', '⁹'];
    let mut s = String::new();
    if n < 0 {
        s.push('⁻');
    }
    for d in n.unsigned_abs().to_string().bytes() {
        s.push(DIGITS[(d - b'0') as usize]);
    }
    s
}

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

    /// The plot coordinate of a value (log10 on a log axis); `None` where it has none.
    fn map(&self, v: f64) -> Option<f64> {
        if self.log {
            (v > 0.0 && v.is_finite()).then(|| v.log10())
        } else {
            v.is_finite().then_some(v)
        }
    }

    /// The value at a plot coordinate.
    fn value(&self, c: f64) -> f64 {
        if self.log { 10f64.powf(c) } else { c }
    }
}

/// "Nice" ticks `k * step` within `lo..=hi`, with `step` 1, 2 or 5 times a power of ten
/// and about `target` ticks.
fn nice_ticks(lo: f64, hi: f64, target: usize) -> Vec<f64> {
    if !(lo.is_finite() && hi.is_finite()) || hi <= lo {
        return vec![lo];
    }
    let raw = (hi - lo) / target.max(1) as f64;
    let magnitude = 10f64.powf(raw.log10().floor());
    let step = [1.0, 2.0, 5.0, 10.0]
        .iter()
        .map(|m| m * magnitude)
        .find(|s| *s >= raw)
        .unwrap_or(10.0 * magnitude);
    let first = (lo / step).ceil() as i64;
    let last = (hi / step).floor() as i64;
    (first..=last)
        .map(|k| {
            let v = k as f64 * step;
            // Round off the representation error of k * step.
            if v.abs() < 1e-12 * step { 0.0 } else { v }
        })
        .collect()
}

/// Tick positions (plot coordinates) of `axis` over `lo..hi` (plot coordinates): on a
/// log axis 1, 2 and 5 of each decade (only the powers of ten over many decades, nice
/// linear ticks within less than one), on a linear axis nice ticks.
fn ticks(axis: &Axis, lo: f64, hi: f64) -> Vec<f64> {
    if !axis.log {
        return nice_ticks(lo, hi, 6);
    }
    let decade = |mantissas: &[f64]| -> Vec<f64> {
        let mut v = Vec::new();
        for d in (lo.floor() as i32 - 1)..=(hi.ceil() as i32) {
            for m in mantissas {
                let c = (m * 10f64.powi(d)).log10();
                if c >= lo - 1e-9 && c <= hi + 1e-9 {
                    v.push(c);
                }
            }
        }
        v
    };
    let mut t = decade(&[1.0, 2.0, 5.0]);
    let powers = decade(&[1.0]);
    // Three decades or more: the powers of ten alone, labelled 10ⁿ, the rest minor.
    if t.len() > 10 || powers.len() >= 4 {
        t = powers;
    }
    if t.len() > 10 {
        let step = t.len().div_ceil(8);
        t = t.into_iter().step_by(step).collect();
    }
    if t.len() < 4 {
        // Less than about a decade: nice ticks of the values themselves, at least four
        // where a finer step gives them.
        for target in [5, 8, 12] {
            let finer: Vec<f64> = nice_ticks(10f64.powf(lo), 10f64.powf(hi), target)
                .into_iter()
                .filter(|v| *v > 0.0)
                .map(f64::log10)
                .collect();
            if finer.len() > t.len() {
                t = finer;
            }
            if t.len() >= 4 {
                break;
            }
        }
    }
    t
}

/// Minor tick positions (plot coordinates) of a log axis over `lo..hi`: 2 to 9 times
/// each power of ten that is not a major tick; none on a linear axis.
fn minor_ticks(axis: &Axis, lo: f64, hi: f64, major: &[f64]) -> Vec<f64> {
    if !(axis.log && lo.is_finite() && hi.is_finite()) || hi - lo > 12.0 {
        return Vec::new();
    }
    let mut v = Vec::new();
    for d in (lo.floor() as i32 - 1)..=(hi.ceil() as i32) {
        for m in 1..=9 {
            let c = (m as f64 * 10f64.powi(d)).log10();
            if c >= lo && c <= hi && major.iter().all(|t| (t - c).abs() > 1e-9) {
                v.push(c);
            }
        }
    }
    v
}

/// Decimals that write `v` to within 1e-9 of its size (at most 8).
fn decimals_needed(v: f64) -> usize {
    (0..=8)
        .find(|&d| {
            let p = 10f64.powi(d as i32);
            ((v * p).round() / p - v).abs() <= 1e-9 * v.abs().max(1e-300)
        })
        .unwrap_or(8)
}

/// One number format for every tick of an axis.
#[derive(Debug, Clone, Copy, PartialEq)]
enum TickFormat {
    /// Fixed point with this many decimals.
    Fixed(usize),
    /// Fixed point, each tick with the decimals it needs (a log axis: 0.1, 1, 10).
    Shortest,
    /// Scientific with this many mantissa decimals, written `2.5×10⁻³` (`10⁻³` for a
    /// power of ten).
    Scientific(usize),
}

impl TickFormat {
    /// The format that writes every one of `values` exactly enough, all alike.
    fn for_values(values: &[f64]) -> Self {
        let nonzero: Vec<f64> = values.iter().copied().filter(|v| *v != 0.0).collect();
        let (small, large) = nonzero.iter().fold((f64::INFINITY, 0.0f64), |(a, b), v| {
            (a.min(v.abs()), b.max(v.abs()))
        });
        // Fixed point unless the ticks span three decades or more (0.001 .. 10 would
        // need three decimals on every tick) or leave its comfortable range.
        let fixed = nonzero.iter().all(|v| (1e-3..1e5).contains(&v.abs()))
            && (nonzero.is_empty() || large / small < 1e3);
        if fixed {
            TickFormat::Fixed(
                nonzero
                    .iter()
                    .map(|&v| decimals_needed(v))
                    .max()
                    .unwrap_or(0),
            )
        } else {
            let mantissa = |v: f64| v / 10f64.powf(v.abs().log10().floor());
            TickFormat::Scientific(
                nonzero
                    .iter()
                    .map(|&v| decimals_needed(mantissa(v)).min(3))
                    .max()
                    .unwrap_or(0),
            )
        }
    }

    fn write(&self, v: f64) -> String {
        match *self {
            TickFormat::Fixed(d) => format!("{:.d$}", if v == 0.0 { 0.0 } else { v }),
            TickFormat::Shortest => {
                let d = decimals_needed(v);
                format!("{v:.d$}")
            }
            TickFormat::Scientific(_) if v == 0.0 => "0".into(),
            TickFormat::Scientific(d) => {
                let exponent = v.abs().log10().floor() as i32;
                let mantissa = v / 10f64.powi(exponent);
                // Rounding the mantissa can carry it to 10.
                let (mantissa, exponent) = if format!("{:.d$}", mantissa.abs()) == "10" {
                    (mantissa / 10.0, exponent + 1)
                } else {
                    (mantissa, exponent)
                };
                // Compared as written, so 9.96e2 to no decimals is 10³, not 1×10³.
                let written: f64 = format!("{mantissa:.d$}").parse().unwrap_or(mantissa);
                if written == 1.0 {
                    format!("10{}", superscript(exponent))
                } else if written == -1.0 {
                    format!("-10{}", superscript(exponent))
                } else {
                    format!("{mantissa:.d$}×10{}", superscript(exponent))
                }
            }
        }
    }
}

/// The ticks of `axis` over `lo..hi` and their labels, one format for all (on a log
/// axis, fixed point with each tick's own decimals, or powers of ten).
fn axis_ticks(axis: &Axis, lo: f64, hi: f64) -> (Vec<f64>, TickFormat) {
    let t = ticks(axis, lo, hi);
    let values: Vec<f64> = t.iter().map(|&c| axis.value(c)).collect();
    let format = match TickFormat::for_values(&values) {
        // A log axis over a decade or more: 0.1, 1, 10 rather than 0.1, 1.0, 10.0.
        TickFormat::Fixed(_)
            if axis.log
                && values
                    .last()
                    .zip(values.first())
                    .is_some_and(|(b, a)| b / a >= 10.0) =>
        {
            TickFormat::Shortest
        }
        f => f,
    };
    (t, format)
}

/// Draws the minor ticks of log axes as short inward marks on the bottom and left
/// edges of `chart` (plotters draws only its key points' ticks).
fn draw_minor_ticks<DB: DrawingBackend>(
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
struct Ticked {
    lo: f64,
    hi: f64,
    ticks: Vec<f64>,
}

impl Ticked {
    fn new(lo: f64, hi: f64, ticks: Vec<f64>) -> Self {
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

/// How a series is drawn.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Style {
    /// A solid line.
    Line,
    /// A dashed line.
    Dashed,
    /// A dotted line.
    Dotted,
    /// Dots.
    Points,
    /// Open circles (points that lie on lines of the same colour).
    Rings,
    /// Small dots (for thousands of points).
    Dots,
}

/// One data series.
#[derive(Debug, Clone, PartialEq)]
pub struct Series {
    /// Legend entry (empty: none).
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
    /// Vertical marker lines (e.g. jumps).
    pub markers: Vec<Marker>,
    /// Text set beside points of the data (e.g. `LP 12`, a special point and its index).
    pub notes: Vec<Note>,
    /// Shaded regions under the data (e.g. a hysteresis wedge).
    pub areas: Vec<Area>,
    /// Horizontal bands across the whole panel (e.g. comfort classes), under the data.
    pub bands: Vec<Band>,
    /// Said in the middle of the panel (e.g. why it has no data); empty: nothing.
    pub message: String,
    /// Lines of text at the end of the legend (what the notes mean, say).
    pub key: Vec<String>,
}

impl Panel {
    /// A panel of `series` with nothing else on it.
    pub fn new(title: impl Into<String>, x: Axis, y: Axis, series: Vec<Series>) -> Self {
        Panel {
            title: title.into(),
            x,
            y,
            series,
            markers: Vec::new(),
            notes: Vec::new(),
            areas: Vec::new(),
            bands: Vec::new(),
            message: String::new(),
            key: Vec::new(),
        }
    }
}

/// A vertical line at `x`, dotted, in `color`; `name` in the legend (once per name).
#[derive(Debug, Clone, PartialEq)]
pub struct Marker {
    /// Where, in data coordinates.
    pub x: f64,
    /// Colour.
    pub color: RGBColor,
    /// Legend entry (empty: none).
    pub name: String,
}

/// A short text at a point of the data, set above and to the right of it.
#[derive(Debug, Clone, PartialEq)]
pub struct Note {
    /// Where, in data coordinates.
    pub at: (f64, f64),
    /// What it says.
    pub text: String,
}

/// A filled polygon, translucent, with a legend entry.
#[derive(Debug, Clone, PartialEq)]
pub struct Area {
    /// Legend entry (empty: none).
    pub name: String,
    /// Its outline in data coordinates (closed implicitly).
    pub outline: Vec<(f64, f64)>,
    /// Colour (drawn at a quarter opacity).
    pub color: RGBColor,
}

/// A horizontal band from `lo` to `hi` across the panel, with a legend entry.
#[derive(Debug, Clone, PartialEq)]
pub struct Band {
    /// Legend entry (empty: none).
    pub name: String,
    /// Lower edge, data coordinates.
    pub lo: f64,
    /// Upper edge, data coordinates.
    pub hi: f64,
    /// Colour (drawn light).
    pub color: RGBColor,
}

/// `c` mixed with white: `share` of `c` (a light tint of it).
fn tint(c: RGBColor, share: f64) -> RGBColor {
    let mix = |v: u8| (255.0 - share * (255.0 - v as f64)).round() as u8;
    RGBColor(mix(c.0), mix(c.1), mix(c.2))
}

fn draw_err(e: impl std::fmt::Display) -> QcarError {
    QcarError::Plot(e.to_string())
}

/// Something that draws itself on any plotters backend.
trait Figure {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<()>;
}

/// Draws `figure` into memory and writes it to `path` atomically, as PNG or SVG by the
/// extension.
fn render(path: &Path, (w, h): (u32, u32), figure: &impl Figure) -> Result<()> {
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
    super::write_atomic(path, &bytes)
}

/// The range of `values` (plot coordinates; `log`: log10 of the data), padded.
fn bounds(values: impl Iterator<Item = f64>, log: bool) -> (f64, f64) {
    let (lo, hi) = values.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
        (a.min(v), b.max(v))
    });
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    // Data that (nearly) coincide get a box of 10 % of their size, so its ticks are
    // round numbers and not the last digits of one value.
    let size = lo.abs().max(hi.abs());
    if !log && hi - lo <= 1e-6 * size {
        let mid = 0.5 * (lo + hi);
        let pad = if size > 0.0 { 0.05 * size } else { 0.5 };
        return (mid - pad, mid + pad);
    }
    let pad = if hi > lo { 0.04 * (hi - lo) } else { 0.5 };
    (lo - pad, hi + pad)
}

/// How a legend entry is drawn.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Swatch {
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
fn legend_width(entries: &[(String, Swatch)]) -> u32 {
    let longest = entries
        .iter()
        .map(|(n, _)| typeset(n).chars().count())
        .max()
        .unwrap_or(0);
    (40 + 7 * longest as u32).clamp(120, 340)
}

/// The legend entries of a panel, in drawing order, each name once.
fn panel_entries(panel: &Panel) -> Vec<(String, Swatch)> {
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
fn draw_legend<DB: DrawingBackend>(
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

/// Draws `panel` in `area`, with its legend beside it where `legend` (a figure of
/// several panels draws one legend for all).
fn draw_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    panel: &Panel,
    legend: bool,
) -> Result<()> {
    let to_plot = |pts: &[(f64, f64)]| -> Vec<(f64, f64)> {
        pts.iter()
            .filter_map(|&(x, y)| Some((panel.x.map(x)?, panel.y.map(y)?)))
            .collect()
    };
    let mapped: Vec<Vec<(f64, f64)>> = panel.series.iter().map(|s| to_plot(&s.points)).collect();
    let outlines: Vec<Vec<(f64, f64)>> = panel.areas.iter().map(|a| to_plot(&a.outline)).collect();
    let data = || mapped.iter().chain(&outlines).flatten();
    let (x0, x1) = bounds(data().map(|p| p.0), panel.x.log);
    // Bands widen the vertical range to show themselves whole.
    let band_edges = panel
        .bands
        .iter()
        .flat_map(|b| [b.lo, b.hi])
        .filter_map(|v| panel.y.map(v));
    let (y0, y1) = bounds(data().map(|p| p.1).chain(band_edges), panel.y.log);
    let entries = panel_entries(panel);
    let (w, _) = area.dim_in_pixel();
    let (plot, legend_area) = if entries.is_empty() || !legend {
        (area.clone(), None)
    } else {
        let (p, l) = area.split_horizontally(w.saturating_sub(legend_width(&entries)));
        (p, Some(l))
    };
    let (xt, xf) = axis_ticks(&panel.x, x0, x1);
    let (yt, yf) = axis_ticks(&panel.y, y0, y1);
    let mut chart = ChartBuilder::on(&plot)
        .caption(typeset(&panel.title), ("sans-serif", 19))
        .margin(12)
        .x_label_area_size(48)
        .y_label_area_size(78)
        .build_cartesian_2d(Ticked::new(x0, x1, xt), Ticked::new(y0, y1, yt))
        .map_err(draw_err)?;
    let (xa, ya) = (panel.x.clone(), panel.y.clone());
    chart
        .configure_mesh()
        .x_desc(typeset(&panel.x.label))
        .y_desc(typeset(&panel.y.label))
        .x_label_formatter(&|v| xf.write(xa.value(*v)))
        .y_label_formatter(&|v| yf.write(ya.value(*v)))
        .label_style(("sans-serif", 15))
        .axis_desc_style(("sans-serif", 17))
        .bold_line_style(RGBColor(225, 225, 225))
        .draw()
        .map_err(draw_err)?;
    for b in &panel.bands {
        let (Some(lo), Some(hi)) = (panel.y.map(b.lo), panel.y.map(b.hi)) else {
            continue;
        };
        let (lo, hi) = (lo.clamp(y0, y1), hi.clamp(y0, y1));
        if hi > lo {
            chart
                .draw_series(std::iter::once(Rectangle::new(
                    [(x0, lo), (x1, hi)],
                    tint(b.color, 0.3).filled(),
                )))
                .map_err(draw_err)?;
        }
    }
    for (a, outline) in panel.areas.iter().zip(&outlines) {
        if outline.len() >= 3 {
            chart
                .draw_series(std::iter::once(Polygon::new(
                    outline.clone(),
                    a.color.mix(0.25).filled(),
                )))
                .map_err(draw_err)?;
        }
    }
    for (s, pts) in panel.series.iter().zip(&mapped) {
        let color = s.color;
        match s.style {
            Style::Line => {
                chart
                    .draw_series(LineSeries::new(pts.iter().copied(), color.stroke_width(2)))
                    .map_err(draw_err)?;
            }
            Style::Dashed | Style::Dotted => {
                let (dash, gap) = if s.style == Style::Dashed {
                    (8, 6)
                } else {
                    (2, 4)
                };
                chart
                    .draw_series(DashedLineSeries::new(
                        pts.iter().copied(),
                        dash,
                        gap,
                        color.stroke_width(2),
                    ))
                    .map_err(draw_err)?;
            }
            Style::Points => {
                chart
                    .draw_series(pts.iter().map(|&p| Circle::new(p, 3, color.filled())))
                    .map_err(draw_err)?;
            }
            Style::Rings => {
                chart
                    .draw_series(
                        pts.iter()
                            .map(|&p| Circle::new(p, 5, color.stroke_width(2))),
                    )
                    .map_err(draw_err)?;
            }
            Style::Dots => {
                chart
                    .draw_series(pts.iter().map(|&p| Circle::new(p, 1, color.filled())))
                    .map_err(draw_err)?;
            }
        }
    }
    for m in &panel.markers {
        if let Some(xm) = panel.x.map(m.x) {
            chart
                .draw_series(DashedLineSeries::new(
                    [(xm, y0), (xm, y1)],
                    3,
                    4,
                    m.color.stroke_width(1),
                ))
                .map_err(draw_err)?;
        }
    }
    let note_style = ("sans-serif", 13).into_font().color(&BLACK);
    for n in &panel.notes {
        if let (Some(x), Some(y)) = (panel.x.map(n.at.0), panel.y.map(n.at.1)) {
            chart
                .draw_series(std::iter::once(
                    EmptyElement::at((x, y))
                        + Text::new(typeset(&n.text), (6, -16), note_style.clone()),
                ))
                .map_err(draw_err)?;
        }
    }
    draw_minor_ticks(&mut chart, (&panel.x, &panel.y))?;
    if !panel.message.is_empty() {
        let (pw, ph) = plot.dim_in_pixel();
        let text = typeset(&panel.message);
        let width = 7 * text.chars().count() as i32;
        plot.draw(&Text::new(
            text,
            ((pw as i32 - width) / 2, ph as i32 / 3),
            ("sans-serif", 16).into_font().color(&BLACK),
        ))
        .map_err(draw_err)?;
    }
    if let Some(l) = legend_area {
        draw_legend(&l, &entries, 50)?;
    }
    Ok(())
}

struct LinePlots<'a>(&'a [Panel]);

impl Figure for LinePlots<'_> {
    /// One panel: its legend beside it. Several, stacked: one legend for the figure, in
    /// a column on the right, each entry once.
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<()> {
        if self.0.len() <= 1 {
            if let Some(p) = self.0.first() {
                draw_panel(root, p, true)?;
            }
            return Ok(());
        }
        let mut entries: Vec<(String, Swatch)> = Vec::new();
        for e in self.0.iter().flat_map(panel_entries) {
            if !entries.iter().any(|(n, _)| *n == e.0) {
                entries.push(e);
            }
        }
        let (w, _) = root.dim_in_pixel();
        let (panels, legend) = if entries.is_empty() {
            (root.clone(), None)
        } else {
            let (p, l) = root.split_horizontally(w.saturating_sub(legend_width(&entries)));
            (p, Some(l))
        };
        let areas = panels.split_evenly((self.0.len(), 1));
        for (area, panel) in areas.iter().zip(self.0) {
            draw_panel(area, panel, false)?;
        }
        if let Some(l) = legend {
            draw_legend(&l, &entries, 50)?;
        }
        Ok(())
    }
}

/// Writes `panels` stacked vertically into one figure of `size` pixels.
pub fn line_plots(path: &Path, size: (u32, u32), panels: &[Panel]) -> Result<()> {
    render(path, size, &LinePlots(panels))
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

/// The values of a heatmap and how they are coloured.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Values<'a> {
    /// A continuous quantity, coloured along a ramp, with a colour bar; `log` colours
    /// by log10 of the values.
    Continuous {
        /// One per cell, NaN for none.
        values: &'a [f64],
        /// Log colour scale.
        log: bool,
    },
    /// A signed quantity (a Lyapunov exponent): blue below zero, white at zero, red
    /// above, symmetric about zero, with a colour bar.
    Signed {
        /// One per cell, NaN for none.
        values: &'a [f64],
    },
    /// An integer quantity (attractor count, period): one colour and one legend entry per
    /// value.
    Discrete {
        /// One per cell, NaN for none.
        values: &'a [f64],
    },
}

/// A heatmap over a grid of cells.
#[derive(Debug, Clone, PartialEq)]
pub struct Heatmap<'a> {
    /// Caption.
    pub title: String,
    /// Horizontal axis.
    pub x: Axis,
    /// Vertical axis.
    pub y: Axis,
    /// Cell centres across.
    pub xs: &'a [f64],
    /// Cell centres up.
    pub ys: &'a [f64],
    /// `values[iy * xs.len() + ix]`.
    pub values: Values<'a>,
    /// What the values are (colour bar or legend title).
    pub value_label: String,
    /// What a white cell (NaN) means.
    pub missing: String,
    /// Curves drawn over the cells, in data coordinates (e.g. fold curves).
    pub overlay: &'a [Series],
    /// A level drawn as a black contour between the cells below it and those at or
    /// above it (0 of a Lyapunov exponent, 1 of a multiplier's modulus), with its
    /// legend entry.
    pub contour: Option<(f64, String)>,
}

/// Diverging colour for `t` in [-1, 1]: blue, white at 0, red (as RdBu).
fn diverging(t: f64) -> RGBColor {
    let t = t.clamp(-1.0, 1.0);
    let (end, s) = if t < 0.0 {
        ([33.0, 102.0, 172.0], -t)
    } else {
        ([178.0, 24.0, 43.0], t)
    };
    let c: [u8; 3] = std::array::from_fn(|i| (255.0 + s * (end[i] - 255.0)).round() as u8);
    RGBColor(c[0], c[1], c[2])
}

/// The cell edges, in plot coordinates, where a grid of `values` (`nx` across) crosses
/// `level`: between a cell below it and a neighbour at or above it.
fn contour_edges(
    values: &[f64],
    nx: usize,
    ex: &[f64],
    ey: &[f64],
    level: f64,
) -> Vec<[(f64, f64); 2]> {
    let ny = values.len() / nx.max(1);
    let side = |v: f64| v.is_finite().then_some(v >= level);
    let mut edges = Vec::new();
    for iy in 0..ny {
        for ix in 0..nx {
            let Some(here) = side(values[iy * nx + ix]) else {
                continue;
            };
            if ix + 1 < nx && side(values[iy * nx + ix + 1]).is_some_and(|r| r != here) {
                edges.push([(ex[ix + 1], ey[iy]), (ex[ix + 1], ey[iy + 1])]);
            }
            if iy + 1 < ny && side(values[(iy + 1) * nx + ix]).is_some_and(|u| u != here) {
                edges.push([(ex[ix], ey[iy + 1]), (ex[ix + 1], ey[iy + 1])]);
            }
        }
    }
    edges
}

impl Figure for Heatmap<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<()> {
        let (values, log, discrete, signed) = match self.values {
            Values::Continuous { values, log } => (values, log, false, false),
            Values::Discrete { values } => (values, false, true, false),
            Values::Signed { values } => (values, false, false, true),
        };
        let tv = |v: f64| {
            if log {
                (v > 0.0 && v.is_finite()).then(|| v.log10())
            } else {
                v.is_finite().then_some(v)
            }
        };
        let missing = values.iter().any(|v| tv(*v).is_none());
        // Discrete values and their colours.
        let mut levels: Vec<i64> = if discrete {
            values
                .iter()
                .filter(|v| v.is_finite())
                .map(|v| v.round() as i64)
                .collect()
        } else {
            Vec::new()
        };
        levels.sort_unstable();
        levels.dedup();
        let level_color = |v: i64| -> RGBColor {
            let k = levels.iter().position(|&l| l == v).unwrap_or(0);
            if levels.len() <= 1 {
                ramp(0.35)
            } else {
                ramp(k as f64 / (levels.len() - 1) as f64)
            }
        };
        let (lo, hi) = values
            .iter()
            .filter_map(|&v| tv(v))
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
                (a.min(v), b.max(v))
            });
        let (lo, hi) = if lo.is_finite() {
            if signed {
                // Symmetric about zero, so white is zero.
                let m = lo.abs().max(hi.abs());
                if m > 0.0 { (-m, m) } else { (-1.0, 1.0) }
            } else if hi > lo {
                (lo, hi)
            } else {
                (lo - 0.5, hi + 0.5)
            }
        } else if signed {
            (-1.0, 1.0)
        } else {
            (0.0, 1.0)
        };
        let scale = |t: f64| -> RGBColor {
            if signed {
                diverging(t / hi)
            } else {
                ramp((t - lo) / (hi - lo))
            }
        };
        let color_of = |v: f64| -> Option<RGBColor> {
            let t = tv(v)?;
            Some(if discrete {
                level_color(v.round() as i64)
            } else {
                scale(t)
            })
        };
        let mut entries: Vec<(String, Swatch)> = levels
            .iter()
            .map(|&l| (l.to_string(), Swatch::Fill(level_color(l))))
            .collect();
        if missing {
            entries.push(if signed {
                (
                    format!("grey: {}", self.missing),
                    Swatch::Fill(NO_VALUE_GREY),
                )
            } else {
                (format!("white: {}", self.missing), Swatch::Empty)
            });
        }
        let ex = edges(&self.x, self.xs);
        let ey = edges(&self.y, self.ys);
        let nx = self.xs.len();
        let contour_lines = self.contour.as_ref().map(|(level, name)| {
            let level = if log { level.log10() } else { *level };
            let scaled: Vec<f64> = values.iter().map(|&v| tv(v).unwrap_or(f64::NAN)).collect();
            let lines = contour_edges(&scaled, nx, &ex, &ey, level);
            // A level the map never crosses is said, not left to be looked for.
            let name = if lines.is_empty() {
                format!("{name} (not crossed)")
            } else {
                name.clone()
            };
            (level, name, lines)
        });
        if let Some((_, name, _)) = &contour_lines {
            entries.push((name.clone(), Swatch::Line(BLACK, Style::Line)));
        }
        let (w, _) = root.dim_in_pixel();
        let notes = if self.contour.is_some() { 2 } else { 1 };
        let side = if discrete {
            legend_width(&entries).max(130)
        } else {
            legend_width(&entries[entries.len().saturating_sub(notes)..]).max(170)
        };
        let (main, bar) = root.split_horizontally(w.saturating_sub(side));
        let (xt, xf) = axis_ticks(&self.x, ex[0], ex[ex.len() - 1]);
        let (yt, yf) = axis_ticks(&self.y, ey[0], ey[ey.len() - 1]);
        let mut chart = ChartBuilder::on(&main)
            .caption(typeset(&self.title), ("sans-serif", 19))
            .margin(12)
            .x_label_area_size(48)
            .y_label_area_size(78)
            .build_cartesian_2d(
                Ticked::new(ex[0], ex[ex.len() - 1], xt),
                Ticked::new(ey[0], ey[ey.len() - 1], yt),
            )
            .map_err(draw_err)?;
        let (xa, ya) = (self.x.clone(), self.y.clone());
        chart
            .configure_mesh()
            .disable_mesh()
            .x_desc(typeset(&self.x.label))
            .y_desc(typeset(&self.y.label))
            .x_label_formatter(&|v| xf.write(xa.value(*v)))
            .y_label_formatter(&|v| yf.write(ya.value(*v)))
            .label_style(("sans-serif", 15))
            .axis_desc_style(("sans-serif", 17))
            .draw()
            .map_err(draw_err)?;
        if signed && missing {
            // White is zero on a signed scale: cells without a value are grey instead.
            chart
                .draw_series(
                    values
                        .iter()
                        .enumerate()
                        .filter(|(_, v)| tv(**v).is_none())
                        .map(|(k, _)| {
                            let (ix, iy) = (k % nx, k / nx);
                            Rectangle::new(
                                [(ex[ix], ey[iy]), (ex[ix + 1], ey[iy + 1])],
                                NO_VALUE_GREY.filled(),
                            )
                        }),
                )
                .map_err(draw_err)?;
        }
        chart
            .draw_series(values.iter().enumerate().filter_map(|(k, &v)| {
                let color = color_of(v)?;
                let (ix, iy) = (k % nx, k / nx);
                Some(Rectangle::new(
                    [(ex[ix], ey[iy]), (ex[ix + 1], ey[iy + 1])],
                    color.filled(),
                ))
            }))
            .map_err(draw_err)?;
        for s in self.overlay {
            let pts = s
                .points
                .iter()
                .filter_map(|&(x, y)| Some((self.x.map(x)?, self.y.map(y)?)));
            chart
                .draw_series(LineSeries::new(pts, s.color.stroke_width(2)))
                .map_err(draw_err)?;
        }
        if let Some((_, _, lines)) = &contour_lines {
            chart
                .draw_series(
                    lines
                        .iter()
                        .map(|e| PathElement::new(e.to_vec(), BLACK.stroke_width(2))),
                )
                .map_err(draw_err)?;
        }
        draw_minor_ticks(&mut chart, (&self.x, &self.y))?;
        let title = ("sans-serif", 15).into_font().color(&BLACK);
        if discrete {
            bar.draw(&Text::new(typeset(&self.value_label), (6, 40), title))
                .map_err(draw_err)?;
            return draw_legend(&bar, &entries, 70);
        }
        // Colour bar, with the missing-value and contour entries under it.
        let (_, bh) = bar.dim_in_pixel();
        let (cb_area, note) = bar.split_vertically(bh.saturating_sub(30 + 20 * notes as u32));
        let (bt, bf) = axis_ticks(
            &Axis {
                label: String::new(),
                log,
            },
            lo,
            hi,
        );
        let mut cb = ChartBuilder::on(&cb_area)
            .margin_top(40)
            .margin_bottom(10)
            .margin_right(40)
            .y_label_area_size(90)
            .build_cartesian_2d(0.0..1.0, Ticked::new(lo, hi, bt))
            .map_err(draw_err)?;
        cb.configure_mesh()
            .disable_mesh()
            .disable_x_axis()
            .y_desc(typeset(&self.value_label))
            .y_label_formatter(&|v| bf.write(if log { 10f64.powf(*v) } else { *v }))
            .label_style(("sans-serif", 15))
            .axis_desc_style(("sans-serif", 16))
            .draw()
            .map_err(draw_err)?;
        let steps = 100;
        cb.draw_series((0..steps).map(|i| {
            let a = lo + (hi - lo) * i as f64 / steps as f64;
            let b = lo + (hi - lo) * (i + 1) as f64 / steps as f64;
            Rectangle::new([(0.0, a), (1.0, b)], scale(0.5 * (a + b)).filled())
        }))
        .map_err(draw_err)?;
        if let Some((c, _, _)) = &contour_lines {
            let c = *c;
            if (lo..=hi).contains(&c) {
                cb.draw_series(std::iter::once(PathElement::new(
                    vec![(0.0, c), (1.0, c)],
                    BLACK.stroke_width(2),
                )))
                .map_err(draw_err)?;
            }
        }
        let from = entries.len() - usize::from(missing) - usize::from(self.contour.is_some());
        draw_legend(&note, &entries[from..], 18)?;
        Ok(())
    }
}

/// Writes a heatmap of `size` pixels.
pub fn heatmap(path: &Path, size: (u32, u32), map: &Heatmap<'_>) -> Result<()> {
    render(path, size, map)
}

/// A raster of categorical labels over a rectangle (a basin of attraction).
#[derive(Debug, Clone, PartialEq)]
pub struct LabelRaster<'a> {
    /// Caption.
    pub title: String,
    /// A second line under the caption (the fixed coordinates, say).
    pub subtitle: String,
    /// Horizontal axis.
    pub x: Axis,
    /// Vertical axis.
    pub y: Axis,
    /// Horizontal range.
    pub x_range: (f64, f64),
    /// Vertical range.
    pub y_range: (f64, f64),
    /// Pixels across.
    pub width: usize,
    /// `labels[j * width + i]`, row `j = 0` at the bottom.
    pub labels: &'a [usize],
    /// Legend entry of each label.
    pub names: &'a [String],
    /// Markers drawn on the raster in the colour of their label: per label, points in the
    /// plane (an attractor's stroboscopic orbit).
    pub markers: &'a [(usize, Vec<(f64, f64)>)],
}

/// The colour of label `k` of a raster.
pub fn label_color(k: usize) -> RGBColor {
    PALETTE[k % PALETTE.len()]
}

impl Figure for LabelRaster<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<()> {
        let height = self.labels.len() / self.width.max(1);
        let mut entries: Vec<(String, Swatch)> = self
            .names
            .iter()
            .enumerate()
            .map(|(k, n)| (n.clone(), Swatch::Fill(label_color(k))))
            .collect();
        if !self.markers.is_empty() {
            entries.push((
                "ringed k: attractor k's strobe points".into(),
                Swatch::Marker(WHITE),
            ));
        }
        let (w, _) = root.dim_in_pixel();
        let (main, legend) = root.split_horizontally(w.saturating_sub(legend_width(&entries)));
        let (xr, yr) = (self.x_range, self.y_range);
        let (xt, xf) = axis_ticks(&self.x, xr.0, xr.1);
        let (yt, yf) = axis_ticks(&self.y, yr.0, yr.1);
        let caption = if self.subtitle.is_empty() {
            self.title.clone()
        } else {
            format!("{} ({})", self.title, self.subtitle)
        };
        let mut chart = ChartBuilder::on(&main)
            .caption(typeset(&caption), ("sans-serif", 17))
            .margin(12)
            .x_label_area_size(44)
            .y_label_area_size(80)
            .build_cartesian_2d(Ticked::new(xr.0, xr.1, xt), Ticked::new(yr.0, yr.1, yt))
            .map_err(draw_err)?;
        chart
            .configure_mesh()
            .disable_mesh()
            .x_desc(typeset(&self.x.label))
            .y_desc(typeset(&self.y.label))
            .x_label_formatter(&|v| xf.write(*v))
            .y_label_formatter(&|v| yf.write(*v))
            .label_style(("sans-serif", 14))
            .axis_desc_style(("sans-serif", 16))
            .draw()
            .map_err(draw_err)?;
        let dx = (xr.1 - xr.0) / self.width.max(1) as f64;
        let dy = (yr.1 - yr.0) / height.max(1) as f64;
        chart
            .draw_series(self.labels.iter().enumerate().map(|(k, &l)| {
                let (i, j) = ((k % self.width) as f64, (k / self.width) as f64);
                let x0 = xr.0 + i * dx;
                let y0 = yr.0 + j * dy;
                Rectangle::new([(x0, y0), (x0 + dx, y0 + dy)], label_color(l).filled())
            }))
            .map_err(draw_err)?;
        let number = ("sans-serif", 15).into_font().color(&BLACK);
        for (label, points) in self.markers {
            let inside = points
                .iter()
                .filter(|(x, y)| (xr.0..=xr.1).contains(x) && (yr.0..=yr.1).contains(y));
            for &p in inside {
                chart
                    .draw_series([
                        Circle::new(p, 11, WHITE.filled()),
                        Circle::new(p, 11, BLACK.stroke_width(2)),
                    ])
                    .map_err(draw_err)?;
                let text = label.to_string();
                let shift = 4 * text.len() as i32;
                chart
                    .draw_series(std::iter::once(
                        EmptyElement::at(p) + Text::new(text, (-shift, -5), number.clone()),
                    ))
                    .map_err(draw_err)?;
            }
        }
        draw_legend(&legend, &entries, 50)
    }
}

/// Writes a label raster of `size` pixels.
pub fn label_raster(path: &Path, size: (u32, u32), raster: &LabelRaster<'_>) -> Result<()> {
    render(path, size, raster)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn labels(axis: &Axis, lo: f64, hi: f64) -> Vec<String> {
        let (t, f) = axis_ticks(axis, lo, hi);
        t.iter().map(|&c| f.write(axis.value(c))).collect()
    }

    #[test]
    fn log_axes_tick_at_one_two_five() {
        let a = Axis::log("f");
        assert_eq!(
            labels(&a, 0.1f64.log10(), 30f64.log10()),
            ["0.1", "0.2", "0.5", "1", "2", "5", "10", "20"]
        );
        // Over many decades only the powers of ten, written as powers.
        assert_eq!(
            labels(&a, -7.0, 3.0),
            ["10⁻⁷", "10⁻⁵", "10⁻³", "10⁻¹", "10¹", "10³"]
        );
        // Within one decade, at least four nice values in one format.
        let narrow = labels(&a, 0.5f64.log10(), 0.7f64.log10());
        assert!(narrow.len() >= 4, "{narrow:?}");
        assert!(
            narrow.iter().all(|s| s.len() == narrow[0].len()),
            "{narrow:?}"
        );
        // Minor ticks: 2..9 of each decade that is not already a major tick.
        let major = ticks(&a, 0.0, 2.0);
        assert_eq!(major.len(), 7, "{major:?}");
        assert_eq!(minor_ticks(&a, 0.0, 2.0, &major).len(), 18 - 6);
        assert!(minor_ticks(&Axis::linear("x"), 0.0, 2.0, &major).is_empty());
    }

    #[test]
    fn figure_text_is_typeset_whole_words_only() {
        assert_eq!(typeset("phi0 [m]"), "φ₀ [m]");
        assert_eq!(typeset("max |mu|"), "max |μ|");
        assert_eq!(typeset("lambda [s^-1]"), "λ [s⁻¹]");
        assert_eq!(typeset("a_rms [m/s^2]"), "a_rms [m/s²]");
        assert_eq!(typeset("x1 - x2, v1"), "x₁ - x₂, v₁");
        assert_eq!(typeset("F_t > W"), "Fₜ > W");
        assert_eq!(typeset("k >= 30, |mu| <= 1"), "k ≥ 30, |μ| ≤ 1");
        // Words that merely contain a name stay as they are.
        assert_eq!(
            typeset("multipliers, phi0s, x10"),
            "multipliers, phi0s, x10"
        );
        assert_eq!(superscript(-12), "⁻¹²");
        assert_eq!(superscript(3), "³");
    }

    #[test]
    fn scientific_ticks_are_written_as_powers() {
        let f = TickFormat::Scientific(1);
        assert_eq!(f.write(2.5e-3), "2.5×10⁻³");
        assert_eq!(f.write(-2.5e4), "-2.5×10⁴");
        assert_eq!(TickFormat::Scientific(0).write(1e-3), "10⁻³");
        assert_eq!(TickFormat::Scientific(0).write(0.0), "0");
        // A mantissa that rounds to 10 carries into the exponent.
        assert_eq!(TickFormat::Scientific(0).write(9.96e2), "10³");
        assert_eq!(TickFormat::Shortest.write(0.1), "0.1");
        assert_eq!(TickFormat::Shortest.write(10.0), "10");
    }

    #[test]
    fn diverging_colours_are_white_at_zero() {
        assert_eq!(diverging(0.0), RGBColor(255, 255, 255));
        assert_eq!(diverging(-1.0), RGBColor(33, 102, 172));
        assert_eq!(diverging(1.0), RGBColor(178, 24, 43));
        assert_eq!(diverging(7.0), diverging(1.0));
    }

    #[test]
    fn contours_run_along_cell_edges_that_cross_the_level() {
        // Cells (row-major, 2 across): [-1, 1; -1, 1] cross 0 once per row, along x = 1.
        let ex = [0.0, 1.0, 2.0];
        let ey = [0.0, 1.0, 2.0];
        let edges = contour_edges(&[-1.0, 1.0, -1.0, 1.0], 2, &ex, &ey, 0.0);
        assert_eq!(edges, [[(1.0, 0.0), (1.0, 1.0)], [(1.0, 1.0), (1.0, 2.0)]]);
        // A lone cell above the level is boxed in on its inner sides; a NaN cell has no edge.
        let edges = contour_edges(&[-1.0, -1.0, -1.0, 1.0], 2, &ex, &ey, 0.0);
        assert_eq!(edges.len(), 2, "{edges:?}");
        assert!(contour_edges(&[-1.0, f64::NAN, -1.0, -1.0], 2, &ex, &ey, 0.0).is_empty());
        assert!(contour_edges(&[1.0; 4], 2, &ex, &ey, 0.0).is_empty());
    }

    #[test]
    fn linear_axes_share_one_format() {
        let a = Axis::linear("x");
        assert_eq!(
            labels(&a, -30.0, 30.0),
            ["-30", "-20", "-10", "0", "10", "20", "30"]
        );
        assert_eq!(
            labels(&a, 0.0, 1.0),
            ["0.0", "0.2", "0.4", "0.6", "0.8", "1.0"]
        );
        let tiny = labels(&a, 0.0, 3e-5);
        assert_eq!(tiny, ["0", "10⁻⁵", "2×10⁻⁵", "3×10⁻⁵"]);
    }

    #[test]
    fn figures_take_their_format_from_the_extension() {
        let f = Figures::new(Path::new("out/map.svg")).unwrap();
        assert_eq!(f.path("_period"), Path::new("out/map_period.svg"));
        assert_eq!(f.path(""), Path::new("out/map.svg"));
        assert_eq!(
            Figures::new(Path::new("x.PNG")).unwrap().format(),
            Format::Png
        );
        assert_eq!(
            Figures::beside(Path::new("."), "map", Format::Png).path("_period"),
            Path::new("./map_period.png")
        );
        let e = Figures::new(Path::new("x.pdf")).unwrap_err().to_string();
        assert!(e.contains("invalid plot = x.pdf"), "{e}");
    }
}
