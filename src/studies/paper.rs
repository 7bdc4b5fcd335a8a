//! `qcar paper`: the paper's study regenerated for a vehicle (the case study by default),
//! with each of the paper's claims checked against the numbers: a computed verdict with
//! its rule stated. Returns a [`PaperResult`]; `output::paper` writes its figures, CSVs
//! and report.

use super::continuation::{Branch, ContinuationSpec, EventKind, Parameter, continue_branch};
use super::folds::{FoldSpec, fold_curves};
use super::orbit::{Orbit, OrbitSpec, find_orbit};
use super::strobe::{StrobeMember, StrobeSpec, off_grid_samples, run_strobe, time_series};
use super::sweep::{Direction, SweepResult, SweepSpec, run_sweep};
use super::{AttractorMapper, ConvergeOptions, IcBox, IcMode, StudyProgress};
use crate::analysis::{PeriodOptions, detect_period, transient_length};
use crate::backend::Backend;
use crate::ensemble::{Precision, StepRule, axis};
use crate::error::Result;
use crate::integrate::{DEFAULT_MIN_STEPS_PER_PERIOD, default_steps_per_period};
use crate::model::linear::{self, Mode};
use crate::model::{Contact, Excitation, State, VehicleParams, state_norm};

/// What to regenerate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PaperSpec {
    /// The vehicle (the paper's case study by default).
    pub vehicle: VehicleParams,
    /// The case-study forcing: `phi0 = 0.05 m` and the strobed `f = 1 Hz`.
    pub case: Excitation,
    /// Precision of every run.
    pub precision: Precision,
}

impl Default for PaperSpec {
    fn default() -> Self {
        PaperSpec {
            vehicle: VehicleParams::default(),
            case: Excitation::case_study(),
            precision: Precision::F64,
        }
    }
}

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
    /// Frequencies per sweep.
    pub frequencies: usize,
    /// Scanned amplitudes, m.
    pub amplitudes: Vec<f64>,
    /// The largest scanned amplitude below the onset, m (no hysteresis there).
    pub below: Option<f64>,
    /// The smallest scanned amplitude with a hysteresis window, and the window (Hz).
    pub onset: Option<(f64, f64, f64)>,
    /// The sweeps.
    pub sweep: SweepResult,
    /// The exact onset, from the fold curves: `None` where the scan found no window to
    /// start them from, or they found no cusp.
    pub exact: Option<ExactOnset>,
}

/// Where hysteresis exactly begins at one resonance.
#[derive(Debug, Clone, PartialEq)]
pub struct ExactOnset {
    /// The cusp of the resonance's fold curve: `(f Hz, phi0 m)`.
    pub cusp: (f64, f64),
    /// The exact window (its two folds, Hz) at the scan's onset amplitude, to compare with
    /// the sweeps' window there.
    pub window_at_onset: Option<(f64, f64)>,
    /// Exact windows `(phi0 m, f_lo Hz, f_hi Hz)` at 1.25, 1.5 and 2 times the cusp
    /// amplitude (those within the scanned amplitudes).
    pub windows: Vec<(f64, f64, f64)>,
}

/// The verdict on one claim.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Verdict {
    /// The numbers support the claim.
    Confirmed,
    /// The numbers support part of it.
    Partly,
    /// The numbers contradict it.
    NotReproduced,
}

impl Verdict {
    /// `confirmed`, `partly` or `not reproduced`.
    pub fn label(&self) -> &'static str {
        match self {
            Verdict::Confirmed => "confirmed",
            Verdict::Partly => "partly",
            Verdict::NotReproduced => "not reproduced",
        }
    }
}

/// One claim of the paper and what the run found.
#[derive(Debug, Clone, PartialEq)]
pub struct Claim {
    /// Stable id (`two_peaks`, `jump_at_upper_peak`, `period_4t_at_1hz`,
    /// `transient_34_periods`).
    pub id: &'static str,
    /// What the paper says.
    pub paper: String,
    /// What qcar measured, with the numbers.
    pub measured: String,
    /// The number the verdict is computed from (NaN where there is none: no period, no
    /// cusp located), in `unit`.
    pub value: f64,
    /// Its unit: `peaks`, `jumps`, `periods`, `m`, `N`.
    pub unit: &'static str,
    /// The rule that turns the numbers into the verdict, with its thresholds.
    pub rule: String,
    /// The verdict.
    pub verdict: Verdict,
}

/// Everything `qcar paper` computed.
#[derive(Debug, Clone, PartialEq)]
pub struct PaperResult {
    /// What was run.
    pub spec: PaperSpec,
    /// The engine that ran it.
    pub engine: String,
    /// Linear modes of the vehicle, slowest first.
    pub modes: Vec<Mode>,
    /// Figs. 2-3: sweeps up and down at the case amplitude.
    pub sweep: SweepResult,
    /// Body peak (x1), refined.
    pub body_peak: Peak,
    /// Wheel peak (x2), refined.
    pub wheel_peak: Peak,
    /// Largest relative difference of x1, x2 amplitudes between the up and down sweeps.
    pub up_down_difference: f64,
    /// Figs. 4-5: `(t s, x1 m, x2 m)` from rest at the case forcing.
    pub series: Vec<(f64, f64, f64)>,
    /// Figs. 6-9: the stroboscopic map from rest.
    pub strobe: StrobeMember,
    /// The periodic orbit the strobed run settles on, by Newton shooting from its last
    /// point, with its Floquet multipliers; `None` where Newton failed.
    pub case_orbit: Option<Orbit>,
    /// Transient to 1e-3 and to 1e-6, periods.
    pub transient: (Option<usize>, Option<usize>),
    /// Largest distance of points 200.. to the last point, relative to its norm.
    pub spread_after_200: f64,
    /// The off-grid sampling of the same run (`T/h = 100.25`, nearest step to `kT`).
    pub off_grid: Vec<State>,
    /// The period period detection reports for those samples.
    pub off_grid_period: Option<usize>,
    /// Where hysteresis appears at the body and wheel resonances.
    pub hysteresis: Vec<HysteresisOnset>,
    /// The sweeps up and down at the case amplitude over the wheel window with the other
    /// contact model than the vehicle's (unilateral for the paper's smooth model): what
    /// lift-off does to the upper peak (docs/model.md, "Wheel lift-off").
    pub lift_off: SweepResult,
    /// The claims with their verdicts.
    pub claims: Vec<Claim>,
}

/// The resonances whose hysteresis onsets the study scans, by name.
pub const RESONANCES: [&str; 2] = ["body", "wheel"];

/// Frequencies of the transmission function (Figs. 2-3).
pub const SWEEP_FREQUENCIES: usize = 150;
/// Stroboscopic points of Figs. 6-9.
pub const STROBE_PERIODS: u64 = 5000;
/// Frequencies of the sweep with the other contact model, over the wheel window.
pub const LIFT_OFF_FREQUENCIES: usize = 60;
/// Steps per forcing period of the off-grid sampling.
pub const OFF_GRID_RATIO: f64 = 100.25;

fn sweep_spec(
    vehicle: VehicleParams,
    frequencies: Vec<f64>,
    amplitudes: Vec<f64>,
    precision: Precision,
) -> SweepSpec {
    SweepSpec {
        vehicle,
        frequencies,
        amplitudes,
        directions: vec![Direction::Up, Direction::Down],
        multistart: 0,
        ic_mode: IcMode::Lattice,
        ic_box: IcBox::default(),
        mapper: AttractorMapper {
            converge: ConvergeOptions {
                steps: StepRule::default(),
                precision,
                ..ConvergeOptions::default()
            },
            matching: Default::default(),
        },
    }
}

/// The points `(f, amp_k/phi0)` of the up sweep within `range`, by frequency.
fn up_curve(result: &SweepResult, observable: usize, range: (f64, f64)) -> Vec<(f64, f64)> {
    let mut pts: Vec<(f64, f64)> = result
        .points
        .iter()
        .filter(|p| p.direction == Some(Direction::Up) && p.f >= range.0 && p.f <= range.1)
        .map(|p| (p.f, p.steady.features.amplitudes()[observable] / p.phi0))
        .collect();
    pts.sort_by(|a, b| a.0.total_cmp(&b.0));
    pts
}

/// The highest point of `amp_k/phi0` along the up sweep within `range`, refined by a
/// parabola in log f through the three highest grid points.
fn peak_of(result: &SweepResult, observable: usize, range: (f64, f64)) -> Peak {
    let pts = up_curve(result, observable, range);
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

/// Whether the up sweep's `amp_k/phi0` has an interior maximum in `range` that stands
/// [`PEAK_PROMINENCE`] above both ends of the range: a resonance peak.
fn has_peak(result: &SweepResult, observable: usize, range: (f64, f64)) -> bool {
    let pts = up_curve(result, observable, range);
    let Some(k) = (0..pts.len()).max_by(|&a, &b| pts[a].1.total_cmp(&pts[b].1)) else {
        return false;
    };
    let (first, last) = (pts[0].1, pts[pts.len() - 1].1);
    k > 0 && k + 1 < pts.len() && pts[k].1 >= PEAK_PROMINENCE * first.max(last)
}

/// How far a peak must rise above both ends of its window.
pub const PEAK_PROMINENCE: f64 = 1.1;
/// A resonance's window: frequencies within this factor of the linear mode.
pub const MODE_WINDOW: f64 = 2.0;
/// The transient the paper reports (Fig. 6), periods, and the relative margins of the
/// verdicts `confirmed` and `partly`.
pub const PAPER_TRANSIENT: f64 = 34.0;
const TRANSIENT_CONFIRMED: f64 = 0.25;

/// A fine up-sweep around `guess` (+-8 %, 33 points) to locate a peak.
fn refine_peak(
    backend: &dyn Backend,
    spec: &PaperSpec,
    guess: f64,
    observable: usize,
    progress: &dyn StudyProgress,
) -> Result<Peak> {
    let fs = axis("f", "n", guess / 1.08, guess * 1.08, 33, true)?;
    let mut sweep = sweep_spec(spec.vehicle, fs, vec![spec.case.phi0], spec.precision);
    sweep.directions = vec![Direction::Up];
    let r = run_sweep(backend, &sweep, progress)?;
    Ok(peak_of(&r, observable, (0.0, f64::INFINITY)))
}

/// Scans amplitudes at one resonance: up and down sweeps at every amplitude together.
fn hysteresis_scan(
    backend: &dyn Backend,
    spec: &PaperSpec,
    name: &'static str,
    f_range: (f64, f64),
    amplitudes: Vec<f64>,
    progress: &dyn StudyProgress,
) -> Result<HysteresisOnset> {
    let frequencies = 36;
    let fs = axis("f", "n", f_range.0, f_range.1, frequencies, true)?;
    let sweep = run_sweep(
        backend,
        &sweep_spec(spec.vehicle, fs, amplitudes.clone(), spec.precision),
        progress,
    )?;
    let onset = amplitudes.iter().find_map(|&a| {
        sweep
            .windows
            .iter()
            .find(|w| w.phi0 == a)
            .map(|w| (a, w.f_lo, w.f_hi))
    });
    let below = onset.and_then(|(a, _, _)| amplitudes.iter().copied().rfind(|&x| x < a));
    let exact = match onset {
        Some((a, _, _)) => exact_onset(
            spec,
            f_range,
            amplitudes[0],
            a,
            amplitudes.last().copied().unwrap_or(a),
        )?,
        None => None,
    };
    Ok(HysteresisOnset {
        name,
        f_range,
        frequencies,
        amplitudes,
        below,
        onset,
        sweep,
        exact,
    })
}

/// The fold curves of one resonance from the folds at the scan's onset amplitude `onset`
/// down to `phi0_min`: their lowest cusp, and the exact window at `onset`.
fn exact_onset(
    spec: &PaperSpec,
    f_range: (f64, f64),
    phi0_min: f64,
    onset: f64,
    phi0_max: f64,
) -> Result<Option<ExactOnset>> {
    // A vehicle whose branch cannot be continued still gets the rest of the study.
    let Ok(folds) = fold_curves(&FoldSpec {
        vehicle: spec.vehicle,
        f_range,
        // Curves stop at the lower edge: far below, so that no cusp is cut off.
        phi0_range: (phi0_min.min(onset) * 1e-3, onset),
        max_points: 2000,
    }) else {
        return Ok(None);
    };
    let cusp = folds
        .curves
        .iter()
        .flat_map(|c| c.cusps.iter())
        .map(|p| (p.excitation.f, p.excitation.phi0))
        .min_by(|a, b| a.1.total_cmp(&b.1));
    let Some(cusp) = cusp else {
        return Ok(None);
    };
    let window_at_onset = window_of(&folds.start);
    // Windows above the cusp, as far as the scan went.
    let windows = [1.25, 1.5, 2.0]
        .iter()
        .map(|r| r * cusp.1)
        .filter(|&a| a <= phi0_max)
        .filter_map(|a| exact_window(spec, f_range, a).map(|(lo, hi)| (a, lo, hi)))
        .collect();
    Ok(Some(ExactOnset {
        cusp,
        window_at_onset,
        windows,
    }))
}

/// The widest window of a branch: its lowest and highest folds, Hz.
fn window_of(branch: &Branch) -> Option<(f64, f64)> {
    let mut edges: Vec<f64> = branch
        .events
        .iter()
        .filter(|e| e.kind == EventKind::Fold && branch.spec.in_range(e.value()))
        .map(|e| e.point.excitation.f)
        .collect();
    edges.sort_by(f64::total_cmp);
    match edges.as_slice() {
        [lo, .., hi] => Some((*lo, *hi)),
        _ => None,
    }
}

/// The exact window at amplitude `phi0` (m) within `f_range`: the folds of the period-1
/// branch continued in f.
fn exact_window(spec: &PaperSpec, f_range: (f64, f64), phi0: f64) -> Option<(f64, f64)> {
    let branch = continue_branch(&ContinuationSpec {
        vehicle: spec.vehicle,
        parameter: Parameter::Frequency { phi0 },
        range: f_range,
        max_points: 20_000,
        ..ContinuationSpec::default()
    })
    .ok()?;
    window_of(&branch)
}

/// Members the study settles, for a progress bar: sweeps, peak refinements and the
/// hysteresis scans.
pub fn settled_members() -> u64 {
    (2 * SWEEP_FREQUENCIES * 2 + 2 * LIFT_OFF_FREQUENCIES * 2 + 2 * 33 * 2 + 2 * 36 * 2 * (14 + 12))
        as u64
}

/// Figs. 2-3 and the peaks: the transmission sweep, the largest up/down difference, and
/// the peaks refined at both resonances.
struct Transmission {
    sweep: SweepResult,
    up_down_difference: f64,
    body_peak: Peak,
    wheel_peak: Peak,
}

fn transmission_part(
    backend: &dyn Backend,
    spec: &PaperSpec,
    fs: Vec<f64>,
    (body_window, wheel_window): ((f64, f64), (f64, f64)),
    progress: &dyn StudyProgress,
) -> Result<Transmission> {
    let sweep = run_sweep(
        backend,
        &sweep_spec(spec.vehicle, fs, vec![spec.case.phi0], spec.precision),
        progress,
    )?;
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
    let coarse_body = peak_of(&sweep, 0, body_window);
    let coarse_wheel = peak_of(&sweep, 1, wheel_window);
    let (body_peak, wheel_peak) = rayon::join(
        || refine_peak(backend, spec, coarse_body.f, 0, progress),
        || refine_peak(backend, spec, coarse_wheel.f, 1, progress),
    );
    Ok(Transmission {
        sweep,
        up_down_difference,
        body_peak: body_peak?,
        wheel_peak: wheel_peak?,
    })
}

/// Figs. 4-9 and the orbit: time series from rest, 5000 stroboscopic points, the orbit
/// they settle on, and the sampling mistake that makes four points.
struct StrobePart {
    series: Vec<(f64, f64, f64)>,
    strobe: StrobeMember,
    case_orbit: Option<Orbit>,
    transient: (Option<usize>, Option<usize>),
    spread_after_200: f64,
    off_grid: Vec<State>,
    off_grid_period: Option<usize>,
}

fn strobe_part(backend: &dyn Backend, spec: &PaperSpec) -> Result<StrobePart> {
    let (vehicle, case) = (spec.vehicle, spec.case);
    // Figs. 4-5: time series from rest.
    let n = default_steps_per_period(&vehicle, case.f, DEFAULT_MIN_STEPS_PER_PERIOD)?;
    let series = time_series(&vehicle, &case, [0.0; 4], n, 20, 2);

    // Figs. 6-9: 5000 stroboscopic points.
    let popts = PeriodOptions::default();
    let strobe = run_strobe(
        backend,
        &StrobeSpec {
            vehicle,
            excitation: case,
            initial_states: vec![[0.0; 4]],
            periods: STROBE_PERIODS,
            steps: StepRule::default(),
            precision: spec.precision,
            period: PeriodOptions {
                tol: spec.precision.period_tolerance(),
                ..popts
            },
            transient_tol: 1e-3,
        },
    )?
    .remove(0);
    let points = &strobe.points;
    let period = strobe.summary.period;
    let transient = (
        period.and_then(|p| transient_length(points, p, 1e-3)),
        period.and_then(|p| transient_length(points, p, 1e-6)),
    );
    let spread_after_200 = match points.last() {
        Some(last) if points.len() > 200 => {
            let norm = state_norm(last);
            points[200..]
                .iter()
                .map(|p| {
                    p.iter()
                        .zip(last)
                        .map(|(a, b)| (a - b) * (a - b))
                        .sum::<f64>()
                        .sqrt()
                })
                .fold(0.0, f64::max)
                / norm
        }
        _ => f64::NAN,
    };

    // The orbit it settles on, exactly, and its stability.
    let case_orbit = points.last().and_then(|&y0| {
        find_orbit(&OrbitSpec {
            vehicle,
            excitation: case,
            period: period.unwrap_or(1),
            y0: Some(y0),
            steps_per_period: None,
        })
        .ok()
    });

    // The sampling mistake that makes four points: T/h = 100.25, nearest step to kT.
    let off_grid = off_grid_samples(&vehicle, &case, [0.0; 4], OFF_GRID_RATIO, STROBE_PERIODS);
    let off_grid_period = detect_period(&off_grid, &popts);
    Ok(StrobePart {
        series,
        strobe,
        case_orbit,
        transient,
        spread_after_200,
        off_grid,
        off_grid_period,
    })
}

/// Runs the paper's study.
pub fn run_paper(
    backend: &dyn Backend,
    spec: &PaperSpec,
    progress: &dyn StudyProgress,
) -> Result<PaperResult> {
    spec.vehicle.validate()?;
    // The amplitude's own bound first: it is the stricter one (> 0, not >= 0).
    super::positive_amplitude("phi0", spec.case.phi0)?;
    spec.case.validate()?;
    let vehicle = spec.vehicle;
    let case = spec.case;
    let modes = linear::modes(&vehicle)?;
    let f_body = modes[0].f_undamped_hz;
    let f_wheel = modes[modes.len() - 1].f_undamped_hz;

    // Figs. 2-3: the transmission functions at the case-study amplitude, up and down,
    // from a fifth of the body mode to 2.5 times the wheel mode (0.1..30 Hz for the case
    // study).
    let fs = axis(
        "f",
        "n",
        0.19 * f_body,
        2.54 * f_wheel,
        SWEEP_FREQUENCIES,
        true,
    )?;
    let body_window = (f_body / MODE_WINDOW, f_body * MODE_WINDOW);
    let wheel_window = (f_wheel / MODE_WINDOW, f_wheel * MODE_WINDOW);
    let body_amplitudes = axis("phi0", "n", 0.1, 2.0, 14, true)?;
    let wheel_amplitudes = axis("phi0", "n", 0.25, 4.0, 12, true)?;
    let lift_off_axis = axis(
        "f",
        "n",
        wheel_window.0,
        wheel_window.1,
        LIFT_OFF_FREQUENCIES,
        true,
    )?;
    // The study's parts are independent (each deterministic, so the result is the same
    // whichever runs first): they run side by side, since most of them are sequential
    // continuation sweeps or single members that hold one core each.
    let ((transmission, strobe_part), (hysteresis, lift_off)) = rayon::join(
        || {
            rayon::join(
                || transmission_part(backend, spec, fs, (body_window, wheel_window), progress),
                || strobe_part(backend, spec),
            )
        },
        || {
            rayon::join(
                || -> Result<Vec<HysteresisOnset>> {
                    // Where hysteresis does appear: the smallest amplitude with coexisting
                    // attractors at each resonance (0.35..1.8 Hz and 6..40 Hz for the case
                    // study).
                    let (body, wheel) = rayon::join(
                        || {
                            hysteresis_scan(
                                backend,
                                spec,
                                RESONANCES[0],
                                (0.65 * f_body, 3.35 * f_body),
                                body_amplitudes,
                                progress,
                            )
                        },
                        || {
                            hysteresis_scan(
                                backend,
                                spec,
                                RESONANCES[1],
                                (0.51 * f_wheel, 3.39 * f_wheel),
                                wheel_amplitudes,
                                progress,
                            )
                        },
                    );
                    Ok(vec![body?, wheel?])
                },
                || {
                    // Lift-off: the other contact model over the wheel window, where the
                    // smooth model's tyre force exceeds the wheel load at the paper's
                    // amplitude.
                    let other = VehicleParams {
                        contact: match vehicle.contact {
                            Contact::Smooth => Contact::Unilateral,
                            Contact::Unilateral => Contact::Smooth,
                        },
                        ..vehicle
                    };
                    run_sweep(
                        backend,
                        &sweep_spec(other, lift_off_axis, vec![case.phi0], spec.precision),
                        progress,
                    )
                },
            )
        },
    );
    let Transmission {
        sweep,
        up_down_difference,
        body_peak,
        wheel_peak,
    } = transmission?;
    let StrobePart {
        series,
        strobe,
        case_orbit,
        transient,
        spread_after_200,
        off_grid,
        off_grid_period,
    } = strobe_part?;
    let (hysteresis, lift_off) = (hysteresis?, lift_off?);

    let mut result = PaperResult {
        spec: *spec,
        engine: backend.describe(),
        modes,
        sweep,
        body_peak,
        wheel_peak,
        up_down_difference,
        series,
        strobe,
        case_orbit,
        transient,
        spread_after_200,
        off_grid,
        off_grid_period,
        hysteresis,
        lift_off,
        claims: Vec::new(),
    };
    result.claims = claims(&result, body_window, wheel_window);
    Ok(result)
}

fn fmt_opt(v: Option<usize>) -> String {
    v.map_or("none".into(), |x| x.to_string())
}

/// The verdicts, from the numbers.
fn claims(r: &PaperResult, body_window: (f64, f64), wheel_window: (f64, f64)) -> Vec<Claim> {
    let phi0 = r.spec.case.phi0;
    let (f_body, f_wheel) = (
        r.modes[0].f_undamped_hz,
        r.modes[r.modes.len() - 1].f_undamped_hz,
    );
    let body = has_peak(&r.sweep, 0, body_window);
    let wheel = has_peak(&r.sweep, 1, wheel_window);
    let two_peaks = Claim {
        id: "two_peaks",
        paper: "the transmission function has two peaks, body and wheel (Figs. 2, 3)".into(),
        measured: format!(
            "body peak {} ({:.4} Hz, amp(x1)/phi0 = {:.3}); wheel peak {} ({:.3} Hz, amp(x2)/phi0 = {:.3}); linear modes {:.4} Hz and {:.3} Hz",
            if body { "found" } else { "not found" },
            r.body_peak.f,
            r.body_peak.height,
            if wheel { "found" } else { "not found" },
            r.wheel_peak.f,
            r.wheel_peak.height,
            f_body,
            f_wheel
        ),
        value: f64::from(u8::from(body) + u8::from(wheel)),
        unit: "peaks",
        rule: format!(
            "a peak is an interior maximum of the up sweep's transmissibility within a factor {MODE_WINDOW} of its linear mode, {PEAK_PROMINENCE} times above both ends of that window; confirmed with both peaks, partly with one"
        ),
        verdict: match (body, wheel) {
            (true, true) => Verdict::Confirmed,
            (false, false) => Verdict::NotReproduced,
            _ => Verdict::Partly,
        },
    };

    let in_window = |f: f64| f >= wheel_window.0 && f <= wheel_window.1;
    let jumps_at_wheel = r
        .sweep
        .jumps
        .iter()
        .filter(|j| in_window(j.f_from) || in_window(j.f_to))
        .count();
    let jumps = r.sweep.jumps.len();
    let onsets: Vec<String> = r
        .hysteresis
        .iter()
        .filter_map(|h| {
            h.exact
                .as_ref()
                .map(|x| format!("{} resonance from phi0 = {:.4} m", h.name, x.cusp.1))
        })
        .collect();
    let onsets = if onsets.is_empty() {
        String::new()
    } else {
        format!(
            "; hysteresis exactly begins (cusps of the fold curves) at the {}",
            onsets.join(", the ")
        )
    };
    let jump = Claim {
        id: "jump_at_upper_peak",
        paper: format!("the higher peak has a discontinuity (jump) at phi0 = {phi0} m"),
        measured: format!(
            "{jumps} jumps in the up and down sweeps over {SWEEP_FREQUENCIES} frequencies, {jumps_at_wheel} of them within a factor {MODE_WINDOW} of the wheel mode; the two sweeps agree to {:.1e} (relative){onsets}",
            r.up_down_difference
        ),
        value: jumps_at_wheel as f64,
        unit: "jumps",
        rule: format!(
            "confirmed when a sweep leaves its branch within a factor {MODE_WINDOW} of the wheel mode ({:.2}-{:.2} Hz), partly when sweeps jump elsewhere only, not reproduced without any jump",
            wheel_window.0, wheel_window.1
        ),
        verdict: if jumps_at_wheel > 0 {
            Verdict::Confirmed
        } else if jumps > 0 {
            Verdict::Partly
        } else {
            Verdict::NotReproduced
        },
    };

    let period = r.strobe.summary.period;
    let floquet = match &r.case_orbit {
        Some(o) => format!(
            "; Newton shooting from the last point gives a period-{} orbit with Floquet multipliers of modulus {} ({})",
            o.period,
            o.multipliers
                .iter()
                .map(|m| if m.norm() >= 1e-3 {
                    format!("{:.4}", m.norm())
                } else {
                    format!("{:.2e}", m.norm())
                })
                .collect::<Vec<_>>()
                .join(", "),
            if o.is_stable() { "stable" } else { "unstable" }
        ),
        None => "; Newton shooting from the last point did not converge".into(),
    };
    let period_claim = Claim {
        id: "period_4t_at_1hz",
        paper: format!(
            "at {} Hz the steady state has period 4T (Fig. 7: 4800 points on 4 points)",
            r.spec.case.f
        ),
        measured: format!(
            "stroboscopic period {} over the last {} of {} points (tolerance {:e}); points 200..{} lie within {:.1e} of the last{floquet}; sampling off the grid (T/h = {OFF_GRID_RATIO}) gives period {}",
            fmt_opt(period),
            PeriodOptions::default().window,
            STROBE_PERIODS,
            r.spec.precision.period_tolerance(),
            STROBE_PERIODS,
            r.spread_after_200,
            fmt_opt(r.off_grid_period)
        ),
        value: period.map_or(f64::NAN, |p| p as f64),
        unit: "periods",
        rule: "confirmed when the detected stroboscopic period is 4, not reproduced otherwise"
            .into(),
        verdict: if period == Some(4) {
            Verdict::Confirmed
        } else {
            Verdict::NotReproduced
        },
    };

    let t = r.transient.0;
    let deviation = t.map(|t| (t as f64 - PAPER_TRANSIENT).abs() / PAPER_TRANSIENT);
    let transient = Claim {
        id: "transient_34_periods",
        paper: "the first 34 stroboscopic points are transient (Fig. 6)".into(),
        measured: format!(
            "the transient to 1e-3 of the final orbit lasts {} periods (to 1e-6: {})",
            fmt_opt(t),
            fmt_opt(r.transient.1)
        ),
        value: t.map_or(f64::NAN, |t| t as f64),
        unit: "periods",
        rule: format!(
            "confirmed within {:.0} % of {PAPER_TRANSIENT} periods ({}..{}), partly within a factor 2 ({}..{}), not reproduced otherwise or without a period",
            100.0 * TRANSIENT_CONFIRMED,
            (PAPER_TRANSIENT * (1.0 - TRANSIENT_CONFIRMED)).ceil(),
            (PAPER_TRANSIENT * (1.0 + TRANSIENT_CONFIRMED)).floor(),
            PAPER_TRANSIENT / 2.0,
            PAPER_TRANSIENT * 2.0
        ),
        verdict: match (t, deviation) {
            (Some(t), Some(d)) if d <= TRANSIENT_CONFIRMED && t > 0 => Verdict::Confirmed,
            (Some(t), _)
                if (t as f64) >= PAPER_TRANSIENT / 2.0 && (t as f64) <= 2.0 * PAPER_TRANSIENT =>
            {
                Verdict::Partly
            }
            _ => Verdict::NotReproduced,
        },
    };
    let onset_claim = |name: &str| -> Option<Claim> {
        let h = r.hysteresis.iter().find(|h| h.name == name)?;
        let wheel = name == "wheel";
        let (id, paper) = if wheel {
            (
                "hysteresis_onset_wheel_m",
                format!("the higher (wheel) peak shows a jump at phi0 = {phi0} m"),
            )
        } else {
            (
                "hysteresis_onset_body_m",
                format!("only the higher peak shows a jump at phi0 = {phi0} m, not the body peak"),
            )
        };
        // Hysteresis at the paper's amplitude: from the cusp where located, else from the
        // sweeps at that amplitude.
        let window = if wheel { wheel_window } else { body_window };
        let swept = r.sweep.jumps.iter().any(|j| {
            (window.0..=window.1).contains(&j.f_from) || (window.0..=window.1).contains(&j.f_to)
        });
        let (measured, at_case) = match &h.exact {
            Some(x) => (
                format!(
                    "hysteresis begins at the cusp phi0 = {:.6} m (f = {:.4} Hz){}",
                    x.cusp.1,
                    x.cusp.0,
                    x.windows
                        .iter()
                        .map(|(a, lo, hi)| format!(
                            "; exact window at {a:.3} m: {lo:.4}-{hi:.4} Hz"
                        ))
                        .collect::<String>()
                ),
                x.cusp.1 <= phi0,
            ),
            None => (
                format!(
                    "the cusp was not located; the sweeps at {phi0} m {} jump near the {name} mode",
                    if swept { "do" } else { "do not" }
                ),
                swept,
            ),
        };
        Some(Claim {
            id,
            paper,
            measured,
            value: h.exact.as_ref().map_or(f64::NAN, |x| x.cusp.1),
            unit: "m",
            rule: format!(
                "hysteresis exists at phi0 = {phi0} m when the cusp amplitude is at most {phi0} m (without a located cusp: when the sweeps at {phi0} m jump within a factor {MODE_WINDOW} of the mode); confirmed when that agrees with the paper ({} here), not reproduced otherwise",
                if wheel { "hysteresis" } else { "none" }
            ),
            verdict: if at_case == wheel {
                Verdict::Confirmed
            } else {
                Verdict::NotReproduced
            },
        })
    };
    let mut all = vec![two_peaks, jump, period_claim, transient];
    all.extend(onset_claim("body"));
    all.extend(onset_claim("wheel"));
    all.push(contact_claim(r, wheel_window));
    all
}

/// Where the up sweep's tyre force exceeds the wheel load: the lowest and highest such
/// frequency (Hz) and the largest share of the window; `None` where it never does.
fn contact_lost_range(sweep: &SweepResult) -> Option<(f64, f64, f64)> {
    sweep
        .points
        .iter()
        .filter(|p| p.direction == Some(Direction::Up))
        .filter(|p| p.steady.features.contact_lost_fraction > 0.0)
        .fold(None, |acc, p| {
            let (f, share) = (p.f, p.steady.features.contact_lost_fraction);
            Some(match acc {
                None => (f, f, share),
                Some((lo, hi, m)) => (lo.min(f), hi.max(f), m.max(share)),
            })
        })
}

/// `tyre_contact_at_case_study`: the paper's model lets the tyre pull the wheel down; does
/// the case study need that, and what does lift-off make of the upper peak?
fn contact_claim(r: &PaperResult, wheel_window: (f64, f64)) -> Claim {
    let phi0 = r.spec.case.phi0;
    let vehicle = r.spec.vehicle;
    let w = vehicle.wheel_load();
    let (smooth, unilateral) = match vehicle.contact {
        Contact::Smooth => (&r.sweep, &r.lift_off),
        Contact::Unilateral => (&r.lift_off, &r.sweep),
    };
    let smooth_peak = peak_of(smooth, 1, wheel_window);
    let lifted_peak = peak_of(unilateral, 1, wheel_window);
    let largest_force = smooth
        .points
        .iter()
        .filter(|p| p.direction == Some(Direction::Up))
        .map(|p| p.steady.features.max[3])
        .fold(f64::NAN, f64::max);
    let lost = contact_lost_range(smooth);
    let airborne = contact_lost_range(unilateral);
    // The smooth peak is physical when the tyre stays on the road at it.
    let at_peak = smooth
        .points
        .iter()
        .filter(|p| p.direction == Some(Direction::Up))
        .min_by(|a, b| {
            (a.f / smooth_peak.f)
                .ln()
                .abs()
                .total_cmp(&(b.f / smooth_peak.f).ln().abs())
        })
        .is_some_and(|p| p.steady.features.contact_lost_fraction > 0.0);
    let measured = match lost {
        None => format!(
            "with smooth contact the dynamic tyre force stays below the wheel load W = (M + m) g = {w:.1} N over the whole sweep (largest {largest_force:.1} N)"
        ),
        Some((lo, hi, share)) => format!(
            "with smooth contact the dynamic tyre force exceeds the wheel load W = (M + m) g = {w:.1} N from {lo:.3} to {hi:.3} Hz (largest {largest_force:.1} N, up to {:.1} % of each period): there the tyre pulls the wheel down. With unilateral contact the wheel lifts off{}; the wheel peak moves from {:.3} Hz (amp(x2)/phi0 = {:.3}) to {:.3} Hz ({:.3})",
            100.0 * share,
            airborne.map_or(String::new(), |(a, b, s)| format!(
                " from {a:.3} to {b:.3} Hz (airborne up to {:.1} % of each period)",
                100.0 * s
            )),
            smooth_peak.f,
            smooth_peak.height,
            lifted_peak.f,
            lifted_peak.height
        ),
    };
    Claim {
        id: "tyre_contact_at_case_study",
        paper: format!(
            "the transmission functions at phi0 = {phi0} m (Figs. 2, 3) are those of a tyre that stays on the road (the model's tyre force acts both ways)"
        ),
        measured,
        value: largest_force,
        unit: "N",
        rule: "confirmed when the smooth model's tyre force never exceeds the wheel load; partly when it does only away from the wheel peak; not reproduced when it does at the wheel peak (that peak is then not physical; the unilateral model's is)".into(),
        verdict: match (lost, at_peak) {
            (None, _) => Verdict::Confirmed,
            (Some(_), false) => Verdict::Partly,
            (Some(_), true) => Verdict::NotReproduced,
        },
    }
}
