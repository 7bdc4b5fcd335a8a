//! Options shared by every command that runs an ensemble, why a backend was chosen in
//! words, provenance, and the progress bar.

use clap::{Args, ValueEnum};

use super::Console;
use crate::backend::{self, Backend, BackendChoice, GpuOptions, Reason, Selected};
use crate::ensemble::Precision;
use crate::error::{QcarError, Result};
use crate::model::VehicleParams;
use crate::output::Provenance;

/// `--backend` values.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum BackendArg {
    /// A hardware GPU when one exists and a calibration run finds it faster than the CPU, else the CPU (software adapters only on request).
    Auto,
    /// The fast CPU backend (SIMD lanes over members, all cores), f32 or f64.
    Cpu,
    /// The f64 reference RK4, one member per task (the oracle; slow).
    Reference,
    /// A GPU adapter (an error when there is none).
    Gpu,
}

/// `--precision` values.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum PrecisionArg {
    /// 32-bit floats (the reference backend computes in f64).
    F32,
    /// 64-bit floats.
    F64,
}

impl From<PrecisionArg> for Precision {
    fn from(p: PrecisionArg) -> Self {
        match p {
            PrecisionArg::F32 => Precision::F32,
            PrecisionArg::F64 => Precision::F64,
        }
    }
}

/// Engine options of ensemble commands.
#[derive(Debug, Clone, Args)]
pub struct EngineArgs {
    /// Which engine integrates the ensemble.
    #[arg(long, value_enum, default_value_t = BackendArg::Auto)]
    pub backend: BackendArg,
    /// GPU adapter, by index or part of its name (see `qcar devices`).
    #[arg(long, value_name = "NAME|INDEX")]
    pub adapter: Option<String>,
    /// Floating-point precision.
    #[arg(long, value_enum, default_value_t = PrecisionArg::F64)]
    pub precision: PrecisionArg,
    /// CPU backend worker threads (default: all cores).
    #[arg(long, value_name = "T")]
    pub threads: Option<usize>,
}

/// Why a backend was chosen, in words.
fn reason_text(reason: &Reason, choice: BackendArg) -> String {
    match reason {
        Reason::Asked => format!(
            "--backend {}",
            match choice {
                BackendArg::Auto => "auto",
                BackendArg::Cpu => "cpu",
                BackendArg::Reference => "reference",
                BackendArg::Gpu => "gpu",
            }
        ),
        Reason::NamedAdapter => "auto with --adapter".into(),
        Reason::NoAdapter => "auto: no GPU adapter found".into(),
        Reason::NoF64 { adapter } => format!("auto: the GPU adapter {adapter} has no f64"),
        Reason::SoftwareAdapter { adapter } => format!(
            "auto: the best adapter, {adapter}, is a software rasteriser; ask for it with --backend gpu"
        ),
        Reason::Calibrated {
            members,
            gpu_rate,
            cpu_rate,
        } => format!(
            "auto: calibration run of {members} members, {gpu_rate:.2e} member-steps/s on the GPU, {cpu_rate:.2e} on the CPU"
        ),
        Reason::CalibrationFailed { error } => {
            format!("auto: the GPU failed its calibration run: {error}")
        }
    }
}

/// Most worker threads per core `--threads` accepts: the kernel is compute-bound, so more
/// than a few per core only add start-up time (5000 threads took 30 s).
const MAX_THREADS_PER_CORE: usize = 4;

/// Checks `--threads`: at least 1, at most [`MAX_THREADS_PER_CORE`] per core.
pub fn check_threads(threads: Option<usize>) -> Result<()> {
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let most = MAX_THREADS_PER_CORE * cores;
    match threads {
        Some(0) => Err(QcarError::invalid("--threads", 0, ">= 1")),
        Some(t) if t > most => Err(QcarError::invalid(
            "--threads",
            t,
            format!(
                "<= {most} ({MAX_THREADS_PER_CORE} per core on this machine's {cores}; more only cost start-up time)"
            ),
        )),
        _ => Ok(()),
    }
}

impl EngineArgs {
    /// The precision asked for.
    pub fn precision(&self) -> Precision {
        self.precision.into()
    }

    /// Checks the engine options without opening anything.
    pub fn validate(&self) -> Result<()> {
        check_threads(self.threads)?;
        // A flag the chosen engine would ignore is refused: the user meant something.
        let on_cpu = matches!(self.backend, BackendArg::Cpu | BackendArg::Reference);
        super::refuse_unused(
            "--adapter",
            self.adapter.as_ref(),
            !on_cpu,
            "--backend gpu or auto",
            "the CPU engines use no adapter",
        )?;
        super::refuse_unused(
            "--threads",
            self.threads,
            self.backend != BackendArg::Gpu,
            "--backend cpu, reference or auto",
            "--backend gpu runs on the GPU",
        )
    }

    /// The library's engine options these flags ask for (not yet checked: see
    /// [`EngineArgs::validate`]).
    pub fn options(&self) -> crate::studies::EngineOptions {
        crate::studies::EngineOptions {
            backend: match self.backend {
                BackendArg::Cpu => BackendChoice::Cpu,
                BackendArg::Reference => BackendChoice::Reference,
                BackendArg::Gpu => BackendChoice::Gpu,
                BackendArg::Auto => BackendChoice::Auto,
            },
            precision: self.precision(),
            threads: self.threads,
            adapter: self.adapter.clone(),
            gpu: GpuOptions::default(),
        }
    }

    /// Opens the chosen engine and says on stderr which one it is and why.
    pub fn open(&self, out: &Console) -> Result<Selected> {
        self.validate()?;
        let o = self.options();
        let selected = super::flags::with_flags(&[], || {
            backend::select(
                o.backend,
                o.adapter.as_deref(),
                o.precision,
                o.threads,
                o.gpu,
            )
        })?;
        out.note(format!(
            "backend: {} ({})",
            selected.backend.describe(),
            reason_text(&selected.reason, self.backend)
        ));
        let requested = self.precision();
        if selected.backend.capabilities().runs(requested) == Some(Precision::F64)
            && requested == Precision::F32
        {
            out.note("note: the reference backend computes in f64");
        }
        Ok(selected)
    }
}

/// The provenance of this run's outputs.
pub fn provenance(
    vehicle: Option<&VehicleParams>,
    backend: Option<&dyn Backend>,
    precision: Option<Precision>,
    seed: Option<u64>,
) -> Provenance {
    let mut p = Provenance::of_this_run();
    p.vehicle = vehicle.copied();
    if let Some(b) = backend {
        let caps = b.capabilities();
        p.backend = Some(b.describe());
        p.adapter = caps.adapter.clone();
        p.precision = precision
            .and_then(|q| caps.runs(q))
            .map(|q| q.label().to_string());
    } else {
        p.precision = precision.map(|q| q.label().to_string());
    }
    p.seed = seed;
    p
}

pub use super::progress::{Bar, StudyBar};
