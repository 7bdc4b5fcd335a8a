//! Files of `qcar folds`: the fold curves in the (f, phi0) plane (one row per point), their
//! cusps, and the plot of the curves; and reading the curves back, to draw them over a map.

use std::path::{Path, PathBuf};

use super::plot::{Area, Axis, GREY, Note, PALETTE, Panel, Series, Style, line_plots};
use super::{CsvOut, Provenance};
use crate::error::{QcarError, Result};
use crate::studies::folds::Folds;

/// Writes the curves CSV ([`Folds::curves_table`]).
pub fn write_curves(path: &Path, folds: &Folds, meta: &Provenance) -> Result<PathBuf> {
    CsvOut::table(path, &folds.curves_table(), meta)?.finish()
}

/// Writes the cusps CSV ([`Folds::cusps_table`]).
pub fn write_cusps(path: &Path, folds: &Folds, meta: &Provenance) -> Result<PathBuf> {
    CsvOut::table(path, &folds.cusps_table(), meta)?.finish()
}

/// The curves `(f, phi0)` of a curves CSV (as `qcar folds` writes it), one list per curve.
pub fn read_fold_curves(path: &Path) -> Result<Vec<Vec<(f64, f64)>>> {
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
            .ok_or_else(|| bad(format!("no column {name} (not a fold curves CSV?)")))
    };
    let (c, f, phi0) = (column("curve")?, column("f_hz")?, column("phi0_m")?);
    let mut curves: Vec<(usize, Vec<(f64, f64)>)> = Vec::new();
    for (line, record) in reader.records().enumerate() {
        let r = record.map_err(|e| bad(e.to_string()))?;
        let field = |i: usize| {
            r.get(i)
                .ok_or_else(|| bad(format!("row {}: no column {i}", line + 2)))
        };
        let num = |i: usize| -> Result<f64> {
            field(i)?
                .parse()
                .map_err(|_| bad(format!("row {}: column {i} is not a number", line + 2)))
        };
        let id: usize = field(c)?
            .parse()
            .map_err(|_| bad(format!("row {}: the curve is not an index", line + 2)))?;
        let point = (num(f)?, num(phi0)?);
        match curves.last_mut() {
            Some((last, pts)) if *last == id => pts.push(point),
            _ => curves.push((id, vec![point])),
        }
    }
    Ok(curves.into_iter().map(|(_, pts)| pts).collect())
}

/// The fold curves in the (f, phi0) plane, cusps as labelled rings: where the response
/// has more than one stable orbit lies between the two folds of a curve, above its
/// cusp, and is shaded. With no curve, the panel says so.
pub fn folds_plot(path: &Path, folds: &Folds) -> Result<()> {
    let mut series = Vec::new();
    let mut areas = Vec::new();
    let mut notes = Vec::new();
    for (c, curve) in folds.curves.iter().enumerate() {
        let color = PALETTE[c % PALETTE.len()];
        let points: Vec<(f64, f64)> = curve
            .points
            .iter()
            .map(|p| (p.excitation.f, p.excitation.phi0))
            .collect();
        // A curve with a cusp runs up one fold and down the other: closed along its
        // top, it outlines the wedge of hysteresis.
        if !curve.cusps.is_empty() {
            areas.push(Area {
                name: "hysteresis: two stable orbits".into(),
                outline: points.clone(),
                color,
            });
        }
        series.push(Series {
            name: format!("fold curve {c}"),
            points,
            color,
            style: Style::Line,
        });
        for p in &curve.cusps {
            notes.push(Note {
                at: (p.excitation.f, p.excitation.phi0),
                text: format!("cusp, phi0 = {} m", three_digits(p.excitation.phi0)),
            });
        }
    }
    let cusps: Vec<(f64, f64)> = folds
        .curves
        .iter()
        .flat_map(|c| c.cusps.iter())
        .map(|p| (p.excitation.f, p.excitation.phi0))
        .collect();
    if !cusps.is_empty() {
        series.push(Series {
            name: "cusp".into(),
            points: cusps,
            color: super::plot::BLACK,
            style: Style::Rings,
        });
    }
    let mut panel = Panel::new(
        "Fold curves of the period-1 response: hysteresis between each pair",
        Axis::log("frequency f [Hz]"),
        Axis::log("ground amplitude phi0 [m]"),
        series,
    );
    panel.areas = areas;
    panel.notes = notes;
    if folds.curves.is_empty() {
        // The branch that was searched, so the empty panel still shows where.
        let spec = &folds.start.spec;
        if let crate::studies::continuation::Parameter::Frequency { phi0 } = spec.parameter {
            panel.series.push(Series {
                name: format!("branch searched for folds, phi0 = {phi0} m"),
                points: vec![(spec.range.0, phi0), (spec.range.1, phi0)],
                color: GREY,
                style: Style::Dashed,
            });
        }
        panel.message = if folds.untraced.is_empty() {
            "No fold in this range: the period-1 response has no hysteresis here".into()
        } else {
            format!(
                "No fold curve: {} fold(s) found, none could be traced",
                folds.untraced.len()
            )
        };
    }
    line_plots(path, (1000, 700), &[panel])
}

/// `v` with three significant digits.
fn three_digits(v: f64) -> String {
    format!("{}", format!("{v:.2e}").parse::<f64>().unwrap_or(v))
}
