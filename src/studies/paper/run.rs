//! The study's run: the transmission sweeps, the stroboscopic part, the hysteresis scans
//! and the claims, in order.

use super::claims::claims;
use super::scans::*;
use super::spec::*;
use crate::analysis::{PeriodOptions, detect_period, transient_length};
use crate::backend::Backend;
use crate::ensemble::{StepRule, axis};
use crate::error::Result;
use crate::integrate::{DEFAULT_MIN_STEPS_PER_PERIOD, default_steps_per_period};
use crate::model::linear;
use crate::model::{Contact, State, VehicleParams, state_norm};
use crate::studies::StudyProgress;
use crate::studies::orbit::{Orbit, OrbitSpec, find_orbit};
use crate::studies::strobe::{StrobeMember, StrobeSpec, off_grid_samples, run_strobe, time_series};
use crate::studies::sweep::{Direction, SweepResult, run_sweep};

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
    crate::studies::positive_amplitude("phi0", spec.case.phi0)?;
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
