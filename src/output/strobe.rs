//! Files of stroboscopic maps: points CSV, phase-plane projections and time series.

use std::path::Path;

use super::plot::{Axis, GREY, Note, PALETTE, Panel, Series, Style, line_plots};
use super::{CsvOut, Provenance};
use crate::error::Result;
use crate::model::State;
use crate::studies::strobe::{StrobeMember, strobe_table};

/// Writes the stroboscopic points `k >= skip` ([`strobe_table`]), not yet renamed into
/// place.
pub fn strobe_csv(
    path: &Path,
    members: &[StrobeMember],
    skip: usize,
    meta: &Provenance,
) -> Result<CsvOut> {
    CsvOut::table(path, &strobe_table(members, skip), meta)
}

/// The projection of stroboscopic points `k >= skip` on the (x1, v1) plane (`body`) or
/// the (x2, v2) plane, 900 x 800 pixels: the points of each member's transient (before
/// it came within its tolerance of the final orbit) grey, the settled ones in the member's
/// colour.
pub fn projection_plot(
    path: &Path,
    title: &str,
    members: &[StrobeMember],
    skip: usize,
    body: bool,
) -> Result<()> {
    let (a, b) = if body { (0, 1) } else { (2, 3) };
    let mut series = Vec::new();
    let mut notes = Vec::new();
    let many = members.len() > 1;
    for (i, m) in members.iter().enumerate() {
        // Without a period the whole run counts as settled: there is no orbit to near.
        let transient = m.summary.transient.unwrap_or(0);
        let project = |range: std::ops::Range<usize>| -> Vec<(f64, f64)> {
            m.points
                .get(range)
                .unwrap_or(&[])
                .iter()
                .map(|p: &State| (p[a], p[b]))
                .collect()
        };
        let early = if skip < transient {
            project(skip..transient)
        } else {
            Vec::new()
        };
        let settled = project(transient.max(skip)..m.points.len());
        let who = if many {
            format!("member {i}: ")
        } else {
            String::new()
        };
        if !early.is_empty() {
            series.push(Series {
                name: format!("{who}transient, k < {transient}"),
                points: early.clone(),
                color: GREY,
                style: Style::Points,
            });
        }
        // A settled periodic orbit draws its points on top of each other: say so beside
        // them, so one dot reads as P points of a period-P orbit, not as a lone sample.
        // "On top of each other" at the figure's scale: each settled point within half a
        // per cent of the span of all the member's points (about a marker's size) of one
        // of the orbit's first `period` points.
        if let (Some(period), Some(first)) = (m.summary.period, settled.first()) {
            let every: Vec<(f64, f64)> = early.iter().chain(&settled).copied().collect();
            let tolerance = |axis: fn(&(f64, f64)) -> f64| {
                let (lo, hi) = every
                    .iter()
                    .map(axis)
                    .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
                        (lo.min(v), hi.max(v))
                    });
                (5e-3 * (hi - lo)).max(1e-9 * axis(first).abs())
            };
            let (tx, ty) = (tolerance(|p| p.0), tolerance(|p| p.1));
            let heads = &settled[..period.min(settled.len())];
            let on_top = settled.iter().all(|p| {
                heads
                    .iter()
                    .any(|h| (p.0 - h.0).abs() <= tx && (p.1 - h.1).abs() <= ty)
            });
            if period <= 4 && on_top {
                notes.push(Note {
                    at: *first,
                    text: format!(
                        "{who}{} points k >= {} on a period-{period} orbit",
                        settled.len(),
                        transient.max(skip)
                    ),
                });
            }
        }
        series.push(Series {
            name: format!("{who}settled, k >= {}", transient.max(skip)),
            points: settled,
            color: PALETTE[i % PALETTE.len()],
            style: Style::Points,
        });
    }
    let names = if body {
        ("x1 [m]", "v1 [m/s]")
    } else {
        ("x2 [m]", "v2 [m/s]")
    };
    let mut panel = Panel::new(title, Axis::linear(names.0), Axis::linear(names.1), series);
    panel.notes = notes;
    line_plots(path, (900, 800), &[panel])
}

/// A time series `(t, value)` as one panel of 1000 x 500 pixels (PNG or SVG).
pub fn time_plot(path: &Path, title: &str, ylabel: &str, points: Vec<(f64, f64)>) -> Result<()> {
    line_plots(
        path,
        (1000, 500),
        &[Panel::new(
            title,
            Axis::linear("time t [s]"),
            Axis::linear(ylabel),
            vec![Series {
                name: String::new(),
                points,
                color: PALETTE[0],
                style: Style::Line,
            }],
        )],
    )
}
