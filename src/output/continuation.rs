//! Files of `qcar continue`: the branch (one row per orbit), its bifurcations, and the
//! branch plot (stable solid, unstable dashed, events marked), optionally over the points
//! of a sweep CSV.

use std::path::{Path, PathBuf};

use super::plot::{BLACK, RGBColor};

use super::plot::{Axis, GREY, Note, PALETTE, Panel, Series, Style, line_plots};
use super::{CsvOut, Provenance};
use crate::error::{QcarError, Result};
use crate::studies::continuation::{
    Branch, BranchPoint, EventKind, FoundAttractor, Parameter, attractors_table, branch_table,
    events_table,
};

/// A branch and, after it, the period-doubled branches it switched onto.
pub fn with_doubled(branch: &Branch) -> Vec<&Branch> {
    std::iter::successors(Some(branch), |b| b.doubled.as_deref()).collect()
}

/// Writes the attractors CSV of `--from-attractors` ([`attractors_table`]; `parameter`:
/// the continuation's, which places each attractor).
pub fn write_attractors(
    path: &Path,
    found: &[FoundAttractor],
    parameter: &Parameter,
    meta: &Provenance,
) -> Result<PathBuf> {
    CsvOut::table(path, &attractors_table(found, parameter), meta)?.finish()
}

/// Writes the branch CSV of `branches` (numbered in their order; [`branch_table`]).
pub fn write_branch(path: &Path, branches: &[&Branch], meta: &Provenance) -> Result<PathBuf> {
    CsvOut::table(path, &branch_table(branches), meta)?.finish()
}

/// Writes the events CSV of `branches` ([`events_table`]): each branch's events, then
/// those beyond its range.
pub fn write_events(path: &Path, branches: &[&Branch], meta: &Provenance) -> Result<PathBuf> {
    CsvOut::table(path, &events_table(branches), meta)?.finish()
}

/// Points `(f, phi0, amp_x1, amp_x2)` of a sweep CSV (as `qcar sweep` writes it), for
/// plotting a branch over them.
pub fn read_sweep_points(path: &Path) -> Result<Vec<(f64, f64, f64, f64)>> {
    let bad = |message: String| QcarError::Config {
        source_name: path.display().to_string(),
        message,
    };
    let mut reader = csv::Reader::from_path(path).map_err(|e| bad(super::csv_reason(&e)))?;
    let headers = reader
        .headers()
        .map_err(|e| bad(super::csv_reason(&e)))?
        .clone();
    let column = |name: &str| {
        headers
            .iter()
            .position(|h| h == name)
            .ok_or_else(|| bad(format!("no column {name} (not a sweep CSV?)")))
    };
    let (f, phi0, x1, x2) = (
        column("f_hz")?,
        column("phi0_m")?,
        column("amp_x1_m")?,
        column("amp_x2_m")?,
    );
    let mut out = Vec::new();
    for (line, record) in reader.records().enumerate() {
        let r = record.map_err(|e| bad(e.to_string()))?;
        let num = |i: usize| -> Result<f64> {
            r.get(i)
                .and_then(|s| s.parse().ok())
                .ok_or_else(|| bad(format!("row {}: column {i} is not a number", line + 2)))
        };
        out.push((num(f)?, num(phi0)?, num(x1)?, num(x2)?));
    }
    Ok(out)
}

/// The branch plot: `amp(x1)/phi0` and `amp(x2)/phi0` against the parameter, stable
/// stretches solid and unstable dashed in two colours per branch, events as black rings
/// labelled `LP 12` (kind and `point` of the events CSV), sweep points (`over`) grey.
pub fn branch_plot(path: &Path, branches: &[&Branch], over: &[(f64, f64, f64, f64)]) -> Result<()> {
    let Some(first) = branches.first() else {
        return Err(QcarError::Internal("a branch plot without a branch".into()));
    };
    let parameter = first.spec.parameter;
    let x = |p: &BranchPoint| parameter.value(&p.excitation);
    // The value each branch holds fixed (phi0 of a frequency continuation), once each.
    let held = |b: &Branch| match b.spec.parameter {
        Parameter::Frequency { phi0 } => phi0,
        Parameter::Amplitude { f } => f,
    };
    let (symbol, unit) = match parameter {
        Parameter::Frequency { .. } => ("phi0", "m"),
        Parameter::Amplitude { .. } => ("f", "Hz"),
    };
    let mut held_values: Vec<f64> = Vec::new();
    for b in branches {
        if !held_values.contains(&held(b)) {
            held_values.push(held(b));
        }
    }
    let fixed = format!(
        "{symbol} = {} {unit}",
        held_values
            .iter()
            .map(|v| v.to_string())
            .collect::<Vec<_>>()
            .join(", ")
    );
    let panels: Vec<Panel> = (0..2)
        .map(|k| {
            let transmissibility = |p: &BranchPoint| p.amplitudes()[k] / p.excitation.phi0;
            let mut series = Vec::new();
            let mut notes = Vec::new();
            for (bi, b) in branches.iter().enumerate() {
                // Stable and unstable in two colours (and solid, dashed), so the two
                // stay apart where they overlap; each branch its own pair.
                let (stable_color, unstable_color) = STABILITY_COLORS[bi % STABILITY_COLORS.len()];
                let mut start = 0;
                while start < b.points.len() {
                    let stable = b.points[start].is_stable();
                    let mut end = start;
                    while end + 1 < b.points.len() && b.points[end + 1].is_stable() == stable {
                        end += 1;
                    }
                    // Segments share their end points, so the curve stays connected.
                    let stop = (end + 1).min(b.points.len() - 1);
                    let word = if stable { "stable" } else { "unstable" };
                    let name = if held_values.len() > 1 {
                        format!(
                            "{word}, branch {bi}: {symbol} = {} {unit} (period {})",
                            held(b),
                            b.points[0].period
                        )
                    } else if branches.len() > 1 {
                        format!("{word}, branch {bi} (period {})", b.points[0].period)
                    } else {
                        word.to_string()
                    };
                    series.push(Series {
                        name,
                        points: b.points[start..=stop]
                            .iter()
                            .map(|p| (x(p), transmissibility(p)))
                            .collect(),
                        color: if stable { stable_color } else { unstable_color },
                        style: if stable { Style::Line } else { Style::Dashed },
                    });
                    start = end + 1;
                }
                // Each special point labelled as continuation codes do, with the
                // `point` (and `branch`) that finds its row in the events CSV.
                for e in &b.events {
                    let text = if branches.len() > 1 {
                        format!("{} {bi}:{}", e.kind.abbreviation(), e.after_point)
                    } else {
                        format!("{} {}", e.kind.abbreviation(), e.after_point)
                    };
                    notes.push(Note {
                        at: (x(&e.point), transmissibility(&e.point)),
                        text,
                    });
                }
            }
            for kind in [
                EventKind::Fold,
                EventKind::BranchPoint,
                EventKind::PeriodDoubling,
                EventKind::NeimarkSacker,
                EventKind::Contact,
            ] {
                let pts: Vec<(f64, f64)> = branches
                    .iter()
                    .flat_map(|b| b.events.iter())
                    .filter(|e| e.kind == kind)
                    .map(|e| (x(&e.point), transmissibility(&e.point)))
                    .collect();
                if !pts.is_empty() {
                    series.push(Series {
                        name: format!(
                            "{}: {}",
                            kind.abbreviation(),
                            kind.label().replace('_', " ")
                        ),
                        points: pts,
                        color: BLACK,
                        style: Style::Rings,
                    });
                }
            }
            if let Parameter::Frequency { .. } = parameter {
                // The sweep's points at the branches' amplitudes.
                let sweep: Vec<(f64, f64)> = over
                    .iter()
                    .filter(|s| {
                        held_values
                            .iter()
                            .any(|phi0| (s.1 / phi0 - 1.0).abs() < 1e-9)
                    })
                    .map(|s| (s.0, [s.2, s.3][k] / s.1))
                    .collect();
                if !sweep.is_empty() {
                    series.push(Series {
                        name: "sweep".into(),
                        points: sweep,
                        color: GREY,
                        style: Style::Points,
                    });
                }
            }
            let name = match parameter {
                Parameter::Frequency { .. } => "frequency f [Hz]",
                Parameter::Amplitude { .. } => "ground amplitude phi0 [m]",
            };
            let mut panel = Panel::new(
                format!(
                    "Periodic orbits of the {} ({fixed})",
                    ["body x1", "wheel x2"][k]
                ),
                Axis::log(name),
                Axis::log(format!("amp({})/phi0 [-]", ["x1", "x2"][k])),
                series,
            );
            if let Some(first) = notes.first() {
                let key = if branches.len() > 1 {
                    format!("{}: kind branch:point of the events CSV", first.text)
                } else {
                    format!("{}: kind and point of the events CSV", first.text)
                };
                panel.key.push(key);
            }
            panel.notes = notes;
            panel
        })
        .collect();
    line_plots(path, (1000, 1100), &panels)
}

/// Stable and unstable colours of a branch plot's branches, in turn (Tableau pairs:
/// blue and red, green and orange, purple and brown).
const STABILITY_COLORS: [(RGBColor, RGBColor); 3] = [
    (PALETTE[0], PALETTE[1]),
    (PALETTE[2], PALETTE[3]),
    (PALETTE[4], PALETTE[5]),
];
