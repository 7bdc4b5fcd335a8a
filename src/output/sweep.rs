//! Files of a sweep: the transmission-function CSV, the jumps CSV and the plot.

use std::path::Path;

use super::plot::{Axis, GREY, Marker, PALETTE, Panel, Series, Style, line_plots};
use super::{CsvOut, Provenance};
use crate::error::Result;
use crate::studies::explain::{ExplainedJump, jumps_table};
use crate::studies::sweep::{Direction, SweepResult};

/// Writes the sweep CSV ([`SweepResult::table`]), not yet renamed into place.
pub fn sweep_csv(path: &Path, result: &SweepResult, meta: &Provenance) -> Result<CsvOut> {
    CsvOut::table(path, &result.table(), meta)
}

/// Writes the jumps CSV ([`jumps_table`]), not yet renamed into place.
pub fn jumps_csv(
    path: &Path,
    result: &SweepResult,
    explained: &[ExplainedJump],
    meta: &Provenance,
) -> Result<CsvOut> {
    CsvOut::table(path, &jumps_table(&result.jumps, explained), meta)
}

/// The transmissibility panel of body (`observable` 0) or wheel (1): per amplitude one
/// hue, the up sweep solid and the down sweep dashed, multistart attractors as dots; the
/// linear closed form dotted grey; jumps as vertical lines.
pub fn sweep_panel(result: &SweepResult, observable: usize) -> Panel {
    let name = ["body x1", "wheel x2"][observable.min(1)];
    let mut amplitudes: Vec<f64> = result.points.iter().map(|p| p.phi0).collect();
    amplitudes.sort_by(f64::total_cmp);
    amplitudes.dedup();
    let mut series = Vec::new();
    for (ai, &phi0) in amplitudes.iter().enumerate() {
        let color = PALETTE[ai % PALETTE.len()];
        for (d, style) in [
            (Direction::Up, Style::Line),
            (Direction::Down, Style::Dashed),
        ] {
            let mut pts: Vec<(f64, f64)> = result
                .points
                .iter()
                .filter(|p| p.phi0 == phi0 && p.direction == Some(d))
                .map(|p| (p.f, p.steady.features.amplitudes()[observable] / phi0))
                .collect();
            if pts.is_empty() {
                continue;
            }
            pts.sort_by(|a, b| a.0.total_cmp(&b.0));
            series.push(Series {
                name: format!("{} sweep, phi0 = {phi0} m", d.label()),
                points: pts,
                color,
                style,
            });
        }
        let multi: Vec<(f64, f64)> = result
            .points
            .iter()
            .filter(|p| {
                p.phi0 == phi0 && p.direction.is_none() && p.steady.features.kind.is_attractor()
            })
            .map(|p| (p.f, p.steady.features.amplitudes()[observable] / phi0))
            .collect();
        if !multi.is_empty() {
            series.push(Series {
                name: format!("multistart attractors, phi0 = {phi0} m"),
                points: multi,
                color,
                style: Style::Rings,
            });
        }
    }
    if !result.linear.is_empty() {
        series.push(Series {
            name: "linear closed form".into(),
            points: result
                .linear
                .iter()
                .map(|&(f, x1, x2)| (f, if observable == 0 { x1 } else { x2 }))
                .collect(),
            color: GREY,
            style: Style::Dotted,
        });
    }
    // Each jump in its amplitude's colour, so a figure of several amplitudes says
    // whose jump it is.
    let markers = result
        .jumps
        .iter()
        .map(|j| {
            let ai = amplitudes.iter().position(|&a| a == j.phi0).unwrap_or(0);
            Marker {
                x: 0.5 * (j.f_from + j.f_to),
                color: PALETTE[ai % PALETTE.len()],
                name: if amplitudes.len() > 1 {
                    format!("jump, phi0 = {} m", j.phi0)
                } else {
                    "jump".to_string()
                },
            }
        })
        .collect();
    let mut panel = Panel::new(
        format!("Transmission function of the {name}"),
        Axis::log("frequency f [Hz]"),
        Axis::log(format!("amp({})/phi0 [-]", ["x1", "x2"][observable.min(1)])),
        series,
    );
    panel.markers = markers;
    panel
}

/// The sweep plot: body and wheel transmissibility stacked, 1000 x 1100 pixels.
pub fn sweep_plot(path: &Path, result: &SweepResult) -> Result<()> {
    line_plots(
        path,
        (1000, 1100),
        &[sweep_panel(result, 0), sweep_panel(result, 1)],
    )
}
