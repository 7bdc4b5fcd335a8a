//! Continuation and fold curves on one CPU thread each (a benchmark, not a timed test):
//! the period-1 branch over 0.3..30 Hz at phi0 = 1 m (issue target: under 1 s on 2 cores)
//! and the body resonance's fold curves from the branch at 1 m, and from the one at 2 m,
//! down to the cusp and back (target: a few seconds from 2 m).

use criterion::{Criterion, criterion_group, criterion_main};
use qcar::model::VehicleParams;
use qcar::studies::continuation::{ContinuationSpec, Parameter, continue_branch};
use qcar::studies::folds::{FoldSpec, fold_curves};

fn stability(c: &mut Criterion) {
    let mut group = c.benchmark_group("stability");
    group.sample_size(10);
    let branch = ContinuationSpec {
        vehicle: VehicleParams::default(),
        parameter: Parameter::Frequency { phi0: 1.0 },
        range: (0.3, 30.0),
        ..Default::default()
    };
    group.bench_function("branch_0.3_30_hz_at_1_m", |b| {
        b.iter(|| continue_branch(&branch).unwrap())
    });
    let folds = FoldSpec {
        vehicle: VehicleParams::default(),
        f_range: (0.3, 3.0),
        phi0_range: (0.05, 1.0),
        max_points: 2000,
    };
    group.bench_function("fold_curves_to_the_cusp_from_1_m", |b| {
        b.iter(|| fold_curves(&folds).unwrap())
    });
    // From 2 m the curve starts on the upper branch's fold at 7.33 Hz (orbits of 190 m).
    let from_2_m = FoldSpec {
        f_range: (0.3, 10.0),
        phi0_range: (0.05, 2.0),
        max_points: 5000,
        ..folds
    };
    group.bench_function("fold_curves_to_the_cusp_from_2_m", |b| {
        b.iter(|| fold_curves(&from_2_m).unwrap())
    });
    group.finish();
}

// No plots: criterion's plotters backend needs system fonts a headless machine may lack.
criterion_group! {
    name = benches;
    config = Criterion::default().without_plots();
    targets = stability
}
criterion_main!(benches);
