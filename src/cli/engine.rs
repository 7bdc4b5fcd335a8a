//! Options shared by every command that runs an ensemble, and the progress bar.

use clap::{Args, ValueEnum};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};

use crate::backend::{self, BackendChoice, GpuOptions, Progress, Selected};
use crate::ensemble::Precision;
use crate::error::Result;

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

impl EngineArgs {
    /// Opens the chosen engine and says on stderr which one it is and why.
    pub fn open(&self) -> Result<Selected> {
        if let Some(0) = self.threads {
            return Err(crate::QcarError::invalid("threads", 0, ">= 1"));
        }
        let choice = match (self.backend, &self.adapter) {
            (BackendArg::Cpu, _) => BackendChoice::Cpu,
            (BackendArg::Reference, _) => BackendChoice::Reference,
            (BackendArg::Gpu, _) | (BackendArg::Auto, Some(_)) => BackendChoice::Gpu,
            (BackendArg::Auto, None) => BackendChoice::Auto,
        };
        let selected = backend::select(
            choice,
            self.adapter.as_deref(),
            self.precision.into(),
            self.threads,
            GpuOptions::default(),
        )?;
        eprintln!("{}", selected.reason);
        if self.precision == PrecisionArg::F32
            && selected.backend.describe().starts_with("reference")
        {
            eprintln!("note: the reference backend computes in f64");
        }
        Ok(selected)
    }
}

/// A progress bar over member-steps on stderr; drawn only on a terminal.
pub struct Bar(ProgressBar);

impl Bar {
    /// A bar for `total` member-steps.
    pub fn new(total: u64) -> Self {
        let bar = ProgressBar::with_draw_target(Some(total), ProgressDrawTarget::stderr());
        let style = ProgressStyle::with_template(
            "{bar:40} {percent:>3}% {human_pos}/{human_len} member-steps  {per_sec}  ETA {eta}",
        )
        .unwrap_or_else(|_| ProgressStyle::default_bar());
        bar.set_style(style);
        Bar(bar)
    }

    /// Removes the bar.
    pub fn finish(&self) {
        self.0.finish_and_clear();
    }
}

impl Progress for Bar {
    fn add(&self, member_steps: u64) {
        self.0.inc(member_steps);
    }
}
