//! Ensembles: many independent quarter cars integrated in lockstep, and what a run
//! returns for each of them.
//!
//! Every run starts at `t = 0` (forcing phase 0). A member's final state is taken at a
//! whole number of periods, i.e. again at phase 0, so a later run started from it
//! continues the same trajectory exactly: that is how studies chain runs (continuation,
//! convergence in chunks).

mod result;

pub(crate) use result::finish_member;
pub use result::{EnsembleResult, MemberOutcome};

use std::collections::BTreeMap;

use crate::error::{QcarError, Result};
use crate::integrate::{DEFAULT_MIN_STEPS_PER_PERIOD, steps_for_fast_mode};
use crate::model::params::MIN_STEPS_PER_PERIOD;
use crate::model::{Excitation, State, VehicleParams, linear};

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

    /// Number of members.
    pub fn len(&self) -> usize {
        self.members.len()
    }

    /// True without members.
    pub fn is_empty(&self) -> bool {
        self.members.is_empty()
    }

    /// Checks every vehicle and member (the field names say which member).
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
                .map_err(|e| prefix(e, &format!("vehicle[{i}].")))?;
        }
        for (i, m) in self.members.iter().enumerate() {
            m.excitation
                .validate()
                .map_err(|e| prefix(e, &format!("member[{i}].")))?;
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

fn prefix(e: QcarError, p: &str) -> QcarError {
    match e {
        QcarError::InvalidParameter {
            field,
            value,
            allowed,
        } => QcarError::InvalidParameter {
            field: format!("{p}{field}"),
            value,
            allowed,
        },
        other => other,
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
    Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, serde::Serialize, serde::Deserialize,
)]
pub enum Precision {
    /// 32-bit floats.
    F32,
    /// 64-bit floats.
    F64,
}

impl Precision {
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

/// Largest number of stroboscopic points kept per member.
pub const MAX_STROBE_KEEP: usize = 1 << 16;

/// What a run integrates: `transient_periods + record_periods` forcing periods from
/// `t = 0`; extremes are collected over the last `record_periods`; the last
/// `strobe_keep` stroboscopic points `y(kT)` (`k = 0..=P`) are kept.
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
}

impl Default for RunConfig {
    fn default() -> Self {
        RunConfig {
            steps: StepRule::default(),
            transient_periods: 100,
            record_periods: 4,
            strobe_keep: 16,
            precision: Precision::F64,
        }
    }
}

impl RunConfig {
    /// Total periods `P`.
    pub fn total_periods(&self) -> u64 {
        self.transient_periods.saturating_add(self.record_periods)
    }

    /// Number of stroboscopic points actually kept: `min(strobe_keep, P + 1)`.
    pub fn strobe_slots(&self) -> usize {
        let all = self.total_periods().saturating_add(1);
        self.strobe_keep
            .min(usize::try_from(all).unwrap_or(usize::MAX))
    }

    /// Checks the run's settings.
    pub fn validate(&self) -> Result<()> {
        if self.record_periods < 1 {
            return Err(QcarError::invalid(
                "record_periods",
                self.record_periods,
                ">= 1",
            ));
        }
        let total = self.transient_periods as u128 + self.record_periods as u128;
        if total >= u32::MAX as u128 {
            return Err(QcarError::invalid(
                "periods",
                total,
                format!("< {}", u32::MAX),
            ));
        }
        if !(1..=MAX_STROBE_KEEP).contains(&self.strobe_keep) {
            return Err(QcarError::invalid(
                "strobe_keep",
                self.strobe_keep,
                format!(">= 1 and <= {MAX_STROBE_KEEP}"),
            ));
        }
        match self.steps {
            StepRule::Fixed(n) | StepRule::Default { n_min: n } => {
                if (n as u64) < MIN_STEPS_PER_PERIOD {
                    return Err(QcarError::invalid(
                        "steps_per_period",
                        n,
                        format!(">= {MIN_STEPS_PER_PERIOD}"),
                    ));
                }
            }
        }
        Ok(())
    }
}

/// Largest step count per period a run accepts (the forcing table holds `2N + 1`
/// entries per distinct `N`).
pub const MAX_STEPS_PER_PERIOD: u32 = 1 << 24;

/// The steps per period of every member under `rule` (the fastest mode is computed once
/// per vehicle).
pub fn member_steps(ensemble: &Ensemble, rule: StepRule) -> Result<Vec<u32>> {
    let steps: Vec<u32> = match rule {
        StepRule::Fixed(n) => vec![n; ensemble.len()],
        StepRule::Default { n_min } => {
            let fast: Vec<f64> = ensemble
                .vehicles
                .iter()
                .map(linear::fastest_mode_hz)
                .collect::<Result<_>>()?;
            ensemble
                .members
                .iter()
                .map(|m| steps_for_fast_mode(fast[m.vehicle], m.excitation.f, n_min))
                .collect()
        }
    };
    if let Some((i, &n)) = steps
        .iter()
        .enumerate()
        .find(|(_, n)| **n > MAX_STEPS_PER_PERIOD)
    {
        return Err(QcarError::invalid(
            format!("member[{i}].steps_per_period"),
            n,
            format!(
                "<= {MAX_STEPS_PER_PERIOD} (raise f: {} Hz needs too many steps)",
                ensemble.members[i].excitation.f
            ),
        ));
    }
    Ok(steps)
}

/// Members grouped by their step count, smallest first: `N -> member indices`.
pub fn group_by_steps(steps: &[u32]) -> BTreeMap<u32, Vec<usize>> {
    let mut groups: BTreeMap<u32, Vec<usize>> = BTreeMap::new();
    for (i, &n) in steps.iter().enumerate() {
        groups.entry(n).or_default().push(i);
    }
    groups
}

/// `n` frequencies from `f_min` to `f_max` (Hz), evenly or log-spaced, ends included.
pub fn frequency_grid(f_min: f64, f_max: f64, n: usize, log: bool) -> Result<Vec<f64>> {
    for (name, v) in [("f_min", f_min), ("f_max", f_max)] {
        if !(v.is_finite() && v > 0.0) {
            return Err(QcarError::invalid(name, v, "finite and > 0 (Hz)"));
        }
    }
    crate::studies::axis("f", "n", f_min, f_max, n, log)
}
