//! Throughput of the ensemble backends in member-steps per second: the full kernel with
//! its accessories (extremes over the last period, stroboscopic ring), members from rest
//! spread over 0.5..20 Hz, 256 steps per period. `qcar bench` measures the same workload
//! at larger sizes.

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use qcar::backend::calibrate::workload;
use qcar::backend::{Backend, CpuBackend, GpuBackend, GpuOptions, NoProgress};
use qcar::ensemble::{Precision, RunConfig, StepRule};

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
    }
}

fn ensembles(c: &mut Criterion) {
    let ens = workload(MEMBERS, 0.05);
    let mut group = c.benchmark_group("ensemble");
    group.sample_size(10);
    group.throughput(Throughput::Elements(
        MEMBERS as u64 * STEPS as u64 * PERIODS,
    ));
    let cpu = CpuBackend::new(None);
    group.bench_function("cpu_f64_4096", |b| {
        b.iter(|| cpu.run(&ens, &config(Precision::F64), &NoProgress).unwrap())
    });
    match GpuBackend::open(None, false, GpuOptions::default()) {
        Ok(Some(gpu)) => {
            eprintln!("GPU adapter: {}", gpu.adapter_info().name);
            let mut precisions = vec![Precision::F32];
            if gpu.supports_f64() {
                precisions.push(Precision::F64);
            }
            for p in precisions {
                group.bench_function(format!("gpu_{}_4096", p.label()), |b| {
                    b.iter(|| gpu.run(&ens, &config(p), &NoProgress).unwrap())
                });
            }
        }
        _ => eprintln!("no GPU adapter: GPU benchmarks skipped"),
    }
    group.finish();
}

criterion_group!(benches, ensembles);
criterion_main!(benches);
