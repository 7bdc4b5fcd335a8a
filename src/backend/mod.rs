//! Ensemble backends: one trait and three engines that run an ensemble's [`Plan`] and
//! return the same [`EnsembleResult`]: the f64 reference (the oracle, one member per
//! task), the fast CPU backend (explicit SIMD over blocks of members) and the GPU backend
//! (wgpu compute shaders). [`select`] opens the one a command asks for.
//!
//! Backends speak no command line: their errors and the reasons of [`select`] are data
//! that the CLI phrases.

pub mod calibrate;
pub mod cpu;
#[cfg(feature = "gpu")]
pub mod gpu;
mod gpu_options;
pub mod host;
pub mod reference;

pub use cpu::CpuBackend;
#[cfg(feature = "gpu")]
pub use gpu::GpuBackend;
pub use gpu_options::GpuOptions;
pub use reference::ReferenceBackend;

use std::sync::{Arc, OnceLock};

use crate::ensemble::road::{RoadPlan, RoadRun};
use crate::ensemble::{Capabilities, Ensemble, EnsembleResult, Plan, Precision, RunConfig, Spare};
use crate::error::{QcarError, Result};

/// A rayon pool of a fixed number of worker threads, built on first use and kept for every
/// later run (building one per run costs a thread start per worker); `None` threads run
/// on the global pool.
#[derive(Debug, Clone, Default)]
pub(crate) struct Pool {
    threads: Option<usize>,
    pool: Arc<OnceLock<std::result::Result<rayon::ThreadPool, String>>>,
}

impl Pool {
    /// A pool of `threads` workers (`None`: rayon's global pool, one per core or
    /// `RAYON_NUM_THREADS`).
    pub(crate) fn new(threads: Option<usize>) -> Self {
        Pool {
            threads,
            pool: Arc::new(OnceLock::new()),
        }
    }

    /// Worker threads a run uses.
    pub(crate) fn threads(&self) -> usize {
        self.threads.unwrap_or_else(rayon::current_num_threads)
    }

    /// Runs `work` on the pool.
    pub(crate) fn install<R: Send>(&self, work: impl FnOnce() -> R + Send) -> Result<R> {
        let Some(threads) = self.threads else {
            return Ok(work());
        };
        let pool = self.pool.get_or_init(|| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .map_err(|e| e.to_string())
        });
        match pool {
            Ok(p) => Ok(p.install(work)),
            Err(message) => Err(QcarError::Threads {
                threads,
                message: message.clone(),
            }),
        }
    }
}

/// Receives progress, in member-steps, from a running backend (from any thread).
pub trait Progress: Sync {
    /// `member_steps` more member-steps are done.
    fn add(&self, member_steps: u64);

    /// The run's cancellation token, where it has one of its own (the process-wide
    /// interrupt stops it either way).
    fn cancel(&self) -> Option<&crate::error::Cancel> {
        None
    }

    /// Whether the run was asked to stop (by its token or the process): the engines look
    /// between blocks of work.
    fn stop_requested(&self) -> bool {
        self.cancel()
            .map_or_else(crate::error::interrupted, |c| c.requested().is_some())
    }

    /// `Err(Interrupted)` once the run was asked to stop.
    fn check_stop(&self) -> Result<()> {
        match self.cancel() {
            Some(c) => c.check(),
            None => crate::error::check_interrupt(),
        }
    }
}

/// Progress that goes nowhere.
#[derive(Debug, Clone, Copy, Default)]
pub struct NoProgress;

impl Progress for NoProgress {
    fn add(&self, _member_steps: u64) {}
}

/// An engine that integrates ensembles. `Send + Sync`: a program may open one engine and
/// hand it to another thread, or share it between threads (each run takes `&self`).
pub trait Backend: Send + Sync {
    /// The engine in words (backend, device, threads).
    fn describe(&self) -> String;

    /// What it can run.
    fn capabilities(&self) -> Capabilities;

    /// Integrates every member of `plan`.
    fn run_plan(&self, plan: &Plan<'_>, progress: &dyn Progress) -> Result<EnsembleResult>;

    /// Runs a road ensemble (`qcar road`): one outcome per member, in plan order.
    /// `progress` counts member-steps.
    fn run_road(&self, plan: &RoadPlan, progress: &dyn Progress) -> Result<RoadRun>;

    /// The most device memory the last run held, bytes, where the engine can measure it
    /// (a GPU whose graphics API reports its allocations); `None` otherwise.
    fn peak_device_bytes(&self) -> Option<u64> {
        None
    }

    /// Plans and integrates every member of `ensemble` as `config` says.
    fn run(
        &self,
        ensemble: &Ensemble,
        config: &RunConfig,
        progress: &dyn Progress,
    ) -> Result<EnsembleResult> {
        self.run_plan(&Plan::new(ensemble, config)?, progress)
    }

    /// [`Backend::run_plan`], writing the result into `spare`'s storage where the engine
    /// can (see [`Spare`]); the same result either way. The default releases the spare's
    /// storage first: a caller that keeps each result would otherwise hold two.
    fn run_plan_reusing(
        &self,
        plan: &Plan<'_>,
        progress: &dyn Progress,
        spare: &mut Spare,
    ) -> Result<EnsembleResult> {
        *spare = Spare::default();
        self.run_plan(plan, progress)
    }

    /// [`Backend::run`] into `spare`'s storage where the engine can (see [`Spare`]).
    fn run_reusing(
        &self,
        ensemble: &Ensemble,
        config: &RunConfig,
        progress: &dyn Progress,
        spare: &mut Spare,
    ) -> Result<EnsembleResult> {
        self.run_plan_reusing(&Plan::new(ensemble, config)?, progress, spare)
    }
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
    /// A GPU adapter; [`QcarError::NoAdapter`] when there is none.
    Gpu,
}

/// Why [`select`] chose the backend it did.
#[derive(Debug, Clone, PartialEq)]
pub enum Reason {
    /// The choice named this backend.
    Asked,
    /// `Auto` with an adapter named: the adapter is taken as it is.
    NamedAdapter,
    /// `Auto` found no adapter.
    NoAdapter,
    /// `Auto` found only adapters without f64 for an f64 run (`adapter` the best).
    NoF64 {
        /// The best adapter.
        adapter: String,
    },
    /// `Auto` found only software adapters (`adapter` the best).
    SoftwareAdapter {
        /// The best adapter.
        adapter: String,
    },
    /// `Auto` measured a hardware GPU against the CPU backend.
    Calibrated {
        /// Members of the calibration run.
        members: usize,
        /// The GPU's rate, member-steps/s.
        gpu_rate: f64,
        /// The CPU backend's rate, member-steps/s.
        cpu_rate: f64,
    },
    /// `Auto`: the GPU failed its calibration run, so the CPU backend runs.
    CalibrationFailed {
        /// The failure.
        error: String,
    },
}

/// A backend ready to run, and why it was chosen.
pub struct Selected {
    /// The engine.
    pub backend: Box<dyn Backend>,
    /// Why it was chosen.
    pub reason: Reason,
}

/// Opens the backend `choice` asks for. `adapter` (index or part of a name) picks the GPU
/// adapter; with `Auto` it takes that adapter without calibrating (unless the run needs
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
    let selected = |backend: Box<dyn Backend>, reason| Ok(Selected { backend, reason });
    let cpu = || Box::new(CpuBackend::new(cpu_threads));
    #[cfg(not(feature = "gpu"))]
    {
        let _ = (adapter, need_f64, gpu_options);
        match choice {
            BackendChoice::Cpu => selected(cpu(), Reason::Asked),
            BackendChoice::Reference => {
                selected(Box::new(ReferenceBackend::new(cpu_threads)), Reason::Asked)
            }
            BackendChoice::Gpu => Err(QcarError::invalid(
                "backend",
                "gpu",
                "auto, cpu or reference: this build of qcar has no GPU backend (it was \
                 built without the `gpu` feature)",
            )),
            BackendChoice::Auto => selected(cpu(), Reason::NoAdapter),
        }
    }
    #[cfg(feature = "gpu")]
    match choice {
        BackendChoice::Cpu => selected(cpu(), Reason::Asked),
        BackendChoice::Reference => {
            selected(Box::new(ReferenceBackend::new(cpu_threads)), Reason::Asked)
        }
        BackendChoice::Gpu => match GpuBackend::find(adapter, need_f64)? {
            // Told before a device is opened on it.
            Some(a) if need_f64 && !gpu::adapters::has_f64(&a) => {
                Err(QcarError::UnsupportedPrecision {
                    backend: a.get_info().name,
                    precision: "f64",
                    missing: "SHADER_F64",
                })
            }
            Some(a) => selected(
                Box::new(GpuBackend::from_adapter(a, gpu_options)?),
                Reason::Asked,
            ),
            None => Err(QcarError::NoAdapter),
        },
        BackendChoice::Auto => match GpuBackend::find(adapter, need_f64)? {
            Some(a) if need_f64 && !gpu::adapters::has_f64(&a) => selected(
                cpu(),
                Reason::NoF64 {
                    adapter: a.get_info().name,
                },
            ),
            Some(a) => gpu::auto_on(a, adapter.is_some(), precision, cpu_threads, gpu_options),
            None => selected(cpu(), Reason::NoAdapter),
        },
    }
}

#[cfg(test)]
mod tests {
    use std::sync::Arc;

    use crate::backend::{Backend, BackendChoice, GpuOptions, Selected, select};
    use crate::ensemble::Precision;

    #[test]
    fn engines_move_between_threads_and_are_shared() {
        fn send_sync<T: Send + Sync + ?Sized>() {}
        send_sync::<dyn Backend>();
        send_sync::<Selected>();
        let selected = select(
            BackendChoice::Cpu,
            None,
            Precision::F64,
            Some(1),
            GpuOptions::default(),
        )
        .unwrap();
        let engine: Arc<dyn Backend> = Arc::from(selected.backend);
        let other = Arc::clone(&engine);
        let there = std::thread::spawn(move || other.describe()).join().unwrap();
        assert_eq!(there, engine.describe());
    }
}
