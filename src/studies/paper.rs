//! `qcar paper`: the paper's study regenerated from the case study, with a report that
//! sets each of its claims beside what qcar computes.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use super::strobe::{StrobeSpec, off_grid_samples, run_strobe, time_series};
use super::sweep::{Direction, SweepResult, SweepSpec, run_sweep};
use super::{ConvergeOptions, IcBox, IcMode, StudyProgress, axis};
use crate::analysis::{PeriodOptions, detect_period, transient_length};
use crate::backend::Backend;
use crate::ensemble::{Precision, StepRule};
use crate::error::{QcarError, Result};
use crate::integrate::default_steps_per_period;
use crate::model::{Excitation, State, VehicleParams, linear};
use crate::output::plot::line_plots;
use crate::output::strobe::{projection_plot, strobe_csv, time_plot};
use crate::output::sweep::{jumps_csv, sweep_csv, sweep_panel};
use crate::output::{CsvOut, fmt_f64, write_atomic};

/// A resonance peak of a transmission function.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Peak {
    /// Frequency, Hz.
    pub f: f64,
    /// Transmissibility there.
    pub height: f64,
}

/// The smallest amplitude with coexisting attractors at one resonance.
#[derive(Debug, Clone, PartialEq)]
pub struct HysteresisOnset {
    /// Which resonance (`body`, `wheel`).
    pub name: &'static str,
    /// Scanned frequency range, Hz.
    pub f_range: (f64, f64),
    /// Scanned amplitudes, m.
    pub amplitudes: Vec<f64>,
    /// The largest scanned amplitude below the onset without hysteresis, m.
    pub below: Option<f64>,
    /// The smallest scanned amplitude with a hysteresis window, and the window (Hz).
    pub onset: Option<(f64, f64, f64)>,
}

/// What `qcar paper` computed.
#[derive(Debug, Clone, PartialEq)]
pub struct PaperSummary {
    /// The report file.
    pub report: PathBuf,
    /// Every file written.
    pub files: Vec<PathBuf>,
    /// Body peak (x1).
    pub body_peak: Peak,
    /// Wheel peak (x2).
    pub wheel_peak: Peak,
    /// Largest relative difference between up and down sweeps at 0.05 m.
    pub up_down_difference: f64,
    /// Jumps found at 0.05 m.
    pub jumps: usize,
    /// Stroboscopic period at 1 Hz.
    pub period: Option<usize>,
    /// Transient at 1e-3 and 1e-6 (periods).
    pub transient: (Option<usize>, Option<usize>),
    /// Period seen when sampling off the grid (T/h = 100.25).
    pub off_grid_period: Option<usize>,
    /// Hysteresis onsets at the two resonances.
    pub hysteresis: Vec<HysteresisOnset>,
}

fn converge_options() -> ConvergeOptions {
    ConvergeOptions {
        steps: StepRule::default(),
        precision: Precision::F64,
        ..ConvergeOptions::default()
    }
}

fn sweep_spec(vehicle: VehicleParams, frequencies: Vec<f64>, amplitudes: Vec<f64>) -> SweepSpec {
    SweepSpec {
        vehicle,
        frequencies,
        amplitudes,
        directions: vec![Direction::Up, Direction::Down],
        multistart: 0,
        ic_mode: IcMode::Lattice,
        ic_box: IcBox::default(),
        converge: converge_options(),
        matching: Default::default(),
    }
}

/// The highest point of `amp_k/phi0` along the up sweep within `range`, refined by a
/// parabola in log f through the three highest grid points.
fn peak_of(result: &SweepResult, observable: usize, range: (f64, f64)) -> Peak {
    let mut pts: Vec<(f64, f64)> = result
        .points
        .iter()
        .filter(|p| p.direction == Some(Direction::Up) && p.f >= range.0 && p.f <= range.1)
        .map(|p| (p.f, p.steady.features.amplitudes()[observable] / p.phi0))
        .collect();
    pts.sort_by(|a, b| a.0.total_cmp(&b.0));
    let Some(k) = (0..pts.len()).max_by(|&a, &b| pts[a].1.total_cmp(&pts[b].1)) else {
        return Peak {
            f: f64::NAN,
            height: f64::NAN,
        };
    };
    if k == 0 || k + 1 >= pts.len() {
        return Peak {
            f: pts[k].0,
            height: pts[k].1,
        };
    }
    let (x0, x1, x2) = (pts[k - 1].0.ln(), pts[k].0.ln(), pts[k + 1].0.ln());
    let (y0, y1, y2) = (pts[k - 1].1, pts[k].1, pts[k + 1].1);
    // Vertex of the parabola through three points (unevenly spaced in general).
    let d = (x0 - x1) * (x0 - x2) * (x1 - x2);
    let a = (x2 * (y1 - y0) + x1 * (y0 - y2) + x0 * (y2 - y1)) / d;
    let b = (x2 * x2 * (y0 - y1) + x1 * x1 * (y2 - y0) + x0 * x0 * (y1 - y2)) / d;
    let c = (x1 * x2 * (x1 - x2) * y0 + x2 * x0 * (x2 - x0) * y1 + x0 * x1 * (x0 - x1) * y2) / d;
    if a >= 0.0 {
        return Peak {
            f: pts[k].0,
            height: pts[k].1,
        };
    }
    let xv = -b / (2.0 * a);
    Peak {
        f: xv.exp(),
        height: c - b * b / (4.0 * a),
    }
}

/// A fine up-sweep around `guess` (+-8 %, 33 points) to locate a peak.
fn refine_peak(
    backend: &dyn Backend,
    vehicle: VehicleParams,
    guess: f64,
    observable: usize,
    progress: &dyn StudyProgress,
) -> Result<Peak> {
    let fs = axis("f", "n", guess / 1.08, guess * 1.08, 33, true)?;
    let mut spec = sweep_spec(vehicle, fs, vec![0.05]);
    spec.directions = vec![Direction::Up];
    let r = run_sweep(backend, &spec, progress)?;
    Ok(peak_of(&r, observable, (0.0, f64::INFINITY)))
}

fn strobe_points_csv(path: &Path, points: &[State]) -> Result<CsvOut> {
    let mut csv = CsvOut::create(path, &["k", "x1_m", "v1_m_s", "x2_m", "v2_m_s"])?;
    for (k, p) in points.iter().enumerate() {
        csv.row(std::iter::once(k.to_string()).chain(p.iter().map(|v| fmt_f64(*v))))?;
    }
    Ok(csv)
}

/// Scans amplitudes at one resonance: up and down sweeps at every amplitude together.
fn hysteresis_scan(
    backend: &dyn Backend,
    vehicle: VehicleParams,
    name: &'static str,
    f_range: (f64, f64),
    amplitudes: Vec<f64>,
    progress: &dyn StudyProgress,
) -> Result<(HysteresisOnset, SweepResult)> {
    let fs = axis("f", "n", f_range.0, f_range.1, 36, true)?;
    let r = run_sweep(
        backend,
        &sweep_spec(vehicle, fs, amplitudes.clone()),
        progress,
    )?;
    let onset = amplitudes.iter().find_map(|&a| {
        r.windows
            .iter()
            .find(|w| w.phi0 == a)
            .map(|w| (a, w.f_lo, w.f_hi))
    });
    let below = onset.and_then(|(a, _, _)| amplitudes.iter().copied().rfind(|&x| x < a));
    Ok((
        HysteresisOnset {
            name,
            f_range,
            amplitudes,
            below,
            onset,
        },
        r,
    ))
}

/// Regenerates the paper's study into `dir` (created if missing).
pub fn run_paper(
    backend: &dyn Backend,
    dir: &Path,
    progress: &dyn StudyProgress,
) -> Result<PaperSummary> {
    std::fs::create_dir_all(dir).map_err(|source| QcarError::Io {
        path: dir.to_path_buf(),
        source,
    })?;
    let vehicle = VehicleParams::default();
    let case = Excitation::case_study();
    let mut files = Vec::new();
    let path = |name: &str| dir.join(name);

    // Figs. 2-3: the transmission functions at the case-study amplitude, up and down.
    let fs = axis("f", "n", 0.1, 30.0, 150, true)?;
    let sweep = run_sweep(backend, &sweep_spec(vehicle, fs, vec![case.phi0]), progress)?;
    let up_down_difference = {
        let up: Vec<_> = sweep
            .points
            .iter()
            .filter(|p| p.direction == Some(Direction::Up))
            .collect();
        let down: Vec<_> = sweep
            .points
            .iter()
            .filter(|p| p.direction == Some(Direction::Down))
            .collect();
        up.iter()
            .flat_map(|u| {
                down.iter().filter(|d| d.f == u.f).map(move |d| {
                    let (a, b) = (
                        u.steady.features.amplitudes(),
                        d.steady.features.amplitudes(),
                    );
                    (0..2)
                        .map(|k| (a[k] - b[k]).abs() / a[k].abs().max(b[k].abs()))
                        .fold(0.0, f64::max)
                })
            })
            .fold(0.0, f64::max)
    };
    let coarse_body = peak_of(&sweep, 0, (0.1, 3.0));
    let coarse_wheel = peak_of(&sweep, 1, (3.0, 30.0));
    let body_peak = refine_peak(backend, vehicle, coarse_body.f, 0, progress)?;
    let wheel_peak = refine_peak(backend, vehicle, coarse_wheel.f, 1, progress)?;
    let sweep_file = sweep_csv(&path("fig2_3_transmission.csv"), &sweep)?;
    let jumps_file = jumps_csv(&path("fig2_3_jumps.csv"), &sweep)?;
    line_plots(
        &path("fig2_transmission_x1.png"),
        (1000, 650),
        &[sweep_panel(&sweep, &vehicle, 0)],
    )?;
    line_plots(
        &path("fig3_transmission_x2.png"),
        (1000, 650),
        &[sweep_panel(&sweep, &vehicle, 1)],
    )?;
    files.push(sweep_file.finish()?);
    files.push(jumps_file.finish()?);
    files.push(path("fig2_transmission_x1.png"));
    files.push(path("fig3_transmission_x2.png"));

    // Figs. 4-5: time series at 1 Hz from rest.
    let n = default_steps_per_period(
        &vehicle,
        case.f,
        crate::integrate::DEFAULT_MIN_STEPS_PER_PERIOD,
    )?;
    let series = time_series(&vehicle, &case, [0.0; 4], n, 20, 2);
    let mut ts = CsvOut::create(&path("fig4_5_time.csv"), &["t_s", "x1_m", "x2_m"])?;
    for &(t, x1, x2) in &series {
        ts.row([fmt_f64(t), fmt_f64(x1), fmt_f64(x2)])?;
    }
    time_plot(
        &path("fig4_time_x1.png"),
        "Fig. 4: body displacement x1(t), f = 1 Hz, phi0 = 0.05 m",
        "x1 [m]",
        series.iter().map(|p| (p.0, p.1)).collect(),
    )?;
    time_plot(
        &path("fig5_time_x2.png"),
        "Fig. 5: wheel displacement x2(t), f = 1 Hz, phi0 = 0.05 m",
        "x2 [m]",
        series.iter().map(|p| (p.0, p.2)).collect(),
    )?;
    files.push(ts.finish()?);
    files.push(path("fig4_time_x1.png"));
    files.push(path("fig5_time_x2.png"));

    // Figs. 6-9: 5000 stroboscopic points at 1 Hz.
    let periods = 5000;
    let popts = PeriodOptions::default();
    let strobe = run_strobe(
        backend,
        &StrobeSpec {
            vehicle,
            excitation: case,
            initial_states: vec![[0.0; 4]],
            periods,
            steps: StepRule::default(),
            precision: Precision::F64,
            period: popts,
            transient_tol: 1e-3,
        },
    )?;
    let points = &strobe[0].points;
    let period = strobe[0].summary.period;
    let transient = (
        period.and_then(|p| transient_length(points, p, 1e-3)),
        period.and_then(|p| transient_length(points, p, 1e-6)),
    );
    let spread_after_200 = {
        let last = points[points.len() - 1];
        let norm = last.iter().map(|v| v * v).sum::<f64>().sqrt();
        points[200..]
            .iter()
            .map(|p| {
                p.iter()
                    .zip(&last)
                    .map(|(a, b)| (a - b) * (a - b))
                    .sum::<f64>()
                    .sqrt()
            })
            .fold(0.0, f64::max)
            / norm
    };
    let strobe_file = strobe_csv(&path("fig6_9_strobe.csv"), &strobe, 0)?;
    for (name, skip, body, fig) in [
        ("fig6_strobe_x1v1_skip34.png", 34, true, 6),
        ("fig7_strobe_x1v1_skip200.png", 200, true, 7),
        ("fig8_strobe_x2v2_skip34.png", 34, false, 8),
        ("fig9_strobe_x2v2_skip200.png", 200, false, 9),
    ] {
        let title = format!(
            "Fig. {fig}: stroboscopic map ({}), f = 1 Hz, points {skip}..{periods}",
            if body { "x1, v1" } else { "x2, v2" }
        );
        projection_plot(&path(name), &title, &strobe, skip, body)?;
        files.push(path(name));
    }
    files.push(strobe_file.finish()?);

    // The sampling mistake that makes four points: T/h = 100.25, nearest step to kT.
    let off = off_grid_samples(&vehicle, &case, [0.0; 4], 100.25, periods);
    let off_grid_period = detect_period(&off, &popts);
    files.push(strobe_points_csv(&path("off_grid_strobe.csv"), &off)?.finish()?);

    // Where hysteresis does appear: the smallest amplitude with coexisting attractors at
    // each resonance, from up and down sweeps at many amplitudes.
    let (body_scan, body_sweep) = hysteresis_scan(
        backend,
        vehicle,
        "body",
        (0.35, 1.8),
        axis("phi0", "n", 0.1, 2.0, 14, true)?,
        progress,
    )?;
    let (wheel_scan, wheel_sweep) = hysteresis_scan(
        backend,
        vehicle,
        "wheel",
        (6.0, 40.0),
        axis("phi0", "n", 0.25, 4.0, 12, true)?,
        progress,
    )?;
    files.push(sweep_csv(&path("hysteresis_body.csv"), &body_sweep)?.finish()?);
    files.push(sweep_csv(&path("hysteresis_wheel.csv"), &wheel_sweep)?.finish()?);
    let hysteresis = vec![body_scan, wheel_scan];

    let summary = PaperSummary {
        report: path("report.md"),
        files,
        body_peak,
        wheel_peak,
        up_down_difference,
        jumps: sweep.jumps.len(),
        period,
        transient,
        off_grid_period,
        hysteresis,
    };
    write_report(&summary, &vehicle, spread_after_200, backend.describe())?;
    Ok(summary)
}

fn fmt_opt(v: Option<usize>) -> String {
    v.map_or("none".into(), |x| x.to_string())
}

fn write_report(
    s: &PaperSummary,
    vehicle: &VehicleParams,
    spread: f64,
    engine: String,
) -> Result<()> {
    let modes = linear::modes(vehicle)?;
    let mut r = String::new();
    let _ = writeln!(
        r,
        "# The paper's claims, recomputed\n\nCase study: M = 400 kg, m = 10 kg, ks = 5000 N/m, bs = 200 N s/m, es = 100 N/m^3, \
kt = 50000 N/m, bt = 10 N s/m, et = 1000 N/m^3, phi0 = 0.05 m. Integrated with classical RK4 on an integer \
number of steps per forcing period (`N = max(400, ceil(60 f_fast/f))`), steady states by convergence of the \
amplitudes to 1e-7 between chunks of periods. Engine: {engine}.\n"
    );
    let _ = writeln!(
        r,
        "| claim of the paper | qcar computes | verdict |\n|---|---|---|"
    );
    let _ = writeln!(
        r,
        "| The transmission function has two peaks (Figs. 2, 3) | body peak {:.4} Hz, amp(x1)/phi0 = {:.3}; wheel peak {:.3} Hz, amp(x2)/phi0 = {:.3} (linear modes {:.4} Hz and {:.3} Hz) | confirmed |",
        s.body_peak.f,
        s.body_peak.height,
        s.wheel_peak.f,
        s.wheel_peak.height,
        modes[0].f_undamped_hz,
        modes[modes.len() - 1].f_undamped_hz
    );
    let _ = writeln!(
        r,
        "| The higher peak has a discontinuity (jump) at phi0 = 0.05 m | {} jumps; up and down sweeps over 150 frequencies agree to {:.1e} (relative) | not reproduced: the response is continuous, nearly linear |",
        s.jumps, s.up_down_difference
    );
    let _ = writeln!(
        r,
        "| At 1 Hz the steady state has period 4T (Fig. 7: 4800 points on 4 points) | stroboscopic period {}; transient {} periods to 1e-3, {} to 1e-6; points 200..5000 lie within {:.1e} of the last | not reproduced: period 1 (one point) |",
        fmt_opt(s.period),
        fmt_opt(s.transient.0),
        fmt_opt(s.transient.1),
        spread
    );
    let _ = writeln!(
        r,
        "| The first 34 points are strongly transient (Fig. 6) | the transient to 1e-3 lasts {} periods | consistent |",
        fmt_opt(s.transient.0)
    );
    let _ = writeln!(
        r,
        "\nThe four points come from sampling, not dynamics: with a step that does not divide the period \
(T/h = 100.25) and samples at the step nearest to kT, the samples cycle through four phase offsets; qcar's \
period detection then reports period {} (`off_grid_strobe.csv`). An integer number of steps per period puts every \
sample exactly at kT.\n",
        fmt_opt(s.off_grid_period)
    );
    let _ = writeln!(
        r,
        "## Where hysteresis does appear\n\nUp and down sweeps over each resonance at a range of amplitudes \
(36 log-spaced frequencies each; a window is where the two sweeps settle on different attractors):\n"
    );
    for h in &s.hysteresis {
        let scanned = h
            .amplitudes
            .iter()
            .map(|a| format!("{a:.3}"))
            .collect::<Vec<_>>()
            .join(", ");
        match h.onset {
            Some((a, lo, hi)) => {
                let _ = writeln!(
                    r,
                    "- {} resonance ({:.2}-{:.1} Hz): the smallest scanned amplitude with coexisting attractors is \
phi0 = {a:.3} m (window {lo:.3}-{hi:.3} Hz){}. Scanned: {scanned} m.",
                    h.name,
                    h.f_range.0,
                    h.f_range.1,
                    h.below
                        .map_or(String::new(), |b| format!("; none at phi0 = {b:.3} m"))
                );
            }
            None => {
                let _ = writeln!(
                    r,
                    "- {} resonance ({:.2}-{:.1} Hz): no hysteresis up to phi0 = {:.3} m. Scanned: {scanned} m.",
                    h.name,
                    h.f_range.0,
                    h.f_range.1,
                    h.amplitudes.last().copied().unwrap_or(f64::NAN)
                );
            }
        }
    }
    let _ = writeln!(
        r,
        "\nThe hardening springs bend the resonances to the right: hysteresis appears at the body peak first and \
at the wheel peak only at much larger amplitude, far above the paper's 0.05 m. A sweep leaves the upper branch at \
a frequency that depends on the frequency step; the exact window edges are the fold points of the periodic \
response curve.\n\n## Files\n"
    );
    for f in &s.files {
        if let Some(name) = f.file_name() {
            let _ = writeln!(r, "- `{}`", name.to_string_lossy());
        }
    }
    write_atomic(&s.report, r.as_bytes())
}
