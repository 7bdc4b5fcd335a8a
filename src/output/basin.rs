//! Files of a basin scan: pixels CSV, attractor table CSV and the labelled raster.

use std::path::{Path, PathBuf};

use super::plot::{Axis, LabelRaster, label_raster};
use super::{CsvOut, Provenance};
use crate::analysis::attractors::Attractor;
use crate::error::Result;
use crate::studies::basin::{BasinResult, BasinSpec};

/// Paths of a basin scan's outputs.
#[derive(Debug, Clone, PartialEq)]
pub struct BasinFiles {
    /// One row per pixel.
    pub pixels: PathBuf,
    /// One row per attractor.
    pub attractors: PathBuf,
    /// The raster; `None` for no plot.
    pub plot: Option<PathBuf>,
}

impl BasinFiles {
    /// `<prefix>_pixels.csv`, `<prefix>_attractors.csv` and the plot.
    pub fn new(prefix: &Path, plot: Option<PathBuf>) -> Self {
        let f = |suffix: &str| super::prefixed(prefix, "basin", suffix);
        BasinFiles {
            pixels: f("_pixels.csv"),
            attractors: f("_attractors.csv"),
            plot,
        }
    }

    /// Every file.
    pub fn all(&self) -> Vec<PathBuf> {
        let mut v = vec![self.pixels.clone(), self.attractors.clone()];
        v.extend(self.plot.clone());
        v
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

/// Writes every output of a labelled basin.
pub fn write_basin(
    files: &BasinFiles,
    spec: &BasinSpec,
    basin: &BasinResult,
    meta: &Provenance,
) -> Result<()> {
    let (labels, attractors) = (&basin.labels, &basin.attractors);
    let (xn, yn) = spec.plane.names();
    let (a, b) = spec.plane.components();
    let w = spec.res.0;
    let px = CsvOut::table(&files.pixels, &basin.pixels_table(spec), meta)?;
    let at = CsvOut::table(&files.attractors, &basin.attractors_table(), meta)?;
    if let Some(plot) = &files.plot {
        let names: Vec<String> = attractors.iter().map(describe).collect();
        // Each periodic attractor's stroboscopic points, projected on the plane.
        let markers: Vec<(usize, Vec<(f64, f64)>)> = attractors
            .iter()
            .filter(|t| t.kind.period().is_some())
            .map(|t| {
                let orbit = basin.orbit(t.label);
                (t.label, orbit.iter().map(|y| (y[a], y[b])).collect())
            })
            .collect();
        const NAMES: [&str; 4] = ["x1", "v1", "x2", "v2"];
        const UNITS: [&str; 4] = ["m", "m/s", "m", "m/s"];
        let fixed: Vec<String> = (0..4)
            .filter(|&c| c != a && c != b)
            .map(|c| format!("{} = {} {}", NAMES[c], spec.fixed[c], UNITS[c]))
            .collect();
        label_raster(
            plot,
            (980, 820),
            &LabelRaster {
                title: format!(
                    "Basins at f = {} Hz, phi0 = {} m",
                    spec.excitation.f, spec.excitation.phi0
                ),
                subtitle: fixed.join(", "),
                x: Axis::linear(axis_label(xn)),
                y: Axis::linear(axis_label(yn)),
                x_range: spec.x_range,
                y_range: spec.y_range,
                width: w,
                labels,
                names: &names,
                markers: &markers,
            },
        )?;
    }
    px.finish()?;
    at.finish()?;
    Ok(())
}
