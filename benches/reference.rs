//! Throughput of the f64 reference RK4 (one member, one thread), in member-steps.

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use qcar::integrate::{ForcingTable, Rk4Member};
use qcar::model::{Excitation, VehicleParams};

fn reference_rk4(c: &mut Criterion) {
    let n = 256;
    let periods = 40;
    let table = ForcingTable::new(n);
    let params = VehicleParams::default();
    let exc = Excitation::case_study();
    let member = Rk4Member::new(&params, &exc, &table);
    let mut group = c.benchmark_group("reference_rk4");
    group.throughput(Throughput::Elements(n as u64 * periods));
    group.bench_function("f64_one_member_256_steps_per_period", |b| {
        b.iter(|| {
            let mut y = [0.0; 4];
            member.run(&mut y, periods, &mut ());
            std::hint::black_box(y)
        })
    });
    group.finish();
}

// No plots: criterion's plotters backend needs system fonts a headless machine may lack.
criterion_group! {
    name = benches;
    config = Criterion::default().without_plots();
    targets = reference_rk4
}
criterion_main!(benches);
