//! The CPU backend: the core's f64 reference RK4, one member per task, parallel over
//! members with rayon. Each member follows the GPU kernel's algorithm step for step
//! (first stage shared with the observables, the same extremum refinement, the same
//! stroboscopic ring), so the two backends can be compared to rounding.

use std::collections::HashMap;

use rayon::prelude::*;

use super::{Backend, Progress};
use crate::analysis::Extrema;
use crate::ensemble::{
    Ensemble, EnsembleResult, MemberOutcome, Precision, RunConfig, member_steps,
};
use crate::error::Result;
use crate::integrate::{ForcingTable, MemberStatus, Rk4Member};
use crate::model::State;

/// The reference CPU backend.
#[derive(Debug, Clone, Default)]
pub struct ReferenceBackend {
    /// Worker threads; `None` uses rayon's default (one per core, or `RAYON_NUM_THREADS`).
    pub threads: Option<usize>,
}

impl ReferenceBackend {
    /// A backend on `threads` worker threads (`None`: all cores).
    pub fn new(threads: Option<usize>) -> Self {
        ReferenceBackend { threads }
    }

    fn thread_count(&self) -> usize {
        self.threads.unwrap_or_else(rayon::current_num_threads)
    }
}

/// Integrates one member with the ensemble algorithm. `ring` receives `y(kT)` in slot
/// `k % ring.len()`, `k = 0..=P`.
pub fn run_member(
    member: &Rk4Member<'_>,
    y0: State,
    config: &RunConfig,
    ring: &mut [State],
) -> (State, Extrema, MemberStatus) {
    let slots = ring.len() as u64;
    let total = config.total_periods();
    let record_start = config.transient_periods;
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
        format!("reference (f64 RK4, {} threads)", self.thread_count())
    }

    fn run(
        &self,
        ensemble: &Ensemble,
        config: &RunConfig,
        progress: &dyn Progress,
    ) -> Result<EnsembleResult> {
        ensemble.validate()?;
        config.validate()?;
        let steps = member_steps(ensemble, config.steps)?;
        let tables: HashMap<u32, ForcingTable> =
            steps.iter().map(|&n| (n, ForcingTable::new(n))).collect();
        let slots = config.strobe_slots();
        let total = config.total_periods();
        let mut rings = vec![[0.0; 4]; ensemble.len() * slots];
        let rings_out = &mut rings;
        let work = move || -> Vec<MemberOutcome> {
            ensemble
                .members
                .par_iter()
                .zip(steps.par_iter())
                .zip(rings_out.par_chunks_mut(slots))
                .map(|((m, &n), ring)| {
                    let member =
                        Rk4Member::new(&ensemble.vehicles[m.vehicle], &m.excitation, &tables[&n]);
                    let (final_state, extrema, status) = run_member(&member, m.y0, config, ring);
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
        let outcomes = super::in_pool(self.threads, work)?;
        Ok(EnsembleResult::from_rings(
            self.describe(),
            Precision::F64,
            total,
            config.transient_periods,
            slots,
            outcomes,
            rings,
        ))
    }
}
