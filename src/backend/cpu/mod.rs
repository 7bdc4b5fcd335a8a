//! The fast CPU backend: members in structure-of-arrays blocks that share their step
//! count and vehicle, every step of a block computed with explicit SIMD vectors (AVX-512
//! or AVX2 with FMA, chosen at run time on x86-64; a portable form elsewhere), blocks
//! spread over cores with rayon. A block's state stays in L1 cache for the whole run, and
//! the forcing comes from the shared per-N table as one broadcast per step.
//!
//! It computes the same quantities as the reference backend (extremes with the same
//! refinement, the stroboscopic ring, divergence with the last good state), in f32 or
//! f64; the only differences are rounding (it fuses multiply-adds), which the tests bound
//! against the reference.

mod dispatch;
mod isa;
mod kernel;
mod pack;
mod real;
mod road;
mod run;
// Private: its x86 vector types are sound only inside the kernels `dispatch` runs
// under `#[target_feature]` after detecting the features.
mod simd;

pub use isa::Simd;
pub use real::Real;

use super::{Backend, Pool, Progress};
use crate::ensemble::road::{RoadPlan, RoadRun};
use crate::ensemble::{Capabilities, EnsembleResult, Plan, Precision, Spare};
use crate::error::Result;
use crate::integrate::MAX_STEPS_PER_PERIOD;

/// Members per block: 8 to 32 vectors, enough independent work per step to hide the
/// latency of the RK4 stages, while a block's state, constants and extremes (about 30 KB
/// in f64) stay in L1 cache. Measured best among 32..256 on AVX-512.
pub const BLOCK: usize = 128;

/// The fast CPU backend.
#[derive(Debug, Clone, Default)]
pub struct CpuBackend {
    pool: Pool,
    /// Instruction set; `None`: the best this machine has.
    simd: Option<Simd>,
}

impl CpuBackend {
    /// A backend on `threads` worker threads (`None`: all cores, or `RAYON_NUM_THREADS`).
    pub fn new(threads: Option<usize>) -> Self {
        CpuBackend {
            pool: Pool::new(threads),
            simd: None,
        }
    }

    /// The same backend restricted to the instruction set `simd` (for tests and
    /// benchmarks; running fails if the machine lacks it).
    pub fn with_simd(mut self, simd: Simd) -> Self {
        self.simd = Some(simd);
        self
    }

    fn thread_count(&self) -> usize {
        self.pool.threads()
    }

    /// The instruction set it runs with.
    pub fn simd(&self) -> Simd {
        self.simd.unwrap_or_else(Simd::best)
    }
}

impl Backend for CpuBackend {
    fn describe(&self) -> String {
        let threads = self.thread_count();
        let plural = if threads == 1 { "" } else { "s" };
        format!("cpu ({}, {threads} thread{plural})", self.simd())
    }

    fn capabilities(&self) -> Capabilities {
        Capabilities {
            name: format!("cpu ({})", self.simd()),
            precisions: vec![Precision::F32, Precision::F64],
            max_steps_per_period: MAX_STEPS_PER_PERIOD,
            adapter: None,
            tangents: true,
        }
    }

    fn run_plan(&self, plan: &Plan<'_>, progress: &dyn Progress) -> Result<EnsembleResult> {
        self.dispatch(plan, progress, &mut Spare::default())
    }

    fn run_plan_reusing(
        &self,
        plan: &Plan<'_>,
        progress: &dyn Progress,
        spare: &mut Spare,
    ) -> Result<EnsembleResult> {
        self.dispatch(plan, progress, spare)
    }

    fn run_road(&self, plan: &RoadPlan, progress: &dyn Progress) -> Result<RoadRun> {
        self.dispatch_road(plan, progress)
    }
}
