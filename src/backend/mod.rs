//! Ensemble backends: one trait, a CPU implementation (the f64 reference, parallel over
//! members) and a GPU implementation (wgpu compute shaders), returning the same result.

pub mod calibrate;
pub mod cpu;
pub mod gpu;
pub mod reference;

pub use cpu::CpuBackend;
pub use gpu::{GpuBackend, GpuOptions};
pub use reference::ReferenceBackend;

use crate::ensemble::{Ensemble, EnsembleResult, Precision, RunConfig};
use crate::error::{QcarError, Result};

/// Runs `work` on a rayon pool of `threads` threads, or on the global pool for `None`.
pub(crate) fn in_pool<R: Send>(
    threads: Option<usize>,
    work: impl FnOnce() -> R + Send,
) -> Result<R> {
    match threads {
        Some(t) => Ok(rayon::ThreadPoolBuilder::new()
            .num_threads(t)
            .build()
            .map_err(|e| QcarError::Cpu(format!("cannot start {t} threads: {e}")))?
            .install(work)),
        None => Ok(work()),
    }
}

/// Receives progress, in member-steps, from a running backend (from any thread).
pub trait Progress: Sync {
    /// `member_steps` more member-steps are done.
    fn add(&self, member_steps: u64);
}

/// Progress that goes nowhere.
#[derive(Debug, Clone, Copy, Default)]
pub struct NoProgress;

impl Progress for NoProgress {
    fn add(&self, _member_steps: u64) {}
}

/// An engine that integrates ensembles.
pub trait Backend {
    /// The engine in words (backend, device).
    fn describe(&self) -> String;

    /// Integrates every member of `ensemble` as `config` says.
    fn run(
        &self,
        ensemble: &Ensemble,
        config: &RunConfig,
        progress: &dyn Progress,
    ) -> Result<EnsembleResult>;
}

/// Which backend a command should use.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum BackendChoice {
    /// A hardware GPU adapter (discrete, integrated or virtual) when one exists and a short
    /// calibration run finds it faster than the CPU backend, else the CPU backend;
    /// software adapters such as lavapipe only when asked for.
    #[default]
    Auto,
    /// The fast CPU backend.
    Cpu,
    /// The f64 reference RK4 (the oracle the other backends are tested against).
    Reference,
    /// A GPU adapter; an error when there is none.
    Gpu,
}

/// A backend ready to run, and why it was chosen.
pub struct Selected {
    /// The engine.
    pub backend: Box<dyn Backend>,
    /// One line saying what was chosen and why.
    pub reason: String,
}

/// Opens the backend `choice` asks for. `adapter` (index or part of a name) picks the GPU
/// adapter; with `auto` it takes that adapter without calibrating (unless the run needs
/// f64 and the adapter has none). `precision` steers the choice towards adapters that can
/// run it.
pub fn select(
    choice: BackendChoice,
    adapter: Option<&str>,
    precision: Precision,
    cpu_threads: Option<usize>,
    gpu_options: GpuOptions,
) -> Result<Selected> {
    let need_f64 = precision == Precision::F64;
    let cpu = || CpuBackend::new(cpu_threads).describe();
    match choice {
        BackendChoice::Cpu => Ok(Selected {
            reason: format!("backend: {} (--backend cpu)", cpu()),
            backend: Box::new(CpuBackend::new(cpu_threads)),
        }),
        BackendChoice::Reference => {
            let b = ReferenceBackend::new(cpu_threads);
            Ok(Selected {
                reason: format!("backend: {} (--backend reference)", b.describe()),
                backend: Box::new(b),
            })
        }
        BackendChoice::Gpu => match GpuBackend::open(adapter, need_f64, gpu_options)? {
            Some(g) => Ok(Selected {
                reason: format!("backend: {} (--backend gpu)", g.describe()),
                backend: Box::new(g),
            }),
            None => Err(QcarError::Gpu(
                "--backend gpu: no GPU adapter found (no Vulkan, Metal, DX12 or GL device; \
                 on Debian, `apt-get install mesa-vulkan-drivers` provides a software one); \
                 use --backend cpu"
                    .into(),
            )),
        },
        BackendChoice::Auto => match GpuBackend::open(adapter, need_f64, gpu_options)? {
            Some(g) if need_f64 && !g.supports_f64() => Ok(Selected {
                reason: format!(
                    "backend: {} (auto: the GPU adapter {} has no f64)",
                    cpu(),
                    g.adapter_info().name
                ),
                backend: Box::new(CpuBackend::new(cpu_threads)),
            }),
            // An adapter named by the user is taken as it is, software or not.
            Some(g) if adapter.is_some() => Ok(Selected {
                reason: format!("backend: {} (auto with --adapter)", g.describe()),
                backend: Box::new(g),
            }),
            Some(g) if g.is_hardware() => {
                // A hardware GPU is usually far faster, but an integrated one need not
                // beat a many-core CPU: a short calibration run on both decides. A GPU
                // that fails it (device lost, watchdog) leaves the work to the CPU.
                let c = CpuBackend::new(cpu_threads);
                let (best, why) = match calibrate::fastest(&[&g, &c], precision) {
                    Ok((best, rates)) => (
                        best,
                        format!(
                            "auto: calibration run of {} members, {:.2e} member-steps/s on the GPU, {:.2e} on the CPU",
                            calibrate::CALIBRATION_MEMBERS,
                            rates[0],
                            rates[1]
                        ),
                    ),
                    Err(e) => (1, format!("auto: the GPU failed its calibration run: {e}")),
                };
                Ok(if best == 0 {
                    Selected {
                        reason: format!("backend: {} ({why})", g.describe()),
                        backend: Box::new(g),
                    }
                } else {
                    Selected {
                        reason: format!("backend: {} ({why})", c.describe()),
                        backend: Box::new(c),
                    }
                })
            }
            Some(g) => Ok(Selected {
                reason: format!(
                    "backend: {} (auto: the best adapter, {}, is a software rasteriser; \
                     ask for it with --backend gpu)",
                    cpu(),
                    g.adapter_info().name
                ),
                backend: Box::new(CpuBackend::new(cpu_threads)),
            }),
            None => Ok(Selected {
                reason: format!("backend: {} (auto: no GPU adapter found)", cpu()),
                backend: Box::new(CpuBackend::new(cpu_threads)),
            }),
        },
    }
}
