//! Figures as PNG or SVG (the file's extension decides): line and scatter panels,
//! heatmaps of continuous, signed and integer quantities, and label rasters.
//!
//! What makes them publishable: symbols typeset (φ₀, μ, m/s²); log axes tick at 1, 2 and
//! 5 of every decade, or at powers of ten with minor ticks between; every axis writes all
//! its ticks in one number format; integer quantities get discrete colours with one
//! legend entry per value; signed ones a diverging scale about zero with its contour;
//! legends stand beside the data, never on it, one per figure; cells without a value are
//! grey and the legend says why. Text uses the DejaVu Sans font bundled in `assets/`, so
//! figures render the same on a machine without system fonts. Images are drawn in memory
//! and written atomically (temporary file, then rename). Log axes are drawn as linear
//! axes in log10 of the value, labelled with the values.
//!
//! This module describes figures (panels, series, heatmaps, rasters) whatever the build;
//! drawing them needs the `plot` feature (plotters): without it the writers return a
//! [`QcarError::Plot`] error, and the studies' CSVs are unaffected.

mod axis;
#[cfg(feature = "plot")]
mod draw;
#[cfg(feature = "plot")]
mod heatmap;
#[cfg(feature = "plot")]
mod lines;
#[cfg(feature = "plot")]
mod raster;

use std::path::{Path, PathBuf};

pub use axis::Axis;
#[allow(unused_imports)]
use axis::*;
#[cfg(feature = "plot")]
use draw::*;

use crate::error::{QcarError, Result};

#[cfg(feature = "plot")]
pub use plotters::style::{BLACK, RGBColor, WHITE};

#[cfg(not(feature = "plot"))]
pub use colour::{BLACK, RGBColor, WHITE};

/// Colours as data, for a build without plotters (the same type and names).
#[cfg(not(feature = "plot"))]
mod colour {
    /// An RGB colour, 8 bits a channel.
    #[derive(Debug, Clone, Copy, PartialEq, Eq)]
    pub struct RGBColor(pub u8, pub u8, pub u8);
    /// Black.
    pub const BLACK: RGBColor = RGBColor(0, 0, 0);
    /// White.
    pub const WHITE: RGBColor = RGBColor(255, 255, 255);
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

/// Writes `panels` stacked vertically into one figure of `size` pixels.
pub fn line_plots(path: &Path, size: (u32, u32), panels: &[Panel]) -> Result<()> {
    #[cfg(feature = "plot")]
    return lines::line_plots(path, size, panels);
    #[cfg(not(feature = "plot"))]
    return without_plotting(path, (size, panels.len()));
}

/// Writes a heatmap of `size` pixels.
pub fn heatmap(path: &Path, size: (u32, u32), map: &Heatmap<'_>) -> Result<()> {
    #[cfg(feature = "plot")]
    return heatmap::heatmap(path, size, map);
    #[cfg(not(feature = "plot"))]
    return without_plotting(path, (size, map));
}

/// Writes a label raster of `size` pixels.
pub fn label_raster(path: &Path, size: (u32, u32), raster: &LabelRaster<'_>) -> Result<()> {
    #[cfg(feature = "plot")]
    return raster::label_raster(path, size, raster);
    #[cfg(not(feature = "plot"))]
    return without_plotting(path, (size, raster));
}

/// The error of a figure asked of a build without the `plot` feature.
#[cfg(not(feature = "plot"))]
fn without_plotting<T>(path: &Path, _figure: T) -> Result<()> {
    Err(QcarError::Plot(format!(
        "{}: this build of qcar draws no figures (it was built without the `plot` feature)",
        path.display()
    )))
}

#[cfg(test)]
mod tests {
    use super::*;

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
