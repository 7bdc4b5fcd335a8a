//! The GPU backend on wgpu: `shaders/ensemble.wgsl`, one invocation per member, whole
//! forcing periods per dispatch, state kept in storage buffers between dispatches.
//!
//! Device memory per member, `r` bytes per real (4 or 8) and `K` stroboscopic slots:
//! `(5 + 24 + 4K) r + 20` bytes (member constants, state with running extremes,
//! stroboscopic ring, indices and status) and a staging copy of the outputs
//! `(24 + 4K) r + 8` for the read-back, `(53 + 8K) r + 28` in all; plus `4 (N + 1) r` per
//! distinct step count `N` for the forcing tables. Members run in batches that respect
//! the adapter's binding and dispatch limits and [`GpuOptions::max_batch_bytes`], so
//! device memory stays below that budget whatever the ensemble's size.

pub mod adapters;

use std::collections::VecDeque;
use std::sync::{Arc, Mutex};

use rayon::prelude::*;
use wgpu::util::DeviceExt;

use super::{Backend, Progress};
use crate::ensemble::{
    Ensemble, EnsembleResult, MemberOutcome, Precision, RunConfig, member_steps,
};
use crate::error::{QcarError, Result};
use crate::integrate::{ForcingTable, MemberStatus};
use crate::model::{KernelConstants, N_OBSERVABLES, State};

pub use adapters::{AdapterSummary, list_adapters};

/// The kernel source, f32 as written.
pub const KERNEL_SOURCE: &str = include_str!("../../../shaders/ensemble.wgsl");

/// The one line of [`KERNEL_SOURCE`] that selects the precision.
const PRECISION_LINE_F32: &str = "alias real = f32;";

/// The kernel for `precision`: the source with its precision line substituted.
pub fn kernel_source(precision: Precision) -> String {
    match precision {
        Precision::F32 => KERNEL_SOURCE.to_string(),
        Precision::F64 => KERNEL_SOURCE.replacen(PRECISION_LINE_F32, "alias real = f64;", 1),
    }
}

const VEHICLE_STRIDE: usize = 10;
const MEMBER_REAL_STRIDE: usize = 5;
const MEMBER_U32_STRIDE: usize = 3;
const STATE_STRIDE: usize = 24;

/// Tuning and test knobs of the GPU backend.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GpuOptions {
    /// Periods per dispatch; `None` sizes dispatches to about `dispatch_member_steps`.
    pub chunk_periods: Option<u32>,
    /// Target member-steps per dispatch when `chunk_periods` is `None`. The default,
    /// 2^29, is 5 ms on a GPU that does 1e11 member-steps/s and 0.5 s at 1e9 (well inside
    /// desktop watchdogs); fewer, longer dispatches measured 5 % faster on lavapipe than
    /// 2^27.
    pub dispatch_member_steps: u64,
    /// Cap on the bytes of any one storage binding, below the adapter's own limit
    /// (to test batching).
    pub max_binding_bytes: Option<u64>,
    /// Invocations per workgroup.
    pub workgroup_size: u32,
    /// Device memory budget of one batch, bytes (members, state, ring, read-back).
    pub max_batch_bytes: u64,
    /// Most RK4 steps one invocation takes in one dispatch. Drivers bound loop
    /// iterations (lavapipe's gallivm stops a loop after 65535 iterations) and desktop
    /// drivers reset long dispatches; a period longer than this is split over dispatches.
    pub max_steps_per_dispatch: u32,
}

impl Default for GpuOptions {
    fn default() -> Self {
        GpuOptions {
            chunk_periods: None,
            dispatch_member_steps: 1 << 29,
            max_binding_bytes: None,
            workgroup_size: 64,
            max_batch_bytes: 768 << 20,
            max_steps_per_dispatch: 1 << 15,
        }
    }
}

/// Uniform block of one dispatch (`struct Dispatch` in the shader).
#[repr(C)]
#[derive(Debug, Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
struct DispatchParams {
    member_count: u32,
    first_period: u32,
    periods: u32,
    record_start: u32,
    strobe_slots: u32,
    split_index: u32,
    split_count: u32,
    pad: u32,
}

/// Precision, and whether the recorded-window code is compiled in.
type PipelineKey = (Precision, bool);

struct Pipeline {
    pipeline: wgpu::ComputePipeline,
    layout: wgpu::BindGroupLayout,
}

/// A wgpu device ready to run ensembles.
pub struct GpuBackend {
    device: wgpu::Device,
    queue: wgpu::Queue,
    info: wgpu::AdapterInfo,
    limits: wgpu::Limits,
    shader_f64: bool,
    lost: Arc<Mutex<Option<String>>>,
    /// Compiled kernels by (precision, with the recorded-window code).
    pipelines: Mutex<Vec<(PipelineKey, Arc<Pipeline>)>>,
    options: GpuOptions,
}

fn gpu_err(what: &str, e: impl std::fmt::Display) -> QcarError {
    QcarError::Gpu(format!("{what}: {e}"))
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
        // A selector refers to `qcar devices`' numbering, which lists every adapter.
        let candidates = match selector {
            Some(_) => adapters::enumerate(&adapters::instance(wgpu::Backends::all())),
            None => adapters::enumerate_for_compute(),
        };
        let Some(adapter) = adapters::pick(candidates, selector, need_f64)? else {
            return Ok(None);
        };
        Self::from_adapter(adapter, options).map(Some)
    }

    /// Opens a device on `adapter` with the adapter's own limits (and `SHADER_F64`
    /// where it has it).
    pub fn from_adapter(adapter: wgpu::Adapter, options: GpuOptions) -> Result<Self> {
        let info = adapter.get_info();
        let limits = adapter.limits();
        let shader_f64 = adapter.features().contains(wgpu::Features::SHADER_F64);
        let mut features = wgpu::Features::empty();
        if shader_f64 {
            features |= wgpu::Features::SHADER_F64;
        }
        let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
            label: Some("qcar"),
            required_features: features,
            required_limits: limits.clone(),
            experimental_features: wgpu::ExperimentalFeatures::disabled(),
            memory_hints: wgpu::MemoryHints::Performance,
            trace: wgpu::Trace::Off,
        }))
        .map_err(|e| gpu_err(&format!("opening {}", info.name), e))?;
        let lost = Arc::new(Mutex::new(None));
        let flag = Arc::clone(&lost);
        device.set_device_lost_callback(move |reason, message| {
            if let Ok(mut l) = flag.lock() {
                *l = Some(format!("{reason:?}: {message}"));
            }
        });
        if options.workgroup_size == 0
            || options.workgroup_size > limits.max_compute_invocations_per_workgroup
            || options.workgroup_size > limits.max_compute_workgroup_size_x
        {
            return Err(QcarError::invalid(
                "workgroup_size",
                options.workgroup_size,
                format!(
                    ">= 1 and <= {} on {}",
                    limits
                        .max_compute_invocations_per_workgroup
                        .min(limits.max_compute_workgroup_size_x),
                    info.name
                ),
            ));
        }
        Ok(GpuBackend {
            device,
            queue,
            info,
            limits,
            shader_f64,
            lost,
            pipelines: Mutex::new(Vec::new()),
            options,
        })
    }

    /// The adapter's description.
    pub fn adapter_info(&self) -> &wgpu::AdapterInfo {
        &self.info
    }

    /// Whether f64 runs are possible.
    pub fn supports_f64(&self) -> bool {
        self.shader_f64
    }

    /// True for a real GPU (not a software adapter such as lavapipe).
    pub fn is_hardware(&self) -> bool {
        adapters::is_hardware(&self.info)
    }

    fn check_lost(&self) -> Result<()> {
        match self.lost.lock().ok().and_then(|l| l.clone()) {
            Some(reason) => Err(QcarError::Gpu(format!(
                "device {} was lost ({reason})",
                self.info.name
            ))),
            None => Ok(()),
        }
    }

    /// Runs `f` inside validation and out-of-memory error scopes.
    fn scoped<T>(&self, what: &str, f: impl FnOnce() -> T) -> Result<T> {
        let oom = self.device.push_error_scope(wgpu::ErrorFilter::OutOfMemory);
        let validation = self.device.push_error_scope(wgpu::ErrorFilter::Validation);
        let value = f();
        let v = pollster::block_on(validation.pop());
        let o = pollster::block_on(oom.pop());
        if let Some(e) = o {
            return Err(QcarError::Gpu(format!(
                "{what}: out of device memory on {}: {e}",
                self.info.name
            )));
        }
        if let Some(e) = v {
            return Err(gpu_err(what, e));
        }
        self.check_lost()?;
        Ok(value)
    }

    fn pipeline(&self, precision: Precision, record: bool) -> Result<Arc<Pipeline>> {
        let mut cache = self
            .pipelines
            .lock()
            .map_err(|_| QcarError::Gpu("pipeline cache poisoned".into()))?;
        if let Some((_, p)) = cache.iter().find(|(q, _)| *q == (precision, record)) {
            return Ok(Arc::clone(p));
        }
        let source = kernel_source(precision);
        let p = self.scoped("compiling the ensemble kernel", || {
            let module = self
                .device
                .create_shader_module(wgpu::ShaderModuleDescriptor {
                    label: Some("ensemble.wgsl"),
                    source: wgpu::ShaderSource::Wgsl(source.into()),
                });
            let constants = [
                ("WORKGROUP_SIZE", self.options.workgroup_size as f64),
                ("RECORD", if record { 1.0 } else { 0.0 }),
            ];
            let pipeline = self
                .device
                .create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
                    label: Some("ensemble"),
                    layout: None,
                    module: &module,
                    entry_point: Some("main"),
                    compilation_options: wgpu::PipelineCompilationOptions {
                        constants: &constants,
                        zero_initialize_workgroup_memory: false,
                    },
                    cache: None,
                });
            let layout = pipeline.get_bind_group_layout(0);
            Pipeline { pipeline, layout }
        })?;
        let p = Arc::new(p);
        cache.push(((precision, record), Arc::clone(&p)));
        Ok(p)
    }

    /// Bytes per storage binding this backend allows itself.
    fn binding_limit(&self) -> u64 {
        let own = self
            .limits
            .max_storage_buffer_binding_size
            .min(self.limits.max_buffer_size);
        match self.options.max_binding_bytes {
            Some(cap) => own.min(cap),
            None => own,
        }
    }
}

/// Device bytes per member with `slots` stroboscopic slots: `(53 + 8K) r + 28` (see the
/// module documentation).
pub fn member_device_bytes(slots: usize, precision: Precision) -> u64 {
    let r = precision.bytes();
    (53 + 8 * slots as u64) * r + 28
}

/// Writes `values` as reals of `precision` (little-endian) to the start of `dst`.
fn put_reals(dst: &mut [u8], values: &[f64], precision: Precision) {
    match precision {
        Precision::F32 => {
            for (d, v) in dst.chunks_exact_mut(4).zip(values) {
                d.copy_from_slice(&(*v as f32).to_le_bytes());
            }
        }
        Precision::F64 => {
            for (d, v) in dst.chunks_exact_mut(8).zip(values) {
                d.copy_from_slice(&v.to_le_bytes());
            }
        }
    }
}

/// Real `i` of `bytes` (little-endian reals of `precision`), as f64.
fn real_at(bytes: &[u8], i: usize, precision: Precision) -> f64 {
    match precision {
        Precision::F32 => {
            let c = &bytes[4 * i..4 * i + 4];
            f32::from_le_bytes([c[0], c[1], c[2], c[3]]) as f64
        }
        Precision::F64 => {
            let c = &bytes[8 * i..8 * i + 8];
            f64::from_le_bytes([c[0], c[1], c[2], c[3], c[4], c[5], c[6], c[7]])
        }
    }
}

/// The largest finite real of a precision (initial extremes, velocity bound).
fn largest(precision: Precision) -> f64 {
    match precision {
        Precision::F32 => f32::MAX as f64,
        Precision::F64 => f64::MAX,
    }
}

/// Reals of the forcing table of `n` steps per period: `n + 1` entries of sin and cos at
/// the start and middle of a step (shaders/ensemble.wgsl, binding 4).
fn table_reals(n: u32) -> usize {
    4 * (n as usize + 1)
}

/// Members of one batch, in batch order, as indices into the ensemble.
struct Batch {
    members: Vec<usize>,
    /// Distinct step counts with their table offsets (in entries of 4 reals).
    tables: Vec<(u32, u32)>,
    table_len: usize,
}

impl GpuBackend {
    /// Splits members (sorted by step count so that a workgroup shares its loop length)
    /// into batches that respect every binding and dispatch limit.
    fn plan_batches(
        &self,
        steps: &[u32],
        slots: usize,
        precision: Precision,
    ) -> Result<Vec<Batch>> {
        let r = precision.bytes();
        let limit = self.binding_limit();
        let per_member = [
            MEMBER_REAL_STRIDE as u64 * r,
            MEMBER_U32_STRIDE as u64 * 4,
            STATE_STRIDE as u64 * r,
            4 * slots as u64 * r,
            8,
        ];
        let widest = per_member.iter().copied().max().unwrap_or(1);
        let by_binding = limit / widest;
        let by_budget = self.options.max_batch_bytes / member_device_bytes(slots, precision);
        let by_dispatch = self.limits.max_compute_workgroups_per_dimension as u64
            * self.options.workgroup_size as u64;
        let cap = by_binding
            .min(by_dispatch)
            .min(by_budget.max(1))
            .min(u32::MAX as u64) as usize;
        if cap == 0 {
            return Err(QcarError::Gpu(format!(
                "one member needs {widest} bytes in one binding, more than the {limit} bytes {} allows (lower strobe_keep)",
                self.info.name
            )));
        }
        let mut order: Vec<usize> = (0..steps.len()).collect();
        order.sort_by_key(|&i| (steps[i], i));
        let mut batches = Vec::new();
        let mut current = Batch {
            members: Vec::new(),
            tables: Vec::new(),
            table_len: 0,
        };
        for i in order {
            let n = steps[i];
            let new_table = current.tables.last().map(|t| t.0) != Some(n);
            let table_add = if new_table { table_reals(n) } else { 0 };
            let table_bytes = (current.table_len + table_add) as u64 * r;
            if table_add as u64 * r > limit {
                return Err(QcarError::Gpu(format!(
                    "the forcing table of N = {n} steps per period exceeds the {limit}-byte binding limit of {}",
                    self.info.name
                )));
            }
            if !current.members.is_empty() && (current.members.len() >= cap || table_bytes > limit)
            {
                batches.push(std::mem::replace(
                    &mut current,
                    Batch {
                        members: Vec::new(),
                        tables: Vec::new(),
                        table_len: 0,
                    },
                ));
            }
            if current.tables.last().map(|t| t.0) != Some(n) {
                current.tables.push((n, (current.table_len / 4) as u32));
                current.table_len += table_reals(n);
            }
            current.members.push(i);
        }
        if !current.members.is_empty() {
            batches.push(current);
        }
        Ok(batches)
    }

    /// A storage buffer of `len` bytes whose contents `fill` writes, in `scratch` (reused
    /// from buffer to buffer: for big ensembles fresh host memory, and so page faults, are
    /// a good part of a run's fixed cost).
    fn storage_with(
        &self,
        label: &str,
        len: usize,
        writable: bool,
        scratch: &mut Vec<u8>,
        fill: impl FnOnce(&mut [u8]),
    ) -> wgpu::Buffer {
        let mut usage = wgpu::BufferUsages::STORAGE;
        if writable {
            usage |= wgpu::BufferUsages::COPY_SRC;
        }
        scratch.clear();
        // wgpu rejects empty bindings; a zero pad keeps every binding valid.
        scratch.resize(len.max(16), 0);
        fill(&mut scratch[..len]);
        self.device
            .create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: Some(label),
                contents: scratch,
                usage,
            })
    }

    /// Submits one dispatch of `pipeline` over `groups` workgroups.
    fn dispatch(
        &self,
        pipeline: &Pipeline,
        params: &DispatchParams,
        buffers: &[&wgpu::Buffer; 7],
        groups: u32,
    ) -> Result<wgpu::SubmissionIndex> {
        self.scoped("dispatching the ensemble kernel", || {
            let uniform = self
                .device
                .create_buffer_init(&wgpu::util::BufferInitDescriptor {
                    label: Some("dispatch"),
                    contents: bytemuck::bytes_of(params),
                    usage: wgpu::BufferUsages::UNIFORM,
                });
            let entries: Vec<wgpu::BindGroupEntry> = std::iter::once(&uniform)
                .chain(buffers.iter().copied())
                .enumerate()
                .map(|(b, buf)| wgpu::BindGroupEntry {
                    binding: b as u32,
                    resource: buf.as_entire_binding(),
                })
                .collect();
            let bind = self.device.create_bind_group(&wgpu::BindGroupDescriptor {
                label: Some("ensemble"),
                layout: &pipeline.layout,
                entries: &entries,
            });
            let mut encoder = self
                .device
                .create_command_encoder(&wgpu::CommandEncoderDescriptor { label: None });
            {
                let mut pass = encoder.begin_compute_pass(&wgpu::ComputePassDescriptor {
                    label: Some("ensemble"),
                    timestamp_writes: None,
                });
                pass.set_pipeline(&pipeline.pipeline);
                pass.set_bind_group(0, &bind, &[]);
                pass.dispatch_workgroups(groups, 1, 1);
            }
            self.queue.submit([encoder.finish()])
        })
    }

    fn wait(&self, index: wgpu::SubmissionIndex) -> Result<()> {
        self.device
            .poll(wgpu::PollType::Wait {
                submission_index: Some(index),
                timeout: None,
            })
            .map_err(|e| gpu_err(&format!("waiting for {}", self.info.name), e))?;
        self.check_lost()
    }

    /// Copies `buffers` (each its first `size` bytes) to one staging buffer, maps it and
    /// hands `read` the parts, in place.
    fn read_back(
        &self,
        buffers: &[(&wgpu::Buffer, u64)],
        read: impl FnOnce(&[&[u8]]),
    ) -> Result<()> {
        let total: u64 = buffers.iter().map(|(_, s)| s).sum();
        let staging = self.scoped("allocating the read-back buffer", || {
            self.device.create_buffer(&wgpu::BufferDescriptor {
                label: Some("read-back"),
                size: total,
                usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            })
        })?;
        let mut encoder = self
            .device
            .create_command_encoder(&wgpu::CommandEncoderDescriptor { label: None });
        let mut offset = 0;
        for (b, size) in buffers {
            encoder.copy_buffer_to_buffer(b, 0, &staging, offset, *size);
            offset += size;
        }
        let index = self.queue.submit([encoder.finish()]);
        self.wait(index)?;
        let (tx, rx) = std::sync::mpsc::channel();
        let slice = staging.slice(..);
        slice.map_async(wgpu::MapMode::Read, move |r| {
            let _ = tx.send(r);
        });
        self.device
            .poll(wgpu::PollType::wait_indefinitely())
            .map_err(|e| gpu_err("mapping the read-back buffer", e))?;
        rx.recv()
            .map_err(|e| gpu_err("mapping the read-back buffer", e))?
            .map_err(|e| gpu_err("mapping the read-back buffer", e))?;
        {
            let data = slice
                .get_mapped_range()
                .map_err(|e| gpu_err("reading the read-back buffer", e))?;
            let mut parts = Vec::with_capacity(buffers.len());
            let mut offset = 0usize;
            for (_, size) in buffers {
                parts.push(&data[offset..offset + *size as usize]);
                offset += *size as usize;
            }
            read(&parts);
        }
        staging.unmap();
        Ok(())
    }
}

impl Backend for GpuBackend {
    fn describe(&self) -> String {
        format!(
            "gpu: {} ({:?}, {:?})",
            self.info.name, self.info.backend, self.info.device_type
        )
    }

    fn run(
        &self,
        ensemble: &Ensemble,
        config: &RunConfig,
        progress: &dyn Progress,
    ) -> Result<EnsembleResult> {
        ensemble.validate()?;
        config.validate()?;
        let precision = config.precision;
        if precision == Precision::F64 && !self.shader_f64 {
            return Err(QcarError::Gpu(format!(
                "{} does not support f64 shaders (SHADER_F64); use --precision f32 or another adapter",
                self.info.name
            )));
        }
        let steps = member_steps(ensemble, config.steps)?;
        let slots = config.strobe_slots();
        let total = config.total_periods();
        let pipelines = [
            self.pipeline(precision, false)?,
            self.pipeline(precision, true)?,
        ];
        let big = largest(precision);

        let vehicles: Vec<f64> = ensemble
            .vehicles
            .iter()
            .flat_map(|v| {
                let c = KernelConstants::from(v);
                [
                    c.body_ratio,
                    c.m_wheel,
                    c.k_s,
                    c.b_s,
                    c.e_s,
                    c.k_t,
                    c.b_t,
                    c.e_t,
                    v.runaway_limit(),
                    big,
                ]
            })
            .collect();
        debug_assert_eq!(vehicles.len(), ensemble.vehicles.len() * VEHICLE_STRIDE);
        let r = precision.bytes() as usize;
        let vehicle_buf = self.scoped("uploading vehicles", || {
            self.storage_with(
                "vehicles",
                vehicles.len() * r,
                false,
                &mut Vec::new(),
                |d| put_reals(d, &vehicles, precision),
            )
        })?;

        let mut outcomes = vec![None::<MemberOutcome>; ensemble.len()];
        let mut rings = vec![[0.0; 4]; ensemble.len() * slots];
        for batch in self.plan_batches(&steps, slots, precision)? {
            self.run_batch(
                ensemble,
                config,
                &steps,
                &batch,
                &pipelines,
                &vehicle_buf,
                progress,
                &mut outcomes,
                &mut rings,
            )?;
        }
        let outcomes = outcomes
            .into_iter()
            .collect::<Option<Vec<_>>>()
            .ok_or_else(|| QcarError::Gpu("a member was left out of every batch".into()))?;
        Ok(EnsembleResult::from_rings(
            self.describe(),
            precision,
            total,
            config.transient_periods,
            slots,
            outcomes,
            rings,
        ))
    }
}

impl GpuBackend {
    #[allow(clippy::too_many_arguments)]
    fn run_batch(
        &self,
        ensemble: &Ensemble,
        config: &RunConfig,
        steps: &[u32],
        batch: &Batch,
        pipelines: &[Arc<Pipeline>; 2],
        vehicle_buf: &wgpu::Buffer,
        progress: &dyn Progress,
        outcomes: &mut [Option<MemberOutcome>],
        rings: &mut [State],
    ) -> Result<()> {
        let precision = config.precision;
        let big = largest(precision);
        let slots = config.strobe_slots();
        let total = config.total_periods();
        let count = batch.members.len();

        let mut table = Vec::with_capacity(batch.table_len);
        for &(n, _) in &batch.tables {
            let t = ForcingTable::new(n);
            let (sin, cos) = (t.sin_values(), t.cos_values());
            let half_steps = sin.len();
            for i in 0..=n as usize {
                let (start, middle) = ((2 * i) % half_steps, (2 * i + 1) % half_steps);
                table.extend_from_slice(&[sin[start], cos[start], sin[middle], cos[middle]]);
            }
        }
        // Tables are in ascending N (members are sorted by step count).
        let offset_of = |n: u32| -> u32 {
            batch
                .tables
                .binary_search_by_key(&n, |t| t.0)
                .map_or(0, |k| batch.tables[k].1)
        };
        let r = precision.bytes() as usize;
        // Each member's part of each buffer is written in place, in parallel.
        let member = |b: usize| {
            let i = batch.members[b];
            (&ensemble.members[i], steps[i])
        };
        let fill_reals = |d: &mut [u8]| {
            d.par_chunks_mut(MEMBER_REAL_STRIDE * r)
                .enumerate()
                .for_each(|(b, d)| {
                    let (m, n) = member(b);
                    let h = m.excitation.period() / n as f64;
                    let phi0 = m.excitation.phi0;
                    let values = [-phi0, -phi0 * m.excitation.omega(), h, 0.5 * h, h / 6.0];
                    put_reals(d, &values, precision);
                })
        };
        let fill_u32 = |d: &mut [u8]| {
            d.par_chunks_mut(MEMBER_U32_STRIDE * 4)
                .enumerate()
                .for_each(|(b, d)| {
                    let (m, n) = member(b);
                    let values = [m.vehicle as u32, n, offset_of(n)];
                    for (d, v) in d.chunks_exact_mut(4).zip(values) {
                        d.copy_from_slice(&v.to_le_bytes());
                    }
                })
        };
        let fill_state = |d: &mut [u8]| {
            d.par_chunks_mut(STATE_STRIDE * r)
                .enumerate()
                .for_each(|(b, d)| {
                    let (m, _) = member(b);
                    let mut values = [0.0; STATE_STRIDE];
                    values[..4].copy_from_slice(&m.y0);
                    values[4..4 + N_OBSERVABLES].fill(big);
                    values[4 + N_OBSERVABLES..4 + 2 * N_OBSERVABLES].fill(-big);
                    put_reals(d, &values, precision);
                })
        };
        // The ring starts with y(0) in slot 0 (the rest of the mapping is zero).
        let fill_strobe = |d: &mut [u8]| {
            d.par_chunks_mut(slots * 4 * r)
                .enumerate()
                .for_each(|(b, d)| put_reals(d, &member(b).0.y0, precision))
        };
        let mut scratch = Vec::new();
        let (real_buf, u32_buf, table_buf, state_buf, strobe_buf, status_buf) =
            self.scoped("uploading the ensemble", || {
                let scratch = &mut scratch;
                (
                    self.storage_with(
                        "member reals",
                        count * MEMBER_REAL_STRIDE * r,
                        false,
                        scratch,
                        fill_reals,
                    ),
                    self.storage_with(
                        "member indices",
                        count * MEMBER_U32_STRIDE * 4,
                        false,
                        scratch,
                        fill_u32,
                    ),
                    self.storage_with("forcing tables", table.len() * r, false, scratch, |d| {
                        put_reals(d, &table, precision)
                    }),
                    self.storage_with("state", count * STATE_STRIDE * r, true, scratch, fill_state),
                    self.storage_with("strobe", count * slots * 4 * r, true, scratch, fill_strobe),
                    // Zero: every member running.
                    self.storage_with("status", count * 2 * 4, true, scratch, |_| {}),
                )
            })?;

        let max_n = batch.tables.last().map(|t| t.0).unwrap_or(1) as u64;
        let step_cap = (self.options.max_steps_per_dispatch.clamp(1, 65535)) as u64;
        // Whole periods per dispatch where a period fits, else parts of one period.
        let split_count = max_n.div_ceil(step_cap);
        let chunk = if split_count > 1 {
            1
        } else {
            let fits = step_cap / max_n;
            match self.options.chunk_periods {
                Some(c) => (c.max(1) as u64).min(fits),
                None => {
                    let by_work =
                        self.options.dispatch_member_steps / (count as u64 * max_n).max(1);
                    by_work.min(fits).max(1)
                }
            }
        };
        let groups = (count as u32).div_ceil(self.options.workgroup_size);
        let batch_steps: u64 = batch.members.iter().map(|&i| steps[i] as u64).sum();

        let buffers = [
            vehicle_buf,
            &real_buf,
            &u32_buf,
            &table_buf,
            &state_buf,
            &strobe_buf,
            &status_buf,
        ];
        let mut in_flight: VecDeque<(wgpu::SubmissionIndex, u64)> = VecDeque::new();
        let record_start = config.transient_periods;
        let mut first = 0u64;
        while first < total {
            // A dispatch lies wholly before the recorded window (the lean kernel) or in it.
            let end = if first < record_start {
                record_start
            } else {
                total
            };
            let periods = chunk.min(end - first);
            let pipeline = &pipelines[usize::from(first >= record_start)];
            for split_index in 0..split_count {
                let params = DispatchParams {
                    member_count: count as u32,
                    first_period: first as u32,
                    periods: periods as u32,
                    record_start: config.transient_periods as u32,
                    strobe_slots: slots as u32,
                    split_index: split_index as u32,
                    split_count: split_count as u32,
                    pad: 0,
                };
                let work = periods * batch_steps / split_count;
                let index = self.dispatch(pipeline, &params, &buffers, groups)?;
                in_flight.push_back((index, work));
                // Keep two dispatches queued so the device never idles while we wait.
                while in_flight.len() > 2 {
                    if let Some((idx, work)) = in_flight.pop_front() {
                        self.wait(idx)?;
                        progress.add(work);
                    }
                }
            }
            first += periods;
        }
        while let Some((idx, work)) = in_flight.pop_front() {
            self.wait(idx)?;
            progress.add(work);
        }

        let rb = precision.bytes();
        self.read_back(
            &[
                (&state_buf, (count * STATE_STRIDE) as u64 * rb),
                (&strobe_buf, (count * slots * 4) as u64 * rb),
                (&status_buf, (count * 2 * 4) as u64),
            ],
            |parts| {
                let [state, strobe, status] = parts else {
                    return;
                };
                let word = |b: usize| {
                    let c = &status[4 * b..4 * b + 4];
                    u32::from_le_bytes([c[0], c[1], c[2], c[3]])
                };
                for (b, &i) in batch.members.iter().enumerate() {
                    let s = |k: usize| real_at(state, b * STATE_STRIDE + k, precision);
                    let member_status = if word(2 * b) == 0 {
                        MemberStatus::Ok
                    } else {
                        MemberStatus::Diverged {
                            period: word(2 * b + 1) as u64,
                        }
                    };
                    outcomes[i] = Some(MemberOutcome {
                        final_state: [s(0), s(1), s(2), s(3)],
                        min: std::array::from_fn(|c| s(4 + c)),
                        max: std::array::from_fn(|c| s(9 + c)),
                        status: member_status,
                        steps_per_period: steps[i],
                        strobe_first: 0,
                        strobe_len: 0,
                    });
                    for slot in 0..slots {
                        let g = (b * slots + slot) * 4;
                        rings[i * slots + slot] =
                            std::array::from_fn(|c| real_at(strobe, g + c, precision));
                    }
                }
            },
        )?;
        Ok(())
    }
}
