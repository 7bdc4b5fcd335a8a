//! Files of stroboscopic maps: points CSV, phase-plane projections and time series.

use std::path::Path;

use super::plot::{Axis, PALETTE, Panel, Series, Style, line_plots};
use super::{CsvOut, fmt_f64};
use crate::error::Result;
use crate::model::State;
use crate::studies::strobe::StrobeMember;

/// Writes `member,k,x1_m,v1_m_s,x2_m,v2_m_s` for `k >= skip`, not yet renamed into place.
pub fn strobe_csv(path: &Path, members: &[StrobeMember], skip: usize) -> Result<CsvOut> {
    let mut csv = CsvOut::create(path, &["member", "k", "x1_m", "v1_m_s", "x2_m", "v2_m_s"])?;
    for (i, m) in members.iter().enumerate() {
        for (k, p) in m.points.iter().enumerate().skip(skip) {
            csv.row(
                [i.to_string(), k.to_string()]
                    .into_iter()
                    .chain(p.iter().map(|v| fmt_f64(*v))),
            )?;
        }
    }
    Ok(csv)
}

/// The projection of stroboscopic points `k >= skip` on the (x1, v1) plane (`body`) or
/// the (x2, v2) plane, one colour per member; 900 x 800 pixels.
pub fn projection_plot(
    path: &Path,
    title: &str,
    members: &[StrobeMember],
    skip: usize,
    body: bool,
) -> Result<()> {
    let (a, b) = if body { (0, 1) } else { (2, 3) };
    let series = members
        .iter()
        .enumerate()
        .map(|(i, m)| Series {
            name: if members.len() > 1 {
                format!("member {i}")
            } else {
                String::new()
            },
            points: m
                .points
                .iter()
                .skip(skip)
                .map(|p: &State| (p[a], p[b]))
                .collect(),
            color: PALETTE[i % PALETTE.len()],
            style: Style::Points,
        })
        .collect();
    let names = if body {
        ("x1 [m]", "v1 [m/s]")
    } else {
        ("x2 [m]", "v2 [m/s]")
    };
    line_plots(
        path,
        (900, 800),
        &[Panel {
            title: title.to_string(),
            x: Axis::linear(names.0),
            y: Axis::linear(names.1),
            series,
            markers: Vec::new(),
        }],
    )
}

/// A time series `(t, value)` as one panel PNG of 1000 x 500 pixels.
pub fn time_plot(path: &Path, title: &str, ylabel: &str, points: Vec<(f64, f64)>) -> Result<()> {
    line_plots(
        path,
        (1000, 500),
        &[Panel {
            title: title.to_string(),
            x: Axis::linear("time t [s]"),
            y: Axis::linear(ylabel),
            series: vec![Series {
                name: String::new(),
                points,
                color: PALETTE[0],
                style: Style::Line,
            }],
            markers: Vec::new(),
        }],
    )
}
