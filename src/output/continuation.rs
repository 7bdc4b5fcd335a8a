//! Files of `qcar continue`: the branch (one row per orbit), its bifurcations, and the
//! branch plot (stable solid, unstable dashed, events marked), optionally over the points
//! of a sweep CSV.

use std::path::{Path, PathBuf};

use super::plot::{Axis, GREY, Panel, Series, Style, line_plots};
use super::{CsvOut, Provenance, amp_columns, fmt_f64};
use crate::error::{QcarError, Result};
use crate::studies::continuation::{Branch, BranchPoint, EventKind, Parameter};

/// Header of the branch CSV.
pub fn branch_header() -> Vec<String> {
    let mut h: Vec<String> = [
        "point", "f_hz", "phi0_m", "x1_m", "v1_m_s", "x2_m", "v2_m_s",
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
        ]
        .map(String::from),
    );
    h
}

/// Header of the events CSV.
pub const EVENTS_HEADER: [&str; 7] = [
    "kind",
    "f_hz",
    "phi0_m",
    "amp_x1_m",
    "amp_x2_m",
    "period",
    "relative_change_at_2n",
];

/// The branch and, after it, the period-doubled branch it switched onto.
fn branches(branch: &Branch) -> Vec<&Branch> {
    let mut all = vec![branch];
    let mut b = branch;
    while let Some(d) = &b.doubled {
        all.push(d);
        b = d;
    }
    all
}

/// Writes the branch CSV (the doubled branch, if any, continues the point numbering).
pub fn write_branch(path: &Path, branch: &Branch, meta: &Provenance) -> Result<PathBuf> {
    let mut csv = CsvOut::create_owned(path, &branch_header(), meta)?;
    let mut k = 0;
    for b in branches(branch) {
        for p in &b.points {
            let mut row = vec![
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
            csv.row(&row)?;
            k += 1;
        }
    }
    csv.finish()
}

/// Writes the events CSV.
pub fn write_events(path: &Path, branch: &Branch, meta: &Provenance) -> Result<PathBuf> {
    let mut csv = CsvOut::create(path, &EVENTS_HEADER, meta)?;
    for b in branches(branch) {
        for e in &b.events {
            let a = e.point.amplitudes();
            csv.row([
                e.kind.label().to_string(),
                fmt_f64(e.point.excitation.f),
                fmt_f64(e.point.excitation.phi0),
                fmt_f64(a[0]),
                fmt_f64(a[1]),
                e.point.period.to_string(),
                e.relative_change_at_double_steps(&b.spec.parameter)
                    .map_or(String::new(), fmt_f64),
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
/// stretches solid, unstable dashed, events as rings, sweep points (`over`) grey.
pub fn branch_plot(path: &Path, branch: &Branch, over: &[(f64, f64, f64, f64)]) -> Result<()> {
    let parameter = branch.spec.parameter;
    let x = |p: &BranchPoint| parameter.value(&p.excitation);
    let panels: Vec<Panel> = (0..2)
        .map(|k| {
            let transmissibility = |p: &BranchPoint| p.amplitudes()[k] / p.excitation.phi0;
            let mut series = Vec::new();
            let (mut named_stable, mut named_unstable) = (false, false);
            for (bi, b) in branches(branch).into_iter().enumerate() {
                let color = super::plot::PALETTE[bi % super::plot::PALETTE.len()];
                let mut start = 0;
                while start < b.points.len() {
                    let stable = b.points[start].is_stable();
                    let mut end = start;
                    while end + 1 < b.points.len() && b.points[end + 1].is_stable() == stable {
                        end += 1;
                    }
                    // Segments share their end points, so the curve stays connected.
                    let stop = (end + 1).min(b.points.len() - 1);
                    let name = match (stable, named_stable, named_unstable) {
                        (true, false, _) => {
                            named_stable = true;
                            "stable".to_string()
                        }
                        (false, _, false) => {
                            named_unstable = true;
                            "unstable".to_string()
                        }
                        _ => String::new(),
                    };
                    let name = if bi > 0 && !name.is_empty() {
                        format!("{name} (period {})", b.points[0].period)
                    } else {
                        name
                    };
                    series.push(Series {
                        name,
                        points: b.points[start..=stop]
                            .iter()
                            .map(|p| (x(p), transmissibility(p)))
                            .collect(),
                        color,
                        style: if stable { Style::Line } else { Style::Dashed },
                    });
                    start = end + 1;
                }
            }
            for (kind, color) in [
                (EventKind::Fold, plotters::style::RGBColor(214, 39, 40)),
                (
                    EventKind::BranchPoint,
                    plotters::style::RGBColor(255, 127, 14),
                ),
                (
                    EventKind::PeriodDoubling,
                    plotters::style::RGBColor(44, 160, 44),
                ),
                (
                    EventKind::NeimarkSacker,
                    plotters::style::RGBColor(148, 103, 189),
                ),
            ] {
                let pts: Vec<(f64, f64)> = branches(branch)
                    .iter()
                    .flat_map(|b| b.events.iter())
                    .filter(|e| e.kind == kind)
                    .map(|e| (x(&e.point), transmissibility(&e.point)))
                    .collect();
                if !pts.is_empty() {
                    series.push(Series {
                        name: kind.label().replace('_', " "),
                        points: pts,
                        color,
                        style: Style::Rings,
                    });
                }
            }
            if let Parameter::Frequency { phi0 } = parameter {
                let sweep: Vec<(f64, f64)> = over
                    .iter()
                    .filter(|s| (s.1 / phi0 - 1.0).abs() < 1e-9)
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
            let (name, fixed) = match parameter {
                Parameter::Frequency { phi0 } => ("frequency f [Hz]", format!("phi0 = {phi0} m")),
                Parameter::Amplitude { f } => ("ground amplitude phi0 [m]", format!("f = {f} Hz")),
            };
            Panel {
                title: format!(
                    "Periodic orbits of the {} ({fixed})",
                    ["body x1", "wheel x2"][k]
                ),
                x: Axis::log(name),
                y: Axis::log(format!("amp({})/phi0 [-]", ["x1", "x2"][k])),
                series,
                markers: Vec::new(),
            }
        })
        .collect();
    line_plots(path, (1000, 1100), &panels)
}
