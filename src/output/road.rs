//! Files of `qcar road`: `<prefix>_members.csv` (one row per member),
//! `<prefix>_summary.csv` (per speed: the mean and the 95 % interval over realisations),
//! the plot of `a_w` and `dlc` against speed with ISO 2631-1's comfort bands, and the
//! reading of a measured profile.

use std::path::{Path, PathBuf};

use super::plot::RGBColor;

use super::plot::{Axis, Band, PALETTE, Panel, Series, Style, line_plots};
use super::{CsvOut, Provenance};
use crate::error::{QcarError, Result};
use crate::model::comfort::COMFORT_BANDS;
use crate::studies::road::{RoadResult, metric_values};

/// The files of one run.
#[derive(Debug, Clone)]
pub struct RoadFiles {
    /// `<prefix>_members.csv`.
    pub members: PathBuf,
    /// `<prefix>_summary.csv`.
    pub summary: PathBuf,
    /// The plot, unless `--no-plot`.
    pub plot: Option<PathBuf>,
    /// The unit of the plot's speed axis.
    pub speed_unit: SpeedUnit,
}

/// A unit of speed for a figure's axis: its name and its size in m/s (`km/h`, 1/3.6).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SpeedUnit {
    /// As written on the axis: `m/s`, `km/h`, `mph`.
    pub name: &'static str,
    /// Its size, m/s.
    pub m_s: f64,
}

impl Default for SpeedUnit {
    /// m/s.
    fn default() -> Self {
        SpeedUnit {
            name: "m/s",
            m_s: 1.0,
        }
    }
}

impl RoadFiles {
    /// Every file, in the order written.
    pub fn all(&self) -> Vec<PathBuf> {
        let mut v = vec![self.members.clone(), self.summary.clone()];
        v.extend(self.plot.clone());
        v
    }
}

/// Writes every file of a run (the CSVs from [`RoadResult::members_table`] and
/// [`RoadResult::summary_table`]).
pub fn write_road(files: &RoadFiles, r: &RoadResult, meta: &Provenance) -> Result<()> {
    let members = CsvOut::table(&files.members, &r.members_table(), meta)?;
    let summary = CsvOut::table(&files.summary, &r.summary_table(), meta)?;
    if let Some(p) = &files.plot {
        road_plot(p, r, files.speed_unit)?;
    }
    members.finish()?;
    summary.finish()?;
    Ok(())
}

/// `a_w` against speed in `unit` (mean, 95 % interval dashed, every member as dots; at one
/// speed the mean as a dot and its interval as a bar) over ISO 2631-1's comfort bands,
/// shaded, and `dlc` below.
fn road_plot(path: &Path, r: &RoadResult, unit: SpeedUnit) -> Result<()> {
    let per_m_s = 1.0 / unit.m_s;
    let mut speeds: Vec<f64> = r.summary.iter().map(|s| s.speed).collect();
    speeds.sort_by(f64::total_cmp);
    speeds.dedup();
    let one_speed = speeds.len() == 1;
    let panel = |k: usize, title: &str, label: &str, bands: bool| -> Panel {
        let mut sorted: Vec<_> = r.summary.iter().collect();
        sorted.sort_by(|a, b| a.speed.total_cmp(&b.speed));
        let line = |f: &dyn Fn(&crate::studies::road::SpeedSummary) -> f64| -> Vec<(f64, f64)> {
            sorted
                .iter()
                .map(|s| (s.speed * per_m_s, f(s)))
                .filter(|p| p.1.is_finite())
                .collect()
        };
        let members = Series {
            name: "members".into(),
            points: r
                .members
                .iter()
                .map(|m| (m.speed * per_m_s, metric_values(&m.metrics)[k]))
                .filter(|p| p.1.is_finite())
                .collect(),
            color: PALETTE[1],
            style: Style::Points,
        };
        let mean = "mean over realisations";
        let interval = "95 % interval of the mean";
        let series = if one_speed {
            // A bar from the lower to the upper bound, the mean on it.
            let bar: Vec<(f64, f64)> = line(&|s| s.low[k])
                .into_iter()
                .chain(line(&|s| s.high[k]))
                .collect();
            vec![
                members,
                Series {
                    name: interval.into(),
                    points: bar,
                    color: PALETTE[0],
                    style: Style::Line,
                },
                Series {
                    name: mean.into(),
                    points: line(&|s| s.mean[k]),
                    color: PALETTE[0],
                    style: Style::Rings,
                },
            ]
        } else {
            vec![
                Series {
                    name: mean.into(),
                    points: line(&|s| s.mean[k]),
                    color: PALETTE[0],
                    style: Style::Line,
                },
                Series {
                    name: interval.into(),
                    points: line(&|s| s.low[k]),
                    color: PALETTE[0],
                    style: Style::Dashed,
                },
                Series {
                    name: String::new(),
                    points: line(&|s| s.high[k]),
                    color: PALETTE[0],
                    style: Style::Dashed,
                },
                members,
            ]
        };
        let mut panel = Panel::new(
            title,
            Axis::linear(format!("speed v [{}]", unit.name)),
            Axis::linear(label),
            series,
        );
        if bands {
            let top = r
                .members
                .iter()
                .map(|m| metric_values(&m.metrics)[k])
                .filter(|v| v.is_finite())
                .fold(0.0, f64::max);
            // Each band from its lower edge to the next one's (ISO's bands overlap; the
            // legend names each by where it starts), up to the first edge above the
            // largest value.
            for (i, (edge, _, words)) in COMFORT_BANDS.iter().enumerate() {
                if *edge > top && i > 0 {
                    break;
                }
                let next = COMFORT_BANDS.get(i + 1).map_or(f64::INFINITY, |b| b.0);
                let hi = if next.is_finite() {
                    next
                } else {
                    1.25 * top.max(*edge)
                };
                panel.bands.push(Band {
                    name: format!("from {edge} m/s^2: {words} (ISO 2631-1)"),
                    lo: *edge,
                    hi,
                    color: COMFORT_COLORS[i.min(COMFORT_COLORS.len() - 1)],
                });
            }
        }
        panel
    };
    let panels = [
        panel(
            2,
            "Ride comfort: ISO 2631-1 weighted RMS body acceleration a_w",
            "a_w [m/s^2]",
            true,
        ),
        panel(
            4,
            "Road holding: dynamic load coefficient RMS(F_t)/W",
            "dlc [-]",
            false,
        ),
    ];
    line_plots(path, (1000, 1100), &panels)
}

/// Shades of ISO 2631-1's comfort bands, from green (not uncomfortable) to red.
const COMFORT_COLORS: [RGBColor; 6] = [
    RGBColor(44, 160, 44),
    RGBColor(188, 189, 34),
    RGBColor(255, 187, 60),
    RGBColor(255, 127, 14),
    RGBColor(214, 39, 40),
    RGBColor(140, 20, 20),
];

/// Reads a measured profile: a CSV with columns `x_m` and `z_m` (others ignored), every
/// value a number; the profile's own checks (rising x, finite z, gaps) follow in the
/// study.
pub fn read_profile(path: &Path) -> Result<(Vec<f64>, Vec<f64>)> {
    let bad = |message: String| QcarError::Config {
        source_name: path.display().to_string(),
        message,
    };
    let mut reader = csv::ReaderBuilder::new()
        .comment(Some(b'#'))
        .from_path(path)
        .map_err(|e| bad(super::csv_reason(&e)))?;
    let headers = reader
        .headers()
        .map_err(|e| bad(super::csv_reason(&e)))?
        .clone();
    let column = |name: &str| {
        headers
            .iter()
            .position(|h| h.trim() == name)
            .ok_or_else(|| bad(format!("no column {name} (a profile has x_m,z_m)")))
    };
    let (xi, zi) = (column("x_m")?, column("z_m")?);
    let (mut xs, mut zs) = (Vec::new(), Vec::new());
    for (line, record) in reader.records().enumerate() {
        let r = record.map_err(|e| bad(e.to_string()))?;
        let num = |i: usize, name: &str| -> Result<f64> {
            r.get(i)
                .and_then(|s| s.trim().parse().ok())
                .ok_or_else(|| bad(format!("row {}: {name} is not a number", line + 2)))
        };
        xs.push(num(xi, "x_m")?);
        zs.push(num(zi, "z_m")?);
        if xs.len() > crate::model::road::MAX_TABLE_SAMPLES {
            return Err(bad(format!(
                "more than {} rows",
                crate::model::road::MAX_TABLE_SAMPLES
            )));
        }
    }
    Ok((xs, zs))
}
