//! Files of a basin scan: pixels CSV, attractor table CSV and the labelled raster.

use std::path::{Path, PathBuf};

use super::plot::{Axis, label_raster};
use super::{CsvOut, fmt_f64};
use crate::analysis::attractors::Attractor;
use crate::error::Result;
use crate::studies::basin::{BasinSpec, Pixel, label_pixels};

/// Paths of a basin scan's outputs.
#[derive(Debug, Clone, PartialEq)]
pub struct BasinFiles {
    /// One row per pixel.
    pub pixels: PathBuf,
    /// One row per attractor.
    pub attractors: PathBuf,
    /// The raster.
    pub png: PathBuf,
}

impl BasinFiles {
    /// `<prefix>_pixels.csv`, `<prefix>_attractors.csv`, `<prefix>.png`.
    pub fn new(prefix: &Path) -> Self {
        let f = |suffix: &str| super::prefixed(prefix, "basin", suffix);
        BasinFiles {
            pixels: f("_pixels.csv"),
            attractors: f("_attractors.csv"),
            png: f(".png"),
        }
    }

    /// Every file.
    pub fn all(&self) -> [&Path; 3] {
        [&self.pixels, &self.attractors, &self.png]
    }
}

/// A short description of an attractor for legends and tables.
pub fn describe(a: &Attractor) -> String {
    match a.kind.period() {
        Some(p) => format!(
            "{}: period {p}, amp x1 {:.4} m ({:.1} %)",
            a.label,
            a.amplitudes[0],
            100.0 * a.fraction
        ),
        None => format!(
            "{}: {} ({:.1} %)",
            a.label,
            a.kind.label(),
            100.0 * a.fraction
        ),
    }
}

/// `x1_m` -> `x1 [m]`, `v1_m_s` -> `v1 [m/s]`.
fn axis_label(column: &str) -> String {
    let (name, unit) = column.split_once('_').unwrap_or((column, ""));
    format!("{name} [{}]", unit.replace('_', "/"))
}

/// Labels the pixels and writes every output; returns the attractors.
pub fn write_basin(
    files: &BasinFiles,
    spec: &BasinSpec,
    pixels: &[Pixel],
) -> Result<Vec<Attractor>> {
    let (labels, attractors) = label_pixels(spec, pixels);
    let (xn, yn) = spec.plane.names();
    let mut px = CsvOut::create(&files.pixels, &["pixel", "i", "j", xn, yn, "label"])?;
    let (a, b) = spec.plane.components();
    let w = spec.res.0;
    for (p, &l) in pixels.iter().zip(&labels) {
        let y0 = spec.initial_state(p.index);
        px.row([
            p.index.to_string(),
            (p.index % w).to_string(),
            (p.index / w).to_string(),
            fmt_f64(y0[a]),
            fmt_f64(y0[b]),
            l.to_string(),
        ])?;
    }
    let mut at = CsvOut::create(
        &files.attractors,
        &[
            "label",
            "attractor",
            "period",
            "count",
            "basin_fraction",
            "amp_x1_m",
            "amp_x2_m",
            "amp_travel_m",
            "amp_tyre_force_n",
            "amp_body_acc_m_s2",
        ],
    )?;
    for t in &attractors {
        let mut row = vec![
            t.label.to_string(),
            t.kind.label().to_string(),
            t.kind.period().map_or(String::new(), |p| p.to_string()),
            t.count.to_string(),
            fmt_f64(t.fraction),
        ];
        row.extend(t.amplitudes.iter().map(|v| fmt_f64(*v)));
        at.row(&row)?;
    }
    let names: Vec<String> = attractors.iter().map(describe).collect();
    label_raster(
        &files.png,
        (900, 820),
        &format!(
            "Basins at f = {} Hz, phi0 = {} m",
            spec.excitation.f, spec.excitation.phi0
        ),
        &Axis::linear(axis_label(xn)),
        &Axis::linear(axis_label(yn)),
        spec.x_range,
        spec.y_range,
        w,
        &labels,
        &names,
    )?;
    px.finish()?;
    at.finish()?;
    Ok(attractors)
}
