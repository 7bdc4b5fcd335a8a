//! The GPU backend on wgpu: `shaders/ensemble.wgsl`, one invocation per member, whole
//! forcing periods per dispatch, state kept in storage buffers between dispatches.
//!
//! The rooms: [`adapters`] finds and picks adapters, `device` holds the wgpu plumbing,
//! [`layout`] mirrors the shader's bindings and packs records, [`batch`] plans batches
//! and dispatches (pure functions, tested without an adapter); this module packs a
//! plan's members batch by batch, runs the dispatches and reads the results back.
//! Members run in batches that respect the adapter's binding and dispatch limits and
//! [`GpuOptions::max_batch_bytes`], so device memory stays below that budget whatever
//! the ensemble's size (see [`layout`] for the bytes per member).

pub mod adapters;
mod auto;
pub mod batch;
mod device;
pub mod layout;
pub mod road;

use std::collections::VecDeque;
use std::sync::Mutex;

use rayon::prelude::*;

pub(crate) use self::auto::auto_on;
use self::batch::{Batch, DeviceLimits, dispatches, plan_batches};
use self::device::{Device, Pipeline};
use self::layout::{
    BatchBytes, MEMBER_REAL_STRIDE, MEMBER_U32_STRIDE, STATE_STRIDE, TABLE_ENTRY_REALS,
    TANGENT_STRIDE, binding,
};
use super::{Backend, GpuOptions, Progress};
use crate::ensemble::{
    Capabilities, EnsembleResult, MemberOutcome, Plan, Precision, TangentResults, Tangents,
};
use crate::error::{QcarError, Result};
use crate::integrate::MAX_STEPS_PER_PERIOD;
use crate::model::State;

pub use adapters::{AdapterSummary, list_adapters};
pub use layout::{KERNEL_SOURCE, kernel_source, member_device_bytes};

/// Records (members, road samples) below which a buffer is written on the calling
/// thread: waking the worker pool costs more than writing a few hundred records, and the
/// studies make thousands of runs of a few dozen members.
const PARALLEL_FILL_RECORDS: usize = 256;

/// A wgpu device ready to run ensembles.
pub struct GpuBackend {
    device: Device,
    options: GpuOptions,
    /// Largest device allocation measured during the last run, bytes.
    peak_bytes: Mutex<Option<u64>>,
}

impl GpuBackend {
    /// Opens the adapter chosen by `selector` (index or part of the name; `None`: the
    /// best one, preferring f64-capable adapters when `need_f64`). `Ok(None)` when no
    /// adapter exists at all.
    pub fn open(
        selector: Option<&str>,
        need_f64: bool,
        options: GpuOptions,
    ) -> Result<Option<Self>> {
        match Self::find(selector, need_f64)? {
            Some(adapter) => Self::from_adapter(adapter, options).map(Some),
            None => Ok(None),
        }
    }

    /// The adapter [`GpuBackend::open`] would open, without opening a device on it (so
    /// that what it lacks can be told before any resource is taken).
    pub fn find(selector: Option<&str>, need_f64: bool) -> Result<Option<wgpu::Adapter>> {
        // A selector refers to `qcar devices`' numbering, which lists every adapter.
        let candidates = match selector {
            Some(_) => adapters::enumerate(&adapters::instance(wgpu::Backends::all())),
            None => adapters::enumerate_for_compute(),
        };
        adapters::pick(candidates, selector, need_f64)
    }

    /// Opens a device on `adapter` with the adapter's own limits (and `SHADER_F64`
    /// where it has it).
    pub fn from_adapter(adapter: wgpu::Adapter, options: GpuOptions) -> Result<Self> {
        Ok(GpuBackend {
            device: Device::open(adapter, options.workgroup_size)?,
            options,
            peak_bytes: Mutex::new(None),
        })
    }

    /// The adapter's description.
    pub fn adapter_info(&self) -> &wgpu::AdapterInfo {
        &self.device.info
    }

    /// Whether f64 runs are possible.
    pub fn supports_f64(&self) -> bool {
        self.device.shader_f64
    }

    /// True for a real GPU (not a software adapter such as lavapipe).
    pub fn is_hardware(&self) -> bool {
        adapters::is_hardware(&self.device.info)
    }

    /// Bytes of any one storage binding this backend allows itself (the adapter's limit,
    /// or [`GpuOptions::max_binding_bytes`] below it).
    pub fn max_binding_bytes(&self) -> u64 {
        self.limits().binding_bytes
    }

    fn limits(&self) -> DeviceLimits {
        let l = &self.device.limits;
        let own = l.max_storage_buffer_binding_size.min(l.max_buffer_size);
        DeviceLimits {
            adapter: self.device.info.name.clone(),
            binding_bytes: self
                .options
                .max_binding_bytes
                .map_or(own, |cap| own.min(cap)),
            buffer_bytes: l.max_buffer_size,
            max_workgroups: l.max_compute_workgroups_per_dimension as u64,
            workgroup_size: self.options.workgroup_size,
            max_batch_bytes: self.options.max_batch_bytes,
        }
    }
}

impl Backend for GpuBackend {
    fn describe(&self) -> String {
        let info = &self.device.info;
        format!(
            "gpu: {} ({:?}, {:?})",
            info.name, info.backend, info.device_type
        )
    }

    fn capabilities(&self) -> Capabilities {
        let mut precisions = vec![Precision::F32];
        if self.device.shader_f64 {
            precisions.push(Precision::F64);
        }
        Capabilities {
            name: self.device.info.name.clone(),
            precisions,
            max_steps_per_period: MAX_STEPS_PER_PERIOD,
            adapter: Some(self.device.info.name.clone()),
            tangents: true,
        }
    }

    /// The most device memory the allocator held during the last run (with every buffer
    /// of a batch and its read-back copy alive); `None` before a run or where the graphics
    /// API does not report it (GL, Metal).
    fn peak_device_bytes(&self) -> Option<u64> {
        self.peak_bytes.lock().ok().and_then(|p| *p)
    }

    fn run_road(
        &self,
        plan: &crate::ensemble::road::RoadPlan,
        progress: &dyn Progress,
    ) -> Result<crate::ensemble::road::RoadRun> {
        self.run_road_plan(plan, progress)
    }

    fn run_plan(&self, plan: &Plan<'_>, progress: &dyn Progress) -> Result<EnsembleResult> {
        let precision = plan.precision_on(&self.capabilities())?;
        let slots = plan.slots();
        let tangents = plan.tangents();
        // Transient periods never carry the monodromy (the last period's); the Lyapunov
        // vector runs through them.
        let transient = Tangents {
            monodromy: false,
            lyapunov: tangents.lyapunov,
            ..Tangents::default()
        };
        let pipelines = [
            self.device.pipeline(precision, false, transient)?,
            self.device.pipeline(precision, true, tangents)?,
        ];
        let largest = precision.largest();
        let vehicles: Vec<f64> = plan
            .vehicles()
            .iter()
            .flat_map(|v| layout::vehicle_record(v, largest))
            .collect();
        let r = precision.bytes() as usize;
        let vehicle_buf = self.device.scoped("uploading vehicles", || {
            self.device.storage_with(
                "vehicles",
                vehicles.len() * r,
                false,
                &mut Vec::new(),
                |d| layout::put_reals(d, &vehicles, precision),
            )
        })?;
        if let Ok(mut p) = self.peak_bytes.lock() {
            *p = None;
        }
        let mut outcomes = vec![None::<MemberOutcome>; plan.len()];
        let mut rings = vec![[0.0; 4]; plan.len() * slots];
        let per_member = |on: bool| if on { plan.len() } else { 0 };
        let mut tangent_results = TangentResults {
            monodromy: vec![[[0.0; 4]; 4]; per_member(tangents.monodromy)],
            lyapunov: vec![0.0; per_member(tangents.lyapunov)],
        };
        let batches = plan_batches(
            plan.all_steps(),
            slots,
            plan.vehicles().len(),
            precision,
            tangents.any(),
            &self.limits(),
        )?;
        for batch in &batches {
            self.run_batch(
                plan,
                precision,
                batch,
                &pipelines,
                &vehicle_buf,
                progress,
                &mut outcomes,
                &mut rings,
                &mut tangent_results,
            )?;
        }
        let outcomes = outcomes
            .into_iter()
            .enumerate()
            .map(|(i, o)| {
                o.ok_or_else(|| QcarError::Internal(format!("member {i} was in no GPU batch")))
            })
            .collect::<Result<Vec<_>>>()?;
        Ok(
            EnsembleResult::from_rings(plan, self.describe(), precision, outcomes, rings)
                .with_tangents(tangent_results),
        )
    }
}

impl GpuBackend {
    #[allow(clippy::too_many_arguments)]
    fn run_batch(
        &self,
        plan: &Plan<'_>,
        precision: Precision,
        batch: &Batch,
        pipelines: &[std::sync::Arc<Pipeline>; 2],
        vehicle_buf: &wgpu::Buffer,
        progress: &dyn Progress,
        outcomes: &mut [Option<MemberOutcome>],
        rings: &mut [State],
        tangent_results: &mut TangentResults,
    ) -> Result<()> {
        let device = &self.device;
        let largest = precision.largest();
        let slots = plan.slots();
        let count = batch.members.len();
        let ensemble = plan.ensemble();
        let bytes = BatchBytes::new(
            count,
            slots,
            batch.table_entries,
            plan.vehicles().len(),
            precision,
            plan.tangents().any(),
        );
        let tangents = plan.tangents();

        let mut table = Vec::with_capacity(batch.table_entries * TABLE_ENTRY_REALS);
        for &(n, _) in &batch.tables {
            layout::push_table(plan.table(n), &mut table);
        }
        let r = precision.bytes() as usize;
        // Each member's part of each buffer is written in place, in parallel.
        let member = |b: usize| batch.members[b];
        let fill_reals = |d: &mut [u8]| {
            d.par_chunks_mut(MEMBER_REAL_STRIDE * r)
                .with_min_len(PARALLEL_FILL_RECORDS)
                .enumerate()
                .for_each(|(b, d)| {
                    let values = layout::member_reals(&plan.kernel_member(member(b)));
                    layout::put_reals(d, &values, precision);
                })
        };
        let fill_u32 = |d: &mut [u8]| {
            d.par_chunks_mut(MEMBER_U32_STRIDE * 4)
                .with_min_len(PARALLEL_FILL_RECORDS)
                .enumerate()
                .for_each(|(b, d)| {
                    let i = member(b);
                    let n = plan.steps(i);
                    let values =
                        layout::member_u32(ensemble.members[i].vehicle, n, batch.table_offset(n));
                    layout::put_u32(d, &values);
                })
        };
        let fill_state = |d: &mut [u8]| {
            d.par_chunks_mut(STATE_STRIDE * r)
                .with_min_len(PARALLEL_FILL_RECORDS)
                .enumerate()
                .for_each(|(b, d)| {
                    let values = layout::initial_state(&ensemble.members[member(b)].y0, largest);
                    layout::put_reals(d, &values, precision);
                })
        };
        // The ring starts with y(0) in slot 0 (the rest of the mapping is zero).
        let fill_strobe = |d: &mut [u8]| {
            d.par_chunks_mut(slots * 4 * r)
                .with_min_len(PARALLEL_FILL_RECORDS)
                .enumerate()
                .for_each(|(b, d)| layout::put_reals(d, &ensemble.members[member(b)].y0, precision))
        };
        let fill_tangents = |d: &mut [u8]| {
            let values = layout::initial_tangents();
            d.par_chunks_mut(TANGENT_STRIDE * r)
                .with_min_len(PARALLEL_FILL_RECORDS)
                .for_each(|d| layout::put_reals(d, &values, precision))
        };
        let size = |k: usize| bytes.bindings[k] as usize;
        let mut scratch = Vec::new();
        let (real_buf, u32_buf, table_buf, state_buf, strobe_buf, status_buf, tangent_buf) = device
            .scoped("uploading the ensemble", || {
                let scratch = &mut scratch;
                (
                    device.storage_with(
                        "member reals",
                        size(binding::MEMBER_REAL),
                        false,
                        scratch,
                        fill_reals,
                    ),
                    device.storage_with(
                        "member indices",
                        size(binding::MEMBER_U32),
                        false,
                        scratch,
                        fill_u32,
                    ),
                    device.storage_with(
                        "forcing tables",
                        size(binding::TABLE),
                        false,
                        scratch,
                        |d| layout::put_reals(d, &table, precision),
                    ),
                    device.storage_with("state", size(binding::STATE), true, scratch, fill_state),
                    device.storage_with(
                        "strobe",
                        size(binding::STROBE),
                        true,
                        scratch,
                        fill_strobe,
                    ),
                    // Zero: every member running.
                    device.storage_with("status", size(binding::STATUS), true, scratch, |_| {}),
                    // A placeholder where the run carries no tangents.
                    device.storage_with(
                        "tangents",
                        size(binding::TANGENT),
                        true,
                        scratch,
                        fill_tangents,
                    ),
                )
            })?;

        let groups = (count as u32).div_ceil(self.options.workgroup_size);
        let batch_steps: u64 = batch.members.iter().map(|&i| plan.steps(i) as u64).sum();
        let buffers: [&wgpu::Buffer; 8] = [
            vehicle_buf,
            &real_buf,
            &u32_buf,
            &table_buf,
            &state_buf,
            &strobe_buf,
            &status_buf,
            &tangent_buf,
        ];
        let mut in_flight: VecDeque<(wgpu::SubmissionIndex, u64)> = VecDeque::new();
        for d in dispatches(
            count,
            batch.max_steps(),
            batch_steps,
            plan.total_periods(),
            plan.record_start(),
            slots,
            plan.tangents().monodromy_window(),
            &self.options,
        ) {
            progress.check_stop()?;
            let pipeline = &pipelines[usize::from(d.record)];
            let index = device.dispatch(pipeline, &d.params, &buffers, groups)?;
            in_flight.push_back((index, d.member_steps));
            // Keep two dispatches queued so the device never idles while we wait.
            while in_flight.len() > 2 {
                if let Some((idx, work)) = in_flight.pop_front() {
                    device.wait(idx)?;
                    progress.add(work);
                }
            }
        }
        // The read-back waits for the dispatches still in flight.
        let unreported: u64 = in_flight.iter().map(|(_, work)| work).sum();

        let mut read: Vec<(&wgpu::Buffer, u64)> = vec![
            (&state_buf, size(binding::STATE) as u64),
            (&strobe_buf, size(binding::STROBE) as u64),
            (&status_buf, size(binding::STATUS) as u64),
        ];
        if tangents.any() {
            read.push((&tangent_buf, size(binding::TANGENT) as u64));
        }
        device.read_back(&read, |parts| {
            let (state, strobe, status, tangent) = match parts {
                [a, b, c] => (*a, *b, *c, &[][..]),
                [a, b, c, d] => (*a, *b, *c, *d),
                _ => {
                    return Err(QcarError::Internal(format!(
                        "the read-back returned {} parts, not 3 or 4",
                        parts.len()
                    )));
                }
            };
            if let (Some(now), Ok(mut peak)) = (device.allocated_bytes(), self.peak_bytes.lock()) {
                *peak = Some(peak.map_or(now, |p| p.max(now)));
            }
            for (b, &i) in batch.members.iter().enumerate() {
                let (final_state, min, max, status, contact_lost_samples) =
                    layout::read_member(state, status, b, precision);
                outcomes[i] = Some(MemberOutcome {
                    final_state,
                    min,
                    max,
                    status,
                    steps_per_period: plan.steps(i),
                    strobe_first: 0,
                    strobe_len: 0,
                    contact_lost_samples,
                });
                for slot in 0..slots {
                    let g = (b * slots + slot) * 4;
                    rings[i * slots + slot] =
                        std::array::from_fn(|c| layout::real_at(strobe, g + c, precision));
                }
                if tangents.any() {
                    let (monodromy, log_growth) = layout::read_tangents(tangent, b, precision);
                    if tangents.monodromy {
                        tangent_results.monodromy[i] = monodromy;
                    }
                    if tangents.lyapunov {
                        // The exponent: the log-growth over the window's time, 1/s.
                        tangent_results.lyapunov[i] = log_growth / plan.window_seconds(i);
                    }
                }
            }
            Ok(())
        })?;
        progress.add(unreported);
        Ok(())
    }
}
