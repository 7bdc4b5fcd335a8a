//! Files of a sweep: the transmission-function CSV, the jumps CSV and the plot.

use std::path::Path;

use super::plot::{Axis, GREY, Marker, PALETTE, Panel, Series, Style, line_plots};
use super::{CsvOut, Provenance, fmt_f64};
use crate::error::Result;
use crate::studies::continuation::EventKind;
use crate::studies::explain::ExplainedJump;
use crate::studies::sweep::{Direction, SweepResult};

/// Header of the sweep CSV. `contact_lost_fraction` is the share of the recorded window
/// with the tyre force over the wheel load (`F_t > W`; airborne with unilateral contact),
/// NaN for a diverged member.
pub fn sweep_header() -> Vec<String> {
    let mut h: Vec<String> = ["f_hz", "phi0_m", "direction", "branch", "period"]
        .map(String::from)
        .to_vec();
    h.extend(super::amp_columns());
    h.extend(
        [
            "transmissibility_x1",
            "transmissibility_x2",
            "attractor",
            "basin_fraction",
            "contact_lost_fraction",
        ]
        .map(String::from),
    );
    h
}

/// Header of the jumps CSV. `attractor_after` is what the sweep settled on after the jump
/// (`periodic`, `nonperiodic`, `unconverged`, or `diverged`, whose amplitude is NaN).
/// `event` is what ends the branch the sweep leaves (`fold`, `period_doubling`,
/// `neimark_sacker`, `branch_point`, or with unilateral contact `contact`: where the orbit
/// starts or stops leaving the road, the branch stable past it), located in the jump's interval widened by one grid
/// step on each side, or `none`; `event_hz` and `event_error_hz` are where and how
/// accurately; `exact_fold_hz` is `event_hz` where the event is a fold. `explanation` says
/// why: `event`, `basin` (the branch is still stable past the jump: the sweep's step left
/// its basin), `not_settled`, `no_orbit`, `unstable_start` or `failed`.
pub const JUMP_HEADER: [&str; 12] = [
    "phi0_m",
    "direction",
    "f_from_hz",
    "f_to_hz",
    "amp_x1_before_m",
    "amp_x1_after_m",
    "exact_fold_hz",
    "attractor_after",
    "event",
    "event_hz",
    "event_error_hz",
    "explanation",
];

/// Writes the sweep CSV (one row per sweep point and per multistart attractor), not yet
/// renamed into place.
pub fn sweep_csv(path: &Path, result: &SweepResult, meta: &Provenance) -> Result<CsvOut> {
    let mut csv = CsvOut::create_owned(path, &sweep_header(), meta)?;
    for p in &result.points {
        let a = p.steady.features.amplitudes();
        let mut row = vec![
            fmt_f64(p.f),
            fmt_f64(p.phi0),
            p.direction.map_or("multistart", |d| d.label()).to_string(),
            p.branch.to_string(),
            p.steady
                .features
                .kind
                .period()
                .map_or(String::new(), |q| q.to_string()),
        ];
        row.extend(a.iter().map(|v| fmt_f64(*v)));
        row.push(fmt_f64(a[0] / p.phi0));
        row.push(fmt_f64(a[1] / p.phi0));
        row.push(p.steady.features.kind.label().to_string());
        row.push(p.basin_fraction.map_or(String::new(), fmt_f64));
        row.push(fmt_f64(p.steady.features.contact_lost_fraction));
        csv.row(&row)?;
    }
    Ok(csv)
}

/// Writes the jumps CSV, not yet renamed into place.
pub fn jumps_csv(
    path: &Path,
    result: &SweepResult,
    explained: &[ExplainedJump],
    meta: &Provenance,
) -> Result<CsvOut> {
    let mut csv = CsvOut::create(path, &JUMP_HEADER, meta)?;
    for (k, j) in result.jumps.iter().enumerate() {
        let event = explained.get(k).and_then(|x| x.explanation.event());
        let fold = event.filter(|e| e.kind == EventKind::Fold).map(|e| e.f);
        csv.row([
            fmt_f64(j.phi0),
            j.direction.label().to_string(),
            fmt_f64(j.f_from),
            fmt_f64(j.f_to),
            fmt_f64(j.amp_x1_before),
            fmt_f64(j.amp_x1_after),
            fold.map_or(String::new(), fmt_f64),
            j.attractor_after
                .map_or(String::new(), |k| k.label().to_string()),
            event.map_or("none", |e| e.kind.label()).to_string(),
            event.map_or(String::new(), |e| fmt_f64(e.f)),
            event.and_then(|e| e.error).map_or(String::new(), fmt_f64),
            explained
                .get(k)
                .map_or("", |x| x.explanation.code())
                .to_string(),
        ])?;
    }
    Ok(csv)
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
