//! Why a sweep leaves its branch: each jump of a sweep is traced back to the event that
//! ends the branch it leaves. From the last settled state before the jump, Newton's
//! method finds its own periodic orbit (period `K` as the sweep found it); that orbit's
//! branch is continued in the sweep's direction until it loses stability, and the event
//! located there (a fold, a period doubling, a Neimark-Sacker point, a symmetry-breaking
//! branch point) explains the jump when it lies in the jump's grid interval, widened by one
//! grid step on each side; with unilateral contact, where no such event lies there, the
//! point in the interval where the orbit starts or stops leaving the road does. Otherwise the jump says why not: the state was not settled,
//! it was on no periodic orbit, or the branch is still stable past the jump (the sweep's
//! step left the orbit's basin).

use rayon::prelude::*;

use super::SteadyState;
use super::continuation::{
    Branch, BranchEnd, ContinuationSpec, EventKind, FOLLOW_BEYOND, Parameter, branch_through,
    continue_until_unstable,
};
use super::orbit::{OrbitSpec, find_orbit};
use super::sweep::{Direction, Jump, SweepSpec};
use super::table::{ColumnValues, Table};
use crate::analysis::attractors::Kind;
use crate::error::{QcarError, Result};
use crate::model::{Excitation, state_distance, state_norm};

/// The event that ends a branch, as a jump reports it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BranchEndEvent {
    /// What it is.
    pub kind: EventKind,
    /// Where, Hz.
    pub f: f64,
    /// Its estimated error, Hz (`None` where its refinement did not converge).
    pub error: Option<f64>,
    /// Whether it was located; `false`: the branch lost stability between two of its
    /// points and the kind is read off the multipliers there (`f` is the middle of that
    /// step, `error` its half-width).
    pub located: bool,
    /// For a [`EventKind::Contact`] event, whether the wheel leaves the road beyond it
    /// (in the branch's direction; `false`: it lands there, contact is regained).
    pub leaves_road: Option<bool>,
}

/// Why a sweep left its branch.
#[derive(Debug, Clone, PartialEq)]
pub enum Explanation {
    /// The branch ends, or loses stability, at this event inside the jump's interval
    /// (widened by one grid step on each side).
    Event(BranchEndEvent),
    /// The state before the jump had not settled on a periodic orbit: the sweep's
    /// steady state there was of this kind (`Unconverged`: its transient outlasted the
    /// period budget; `NonPeriodic`: quasi-periodic or chaotic, no orbit to continue).
    NotSettled(Kind),
    /// Newton's method found no periodic orbit next to the state before the jump.
    NoOrbit,
    /// The orbit next to the state before the jump is unstable (its largest multiplier
    /// modulus): the sweep had not settled there.
    UnstableStart {
        /// Largest multiplier modulus.
        max_abs_mu: f64,
    },
    /// The branch is still stable past the jump: the sweep's step from `f_from` to `f_to`
    /// left the orbit's basin (a finer grid follows the branch further). `next` is where
    /// the branch does lose stability, where the continuation found it.
    StillStable {
        /// The branch's largest multiplier modulus at the far end of the jump.
        max_abs_mu: f64,
        /// The event that ends the branch further on.
        next: Option<BranchEndEvent>,
    },
    /// The continuation failed; its reason.
    Failed(String),
}

impl Explanation {
    /// The event inside the interval, if that is the explanation.
    pub fn event(&self) -> Option<&BranchEndEvent> {
        match self {
            Explanation::Event(e) => Some(e),
            _ => None,
        }
    }

    /// Whether the jump stays unexplained: neither an event in its interval nor a branch
    /// still stable past it.
    pub fn is_unknown(&self) -> bool {
        !matches!(
            self,
            Explanation::Event(_) | Explanation::StillStable { .. }
        )
    }

    /// A short code for the CSV: `event`, `not_settled`, `no_orbit`, `unstable_start`,
    /// `basin` or `failed`.
    pub fn code(&self) -> &'static str {
        match self {
            Explanation::Event(_) => "event",
            Explanation::NotSettled(_) => "not_settled",
            Explanation::NoOrbit => "no_orbit",
            Explanation::UnstableStart { .. } => "unstable_start",
            Explanation::StillStable { .. } => "basin",
            Explanation::Failed(_) => "failed",
        }
    }
}

/// A jump's explanation and the branch it was traced on (from the state before the jump
/// to its first unstable point), where one was continued.
#[derive(Debug, Clone, PartialEq)]
pub struct ExplainedJump {
    /// Why the sweep left its branch.
    pub explanation: Explanation,
    /// The branch continued from the state before the jump.
    pub branch: Option<Branch>,
}

/// The jumps of a sweep as a table, the jumps CSV's: one row per jump, with what ended the
/// branch the sweep left (`explained`, in the jumps' order). `attractor_after` is what
/// the sweep settled on after the jump (`periodic`, `nonperiodic`, `unconverged`, or
/// `diverged`, whose amplitude is NaN). `event` is what ends the branch the sweep leaves
/// (`fold`, `period_doubling`, `neimark_sacker`, `branch_point`, or with unilateral
/// contact `contact`: where the orbit starts or stops leaving the road, the branch stable
/// past it), located in the jump's interval widened by one grid step on each side, or
/// `none`; `event_hz` and `event_error_hz` are where and how accurately; `exact_fold_hz`
/// is `event_hz` where the event is a fold. `explanation` says why: `event`, `basin` (the
/// branch is still stable past the jump: the sweep's step left its basin), `not_settled`,
/// `no_orbit`, `unstable_start` or `failed`.
pub fn jumps_table(jumps: &[Jump], explained: &[ExplainedJump]) -> Table {
    use ColumnValues::{Float, OptionalFloat, Text};
    let event = |k: usize| explained.get(k).and_then(|x| x.explanation.event());
    let float = |f: &dyn Fn(&Jump) -> f64| Float(jumps.iter().map(f).collect());
    let optional =
        |f: &dyn Fn(usize) -> Option<f64>| OptionalFloat((0..jumps.len()).map(f).collect());
    let text = |f: &dyn Fn(usize) -> String| Text((0..jumps.len()).map(f).collect());
    Table::new()
        .with("phi0_m", float(&|j| j.phi0))
        .with(
            "direction",
            text(&|k| jumps[k].direction.label().to_string()),
        )
        .with("f_from_hz", float(&|j| j.f_from))
        .with("f_to_hz", float(&|j| j.f_to))
        .with("amp_x1_before_m", float(&|j| j.amp_x1_before))
        .with("amp_x1_after_m", float(&|j| j.amp_x1_after))
        .with(
            "exact_fold_hz",
            optional(&|k| event(k).filter(|e| e.kind == EventKind::Fold).map(|e| e.f)),
        )
        .with(
            "attractor_after",
            text(&|k| {
                jumps[k]
                    .attractor_after
                    .map_or(String::new(), |a| a.label().to_string())
            }),
        )
        .with(
            "event",
            text(&|k| event(k).map_or("none", |e| e.kind.label()).to_string()),
        )
        .with("event_hz", optional(&|k| event(k).map(|e| e.f)))
        .with(
            "event_error_hz",
            optional(&|k| event(k).and_then(|e| e.error)),
        )
        .with(
            "explanation",
            text(&|k| {
                explained
                    .get(k)
                    .map_or("", |x| x.explanation.code())
                    .to_string()
            }),
        )
}

/// The grid interval of a jump, widened by one grid step on each side (Hz): where its
/// event must lie.
pub fn widened_interval(frequencies: &[f64], jump: &Jump) -> (f64, f64) {
    let (lo, hi) = (jump.f_from.min(jump.f_to), jump.f_from.max(jump.f_to));
    let below = frequencies
        .iter()
        .copied()
        .filter(|&f| f < lo)
        .max_by(f64::total_cmp)
        .unwrap_or(lo);
    let above = frequencies
        .iter()
        .copied()
        .filter(|&f| f > hi)
        .min_by(f64::total_cmp)
        .unwrap_or(hi);
    (below, above)
}

/// Explains every jump of a sweep from the sweep's steady state before each (`before`,
/// in the jumps' order), one continuation per jump, in parallel.
pub fn explain_jumps(
    spec: &SweepSpec,
    jumps: &[Jump],
    before: &[Option<SteadyState>],
) -> Result<Vec<ExplainedJump>> {
    jumps
        .par_iter()
        .zip(before)
        .map(|(jump, state)| match state {
            Some(state) => explain(spec, jump, state),
            None => Ok(ExplainedJump {
                explanation: Explanation::Failed("no steady state before the jump".into()),
                branch: None,
            }),
        })
        .collect()
}

/// Relative distance within which the orbit Newton finds must lie of the sweep's state:
/// it must be the orbit the sweep stood on.
const ON_ORBIT: f64 = 1e-2;

/// Explains one jump from the sweep's steady state before it. Only an interrupt is an
/// error: a continuation that fails is an explanation of its own.
pub fn explain(spec: &SweepSpec, jump: &Jump, before: &SteadyState) -> Result<ExplainedJump> {
    let alone = |explanation| {
        Ok(ExplainedJump {
            explanation,
            branch: None,
        })
    };
    let Kind::Periodic(period) = before.features.kind else {
        return alone(Explanation::NotSettled(before.features.kind));
    };
    let excitation = Excitation {
        phi0: jump.phi0,
        f: jump.f_from,
    };
    let found = find_orbit(&OrbitSpec {
        vehicle: spec.vehicle,
        excitation,
        period,
        y0: Some(before.final_state),
        steps_per_period: None,
    });
    let orbit = match found {
        Err(e @ QcarError::Interrupted { .. }) => return Err(e),
        Ok(o)
            if state_distance(&o.fixed_point, &before.final_state)
                <= ON_ORBIT * state_norm(&before.final_state) =>
        {
            o
        }
        _ => return alone(Explanation::NoOrbit),
    };
    if !orbit.is_stable() {
        return alone(Explanation::UnstableStart {
            max_abs_mu: orbit.max_abs_multiplier(),
        });
    }
    let f_end = match jump.direction {
        Direction::Up => spec.frequencies[spec.frequencies.len() - 1],
        Direction::Down => spec.frequencies[0],
    };
    if f_end == jump.f_from {
        return alone(Explanation::Failed(
            "the jump starts at the sweep's end".into(),
        ));
    }
    let continuation = ContinuationSpec {
        vehicle: spec.vehicle,
        parameter: Parameter::Frequency { phi0: jump.phi0 },
        range: (jump.f_from, f_end),
        period,
        start: Some(orbit.fixed_point),
        steps_per_period: None,
        max_points: 5000,
        switch_at_period_doubling: false,
        follow_beyond: FOLLOW_BEYOND,
    };
    let branch = match continue_until_unstable(&continuation, &orbit) {
        Ok(b) => b,
        Err(e @ QcarError::Interrupted { .. }) => return Err(e),
        Err(e) => return alone(Explanation::Failed(e.to_string())),
    };
    let end_event = ending_event(&branch);
    let (lo, hi) = widened_interval(&spec.frequencies, jump);
    let inside = |f: f64| f >= lo * (1.0 - 1e-12) && f <= hi * (1.0 + 1e-12);
    let explanation = match (end_event, contact_event(&branch, inside)) {
        (Some(e), _) if inside(e.f) => Explanation::Event(e),
        // The orbit grazes the lift-off switch in the interval and stays stable past it:
        // the kink in the forces there is what the sweep's state could not follow.
        (_, Some(c)) => Explanation::Event(c),
        (next, None) => Explanation::StillStable {
            max_abs_mu: max_abs_mu_at(&branch, jump.f_to),
            next,
        },
    };
    Ok(ExplainedJump {
        explanation,
        branch: Some(branch),
    })
}

/// The event where a branch continued until unstable lost its stability: the event
/// located in its last step, or, where none was, the kind the multipliers of its first
/// unstable point show, at the middle of that step.
fn ending_event(branch: &Branch) -> Option<BranchEndEvent> {
    if branch.end != BranchEnd::LostStability || branch.points.len() < 2 {
        return None;
    }
    let last = branch.points.len() - 1;
    let before = &branch.points[last - 1];
    // A contact event does not end stability (the multipliers say where that happens).
    let located = branch
        .events
        .iter()
        .filter(|e| e.after_point + 1 == last && e.kind != EventKind::Contact)
        .min_by(|a, b| {
            let d = |e: &&super::continuation::Event| (e.value() / before.excitation.f).ln().abs();
            d(a).total_cmp(&d(b))
        });
    if let Some(e) = located {
        return Some(BranchEndEvent {
            kind: e.kind,
            f: e.value(),
            error: e.error_estimate(),
            located: true,
            leaves_road: None,
        });
    }
    let after = &branch.points[last];
    let mu = after.multipliers[0];
    // A fold turns the branch back in f: its last step goes the other way than the one
    // before (or than the branch set out).
    let step = |i: usize| branch.points[i].excitation.f - branch.points[i - 1].excitation.f;
    let heading = if last >= 2 {
        step(last - 1)
    } else {
        branch_direction(branch)
    };
    let kind = if mu.im.abs() > 1e-9 * mu.norm() {
        EventKind::NeimarkSacker
    } else if mu.re < 0.0 {
        EventKind::PeriodDoubling
    } else if step(last).signum() != heading.signum() {
        EventKind::Fold
    } else {
        EventKind::BranchPoint
    };
    let (a, b) = (before.excitation.f, after.excitation.f);
    Some(BranchEndEvent {
        kind,
        f: 0.5 * (a + b),
        error: Some(0.5 * (a - b).abs()),
        located: false,
        leaves_road: None,
    })
}

/// The first contact event of `branch` (with unilateral contact, where its orbit starts
/// or stops leaving the road) at a frequency `inside` accepts.
fn contact_event(branch: &Branch, inside: impl Fn(f64) -> bool) -> Option<BranchEndEvent> {
    let e = branch
        .events
        .iter()
        .filter(|e| e.kind == EventKind::Contact && inside(e.value()))
        .min_by_key(|e| e.after_point)?;
    let before = branch.points.get(e.after_point)?;
    Some(BranchEndEvent {
        kind: e.kind,
        f: e.value(),
        error: e.error_estimate(),
        located: true,
        leaves_road: Some(before.lift_off_margin < 0.0),
    })
}

/// +1 for a branch continued towards higher frequencies, -1 towards lower.
fn branch_direction(branch: &Branch) -> f64 {
    let (a, b) = branch.spec.range;
    (b - a).signum()
}

/// The branch's largest multiplier modulus at frequency `f`: that of its point nearest
/// to `f` in log f before it loses stability.
fn max_abs_mu_at(branch: &Branch, f: f64) -> f64 {
    branch
        .points
        .iter()
        .min_by(|a, b| {
            let d = |p: &&super::continuation::BranchPoint| (p.excitation.f / f).ln().abs();
            d(a).total_cmp(&d(b))
        })
        .map_or(f64::NAN, |p| p.max_abs_multiplier())
}

/// The branches a sweep's jumps leave and land on: for each jump, the index (into the
/// branches returned) of the branch through the state before it and through the state
/// after it; `None` where that state is on no periodic orbit (not settled, diverged, or
/// Newton found none) or its continuation failed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct JumpBranches {
    /// The branch the sweep leaves.
    pub from: Option<usize>,
    /// The branch it lands on.
    pub to: Option<usize>,
}

/// Continues the branches the sweep's jumps leave and land on, each over the sweep's
/// frequency range at its amplitude and through its own orbit (both ways, as
/// `continue --from-attractors` does), unless the orbit lies on a branch continued
/// already: so the sweep and the continuation tell one story. `result` is the sweep of
/// `spec`.
pub fn jump_branches(
    spec: &SweepSpec,
    result: &super::sweep::SweepResult,
) -> Result<(Vec<Branch>, Vec<JumpBranches>)> {
    let (lo, hi) = match (spec.frequencies.first(), spec.frequencies.last()) {
        (Some(&lo), Some(&hi)) if hi > lo => (lo, hi),
        _ => {
            return Ok((
                Vec::new(),
                vec![
                    JumpBranches {
                        from: None,
                        to: None
                    };
                    result.jumps.len()
                ],
            ));
        }
    };
    let mut branches: Vec<Branch> = Vec::new();
    let mut out = Vec::with_capacity(result.jumps.len());
    for jump in &result.jumps {
        let mut place = |f: f64, state: Option<&SteadyState>| -> Result<Option<usize>> {
            let Some(state) = state else {
                return Ok(None);
            };
            let Kind::Periodic(period) = state.features.kind else {
                return Ok(None);
            };
            let excitation = Excitation { phi0: jump.phi0, f };
            let orbit = match find_orbit(&OrbitSpec {
                vehicle: spec.vehicle,
                excitation,
                period,
                y0: Some(state.final_state),
                steps_per_period: None,
            }) {
                Ok(o) => o,
                Err(e @ QcarError::Interrupted { .. }) => return Err(e),
                Err(_) => return Ok(None),
            };
            let branch_spec = ContinuationSpec {
                vehicle: spec.vehicle,
                parameter: Parameter::Frequency { phi0: jump.phi0 },
                range: (lo, hi),
                period,
                ..ContinuationSpec::default()
            };
            match branch_through(&mut branches, &branch_spec, &orbit) {
                Ok(i) => Ok(Some(i)),
                Err(e @ QcarError::Interrupted { .. }) => Err(e),
                Err(_) => Ok(None),
            }
        };
        let from = place(jump.f_from, result.state_before(jump))?;
        let to = place(jump.f_to, result.state_after(jump))?;
        out.push(JumpBranches { from, to });
    }
    Ok((branches, out))
}
