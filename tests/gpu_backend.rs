//! What only the GPU backend has: its dispatch and batching knobs, periods split over
//! dispatches, a million members within the memory budget (measured by the device's
//! allocator), and agreement with the CPU kernel that writes the same operations. The
//! properties every engine shares are in tests/conformance.rs.
//!
//! Each test asks for the precision it runs and skips, with the reason printed, when no
//! adapter has it, unless `QCAR_REQUIRE_GPU` demands one (`.ci/run` does).

mod common;

use qcar::backend::{Backend, GpuBackend, GpuOptions, NoProgress, ReferenceBackend};
use qcar::ensemble::{
    Ensemble, EnsembleResult, MemberOutcome, Precision, RunConfig, StepRule, Tangents,
};
use qcar::integrate::{MemberStatus, strobe_rk4};
use qcar::model::{Excitation, N_OBSERVABLES, VehicleParams};

/// A GPU backend that runs `precision`, or `None` (skip) with the reason printed.
fn gpu(precision: Precision, options: GpuOptions) -> Option<GpuBackend> {
    common::gpu_for(precision, options)
}

/// The conformance ensemble: `n` members log-spread over 0.2..30 Hz, amplitudes log-spread
/// over 0.01..2 m in a shuffled order, and varied initial states.
fn conformance_ensemble(n: usize) -> Ensemble {
    let mut e = Ensemble::new(VehicleParams::default());
    for i in 0..n {
        let s = i as f64 / (n - 1) as f64;
        let f = 0.2 * 150f64.powf(s);
        let a = ((i * 2654435761) % n) as f64 / (n - 1) as f64;
        let phi0 = 0.01 * 200f64.powf(a);
        let y0 = [
            0.05 * ((i % 5) as f64 - 2.0),
            0.2 * ((i % 3) as f64 - 1.0),
            0.01 * ((i % 7) as f64 - 3.0),
            0.3 * ((i % 4) as f64 - 1.5),
        ];
        e.push(Excitation { phi0, f }, y0);
    }
    e
}

/// Largest difference of member outputs relative to the member's own scales: positions
/// and travel to the largest |x| of the member, velocities to `2 pi f` times that,
/// tyre force and body acceleration to their own largest magnitude.
fn member_difference(a: &MemberOutcome, b: &MemberOutcome, f: f64) -> f64 {
    let x_scale = [0, 1, 2]
        .iter()
        .flat_map(|&c| [a.min[c].abs(), a.max[c].abs()])
        .fold(1e-300, f64::max);
    let v_scale = std::f64::consts::TAU * f * x_scale;
    let scales = [
        x_scale,
        x_scale,
        x_scale,
        a.min[3].abs().max(a.max[3].abs()).max(1e-300),
        a.min[4].abs().max(a.max[4].abs()).max(1e-300),
    ];
    let mut worst = 0.0f64;
    for (c, scale) in scales.iter().enumerate() {
        worst = worst.max((a.min[c] - b.min[c]).abs() / scale);
        worst = worst.max((a.max[c] - b.max[c]).abs() / scale);
    }
    for (c, scale) in [x_scale, v_scale, x_scale, v_scale].iter().enumerate() {
        worst = worst.max((a.final_state[c] - b.final_state[c]).abs() / scale);
    }
    worst
}

fn strobe_difference(a: &EnsembleResult, b: &EnsembleResult, i: usize, f: f64) -> f64 {
    let m = &a.members[i];
    let x_scale = [0, 1]
        .iter()
        .flat_map(|&c| [m.min[c].abs(), m.max[c].abs()])
        .fold(1e-300, f64::max);
    let scale = [
        x_scale,
        std::f64::consts::TAU * f * x_scale,
        x_scale,
        std::f64::consts::TAU * f * x_scale,
    ];
    assert_eq!(a.strobe(i).len(), b.strobe(i).len());
    a.strobe(i)
        .iter()
        .zip(b.strobe(i))
        .flat_map(|(p, q)| (0..4).map(move |c| (p[c] - q[c]).abs() / scale[c]))
        .fold(0.0, f64::max)
}

/// 300 members over 2..30 Hz (N = 400), two vehicles.
fn small_ensemble() -> Ensemble {
    let mut e = Ensemble::new(VehicleParams::default());
    let stiff = e.add_vehicle(VehicleParams {
        e_s: 400.0,
        e_t: 4000.0,
        ..VehicleParams::default()
    });
    for i in 0..300 {
        let f = 2.0 * 15f64.powf(i as f64 / 299.0);
        let phi0 = 0.01 + 0.5 * ((i * 37) % 300) as f64 / 299.0;
        e.members.push(qcar::ensemble::Member {
            excitation: Excitation { phi0, f },
            y0: [0.01 * (i % 4) as f64, 0.0, 0.0, 0.1 * (i % 3) as f64],
            vehicle: if i % 3 == 0 { stiff } else { 0 },
        });
    }
    e
}

fn bitwise_equal(a: &EnsembleResult, b: &EnsembleResult) {
    assert_eq!(a.len(), b.len());
    for i in 0..a.len() {
        assert_eq!(a.members[i].status, b.members[i].status);
        assert!(
            common::result_bits(a, i) == common::result_bits(b, i),
            "member {i}"
        );
    }
}

#[test]
fn results_do_not_depend_on_chunking_or_batching() {
    let ens = small_ensemble();
    let config = RunConfig {
        transient_periods: 26,
        record_periods: 4,
        strobe_keep: 12,
        ..RunConfig::default()
    };
    let Some(whole) = gpu(
        Precision::F64,
        GpuOptions {
            chunk_periods: Some(u32::MAX),
            ..GpuOptions::default()
        },
    ) else {
        return;
    };
    let reference = whole.run(&ens, &config, &NoProgress).unwrap();
    for chunk in [1u32, 7] {
        let g = gpu(
            Precision::F64,
            GpuOptions {
                chunk_periods: Some(chunk),
                ..GpuOptions::default()
            },
        )
        .unwrap();
        bitwise_equal(&reference, &g.run(&ens, &config, &NoProgress).unwrap());
    }
    // 30 periods of 400 steps fit one dispatch: "all periods" above was a single dispatch.
    assert_eq!(reference.members[0].steps_per_period, 400);
    // An artificially small binding limit (16 KiB: 42 members per batch) and dispatch budget.
    let g = gpu(
        Precision::F64,
        GpuOptions {
            max_binding_bytes: Some(16 << 10),
            chunk_periods: Some(5),
            ..GpuOptions::default()
        },
    )
    .unwrap();
    bitwise_equal(&reference, &g.run(&ens, &config, &NoProgress).unwrap());
    let g = gpu(
        Precision::F64,
        GpuOptions {
            max_batch_bytes: 64 * 1024,
            ..GpuOptions::default()
        },
    )
    .unwrap();
    bitwise_equal(&reference, &g.run(&ens, &config, &NoProgress).unwrap());
    // And the CPU backend agrees with all of them.
    let cpu = ReferenceBackend::new(None)
        .run(&ens, &config, &NoProgress)
        .unwrap();
    for i in 0..ens.len() {
        let f = ens.members[i].excitation.f;
        assert!(member_difference(&cpu.members[i], &reference.members[i], f) <= 1e-12);
    }
}

/// The tangents (monodromy and Lyapunov growth) survive the dispatch boundaries: whole
/// runs, one period per dispatch and periods split into parts give the same bits.
#[test]
fn tangents_do_not_depend_on_chunking_or_splitting() {
    let ens = small_ensemble();
    let config = RunConfig {
        transient_periods: 6,
        record_periods: 4,
        strobe_keep: 4,
        // The monodromy of the last 3 periods: its start falls inside a dispatch.
        tangents: Tangents {
            monodromy: true,
            lyapunov: true,
            monodromy_periods: 3,
        },
        ..RunConfig::default()
    };
    let run = |options: GpuOptions| {
        gpu(Precision::F64, options).map(|g| g.run(&ens, &config, &NoProgress).unwrap())
    };
    let Some(whole) = run(GpuOptions {
        chunk_periods: Some(u32::MAX),
        ..GpuOptions::default()
    }) else {
        return;
    };
    let bits = |r: &EnsembleResult, i: usize| {
        let m = r.monodromy(i).map(|m| m.map(|row| row.map(f64::to_bits)));
        (m, r.lyapunov(i).map(f64::to_bits))
    };
    for options in [
        GpuOptions {
            chunk_periods: Some(1),
            ..GpuOptions::default()
        },
        GpuOptions {
            max_steps_per_dispatch: 150,
            ..GpuOptions::default()
        },
    ] {
        let other = run(options).unwrap();
        bitwise_equal(&whole, &other);
        for i in 0..ens.len() {
            assert_eq!(bits(&whole, i), bits(&other, i), "member {i}");
            assert!(whole.members[i].status != MemberStatus::Ok || whole.monodromy(i).is_some());
        }
    }
}

#[test]
fn long_periods_are_split_over_dispatches() {
    // At 0.02..0.05 Hz the default rule asks for up to 35388 steps per period, more than
    // one dispatch takes (and more than lavapipe runs in one loop): periods are split.
    let mut ens = Ensemble::new(VehicleParams::default());
    for i in 0..64 {
        let f = 0.02 + 0.03 * i as f64 / 63.0;
        ens.push(
            Excitation {
                phi0: 0.05 + 0.01 * (i % 5) as f64,
                f,
            },
            [0.0; 4],
        );
    }
    let config = RunConfig {
        transient_periods: 2,
        record_periods: 1,
        strobe_keep: 4,
        ..RunConfig::default()
    };
    let Some(default) = gpu(Precision::F64, GpuOptions::default()) else {
        return;
    };
    let r = default.run(&ens, &config, &NoProgress).unwrap();
    assert!(r.members[0].steps_per_period > 1 << 15);
    // Over 1e5 steps per member the two backends' roundings (the driver may fuse
    // multiply-adds) drift apart a little more than in the 1e-12 conformance case.
    let cpu = ReferenceBackend::new(None)
        .run(&ens, &config, &NoProgress)
        .unwrap();
    for i in 0..ens.len() {
        let f = ens.members[i].excitation.f;
        let d = member_difference(&cpu.members[i], &r.members[i], f)
            .max(strobe_difference(&cpu, &r, i, f));
        assert!(d <= 1e-11, "member {i}: {d:e}");
    }
    // Finer splits give bit-identical results.
    let fine = gpu(
        Precision::F64,
        GpuOptions {
            max_steps_per_dispatch: 1000,
            ..GpuOptions::default()
        },
    )
    .unwrap();
    bitwise_equal(&r, &fine.run(&ens, &config, &NoProgress).unwrap());
}

#[test]
fn paper_case_in_a_large_ensemble_matches_single_run() {
    let Some(gpu) = gpu(Precision::F64, GpuOptions::default()) else {
        return;
    };
    // 4096 members around 1 Hz; member 1000 is the paper's case from rest.
    let mut ens = Ensemble::new(VehicleParams::default());
    let target = 1000;
    for i in 0..4096 {
        let (f, phi0, y0) = if i == target {
            (1.0, 0.05, [0.0; 4])
        } else {
            (
                0.8 + 0.45 * (i as f64 / 4095.0),
                0.02 + 0.5 * ((i * 7) % 64) as f64 / 63.0,
                [0.01 * (i % 3) as f64, 0.0, 0.0, 0.0],
            )
        };
        ens.push(Excitation { phi0, f }, y0);
    }
    let periods = 200;
    let config = RunConfig {
        transient_periods: periods - 4,
        record_periods: 4,
        strobe_keep: periods as usize + 1,
        ..RunConfig::default()
    };
    let r = gpu.run(&ens, &config, &NoProgress).unwrap();
    let m = &r.members[target];
    assert_eq!(m.steps_per_period, 708);
    assert_eq!((m.strobe_first, m.strobe_len), (0, periods as usize + 1));
    let (single, _) = strobe_rk4(
        &VehicleParams::default(),
        &Excitation::case_study(),
        [0.0; 4],
        708,
        periods,
    );
    let scale = single
        .iter()
        .flat_map(|p| p.iter().map(|v| v.abs()))
        .fold(0.0, f64::max);
    let worst = r
        .strobe(target)
        .iter()
        .zip(&single)
        .flat_map(|(a, b)| (0..4).map(move |c| (a[c] - b[c]).abs()))
        .fold(0.0, f64::max)
        / scale;
    eprintln!("paper case: largest stroboscopic difference {worst:e} of the state's scale");
    assert!(worst <= 1e-12, "{worst:e}");
    // And against the independent reference data: the fixed point at period 200.
    let reference = common::read_records("strobe_1hz.csv");
    let want: Vec<f64> = reference[200][1..].iter().map(|v| common::num(v)).collect();
    let got = r.strobe(target)[200];
    for c in 0..4 {
        assert!((got[c] - want[c]).abs() <= 1e-5 * want[c].abs(), "{c}");
    }
}

/// A million f32 members with 16 stroboscopic slots run in batches that respect the
/// adapter's binding limit; the device memory the allocator reports at the peak of a
/// batch is what the documented `(53 + 8K) r + 44` bytes per member predict.
#[test]
fn a_million_members_fit_and_use_the_memory_documented() {
    let Some(gpu) = gpu(Precision::F32, GpuOptions::default()) else {
        return;
    };
    let members = 1_000_000;
    let mut ens = Ensemble::new(VehicleParams::default());
    for i in 0..members {
        ens.push(
            Excitation {
                phi0: 0.05,
                f: 5.0 + 15.0 * i as f64 / (members - 1) as f64,
            },
            [0.0; 4],
        );
    }
    let config = RunConfig {
        // 16 steps per period keep RK4 stable (w h < 1 for the wheel mode) above 5 Hz.
        steps: StepRule::Fixed(16),
        // 16 periods, so that all 16 slots of the ring are used.
        transient_periods: 15,
        record_periods: 1,
        strobe_keep: 16,
        precision: Precision::F32,
        ..RunConfig::default()
    };
    let r = gpu.run(&ens, &config, &NoProgress).unwrap();
    assert_eq!(r.len(), members);
    assert_eq!(r.slots, 16);
    assert!(r.members.iter().all(|m| m.status == MemberStatus::Ok));
    // Members at the ends of the batches agree with the CPU reference.
    for i in [0usize, 524_287, 524_288, 999_999] {
        let mut one = Ensemble::new(VehicleParams::default());
        one.push(ens.members[i].excitation, [0.0; 4]);
        let c = ReferenceBackend::new(Some(1))
            .run(
                &one,
                &RunConfig {
                    precision: Precision::F64,
                    ..config
                },
                &NoProgress,
            )
            .unwrap();
        for k in 0..N_OBSERVABLES {
            let big = c.members[0].max[k].abs().max(1e-12);
            assert!((c.members[0].max[k] - r.members[i].max[k]).abs() <= 1e-3 * big);
        }
    }
    let per_member = qcar::backend::gpu::member_device_bytes(16, Precision::F32, false);
    assert!(members as u64 * per_member < 1 << 30);
    let Some(peak) = gpu.peak_device_bytes() else {
        eprintln!(
            "{:?} reports no allocations: the memory check is skipped",
            gpu.adapter_info().backend
        );
        return;
    };
    // The largest batch: as many members as the binding limit lets the 16-point ring hold.
    let biggest = r
        .members
        .len()
        .min(peak_batch_members(&gpu, 16, Precision::F32));
    let predicted = biggest as u64 * per_member;
    eprintln!(
        "peak device memory {peak} B for batches of {biggest} members; predicted {predicted} B"
    );
    assert!(
        peak >= predicted && peak <= predicted + predicted / 100 + (1 << 20),
        "the allocator holds {peak} B, the formula says {predicted} B"
    );
}

/// Members per batch for `slots` stroboscopic slots on this adapter: the binding limit
/// over the widest per-member record, within the memory budget.
fn peak_batch_members(gpu: &GpuBackend, slots: usize, precision: Precision) -> usize {
    let widest = qcar::backend::gpu::layout::widest_member_record(slots, precision);
    let budget = GpuOptions::default().max_batch_bytes
        / qcar::backend::gpu::member_device_bytes(slots, precision, false);
    (gpu.max_binding_bytes() / widest).min(budget) as usize
}

/// The GPU kernel against the fast CPU kernel, which write the same operations (the
/// factored forces of `KernelConstants`, the same multiply-adds): f64 within 1e-12, and
/// f32 within 1e-4, ten times tighter than against the f64 reference. They are not bit
/// for bit equal (measured on lavapipe: 3e-14 and 1.3e-5), since a driver may or may not
/// fuse a WGSL `fma` and may round division differently.
#[test]
fn gpu_and_fast_cpu_kernels_agree_step_for_step() {
    let ens = conformance_ensemble(512);
    let cpu = qcar::backend::CpuBackend::new(None);
    for (precision, tolerance) in [(Precision::F64, 1e-12), (Precision::F32, 1e-4)] {
        let Some(gpu) = gpu(precision, GpuOptions::default()) else {
            continue;
        };
        let config = RunConfig {
            transient_periods: 16,
            record_periods: 4,
            strobe_keep: 8,
            precision,
            ..RunConfig::default()
        };
        let g = gpu.run(&ens, &config, &NoProgress).unwrap();
        let c = cpu.run(&ens, &config, &NoProgress).unwrap();
        let (mut worst, mut identical) = (0.0f64, 0);
        for i in 0..ens.len() {
            assert_eq!(g.members[i].status, c.members[i].status, "member {i}");
            let f = ens.members[i].excitation.f;
            let d = member_difference(&c.members[i], &g.members[i], f)
                .max(strobe_difference(&c, &g, i, f));
            worst = worst.max(d);
            identical += usize::from(d == 0.0);
        }
        eprintln!(
            "{precision:?}: GPU vs fast CPU worst {worst:e}, {identical} of {} members identical",
            ens.len()
        );
        assert!(worst <= tolerance, "{precision:?}: {worst:e}");
    }
}

/// The road kernel's knobs: spans of a few hundred steps per dispatch and batches of a
/// few members give the state's path bit for bit (the divergence steps are equal) and
/// metrics equal to rounding (the partial sums are cut at other steps: 1e-13 relative in
/// f64, 1e-5 in f32), against one long span per dispatch and one batch.
#[test]
fn road_results_do_not_depend_on_spans_or_batches() {
    use qcar::ensemble::road::RoadRun;
    use qcar::studies::road::{RoadSource, RoadSpec, RunLength, metric_values, prepare_road};
    for (precision, tolerance) in [(Precision::F64, 1e-13), (Precision::F32, 1e-5)] {
        let Some(whole) = gpu(precision, GpuOptions::default()) else {
            continue;
        };
        let Some(cut) = gpu(
            precision,
            GpuOptions {
                max_steps_per_dispatch: 777,
                dispatch_member_steps: 777 * 24,
                max_batch_bytes: 3000,
                ..GpuOptions::default()
            },
        ) else {
            continue;
        };
        let spec = RoadSpec {
            source: RoadSource::Iso {
                gd0: 1024e-6,
                class: None,
                seed: 3,
                realizations: 13,
                harmonics: 256,
            },
            speeds: vec![8.0, 27.0],
            length: RunLength::Distance(60.0),
            transient_s: Some(1.0),
            ..RoadSpec::default()
        };
        let plan = prepare_road(&spec, precision).unwrap().plan;
        let runs: Vec<RoadRun> = [&whole, &cut]
            .iter()
            .map(|g| g.run_road(&plan, &NoProgress).unwrap())
            .collect();
        let mut worst = 0.0f64;
        for (i, (a, b)) in runs[0].outcomes.iter().zip(&runs[1].outcomes).enumerate() {
            assert_eq!(a.status, b.status, "member {i}");
            let (x, y) = (metric_values(&a.metrics), metric_values(&b.metrics));
            for k in 0..8 {
                let e = (x[k] - y[k]).abs() / x[k].abs().max(1e-30);
                assert!(
                    e <= tolerance,
                    "member {i} metric {k}: {} vs {}",
                    x[k],
                    y[k]
                );
                worst = worst.max(e);
            }
            // The peaks are maxima of the same samples: equal.
            assert_eq!(x[1], y[1], "member {i}");
            assert_eq!(x[6], y[6], "member {i}");
        }
        eprintln!(
            "{}: spans and batches change the road metrics by {worst:e}",
            precision.label()
        );
    }
}

/// A run on a backend whose small buffers were left by earlier runs (a softening vehicle
/// whose members escape, so the status buffer held divergence flags, and a different
/// ring length) gives the same bits and statuses as on a fresh backend: reused buffers
/// carry nothing over.
#[test]
fn reused_buffers_carry_nothing_between_runs() {
    let Some(used) = gpu(Precision::F32, GpuOptions::default()) else {
        return;
    };
    let Some(fresh) = gpu(Precision::F32, GpuOptions::default()) else {
        return;
    };
    let mut escaping = Ensemble::new(VehicleParams::default());
    let soft = escaping.add_vehicle(VehicleParams {
        e_s: -1000.0,
        ..VehicleParams::default()
    });
    for i in 0..48 {
        escaping.members.push(qcar::ensemble::Member {
            excitation: Excitation {
                phi0: 1.5,
                f: 0.3 + 0.03 * i as f64,
            },
            y0: [0.3; 4],
            vehicle: soft,
        });
    }
    // f32: the GL adapter has no f64. The same ring length for both runs.
    let config = |transient_periods, record_periods| RunConfig {
        transient_periods,
        record_periods,
        strobe_keep: 8,
        precision: Precision::F32,
        ..RunConfig::default()
    };
    let first = used.run(&escaping, &config(36, 4), &NoProgress).unwrap();
    let escaped = first
        .members
        .iter()
        .filter(|m| matches!(m.status, MemberStatus::Diverged { .. }))
        .count();
    assert!(
        escaped >= 24,
        "{escaped} of 48 escaped: too few to leave divergence flags behind"
    );
    // A few members fewer, of the default vehicle, from rest: the buffers of the same
    // size classes as the first run's, so they are reused.
    let mut calm = Ensemble::new(VehicleParams::default());
    for i in 0..44 {
        calm.push(
            Excitation {
                phi0: 0.05,
                f: 1.0 + 0.1 * i as f64,
            },
            [0.0; 4],
        );
    }
    let config = config(6, 2);
    let again = used.run(&calm, &config, &NoProgress).unwrap();
    let once = fresh.run(&calm, &config, &NoProgress).unwrap();
    assert!(again.members.iter().all(|m| m.status == MemberStatus::Ok));
    bitwise_equal(&again, &once);
    for i in 0..calm.len() {
        assert_eq!(again.strobe(i), once.strobe(i), "member {i}");
    }
}

/// Steady states on the GPU agree with the fast CPU engine's: with f64 on the adapter the
/// Newton jumps of `converge` run through the GPU's own tangent kernel, without it one
/// member at a time on the CPU. Both land on the same attractors with the same amplitudes,
/// and the slowly decaying transients at 12 and 20 Hz are cut short as on the CPU.
#[test]
fn steady_states_and_their_jumps_agree_with_the_cpu() {
    use qcar::analysis::attractors::Kind;
    use qcar::studies::{ConvergeOptions, converge};
    let mut ens = Ensemble::new(VehicleParams::default());
    for (f, phi0, y0) in [
        (12.0, 0.05, [0.2, 0.0, 0.0, 0.0]),
        (20.0, 0.05, [-0.1, 0.5, 0.01, 0.0]),
        (0.8, 1.0, [0.0; 4]),
        (0.8, 1.0, [-20.0, -128.57142857142858, 0.0, 0.0]),
        (3.0, 0.5, [0.0; 4]),
    ] {
        ens.push(Excitation { phi0, f }, y0);
    }
    let cpu = qcar::backend::CpuBackend::new(Some(2));
    for (precision, tolerance) in [(Precision::F64, 1e-6), (Precision::F32, 1e-3)] {
        let Some(gpu) = gpu(precision, GpuOptions::default()) else {
            continue;
        };
        let opts = ConvergeOptions {
            precision,
            ..ConvergeOptions::default()
        };
        let integrated = ConvergeOptions {
            newton: false,
            ..opts
        };
        let g = converge(&gpu, &ens, &opts, &NoProgress).unwrap();
        let c = converge(&cpu, &ens, &opts, &NoProgress).unwrap();
        let slow = converge(&cpu, &ens, &integrated, &NoProgress).unwrap();
        for (i, (a, b)) in g.iter().zip(&c).enumerate() {
            assert_eq!(
                a.features.kind,
                Kind::Periodic(1),
                "{precision:?} member {i}"
            );
            assert_eq!(
                b.features.kind,
                Kind::Periodic(1),
                "{precision:?} member {i}"
            );
            for k in 0..N_OBSERVABLES {
                let amp = 0.5 * (b.features.max[k] - b.features.min[k]);
                for (x, y) in [
                    (a.features.max[k], b.features.max[k]),
                    (a.features.min[k], b.features.min[k]),
                ] {
                    assert!(
                        (x - y).abs() <= tolerance * amp,
                        "{precision:?} member {i}, observable {k}: {x} vs {y}"
                    );
                }
            }
        }
        // The two coexisting attractors at 0.8 Hz stay apart.
        let big = |s: &qcar::studies::SteadyState| s.features.max[0] - s.features.min[0];
        assert!(
            big(&g[3]) > 5.0 * big(&g[2]),
            "{} vs {}",
            big(&g[3]),
            big(&g[2])
        );
        for i in [0, 1] {
            assert!(
                2 * g[i].periods <= slow[i].periods,
                "{precision:?} member {i}: {} periods with the jumps, {} without",
                g[i].periods,
                slow[i].periods
            );
        }
    }
}
