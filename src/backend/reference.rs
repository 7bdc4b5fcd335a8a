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
use crate::ensemble::road::{RoadOutcome, RoadPlan, RoadRun};
use crate::ensemble::{
    Capabilities, EnsembleResult, MemberOutcome, Plan, Precision, TangentResults, Tangents,
};
use crate::error::Result;
use crate::integrate::road::RoadMember;
use crate::integrate::tangent::IDENTITY;
use crate::integrate::{MAX_STEPS_PER_PERIOD, MemberStatus, Rk4Member, with_avx2};
use crate::model::{Matrix, State, state_norm};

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

/// What one member's run produced.
pub struct MemberRun {
    /// Final state (or the last good one).
    pub state: State,
    /// Extremes over the recorded window.
    pub extrema: Extrema,
    /// Whether all periods were integrated.
    pub status: MemberStatus,
    /// The monodromy over the last `K` periods, when asked for.
    pub monodromy: Option<Matrix>,
    /// The largest Lyapunov exponent over the window (1/s), when asked for.
    pub lyapunov: Option<f64>,
    /// Samples of the window with `F_t > W` (see `MemberOutcome::contact_lost_samples`).
    pub contact_lost_samples: u64,
}

pub use crate::ensemble::LYAPUNOV_START;

with_avx2! {
    /// Integrates one member with the ensemble algorithm over `total` periods, recording
    /// extremes from period `record_start` on (`periods = (total, record_start)`; compiled for
    /// AVX2 where the CPU has it, the same operations bit for bit). `ring` receives `y(kT)` in
    /// slot `k % ring.len()`, `k = 0..=total`. With `tangents`, the same steps carry the
    /// monodromy's columns through the last `K` periods and a Lyapunov vector through every
    /// period, renormalised at each period's end, whose growth is summed over the recorded
    /// window (`window_s` long, s). The transient aligns the vector with the most
    /// expanding direction, so that the window measures the exponent and not the start
    /// vector's transient growth (mixing metres and metres per second).
    pub fn run_member(
        member: &Rk4Member<'_>,
        y0: State,
        periods: (u64, u64),
        tangents: Tangents,
        window_s: f64,
        ring: &mut [State],
    ) -> MemberRun {
        let (total, record_start) = periods;
        let slots = ring.len() as u64;
        let n = member.steps_per_period();
        let mut y = y0;
        let mut extrema = Extrema::new();
        // Columns 0..4: the monodromy (in the last K periods); then the Lyapunov vector.
        let mut columns = [[0.0; 4]; 5];
        columns[4] = LYAPUNOV_START;
        let mut log_growth = 0.0;
        let mut lost = 0u64;
        ring[0] = y0;
        let fail = |y, extrema, k, lost| MemberRun {
            state: y,
            extrema,
            status: MemberStatus::Diverged { period: k },
            monodromy: None,
            lyapunov: None,
            contact_lost_samples: lost,
        };
        for k in 0..total {
            let record = k >= record_start;
            let monodromy = tangents.monodromy && k + tangents.monodromy_window() >= total;
            if tangents.monodromy && k + tangents.monodromy_window() == total {
                columns[..4].copy_from_slice(&IDENTITY);
            }
            // The columns this period carries: the monodromy's, the Lyapunov vector, or both.
            let lyapunov = tangents.lyapunov;
            let range = match (monodromy, lyapunov) {
                (true, true) => 0..5,
                (true, false) => 0..4,
                (false, true) => 4..5,
                (false, false) => 0..0,
            };
            for i in 0..n {
                let (next, f) =
                    member.step_with_forces_and_tangents(&y, i, &mut columns[range.clone()]);
                if record {
                    extrema.push(&[y[0], y[2], f.travel, f.tyre_force, f.body_acc]);
                    lost += u64::from(f.contact_lost);
                }
                if member.is_runaway(&next) {
                    return fail(y, extrema, k, lost);
                }
                y = next;
            }
            if lyapunov {
                let v = columns[4];
                let norm = state_norm(&v);
                if !(norm.is_finite() && norm > 0.0) {
                    return fail(y, extrema, k, lost);
                }
                if record {
                    log_growth += norm.ln();
                }
                let scale = 1.0 / norm;
                columns[4] = v.map(|x| x * scale);
            }
            ring[((k + 1) % slots) as usize] = y;
        }
        // The columns are those of D P: transposed into the row-major matrix.
        let monodromy = tangents
            .monodromy
            .then(|| std::array::from_fn(|r| std::array::from_fn(|q| columns[q][r])));
        MemberRun {
            state: y,
            extrema,
            status: MemberStatus::Ok,
            monodromy,
            lyapunov: tangents.lyapunov.then(|| log_growth / window_s),
            contact_lost_samples: lost,
        }
    }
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
            tangents: true,
        }
    }

    fn run_road(&self, plan: &RoadPlan, progress: &dyn Progress) -> Result<RoadRun> {
        let precision = plan.precision_on(&self.capabilities())?;
        let work = || -> Result<Vec<RoadOutcome>> {
            plan.members
                .par_iter()
                .map(|m| {
                    progress.check_stop()?;
                    let g = &plan.groups[m.group];
                    let member = RoadMember {
                        coeffs: plan.vehicle.coefficients,
                        runaway_limit: plan.vehicle.runaway_limit,
                        roads: &plan.roads,
                        road: m.road,
                        grid: &g.grid,
                        start: plan.start,
                        transient_steps: g.transient_steps,
                        record_steps: g.record_steps,
                    };
                    let (status, metrics) = member.run();
                    progress.add(g.total_steps());
                    Ok(RoadOutcome { status, metrics })
                })
                .collect()
        };
        Ok(RoadRun {
            outcomes: self.pool.install(work)??,
            backend: self.describe(),
            precision,
        })
    }

    fn run_plan(&self, plan: &Plan<'_>, progress: &dyn Progress) -> Result<EnsembleResult> {
        let precision = plan.precision_on(&self.capabilities())?;
        let ensemble = plan.ensemble();
        let (slots, total, start) = (plan.slots(), plan.total_periods(), plan.record_start());
        let mut rings = vec![[0.0; 4]; plan.len() * slots];
        let rings_out = &mut rings;
        let tangents = plan.tangents();
        let work = move || -> Vec<(MemberOutcome, Option<Matrix>, Option<f64>)> {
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
                    let run = run_member(
                        &member,
                        m.y0,
                        (total, start),
                        tangents,
                        plan.window_seconds(i),
                        ring,
                    );
                    progress.add(total * n as u64);
                    let outcome = MemberOutcome {
                        final_state: run.state,
                        min: run.extrema.min,
                        max: run.extrema.max,
                        status: run.status,
                        steps_per_period: n,
                        strobe_first: 0,
                        strobe_len: 0,
                        contact_lost_samples: run.contact_lost_samples,
                    };
                    (outcome, run.monodromy, run.lyapunov)
                })
                .collect()
        };
        let runs = self.pool.install(work)?;
        let nan = [[f64::NAN; 4]; 4];
        let tangent_results = TangentResults {
            monodromy: if tangents.monodromy {
                runs.iter().map(|r| r.1.unwrap_or(nan)).collect()
            } else {
                Vec::new()
            },
            lyapunov: if tangents.lyapunov {
                runs.iter().map(|r| r.2.unwrap_or(f64::NAN)).collect()
            } else {
                Vec::new()
            },
        };
        let outcomes = runs.into_iter().map(|r| r.0).collect();
        Ok(
            EnsembleResult::from_rings(plan, self.describe(), precision, outcomes, rings)
                .with_tangents(tangent_results),
        )
    }
}
