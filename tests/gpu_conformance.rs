//! CPU-vs-GPU conformance of the ensemble engine on a headless adapter (lavapipe in CI).
//!
//! Without an adapter these tests skip, unless `QCAR_REQUIRE_GPU=1` (set by `.ci/run`),
//! under which a missing adapter fails them.

mod common;

use qcar::analysis::{PeriodOptions, detect_period};
use qcar::backend::{Backend, GpuBackend, GpuOptions, NoProgress, ReferenceBackend};
use qcar::ensemble::{Ensemble, EnsembleResult, MemberOutcome, Precision, RunConfig, StepRule};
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

fn period_of(r: &EnsembleResult, i: usize, tol: f64) -> Option<usize> {
    let opts = PeriodOptions {
        p_max: 16,
        tol,
        window: 64,
    };
    detect_period(r.strobe(i), &opts)
}

fn conformance_config() -> RunConfig {
    RunConfig {
        steps: StepRule::default(),
        transient_periods: 296,
        record_periods: 4,
        strobe_keep: 64,
        precision: Precision::F64,
    }
}

#[test]
fn gpu_matches_cpu_reference_in_f64() {
    let Some(gpu) = gpu(Precision::F64, GpuOptions::default()) else {
        return;
    };
    let ens = conformance_ensemble(4096);
    let config = conformance_config();
    let cpu = ReferenceBackend::new(None)
        .run(&ens, &config, &NoProgress)
        .unwrap();
    let g64 = gpu.run(&ens, &config, &NoProgress).unwrap();
    assert_eq!(g64.precision, Precision::F64);

    // f64: every output of every member within 1e-12 of the CPU reference.
    let mut worst = (0.0f64, 0usize);
    for i in 0..ens.len() {
        let (c, g) = (&cpu.members[i], &g64.members[i]);
        assert_eq!(c.status, g.status, "member {i}");
        assert_eq!(c.status, MemberStatus::Ok, "member {i} diverged");
        assert_eq!(
            (c.strobe_first, c.strobe_len),
            (g.strobe_first, g.strobe_len)
        );
        let f = ens.members[i].excitation.f;
        let d = member_difference(c, g, f).max(strobe_difference(&cpu, &g64, i, f));
        if d > worst.0 {
            worst = (d, i);
        }
    }
    eprintln!(
        "f64: worst relative difference {:e} (member {}, f = {} Hz, phi0 = {} m)",
        worst.0, worst.1, ens.members[worst.1].excitation.f, ens.members[worst.1].excitation.phi0
    );
    assert!(
        worst.0 <= 1e-12,
        "f64 GPU differs from CPU by {:e}",
        worst.0
    );
}

#[test]
fn gpu_matches_cpu_reference_in_f32() {
    let Some(gpu) = gpu(Precision::F32, GpuOptions::default()) else {
        return;
    };
    let ens = conformance_ensemble(4096);
    let config = conformance_config();
    let cpu = ReferenceBackend::new(None)
        .run(&ens, &config, &NoProgress)
        .unwrap();

    // f32: amplitudes within 1e-3 and the same stroboscopic period, except for members whose
    // attractor legitimately depends on rounding; those are few and are checked to be so.
    let g32 = gpu
        .run(
            &ens,
            &RunConfig {
                precision: Precision::F32,
                ..config
            },
            &NoProgress,
        )
        .unwrap();
    assert_eq!(g32.precision, Precision::F32);
    let tol = Precision::F32.period_tolerance();
    let mut mismatched = Vec::new();
    for i in 0..ens.len() {
        let (c, g) = (&cpu.members[i], &g32.members[i]);
        let amp_ok = (0..N_OBSERVABLES).all(|k| {
            let amp = c.amplitudes()[k];
            let big = c.min[k].abs().max(c.max[k].abs());
            // Displacement amplitudes below 1e-6 m carry no information at f32.
            let negligible = k <= 2 && amp <= 1e-6;
            negligible
                || ((c.min[k] - g.min[k]).abs() <= 1e-3 * big
                    && (c.max[k] - g.max[k]).abs() <= 1e-3 * big)
        });
        let period_ok = period_of(&cpu, i, tol) == period_of(&g32, i, tol);
        if !(amp_ok && period_ok && c.status == g.status) {
            mismatched.push(i);
        }
    }
    eprintln!(
        "f32: {} of {} members differ beyond tolerance: {:?}",
        mismatched.len(),
        ens.len(),
        mismatched
    );
    assert!(
        (mismatched.len() as f64) < 0.005 * ens.len() as f64,
        "{} members differ",
        mismatched.len()
    );
    // Each exception must be sensitive in f64 too: either not periodic at all, or moved to
    // another outcome by an initial-state perturbation of f32 rounding size.
    for &i in &mismatched {
        let m = ens.members[i];
        let base = &cpu.members[i];
        let mut sensitive = period_of(&cpu, i, tol).is_none();
        for sign in [1.0, -1.0] {
            let mut probe = Ensemble::new(VehicleParams::default());
            let y0 = m.y0.map(|v| v * (1.0 + sign * 1e-6) + sign * 1e-9);
            probe.push(m.excitation, y0);
            let r = ReferenceBackend::new(Some(1))
                .run(&probe, &config, &NoProgress)
                .unwrap();
            let p = &r.members[0];
            let moved = (0..N_OBSERVABLES).any(|k| {
                let big = base.min[k].abs().max(base.max[k].abs());
                (base.max[k] - p.max[k]).abs() > 1e-3 * big
            });
            sensitive |= moved || period_of(&r, 0, tol) != period_of(&cpu, i, tol);
        }
        assert!(
            sensitive,
            "member {i} (f = {} Hz, phi0 = {} m) differs in f32 without being sensitive",
            m.excitation.f, m.excitation.phi0
        );
    }
}

#[test]
fn divergence_is_flagged_identically() {
    // Softening suspension: large amplitudes escape, small ones stay bounded.
    let soft = VehicleParams {
        e_s: -1000.0,
        ..VehicleParams::default()
    };
    let mut ens = Ensemble::new(VehicleParams::default());
    let soft_index = ens.add_vehicle(soft);
    for i in 0..512 {
        let f = 0.3 + 1.7 * (i % 32) as f64 / 31.0;
        let phi0 = 0.05 + 1.45 * (i / 32) as f64 / 15.0;
        ens.members.push(qcar::ensemble::Member {
            excitation: Excitation { phi0, f },
            y0: [0.0; 4],
            vehicle: if i % 2 == 0 { soft_index } else { 0 },
        });
    }
    let config = RunConfig {
        transient_periods: 36,
        record_periods: 4,
        strobe_keep: 8,
        ..RunConfig::default()
    };
    let cpu = ReferenceBackend::new(None)
        .run(&ens, &config, &NoProgress)
        .unwrap();
    for precision in [Precision::F64, Precision::F32] {
        let Some(gpu) = gpu(precision, GpuOptions::default()) else {
            continue;
        };
        let g = gpu
            .run(
                &ens,
                &RunConfig {
                    precision,
                    ..config
                },
                &NoProgress,
            )
            .unwrap();
        let mut diverged = 0;
        for i in 0..ens.len() {
            let (c, m) = (&cpu.members[i], &g.members[i]);
            assert_eq!(c.status, m.status, "{precision:?}: member {i}");
            assert_eq!(c.strobe_len, m.strobe_len);
            if let MemberStatus::Diverged { period } = m.status {
                diverged += 1;
                assert_eq!(ens.members[i].vehicle, soft_index);
                // The last good state is finite; so are the kept points.
                assert!(m.final_state.iter().all(|v| v.is_finite()));
                assert!(g.strobe(i).iter().flatten().all(|v| v.is_finite()));
                if period < config.transient_periods {
                    assert!(m.min.iter().all(|v| v.is_nan()));
                }
            } else {
                assert!(m.min.iter().chain(&m.max).all(|v| v.is_finite()));
            }
        }
        eprintln!(
            "{precision:?}: {diverged} of {} members diverged",
            ens.len()
        );
        assert!(
            diverged >= 20,
            "the softening case should diverge somewhere"
        );
        assert!(diverged < ens.len() / 2);
    }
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
        let (x, y) = (&a.members[i], &b.members[i]);
        assert_eq!(x.status, y.status);
        for c in 0..4 {
            assert_eq!(
                x.final_state[c].to_bits(),
                y.final_state[c].to_bits(),
                "member {i}"
            );
        }
        for c in 0..N_OBSERVABLES {
            assert_eq!(x.min[c].to_bits(), y.min[c].to_bits(), "member {i} min {c}");
            assert_eq!(x.max[c].to_bits(), y.max[c].to_bits(), "member {i} max {c}");
        }
        for (p, q) in a.strobe(i).iter().zip(b.strobe(i)) {
            for c in 0..4 {
                assert_eq!(p[c].to_bits(), q[c].to_bits());
            }
        }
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

#[test]
fn kernel_source_has_one_precision_switch() {
    let src = qcar::backend::gpu::KERNEL_SOURCE;
    assert_eq!(src.matches("alias real = f32;").count(), 1);
    let f64_src = qcar::backend::gpu::kernel_source(Precision::F64);
    assert_eq!(f64_src.matches("alias real = f64;").count(), 1);
    assert!(!f64_src.contains("alias real = f32;"));
    // Nothing else differs: the two precisions are one source.
    let diff: Vec<(&str, &str)> = src
        .lines()
        .zip(f64_src.lines())
        .filter(|(a, b)| a != b)
        .collect();
    assert_eq!(diff.len(), 1);
}

#[test]
fn a_million_members_fit_in_a_gibibyte() {
    // The documented formula: (53 + 8K) r + 28 bytes per member, here K = 16 in f32.
    let per_member = qcar::backend::gpu::member_device_bytes(16, Precision::F32);
    assert_eq!(per_member, (53 + 8 * 16) * 4 + 28);
    assert!(1_000_000 * per_member < 1 << 30);
    let Some(gpu) = gpu(Precision::F32, GpuOptions::default()) else {
        return;
    };
    let mut ens = Ensemble::new(VehicleParams::default());
    for i in 0..1_000_000 {
        ens.push(
            Excitation {
                phi0: 0.05,
                f: 5.0 + 15.0 * i as f64 / 999_999.0,
            },
            [0.0; 4],
        );
    }
    let config = RunConfig {
        // 16 steps per period keep RK4 stable (w h < 1 for the wheel mode) above 5 Hz.
        steps: StepRule::Fixed(16),
        transient_periods: 1,
        record_periods: 1,
        strobe_keep: 16,
        precision: Precision::F32,
    };
    let r = gpu.run(&ens, &config, &NoProgress).unwrap();
    assert_eq!(r.len(), 1_000_000);
    assert!(r.members.iter().all(|m| m.status == MemberStatus::Ok));
    // Members at the two ends of two different batches agree with the CPU reference.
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

/// `auto` picks between a hardware GPU and the CPU backend by a calibration run; here the
/// same code measures lavapipe against the CPU backend and must name the faster.
#[test]
fn calibration_picks_the_faster_backend() {
    let cpu = qcar::backend::CpuBackend::new(None);
    for precision in [Precision::F32, Precision::F64] {
        let Some(gpu) = gpu(precision, GpuOptions::default()) else {
            continue;
        };
        let (best, rates) = qcar::backend::calibrate::fastest(&[&gpu, &cpu], precision).unwrap();
        eprintln!(
            "{precision:?}: calibration rates gpu {:.3e}, cpu {:.3e}",
            rates[0], rates[1]
        );
        assert_eq!(rates.len(), 2);
        assert!(rates.iter().all(|r| r.is_finite() && *r > 1e5), "{rates:?}");
        assert_eq!(best, if rates[0] >= rates[1] { 0 } else { 1 });
    }
}
