//! Files of `qcar paper`: the figures and their CSV, `claims.csv` (one row per claim of
//! the paper with its computed verdict) and `report.md`, whose every number comes from
//! the [`PaperResult`].

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use super::marks::REPORT_TITLE;
use super::plot::{Area, Axis, Figures, PALETTE, Panel, Series, Style, line_plots};
use super::strobe::{projection_plot, strobe_csv, time_plot};
use super::sweep::{jumps_csv, sweep_csv, sweep_panel};
use super::trajectory::strobe_points_csv;
use super::{CsvOut, Provenance, fmt_f64, write_atomic};
use crate::error::Result;
use crate::model::{Contact, VEHICLE_PARAM_NAMES};
use crate::studies::paper::{PaperResult, STROBE_PERIODS};
use crate::studies::sweep::{Direction, SweepResult};

/// The contact model of the paper's lift-off sweep: the other one than the vehicle's.
fn other_contact(r: &PaperResult) -> Contact {
    other(r.spec.vehicle.contact)
}

/// The contact model the study compares `contact` with.
fn other(contact: Contact) -> Contact {
    match contact {
        Contact::Smooth => Contact::Unilateral,
        Contact::Unilateral => Contact::Smooth,
    }
}

/// Wheel transmissibility of the up sweeps with both contact models over the wheel
/// window.
fn contact_panel(r: &PaperResult) -> Panel {
    let phi0 = r.spec.case.phi0;
    let (lo, hi) = r
        .lift_off
        .points
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| {
            (a.min(p.f), b.max(p.f))
        });
    let curve = |sweep: &SweepResult| -> Vec<(f64, f64)> {
        let mut pts: Vec<(f64, f64)> = sweep
            .points
            .iter()
            .filter(|p| p.direction == Some(Direction::Up) && p.f >= lo && p.f <= hi)
            .map(|p| (p.f, p.steady.features.amplitudes()[1] / phi0))
            .collect();
        pts.sort_by(|a, b| a.0.total_cmp(&b.0));
        pts
    };
    let own = r.spec.vehicle.contact;
    let other = other_contact(r);
    // Where the wheel leaves the road: the up sweep's frequencies with the tyre force
    // over the wheel load for part of the period, shaded from curve bottom to top.
    let mut up: Vec<(f64, bool, f64)> = r
        .sweep
        .points
        .iter()
        .filter(|p| p.direction == Some(Direction::Up) && p.f >= lo && p.f <= hi)
        .map(|p| {
            let lost = p.steady.features.contact_lost_fraction > 0.0;
            (p.f, lost, p.steady.features.amplitudes()[1] / phi0)
        })
        .collect();
    up.sort_by(|a, b| a.0.total_cmp(&b.0));
    let (ymin, ymax) = [curve(&r.sweep), curve(&r.lift_off)]
        .iter()
        .flatten()
        .fold((f64::INFINITY, 0.0f64), |(a, b), p| {
            (a.min(p.1), b.max(p.1))
        });
    let mut areas = Vec::new();
    let mut k = 0;
    while k < up.len() {
        if !up[k].1 {
            k += 1;
            continue;
        }
        let first = up[k].0;
        while k + 1 < up.len() && up[k + 1].1 {
            k += 1;
        }
        let last = up[k].0;
        if ymin.is_finite() && ymax > 0.0 {
            areas.push(Area {
                name: "lift-off: F_t > W for part of the period".into(),
                outline: vec![(first, ymin), (last, ymin), (last, ymax), (first, ymax)],
                color: PALETTE[3],
            });
        }
        k += 1;
    }
    let mut panel = Panel::new(
        format!(
            "Wheel lift-off at phi0 = {phi0} m (tyre force at most W = {:.0} N)",
            r.spec.vehicle.wheel_load()
        ),
        Axis::log("frequency f [Hz]"),
        Axis::log("amp(x2)/phi0 [-]"),
        vec![
            Series {
                name: format!("{} contact, up sweep", own.label()),
                points: curve(&r.sweep),
                color: PALETTE[0],
                style: Style::Line,
            },
            Series {
                name: format!("{} contact, up sweep", other.label()),
                points: curve(&r.lift_off),
                color: PALETTE[1],
                style: Style::Line,
            },
        ],
    );
    panel.areas = areas;
    panel
}

/// Header of `claims.csv`: `value` (in `unit`) is the number each verdict is computed
/// from, empty where there is none; `measured` says it in words.
pub const CLAIMS_HEADER: [&str; 6] = ["claim", "verdict", "value", "unit", "measured", "paper"];

/// The figures of the paper study (suffixes of the `--plot` stem), in the order written.
const FIGURES: [&str; 9] = [
    "2_transmission_x1",
    "3_transmission_x2",
    "_lift_off",
    "4_time_x1",
    "5_time_x2",
    "6_strobe_x1v1_skip34",
    "7_strobe_x1v1_skip200",
    "8_strobe_x2v2_skip34",
    "9_strobe_x2v2_skip200",
];

/// The tables of the paper study in `dir` for a vehicle with `contact`, the claims and
/// report last: every file but the figures that [`write_paper`] writes, known before the
/// study runs (so that each can be checked first).
pub fn paper_tables(dir: &Path, contact: Contact) -> Vec<PathBuf> {
    let mut names: Vec<String> = [
        "fig2_3_transmission.csv",
        "fig2_3_jumps.csv",
        "fig4_5_time.csv",
        "fig6_9_strobe.csv",
        "off_grid_strobe.csv",
    ]
    .map(String::from)
    .into();
    names.extend(crate::studies::paper::RESONANCES.map(|name| format!("hysteresis_{name}.csv")));
    names.push(format!(
        "contact_{}_transmission.csv",
        other(contact).label()
    ));
    names.extend(["claims.csv".to_string(), "report.md".to_string()]);
    names.iter().map(|n| dir.join(n)).collect()
}

/// The figures of the paper study as `figures` names them.
pub fn paper_figures(figures: &Figures) -> Vec<PathBuf> {
    FIGURES.iter().map(|name| figures.path(name)).collect()
}

/// What [`write_paper`] wrote.
#[derive(Debug, Clone, PartialEq)]
pub struct PaperFiles {
    /// The report.
    pub report: PathBuf,
    /// The claims table.
    pub claims: PathBuf,
    /// Every file, the report and claims included.
    pub files: Vec<PathBuf>,
}

/// A frequency window `lo-hi Hz` with as many decimals (3 to 6) as it takes for its
/// ends to differ (a narrow window is not printed as `0.642-0.642`); a window of one grid
/// frequency says so.
pub fn window_text(lo: f64, hi: f64) -> String {
    if lo == hi {
        return format!("at {lo:.4} Hz only, one frequency of the grid");
    }
    let mut digits = 3;
    while digits < 6 && format!("{lo:.digits$}") == format!("{hi:.digits$}") {
        digits += 1;
    }
    format!("{lo:.digits$}-{hi:.digits$} Hz")
}

fn fmt_opt(v: Option<usize>) -> String {
    v.map_or("none".into(), |x| x.to_string())
}

/// Writes the study into `dir` (created if missing), its figures as `figures` says
/// (`None`: no figures).
pub fn write_paper(
    dir: &Path,
    r: &PaperResult,
    figures: Option<&Figures>,
    meta: &Provenance,
) -> Result<PaperFiles> {
    super::target::create_folder(dir)?;
    let tables = paper_tables(dir, r.spec.vehicle.contact);
    let [
        transmission,
        jumps,
        time,
        strobe_file,
        off_grid,
        hysteresis_body,
        hysteresis_wheel,
        lift_off,
        claims_path,
        report,
    ] = <[PathBuf; 10]>::try_from(tables).map_err(|t| {
        crate::error::QcarError::Internal(format!("{} paper tables, not 10", t.len()))
    })?;
    let mut files = Vec::new();
    let case = r.spec.case;

    // Figs. 2-3.
    let sweep_file = sweep_csv(&transmission, &r.sweep, meta)?;
    let jumps_file = jumps_csv(&jumps, &r.sweep, &[], meta)?;
    files.push(sweep_file.finish()?);
    files.push(jumps_file.finish()?);
    // Figs. 4-5.
    let mut ts = CsvOut::create(&time, &["t_s", "x1_m", "x2_m"], meta)?;
    for &(t, x1, x2) in &r.series {
        ts.row([fmt_f64(t), fmt_f64(x1), fmt_f64(x2)])?;
    }
    files.push(ts.finish()?);
    // Figs. 6-9 and the off-grid sampling.
    let strobe = std::slice::from_ref(&r.strobe);
    files.push(strobe_csv(&strobe_file, strobe, 0, meta)?.finish()?);
    files.push(strobe_points_csv(&off_grid, &r.off_grid, meta)?.finish()?);
    for (h, path) in r
        .hysteresis
        .iter()
        .zip([&hysteresis_body, &hysteresis_wheel])
    {
        files.push(sweep_csv(path, &h.sweep, meta)?.finish()?);
    }
    // The wheel window with the other contact model (lift-off for the paper's model).
    files.push(sweep_csv(&lift_off, &r.lift_off, meta)?.finish()?);

    if let Some(fig) = figures {
        let forcing = format!("f = {} Hz, phi0 = {} m", case.f, case.phi0);
        for (k, name) in [(0, FIGURES[0]), (1, FIGURES[1])] {
            let p = fig.path(name);
            line_plots(&p, (1000, 650), &[sweep_panel(&r.sweep, k)])?;
            files.push(p);
        }
        let p = fig.path(FIGURES[2]);
        line_plots(&p, (1000, 650), &[contact_panel(r)])?;
        files.push(p);
        for (name, title, label, x2) in [
            (
                FIGURES[3],
                "Fig. 4: body displacement x1(t)",
                "x1 [m]",
                false,
            ),
            (
                FIGURES[4],
                "Fig. 5: wheel displacement x2(t)",
                "x2 [m]",
                true,
            ),
        ] {
            let p = fig.path(name);
            time_plot(
                &p,
                &format!("{title}, {forcing}"),
                label,
                r.series
                    .iter()
                    .map(|s| (s.0, if x2 { s.2 } else { s.1 }))
                    .collect(),
            )?;
            files.push(p);
        }
        for (name, skip, body, number) in [
            (FIGURES[5], 34, true, 6),
            (FIGURES[6], 200, true, 7),
            (FIGURES[7], 34, false, 8),
            (FIGURES[8], 200, false, 9),
        ] {
            let title = format!(
                "Fig. {number}: stroboscopic map ({}), {forcing}, points {skip}..{STROBE_PERIODS}",
                if body { "x1, v1" } else { "x2, v2" }
            );
            let p = fig.path(name);
            projection_plot(&p, &title, strobe, skip, body)?;
            files.push(p);
        }
    }

    let mut claims = CsvOut::create(&claims_path, &CLAIMS_HEADER, meta)?;
    for c in &r.claims {
        let value = if c.value.is_nan() {
            String::new()
        } else {
            crate::output::fmt_f64(c.value)
        };
        claims.row([
            c.id,
            c.verdict.label(),
            &value,
            c.unit,
            &c.measured,
            &c.paper,
        ])?;
    }
    files.push(claims.finish()?);

    // Files in the folder by name, figures put elsewhere by --plot by their path.
    let mut names: Vec<String> = files
        .iter()
        .map(|f| f.strip_prefix(dir).unwrap_or(f).display().to_string())
        .collect();
    names.push("report.md".into());
    write_atomic(&report, report_text(r, &names).as_bytes())?;
    files.push(report.clone());
    Ok(PaperFiles {
        report,
        claims: claims_path,
        files,
    })
}

/// The text of `report.md`.
pub fn report_text(r: &PaperResult, files: &[String]) -> String {
    let v = &r.spec.vehicle;
    let case = r.spec.case;
    let mut t = String::new();
    let params: Vec<String> = VEHICLE_PARAM_NAMES
        .iter()
        .zip(v.values())
        .map(|(n, x)| format!("{n} = {x}"))
        .collect();
    let _ = writeln!(
        t,
        "{REPORT_TITLE}\n\nVehicle: {} (SI units){}. Forcing: phi0 = {} m, strobed at f = {} Hz. \
Classical RK4 on an integer number of steps per forcing period (`N = max(400, ceil(60 f_fast/f))`), \
steady states by convergence of the amplitudes between chunks of periods, in {}. Engine: {}.\n",
        params.join(", "),
        if *v == crate::model::VehicleParams::default() {
            ", the paper's case study"
        } else {
            ""
        },
        case.phi0,
        case.f,
        r.spec.precision.label(),
        r.engine
    );
    let _ = writeln!(
        t,
        "Each verdict is computed from the numbers by the rule in its row; `claims.csv` holds the same table.\n"
    );
    let _ = writeln!(
        t,
        "| claim | the paper | qcar computes | rule | verdict |\n|---|---|---|---|---|"
    );
    for c in &r.claims {
        let _ = writeln!(
            t,
            "| `{}` | {} | {} | {} | **{}** |",
            c.id,
            c.paper,
            c.measured,
            c.rule,
            c.verdict.label()
        );
    }
    let _ = writeln!(
        t,
        "\nSampling off the grid: with a step that does not divide the period (T/h = {}) and samples at \
the step nearest to kT, the samples cycle through phase offsets; period detection then reports period {} \
(`off_grid_strobe.csv`), where the run on the grid has period {}. An integer number of steps per period puts \
every sample exactly at kT.\n",
        crate::studies::paper::OFF_GRID_RATIO,
        fmt_opt(r.off_grid_period),
        fmt_opt(r.strobe.summary.period)
    );
    let _ = writeln!(
        t,
        "## Where hysteresis does appear\n\nUp and down sweeps over each resonance at a range of amplitudes \
(a window is where the two sweeps settle on different attractors):\n"
    );
    for h in &r.hysteresis {
        let scanned = h
            .amplitudes
            .iter()
            .map(|a| format!("{a:.3}"))
            .collect::<Vec<_>>()
            .join(", ");
        match h.onset {
            Some((a, lo, hi)) => {
                let _ = writeln!(
                    t,
                    "- {} resonance ({:.2}-{:.1} Hz, {} log-spaced frequencies): the smallest scanned amplitude with \
coexisting attractors is phi0 = {a:.3} m (window {}){}. Scanned: {scanned} m.",
                    h.name,
                    h.f_range.0,
                    h.f_range.1,
                    h.frequencies,
                    window_text(lo, hi),
                    h.below
                        .map_or(String::new(), |b| format!("; none at phi0 = {b:.3} m"))
                );
            }
            None => {
                let _ = writeln!(
                    t,
                    "- {} resonance ({:.2}-{:.1} Hz, {} log-spaced frequencies): no hysteresis up to phi0 = {:.3} m. \
Scanned: {scanned} m.",
                    h.name,
                    h.f_range.0,
                    h.f_range.1,
                    h.frequencies,
                    h.amplitudes.last().copied().unwrap_or(f64::NAN)
                );
            }
        }
    }
    let _ = writeln!(
        t,
        "\nThese windows are grid estimates: a sweep leaves its branch at a frequency that depends on the \
frequency step. The exact window edges are the fold points of the periodic response curve; continued in \
(f, phi0) from the folds at the scan's onset amplitude, the fold curve of each resonance meets at a cusp, \
the smallest amplitude with hysteresis there:\n"
    );
    for h in &r.hysteresis {
        match &h.exact {
            Some(x) => {
                let _ = writeln!(
                    t,
                    "- {} resonance: cusp at phi0 = {:.6} m, f = {:.6} Hz{}.{}",
                    h.name,
                    x.cusp.1,
                    x.cusp.0,
                    match (x.window_at_onset, h.onset) {
                        (Some((lo, hi)), Some((a, slo, shi))) => format!(
                            "; at phi0 = {a:.3} m the exact window is {lo:.6}-{hi:.6} Hz (the sweeps: {slo:.3}-{shi:.3} Hz)"
                        ),
                        _ => String::new(),
                    },
                    x.windows
                        .iter()
                        .map(|(a, lo, hi)| format!(" At phi0 = {a:.4} m: {lo:.6}-{hi:.6} Hz."))
                        .collect::<String>()
                );
            }
            None => {
                let _ = writeln!(
                    t,
                    "- {} resonance: not located ({}).",
                    h.name,
                    if h.onset.is_some() {
                        "no cusp on the fold curves from the onset amplitude"
                    } else {
                        "the scan found no window to start from"
                    }
                );
            }
        }
    }
    let _ = writeln!(t, "\n## Files\n");
    for f in files {
        let _ = writeln!(t, "- `{f}`");
    }
    t
}
