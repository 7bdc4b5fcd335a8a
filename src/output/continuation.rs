//! Files of `qcar continue`: the branch (one row per orbit), its bifurcations, and the
//! branch plot (stable solid, unstable dashed, events marked), optionally over the points
//! of a sweep CSV.

use std::path::{Path, PathBuf};

use super::plot::{BLACK, RGBColor};

use super::plot::{Axis, GREY, Note, PALETTE, Panel, Series, Style, line_plots};
use super::{CsvOut, Provenance, amp_columns, fmt_f64};
use crate::error::{QcarError, Result};
use crate::studies::continuation::{Branch, BranchPoint, EventKind, FoundAttractor, Parameter};

/// Header of the branch CSV. `branch` numbers the branches of a run (0 first; a
/// period-doubled branch switched onto, or a branch of another attractor, after it),
/// `point` a point's index on its branch in the order of the continuation; `in_range`
/// is false on a stretch beyond the range that the branch came back from.
pub fn branch_header() -> Vec<String> {
    let mut h: Vec<String> = [
        "branch", "point", "f_hz", "phi0_m", "x1_m", "v1_m_s", "x2_m", "v2_m_s",
    ]
    .map(String::from)
    .to_vec();
    h.extend(amp_columns());
    h.extend(
        [
            "max_abs_mu",
            "stable",
            "period",
            "steps_per_period",
            "contact_lost_fraction",
            "lift_off_margin",
            "in_range",
        ]
        .map(String::from),
    );
    h
}

/// Header of the events CSV. An event lies between points `point` and `point + 1` of
/// its branch (empty: on a stretch beyond the range that did not come back, which the
/// branch CSV leaves out). `steps_per_period` is the finest count of its refinement,
/// where it is given; `relative_change_at_2n` its relative move in the last doubling of
/// the steps; `error_f_hz` (a branch in f) or `error_phi0_m` (a branch in phi0) its
/// estimated error, the larger of that move and the 1e-10 rounding floor.
pub const EVENTS_HEADER: [&str; 13] = [
    "branch",
    "point",
    "kind",
    "f_hz",
    "phi0_m",
    "amp_x1_m",
    "amp_x2_m",
    "period",
    "steps_per_period",
    "relative_change_at_2n",
    "error_f_hz",
    "error_phi0_m",
    "in_range",
];

/// A branch and, after it, the period-doubled branches it switched onto.
pub fn with_doubled(branch: &Branch) -> Vec<&Branch> {
    std::iter::successors(Some(branch), |b| b.doubled.as_deref()).collect()
}

/// Header of the attractors CSV of `qcar continue --from-attractors`: one row per
/// attractor the multistart ensemble found, with the branch (of the branch CSV) it lies
/// on; `branch` is empty, and `note` says why, where it has none.
pub const ATTRACTORS_HEADER: [&str; 10] = [
    "f_hz", "phi0_m", "label", "kind", "period", "count", "amp_x1_m", "amp_x2_m", "branch", "note",
];

/// Writes the attractors CSV (`parameter`: the continuation's, which places `at`).
pub fn write_attractors(
    path: &Path,
    found: &[FoundAttractor],
    parameter: &Parameter,
    meta: &Provenance,
) -> Result<PathBuf> {
    let mut csv = CsvOut::create(path, &ATTRACTORS_HEADER, meta)?;
    for a in found {
        let e = parameter.excitation(a.at);
        csv.row([
            fmt_f64(e.f),
            fmt_f64(e.phi0),
            a.label.to_string(),
            a.kind.label().to_string(),
            a.kind.period().map_or(String::new(), |k| k.to_string()),
            a.count.to_string(),
            fmt_f64(a.amplitudes[0]),
            fmt_f64(a.amplitudes[1]),
            a.branch.map_or(String::new(), |b| b.to_string()),
            a.note.clone().unwrap_or_default(),
        ])?;
    }
    csv.finish()
}

/// Writes the branch CSV of `branches` (numbered in their order).
pub fn write_branch(path: &Path, branches: &[&Branch], meta: &Provenance) -> Result<PathBuf> {
    let mut csv = CsvOut::create_owned(path, &branch_header(), meta)?;
    for (id, b) in branches.iter().enumerate() {
        for (k, p) in b.points.iter().enumerate() {
            let mut row = vec![
                id.to_string(),
                k.to_string(),
                fmt_f64(p.excitation.f),
                fmt_f64(p.excitation.phi0),
            ];
            row.extend(p.fixed_point.iter().map(|v| fmt_f64(*v)));
            row.extend(p.amplitudes().iter().map(|v| fmt_f64(*v)));
            row.push(fmt_f64(p.max_abs_multiplier()));
            row.push(p.is_stable().to_string());
            row.push(p.period.to_string());
            row.push(p.steps_per_period.to_string());
            row.push(fmt_f64(p.contact_lost_fraction));
            row.push(fmt_f64(p.lift_off_margin));
            row.push(
                b.spec
                    .in_range(b.spec.parameter.value(&p.excitation))
                    .to_string(),
            );
            csv.row(&row)?;
        }
    }
    csv.finish()
}

/// Writes the events CSV of `branches`: each branch's events, then those beyond its
/// range.
pub fn write_events(path: &Path, branches: &[&Branch], meta: &Provenance) -> Result<PathBuf> {
    let mut csv = CsvOut::create(path, &EVENTS_HEADER, meta)?;
    for (id, b) in branches.iter().enumerate() {
        let on = b.events.iter().map(|e| (e, Some(e.after_point)));
        let off = b.beyond.iter().map(|e| (e, None));
        for (e, point) in on.chain(off) {
            let a = e.point.amplitudes();
            let error = e.error_estimate().map_or(String::new(), fmt_f64);
            let (error_f, error_phi0) = match b.spec.parameter {
                Parameter::Frequency { .. } => (error, String::new()),
                Parameter::Amplitude { .. } => (String::new(), error),
            };
            csv.row([
                id.to_string(),
                point.map_or(String::new(), |p| p.to_string()),
                e.kind.label().to_string(),
                fmt_f64(e.point.excitation.f),
                fmt_f64(e.point.excitation.phi0),
                fmt_f64(a[0]),
                fmt_f64(a[1]),
                e.point.period.to_string(),
                e.point.steps_per_period.to_string(),
                e.relative_change_at_double_steps()
                    .map_or(String::new(), fmt_f64),
                error_f,
                error_phi0,
                b.spec.in_range(e.value()).to_string(),
            ])?;
        }
    }
    csv.finish()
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
