//! `qcar bench`: member-steps per second of each backend and precision.

use std::path::PathBuf;

use clap::{Args, ValueEnum};

use super::Console;
use super::flags::with_flags;
use crate::backend::calibrate::measure;
use crate::backend::cpu::Simd;
use crate::backend::{Backend, CpuBackend, GpuBackend, GpuOptions, ReferenceBackend};
use crate::ensemble::{MAX_AXIS_POINTS, Precision, RunConfig, StepRule, Tangents};
use crate::error::{QcarError, Result};
use crate::integrate::checked_steps_per_period;
use crate::model::params::validate_count;
use crate::output::Provenance;
use crate::output::{CsvOut, fmt_f64};

/// Which backends `qcar bench` measures.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum BenchBackends {
    /// The CPU backend and every GPU adapter chosen.
    All,
    /// Only the fast CPU backend.
    Cpu,
    /// Only the f64 reference backend (the oracle; slow).
    Reference,
    /// Only the GPU.
    Gpu,
}

/// Which instruction sets of the CPU backend `qcar bench` measures.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum BenchSimd {
    /// The best one this machine has (what the CPU backend uses).
    Best,
    /// Every one this machine has.
    All,
    /// AVX-512 with FMA (x86-64).
    Avx512,
    /// AVX2 with FMA (x86-64).
    Avx2,
    /// Plain arrays the compiler vectorizes as it can.
    Portable,
}

/// Which precisions `qcar bench` measures.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum BenchPrecision {
    /// f32 and f64.
    Both,
    /// Only f32.
    F32,
    /// Only f64.
    F64,
}

impl BenchPrecision {
    fn precisions(self) -> Vec<Precision> {
        match self {
            BenchPrecision::Both => vec![Precision::F32, Precision::F64],
            BenchPrecision::F32 => vec![Precision::F32],
            BenchPrecision::F64 => vec![Precision::F64],
        }
    }
}

/// Which kernel variant `qcar bench` measures.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum BenchKernel {
    /// The harmonic ensemble kernel (state, extremes, stroboscopic ring).
    Plain,
    /// With the monodromy of the last period (`ensemble --floquet`).
    Floquet,
    /// With a Lyapunov vector through every period (`ensemble --lyapunov`).
    Lyapunov,
    /// The road kernel (`qcar road`): class C roads at 10..30 m/s, the Wk filter and
    /// the ride metrics; as many steps per member as the harmonic rows.
    Road,
}

impl BenchKernel {
    fn label(self) -> &'static str {
        match self {
            BenchKernel::Plain => "plain",
            BenchKernel::Floquet => "floquet",
            BenchKernel::Lyapunov => "lyapunov",
            BenchKernel::Road => "road",
        }
    }

    fn tangents(self) -> Tangents {
        Tangents {
            monodromy: self == BenchKernel::Floquet,
            lyapunov: self == BenchKernel::Lyapunov,
            ..Tangents::default()
        }
    }
}

/// Arguments of `qcar bench`.
#[derive(Debug, Args)]
pub struct BenchArgs {
    /// Ensemble sizes, comma-separated.
    #[arg(
        long,
        value_name = "N,N,...",
        value_delimiter = ',',
        default_value = "4096,65536,262144"
    )]
    pub members: Vec<usize>,
    /// RK4 steps per forcing period (every member).
    #[arg(long, value_name = "N", default_value_t = 256)]
    pub steps_per_period: u64,
    /// Forcing periods per run (the last one is the recorded window).
    #[arg(long, value_name = "P", default_value_t = 16)]
    pub periods: u64,
    /// Timed runs per case; the median is reported.
    #[arg(long, value_name = "R", default_value_t = 3)]
    pub repeat: usize,
    /// Backends to measure.
    #[arg(long, value_enum, default_value_t = BenchBackends::All)]
    pub backend: BenchBackends,
    /// GPU adapter, by index or part of its name (default: the best one).
    #[arg(long, value_name = "NAME|INDEX")]
    pub adapter: Option<String>,
    /// Precisions to measure.
    #[arg(long, value_enum, default_value_t = BenchPrecision::Both)]
    pub precision: BenchPrecision,
    /// CPU backend worker threads (default: all cores).
    #[arg(long, value_name = "T")]
    pub threads: Option<usize>,
    /// CPU backend instruction sets to measure [default: best].
    #[arg(long, value_enum)]
    pub simd: Option<BenchSimd>,
    /// GPU invocations per workgroup [default: 64].
    #[arg(long, value_name = "W")]
    pub workgroup_size: Option<u32>,
    /// Kernel variants to measure, comma-separated.
    #[arg(
        long,
        value_enum,
        value_name = "K,K,...",
        value_delimiter = ',',
        default_value = "plain,floquet,lyapunov,road"
    )]
    pub kernels: Vec<BenchKernel>,
    /// Also write the table as CSV (`-`: standard output).
    #[arg(long, value_name = "FILE.csv")]
    pub csv: Option<PathBuf>,
}

/// Header of the benchmark table.
pub const BENCH_HEADER: [&str; 9] = [
    "backend",
    "adapter",
    "precision",
    "kernel",
    "members",
    "steps_per_period",
    "periods",
    "seconds",
    "member_steps_per_s",
];

/// One measured case.
pub struct BenchRow {
    /// Backend name (`cpu`, `gpu`).
    pub backend: &'static str,
    /// Adapter or CPU description.
    pub adapter: String,
    /// Precision.
    pub precision: Precision,
    /// Kernel variant.
    pub kernel: BenchKernel,
    /// Members.
    pub members: usize,
    /// Steps per period.
    pub steps_per_period: u32,
    /// Periods.
    pub periods: u64,
    /// Median seconds of one run.
    pub seconds: f64,
}

impl BenchRow {
    /// Member-steps per second.
    pub fn rate(&self) -> f64 {
        self.members as f64 * self.steps_per_period as f64 * self.periods as f64 / self.seconds
    }
}

/// GPU invocations per workgroup unless --workgroup-size gives a number.
const DEFAULT_WORKGROUP_SIZE: u32 = 64;

const FLAGS: [(&str, &str); 1] = [("workgroup_size", "--workgroup-size")];

/// The run of `kernel` the bench times: `periods` periods of `n` steps, the last one
/// recorded.
fn run_config(kernel: BenchKernel, n: u32, periods: u64, precision: Precision) -> RunConfig {
    RunConfig {
        steps: StepRule::Fixed(n),
        transient_periods: periods - 1,
        record_periods: 1,
        strobe_keep: 4,
        precision,
        tangents: kernel.tangents(),
    }
}

/// Runs `qcar bench`.
pub fn bench(args: &BenchArgs, out: &Console) -> Result<()> {
    let outputs: Vec<_> = args.csv.iter().map(|p| ("--csv", p.clone())).collect();
    let out = &out.with_stdout_taken(super::writes_stdout(&outputs));
    let n = checked_steps_per_period("--steps-per-period", args.steps_per_period)?;
    validate_count("--periods", args.periods, 1)?;
    if args.kernels.contains(&BenchKernel::Road)
        && (n as u64).saturating_mul(args.periods) > u32::MAX as u64
    {
        return Err(QcarError::invalid(
            "--periods",
            args.periods,
            format!(
                "at most {} with the road kernel (steps per period x periods <= {}, the road kernel's steps per member)",
                u32::MAX as u64 / n as u64,
                u32::MAX
            ),
        ));
    }
    validate_count("--repeat", args.repeat as u64, 1)?;
    super::engine::check_threads(args.threads)?;
    // A flag the measured engines would ignore is refused: the user meant something.
    let on_cpu = matches!(args.backend, BenchBackends::Cpu | BenchBackends::Reference);
    let gpu_only = "--backend gpu or all";
    super::refuse_unused(
        "--adapter",
        args.adapter.as_ref(),
        !on_cpu,
        gpu_only,
        "the CPU engines use no adapter",
    )?;
    super::refuse_unused(
        "--workgroup-size",
        args.workgroup_size,
        !on_cpu,
        gpu_only,
        "the CPU engines have no workgroups",
    )?;
    super::refuse_unused(
        "--simd",
        args.simd.map(|s| format!("{s:?}").to_lowercase()),
        matches!(args.backend, BenchBackends::All | BenchBackends::Cpu),
        "--backend cpu or all",
        "the fast CPU backend's instruction sets",
    )?;
    super::refuse_unused(
        "--threads",
        args.threads,
        args.backend != BenchBackends::Gpu,
        "--backend cpu, reference or all",
        "--backend gpu runs on the GPU",
    )?;
    if let Some(&m) = args
        .members
        .iter()
        .find(|&&m| m == 0 || m > MAX_AXIS_POINTS)
    {
        return Err(QcarError::invalid(
            "--members",
            m,
            format!("1..={MAX_AXIS_POINTS} (2^28)"),
        ));
    }
    // The largest run's members and results, and the kept results of the one before.
    if let Some(&most) = args.members.iter().max() {
        let per_member = args
            .kernels
            .iter()
            .map(|k| run_config(*k, n, args.periods, Precision::F64).host_bytes_per_member())
            .max()
            .unwrap_or(0);
        out.check_memory(
            per_member.saturating_mul(most as u64),
            format!(
                "--members {most}: {most} members x {}",
                crate::error::bytes(per_member)
            ),
        )?;
    }
    super::check_outputs(outputs)?;
    let levels = match args.simd.unwrap_or(BenchSimd::Best) {
        BenchSimd::Best => vec![Simd::best()],
        BenchSimd::All => Simd::supported().into_iter().rev().collect(),
        BenchSimd::Avx512 => vec![Simd::Avx512],
        BenchSimd::Avx2 => vec![Simd::Avx2],
        BenchSimd::Portable => vec![Simd::Portable],
    };
    if let Some(simd) = levels.iter().find(|s| !s.is_supported()) {
        return Err(QcarError::invalid(
            "--simd",
            simd,
            format!(
                "one this CPU supports: {}",
                Simd::supported()
                    .iter()
                    .map(|s| s.to_string())
                    .collect::<Vec<_>>()
                    .join(", ")
            ),
        ));
    }
    let mut rows = Vec::new();
    let mut measured_gpu = Vec::new();
    let mut run_case = |backend: &dyn Backend,
                        name: &'static str,
                        adapter: String,
                        precision: Precision|
     -> Result<()> {
        for &kernel in &args.kernels {
            let config = run_config(kernel, n, args.periods, precision);
            for &m in &args.members {
                let seconds = if kernel == BenchKernel::Road {
                    let steps = n as u64 * args.periods;
                    let plan = crate::backend::calibrate::road_workload(m, steps, precision)?;
                    crate::backend::calibrate::measure_road(backend, &plan, args.repeat)?
                } else {
                    measure(backend, m, &config, args.repeat)?
                };
                // The last timed run was of these members.
                if let Some(bytes) = backend.peak_device_bytes() {
                    measured_gpu.push((precision, kernel, bytes, m));
                }
                let row = BenchRow {
                    backend: name,
                    adapter: adapter.clone(),
                    precision,
                    kernel,
                    members: m,
                    steps_per_period: n,
                    periods: args.periods,
                    seconds,
                };
                out.say(format!(
                    "{:<4} {:<40} {} {:<8} {:>8} members  {:.3} s  {:.3e} member-steps/s",
                    row.backend,
                    row.adapter,
                    row.precision.label(),
                    row.kernel.label(),
                    row.members,
                    row.seconds,
                    row.rate()
                ));
                rows.push(row);
            }
        }
        Ok(())
    };
    if matches!(args.backend, BenchBackends::All | BenchBackends::Gpu) {
        let options = GpuOptions {
            workgroup_size: args.workgroup_size.unwrap_or(DEFAULT_WORKGROUP_SIZE),
            ..GpuOptions::default()
        };
        match with_flags(&FLAGS, || {
            GpuBackend::open(args.adapter.as_deref(), true, options)
        })? {
            Some(gpu) => {
                let name = gpu.adapter_info().name.clone();
                for precision in args.precision.precisions() {
                    if precision == Precision::F32 || gpu.supports_f64() {
                        run_case(&gpu, "gpu", name.clone(), precision)?;
                    }
                }
            }
            None if args.backend == BenchBackends::Gpu => {
                return Err(QcarError::NoAdapter);
            }
            None => out.note("no GPU adapter found; measuring the CPU backend only"),
        }
    }
    if matches!(args.backend, BenchBackends::All | BenchBackends::Cpu) {
        for &simd in &levels {
            let cpu = CpuBackend::new(args.threads).with_simd(simd);
            for precision in args.precision.precisions() {
                run_case(&cpu, "cpu", cpu.describe(), precision)?;
            }
        }
    }
    if args.backend == BenchBackends::Reference {
        let r = ReferenceBackend::new(args.threads);
        if args.precision != BenchPrecision::F32 {
            run_case(&r, "reference", r.describe(), Precision::F64)?;
        }
    }
    // How throughput scales with the ensemble size (flat once the machine is full), and
    // what a member costs in memory with the bench's 4 stroboscopic slots.
    let mut cases: Vec<(&str, &str, Precision, BenchKernel)> = rows
        .iter()
        .map(|r| (r.backend, r.adapter.as_str(), r.precision, r.kernel))
        .collect();
    cases.dedup();
    for &(backend, adapter, precision, kernel) in &cases {
        let rates: Vec<&BenchRow> = rows
            .iter()
            .filter(|r| {
                r.backend == backend
                    && r.adapter == adapter
                    && r.precision == precision
                    && r.kernel == kernel
            })
            .collect();
        if let (Some(first), Some(last)) = (rates.first(), rates.last())
            && rates.len() > 1
        {
            out.say(format!(
                "{} {} {}: {:.2}x the rate at {} members as at {}",
                adapter,
                precision.label(),
                kernel.label(),
                last.rate() / first.rate(),
                last.members,
                first.members
            ));
        }
    }
    // Each tangent kernel against the plain one, at the largest size.
    for r in &rows {
        if r.kernel == BenchKernel::Plain || Some(&r.members) != args.members.iter().max() {
            continue;
        }
        if let Some(plain) = rows.iter().find(|p| {
            p.kernel == BenchKernel::Plain
                && p.backend == r.backend
                && p.adapter == r.adapter
                && p.precision == r.precision
                && p.members == r.members
        }) {
            out.say(format!(
                "{} {} {}: {:.2}x the plain kernel's rate",
                r.adapter,
                r.precision.label(),
                r.kernel.label(),
                r.rate() / plain.rate()
            ));
        }
    }
    for (precision, kernel, bytes, m) in measured_gpu {
        out.say(format!(
            "GPU device memory measured by its allocator, {} {} run of {m} members: {bytes} B, {:.0} B per member",
            precision.label(),
            kernel.label(),
            bytes as f64 / m as f64
        ));
    }
    let slots = 4;
    out.say(format!(
        "memory per member ({slots} stroboscopic slots): host {} B (results, f64); GPU device {} B in f32, {} B in f64",
        std::mem::size_of::<crate::ensemble::MemberOutcome>()
            + slots * std::mem::size_of::<crate::model::State>(),
        crate::backend::gpu::member_device_bytes(slots, Precision::F32, false),
        crate::backend::gpu::member_device_bytes(slots, Precision::F64, false)
    ));
    out.say(format!(
        "with tangents: GPU device {} B in f32, {} B in f64",
        crate::backend::gpu::member_device_bytes(slots, Precision::F32, true),
        crate::backend::gpu::member_device_bytes(slots, Precision::F64, true)
    ));
    if let Some(path) = &args.csv {
        let mut csv = CsvOut::create(path, &BENCH_HEADER, &Provenance::of_this_run())?;
        for r in &rows {
            csv.row([
                r.backend.to_string(),
                r.adapter.clone(),
                r.precision.label().to_string(),
                r.kernel.label().to_string(),
                r.members.to_string(),
                r.steps_per_period.to_string(),
                r.periods.to_string(),
                fmt_f64(r.seconds),
                fmt_f64(r.rate()),
            ])?;
        }
        out.say(format!("wrote {}", csv.finish()?.display()));
    }
    Ok(())
}
