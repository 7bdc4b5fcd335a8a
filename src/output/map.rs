//! Files of a map: one CSV row per cell, one per (cell, attractor), and heatmaps.

use std::path::{Path, PathBuf};

use super::plot::{Axis, heatmap};
use super::{CsvOut, fmt_f64};
use crate::analysis::attractors::Kind;
use crate::error::Result;
use crate::studies::map::{Cell, MapSpec};

/// Paths of a map's outputs for a prefix.
#[derive(Debug, Clone, PartialEq)]
pub struct MapFiles {
    /// One row per cell.
    pub cells: PathBuf,
    /// One row per (cell, attractor).
    pub attractors: PathBuf,
    /// Heatmap of the number of coexisting attractors.
    pub count_png: PathBuf,
    /// Heatmap of the largest x1 transmissibility.
    pub t1_png: PathBuf,
    /// Heatmap of the largest x2 transmissibility.
    pub t2_png: PathBuf,
    /// Heatmap of the largest period.
    pub period_png: PathBuf,
}

impl MapFiles {
    /// `<prefix>_cells.csv`, `<prefix>_attractors.csv` and the PNGs beside them.
    pub fn new(prefix: &Path) -> Self {
        let f = |suffix: &str| super::prefixed(prefix, "map", &format!("_{suffix}"));
        MapFiles {
            cells: f("cells.csv"),
            attractors: f("attractors.csv"),
            count_png: f("attractors.png"),
            t1_png: f("transmissibility_x1.png"),
            t2_png: f("transmissibility_x2.png"),
            period_png: f("period.png"),
        }
    }

    /// Every file, for listing.
    pub fn all(&self) -> [&Path; 6] {
        [
            &self.cells,
            &self.attractors,
            &self.count_png,
            &self.t1_png,
            &self.t2_png,
            &self.period_png,
        ]
    }
}

/// Writes every output of a map from its cells (all of them, in order).
pub fn write_map(files: &MapFiles, spec: &MapSpec, cells: &[Cell]) -> Result<()> {
    let ycol = spec.second.column();
    let mut cell_csv = CsvOut::create(
        &files.cells,
        &[
            "cell",
            "i_f",
            "i_y",
            "f_hz",
            &ycol,
            "phi0_m",
            "n_attractors",
            "max_period",
            "max_transmissibility_x1",
            "max_transmissibility_x2",
            "n_unconverged",
            "n_diverged",
        ],
    )?;
    let nf = spec.f.n;
    for c in cells {
        cell_csv.row([
            c.index.to_string(),
            (c.index % nf).to_string(),
            (c.index / nf).to_string(),
            fmt_f64(c.f),
            fmt_f64(c.y),
            fmt_f64(c.phi0),
            c.attractor_count().to_string(),
            opt(c.max_period()),
            opt(c.max_transmissibility(0)),
            opt(c.max_transmissibility(1)),
            c.count_of(Kind::Unconverged).to_string(),
            c.count_of(Kind::Diverged).to_string(),
        ])?;
    }
    let mut att_csv = CsvOut::create(
        &files.attractors,
        &[
            "cell",
            "f_hz",
            &ycol,
            "phi0_m",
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
            "transmissibility_x1",
            "transmissibility_x2",
        ],
    )?;
    for c in cells {
        let total: usize = c.attractors.iter().map(|a| a.count).sum();
        for a in &c.attractors {
            let mut row = vec![
                c.index.to_string(),
                fmt_f64(c.f),
                fmt_f64(c.y),
                fmt_f64(c.phi0),
                a.label.to_string(),
                a.kind.label().to_string(),
                a.kind.period().map_or(String::new(), |p| p.to_string()),
                a.count.to_string(),
                fmt_f64(a.count as f64 / total.max(1) as f64),
            ];
            row.extend(a.amplitudes.iter().map(|v| fmt_f64(*v)));
            row.push(fmt_f64(a.amplitudes[0] / c.phi0));
            row.push(fmt_f64(a.amplitudes[1] / c.phi0));
            att_csv.row(&row)?;
        }
    }
    let (fs, ys) = spec.axes()?;
    let x = if spec.f.log {
        Axis::log("frequency f [Hz]")
    } else {
        Axis::linear("frequency f [Hz]")
    };
    let ylabel = match &spec.second {
        crate::studies::map::SecondAxis::Amplitude => "ground amplitude phi0 [m]".to_string(),
        crate::studies::map::SecondAxis::Parameter { name, .. } => format!("{name} [SI]"),
    };
    let y = if spec.y.log {
        Axis::log(ylabel)
    } else {
        Axis::linear(ylabel)
    };
    let size = (1000, 720);
    let grid = |value: &dyn Fn(&Cell) -> f64| -> Vec<f64> {
        let mut v = vec![f64::NAN; fs.len() * ys.len()];
        for c in cells {
            v[c.index] = value(c);
        }
        v
    };
    heatmap(
        &files.count_png,
        size,
        "Coexisting attractors (hysteresis where > 1)",
        &x,
        &y,
        &fs,
        &ys,
        &grid(&|c| c.attractor_count() as f64),
        "attractors",
        false,
    )?;
    heatmap(
        &files.t1_png,
        size,
        "Largest body transmissibility amp(x1)/phi0",
        &x,
        &y,
        &fs,
        &ys,
        &grid(&|c| c.max_transmissibility(0)),
        "amp(x1)/phi0",
        true,
    )?;
    heatmap(
        &files.t2_png,
        size,
        "Largest wheel transmissibility amp(x2)/phi0",
        &x,
        &y,
        &fs,
        &ys,
        &grid(&|c| c.max_transmissibility(1)),
        "amp(x2)/phi0",
        true,
    )?;
    heatmap(
        &files.period_png,
        size,
        "Largest stroboscopic period",
        &x,
        &y,
        &fs,
        &ys,
        &grid(&|c| c.max_period()),
        "period [T]",
        false,
    )?;
    cell_csv.finish()?;
    att_csv.finish()?;
    Ok(())
}

fn opt(v: f64) -> String {
    if v.is_nan() {
        String::new()
    } else {
        fmt_f64(v)
    }
}
