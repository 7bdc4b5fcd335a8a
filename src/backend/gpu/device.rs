//! Device plumbing: a wgpu device opened on an adapter, its compiled kernels, buffers,
//! dispatches and read-back, with every wgpu failure turned into a typed error that
//! names the adapter and the operation.

use std::sync::{Arc, Mutex};

use wgpu::util::DeviceExt;

use super::layout::{BINDINGS, DispatchParams, ROAD_KERNEL_SOURCE, kernel_source, with_precision};
use crate::ensemble::{Precision, Tangents};
use crate::error::{QcarError, Result};

/// Precision, and whether the recorded-window code is compiled in.
type PipelineKey = (Precision, bool, Tangents);

/// A compiled kernel and its bind group layout.
pub(super) struct Pipeline {
    pipeline: wgpu::ComputePipeline,
    layout: wgpu::BindGroupLayout,
}

/// Buffers of at most this many bytes go back to the device's free list when a run is
/// done with them, for the next run to reuse: the studies' converge loops and
/// continuations make thousands of small runs, whose fixed cost is mostly buffer set-up.
/// Bigger buffers are made to size for each run (their work amortises them, and holding
/// them would keep device memory a later, smaller run does not need).
const REUSED_BUFFER_BYTES: u64 = 1 << 20;

/// Most buffers the free list holds (the oldest go first).
const FREE_BUFFERS: usize = 64;

/// Bytes of the buffer for `len` bytes of contents: for a small one (reusable), a power
/// of two of at least 256, so that runs of similar sizes share buffers; else `len`.
fn buffer_bytes(len: u64) -> u64 {
    let class = len.max(256).next_power_of_two();
    if class <= REUSED_BUFFER_BYTES {
        class
    } else {
        len
    }
}

/// A buffer in use by a run: back to the device's free list when dropped, if small.
pub(super) struct Leased<'a> {
    device: &'a Device,
    buffer: wgpu::Buffer,
}

impl std::ops::Deref for Leased<'_> {
    type Target = wgpu::Buffer;
    fn deref(&self) -> &wgpu::Buffer {
        &self.buffer
    }
}

impl Drop for Leased<'_> {
    fn drop(&mut self) {
        if self.buffer.size() <= REUSED_BUFFER_BYTES
            && let Ok(mut free) = self.device.free.lock()
        {
            if free.len() >= FREE_BUFFERS {
                free.remove(0);
            }
            free.push(self.buffer.clone());
        }
    }
}

/// A wgpu device ready to run the ensemble kernel.
pub(super) struct Device {
    device: wgpu::Device,
    queue: wgpu::Queue,
    pub info: wgpu::AdapterInfo,
    pub limits: wgpu::Limits,
    pub shader_f64: bool,
    lost: Arc<Mutex<Option<String>>>,
    /// Compiled kernels by (precision, with the recorded-window code).
    pipelines: Mutex<Vec<(PipelineKey, Arc<Pipeline>)>>,
    road_pipelines: Mutex<Vec<(Precision, Arc<Pipeline>)>>,
    /// Small buffers no run is using, for the next to reuse ([`Leased`]).
    free: Mutex<Vec<wgpu::Buffer>>,
    workgroup_size: u32,
}

impl Device {
    /// Opens a device on `adapter` with the adapter's own limits (and `SHADER_F64` where
    /// it has it), for kernels of `workgroup_size` invocations per workgroup.
    pub fn open(adapter: wgpu::Adapter, workgroup_size: u32) -> Result<Self> {
        let info = adapter.get_info();
        let limits = adapter.limits();
        let largest = limits
            .max_compute_invocations_per_workgroup
            .min(limits.max_compute_workgroup_size_x);
        if workgroup_size == 0 || workgroup_size > largest {
            return Err(QcarError::invalid(
                "workgroup_size",
                workgroup_size,
                format!(">= 1 and <= {largest} on {}", info.name),
            ));
        }
        let shader_f64 = super::adapters::has_f64(&adapter);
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
        .map_err(|e| QcarError::Gpu {
            adapter: info.name.clone(),
            operation: "opening the device".into(),
            message: e.to_string(),
        })?;
        let lost = Arc::new(Mutex::new(None));
        let flag = Arc::clone(&lost);
        device.set_device_lost_callback(move |reason, message| {
            if let Ok(mut l) = flag.lock() {
                *l = Some(format!("{reason:?}: {message}"));
            }
        });
        Ok(Device {
            device,
            queue,
            info,
            limits,
            shader_f64,
            lost,
            pipelines: Mutex::new(Vec::new()),
            road_pipelines: Mutex::new(Vec::new()),
            free: Mutex::new(Vec::new()),
            workgroup_size,
        })
    }

    fn error(&self, operation: &str, e: impl std::fmt::Display) -> QcarError {
        QcarError::Gpu {
            adapter: self.info.name.clone(),
            operation: operation.into(),
            message: e.to_string(),
        }
    }

    fn check_lost(&self) -> Result<()> {
        match self.lost.lock().ok().and_then(|l| l.clone()) {
            Some(reason) => Err(self.error("the device was lost", reason)),
            None => Ok(()),
        }
    }

    /// Runs `f` inside validation and out-of-memory error scopes.
    pub fn scoped<T>(&self, what: &str, f: impl FnOnce() -> T) -> Result<T> {
        let oom = self.device.push_error_scope(wgpu::ErrorFilter::OutOfMemory);
        let validation = self.device.push_error_scope(wgpu::ErrorFilter::Validation);
        let value = f();
        let v = pollster::block_on(validation.pop());
        let o = pollster::block_on(oom.pop());
        if let Some(e) = o {
            return Err(QcarError::DeviceMemory {
                adapter: self.info.name.clone(),
                operation: what.into(),
                message: e.to_string(),
            });
        }
        if let Some(e) = v {
            return Err(self.error(what, e));
        }
        self.check_lost()?;
        Ok(value)
    }

    /// The kernel for `precision`, with or without the recorded-window code (compiled
    /// once, then cached).
    pub fn pipeline(
        &self,
        precision: Precision,
        record: bool,
        tangents: Tangents,
    ) -> Result<Arc<Pipeline>> {
        let mut cache = self
            .pipelines
            .lock()
            .map_err(|_| QcarError::Internal("the GPU pipeline cache is poisoned".into()))?;
        let key = (precision, record, tangents);
        if let Some((_, p)) = cache.iter().find(|(q, _)| *q == key) {
            return Ok(Arc::clone(p));
        }
        let constants = [
            ("WORKGROUP_SIZE", self.workgroup_size as f64),
            ("RECORD", if record { 1.0 } else { 0.0 }),
            ("MONODROMY", if tangents.monodromy { 1.0 } else { 0.0 }),
            ("LYAPUNOV", if tangents.lyapunov { 1.0 } else { 0.0 }),
        ];
        let p = self.compile("ensemble", &kernel_source(precision), &constants)?;
        let p = Arc::new(p);
        cache.push((key, Arc::clone(&p)));
        Ok(p)
    }

    /// The road kernel for `precision` (compiled once per device and precision).
    pub fn road_pipeline(&self, precision: Precision) -> Result<Arc<Pipeline>> {
        let mut cache = self
            .road_pipelines
            .lock()
            .map_err(|_| QcarError::Internal("the GPU pipeline cache is poisoned".into()))?;
        if let Some((_, p)) = cache.iter().find(|(q, _)| *q == precision) {
            return Ok(Arc::clone(p));
        }
        let source = with_precision(ROAD_KERNEL_SOURCE, precision);
        let constants = [("WORKGROUP_SIZE", self.workgroup_size as f64)];
        let p = Arc::new(self.compile("road", &source, &constants)?);
        cache.push((precision, Arc::clone(&p)));
        Ok(p)
    }

    /// Compiles `source`'s `main` with the overridable `constants`.
    fn compile(&self, label: &str, source: &str, constants: &[(&str, f64)]) -> Result<Pipeline> {
        self.scoped(&format!("compiling the {label} kernel"), || {
            let module = self
                .device
                .create_shader_module(wgpu::ShaderModuleDescriptor {
                    label: Some(label),
                    source: wgpu::ShaderSource::Wgsl(source.into()),
                });
            let pipeline = self
                .device
                .create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
                    label: Some(label),
                    layout: None,
                    module: &module,
                    entry_point: Some("main"),
                    compilation_options: wgpu::PipelineCompilationOptions {
                        constants,
                        zero_initialize_workgroup_memory: false,
                    },
                    cache: None,
                });
            let layout = pipeline.get_bind_group_layout(0);
            Pipeline { pipeline, layout }
        })
    }

    /// A free buffer of exactly `size` bytes and `usage`, if the free list has one.
    fn reuse(&self, size: u64, usage: wgpu::BufferUsages) -> Option<wgpu::Buffer> {
        let mut free = self.free.lock().ok()?;
        let at = free
            .iter()
            .position(|b| b.size() == size && b.usage() == usage)?;
        Some(free.remove(at))
    }

    /// A buffer of `usage` holding `contents` (a small one reused from an earlier run,
    /// its whole size overwritten).
    fn upload(&self, label: &str, contents: &[u8], usage: wgpu::BufferUsages) -> Leased<'_> {
        let usage = usage | wgpu::BufferUsages::COPY_DST;
        let buffer = match self.reuse(contents.len() as u64, usage) {
            Some(b) => {
                self.queue.write_buffer(&b, 0, contents);
                b
            }
            None => self
                .device
                .create_buffer_init(&wgpu::util::BufferInitDescriptor {
                    label: Some(label),
                    contents,
                    usage,
                }),
        };
        Leased {
            device: self,
            buffer,
        }
    }

    /// A storage buffer of `len` bytes whose contents `fill` writes, in `scratch` (reused
    /// from buffer to buffer: for big ensembles fresh host memory, and so page faults, are
    /// a good part of a run's fixed cost). The bytes past `len` are zero.
    pub fn storage_with(
        &self,
        label: &str,
        len: usize,
        writable: bool,
        scratch: &mut Vec<u8>,
        fill: impl FnOnce(&mut [u8]),
    ) -> Leased<'_> {
        let mut usage = wgpu::BufferUsages::STORAGE;
        if writable {
            usage |= wgpu::BufferUsages::COPY_SRC;
        }
        scratch.clear();
        // wgpu rejects empty bindings; a zero pad keeps every binding valid. A small
        // buffer is padded to its size class, so that later runs can reuse it.
        let padded = (len.max(16) as u64).next_multiple_of(wgpu::COPY_BUFFER_ALIGNMENT);
        scratch.resize(buffer_bytes(padded) as usize, 0);
        fill(&mut scratch[..len]);
        self.upload(label, scratch, usage)
    }

    /// Submits one dispatch of `pipeline` over `groups` workgroups, with the storage
    /// buffers of bindings 1.. in `buffers`.
    pub fn dispatch(
        &self,
        pipeline: &Pipeline,
        params: &DispatchParams,
        buffers: &[&wgpu::Buffer; BINDINGS.len() - 1],
        groups: u32,
    ) -> Result<wgpu::SubmissionIndex> {
        let indices: Vec<u32> = BINDINGS.iter().map(|b| b.index).collect();
        self.dispatch_bytes(
            "ensemble",
            pipeline,
            bytemuck::bytes_of(params),
            buffers,
            &indices,
            groups,
        )
    }

    /// Binds `uniform` at `indices[0]` and `buffers` at the rest, and submits `groups`
    /// workgroups of `pipeline`.
    pub fn dispatch_bytes(
        &self,
        label: &str,
        pipeline: &Pipeline,
        uniform: &[u8],
        buffers: &[&wgpu::Buffer],
        indices: &[u32],
        groups: u32,
    ) -> Result<wgpu::SubmissionIndex> {
        self.scoped(&format!("dispatching the {label} kernel"), || {
            // Padded to a size class, so that every dispatch after the first reuses one.
            // (A queued write lands after the submissions before it: a dispatch in
            // flight keeps its own parameters.)
            let mut contents = uniform.to_vec();
            contents.resize(buffer_bytes(uniform.len() as u64) as usize, 0);
            let uniform = self.upload("dispatch", &contents, wgpu::BufferUsages::UNIFORM);
            let entries: Vec<wgpu::BindGroupEntry> = std::iter::once(&*uniform)
                .chain(buffers.iter().copied())
                .zip(indices)
                .map(|(buf, &index)| wgpu::BindGroupEntry {
                    binding: index,
                    resource: buf.as_entire_binding(),
                })
                .collect();
            let bind = self.device.create_bind_group(&wgpu::BindGroupDescriptor {
                label: Some(label),
                layout: &pipeline.layout,
                entries: &entries,
            });
            let mut encoder = self
                .device
                .create_command_encoder(&wgpu::CommandEncoderDescriptor { label: None });
            {
                let mut pass = encoder.begin_compute_pass(&wgpu::ComputePassDescriptor {
                    label: Some(label),
                    timestamp_writes: None,
                });
                pass.set_pipeline(&pipeline.pipeline);
                pass.set_bind_group(0, &bind, &[]);
                pass.dispatch_workgroups(groups, 1, 1);
            }
            self.queue.submit([encoder.finish()])
        })
    }

    /// Waits for submission `index` to finish.
    pub fn wait(&self, index: wgpu::SubmissionIndex) -> Result<()> {
        self.device
            .poll(wgpu::PollType::Wait {
                submission_index: Some(index),
                timeout: None,
            })
            .map_err(|e| self.error("waiting for the kernel", e))?;
        self.check_lost()
    }

    /// Copies `buffers` (each its first `size` bytes) to one staging buffer, maps it and
    /// hands `read` the parts, in order, in place.
    pub fn read_back(
        &self,
        buffers: &[(&wgpu::Buffer, u64)],
        read: impl FnOnce(&[&[u8]]) -> Result<()>,
    ) -> Result<()> {
        let total: u64 = buffers.iter().map(|(_, s)| s).sum();
        let usage = wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST;
        let size = buffer_bytes(total);
        let staging = match self.reuse(size, usage) {
            Some(buffer) => Leased {
                device: self,
                buffer,
            },
            None => self.scoped("allocating the read-back buffer", || Leased {
                device: self,
                buffer: self.device.create_buffer(&wgpu::BufferDescriptor {
                    label: Some("read-back"),
                    size,
                    usage,
                    mapped_at_creation: false,
                }),
            })?,
        };
        let mut encoder = self
            .device
            .create_command_encoder(&wgpu::CommandEncoderDescriptor { label: None });
        let mut offset = 0;
        for (b, size) in buffers {
            encoder.copy_buffer_to_buffer(b, 0, &staging, offset, *size);
            offset += size;
        }
        // One wait for the kernels before, the copies and the mapping: the queue runs
        // them in order, and the mapping completes after the copies.
        self.queue.submit([encoder.finish()]);
        let (tx, rx) = std::sync::mpsc::channel();
        let slice = staging.slice(..total);
        slice.map_async(wgpu::MapMode::Read, move |r| {
            let _ = tx.send(r);
        });
        self.device
            .poll(wgpu::PollType::wait_indefinitely())
            .map_err(|e| self.error("mapping the read-back buffer", e))?;
        self.check_lost()?;
        rx.recv()
            .map_err(|e| self.error("mapping the read-back buffer", e))?
            .map_err(|e| self.error("mapping the read-back buffer", e))?;
        let outcome = {
            let data = slice
                .get_mapped_range()
                .map_err(|e| self.error("reading the read-back buffer", e))?;
            let mut parts = Vec::with_capacity(buffers.len());
            let mut offset = 0usize;
            for (_, size) in buffers {
                parts.push(&data[offset..offset + *size as usize]);
                offset += *size as usize;
            }
            read(&parts)
        };
        staging.unmap();
        outcome
    }

    /// Bytes the device's allocator holds now, where the backend reports it (Vulkan and
    /// DX12; `None` on GL and Metal).
    pub fn allocated_bytes(&self) -> Option<u64> {
        self.device
            .generate_allocator_report()
            .map(|r| r.total_allocated_bytes)
    }
}
