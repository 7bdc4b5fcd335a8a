//! The fast CPU backend against the f64 reference backend (the oracle).

use qcar::analysis::{PeriodOptions, detect_period};
use qcar::backend::cpu::Simd;
use qcar::backend::{Backend, CpuBackend, NoProgress, ReferenceBackend};
use qcar::ensemble::{Ensemble, EnsembleResult, Member, Precision, RunConfig};
use qcar::integrate::MemberStatus;
use qcar::model::{Excitation, N_OBSERVABLES, VehicleParams};

/// Members over 0.2..30 Hz, 0.01..2 m, varied initial states, two vehicles, so that
/// blocks of every shape (full, small, padded) occur.
fn ensemble(n: usize) -> Ensemble {
    let mut e = Ensemble::new(VehicleParams::default());
    let stiff = e.add_vehicle(VehicleParams {
        e_s: 400.0,
        b_t: 40.0,
        ..VehicleParams::default()
    });
    for i in 0..n {
        let s = i as f64 / (n - 1) as f64;
        let a = ((i * 2654435761) % n) as f64 / (n - 1) as f64;
        e.members.push(Member {
            excitation: Excitation {
                phi0: 0.01 * 200f64.powf(a),
                f: 0.2 * 150f64.powf(s),
            },
            y0: [
                0.05 * ((i % 5) as f64 - 2.0),
                0.2 * ((i % 3) as f64 - 1.0),
                0.01 * ((i % 7) as f64 - 3.0),
                0.3 * ((i % 4) as f64 - 1.5),
            ],
            vehicle: if i % 5 == 0 { stiff } else { 0 },
        });
    }
    e
}

/// Largest difference relative to the member's scale of each quantity.
fn difference(a: &EnsembleResult, b: &EnsembleResult, i: usize) -> f64 {
    let (x, y) = (&a.members[i], &b.members[i]);
    let mut worst = 0.0f64;
    for c in 0..N_OBSERVABLES {
        let scale = x.min[c].abs().max(x.max[c].abs()).max(1e-300);
        worst = worst.max((x.min[c] - y.min[c]).abs() / scale);
        worst = worst.max((x.max[c] - y.max[c]).abs() / scale);
    }
    let xs = x.min[0]
        .abs()
        .max(x.max[0].abs())
        .max(x.min[1].abs().max(x.max[1].abs()));
    for (p, q) in a.strobe(i).iter().zip(b.strobe(i)) {
        for c in [0, 2] {
            worst = worst.max((p[c] - q[c]).abs() / xs);
        }
    }
    worst
}

/// Checks `fast` against the reference on `ens`: f64 within 1e-12 relative, f32 within
/// the GPU engine's f32 tolerance (members off only where the outcome is not periodic).
fn check_against_reference(
    fast: &CpuBackend,
    ens: &Ensemble,
    config: &RunConfig,
    reference: &EnsembleResult,
) {
    let what = fast.describe();
    let f64run = fast.run(ens, config, &NoProgress).unwrap();
    let mut worst = 0.0f64;
    for i in 0..ens.len() {
        assert_eq!(
            reference.members[i].status, f64run.members[i].status,
            "{what}: member {i}"
        );
        assert_eq!(
            reference.members[i].steps_per_period,
            f64run.members[i].steps_per_period
        );
        worst = worst.max(difference(reference, &f64run, i));
    }
    eprintln!("{what} f64 vs reference: worst relative difference {worst:e}");
    assert!(worst <= 1e-12, "{what}: {worst:e}");

    let f32run = fast
        .run(
            ens,
            &RunConfig {
                precision: Precision::F32,
                ..*config
            },
            &NoProgress,
        )
        .unwrap();
    assert_eq!(f32run.precision, Precision::F32);
    let opts = PeriodOptions {
        p_max: 16,
        tol: Precision::F32.period_tolerance(),
        window: 64,
    };
    let mut off = Vec::new();
    for i in 0..ens.len() {
        let amp_ok = (0..N_OBSERVABLES).all(|c| {
            let r = &reference.members[i];
            let big = r.min[c].abs().max(r.max[c].abs());
            let amp = r.amplitudes()[c];
            (c <= 2 && amp <= 1e-6)
                || ((r.max[c] - f32run.members[i].max[c]).abs() <= 1e-3 * big
                    && (r.min[c] - f32run.members[i].min[c]).abs() <= 1e-3 * big)
        });
        let same_period =
            detect_period(reference.strobe(i), &opts) == detect_period(f32run.strobe(i), &opts);
        if !(amp_ok && same_period) {
            off.push(i);
        }
    }
    eprintln!(
        "{what} f32: {} of {} members off: {off:?}",
        off.len(),
        ens.len()
    );
    assert!((off.len() as f64) < 0.005 * ens.len() as f64);
    // Those must be members whose outcome rounding can change: not periodic in f64 either.
    for &i in &off {
        let p = detect_period(reference.strobe(i), &opts);
        assert!(
            p.is_none(),
            "{what}: member {i} differs in f32 although periodic ({p:?}) in f64"
        );
    }
}

#[test]
fn fast_cpu_matches_the_reference() {
    let ens = ensemble(1000);
    let config = RunConfig {
        transient_periods: 196,
        record_periods: 4,
        strobe_keep: 64,
        ..RunConfig::default()
    };
    let reference = ReferenceBackend::new(None)
        .run(&ens, &config, &NoProgress)
        .unwrap();
    check_against_reference(&CpuBackend::new(None), &ens, &config, &reference);
}

/// Every instruction set this machine has (AVX-512, AVX2, portable on x86-64) runs the
/// same algorithm; each is checked, not only the one chosen by default.
#[test]
fn every_instruction_set_matches_the_reference() {
    let ens = ensemble(200);
    let config = RunConfig {
        transient_periods: 60,
        record_periods: 4,
        strobe_keep: 64,
        ..RunConfig::default()
    };
    let reference = ReferenceBackend::new(None)
        .run(&ens, &config, &NoProgress)
        .unwrap();
    let levels = Simd::supported();
    assert!(levels.contains(&Simd::Portable));
    for simd in levels {
        check_against_reference(
            &CpuBackend::new(None).with_simd(simd),
            &ens,
            &config,
            &reference,
        );
    }
}

#[test]
fn threads_do_not_change_results_and_divergence_matches() {
    let soft = VehicleParams {
        e_s: -1000.0,
        ..VehicleParams::default()
    };
    let mut ens = Ensemble::new(soft);
    for i in 0..300 {
        ens.push(
            Excitation {
                phi0: 0.05 + 1.45 * (i / 20) as f64 / 14.0,
                f: 0.3 + 1.7 * (i % 20) as f64 / 19.0,
            },
            [0.0; 4],
        );
    }
    let config = RunConfig {
        transient_periods: 4,
        record_periods: 26,
        strobe_keep: 8,
        ..RunConfig::default()
    };
    let reference = ReferenceBackend::new(None)
        .run(&ens, &config, &NoProgress)
        .unwrap();
    let one = CpuBackend::new(Some(1))
        .run(&ens, &config, &NoProgress)
        .unwrap();
    let two = CpuBackend::new(Some(2))
        .run(&ens, &config, &NoProgress)
        .unwrap();
    // Blocks are independent: the thread count changes nothing, bit for bit (NaN extremes
    // of members diverged before the window included).
    let bits = |r: &EnsembleResult, i: usize| -> Vec<u64> {
        let m = &r.members[i];
        m.final_state
            .iter()
            .chain(&m.min)
            .chain(&m.max)
            .chain(r.strobe(i).iter().flatten())
            .map(|v| v.to_bits())
            .collect()
    };
    for i in 0..ens.len() {
        assert!(
            bits(&one, i) == bits(&two, i),
            "member {i} depends on the thread count"
        );
        assert_eq!(one.members[i].status, two.members[i].status);
    }
    let (mut diverged, mut in_window) = (0, 0);
    for i in 0..ens.len() {
        assert_eq!(
            reference.members[i].status, one.members[i].status,
            "member {i}"
        );
        assert_eq!(reference.members[i].strobe_len, one.members[i].strobe_len);
        if let MemberStatus::Diverged { period } = one.members[i].status {
            diverged += 1;
            assert!(one.members[i].final_state.iter().all(|v| v.is_finite()));
            // Diverged inside the window: the extremes up to the last good state count.
            if period >= config.transient_periods {
                in_window += 1;
                let scale = |c: usize| {
                    reference.members[i].max[c]
                        .abs()
                        .max(reference.members[i].min[c].abs())
                };
                for c in 0..N_OBSERVABLES {
                    let (r, f) = (&reference.members[i], &one.members[i]);
                    assert!(
                        (r.max[c] - f.max[c]).abs() <= 1e-9 * scale(c)
                            && (r.min[c] - f.min[c]).abs() <= 1e-9 * scale(c),
                        "member {i} observable {c}: {:?} vs {:?}",
                        (r.min[c], r.max[c]),
                        (f.min[c], f.max[c])
                    );
                }
            }
        }
    }
    eprintln!("{diverged} diverged, {in_window} of them in the recorded window");
    assert!(diverged >= 20, "{diverged}");
    assert!(in_window >= 1, "{in_window}");
}
