//! The reference backend: the f64 textbook RK4 of `integrate` (unfused [`Coefficients`]
//! forces), one member per task, parallel over members with rayon. Each member follows
//! the ensemble algorithm step for step (the first stage shared with the observables, the
//! extremum refinement of `analysis::extrema`, the stroboscopic ring), so the other
//! backends can be compared with it to rounding. It always computes in f64.
//!
//! [`Coefficients`]: crate::model::Coefficients

use rayon::prelude::*;

use super::{Backend, Pool, Progress};
use crate::analysis::Extrema;
use crate::ensemble::{Capabilities, EnsembleResult, MemberOutcome, Plan, Precision};
use crate::error::Result;
use crate::integrate::{MAX_STEPS_PER_PERIOD, MemberStatus, Rk4Member};
use crate::model::State;

/// The reference CPU backend.
#[derive(Debug, Clone, Default)]
pub struct ReferenceBackend {
    pool: Pool,
}

impl ReferenceBackend {
    /// A backend on `threads` worker threads (`None`: all cores).
    pub fn new(threads: Option<usize>) -> Self {
        ReferenceBackend {
            pool: Pool::new(threads),
        }
    }
}

/// Integrates one member with the ensemble algorithm over `total` periods, recording
/// extremes from period `record_start` on. `ring` receives `y(kT)` in slot
/// `k % ring.len()`, `k = 0..=total`.
pub fn run_member(
    member: &Rk4Member<'_>,
    y0: State,
    total: u64,
    record_start: u64,
    ring: &mut [State],
) -> (State, Extrema, MemberStatus) {
    let slots = ring.len() as u64;
    let n = member.steps_per_period();
    let mut y = y0;
    let mut extrema = Extrema::new();
    ring[0] = y0;
    for k in 0..total {
        let record = k >= record_start;
        for i in 0..n {
            let (next, f) = member.step_with_forces(&y, i);
            if record {
                extrema.push(&[y[0], y[2], f.travel, f.tyre_force, f.body_acc]);
            }
            if member.is_runaway(&next) {
                return (y, extrema, MemberStatus::Diverged { period: k });
            }
            y = next;
        }
        ring[((k + 1) % slots) as usize] = y;
    }
    (y, extrema, MemberStatus::Ok)
}

impl Backend for ReferenceBackend {
    fn describe(&self) -> String {
        format!("reference (f64 RK4, {} threads)", self.pool.threads())
    }

    fn capabilities(&self) -> Capabilities {
        Capabilities {
            name: "reference".into(),
            precisions: vec![Precision::F64],
            max_steps_per_period: MAX_STEPS_PER_PERIOD,
            adapter: None,
        }
    }

    fn run_plan(&self, plan: &Plan<'_>, progress: &dyn Progress) -> Result<EnsembleResult> {
        let precision = plan.precision_on(&self.capabilities())?;
        let ensemble = plan.ensemble();
        let (slots, total, start) = (plan.slots(), plan.total_periods(), plan.record_start());
        let mut rings = vec![[0.0; 4]; plan.len() * slots];
        let rings_out = &mut rings;
        let work = move || -> Vec<MemberOutcome> {
            ensemble
                .members
                .par_iter()
                .enumerate()
                .zip(rings_out.par_chunks_mut(slots))
                .map(|((i, m), ring)| {
                    let n = plan.steps(i);
                    let v = plan.vehicle(m.vehicle);
                    let member = Rk4Member::from_parts(
                        v.coefficients,
                        v.runaway_limit,
                        plan.member(i),
                        plan.table(n),
                    );
                    let (final_state, extrema, status) =
                        run_member(&member, m.y0, total, start, ring);
                    progress.add(total * n as u64);
                    MemberOutcome {
                        final_state,
                        min: extrema.min,
                        max: extrema.max,
                        status,
                        steps_per_period: n,
                        strobe_first: 0,
                        strobe_len: 0,
                    }
                })
                .collect()
        };
        let outcomes = self.pool.install(work)?;
        Ok(EnsembleResult::from_rings(
            plan,
            self.describe(),
            precision,
            outcomes,
            rings,
        ))
    }
}
