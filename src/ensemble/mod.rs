//! Ensembles: many independent quarter cars integrated in lockstep, what a run is asked
//! to do ([`RunConfig`]), the [`Plan`] every backend runs, and what a run returns for each
//! member ([`EnsembleResult`]).
//!
//! Every run starts at `t = 0` (forcing phase 0). A member's final state is taken at a
//! whole number of periods, i.e. again at phase 0, so a later run started from it
//! continues the same trajectory exactly: that is how studies chain runs (continuation,
//! convergence in chunks).

mod axis;
mod plan;
mod result;
pub mod road;

pub use axis::{MAX_AXIS_POINTS, axis, check_axis_count, frequency_grid};
pub use plan::{Capabilities, KernelMember, Plan, VehicleConstants};
pub use result::{EnsembleResult, MemberOutcome, Spare, TangentResults};
pub(crate) use result::{filled, zeroed};
pub(crate) use result::{finish_member, ring_shift};

use crate::error::{QcarError, Result};
use crate::integrate::DEFAULT_MIN_STEPS_PER_PERIOD;
use crate::model::{Excitation, State, VehicleParams};

/// One member: its forcing, its initial state and which vehicle it is.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Member {
    /// Ground input (`phi0` m, `f` Hz).
    pub excitation: Excitation,
    /// State at `t = 0` (m, m/s).
    pub y0: State,
    /// Index into [`Ensemble::vehicles`].
    pub vehicle: usize,
}

/// A list of members and the vehicles they use. Members share vehicles by index, so the
/// common case (one vehicle) stays small; parameter studies add one vehicle per value.
#[derive(Debug, Clone, PartialEq)]
pub struct Ensemble {
    /// The distinct vehicles; index 0 is the default for [`Ensemble::push`].
    pub vehicles: Vec<VehicleParams>,
    /// The members.
    pub members: Vec<Member>,
}

impl Ensemble {
    /// An empty ensemble whose default vehicle is `vehicle`.
    pub fn new(vehicle: VehicleParams) -> Self {
        Ensemble {
            vehicles: vec![vehicle],
            members: Vec::new(),
        }
    }

    /// Adds a member of the default vehicle.
    pub fn push(&mut self, excitation: Excitation, y0: State) {
        self.members.push(Member {
            excitation,
            y0,
            vehicle: 0,
        });
    }

    /// Adds a vehicle and returns its index.
    pub fn add_vehicle(&mut self, vehicle: VehicleParams) -> usize {
        self.vehicles.push(vehicle);
        self.vehicles.len() - 1
    }

    /// The ensemble of members `i` of this one (with their vehicles) started from `y0`,
    /// for each `(i, y0)` of `starts` in order: the members a study runs on from where
    /// they stopped.
    pub fn restarted(&self, starts: impl IntoIterator<Item = (usize, State)>) -> Ensemble {
        Ensemble {
            vehicles: self.vehicles.clone(),
            members: starts
                .into_iter()
                .map(|(i, y0)| Member {
                    y0,
                    ..self.members[i]
                })
                .collect(),
        }
    }

    /// Number of members.
    pub fn len(&self) -> usize {
        self.members.len()
    }

    /// True without members.
    pub fn is_empty(&self) -> bool {
        self.members.is_empty()
    }

    /// Checks every vehicle and member (the field names say which member). [`Plan::new`]
    /// runs it; studies call it to fail before any work.
    pub fn validate(&self) -> Result<()> {
        if self.members.is_empty() {
            return Err(QcarError::invalid("members", 0, ">= 1"));
        }
        if self.members.len() > u32::MAX as usize {
            return Err(QcarError::invalid(
                "members",
                self.members.len(),
                format!("<= {}", u32::MAX),
            ));
        }
        for (i, v) in self.vehicles.iter().enumerate() {
            v.validate()
                .map_err(|e| e.with_field_prefix(&format!("vehicle[{i}].")))?;
        }
        for (i, m) in self.members.iter().enumerate() {
            m.excitation
                .validate()
                .map_err(|e| e.with_field_prefix(&format!("member[{i}].")))?;
            if !m.y0.iter().all(|v| v.is_finite()) {
                return Err(QcarError::invalid(
                    format!("member[{i}].y0"),
                    format!("{:?}", m.y0),
                    "four finite numbers (m, m/s)",
                ));
            }
            if m.vehicle >= self.vehicles.len() {
                return Err(QcarError::invalid(
                    format!("member[{i}].vehicle"),
                    m.vehicle,
                    format!("< {} (the number of vehicles)", self.vehicles.len()),
                ));
            }
        }
        Ok(())
    }
}

/// How many RK4 steps each member takes per forcing period.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum StepRule {
    /// The core's rule per member: `max(n_min, ceil(60 f_fast / f))`.
    Default {
        /// Floor of the rule.
        n_min: u32,
    },
    /// The same count for every member.
    Fixed(u32),
}

impl Default for StepRule {
    fn default() -> Self {
        StepRule::Default {
            n_min: DEFAULT_MIN_STEPS_PER_PERIOD,
        }
    }
}

/// Floating-point precision of a run.
#[derive(
    Debug,
    Clone,
    Copy,
    Default,
    PartialEq,
    Eq,
    Hash,
    PartialOrd,
    Ord,
    serde::Serialize,
    serde::Deserialize,
)]
pub enum Precision {
    /// 32-bit floats.
    F32,
    /// 64-bit floats (the default: the studies' tolerances are set for it).
    #[default]
    F64,
}

impl Precision {
    /// The largest finite real of the precision, as f64 (exact): the kernels' initial
    /// extremes, their bound on |v| and, with smooth contact, the tyre clamp that never
    /// acts.
    pub fn largest(self) -> f64 {
        match self {
            Precision::F32 => f32::MAX as f64,
            Precision::F64 => f64::MAX,
        }
    }

    /// `f32` or `f64`.
    pub fn label(&self) -> &'static str {
        match self {
            Precision::F32 => "f32",
            Precision::F64 => "f64",
        }
    }

    /// Bytes per real number.
    pub fn bytes(&self) -> u64 {
        match self {
            Precision::F32 => 4,
            Precision::F64 => 8,
        }
    }

    /// A period-detection tolerance above this precision's rounding noise on
    /// stroboscopic points (1e-6 in f64, 1e-4 in f32).
    pub fn period_tolerance(&self) -> f64 {
        match self {
            Precision::F32 => 1e-4,
            Precision::F64 => 1e-6,
        }
    }
}

/// Tangent dynamics a run carries beside the state, per member, with the same RK4
/// stages (so they are exact derivatives of the discrete map).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
pub struct Tangents {
    /// The monodromy over the last `K` periods ([`Tangents::monodromy_window`]), `D P^K`
    /// at `y((P - K) T)`: its eigenvalues are the Floquet multipliers of a period-K orbit.
    pub monodromy: bool,
    /// `K`, the periods the monodromy spans (0 or 1: the last period); at most the
    /// recorded window.
    #[serde(default)]
    pub monodromy_periods: u32,
    /// The largest Lyapunov exponent over the recorded window (1/s): a tangent vector
    /// carried from the run's start (the transient aligns it with the most expanding
    /// direction), renormalised at the end of every period, its log-growth over the
    /// window divided by the window's time.
    pub lyapunov: bool,
}

impl Tangents {
    /// True when the run carries any tangent.
    pub fn any(&self) -> bool {
        self.monodromy || self.lyapunov
    }

    /// The periods the monodromy spans: `max(1, monodromy_periods)`.
    pub fn monodromy_window(&self) -> u64 {
        self.monodromy_periods.max(1) as u64
    }
}

/// The Lyapunov vector's start in every engine: every component excited, unit length
/// (as `integrate::tangent::largest_lyapunov`).
pub const LYAPUNOV_START: crate::model::State = [0.5, 0.5, 0.5, 0.5];

/// Largest number of stroboscopic points kept per member.
pub const MAX_STROBE_KEEP: usize = 1 << 16;

/// Checks `p_max` (the longest period searched): at least 1, and at most a quarter of the stroboscopic points a run
/// keeps (detection compares the last 4 p_max points; the bound keeps that window and the
/// search over periods finite: u64::MAX used to hang `strobe` and overflow `simulate`).
pub fn validate_p_max(p_max: usize) -> Result<()> {
    crate::model::params::validate_count("p_max", p_max as u64, 1)?;
    let most = MAX_STROBE_KEEP / 4;
    if p_max > most {
        return Err(QcarError::invalid(
            "p_max",
            p_max,
            format!("<= {most} (period detection keeps the last 4 p_max points)"),
        ));
    }
    Ok(())
}

/// What a run integrates: `transient_periods + record_periods` forcing periods from
/// `t = 0`; extremes are collected over the last `record_periods`; the last
/// `strobe_keep` stroboscopic points `y(kT)` (`k = 0..=P`) are kept. [`Plan::new`] checks
/// it and derives the totals.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RunConfig {
    /// Steps per forcing period.
    pub steps: StepRule,
    /// Periods integrated before the recorded window.
    pub transient_periods: u64,
    /// Periods of the recorded window (>= 1).
    pub record_periods: u64,
    /// Stroboscopic points kept per member (>= 1; all of them when `>= P + 1`).
    pub strobe_keep: usize,
    /// Floating-point precision.
    pub precision: Precision,
    /// Tangent dynamics to carry (none by default).
    pub tangents: Tangents,
}

impl RunConfig {
    /// Host bytes one member of a run under this configuration holds at the run's peak:
    /// its definition and step count, and its outcome, kept stroboscopic points and
    /// tangent results twice (the backends sort their results back into member order).
    /// The studies add what they keep per member besides.
    pub fn host_bytes_per_member(&self) -> u64 {
        use std::mem::size_of;
        let periods = self
            .transient_periods
            .saturating_add(self.record_periods)
            .saturating_add(1);
        let slots = (self.strobe_keep as u64).min(periods);
        let tangents = if self.tangents.monodromy {
            size_of::<crate::model::Matrix>() as u64
        } else {
            0
        } + if self.tangents.lyapunov { 8 } else { 0 };
        let result = (size_of::<MemberOutcome>() as u64)
            .saturating_add(slots.saturating_mul(size_of::<State>() as u64))
            .saturating_add(tangents);
        // The member, its step count, and the two index lists of the sort.
        (size_of::<Member>() as u64 + 4 + 16).saturating_add(result.saturating_mul(2))
    }
}

impl Default for RunConfig {
    fn default() -> Self {
        RunConfig {
            steps: StepRule::default(),
            transient_periods: 100,
            record_periods: 4,
            strobe_keep: 16,
            precision: Precision::F64,
            tangents: Tangents::default(),
        }
    }
}
