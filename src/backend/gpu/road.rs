//! The road ensemble on the GPU (shaders/road.wgsl): the Rust mirror of its bindings and
//! strides, how a [`RoadPlan`] is packed into them, the dispatch loop and the read-back.
//! A unit test parses the shader with naga and checks it against this module.
//!
//! Device memory: the roads side by side, `2 r` bytes per sample per road (`r` = 4 or 8
//! bytes per real), shared by every member; per member `(3 + 18) r + 40` bytes (its
//! step sizes, indices, state with the running sums, status) and a read-back copy of
//! state and status, `18 r + 16`; the Hermite weights, `16 p r` per speed.

use std::collections::VecDeque;

use rayon::prelude::*;

use super::layout::{VEHICLE_STRIDE, put_reals, put_u32, real_at, u32_at, vehicle_record};
use super::{GpuBackend, PARALLEL_FILL_RECORDS};
use crate::backend::Progress;
use crate::ensemble::Precision;
use crate::ensemble::road::{ROAD_SUM_CHUNK, RoadOutcome, RoadPlan, RoadRun, wk_kernel_constants};
use crate::error::{QcarError, Result};
use crate::integrate::MemberStatus;
use crate::integrate::road::RideMetrics;

/// Reals of the `Wk` filter after the vehicle in the constants binding.
pub const FILTER_REALS: usize = 20;
/// Reals per member: h, h/2, h/6 (s).
pub const ROAD_MEMBER_REAL_STRIDE: usize = 3;
/// u32 per member: road column, steps per sample, weights offset, transient steps, all
/// steps, start sample.
pub const ROAD_MEMBER_U32_STRIDE: usize = 6;
/// Reals per member state: y (4), filter (8), four sums of squares, two peaks.
pub const ROAD_STATE_STRIDE: usize = 18;
/// u32 per member status: diverged flag, its step, lost samples (two words).
pub const ROAD_STATUS_STRIDE: usize = 4;
/// The road kernel's bindings, in order: uniform, constants, member reals, member u32,
/// road, weights, state, status.
pub const ROAD_BINDINGS: [u32; 8] = [0, 1, 2, 3, 4, 5, 6, 7];

/// The uniform block of one road dispatch (`RoadDispatch` in the shader).
#[repr(C)]
#[derive(Debug, Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
pub struct RoadDispatchParams {
    /// Members in the batch.
    pub member_count: u32,
    /// The first step of this dispatch.
    pub first_step: u32,
    /// Steps of this dispatch.
    pub steps: u32,
    /// Roads side by side.
    pub columns: u32,
}

/// Device bytes per member, for memory estimates.
pub fn road_member_device_bytes(precision: Precision) -> u64 {
    let r = precision.bytes();
    (ROAD_MEMBER_REAL_STRIDE + 2 * ROAD_STATE_STRIDE) as u64 * r
        + 4 * (ROAD_MEMBER_U32_STRIDE + 2 * ROAD_STATUS_STRIDE) as u64
}

impl GpuBackend {
    /// Runs a road plan: members in batches that fit the adapter's bindings, each batch
    /// through spans of steps, one dispatch per span.
    pub(super) fn run_road_plan(
        &self,
        plan: &RoadPlan,
        progress: &dyn Progress,
    ) -> Result<RoadRun> {
        let precision = plan.precision_on(&crate::backend::Backend::capabilities(self))?;
        let device = &self.device;
        let limits = self.limits();
        let r = precision.bytes() as usize;
        let road_bytes = (plan.roads.samples * plan.roads.columns * 2 * r) as u64;
        if road_bytes > limits.binding_bytes {
            return Err(QcarError::invalid(
                "realizations",
                format!(
                    "{} (road tables of {})",
                    plan.roads.roads,
                    crate::error::bytes(road_bytes)
                ),
                format!(
                    "road tables within {}'s largest binding, {} (fewer realisations or a shorter run; the CPU backend has no such limit)",
                    limits.adapter,
                    crate::error::bytes(limits.binding_bytes)
                ),
            ));
        }
        let pipeline = device.road_pipeline(precision)?;
        if let Ok(mut p) = self.peak_bytes.lock() {
            *p = None;
        }
        let big = precision.largest();
        let mut constants: Vec<f64> = vehicle_record(&plan.vehicle, big).to_vec();
        constants.extend_from_slice(&wk_kernel_constants());
        debug_assert_eq!(constants.len(), VEHICLE_STRIDE + FILTER_REALS);
        let mut offsets = Vec::with_capacity(plan.groups.len());
        let mut weights: Vec<f64> = Vec::new();
        for g in &plan.groups {
            offsets.push((weights.len() / 8) as u32);
            weights.extend(g.grid.weights.iter().flatten());
        }
        let mut scratch = Vec::new();
        let (constant_buf, road_buf, weight_buf) = device.scoped("uploading the roads", || {
            let road = &plan.roads;
            (
                device.storage_with(
                    "road constants",
                    constants.len() * r,
                    false,
                    &mut scratch,
                    |d| put_reals(d, &constants, precision),
                ),
                device.storage_with("roads", road_bytes as usize, false, &mut scratch, |d| {
                    d.par_chunks_mut(2 * r)
                        .with_min_len(PARALLEL_FILL_RECORDS)
                        .enumerate()
                        .for_each(|(k, d)| {
                            put_reals(d, &[road.heights[k], road.scaled_slopes[k]], precision)
                        })
                }),
                device.storage_with(
                    "road weights",
                    weights.len() * r,
                    false,
                    &mut scratch,
                    |d| put_reals(d, &weights, precision),
                ),
            )
        })?;
        // Members per batch: the state binding, the per-dispatch work and the grid bound it.
        let per_member_state = (ROAD_STATE_STRIDE * r) as u64;
        let wg = self.options.workgroup_size as u64;
        let most = (limits.binding_bytes / per_member_state)
            .min(limits.max_workgroups * wg)
            .min(limits.max_batch_bytes / road_member_device_bytes(precision).max(1))
            .max(1) as usize;
        // Neighbouring invocations at one speed on consecutive roads: they read one sample
        // and one set of weights, and the roads' columns side by side.
        let mut order: Vec<usize> = (0..plan.members.len()).collect();
        order.sort_by_key(|&i| (plan.members[i].group, plan.members[i].road));
        let blank = RoadOutcome {
            status: MemberStatus::Ok,
            metrics: RideMetrics::nan(),
        };
        let mut outcomes = vec![blank; plan.members.len()];
        for indices in order.chunks(most) {
            let batch: Vec<_> = indices.iter().map(|&i| plan.members[i]).collect();
            let batch = &batch[..];
            let count = batch.len();
            let fill_reals = |d: &mut [u8]| {
                d.par_chunks_mut(ROAD_MEMBER_REAL_STRIDE * r)
                    .zip(batch)
                    .for_each(|(d, m)| {
                        let h = plan.groups[m.group].grid.step;
                        put_reals(d, &[h, 0.5 * h, h / 6.0], precision)
                    })
            };
            let fill_u32 = |d: &mut [u8]| {
                d.par_chunks_mut(ROAD_MEMBER_U32_STRIDE * 4)
                    .zip(batch)
                    .for_each(|(d, m)| {
                        let g = &plan.groups[m.group];
                        put_u32(
                            d,
                            &[
                                m.road as u32,
                                g.grid.steps_per_sample,
                                offsets[m.group],
                                g.transient_steps as u32,
                                g.total_steps() as u32,
                                plan.start as u32,
                            ],
                        )
                    })
            };
            let fill_state = |d: &mut [u8]| {
                d.par_chunks_mut(ROAD_STATE_STRIDE * r)
                    .zip(batch)
                    .for_each(|(d, m)| {
                        let z = plan.roads.sample(m.road, plan.start).0;
                        let mut y = [0.0; ROAD_STATE_STRIDE];
                        y[0] = z;
                        y[2] = z;
                        put_reals(d, &y, precision)
                    })
            };
            let state_bytes = count * ROAD_STATE_STRIDE * r;
            let status_bytes = count * ROAD_STATUS_STRIDE * 4;
            let (real_buf, u32_buf, state_buf, status_buf) =
                device.scoped("uploading the road members", || {
                    let s = &mut scratch;
                    (
                        device.storage_with(
                            "road member reals",
                            count * ROAD_MEMBER_REAL_STRIDE * r,
                            false,
                            s,
                            fill_reals,
                        ),
                        device.storage_with(
                            "road member indices",
                            count * ROAD_MEMBER_U32_STRIDE * 4,
                            false,
                            s,
                            fill_u32,
                        ),
                        device.storage_with("road state", state_bytes, true, s, fill_state),
                        device.storage_with("road status", status_bytes, true, s, |_| {}),
                    )
                })?;
            let buffers: [&wgpu::Buffer; 7] = [
                &constant_buf,
                &real_buf,
                &u32_buf,
                &road_buf,
                &weight_buf,
                &state_buf,
                &status_buf,
            ];
            let totals: Vec<u64> = batch
                .iter()
                .map(|m| plan.groups[m.group].total_steps())
                .collect();
            let longest = totals.iter().copied().max().unwrap_or(0);
            // At most ROAD_SUM_CHUNK steps a dispatch, as the CPU kernel's partial sums: the
            // totals then take a few dozen partials, not one square per step.
            let span = (self.options.dispatch_member_steps / count as u64)
                .clamp(1, self.options.max_steps_per_dispatch as u64)
                .min(ROAD_SUM_CHUNK);
            let groups = (count as u32).div_ceil(self.options.workgroup_size);
            let mut in_flight: VecDeque<(wgpu::SubmissionIndex, u64)> = VecDeque::new();
            let mut first = 0u64;
            while first < longest {
                progress.check_stop()?;
                let steps = span.min(longest - first);
                let params = RoadDispatchParams {
                    member_count: count as u32,
                    first_step: first as u32,
                    steps: steps as u32,
                    columns: plan.roads.columns as u32,
                };
                let work: u64 = totals
                    .iter()
                    .map(|&t| t.saturating_sub(first).min(steps))
                    .sum();
                let index = device.dispatch_bytes(
                    "road",
                    &pipeline,
                    bytemuck::bytes_of(&params),
                    &buffers,
                    &ROAD_BINDINGS,
                    groups,
                )?;
                in_flight.push_back((index, work));
                while in_flight.len() > 2 {
                    if let Some((idx, work)) = in_flight.pop_front() {
                        device.wait(idx)?;
                        progress.add(work);
                    }
                }
                first += steps;
            }
            // The read-back waits for the dispatches still in flight.
            let unreported: u64 = in_flight.iter().map(|(_, work)| work).sum();
            let read: [(&wgpu::Buffer, u64); 2] = [
                (&state_buf, state_bytes as u64),
                (&status_buf, status_bytes as u64),
            ];
            device.read_back(&read, |parts| {
                if let (Some(now), Ok(mut peak)) =
                    (device.allocated_bytes(), self.peak_bytes.lock())
                {
                    *peak = Some(peak.map_or(now, |p| p.max(now)));
                }
                let [state, status] = parts else {
                    return Err(QcarError::Internal(format!(
                        "the road read-back returned {} parts, not 2",
                        parts.len()
                    )));
                };
                for (b, (m, &i)) in batch.iter().zip(indices).enumerate() {
                    let s = |k: usize| real_at(state, b * ROAD_STATE_STRIDE + k, precision);
                    let st = |k: usize| u32_at(status, b * ROAD_STATUS_STRIDE + k);
                    let g = &plan.groups[m.group];
                    outcomes[i] = if st(0) != 0 {
                        RoadOutcome {
                            status: MemberStatus::Diverged {
                                period: st(1) as u64,
                            },
                            metrics: RideMetrics::nan(),
                        }
                    } else {
                        RoadOutcome {
                            status: MemberStatus::Ok,
                            metrics: RideMetrics::from_sums(
                                [s(12), s(16), s(13), s(14), s(15), s(17)],
                                u64::from(st(2)) | u64::from(st(3)) << 32,
                                g.record_steps,
                                plan.vehicle.coefficients.wheel_load,
                            ),
                        }
                    };
                }
                Ok(())
            })?;
            progress.add(unreported);
        }
        Ok(RoadRun {
            outcomes,
            backend: crate::backend::Backend::describe(self),
            precision,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::backend::gpu::layout::ROAD_KERNEL_SOURCE;
    use crate::backend::gpu::layout::tests::{const_u32, parsed};
    use naga::{AddressSpace, StorageAccess};

    fn module(precision: Precision) -> naga::Module {
        parsed(ROAD_KERNEL_SOURCE, precision)
    }

    #[test]
    fn the_road_shader_has_these_bindings_and_strides() {
        for precision in [Precision::F32, Precision::F64] {
            let m = module(precision);
            for (name, stride) in [
                ("FILTER_REALS", FILTER_REALS),
                ("ROAD_MEMBER_REAL_STRIDE", ROAD_MEMBER_REAL_STRIDE),
                ("ROAD_MEMBER_U32_STRIDE", ROAD_MEMBER_U32_STRIDE),
                ("ROAD_STATE_STRIDE", ROAD_STATE_STRIDE),
                ("ROAD_STATUS_STRIDE", ROAD_STATUS_STRIDE),
                ("VEHICLE_STRIDE", VEHICLE_STRIDE),
            ] {
                assert_eq!(const_u32(&m, name) as usize, stride, "{name}");
            }
            let mut seen: Vec<(u32, bool)> = m
                .global_variables
                .iter()
                .filter_map(|(_, g)| {
                    let b = g.binding.as_ref()?;
                    assert_eq!(b.group, 0);
                    let writable = match g.space {
                        AddressSpace::Storage { access } => access.contains(StorageAccess::STORE),
                        _ => false,
                    };
                    Some((b.binding, writable))
                })
                .collect();
            seen.sort();
            let want: Vec<(u32, bool)> = ROAD_BINDINGS.iter().map(|&i| (i, i >= 6)).collect();
            assert_eq!(seen, want);
        }
        assert_eq!(std::mem::size_of::<RoadDispatchParams>(), 16);
    }
}
