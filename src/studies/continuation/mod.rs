//! Pseudo-arclength continuation of periodic orbits, in log f at a fixed amplitude or in
//! log phi0 at a fixed frequency: an adaptive predictor-corrector on the fixed points of
//! the stroboscopic map `P^K`, which passes through folds, with the stability of every
//! point from its Floquet multipliers and the bifurcations on the way located exactly:
//! folds (a real multiplier through +1), period doublings (-1) and Neimark-Sacker points
//! (a complex pair through the unit circle), each refined to 1e-8 in the parameter and
//! checked again with twice the steps per period.
//!
//! The unknowns are scaled, `z = y / (phi0, phi0 w, phi0, phi0 w)`, so that displacements
//! and velocities weigh alike in the arclength whatever the frequency and amplitude; the
//! parameter is `lambda = ln f` or `ln phi0`, and the corrector's `dG/dlambda` is the
//! discrete map's exact derivative (`integrate::tangent::monodromy_with_parameters`).

mod attractors;
mod events;
mod map;
mod palc;
mod switch;
mod tables;

pub use attractors::{
    AttractorSearch, FoundAttractor, ON_BRANCH_TOLERANCE, branch_through, continue_attractors,
    lies_on,
};
use map::Derivatives;
pub(in crate::studies) use map::ScaledMap;
use palc::continue_from;
pub(in crate::studies) use palc::{arclength_weights, next_step, unit_dot};

use nalgebra::Complex;

use super::StudyProgress;
use super::orbit::{FULL_RESOLUTION, Orbit, OrbitSpec, Resolution, find_orbit, tangent_steps_at};
use crate::backend::NoProgress;
use crate::error::{QcarError, Result};
use crate::integrate::tangent::ForcingParameter;
use crate::model::linear::check_forcing_frequency;
use crate::model::{Excitation, N_OBSERVABLES, State, VehicleParams};

/// What varies along a branch.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Parameter {
    /// The frequency (Hz), at the fixed amplitude `phi0` (m).
    Frequency {
        /// Ground amplitude, m.
        phi0: f64,
    },
    /// The amplitude (m), at the fixed frequency `f` (Hz).
    Amplitude {
        /// Forcing frequency, Hz.
        f: f64,
    },
}

impl Parameter {
    /// The forcing at parameter value `p` (Hz or m).
    pub fn excitation(&self, p: f64) -> Excitation {
        match *self {
            Parameter::Frequency { phi0 } => Excitation { phi0, f: p },
            Parameter::Amplitude { f } => Excitation { phi0: p, f },
        }
    }

    /// The value of the parameter in a forcing.
    pub fn value(&self, e: &Excitation) -> f64 {
        match self {
            Parameter::Frequency { .. } => e.f,
            Parameter::Amplitude { .. } => e.phi0,
        }
    }

    /// The forcing parameter it varies, for the map's derivatives.
    pub fn forcing_parameter(&self) -> ForcingParameter {
        match self {
            Parameter::Frequency { .. } => ForcingParameter::Frequency,
            Parameter::Amplitude { .. } => ForcingParameter::Amplitude,
        }
    }

    /// `f` or `phi0`, for errors and tables.
    pub fn name(&self) -> &'static str {
        match self {
            Parameter::Frequency { .. } => "f",
            Parameter::Amplitude { .. } => "phi0",
        }
    }
}

/// What to continue.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContinuationSpec {
    /// The vehicle.
    pub vehicle: VehicleParams,
    /// What varies.
    pub parameter: Parameter,
    /// The range of the parameter (Hz or m); the branch starts at the first end, on the
    /// orbit settled from rest, and ends when it leaves the range (see `follow_beyond`).
    pub range: (f64, f64),
    /// Period of the orbits, in forcing periods.
    pub period: usize,
    /// Where Newton's method looks for the first orbit (at the start of the range); `None`:
    /// the state settled from rest.
    pub start: Option<State>,
    /// Steps per forcing period; `None`: from the tangent stiffness of the orbits, raised
    /// where the branch stiffens.
    pub steps_per_period: Option<u32>,
    /// Most points on the branch.
    pub max_points: usize,
    /// Switch onto the period-doubled branch at the first period doubling.
    pub switch_at_period_doubling: bool,
    /// How far a branch that leaves the range is followed in case it turns back into it,
    /// as a factor on the range's ends (>= 1): with 3, a branch in f from 0.3 to 30 Hz is
    /// followed from 0.1 to 90 Hz, and a stretch outside the range belongs to the branch
    /// only where the branch comes back (a fold outside the range turns it back in; the
    /// folds it meets then are not missed). 1: the branch ends where it leaves the range.
    pub follow_beyond: f64,
}

/// [`ContinuationSpec::follow_beyond`] of the studies: a factor 3 beyond each end.
pub const FOLLOW_BEYOND: f64 = 3.0;

impl Default for ContinuationSpec {
    /// The case study's period-1 branch in f at 1 m from 0.3 to 30 Hz, the resolution
    /// from the orbits, at most 5000 points, followed a factor 3 beyond the range.
    fn default() -> Self {
        ContinuationSpec {
            vehicle: VehicleParams::default(),
            parameter: Parameter::Frequency { phi0: 1.0 },
            range: (0.3, 30.0),
            period: 1,
            start: None,
            steps_per_period: None,
            max_points: 5000,
            switch_at_period_doubling: false,
            follow_beyond: FOLLOW_BEYOND,
        }
    }
}

impl ContinuationSpec {
    /// Checks the specification.
    pub fn validate(&self) -> Result<()> {
        self.vehicle.validate()?;
        let name = self.parameter.name();
        let (a, b) = self.range;
        for (end, v) in [("min", a), ("max", b)] {
            if !(v.is_finite() && v > 0.0) {
                return Err(QcarError::invalid(
                    format!("{name}_{end}"),
                    v,
                    "finite and > 0",
                ));
            }
        }
        if a == b {
            return Err(QcarError::invalid(
                format!("{name}_max"),
                b,
                format!("!= {name}_min = {a}"),
            ));
        }
        // The slowest forcing's period must fit the RK4 step rule's bound (a subnormal
        // frequency asked for 2^32 steps a period, and their memory).
        let f_fast = crate::model::linear::fastest_mode_hz(&self.vehicle)?;
        let frequencies: Vec<(String, f64)> = match self.parameter {
            Parameter::Frequency { .. } => vec![("f_min".into(), a), ("f_max".into(), b)],
            Parameter::Amplitude { f } => vec![("f".into(), f)],
        };
        for (field, f) in frequencies {
            let n = crate::integrate::STEPS_PER_FAST_PERIOD * f_fast / f;
            if n.is_nan() || n > crate::integrate::MAX_STEPS_PER_PERIOD as f64 {
                return Err(QcarError::invalid(
                    field,
                    crate::error::number(f),
                    crate::integrate::slowest_forcing_text(f_fast),
                ));
            }
        }
        match self.parameter {
            Parameter::Frequency { phi0 } => {
                super::positive_amplitude("phi0", phi0)?;
                crate::model::linear::check_orbit_amplitude(&self.vehicle, "phi0", phi0)?;
                for (end, v) in [("min", a), ("max", b)] {
                    check_forcing_frequency(&self.vehicle, &format!("f_{end}"), v)?;
                }
            }
            Parameter::Amplitude { f } => {
                Excitation { phi0: 1.0, f }.validate()?;
                check_forcing_frequency(&self.vehicle, "f", f)?;
                for (end, v) in [("min", a), ("max", b)] {
                    super::positive_amplitude(&format!("phi0_{end}"), v)?;
                    crate::model::linear::check_orbit_amplitude(
                        &self.vehicle,
                        &format!("phi0_{end}"),
                        v,
                    )?;
                }
            }
        }
        if let Some(y) = &self.start {
            crate::model::linear::check_orbit_start(&self.vehicle, "y0", y)?;
        }
        // The slowest forcing of the range needs the most steps of a period.
        let slowest = match self.parameter {
            Parameter::Frequency { .. } => a.min(b),
            Parameter::Amplitude { f } => f,
        };
        super::orbit::check_steps_per_period(&self.vehicle, self.steps_per_period, slowest)?;
        if !(1..=32).contains(&self.period) {
            return Err(QcarError::invalid("period", self.period, ">= 1 and <= 32"));
        }
        if !(2..=100_000).contains(&self.max_points) {
            return Err(QcarError::invalid(
                "max_points",
                self.max_points,
                ">= 2 and <= 100000",
            ));
        }
        if !(self.follow_beyond.is_finite() && (1.0..=100.0).contains(&self.follow_beyond)) {
            return Err(QcarError::invalid(
                "follow_beyond",
                self.follow_beyond,
                ">= 1 and <= 100",
            ));
        }
        Ok(())
    }

    /// Whether the parameter value `p` (Hz or m) lies in the range.
    pub fn in_range(&self, p: f64) -> bool {
        let (a, b) = self.range;
        p >= a.min(b) * (1.0 - 1e-12) && p <= a.max(b) * (1.0 + 1e-12)
    }
}

/// One orbit of a branch.
#[derive(Debug, Clone, PartialEq)]
pub struct BranchPoint {
    /// The forcing.
    pub excitation: Excitation,
    /// Period of the orbit, forcing periods.
    pub period: usize,
    /// Fixed point of `P^K`, m and m/s.
    pub fixed_point: State,
    /// Minima of the observables over the orbit.
    pub min: [f64; N_OBSERVABLES],
    /// Maxima.
    pub max: [f64; N_OBSERVABLES],
    /// Fraction of the orbit with `F_t > W` (airborne with unilateral contact).
    pub contact_lost_fraction: f64,
    /// `max F_t / W - 1` over the orbit, `F_t` before any clamp: its zero is where the
    /// orbit starts to lose contact (see `orbit::OrbitSamples::lift_off_margin`).
    pub lift_off_margin: f64,
    /// Floquet multipliers, largest modulus first.
    pub multipliers: [Complex<f64>; 4],
    /// Steps per forcing period of the map.
    pub steps_per_period: u32,
}

impl BranchPoint {
    /// Largest multiplier modulus.
    pub fn max_abs_multiplier(&self) -> f64 {
        self.multipliers[0].norm()
    }

    /// Every multiplier inside the unit circle.
    pub fn is_stable(&self) -> bool {
        self.max_abs_multiplier() < 1.0
    }

    /// `(max - min)/2` of each observable.
    pub fn amplitudes(&self) -> [f64; N_OBSERVABLES] {
        std::array::from_fn(|c| 0.5 * (self.max[c] - self.min[c]))
    }
}

/// A bifurcation on a branch.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EventKind {
    /// A real multiplier through +1 where the branch turns back in the parameter: a
    /// saddle-node, an end of a hysteresis window.
    Fold,
    /// A real multiplier through +1 where the branch goes on: a branch point. The model is
    /// symmetric under `y -> -y` with a half-period shift, so its symmetric orbits lose
    /// stability to pairs of asymmetric ones here (a symmetry-breaking pitchfork).
    BranchPoint,
    /// A real multiplier through -1: a flip, the birth of a period-2K orbit.
    PeriodDoubling,
    /// A complex pair through the unit circle: a torus.
    NeimarkSacker,
    /// With unilateral contact, the orbit grazes the lift-off switch: the peak of its
    /// tyre force reaches the wheel load (`BranchPoint::lift_off_margin` through zero),
    /// so on one side the wheel stays on the road and on the other it leaves it for part
    /// of each period. The vector field is continuous there but its Jacobian jumps, so the
    /// multipliers change abruptly beyond it, and a sweep can leave its branch here with
    /// no smooth bifurcation.
    Contact,
}

impl EventKind {
    /// `fold`, `branch_point`, `period_doubling`, `neimark_sacker` or `contact`.
    pub fn label(&self) -> &'static str {
        match self {
            EventKind::Contact => "contact",
            EventKind::Fold => "fold",
            EventKind::BranchPoint => "branch_point",
            EventKind::PeriodDoubling => "period_doubling",
            EventKind::NeimarkSacker => "neimark_sacker",
        }
    }

    /// The abbreviation of continuation codes (MATCONT, AUTO-07p): `LP` (limit point,
    /// a fold), `BP`, `PD`, `NS`; `LO` (lift-off) for contact, which they do not have.
    pub fn abbreviation(&self) -> &'static str {
        match self {
            EventKind::Contact => "LO",
            EventKind::Fold => "LP",
            EventKind::BranchPoint => "BP",
            EventKind::PeriodDoubling => "PD",
            EventKind::NeimarkSacker => "NS",
        }
    }
}

/// A located bifurcation.
#[derive(Debug, Clone, PartialEq)]
pub struct Event {
    /// What it is.
    pub kind: EventKind,
    /// The orbit there, at the finest steps per period of its refinement.
    pub point: BranchPoint,
    /// It lies between branch points `after_point` and `after_point + 1`.
    pub after_point: usize,
    /// Its parameter value (Hz or m) at each steps per period tried, coarsest first: the
    /// branch's, then doubled until it moved by less than [`EVENT_TOLERANCE`] or after
    /// [`MAX_DOUBLINGS`] (only the branch's where the first doubling found no zero). The
    /// last is the event's value, that of `point`.
    pub refinement: Vec<(u32, f64)>,
}

pub use events::{EVENT_FLOOR, EVENT_TOLERANCE, MAX_DOUBLINGS};
pub use tables::{attractors_table, branch_table, events_table};

impl Event {
    /// The event's parameter value, Hz or m.
    pub fn value(&self) -> f64 {
        self.refinement.last().map_or(f64::NAN, |&(_, p)| p)
    }

    /// The relative change of the event's parameter in its last doubling of the steps per
    /// period; `None` where no doubling converged.
    pub fn relative_change_at_double_steps(&self) -> Option<f64> {
        match self.refinement.as_slice() {
            [.., (_, a), (_, b)] => Some((b / a - 1.0).abs()),
            _ => None,
        }
    }

    /// The estimated error of [`Event::value`], in the parameter's unit (Hz or m): its
    /// move in the last doubling of the steps, or [`EVENT_FLOOR`] of it, whichever is
    /// larger. The value is that of the finer count, whose error in RK4's asymptotic range
    /// is a fifteenth of that move, so the estimate errs high. `None` where no doubling
    /// converged.
    pub fn error_estimate(&self) -> Option<f64> {
        let p = self.value();
        self.relative_change_at_double_steps()
            .map(|r| r.max(EVENT_FLOOR) * p.abs())
    }

    /// Whether its refinement met [`EVENT_TOLERANCE`].
    pub fn refined(&self) -> bool {
        self.relative_change_at_double_steps()
            .is_some_and(|r| r <= EVENT_TOLERANCE)
    }
}

/// Why a branch ends where it does.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BranchEnd {
    /// It left the range (and did not come back within
    /// [`ContinuationSpec::follow_beyond`]).
    LeftRange,
    /// After the most points allowed.
    MaxPoints,
    /// The corrector failed even at the smallest step: a degenerate point, or a map that
    /// needs more steps per period.
    Stalled,
    /// It came back to its first point: a closed curve (an isola).
    Closed,
    /// It lost stability, where the continuation was asked to stop there.
    LostStability,
}

impl BranchEnd {
    /// `left_range`, `max_points`, `stalled`, `closed` or `lost_stability`.
    pub fn label(&self) -> &'static str {
        match self {
            BranchEnd::LeftRange => "left_range",
            BranchEnd::MaxPoints => "max_points",
            BranchEnd::Stalled => "stalled",
            BranchEnd::Closed => "closed",
            BranchEnd::LostStability => "lost_stability",
        }
    }
}

/// A continued branch and the bifurcations on it.
#[derive(Debug, Clone, PartialEq)]
pub struct Branch {
    /// What was continued.
    pub spec: ContinuationSpec,
    /// Its orbits, in the order of the continuation.
    pub points: Vec<BranchPoint>,
    /// Its bifurcations, in order.
    pub events: Vec<Event>,
    /// Bifurcations located beyond the range on a stretch that did not come back into it
    /// (not part of `points`), in order: where the branch would go next.
    pub beyond: Vec<Event>,
    /// The lowest and highest parameter values the continuation reached (Hz or m),
    /// stretches beyond the range included.
    pub reached: (f64, f64),
    /// Why it ends.
    pub end: BranchEnd,
    /// Why it ends at its first point, where it was continued both ways from an orbit
    /// inside the range ([`continue_through`]); `None` where it starts at the range's
    /// first end.
    pub start: Option<BranchEnd>,
    /// The period-doubled branch, when switched onto.
    pub doubled: Option<Box<Branch>>,
}

/// Continues the branch of `spec`.
pub fn continue_branch(spec: &ContinuationSpec) -> Result<Branch> {
    continue_branch_watched(spec, &NoProgress)
}

/// How the phases of the branch of spec `i` of `n` are named: `branch 2 of 3`, nothing
/// where there is one.
pub fn branch_label(i: usize, n: usize) -> String {
    match n {
        1 => String::new(),
        n => format!("branch {} of {n}", i + 1),
    }
}

/// The branches of `specs` (a continuation at several amplitudes: one spec each), each
/// continued from its start or, with `search`, from every periodic attractor a multistart
/// ensemble on `backend` finds; `progress(i)` hears of the `i`-th spec's phases. The
/// attractors found name their branch by its index among all the specs' branches.
pub fn continue_all<P: StudyProgress>(
    backend: &dyn crate::backend::Backend,
    specs: &[ContinuationSpec],
    search: Option<&AttractorSearch>,
    progress: impl Fn(usize) -> P,
) -> Result<(Vec<Branch>, Vec<FoundAttractor>)> {
    let mut continued = Vec::new();
    let mut found = Vec::new();
    for (i, spec) in specs.iter().enumerate() {
        let progress = progress(i);
        match search {
            Some(search) => {
                let (branches, mut attractors) =
                    continue_attractors(backend, spec, search, &progress)?;
                for a in &mut attractors {
                    a.branch = a.branch.map(|b| b + continued.len());
                }
                continued.extend(branches);
                found.extend(attractors);
            }
            None => {
                progress.phase("continuation points", 0);
                continued.push(continue_branch_watched(spec, &progress)?);
            }
        }
    }
    Ok((continued, found))
}

/// [`continue_branch`], counting each point of the branch (its period-doubled branch's
/// too) as a step of `progress`'s current phase as it is found.
pub fn continue_branch_watched(
    spec: &ContinuationSpec,
    progress: &dyn StudyProgress,
) -> Result<Branch> {
    continue_start(spec, ALONE, progress)
}

/// The points of the branch of `spec` as starting states for integrations that settle
/// them (a map's seeds): at [`SEED_RESOLUTION`] where `spec` gives no steps per period
/// (cheaper, the orbits a little less exact: within 1e-4 of the studies' resolution's
/// away from folds, tested), without events and without switching at a period doubling,
/// in the least work rather than the least time on idle cores.
pub fn continue_seeds(spec: &ContinuationSpec) -> Result<Branch> {
    continue_seeds_watched(spec, &NoProgress)
}

/// [`continue_seeds`], stopping when `progress`'s run is cancelled.
pub fn continue_seeds_watched(
    spec: &ContinuationSpec,
    progress: &dyn StudyProgress,
) -> Result<Branch> {
    continue_start(spec, SEEDS, progress)
}

/// How a continuation runs: whether it locates its events, how its map's parameter
/// derivatives are run, and how finely its orbits are resolved (where the steps per
/// period are not given).
#[derive(Clone, Copy)]
pub(super) struct Mode {
    pub(super) locate_events: bool,
    pub(super) derivatives: Derivatives,
    pub(super) resolution: Resolution,
    /// End the branch at the first step where it loses stability (after locating the
    /// events of that step).
    pub(super) stop_at_instability: bool,
}

/// A branch continued on its own, with its events.
pub(super) const ALONE: Mode = Mode {
    locate_events: true,
    derivatives: Derivatives::Beside,
    resolution: FULL_RESOLUTION,
    stop_at_instability: false,
};

/// The time resolution of seeds: half the studies' steps per fastest tangent period and
/// at least 100 per forcing period instead of 400. On the case study's branch at 1 m the
/// orbits lie within 5e-5 of the full resolution's, except within a few 1e-4 of a fold
/// (which the resolution shifts a little).
pub const SEED_RESOLUTION: Resolution = Resolution {
    per_fast_period: 30.0,
    min_per_period: 100,
};

/// Seeds: one of many branches continued at once, its points only.
const SEEDS: Mode = Mode {
    locate_events: false,
    derivatives: Derivatives::Fused,
    resolution: SEED_RESOLUTION,
    stop_at_instability: false,
};

/// Continues the branch through `orbit` (a period-`K` orbit of `spec.vehicle` at one end
/// of `spec.range`, the end it starts from) towards the other end, until it loses
/// stability: the branch's last point is then the first unstable one, and the events of
/// that last step are located. A branch that stays stable ends as any other.
pub fn continue_until_unstable(spec: &ContinuationSpec, orbit: &Orbit) -> Result<Branch> {
    spec.validate()?;
    let mode = Mode {
        stop_at_instability: true,
        ..ALONE
    };
    continue_from(
        spec,
        (orbit.period, mode),
        orbit.fixed_point,
        spec.range,
        orbit.steps_per_period,
        &NoProgress,
    )
}

/// Continues the branch through `orbit` (a period-`K` orbit of `spec.vehicle` inside
/// `spec.range`, such as an attractor a multistart ensemble found): first from it towards
/// the range's first end, then from it towards the other, joined into one branch in the
/// range's direction. Its points, events and [`Branch::reached`] are those of both halves;
/// [`Branch::end`] is why it ends at the far end, [`Branch::start`] why it ends at the
/// near one. A closed curve (an isola) is the first half alone.
pub fn continue_through(spec: &ContinuationSpec, orbit: &Orbit) -> Result<Branch> {
    continue_through_watched(spec, orbit, &NoProgress)
}

/// [`continue_through`], counting each point as a step of `progress`'s current phase.
pub fn continue_through_watched(
    spec: &ContinuationSpec,
    orbit: &Orbit,
    progress: &dyn StudyProgress,
) -> Result<Branch> {
    spec.validate()?;
    let p = spec.parameter.value(&orbit.excitation);
    if !spec.in_range(p) {
        return Err(QcarError::invalid(
            spec.parameter.name(),
            p,
            format!(
                "within the continuation's range {} .. {}",
                crate::error::number(spec.range.0),
                crate::error::number(spec.range.1)
            ),
        ));
    }
    let half = |towards: f64| {
        continue_from(
            spec,
            (orbit.period, ALONE),
            orbit.fixed_point,
            (p, towards),
            orbit.steps_per_period,
            progress,
        )
    };
    let back = half(spec.range.0)?;
    if back.end == BranchEnd::Closed {
        return Ok(Branch {
            start: Some(BranchEnd::Closed),
            ..back
        });
    }
    let on = half(spec.range.1)?;
    Ok(join(back, on))
}

/// `back` reversed, then `on` from its second point (both start on the same orbit).
fn join(back: Branch, on: Branch) -> Branch {
    let n_back = back.points.len();
    let mut points: Vec<BranchPoint> = back.points.into_iter().rev().collect();
    // An event between back's points a and a + 1 lies between the joined points
    // n_back - 2 - a and n_back - 1 - a; on's point i is the joined point n_back - 1 + i.
    let mut events: Vec<Event> = back
        .events
        .into_iter()
        .rev()
        .map(|e| Event {
            after_point: n_back.saturating_sub(2 + e.after_point),
            ..e
        })
        .collect();
    events.extend(on.events.into_iter().map(|e| Event {
        after_point: e.after_point + n_back - 1,
        ..e
    }));
    points.extend(on.points.into_iter().skip(1));
    let mut beyond = back.beyond;
    beyond.reverse();
    beyond.extend(on.beyond);
    Branch {
        spec: on.spec,
        points,
        events,
        beyond,
        reached: (
            back.reached.0.min(on.reached.0),
            back.reached.1.max(on.reached.1),
        ),
        start: Some(back.end),
        end: on.end,
        doubled: on.doubled.or(back.doubled),
    }
}

fn continue_start(
    spec: &ContinuationSpec,
    mode: Mode,
    progress: &dyn StudyProgress,
) -> Result<Branch> {
    spec.validate()?;
    let (p_start, p_end) = spec.range;
    let start = find_orbit(&OrbitSpec {
        vehicle: spec.vehicle,
        excitation: spec.parameter.excitation(p_start),
        period: spec.period,
        y0: spec.start,
        steps_per_period: spec.steps_per_period,
    })?;
    continue_from(
        spec,
        (spec.period, mode),
        start.fixed_point,
        (p_start, p_end),
        start.steps_per_period,
        progress,
    )
}

/// Steps per period a point needs (its tangent stiffness), for the branch's map.
pub(super) fn needed_steps(spec: &ContinuationSpec, point: &BranchPoint) -> Result<u32> {
    needed_steps_at(spec, point, FULL_RESOLUTION)
}

/// [`needed_steps`] at resolution `resolution`.
pub(super) fn needed_steps_at(
    spec: &ContinuationSpec,
    point: &BranchPoint,
    resolution: Resolution,
) -> Result<u32> {
    let d = point.max[2].abs().max(point.min[2].abs());
    let e = crate::model::linear::tyre_deflection_for_force(
        &spec.vehicle,
        point.max[3].abs().max(point.min[3].abs()),
    );
    tangent_steps_at(&spec.vehicle, point.excitation.f, (d, e), resolution)
}
