//! A plan's run on the worker threads: members ordered and cut into blocks, each block
//! through its kernel, the outcomes gathered; the same for a road plan.

use std::collections::BTreeMap;

use rayon::prelude::*;

use super::CpuBackend;
use super::dispatch::{Kernel, RoadKernel};
use super::kernel::{Table, TangentOut, Vehicle, Window};
use super::pack::{block_size, kernel_vehicle, make_block, permute_chunks};
use super::real::Real;
use super::road::RoadBlock;
use super::simd::Vector;
use crate::backend::{Backend, Progress};
use crate::ensemble::road::{RoadOutcome, RoadPlan, RoadRun, wk_kernel_constants};
use crate::ensemble::{EnsembleResult, MemberOutcome, Plan, Precision, Spare, TangentResults};
use crate::ensemble::{filled, zeroed};
use crate::error::Result;
use crate::integrate::MemberStatus;
use crate::model::N_OBSERVABLES;

impl CpuBackend {
    /// Runs the plan with vectors `V` and the block kernel `kernel` made for them.
    /// Setting up blocks and gathering results run on the worker threads too: for short
    /// runs of big ensembles they are a real share of the time.
    pub(super) fn run_vectors<V: Vector>(
        &self,
        plan: &Plan<'_>,
        precision: Precision,
        progress: &dyn Progress,
        kernel: Kernel<V::Scalar>,
        spare: &mut Spare,
    ) -> Result<EnsembleResult> {
        let ensemble = plan.ensemble();
        let steps = plan.all_steps();
        let slots = plan.slots();
        let total = plan.total_periods();
        let tangents = plan.tangents();
        let window = Window {
            total_periods: total,
            record_start: plan.record_start(),
            tangents,
            progress,
        };
        let width = V::WIDTH;
        // Members ordered by (N, vehicle), cut into blocks within each group.
        let key = |i: usize| (steps[i], ensemble.members[i].vehicle);
        let mut order: Vec<usize> = (0..ensemble.len()).collect();
        let identity = order.is_sorted_by_key(|&i| key(i));
        if !identity {
            order.sort_by_key(|&i| key(i));
        }
        // Small ensembles (a continuation or sweep step holds a few dozen members) are cut
        // into as many blocks as there are threads, so they use every core; large ones
        // into blocks of BLOCK. (Lanes are independent: the cut changes no result.)
        let block = block_size(order.len(), self.thread_count(), width);
        let mut chunks: Vec<std::ops::Range<usize>> = Vec::new();
        let mut start = 0;
        for end in 1..=order.len() {
            if end == order.len() || end - start == block || key(order[end]) != key(order[start]) {
                chunks.push(start..end);
                start = end;
            }
        }
        let tables: BTreeMap<u32, Table<V::Scalar>> = plan
            .tables()
            .iter()
            .map(|t| (t.steps_per_period(), Table::new(t)))
            .collect();
        let vehicles: Vec<Vehicle<V::Scalar>> =
            plan.vehicles().iter().map(kernel_vehicle).collect();
        // Filled by `filled` and `zeroed`, which clear them first.
        let buffers = std::mem::take(spare);
        let work = || -> EnsembleResult {
            // Outcomes and points in block order, written in place by the blocks.
            let blank = MemberOutcome {
                final_state: [0.0; 4],
                min: [0.0; N_OBSERVABLES],
                max: [0.0; N_OBSERVABLES],
                status: MemberStatus::Ok,
                steps_per_period: 0,
                strobe_first: 0,
                strobe_len: 0,
                contact_lost_samples: 0,
            };
            // In the spare's buffers where they are large enough (no fresh pages).
            let Spare {
                members,
                strobe,
                monodromy,
                lyapunov,
            } = buffers;
            let per_member = |on: bool| if on { order.len() } else { 0 };
            let mut outcomes = filled(members, order.len(), blank);
            let mut strobe = zeroed(strobe, order.len() * slots);
            let mut monodromy = zeroed(monodromy, per_member(tangents.monodromy));
            let mut log_growth = zeroed(lyapunov, per_member(tangents.lyapunov));
            let mut jobs = Vec::with_capacity(chunks.len());
            let (mut rest_out, mut rest_strobe) = (&mut outcomes[..], &mut strobe[..]);
            let (mut rest_mono, mut rest_log) = (&mut monodromy[..], &mut log_growth[..]);
            for range in &chunks {
                let len = range.len();
                let (o, r) = std::mem::take(&mut rest_out).split_at_mut(len);
                let (p, q) = std::mem::take(&mut rest_strobe).split_at_mut(len * slots);
                let cut = |on: bool| if on { len } else { 0 };
                let (a, b) = std::mem::take(&mut rest_mono).split_at_mut(cut(tangents.monodromy));
                let (c, d) = std::mem::take(&mut rest_log).split_at_mut(cut(tangents.lyapunov));
                jobs.push((
                    range.clone(),
                    o,
                    p,
                    TangentOut {
                        monodromy: a,
                        log_growth: c,
                    },
                ));
                (rest_out, rest_strobe, rest_mono, rest_log) = (r, q, b, d);
            }
            // One block per task: rayon otherwise runs runs of neighbouring blocks as one
            // task, and at the end of a run one thread finished its share while the other
            // still ran such a run alone (8-13 ms of a 77 ms run on 2 threads).
            jobs.into_par_iter()
                .with_max_len(1)
                .for_each(|(range, out, points, tangent_out)| {
                    // A signal: the blocks not started yet are skipped (the run fails below).
                    if progress.stop_requested() {
                        return;
                    }
                    let members = &order[range];
                    let (n, vehicle) = key(members[0]);
                    let lanes = members.len().div_ceil(width) * width;
                    let block = make_block(plan, members, n, lanes, vehicles[vehicle]);
                    kernel(&block, &tables[&n], window, out, points, tangent_out);
                });
            // The Lyapunov exponent: the log-growth over the window's time, 1/s.
            for (g, &i) in log_growth.iter_mut().zip(&order) {
                *g /= plan.window_seconds(i);
            }
            let mut lyapunov = log_growth;
            if !identity {
                // Back to ensemble order.
                let mut position = vec![0; order.len()];
                for (k, &i) in order.iter().enumerate() {
                    position[i] = k;
                }
                permute_chunks(&mut outcomes, 1, &position);
                permute_chunks(&mut strobe, slots, &position);
                permute_chunks(&mut monodromy, 1, &position);
                permute_chunks(&mut lyapunov, 1, &position);
            }
            EnsembleResult::from_finished(plan, self.describe(), precision, outcomes, strobe)
                .with_tangents(TangentResults {
                    monodromy,
                    lyapunov,
                })
        };
        let result = self.pool.install(work)?;
        // Blocks skipped after a signal: the run stops here.
        progress.check_stop()?;
        Ok(result)
    }

    /// Runs a road plan with vectors `V` and the road kernel made for them: blocks of up
    /// to [`BLOCK`] consecutive roads at one speed, spread over the worker threads.
    pub(super) fn run_road_vectors<V: Vector>(
        &self,
        plan: &RoadPlan,
        precision: Precision,
        progress: &dyn Progress,
        kernel: RoadKernel<V::Scalar>,
    ) -> Result<RoadRun> {
        let width = V::WIDTH;
        let roads = &plan.roads;
        let of = V::Scalar::of;
        let work = || -> Vec<(Vec<usize>, Vec<RoadOutcome>)> {
            // In f64 the plan's tables themselves; in f32 one copy.
            let heights = V::Scalar::from_f64_slice(&roads.heights);
            let slopes = V::Scalar::from_f64_slice(&roads.scaled_slopes);
            let weights: Vec<Vec<[V::Scalar; 8]>> = plan
                .groups
                .iter()
                .map(|g| g.grid.weights.iter().map(|w| w.map(of)).collect())
                .collect();
            let filter = wk_kernel_constants().map(of);
            let vehicle = kernel_vehicle::<V::Scalar>(&plan.vehicle);
            // Members ordered by (speed group, road), cut into blocks of consecutive roads
            // (fewer than BLOCK where that gives every thread a block).
            let road_block = block_size(plan.members.len(), self.thread_count(), width);
            let mut order: Vec<usize> = (0..plan.members.len()).collect();
            order.sort_by_key(|&i| (plan.members[i].group, plan.members[i].road));
            let mut jobs: Vec<&[usize]> = Vec::new();
            let mut rest = &order[..];
            while let Some(&first) = rest.first() {
                let m0 = plan.members[first];
                let len = rest
                    .iter()
                    .enumerate()
                    .take(road_block)
                    .take_while(|&(j, &i)| {
                        let m = plan.members[i];
                        m.group == m0.group && m.road == m0.road + j
                    })
                    .count();
                let (block, tail) = rest.split_at(len);
                jobs.push(block);
                rest = tail;
            }
            // One block per task (see `run_vectors`).
            jobs.into_par_iter()
                .with_max_len(1)
                .map(|indices| {
                    let m0 = plan.members[indices[0]];
                    let group = &plan.groups[m0.group];
                    let members = indices.len();
                    let h = group.grid.step;
                    // Lanes start at a column that is a multiple of the width, so every
                    // vector's load stays within the columns (a multiple of 16).
                    let base = m0.road - m0.road % width;
                    let block = RoadBlock {
                        heights: &heights,
                        slopes: &slopes,
                        columns: roads.columns,
                        first_lane: base,
                        first_member_lane: m0.road - base,
                        members,
                        lanes: (m0.road + members - base).div_ceil(width) * width,
                        weights: &weights[m0.group],
                        steps_per_sample: group.grid.steps_per_sample as u64,
                        start: plan.start,
                        h: of(h),
                        hh: of(0.5 * h),
                        h6: of(h / 6.0),
                        transient_steps: group.transient_steps,
                        record_steps: group.record_steps,
                        vehicle,
                        filter,
                        wheel_load_n: plan.vehicle.coefficients.wheel_load,
                        progress,
                    };
                    let blank = RoadOutcome {
                        status: MemberStatus::Ok,
                        metrics: crate::integrate::road::RideMetrics::nan(),
                    };
                    let mut out = vec![blank; members];
                    if !progress.stop_requested() {
                        kernel(&block, &mut out);
                        progress.add(group.total_steps() * members as u64);
                    }
                    (indices.to_vec(), out)
                })
                .collect()
        };
        let blocks = self.pool.install(work)?;
        progress.check_stop()?;
        let blank = RoadOutcome {
            status: MemberStatus::Ok,
            metrics: crate::integrate::road::RideMetrics::nan(),
        };
        let mut outcomes = vec![blank; plan.members.len()];
        for (indices, out) in blocks {
            for (&i, o) in indices.iter().zip(out) {
                outcomes[i] = o;
            }
        }
        Ok(RoadRun {
            outcomes,
            backend: self.describe(),
            precision,
        })
    }
}
