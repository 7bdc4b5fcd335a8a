//! The pseudo-arclength predictor-corrector that follows a branch.

use nalgebra::{SMatrix, SVector};

use super::events::{locate, test_functions};
use super::map::ScaledMap;
use super::switch::switch_branch;
use super::{Branch, BranchPoint, ContinuationSpec, EventKind, Mode, Parameter, needed_steps_at};
use crate::error::{QcarError, Result};
use crate::model::{Matrix, State, state_norm};

pub(super) type Vec5 = SVector<f64, 5>;
pub(super) type Mat5 = SMatrix<f64, 5, 5>;

/// The augmented Jacobian `[[dG/dz, dG/dlambda], [t^T]]`.
fn augmented(dg: &Matrix, gl: &State, t: &Vec5) -> Mat5 {
    Mat5::from_fn(|r, c| match (r, c) {
        (4, c) => t[c],
        (r, 4) => gl[r],
        (r, c) => dg[r][c],
    })
}

/// The unit tangent of the branch at a point, oriented along `previous`.
fn tangent(dg: &Matrix, gl: &State, previous: &Vec5) -> Result<Vec5> {
    let a = augmented(dg, gl, previous);
    let mut rhs = Vec5::zeros();
    rhs[4] = 1.0;
    let t = a
        .lu()
        .solve(&rhs)
        .ok_or_else(|| QcarError::Integration("the branch's tangent is not unique".into()))?;
    let t = t / t.norm();
    Ok(if t.dot(previous) < 0.0 { -t } else { t })
}

/// A converged point of the branch.
#[derive(Clone)]
pub(super) struct Converged {
    pub(super) u: Vec5,
    pub(super) t: Vec5,
    pub(super) monodromy: Matrix,
    pub(super) iterations: usize,
}

/// Relative size of `G` at which the corrector stops.
const CORRECTOR_TOLERANCE: f64 = 1e-11;

/// Newton's method on `G(z, lambda) = 0`, `t . (u - predicted) = 0` from `predicted`.
pub(super) fn correct(map: &ScaledMap, predicted: &Vec5, t: &Vec5) -> Result<Converged> {
    let mut u = *predicted;
    for iteration in 0..10 {
        let z: State = [u[0], u[1], u[2], u[3]];
        let (e, gl) = map.evaluate_with_parameter_derivative(&z, u[4])?;
        let size = state_norm(&z).max(1e-3);
        if state_norm(&e.g) <= CORRECTOR_TOLERANCE * size {
            let t_new = tangent(&e.dg, &gl, t)?;
            return Ok(Converged {
                u,
                t: t_new,
                monodromy: e.monodromy,
                iterations: iteration,
            });
        }
        let a = augmented(&e.dg, &gl, t);
        let mut rhs = Vec5::zeros();
        for c in 0..4 {
            rhs[c] = -e.g[c];
        }
        rhs[4] = -t.dot(&(u - predicted));
        let du = a
            .lu()
            .solve(&rhs)
            .ok_or_else(|| QcarError::Integration("the corrector's matrix is singular".into()))?;
        u += du;
        if !u.iter().all(|v| v.is_finite()) {
            break;
        }
    }
    Err(QcarError::Integration(
        "the corrector did not converge".into(),
    ))
}

/// Steps of the continuation, in the scaled arclength.
const DS_INITIAL: f64 = 0.05;
const DS_MIN: f64 = 1e-6;
const DS_MAX: f64 = 0.4;

/// The tangent's turn per step the step control aims at, rad (so that a branch is drawn
/// smoothly and its bends are taken without rejected steps).
const TURN_PER_STEP: f64 = 0.05;

/// The next arclength step after one of `ds` whose tangent turned by `acos(cos_turn)` and
/// whose corrector took `iterations`: the step follows the turn (a target of
/// [`TURN_PER_STEP`], changing by at most a factor of 2), grows only where Newton took
/// `quick` iterations or fewer, and shrinks where it took more than `quick + 2`.
pub(in crate::studies) fn next_step(
    ds: f64,
    cos_turn: f64,
    iterations: usize,
    quick: usize,
    max: f64,
) -> f64 {
    let angle = cos_turn.clamp(-1.0, 1.0).acos();
    let by_angle = (TURN_PER_STEP / angle.max(1e-12)).clamp(0.5, 2.0);
    let by_iterations = if iterations <= quick {
        2.0
    } else if iterations <= quick + 2 {
        1.3
    } else {
        0.6
    };
    (ds * by_angle.min(by_iterations)).min(max)
}

/// The arclength weights at `u` (scaled state, then parameters): `1 / max(1, |z|)` for
/// the four state components, so that their relative change counts and not their
/// absolute one, and 1 for the logarithmic parameters.
pub(in crate::studies) fn arclength_weights<const D: usize>(
    u: &SVector<f64, D>,
) -> SVector<f64, D> {
    let z = (0..4).map(|i| u[i] * u[i]).sum::<f64>().sqrt();
    let wz = 1.0 / z.max(1.0);
    SVector::from_fn(|i, _| if i < 4 { wz } else { 1.0 })
}

/// The cosine of the angle between two tangents in the norm weighted by `w`.
pub(in crate::studies) fn unit_dot<const D: usize>(
    a: &SVector<f64, D>,
    b: &SVector<f64, D>,
    w: &SVector<f64, D>,
) -> f64 {
    let (a, b) = (a.component_mul(w), b.component_mul(w));
    a.dot(&b) / (a.norm() * b.norm()).max(1e-300)
}

pub(super) fn continue_from(
    spec: &ContinuationSpec,
    (period, mode): (usize, Mode),
    y0: State,
    (p_start, p_end): (f64, f64),
    first_n: u32,
) -> Result<Branch> {
    let (l_start, l_end) = (p_start.ln(), p_end.ln());
    let up = l_end > l_start;
    let inside = |l: f64| if up { l <= l_end } else { l >= l_end };
    // On a frequency branch the steps the lowest frequency needs serve the whole branch.
    let mut n = match (spec.steps_per_period, spec.parameter) {
        (Some(n), _) => n,
        (None, Parameter::Frequency { .. }) => {
            let low = p_start.min(p_end);
            first_n.max((first_n as f64 * p_start / low).ceil() as u32)
        }
        (None, Parameter::Amplitude { .. }) => first_n,
    };
    let mut map = ScaledMap::new(spec, n, period);
    map.derivatives = mode.derivatives;
    let z0 = map.to_scaled(&y0, l_start);
    let mut t = Vec5::zeros();
    t[4] = if up { 1.0 } else { -1.0 };
    let u = Vec5::from_fn(|i, _| if i < 4 { z0[i] } else { l_start });
    // The start: correct at fixed lambda (the tangent (0, 0, 0, 0, +-1) pins it).
    let mut here = correct(&map, &u, &t)?;
    let mut points = vec![map.point(
        &[here.u[0], here.u[1], here.u[2], here.u[3]],
        here.u[4],
        &here.monodromy,
    )];
    let mut events = Vec::new();
    let mut ds = DS_INITIAL;
    let (mut tests, mut pairs) = test_functions(&here.monodromy);
    while points.len() < spec.max_points {
        crate::error::check_interrupt()?;
        // The arclength weighs the scaled state by its own size: where the orbits grow to
        // a hundred times phi0, their change would otherwise swamp that of the parameter
        // and keep the steps tiny in it (at 2 m, 4000 points on the upper branch).
        let w = arclength_weights(&here.u);
        let weighted = |v: &Vec5| v.component_mul(&w).norm();
        let dir = here.t / weighted(&here.t);
        let row = dir.component_mul(&w).component_mul(&w);
        let next = match correct(&map, &(here.u + dir * ds), &row) {
            // Not too far, and not around a sharp bend (the tangent turns by < 18 deg).
            Ok(c)
                if weighted(&(c.u - here.u)) <= 3.0 * ds && unit_dot(&c.t, &here.t, &w) > 0.95 =>
            {
                c
            }
            _ => {
                ds *= 0.5;
                if ds < DS_MIN {
                    break;
                }
                continue;
            }
        };
        let (next_tests, next_pairs) = test_functions(&next.monodromy);
        let leaving = !inside(next.u[4]);
        // Events between here and next, located on the branch.
        for (k, kind) in [
            (0, EventKind::Fold),
            (1, EventKind::PeriodDoubling),
            (2, EventKind::NeimarkSacker),
        ] {
            let crossed = tests[k].signum() != next_tests[k].signum();
            if !mode.locate_events
                || !crossed
                || (kind == EventKind::NeimarkSacker && pairs != next_pairs)
            {
                continue;
            }
            // A multiplier through +1 is a fold only where the branch turns back.
            let kind = if kind == EventKind::Fold && here.t[4].signum() == next.t[4].signum() {
                EventKind::BranchPoint
            } else {
                kind
            };
            if let Ok(event) = locate(
                &map,
                spec,
                (&here, &dir, &row),
                ds,
                k,
                kind,
                points.len() - 1,
            ) && inside(lambda_of(spec, &event.point))
            {
                events.push(event);
            }
        }
        if leaving {
            // The last point exactly at the end of the range.
            let along = (l_end - here.u[4]) / here.t[4];
            let mut pin = Vec5::zeros();
            pin[4] = 1.0;
            let mut guess = here.u + here.t * along;
            guess[4] = l_end;
            if along.is_finite()
                && let Ok(end) = correct(&map, &guess, &pin)
            {
                points.push(map.point(
                    &[end.u[0], end.u[1], end.u[2], end.u[3]],
                    end.u[4],
                    &end.monodromy,
                ));
            }
            break;
        }
        let point = map.point(
            &[next.u[0], next.u[1], next.u[2], next.u[3]],
            next.u[4],
            &next.monodromy,
        );
        // Where the branch stiffens, more steps per period (and fewer where it relaxes
        // again): the point again with them.
        if spec.steps_per_period.is_none() {
            let needed = needed_steps_at(spec, &point, mode.resolution)?;
            let wanted = (needed as f64 * 1.25).ceil() as u32;
            if needed > n || wanted < n / 2 {
                n = wanted;
                map = ScaledMap::new(spec, n, period);
                map.derivatives = mode.derivatives;
                here = correct(&map, &next.u, &next.t)?;
                (tests, pairs) = test_functions(&here.monodromy);
                points.push(map.point(
                    &[here.u[0], here.u[1], here.u[2], here.u[3]],
                    here.u[4],
                    &here.monodromy,
                ));
                continue;
            }
        }
        ds = next_step(
            ds,
            unit_dot(&next.t, &here.t, &w),
            next.iterations,
            2,
            DS_MAX,
        );
        here = next;
        (tests, pairs) = (next_tests, next_pairs);
        points.push(point);
    }
    let mut branch = Branch {
        spec: *spec,
        points,
        events,
        doubled: None,
    };
    if spec.switch_at_period_doubling
        && mode.locate_events
        && let Some(pd) = branch
            .events
            .iter()
            .find(|e| e.kind == EventKind::PeriodDoubling)
    {
        branch.doubled = switch_branch(spec, pd, p_end, n).ok().map(Box::new);
    }
    Ok(branch)
}

/// The branch parameter `lambda` of a point.
pub(super) fn lambda_of(spec: &ContinuationSpec, p: &BranchPoint) -> f64 {
    spec.parameter.value(&p.excitation).ln()
}
