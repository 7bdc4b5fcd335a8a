//! A road ensemble as every engine runs it: one vehicle, the roads side by side
//! ([`RoadColumns`]), one time grid per speed ([`RoadGrid`]), and members that pair a
//! road with a speed. Every engine returns one [`RoadOutcome`] per member, in member
//! order.

use super::{Capabilities, Precision, VehicleConstants};
use crate::error::{QcarError, Result};
use crate::integrate::MemberStatus;
use crate::integrate::road::{RideMetrics, RoadGrid};
use crate::model::comfort::wk_sections;
use crate::model::road::RoadColumns;
use crate::model::{Coefficients, KernelConstants, VehicleParams};

/// Roads side by side come in multiples of this many columns: the widest vector (16 f32
/// lanes of AVX-512), so a vector of lanes on consecutive roads is one load.
pub const ROAD_COLUMN_MULTIPLE: usize = 16;

/// Steps a kernel integrates before it adds its partial sums of the metrics to the
/// member's totals: sums of 10^5 and more squares in f32 would lose digits, sums of a
/// few thousand then of their totals do not.
pub const ROAD_SUM_CHUNK: u64 = 4096;

/// The members at one speed.
#[derive(Debug, Clone, PartialEq)]
pub struct RoadGroup {
    /// Their time grid (speed, step, Hermite weights).
    pub grid: RoadGrid,
    /// Steps skipped before recording.
    pub transient_steps: u64,
    /// Steps recorded.
    pub record_steps: u64,
}

impl RoadGroup {
    /// All steps of a member of the group.
    pub fn total_steps(&self) -> u64 {
        self.transient_steps.saturating_add(self.record_steps)
    }
}

/// One member: a road and a speed group.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RoadMemberSpec {
    /// Column of its road.
    pub road: usize,
    /// Its speed group.
    pub group: usize,
}

/// A validated road ensemble.
#[derive(Debug, Clone, PartialEq)]
pub struct RoadPlan {
    /// The vehicle in both forms the engines use.
    pub vehicle: VehicleConstants,
    /// The roads.
    pub roads: RoadColumns,
    /// One group per speed.
    pub groups: Vec<RoadGroup>,
    /// The members.
    pub members: Vec<RoadMemberSpec>,
    /// The sample every member starts at.
    pub start: usize,
    /// The precision asked for.
    pub precision: Precision,
}

/// The ISO 2631-1 `Wk` filter as the kernels take it: per biquad section `a0`, `a1`,
/// `b0 - a0 b2`, `b1 - a1 b2`, `b2` (the rate `q0' = q1`, `q1' = u - a0 q0 - a1 q1`, the
/// output `(b0 - a0 b2) q0 + (b1 - a1 b2) q1 + b2 u`, as [`crate::model::comfort::Biquad`]).
pub fn wk_kernel_constants() -> [f64; 20] {
    let mut out = [0.0; 20];
    for (k, s) in wk_sections().iter().enumerate() {
        let [b2, b1, b0] = s.b;
        let [a1, a0] = s.a;
        out[5 * k..5 * k + 5].copy_from_slice(&[a0, a1, b0 - a0 * b2, b1 - a1 * b2, b2]);
    }
    out
}

impl RoadPlan {
    /// The plan of `vehicle` on `roads` (starting at sample 0) with the `groups`, one
    /// member per (road, group), road-major; checks that the roads cover every run.
    pub fn new(
        vehicle: &VehicleParams,
        roads: RoadColumns,
        groups: Vec<RoadGroup>,
        precision: Precision,
    ) -> Result<Self> {
        let start = 0;
        for g in &groups {
            let needed = g.grid.samples_read(start, g.total_steps());
            if needed > roads.samples {
                return Err(QcarError::Internal(format!(
                    "a run at {} m/s reads {needed} road samples, the tables hold {}",
                    g.grid.speed, roads.samples
                )));
            }
            if g.total_steps() > u32::MAX as u64 {
                return Err(QcarError::invalid(
                    "duration",
                    format!("{} steps", g.total_steps()),
                    format!("at most {} RK4 steps per member", u32::MAX),
                ));
            }
        }
        let members = (0..roads.roads)
            .flat_map(|road| (0..groups.len()).map(move |group| RoadMemberSpec { road, group }))
            .collect();
        Ok(RoadPlan {
            vehicle: VehicleConstants {
                coefficients: Coefficients::from(vehicle),
                kernel: KernelConstants::from(vehicle),
                runaway_limit: vehicle.runaway_limit(),
            },
            roads,
            groups,
            members,
            start,
            precision,
        })
    }

    /// Member-steps of the whole run.
    pub fn member_steps(&self) -> u64 {
        self.members
            .iter()
            .map(|m| self.groups[m.group].total_steps())
            .sum()
    }

    /// The precision an engine with `caps` runs this plan in.
    pub fn precision_on(&self, caps: &Capabilities) -> Result<Precision> {
        caps.runs(self.precision)
            .ok_or_else(|| QcarError::UnsupportedPrecision {
                backend: caps.name.clone(),
                precision: self.precision.label(),
                missing: "SHADER_F64",
            })
    }
}

/// How one member's run ended and its metrics.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RoadOutcome {
    /// Ok or diverged (at a step).
    pub status: MemberStatus,
    /// The metrics (NaN when it diverged).
    pub metrics: RideMetrics,
}

/// An engine's answer: one outcome per member in plan order.
#[derive(Debug, Clone, PartialEq)]
pub struct RoadRun {
    /// The outcomes.
    pub outcomes: Vec<RoadOutcome>,
    /// The engine, in words.
    pub backend: String,
    /// The precision it ran in.
    pub precision: Precision,
}
