//! The resonance scans of the paper's study: the sweeps, their peaks refined, and where
//! hysteresis begins, on the sweep grid and exactly (from the fold curves).

use super::spec::{ExactOnset, HysteresisOnset, PEAK_PROMINENCE, PaperSpec, Peak};
use crate::backend::Backend;
use crate::ensemble::{Precision, StepRule, axis};
use crate::error::Result;
use crate::model::VehicleParams;
use crate::studies::continuation::{
    Branch, ContinuationSpec, EventKind, Parameter, continue_branch,
};
use crate::studies::folds::{FoldSpec, fold_curves};
use crate::studies::sweep::{Direction, SweepResult, SweepSpec, run_sweep};
use crate::studies::{AttractorMapper, ConvergeOptions, IcBox, IcMode, StudyProgress};

pub(super) fn sweep_spec(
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
pub(super) fn up_curve(
    result: &SweepResult,
    observable: usize,
    range: (f64, f64),
) -> Vec<(f64, f64)> {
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
pub(super) fn peak_of(result: &SweepResult, observable: usize, range: (f64, f64)) -> Peak {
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
pub(super) fn has_peak(result: &SweepResult, observable: usize, range: (f64, f64)) -> bool {
    let pts = up_curve(result, observable, range);
    let Some(k) = (0..pts.len()).max_by(|&a, &b| pts[a].1.total_cmp(&pts[b].1)) else {
        return false;
    };
    let (first, last) = (pts[0].1, pts[pts.len() - 1].1);
    k > 0 && k + 1 < pts.len() && pts[k].1 >= PEAK_PROMINENCE * first.max(last)
}

/// A fine up-sweep around `guess` (+-8 %, 33 points) to locate a peak.
pub(super) fn refine_peak(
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
pub(super) fn hysteresis_scan(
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
pub(super) fn exact_onset(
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
pub(super) fn window_of(branch: &Branch) -> Option<(f64, f64)> {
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
pub(super) fn exact_window(spec: &PaperSpec, f_range: (f64, f64), phi0: f64) -> Option<(f64, f64)> {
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
