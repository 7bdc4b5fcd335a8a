//! Stroboscopic (Poincare) points `y(kT)`: period detection and transient length.
//!
//! Distances between points are Euclidean in the SI state `(x1, v1, x2, v2)` and relative
//! to the largest norm among the points compared, the measure docs/model.md uses for the
//! 1 Hz transient (1e-3 after ~29 periods, 1e-6 after ~60).

use crate::model::{State, state_distance, state_norm};

/// Settings of period detection.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PeriodOptions {
    /// Largest period tried, in forcing periods.
    pub p_max: usize,
    /// Relative tolerance on `|y(k+p) - y(k)|`.
    pub tol: f64,
    /// Number of final points examined (at least `2 p` are needed to accept period `p`).
    pub window: usize,
}

impl Default for PeriodOptions {
    fn default() -> Self {
        PeriodOptions {
            p_max: 16,
            tol: 1e-6,
            window: 64,
        }
    }
}

fn scale_of(points: &[State]) -> f64 {
    points.iter().map(state_norm).fold(0.0, f64::max)
}

/// The smallest `p <= p_max` with `|y(k+p) - y(k)| <= tol * scale` for every pair in
/// the last `window` points, or `None` ("none up to p_max").
pub fn detect_period(points: &[State], opts: &PeriodOptions) -> Option<usize> {
    let w = opts.window.min(points.len());
    let tail = &points[points.len() - w..];
    let scale = scale_of(tail);
    (1..=opts.p_max).find(|&p| {
        w >= 2 * p
            && tail
                .iter()
                .zip(&tail[p..])
                .all(|(a, b)| state_distance(a, b) <= opts.tol * scale)
    })
}

/// With a detected period `p`, the transient length: the first index `k` after which every
/// point stays within `tol` (relative) of the final orbit (the last `p` points).
pub fn transient_length(points: &[State], period: usize, tol: f64) -> Option<usize> {
    if period == 0 || points.len() < period {
        return None;
    }
    let orbit = &points[points.len() - period..];
    let scale = scale_of(orbit);
    let far = |y: &State| orbit.iter().all(|o| state_distance(y, o) > tol * scale);
    Some(points.iter().rposition(far).map_or(0, |k| k + 1))
}

/// Period and transient of one member's stroboscopic points.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StrobeSummary {
    /// Detected period in forcing periods, `None` when no `p <= p_max` fits.
    pub period: Option<usize>,
    /// Transient length in periods at `transient_tol`, when a period was found.
    pub transient: Option<usize>,
    /// Tolerance the transient was measured at.
    pub transient_tol: f64,
}

/// Detects the period and, if one is found, the transient length at `transient_tol`.
pub fn summarize(points: &[State], opts: &PeriodOptions, transient_tol: f64) -> StrobeSummary {
    let period = detect_period(points, opts);
    StrobeSummary {
        period,
        transient: period.and_then(|p| transient_length(points, p, transient_tol)),
        transient_tol,
    }
}
