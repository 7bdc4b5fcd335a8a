//! Files of a map: one CSV row per cell, one per (cell, attractor), and heatmaps.

use std::path::{Path, PathBuf};

use super::plot::{Axis, Figures, Heatmap, PALETTE, Series, Style, Values, heatmap};
use super::{CsvOut, Provenance};
use crate::error::Result;
use crate::studies::map::{Cell, MapSpec, SecondAxis, attractors_table, cells_table};

/// Paths of a map's outputs.
#[derive(Debug, Clone, PartialEq)]
pub struct MapFiles {
    /// One row per cell.
    pub cells: PathBuf,
    /// One row per (cell, attractor).
    pub attractors: PathBuf,
    /// The heatmaps: `<stem>_attractors`, `_transmissibility_x1`, `_transmissibility_x2`,
    /// `_period`, `_max_abs_mu` and `_lyapunov`; `None` for no plots.
    pub figures: Option<Figures>,
    /// Fold curves `(f, phi0)` drawn over the heatmaps (from `qcar folds`).
    pub fold_curves: Vec<Vec<(f64, f64)>>,
}

/// Suffixes of the map's figures.
const FIGURES: [&str; 7] = [
    "_attractors",
    "_transmissibility_x1",
    "_transmissibility_x2",
    "_period",
    "_max_abs_mu",
    "_lyapunov",
    "_contact_lost",
];

impl MapFiles {
    /// `<prefix>_cells.csv`, `<prefix>_attractors.csv`, and the figures.
    pub fn new(prefix: &Path, figures: Option<Figures>) -> Self {
        let f = |suffix: &str| super::prefixed(prefix, "map", &format!("_{suffix}"));
        MapFiles {
            cells: f("cells.csv"),
            attractors: f("attractors.csv"),
            figures,
            fold_curves: Vec::new(),
        }
    }

    /// Every file, for listing.
    pub fn all(&self) -> Vec<PathBuf> {
        let mut v = vec![self.cells.clone(), self.attractors.clone()];
        if let Some(fig) = &self.figures {
            v.extend(FIGURES.iter().map(|s| fig.path(s)));
        }
        v
    }
}

/// Writes every output of a map from its cells (all of them, in order): the CSVs from
/// [`cells_table`] and [`attractors_table`].
pub fn write_map(
    files: &MapFiles,
    spec: &MapSpec,
    cells: &[Cell],
    meta: &Provenance,
) -> Result<()> {
    let cell_csv = CsvOut::table(&files.cells, &cells_table(spec, cells), meta)?;
    let att_csv = CsvOut::table(&files.attractors, &attractors_table(spec, cells), meta)?;
    if let Some(fig) = &files.figures {
        heatmaps(fig, spec, cells, &files.fold_curves)?;
    }
    cell_csv.finish()?;
    att_csv.finish()?;
    Ok(())
}

/// The four heatmaps of a map.
fn heatmaps(
    fig: &Figures,
    spec: &MapSpec,
    cells: &[Cell],
    folds: &[Vec<(f64, f64)>],
) -> Result<()> {
    let (fs, ys) = spec.axes()?;
    let axis = |label: String, log: bool| {
        if log {
            Axis::log(label)
        } else {
            Axis::linear(label)
        }
    };
    let x = axis("frequency f [Hz]".into(), spec.f.log);
    let y = axis(spec.second.label(), spec.y.log);
    let grid = |value: &dyn Fn(&Cell) -> f64| -> Vec<f64> {
        let mut v = vec![f64::NAN; fs.len() * ys.len()];
        for c in cells {
            v[c.index] = value(c);
        }
        v
    };
    let count = grid(&|c| c.attractor_count() as f64);
    let t1 = grid(&|c| c.max_transmissibility(0));
    let t2 = grid(&|c| c.max_transmissibility(1));
    let period = grid(&|c| c.max_period());
    let mu = grid(&|c| c.max_abs_mu());
    let lyapunov = grid(&|c| c.max_lyapunov());
    let lost = grid(&|c| c.max_contact_lost_fraction());
    let no_attractor = "no attractor (every member diverged or unconverged)".to_string();
    let maps = [
        (
            "Coexisting attractors (hysteresis where > 1)",
            Values::Discrete { values: &count },
            "attractors",
            "no cell".to_string(),
        ),
        (
            "Largest body transmissibility amp(x1)/phi0",
            Values::Continuous {
                values: &t1,
                log: true,
            },
            "amp(x1)/phi0",
            no_attractor.clone(),
        ),
        (
            "Largest wheel transmissibility amp(x2)/phi0",
            Values::Continuous {
                values: &t2,
                log: true,
            },
            "amp(x2)/phi0",
            no_attractor,
        ),
        (
            "Largest stroboscopic period",
            Values::Discrete { values: &period },
            "period [T]",
            "no periodic attractor".to_string(),
        ),
        (
            "Least stable periodic attractor: largest |Floquet multiplier|",
            Values::Continuous {
                values: &mu,
                log: false,
            },
            "max |mu|",
            "no periodic attractor".to_string(),
        ),
        (
            "Largest Lyapunov exponent (> 0: chaos; ~0: quasi-periodic)",
            Values::Signed { values: &lyapunov },
            "lambda [1/s]",
            "no attractor".to_string(),
        ),
        (
            "Contact loss: largest share of the recorded window with F_t > W (0: the tyre stays on the road)",
            Values::Continuous {
                values: &lost,
                log: false,
            },
            "share with F_t > W",
            "no attractor".to_string(),
        ),
    ];
    // Fold curves live in the (f, phi0) plane.
    let on_amplitude = matches!(spec.second, SecondAxis::Amplitude);
    let overlay: Vec<Series> = folds
        .iter()
        .filter(|_| on_amplitude)
        .map(|c| Series {
            name: "fold curve".into(),
            points: c.clone(),
            color: PALETTE[1],
            style: Style::Line,
        })
        .collect();
    let noted = |title: &str| {
        if overlay.is_empty() {
            title.to_string()
        } else {
            format!("{title}; red: fold curves")
        }
    };
    for ((title, values, label, missing), suffix) in maps.into_iter().zip(FIGURES) {
        // The levels where the meaning changes: |mu| = 1 bounds stability, lambda = 0
        // separates chaos from regular motion.
        let contour = match suffix {
            "_max_abs_mu" => Some((1.0, "|mu| = 1: stability boundary".to_string())),
            "_lyapunov" => Some((0.0, "lambda = 0".to_string())),
            _ => None,
        };
        heatmap(
            &fig.path(suffix),
            (1000, 720),
            &Heatmap {
                title: noted(title),
                x: x.clone(),
                y: y.clone(),
                xs: &fs,
                ys: &ys,
                values,
                value_label: label.into(),
                missing,
                overlay: &overlay,
                contour,
            },
        )?;
    }
    Ok(())
}
