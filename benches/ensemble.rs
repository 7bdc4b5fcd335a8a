//! Throughput of the ensemble backends in member-steps per second: the full kernel with
//! its accessories (extremes over the last period, stroboscopic ring), members from rest
//! spread over 0.5..20 Hz, 256 steps per period; plain, with the monodromy of the last
//! period (`--floquet`) and with the Lyapunov vector over the window (`--lyapunov`).
//! `qcar bench` measures the same workloads at larger sizes. The `fixed_cost` group
//! times runs so small (64 members, one period of 16 steps) that what it measures is a
//! run's fixed host cost: planning, set-up, buffers, dispatch and read-back.

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use qcar::backend::calibrate::workload;
use qcar::backend::{Backend, CpuBackend, GpuBackend, GpuOptions, NoProgress};
use qcar::ensemble::{Precision, RunConfig, StepRule, Tangents};

const MEMBERS: usize = 4096;
const STEPS: u32 = 256;
const PERIODS: u64 = 4;

fn config(precision: Precision) -> RunConfig {
    RunConfig {
        steps: StepRule::Fixed(STEPS),
        transient_periods: PERIODS - 1,
        record_periods: 1,
        strobe_keep: 4,
        precision,
        ..RunConfig::default()
    }
}

/// The variants: plain, monodromy, Lyapunov vector.
const VARIANTS: [(&str, Tangents); 3] = [
    (
        "",
        Tangents {
            monodromy: false,
            lyapunov: false,
            monodromy_periods: 0,
        },
    ),
    (
        "_floquet",
        Tangents {
            monodromy: true,
            lyapunov: false,
            monodromy_periods: 0,
        },
    ),
    (
        "_lyapunov",
        Tangents {
            monodromy: false,
            lyapunov: true,
            monodromy_periods: 0,
        },
    ),
];

fn ensembles(c: &mut Criterion) {
    let ens = workload(MEMBERS, 0.05);
    let mut group = c.benchmark_group("ensemble");
    group.sample_size(10);
    group.throughput(Throughput::Elements(
        MEMBERS as u64 * STEPS as u64 * PERIODS,
    ));
    let cpu = CpuBackend::new(None);
    for (name, tangents) in VARIANTS {
        let c = RunConfig {
            tangents,
            ..config(Precision::F64)
        };
        group.bench_function(format!("cpu_f64_4096{name}"), |b| {
            b.iter(|| cpu.run(&ens, &c, &NoProgress).unwrap())
        });
    }
    match GpuBackend::open(None, false, GpuOptions::default()) {
        Ok(Some(gpu)) => {
            eprintln!("GPU adapter: {}", gpu.adapter_info().name);
            for p in gpu.capabilities().precisions {
                for (name, tangents) in VARIANTS {
                    let c = RunConfig {
                        tangents,
                        ..config(p)
                    };
                    group.bench_function(format!("gpu_{}_4096{name}", p.label()), |b| {
                        b.iter(|| gpu.run(&ens, &c, &NoProgress).unwrap())
                    });
                }
            }
        }
        _ => eprintln!("no GPU adapter: GPU benchmarks skipped"),
    }
    group.finish();
}

/// A run's fixed cost: 64 members through one period of 16 steps, on each backend (the
/// studies' converge loops make thousands of such small runs).
fn fixed_cost(c: &mut Criterion) {
    let ens = workload(64, 0.05);
    let config = |precision| RunConfig {
        steps: StepRule::Fixed(16),
        transient_periods: 0,
        record_periods: 1,
        strobe_keep: 4,
        precision,
        ..RunConfig::default()
    };
    let mut group = c.benchmark_group("fixed_cost");
    group.sample_size(20);
    let cpu = CpuBackend::new(None);
    let f64_config = config(Precision::F64);
    group.bench_function("cpu_f64_64", |b| {
        b.iter(|| cpu.run(&ens, &f64_config, &NoProgress).unwrap())
    });
    if let Ok(Some(gpu)) = GpuBackend::open(None, false, GpuOptions::default()) {
        for p in gpu.capabilities().precisions {
            let c = config(p);
            group.bench_function(format!("gpu_{}_64", p.label()), |b| {
                b.iter(|| gpu.run(&ens, &c, &NoProgress).unwrap())
            });
        }
    }
    group.finish();
}

// No plots: criterion's plotters backend needs system fonts a headless machine may lack.
criterion_group! {
    name = benches;
    config = Criterion::default().without_plots();
    targets = ensembles, fixed_cost
}
criterion_main!(benches);
