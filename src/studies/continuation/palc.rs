//! The pseudo-arclength predictor-corrector that follows a branch.

use nalgebra::{SMatrix, SVector};

use super::events::{CONTACT, locate, test_functions};
use super::map::ScaledMap;
use super::switch::switch_branch;
use super::{
    Branch, BranchEnd, BranchPoint, ContinuationSpec, Event, EventKind, Mode, Parameter,
    needed_steps_at,
};
use crate::error::{QcarError, Result};
use crate::integrate::STEPS_PER_FAST_PERIOD;
use crate::model::linear;
use crate::model::{Matrix, State, state_norm};
use crate::studies::StudyProgress;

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

/// The parameter ranges a continuation follows, in the log of the parameter: the study's
/// range `[lo, hi]`, and `[far_lo, far_hi]` in which a branch that leaves it is followed
/// in case it comes back (`ContinuationSpec::follow_beyond`, within the limits every
/// study has: the slowest forcing the step rule resolves, the fastest one qcar accepts,
/// and the largest amplitude of the orbit studies).
struct Bounds {
    lo: f64,
    hi: f64,
    far_lo: f64,
    far_hi: f64,
}

impl Bounds {
    fn of(spec: &ContinuationSpec) -> Result<Self> {
        let (a, b) = spec.range;
        let (lo, hi) = (a.min(b).ln(), a.max(b).ln());
        let beyond = spec.follow_beyond.max(1.0).ln();
        let (far_lo, far_hi) = match spec.parameter {
            Parameter::Frequency { .. } => {
                let f_fast = linear::fastest_mode_hz(&spec.vehicle)?;
                let slowest =
                    STEPS_PER_FAST_PERIOD * f_fast / crate::integrate::MAX_STEPS_PER_PERIOD as f64;
                let fastest = linear::MAX_FORCING_OVER_FASTEST_MODE * f_fast;
                (
                    (lo - beyond).max(slowest.ln()),
                    (hi + beyond).min(fastest.ln()),
                )
            }
            Parameter::Amplitude { .. } => {
                let largest = linear::MAX_ORBIT_AMPLITUDE_OVER_LENGTH * spec.vehicle.length_scale();
                (
                    (lo - beyond).max(crate::studies::MIN_AMPLITUDE.ln()),
                    (hi + beyond).min(largest.ln()),
                )
            }
        };
        Ok(Bounds {
            lo,
            hi,
            far_lo: far_lo.min(lo),
            far_hi: far_hi.max(hi),
        })
    }

    fn inside(&self, l: f64) -> bool {
        l >= self.lo - 1e-12 && l <= self.hi + 1e-12
    }

    fn within_far(&self, l: f64) -> bool {
        l >= self.far_lo - 1e-12 && l <= self.far_hi + 1e-12
    }

    /// The end of the study range a step from `l` (inside) to `next` (outside) crosses.
    fn edge(&self, next: f64) -> f64 {
        if next < self.lo { self.lo } else { self.hi }
    }
}

/// A stretch of a branch beyond the range: the index of its first point, and the point
/// pinned on the edge it left the range at (the branch's end there, should it not come
/// back).
struct Excursion {
    from: usize,
    edge: Option<BranchPoint>,
}

/// The point of `map`'s branch at `lambda = edge`, from `here` along its tangent.
fn pinned(map: &ScaledMap, here: &Converged, edge: f64) -> Option<BranchPoint> {
    let along = (edge - here.u[4]) / here.t[4];
    let mut pin = Vec5::zeros();
    pin[4] = 1.0;
    let mut guess = here.u + here.t * along;
    guess[4] = edge;
    if !along.is_finite() {
        return None;
    }
    let end = correct(map, &guess, &pin).ok()?;
    Some(map.point(&z_of(&end.u), end.u[4], &end.monodromy))
}

/// Ends an excursion that did not come back: its points give way to the edge point, and
/// the events located beyond the range move to `beyond`.
fn abandon(
    excursion: Excursion,
    spec: &ContinuationSpec,
    points: &mut Vec<BranchPoint>,
    events: &mut Vec<Event>,
    beyond: &mut Vec<Event>,
) {
    let (outside, kept): (Vec<Event>, Vec<Event>) = std::mem::take(events)
        .into_iter()
        .partition(|e| e.after_point + 1 >= excursion.from && !spec.in_range(e.value()));
    *events = kept;
    beyond.extend(outside);
    points.truncate(excursion.from);
    points.extend(excursion.edge);
}

fn z_of(u: &Vec5) -> State {
    [u[0], u[1], u[2], u[3]]
}

/// Continues the branch of `spec` from the orbit `y0` (at parameter value `p_start`,
/// found with `first_n` steps per period) towards `p_end`, in `mode`. The branch ends
/// where it leaves the range for good (followed `spec.follow_beyond` beyond it for a
/// return), closes on itself, stalls, reaches `spec.max_points`, or (where `mode` asks)
/// loses stability.
pub(super) fn continue_from(
    spec: &ContinuationSpec,
    (period, mode): (usize, Mode),
    y0: State,
    (p_start, p_end): (f64, f64),
    first_n: u32,
    progress: &dyn StudyProgress,
) -> Result<Branch> {
    let (l_start, l_end) = (p_start.ln(), p_end.ln());
    let up = l_end > l_start;
    let bounds = Bounds::of(spec)?;
    let unilateral = spec.vehicle.contact == crate::model::Contact::Unilateral;
    // On a frequency branch the steps the lowest frequency needs serve the whole branch
    // (a walk to the first loss of stability, usually short, raises them as it goes).
    let mut n = match (spec.steps_per_period, spec.parameter) {
        (Some(n), _) => n,
        (None, Parameter::Frequency { .. }) if !mode.stop_at_instability => {
            let low = p_start.min(p_end);
            first_n.max((first_n as f64 * p_start / low).ceil() as u32)
        }
        (None, _) => first_n,
    };
    let mut map = ScaledMap::new(spec, n, period);
    map.derivatives = mode.derivatives;
    let z0 = map.to_scaled(&y0, l_start);
    let mut t = Vec5::zeros();
    t[4] = if up { 1.0 } else { -1.0 };
    let u = Vec5::from_fn(|i, _| if i < 4 { z0[i] } else { l_start });
    // The start: correct at fixed lambda (the tangent (0, 0, 0, 0, +-1) pins it).
    let mut here = correct(&map, &u, &t)?;
    let (first, first_t) = (here.u, here.t);
    let mut points = vec![map.point(&z_of(&here.u), here.u[4], &here.monodromy)];
    progress.advance(1);
    let mut events: Vec<Event> = Vec::new();
    let mut beyond: Vec<Event> = Vec::new();
    let mut excursion: Option<Excursion> = None;
    let mut reached = (here.u[4], here.u[4]);
    let mut farthest_from_first: f64 = 0.0;
    let mut end = BranchEnd::MaxPoints;
    let mut ds = DS_INITIAL;
    let (mut tests, mut pairs) = test_functions(&here.monodromy);
    while points.len() < spec.max_points {
        progress.check_stop()?;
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
                    end = BranchEnd::Stalled;
                    break;
                }
                continue;
            }
        };
        let (next_tests, next_pairs) = test_functions(&next.monodromy);
        let point = map.point(&z_of(&next.u), next.u[4], &next.monodromy);
        // With unilateral contact, where the orbit starts or stops leaving the road.
        let here_margin = points.last().map_or(f64::NAN, |p| p.lift_off_margin);
        let grazes = unilateral
            && here_margin.is_finite()
            && point.lift_off_margin.is_finite()
            && here_margin.signum() != point.lift_off_margin.signum();
        // Events between here and next, located on the branch.
        for (k, kind) in [
            (0, EventKind::Fold),
            (1, EventKind::PeriodDoubling),
            (2, EventKind::NeimarkSacker),
            (CONTACT, EventKind::Contact),
        ] {
            let crossed = if k == CONTACT {
                grazes
            } else {
                tests[k].signum() != next_tests[k].signum()
            };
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
            ) && bounds.within_far(event.value().ln())
            {
                events.push(event);
            }
        }
        let was_inside = bounds.inside(here.u[4]);
        let now_inside = bounds.inside(next.u[4]);
        if was_inside && !now_inside {
            let edge = pinned(&map, &here, bounds.edge(next.u[4]));
            excursion = Some(Excursion {
                from: points.len(),
                edge,
            });
        } else if now_inside {
            // Back in the range: the stretch outside belongs to the branch.
            excursion = None;
        }
        if !bounds.within_far(next.u[4]) {
            if let Some(x) = excursion.take() {
                abandon(x, spec, &mut points, &mut events, &mut beyond);
            }
            end = BranchEnd::LeftRange;
            break;
        }
        // Only where the branch was followed to (not the step past the far bound).
        reached = (reached.0.min(next.u[4]), reached.1.max(next.u[4]));
        // Where the branch stiffens, more steps per period (and fewer where it relaxes
        // again): the point again with them.
        if spec.steps_per_period.is_none() {
            let needed = match needed_steps_at(spec, &point, mode.resolution) {
                Ok(needed) => needed,
                // Beyond the range, a frequency too slow for the step rule ends the
                // excursion; inside it the range was checked.
                Err(_) if excursion.is_some() => {
                    if let Some(x) = excursion.take() {
                        abandon(x, spec, &mut points, &mut events, &mut beyond);
                    }
                    end = BranchEnd::LeftRange;
                    break;
                }
                Err(e) => return Err(e),
            };
            let wanted = (needed as f64 * 1.25).ceil() as u32;
            if needed > n || wanted < n / 2 {
                n = wanted;
                map = ScaledMap::new(spec, n, period);
                map.derivatives = mode.derivatives;
                here = correct(&map, &next.u, &next.t)?;
                (tests, pairs) = test_functions(&here.monodromy);
                points.push(map.point(&z_of(&here.u), here.u[4], &here.monodromy));
                continue;
            }
        }
        let lost_stability = points
            .last()
            .is_some_and(|p| p.is_stable() && !point.is_stable());
        ds = next_step(
            ds,
            unit_dot(&next.t, &here.t, &w),
            next.iterations,
            2,
            DS_MAX,
        );
        // Back at the first point, heading the same way: a closed curve.
        let from_first = weighted(&(next.u - first));
        farthest_from_first = farthest_from_first.max(from_first);
        let closed = points.len() >= 4
            && farthest_from_first > 10.0 * ds
            && from_first <= 1.5 * ds
            && unit_dot(&next.t, &first_t, &w) > 0.5;
        here = next;
        (tests, pairs) = (next_tests, next_pairs);
        points.push(point);
        progress.advance(1);
        if closed {
            points.push(points[0].clone());
            end = BranchEnd::Closed;
            break;
        }
        if mode.stop_at_instability && lost_stability {
            end = BranchEnd::LostStability;
            break;
        }
    }
    if let Some(x) = excursion.take() {
        // Out of points (or stalled) beyond the range: as if it had not come back.
        abandon(x, spec, &mut points, &mut events, &mut beyond);
    }
    let mut branch = Branch {
        spec: *spec,
        points,
        events,
        beyond,
        reached: (reached.0.exp(), reached.1.exp()),
        end,
        start: None,
        doubled: None,
    };
    if spec.switch_at_period_doubling
        && mode.locate_events
        && let Some(pd) = branch
            .events
            .iter()
            .find(|e| e.kind == EventKind::PeriodDoubling)
    {
        branch.doubled = switch_branch(spec, pd, p_end, n, progress)
            .ok()
            .map(Box::new);
    }
    Ok(branch)
}
