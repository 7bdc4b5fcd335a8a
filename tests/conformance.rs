//! One conformance suite for every engine, generated per backend and precision (as
//! CubeCL generates one suite per runtime): the reference backend, the CPU backend at each
//! instruction set, the GPU backend in f64 and in f32. Every instance runs the same tests
//! with one difference metric and one f32 acceptance rule:
//!
//! - agreement with the reference backend (f64 to 1e-12 of each member's scales; f32 by
//!   the rule in [`f32_mismatches`]), and for the reference itself with the single-member
//!   integrator of `integrate`, bit for bit;
//! - agreement with the closed-form linear response at small amplitude (independent of
//!   every integrator);
//! - divergence flagged in the same period as the reference, with finite last states;
//! - the stroboscopic ring: the last K points are the last K of a run that keeps all;
//! - extremes of members that diverge inside the recorded window;
//! - independence from chunking and batching: chained runs, split and reordered
//!   ensembles and a member alone give the same numbers bit for bit;
//! - tangent dynamics (monodromy of the last period, Lyapunov vector over the window):
//!   they leave the state's results alone bit for bit; the linear model's multipliers are
//!   `exp(lambda_i T)` of its state matrix and its exponent `ln |exp(A t) v0| / t`; the
//!   Liouville identity holds for nonlinear orbits to RK4's truncation (fourth order);
//!   multipliers and exponents agree with the reference's (f64 to 1e-10; f32 by the rule
//!   in [`tangents_agree_with_the_reference`]);
//! - unilateral tyre contact (docs/model.md, "Wheel lift-off"): members that never lose
//!   contact give the smooth model's results bit for bit; members in the wheel-hop band
//!   at the paper's amplitude, airborne part of each period, agree with the reference
//!   (state, extremes, airborne samples; tangents with the piecewise Jacobian), and their
//!   monodromy obeys Liouville with the tyre damping counted only while in contact;
//! - roads: the road kernels' ride metrics against the reference road integrator on
//!   random roads (smooth contact, and unilateral with the wheel airborne), divergence on
//!   bumps flagged at the reference's step without touching the other members, and each
//!   member's outcome independent of the members run beside it.
//!
//! An instance whose engine this machine lacks (an instruction set, an adapter, f64 on the
//! adapter) skips with the reason printed, unless `QCAR_REQUIRE_GPU` demands the GPU.

mod common;

use std::sync::OnceLock;

use common::result_bits as bits;

use nalgebra::Complex;
use qcar::analysis::floquet::multipliers;
use qcar::analysis::{Extrema, PeriodOptions, detect_period};
use qcar::backend::cpu::Simd;
use qcar::backend::{Backend, CpuBackend, GpuOptions, NoProgress, ReferenceBackend};
use qcar::ensemble::road::{ROAD_COLUMN_MULTIPLE, ROAD_SUM_CHUNK, RoadGroup, RoadPlan, RoadRun};
use qcar::ensemble::{Ensemble, EnsembleResult, Member, Precision, RunConfig, StepRule, Tangents};
use qcar::integrate::road::{RoadGrid, road_step};
use qcar::integrate::{ForcingTable, MemberStatus, Observer, Rk4Member};
use qcar::model::road::{DEFAULT_SPACING, RoadColumns, RoadTable};
use qcar::model::{Coefficients, Contact, Excitation, N_OBSERVABLES, State, VehicleParams, linear};
use qcar::studies::road::{
    METRIC_COLUMNS, RoadSource, RoadSpec, RunLength, metric_values, prepare_road,
};

// ---------------------------------------------------------------------------------------
// The engines.

fn reference() -> Option<Box<dyn Backend>> {
    Some(Box::new(ReferenceBackend::new(None)))
}

fn cpu(simd: Simd) -> Option<Box<dyn Backend>> {
    if simd.is_supported() {
        Some(Box::new(CpuBackend::new(None).with_simd(simd)))
    } else {
        assert!(
            !common::simd_required(simd),
            "QCAR_REQUIRE_SIMD={} but this CPU has no {simd}",
            std::env::var("QCAR_REQUIRE_SIMD").unwrap_or_default()
        );
        eprintln!("skipping: this CPU has no {simd} (QCAR_REQUIRE_SIMD makes this a failure)");
        None
    }
}

fn gpu(precision: Precision) -> Option<Box<dyn Backend>> {
    common::gpu_for(precision, GpuOptions::default()).map(|g| Box::new(g) as Box<dyn Backend>)
}

// ---------------------------------------------------------------------------------------
// One difference metric and one f32 acceptance rule.

/// Largest difference of two outcomes of one member, relative to the member's own
/// scales: displacements and travel to its largest |x|, velocities to `2 pi f` times that,
/// tyre force and body acceleration to their own largest magnitude; the kept stroboscopic
/// points on the same scales.
fn difference(a: &EnsembleResult, b: &EnsembleResult, i: usize, f: f64) -> f64 {
    let (x, y) = (&a.members[i], &b.members[i]);
    let x_scale = [0, 1, 2]
        .iter()
        .flat_map(|&c| [x.min[c].abs(), x.max[c].abs()])
        .filter(|v| v.is_finite())
        .fold(1e-300, f64::max);
    let v_scale = std::f64::consts::TAU * f * x_scale;
    let own = |c: usize| x.min[c].abs().max(x.max[c].abs()).max(1e-300);
    let scales = [x_scale, x_scale, x_scale, own(3), own(4)];
    let mut worst = 0.0f64;
    let mut take = |p: f64, q: f64, scale: f64| {
        // NaN extremes (diverged before the window) must be NaN on both sides.
        if p.is_nan() || q.is_nan() {
            if p.is_nan() != q.is_nan() {
                worst = f64::INFINITY;
            }
        } else {
            worst = worst.max((p - q).abs() / scale);
        }
    };
    for (c, &scale) in scales.iter().enumerate() {
        take(x.min[c], y.min[c], scale);
        take(x.max[c], y.max[c], scale);
    }
    let state_scales = [x_scale, v_scale, x_scale, v_scale];
    for (c, &scale) in state_scales.iter().enumerate() {
        take(x.final_state[c], y.final_state[c], scale);
    }
    assert_eq!(
        a.strobe(i).len(),
        b.strobe(i).len(),
        "member {i}: kept points"
    );
    for (p, q) in a.strobe(i).iter().zip(b.strobe(i)) {
        for (c, &scale) in state_scales.iter().enumerate() {
            take(p[c], q[c], scale);
        }
    }
    worst
}

/// The f32 acceptance rule: a member agrees when its amplitudes are within 1e-3 of the
/// observable's scale (displacement amplitudes below 1e-6 m carry no information at f32)
/// and its stroboscopic period is the reference's. Returns the members that do not.
fn f32_mismatches(reference: &EnsembleResult, candidate: &EnsembleResult) -> Vec<usize> {
    let tol = Precision::F32.period_tolerance();
    let period = |r: &EnsembleResult, i: usize| {
        detect_period(
            r.strobe(i),
            &PeriodOptions {
                p_max: 16,
                tol,
                window: 64,
            },
        )
    };
    (0..reference.len())
        .filter(|&i| {
            let (c, g) = (&reference.members[i], &candidate.members[i]);
            let amp_ok = (0..N_OBSERVABLES).all(|k| {
                let big = c.min[k].abs().max(c.max[k].abs());
                let negligible = k <= 2 && c.amplitudes()[k] <= 1e-6;
                negligible
                    || ((c.min[k] - g.min[k]).abs() <= 1e-3 * big
                        && (c.max[k] - g.max[k]).abs() <= 1e-3 * big)
            });
            !(amp_ok && period(reference, i) == period(candidate, i) && c.status == g.status)
        })
        .collect()
}

/// Whether member `m`'s outcome can legitimately depend on rounding: it is not periodic
/// in f64, or an initial-state perturbation of f32 rounding size moves it.
fn sensitive(m: &Member, vehicle: VehicleParams, config: &RunConfig) -> bool {
    let tol = Precision::F32.period_tolerance();
    let opts = PeriodOptions {
        p_max: 16,
        tol,
        window: 64,
    };
    let run = |y0: State| {
        let mut e = Ensemble::new(vehicle);
        e.push(m.excitation, y0);
        ReferenceBackend::new(Some(1))
            .run(&e, config, &NoProgress)
            .unwrap()
    };
    let base = run(m.y0);
    if detect_period(base.strobe(0), &opts).is_none() {
        return true;
    }
    [1.0, -1.0].iter().any(|sign| {
        let p = run(m.y0.map(|v| v * (1.0 + sign * 1e-6) + sign * 1e-9));
        let moved = (0..N_OBSERVABLES).any(|k| {
            let big = base.members[0].min[k]
                .abs()
                .max(base.members[0].max[k].abs());
            (base.members[0].max[k] - p.members[0].max[k]).abs() > 1e-3 * big
        });
        moved || detect_period(p.strobe(0), &opts) != detect_period(base.strobe(0), &opts)
    })
}

/// Members `f = 0.2..30 Hz` (log), `phi0 = 0.01..2 m` in a shuffled order, varied initial
/// states, two vehicles (so that members of one block or batch differ).
fn spread_ensemble(n: usize) -> Ensemble {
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

fn spread_config(precision: Precision) -> RunConfig {
    RunConfig {
        steps: StepRule::default(),
        transient_periods: 146,
        record_periods: 4,
        strobe_keep: 64,
        precision,
        ..RunConfig::default()
    }
}

/// The spread ensemble and its reference result, computed once per test binary.
fn spread() -> &'static (Ensemble, EnsembleResult) {
    static SPREAD: OnceLock<(Ensemble, EnsembleResult)> = OnceLock::new();
    SPREAD.get_or_init(|| {
        let ens = spread_ensemble(2048);
        let r = ReferenceBackend::new(None)
            .run(&ens, &spread_config(Precision::F64), &NoProgress)
            .unwrap();
        (ens, r)
    })
}

/// Softening suspension (`e_s < 0`): large amplitudes escape, small ones stay bounded;
/// half the members on the default vehicle. Transient `transient` periods, window `record`.
fn softening_ensemble() -> Ensemble {
    let mut ens = Ensemble::new(VehicleParams::default());
    let soft = ens.add_vehicle(VehicleParams {
        e_s: -1000.0,
        ..VehicleParams::default()
    });
    for i in 0..512 {
        ens.members.push(Member {
            excitation: Excitation {
                phi0: 0.05 + 1.45 * (i / 32) as f64 / 15.0,
                f: 0.3 + 1.7 * (i % 32) as f64 / 31.0,
            },
            y0: [0.0; 4],
            vehicle: if i % 2 == 0 { soft } else { 0 },
        });
    }
    ens
}

fn softening_config(precision: Precision, transient: u64, record: u64) -> RunConfig {
    RunConfig {
        transient_periods: transient,
        record_periods: record,
        strobe_keep: 8,
        precision,
        ..RunConfig::default()
    }
}

fn unilateral(vehicle: VehicleParams) -> VehicleParams {
    VehicleParams {
        contact: Contact::Unilateral,
        ..vehicle
    }
}

/// The wheel-hop band at and around the paper's amplitude, where the smooth model's
/// dynamic tyre force exceeds the wheel load (`f = 6..20 Hz`, `phi0 = 0.01..0.08 m`):
/// three vehicles (the case study and a stiffer suspension with unilateral contact, the
/// case study with smooth contact), so blocks and batches mix contact models.
fn lift_off_ensemble(n: usize) -> Ensemble {
    let mut e = Ensemble::new(unilateral(VehicleParams::default()));
    let stiff = e.add_vehicle(unilateral(VehicleParams {
        e_s: 400.0,
        b_t: 40.0,
        ..VehicleParams::default()
    }));
    let smooth = e.add_vehicle(VehicleParams::default());
    for i in 0..n {
        let s = i as f64 / (n - 1) as f64;
        let a = ((i * 2654435761) % n) as f64 / (n - 1) as f64;
        e.members.push(Member {
            excitation: Excitation {
                phi0: 0.01 * 8f64.powf(a),
                f: 6.0 + 14.0 * s,
            },
            y0: [0.0, 0.0, 0.01 * ((i % 3) as f64 - 1.0), 0.0],
            vehicle: [0, 0, stiff, smooth][i % 4],
        });
    }
    e
}

fn lift_off_config(precision: Precision) -> RunConfig {
    RunConfig {
        transient_periods: 60,
        record_periods: 4,
        strobe_keep: 16,
        precision,
        ..RunConfig::default()
    }
}

// ---------------------------------------------------------------------------------------
// The tests, one function each, called by every instance.

/// The reference backend against the single-member integrator of `integrate`, which an
/// observer watches: the same final state, stroboscopic points and extremes, bit for bit
/// (every 32nd member of the spread).
fn reference_matches_the_single_member_integrator() {
    /// Samples the observables at the start of every step of the window `from..end`
    /// (global step indices), as the ensemble engines do.
    struct Window {
        from: u64,
        end: u64,
        extrema: Extrema,
        coeffs: Coefficients,
        points: Vec<State>,
    }
    impl Observer for Window {
        fn step(&mut self, n: u64, y: &State, phi: f64, phid: f64) {
            // The state after step n starts step n + 1.
            if (self.from..self.end).contains(&(n + 1)) {
                let f = self.coeffs.forces(y, phi, phid);
                self.extrema
                    .push(&[y[0], y[2], f.travel, f.tyre_force, f.body_acc]);
            }
        }
        fn period_end(&mut self, _k: u64, y: &State) {
            self.points.push(*y);
        }
    }
    let (ens, r) = spread();
    let config = spread_config(Precision::F64);
    let total = config.transient_periods + config.record_periods;
    for i in (0..ens.len()).step_by(32) {
        let m = &ens.members[i];
        let v = &ens.vehicles[m.vehicle];
        let n = r.members[i].steps_per_period as u64;
        let table = ForcingTable::new(n as u32);
        let member = Rk4Member::new(v, &m.excitation, &table);
        let mut w = Window {
            from: config.transient_periods * n,
            end: total * n,
            extrema: Extrema::new(),
            coeffs: Coefficients::from(v),
            points: vec![m.y0],
        };
        let mut y = m.y0;
        assert_eq!(member.run(&mut y, total, &mut w), MemberStatus::Ok);
        let o = &r.members[i];
        assert_eq!(o.final_state, y, "member {i}");
        let kept = r.strobe(i);
        assert_eq!(kept, &w.points[w.points.len() - kept.len()..], "member {i}");
        assert_eq!((o.min, o.max), (w.extrema.min, w.extrema.max), "member {i}");
    }
}

fn agrees_with_the_reference(backend: &dyn Backend, precision: Precision) {
    let (ens, reference) = spread();
    let r = backend
        .run(ens, &spread_config(precision), &NoProgress)
        .unwrap();
    let what = backend.describe();
    match r.precision {
        Precision::F64 => {
            let mut worst = (0.0f64, 0usize);
            for i in 0..ens.len() {
                assert_eq!(
                    reference.members[i].status, r.members[i].status,
                    "{what}: member {i}"
                );
                assert_eq!(
                    reference.members[i].steps_per_period,
                    r.members[i].steps_per_period
                );
                let d = difference(reference, &r, i, ens.members[i].excitation.f);
                if d > worst.0 {
                    worst = (d, i);
                }
            }
            eprintln!(
                "{what} f64: worst relative difference {:e} (member {})",
                worst.0, worst.1
            );
            assert!(worst.0 <= 1e-12, "{what}: {:e}", worst.0);
        }
        Precision::F32 => {
            let off = f32_mismatches(reference, &r);
            eprintln!(
                "{what} f32: {} of {} members off: {off:?}",
                off.len(),
                ens.len()
            );
            assert!(
                (off.len() as f64) < 0.005 * ens.len() as f64,
                "{what}: {off:?}"
            );
            for &i in &off {
                let m = &ens.members[i];
                assert!(
                    sensitive(m, ens.vehicles[m.vehicle], &spread_config(Precision::F64)),
                    "{what}: member {i} (f = {} Hz, phi0 = {} m) differs in f32 without being sensitive",
                    m.excitation.f,
                    m.excitation.phi0
                );
            }
        }
    }
}

/// At `phi0 = 1e-4 m`, started on the linear steady state, every amplitude is the closed
/// form's `phi0 |H(f)|` (the cubic terms change it by less than 1e-9).
fn agrees_with_the_linear_closed_form(backend: &dyn Backend, precision: Precision) {
    let phi0 = 1e-4;
    let vehicle = VehicleParams::default();
    let mut ens = Ensemble::new(vehicle);
    let freqs: Vec<f64> = (0..40).map(|i| 0.3 * 80f64.powf(i as f64 / 39.0)).collect();
    for &f in &freqs {
        let h = linear::frequency_response(&vehicle, f);
        let w = std::f64::consts::TAU * f;
        // phi = phi0 sin(w t) = Im(phi0 e^{iwt}): x = phi0 Im(H e^{iwt}), v = phi0 w Re(H e^{iwt}).
        let y0 = [
            phi0 * h.x1.im,
            phi0 * w * h.x1.re,
            phi0 * h.x2.im,
            phi0 * w * h.x2.re,
        ];
        ens.push(Excitation { phi0, f }, y0);
    }
    let config = RunConfig {
        transient_periods: 30,
        record_periods: 4,
        strobe_keep: 4,
        precision,
        ..RunConfig::default()
    };
    let r = backend.run(&ens, &config, &NoProgress).unwrap();
    let tol = match r.precision {
        Precision::F64 => 2e-5,
        Precision::F32 => 1e-3,
    };
    let mut worst = 0.0f64;
    for (i, &f) in freqs.iter().enumerate() {
        let h = linear::frequency_response(&vehicle, f);
        let want = [h.x1, h.x2, h.travel, h.tyre_force, h.body_acc].map(|c| phi0 * c.norm());
        let got = r.members[i].amplitudes();
        for k in 0..N_OBSERVABLES {
            let e = (got[k] - want[k]).abs() / want[k];
            worst = worst.max(e);
            assert!(
                e <= tol,
                "{}: f = {f} Hz, observable {k}: {} vs {}",
                backend.describe(),
                got[k],
                want[k]
            );
        }
    }
    eprintln!(
        "{}: worst relative amplitude error against the closed form {worst:e}",
        backend.describe()
    );
}

fn flags_divergence_like_the_reference(backend: &dyn Backend, precision: Precision) {
    let ens = softening_ensemble();
    let config = softening_config(precision, 36, 4);
    let reference = ReferenceBackend::new(None)
        .run(&ens, &softening_config(Precision::F64, 36, 4), &NoProgress)
        .unwrap();
    let r = backend.run(&ens, &config, &NoProgress).unwrap();
    let mut diverged = 0;
    for i in 0..ens.len() {
        let (c, m) = (&reference.members[i], &r.members[i]);
        assert_eq!(c.status, m.status, "{}: member {i}", backend.describe());
        assert_eq!(
            (c.strobe_first, c.strobe_len),
            (m.strobe_first, m.strobe_len)
        );
        if let MemberStatus::Diverged { period } = m.status {
            diverged += 1;
            assert_eq!(
                ens.members[i].vehicle, 1,
                "only the softening vehicle escapes"
            );
            assert!(m.final_state.iter().all(|v| v.is_finite()));
            assert!(r.strobe(i).iter().flatten().all(|v| v.is_finite()));
            if period < config.transient_periods {
                assert!(m.min.iter().chain(&m.max).all(|v| v.is_nan()));
            }
        } else {
            assert!(m.min.iter().chain(&m.max).all(|v| v.is_finite()));
        }
    }
    assert!(
        (20..ens.len() / 2).contains(&diverged),
        "{diverged} diverged"
    );
}

/// The runaway test holds at every step, not only where the engines look (a period's
/// end): a linear vehicle (runaway limit 1e6 m) thrown upwards so hard that the body
/// passes the limit a quarter period in and is back below it at the period's end is
/// diverged in period 0, its last state and its extremes those before the crossing; one
/// thrown half as hard runs on. The members beside them (in the same vectors) come out as
/// they do alone, bit for bit, tangents and contact counts included. (The CPU kernel
/// checks once a period and runs a period again, checked, only when a lane looks bad at
/// its end: this is the case its `worst` is for, and the redo must restore all it ran.)
fn flags_an_excursion_that_returns_within_a_period(backend: &dyn Backend, precision: Precision) {
    let linear = VehicleParams {
        e_s: 0.0,
        e_t: 0.0,
        ..VehicleParams::default()
    };
    assert_eq!(linear.runaway_limit(), 1e6);
    // Body mode about 0.54 Hz: one forcing period of 0.54 Hz is about one oscillation.
    let excitation = Excitation {
        phi0: 0.05,
        f: 0.54,
    };
    let throws = [5e6, 2.5e6, 4.8e6];
    let ensemble = |vehicle: VehicleParams| {
        let mut ens = Ensemble::new(vehicle);
        for (j, &v) in throws.iter().enumerate() {
            // Lanes beside them that run quietly, so the thrown ones share vectors.
            for _ in 0..5 {
                ens.push(excitation, [0.0; 4]);
            }
            ens.push(excitation, [0.0, v, 0.0, if j == 2 { v } else { 0.0 }]);
        }
        ens
    };
    let config = RunConfig {
        transient_periods: 0,
        record_periods: 3,
        strobe_keep: 4,
        precision,
        ..RunConfig::default()
    };
    // The premise, on a vehicle whose limit is out of reach (a cubic term of 1e-30 N/m^3
    // changes nothing here): the thrown bodies pass 1e6 m inside the first period and
    // are back below it at its end.
    let unlimited = ReferenceBackend::new(None)
        .run(
            &ensemble(VehicleParams {
                e_t: 1e-30,
                ..linear
            }),
            &RunConfig {
                record_periods: 1,
                precision: Precision::F64,
                ..config
            },
            &NoProgress,
        )
        .unwrap();
    for (j, &v) in throws.iter().enumerate() {
        let m = &unlimited.members[6 * j + 5];
        let peak = m.max[0].max(-m.min[0]);
        let end = m.final_state[0].abs().max(m.final_state[2].abs());
        if v > 4e6 {
            assert!(
                peak > 1.2e6 && end < 0.5e6,
                "throw {v}: peak {peak}, end {end}"
            );
        } else {
            assert!(peak < 0.9e6, "throw {v}: peak {peak}");
        }
    }
    let ens = ensemble(linear);
    let reference = ReferenceBackend::new(None)
        .run(
            &ens,
            &RunConfig {
                precision: Precision::F64,
                ..config
            },
            &NoProgress,
        )
        .unwrap();
    let r = backend.run(&ens, &config, &NoProgress).unwrap();
    let what = backend.describe();
    for i in 0..ens.len() {
        let (c, m) = (&reference.members[i], &r.members[i]);
        let thrown = i % 6 == 5 && throws[i / 6] > 4e6;
        let expected = if thrown {
            MemberStatus::Diverged { period: 0 }
        } else {
            MemberStatus::Ok
        };
        assert_eq!(c.status, expected, "reference, member {i}");
        assert_eq!(m.status, expected, "{what}: member {i}");
        if thrown {
            // The last good state: below the limit, a few steps before the peak.
            let tol = match precision {
                Precision::F64 => 1e-12,
                Precision::F32 => 1e-5,
            };
            for (a, b) in c.final_state.iter().zip(&m.final_state) {
                assert!((a - b).abs() <= tol * 1e7, "{what}: member {i}: {a} vs {b}");
            }
            assert!(m.final_state[0] > 0.9e6 && m.final_state[0] <= 1e6);
            // The extremes end there too: the peak beyond the limit is not among them.
            for k in 0..N_OBSERVABLES {
                let scale = c.max[k].abs().max(c.min[k].abs());
                assert!(
                    (c.max[k] - m.max[k]).abs() <= tol * scale
                        && (c.min[k] - m.min[k]).abs() <= tol * scale,
                    "{what}: member {i} observable {k}: {:?} vs {:?}",
                    (c.min[k], c.max[k]),
                    (m.min[k], m.max[k])
                );
            }
            assert!(m.max[0] <= 1e6);
        }
    }
    // The same with tangents: the quiet members (every one but the hard throws) beside the
    // throws and alone.
    let with_tangents = RunConfig {
        tangents: Tangents {
            monodromy: true,
            monodromy_periods: 1,
            lyapunov: true,
        },
        ..config
    };
    let quiet: Vec<usize> = (0..ens.len())
        .filter(|&i| !(i % 6 == 5 && throws[i / 6] > 4e6))
        .collect();
    let alone = Ensemble {
        vehicles: ens.vehicles.clone(),
        members: quiet.iter().map(|&i| ens.members[i]).collect(),
    };
    let beside = backend.run(&ens, &with_tangents, &NoProgress).unwrap();
    let apart = backend.run(&alone, &with_tangents, &NoProgress).unwrap();
    for (a, &i) in quiet.iter().enumerate() {
        assert!(bits(&beside, i) == bits(&apart, a), "{what}: member {i}");
        let (b, c) = (&beside.members[i], &apart.members[a]);
        assert_eq!(
            b.contact_lost_samples, c.contact_lost_samples,
            "{what}: member {i}"
        );
        let mono = |r: &EnsembleResult, j: usize| -> Vec<u64> {
            r.monodromy(j)
                .expect("a running member has its monodromy")
                .iter()
                .flatten()
                .map(|v| v.to_bits())
                .collect()
        };
        assert_eq!(mono(&beside, i), mono(&apart, a), "{what}: member {i}");
        let lyapunov = |r: &EnsembleResult, j: usize| r.lyapunov(j).map(f64::to_bits);
        assert_eq!(
            lyapunov(&beside, i),
            lyapunov(&apart, a),
            "{what}: member {i}"
        );
    }
    assert!(beside.members[5].status != MemberStatus::Ok);
}

/// With K slots the kept points are the last K of a run that keeps them all (the last
/// valid ones for a member that diverged), bit for bit.
fn keeps_the_strobe_ring(backend: &dyn Backend, precision: Precision) {
    let ens = softening_ensemble();
    let all = RunConfig {
        strobe_keep: 24,
        ..softening_config(precision, 19, 4)
    };
    let full = backend.run(&ens, &all, &NoProgress).unwrap();
    for keep in [1, 5, 7] {
        let ring = backend
            .run(
                &ens,
                &RunConfig {
                    strobe_keep: keep,
                    ..all
                },
                &NoProgress,
            )
            .unwrap();
        for i in 0..ens.len() {
            let (f, k) = (&full.members[i], &ring.members[i]);
            assert_eq!(f.strobe_first, 0);
            let last = f.strobe_len - 1;
            assert_eq!(k.strobe_len, keep.min(f.strobe_len), "member {i}");
            assert_eq!(
                k.strobe_first,
                (last + 1 - k.strobe_len) as u64,
                "member {i}"
            );
            let tail = &full.strobe(i)[f.strobe_len - k.strobe_len..];
            assert!(
                tail.iter().flatten().map(|v| v.to_bits()).eq(ring
                    .strobe(i)
                    .iter()
                    .flatten()
                    .map(|v| v.to_bits())),
                "{}: member {i}, K = {keep}",
                backend.describe()
            );
        }
    }
}

/// Members that diverge inside the window keep the extremes up to their last good state:
/// those of the periods before the divergence (which agree with the reference by the
/// precision's rule) are contained in them, and in f64 they match the reference's to
/// 1e-6 of their scale (the growth before a divergence amplifies rounding: 1e-9 is
/// typical).
fn extremes_of_members_diverging_in_the_window(backend: &dyn Backend, precision: Precision) {
    let ens = softening_ensemble();
    let transient = 4;
    let config = softening_config(precision, transient, 26);
    let reference = ReferenceBackend::new(None)
        .run(
            &ens,
            &softening_config(Precision::F64, transient, 26),
            &NoProgress,
        )
        .unwrap();
    let r = backend.run(&ens, &config, &NoProgress).unwrap();
    let what = backend.describe();
    let mut checked = 0;
    for i in 0..ens.len() {
        let (c, m) = (&reference.members[i], &r.members[i]);
        assert_eq!(c.status, m.status, "member {i}");
        let MemberStatus::Diverged { period } = m.status else {
            continue;
        };
        if period <= transient {
            continue;
        }
        if r.precision == Precision::F64 {
            for k in 0..N_OBSERVABLES {
                let scale = c.max[k].abs().max(c.min[k].abs());
                assert!(
                    (c.max[k] - m.max[k]).abs() <= 1e-6 * scale
                        && (c.min[k] - m.min[k]).abs() <= 1e-6 * scale,
                    "{what}: member {i} observable {k}: {:?} vs {:?}",
                    (c.min[k], c.max[k]),
                    (m.min[k], m.max[k])
                );
            }
        }
        // The same window, ended before the period of the divergence.
        let alone = Ensemble {
            vehicles: ens.vehicles.clone(),
            members: vec![ens.members[i]],
        };
        let before = softening_config(precision, transient, period - transient);
        let pre = backend.run(&alone, &before, &NoProgress).unwrap();
        let pre_ref = ReferenceBackend::new(Some(1))
            .run(
                &alone,
                &RunConfig {
                    precision: Precision::F64,
                    ..before
                },
                &NoProgress,
            )
            .unwrap();
        let (p, q) = (&pre.members[0], &pre_ref.members[0]);
        assert_eq!(p.status, MemberStatus::Ok, "{what}: member {i}");
        let tol = match r.precision {
            Precision::F64 => 1e-9,
            Precision::F32 => 1e-3,
        };
        for k in 0..N_OBSERVABLES {
            let scale = q.max[k].abs().max(q.min[k].abs());
            assert!(
                (p.max[k] - q.max[k]).abs() <= tol * scale
                    && (p.min[k] - q.min[k]).abs() <= tol * scale,
                "{what}: member {i} observable {k} before the divergence: {:?} vs {:?}",
                (p.min[k], p.max[k]),
                (q.min[k], q.max[k])
            );
            assert!(
                m.min[k] <= p.min[k] && m.max[k] >= p.max[k],
                "{what}: member {i} observable {k}: the window lost its start: {:?} within {:?}",
                (p.min[k], p.max[k]),
                (m.min[k], m.max[k])
            );
        }
        checked += 1;
    }
    assert!(checked >= 1, "no member diverged in the window");
}

/// Chained runs (as the studies chain them), split and reordered ensembles, and a member
/// alone give the same numbers as one whole run, bit for bit.
fn independent_of_chunking_and_batching(backend: &dyn Backend, precision: Precision) {
    let ens = spread_ensemble(300);
    let config = RunConfig {
        transient_periods: 20,
        record_periods: 3,
        strobe_keep: 4,
        precision,
        ..RunConfig::default()
    };
    let whole = backend.run(&ens, &config, &NoProgress).unwrap();
    // Chained: 9 periods, then 14 more from where they stopped.
    let first = backend
        .run(
            &ens,
            &RunConfig {
                transient_periods: 8,
                record_periods: 1,
                ..config
            },
            &NoProgress,
        )
        .unwrap();
    let mut next = ens.clone();
    for (m, o) in next.members.iter_mut().zip(&first.members) {
        m.y0 = o.final_state;
    }
    let second = backend
        .run(
            &next,
            &RunConfig {
                transient_periods: 11,
                ..config
            },
            &NoProgress,
        )
        .unwrap();
    for i in 0..ens.len() {
        let (w, s) = (&whole.members[i], &second.members[i]);
        let a: Vec<u64> = w
            .final_state
            .iter()
            .chain(&w.min)
            .chain(&w.max)
            .map(|v| v.to_bits())
            .collect();
        let b: Vec<u64> = s
            .final_state
            .iter()
            .chain(&s.min)
            .chain(&s.max)
            .map(|v| v.to_bits())
            .collect();
        assert_eq!(a, b, "{}: member {i} chained", backend.describe());
    }
    // Split in two uneven parts, the second reversed.
    let cut = 137;
    let head = Ensemble {
        vehicles: ens.vehicles.clone(),
        members: ens.members[..cut].to_vec(),
    };
    let mut tail = Ensemble {
        vehicles: ens.vehicles.clone(),
        members: ens.members[cut..].to_vec(),
    };
    tail.members.reverse();
    let h = backend.run(&head, &config, &NoProgress).unwrap();
    let t = backend.run(&tail, &config, &NoProgress).unwrap();
    for i in 0..ens.len() {
        let part = if i < cut {
            bits(&h, i)
        } else {
            bits(&t, ens.len() - 1 - i)
        };
        assert_eq!(
            bits(&whole, i),
            part,
            "{}: member {i} split",
            backend.describe()
        );
    }
    // A member alone.
    for i in [0, 150, 299] {
        let alone = Ensemble {
            vehicles: ens.vehicles.clone(),
            members: vec![ens.members[i]],
        };
        let a = backend.run(&alone, &config, &NoProgress).unwrap();
        assert_eq!(
            bits(&whole, i),
            bits(&a, 0),
            "{}: member {i} alone",
            backend.describe()
        );
    }
}

// ---------------------------------------------------------------------------------------
// Tangent dynamics: the monodromy over the last period and the Lyapunov exponent.

fn with_tangents(config: RunConfig) -> RunConfig {
    RunConfig {
        tangents: Tangents {
            monodromy: true,
            lyapunov: true,
            monodromy_periods: 0,
        },
        ..config
    }
}

/// The monodromy of the last K periods is the product of the K one-period monodromies
/// of the same steps (chained runs that end one period apart): `DP^3 = M_P M_{P-1}
/// M_{P-2}`, to rounding (f64 1e-11 of the product's norm, f32 1e-4).
fn tangents_span_the_last_k_periods(backend: &dyn Backend, precision: Precision) {
    let ens = spread_ensemble(64);
    let run = |total: u64, k: u32| {
        let config = RunConfig {
            transient_periods: total - 3,
            record_periods: 3,
            strobe_keep: 2,
            precision,
            tangents: Tangents {
                monodromy: true,
                monodromy_periods: k,
                lyapunov: false,
            },
            ..RunConfig::default()
        };
        backend.run(&ens, &config, &NoProgress).unwrap()
    };
    let spanned = run(12, 3);
    let singles = [run(10, 1), run(11, 1), run(12, 1)];
    let as_matrix = |m: &qcar::model::Matrix| nalgebra::Matrix4::from_fn(|r, c| m[r][c]);
    let tol = match spanned.precision {
        Precision::F64 => 1e-11,
        Precision::F32 => 1e-4,
    };
    let mut worst = 0.0f64;
    for i in 0..ens.len() {
        let (Some(a), Some(p), Some(q), Some(r)) = (
            spanned.monodromy(i),
            singles[0].monodromy(i),
            singles[1].monodromy(i),
            singles[2].monodromy(i),
        ) else {
            continue;
        };
        let product = as_matrix(r) * as_matrix(q) * as_matrix(p);
        let e = (as_matrix(a) - product).norm() / product.norm().max(1e-300);
        worst = worst.max(e);
    }
    eprintln!(
        "{}: 3-period monodromy within {worst:e} of the product",
        backend.describe()
    );
    assert!(worst <= tol, "{}: {worst:e}", backend.describe());
}

/// Two multiplier lists, matched in order (both sorted by modulus, conjugates together):
/// the largest error of `b` against the reference `a`, relative to the reference
/// multiplier's modulus where that is at least 1e-4, and absolute on the scale 1e-4 below
/// it (so a tolerance `tol` allows `1e-4 tol` there: 1e-14 for 1e-10). Why not the issue's
/// 1e-6: an eigenvalue of modulus far below the monodromy's norm (~1) is only determined
/// to about `eps |DP|` = 4e-16 absolutely, whichever solver and backend; at modulus 1e-6
/// that is 4e-10 relative, which the CPU kernel's FMA rounding reaches (1.04e-10 seen).
fn multiplier_error(a: &[Complex<f64>; 4], b: &[Complex<f64>; 4]) -> f64 {
    // Near-equal moduli may come in either order: take the better of each pairing of
    // neighbours.
    let err = |p: &Complex<f64>, q: &Complex<f64>| (p - q).norm() / p.norm().max(1e-4);
    let mut worst = 0.0f64;
    let mut k = 0;
    while k < 4 {
        let straight = err(&a[k], &b[k]);
        if k + 1 < 4 {
            let swapped = err(&a[k], &b[k + 1]).max(err(&a[k + 1], &b[k]));
            let pair = straight.max(err(&a[k + 1], &b[k + 1]));
            if swapped < pair {
                worst = worst.max(swapped);
                k += 2;
                continue;
            }
        }
        worst = worst.max(straight);
        k += 1;
    }
    worst
}

/// Carrying tangents changes nothing of the state's results, bit for bit.
fn tangents_leave_the_state_alone(backend: &dyn Backend, precision: Precision) {
    let ens = spread_ensemble(300);
    let config = RunConfig {
        transient_periods: 20,
        record_periods: 3,
        strobe_keep: 4,
        precision,
        ..RunConfig::default()
    };
    let plain = backend.run(&ens, &config, &NoProgress).unwrap();
    let carried = backend
        .run(&ens, &with_tangents(config), &NoProgress)
        .unwrap();
    for i in 0..ens.len() {
        assert_eq!(
            bits(&plain, i),
            bits(&carried, i),
            "{}: member {i}",
            backend.describe()
        );
        assert!(plain.monodromy(i).is_none() && plain.lyapunov(i).is_none());
        if carried.members[i].status == MemberStatus::Ok {
            assert!(carried.monodromy(i).is_some() && carried.lyapunov(i).is_some());
        }
    }
}

/// The linear model (`es = et = 0`): the monodromy over one period is `exp(A T)`, so the
/// multipliers are `exp(lambda_i T)`; the Lyapunov exponent over the window is
/// `ln (|exp(A t_end) v0| / |exp(A t_start) v0|) / (t_end - t_start)` for the start vector
/// `v0`, carried from the run's start (renormalising changes no direction in a linear
/// map). Both independent of the integrator, to its truncation error.
fn tangents_of_the_linear_model(backend: &dyn Backend, precision: Precision) {
    let vehicle = VehicleParams {
        e_s: 0.0,
        e_t: 0.0,
        ..VehicleParams::default()
    };
    let a = linear::state_matrix(&vehicle);
    let mut ens = Ensemble::new(vehicle);
    let freqs = [0.3, 0.7, 1.0, 2.5, 6.0, 11.0, 20.0];
    for &f in &freqs {
        ens.push(Excitation { phi0: 0.05, f }, [0.01, 0.0, 0.0, 0.1]);
    }
    let config = with_tangents(RunConfig {
        steps: StepRule::Fixed(8000),
        transient_periods: 2,
        record_periods: 6,
        strobe_keep: 2,
        precision,
        ..RunConfig::default()
    });
    let r = backend.run(&ens, &config, &NoProgress).unwrap();
    let (mu_tol, l_tol) = match r.precision {
        Precision::F64 => (1e-8, 1e-8),
        Precision::F32 => (2e-2, 2e-3),
    };
    let v0 = nalgebra::Vector4::from_row_slice(&qcar::backend::reference::LYAPUNOV_START);
    let (mut worst_mu, mut worst_l) = (0.0f64, 0.0f64);
    for (i, &f) in freqs.iter().enumerate() {
        let period = 1.0 / f;
        let exact = multipliers(&to_rows(&(a * period).exp()));
        let got = multipliers(r.monodromy(i).unwrap());
        worst_mu = worst_mu.max(multiplier_error(&exact, &got));
        let t_start = config.transient_periods as f64 * period;
        let t_end = t_start + config.record_periods as f64 * period;
        let grown = |t: f64| ((a * t).exp() * v0).norm().ln();
        let want = (grown(t_end) - grown(t_start)) / (t_end - t_start);
        let l = r.lyapunov(i).unwrap();
        worst_l = worst_l.max((l - want).abs() / want.abs());
    }
    eprintln!(
        "{}: linear multipliers within {worst_mu:e}, Lyapunov exponents within {worst_l:e}",
        backend.describe()
    );
    assert!(worst_mu <= mu_tol, "{}: {worst_mu:e}", backend.describe());
    assert!(worst_l <= l_tol, "{}: {worst_l:e}", backend.describe());
}

fn to_rows(m: &nalgebra::Matrix4<f64>) -> qcar::model::Matrix {
    std::array::from_fn(|r| std::array::from_fn(|c| m[(r, c)]))
}

/// Liouville: `det DP = exp(trace(J) T)`, `trace(J) = -(bs/M + (bs + bt)/m)` whatever the
/// orbit, for nonlinear members too, to the truncation error of RK4: in f64 within 1e-6 at
/// 6000 steps per period and falling at least 8-fold from 3000 (fourth order: 16). In f32
/// the determinant is only resolved where it is not far below the rounding of the
/// matrix's O(1) entries: members with `det >= 1e-2`, within 5e-2.
fn tangents_obey_liouville(backend: &dyn Backend, precision: Precision) {
    let vehicle = VehicleParams::default();
    let trace = -(vehicle.b_s / vehicle.m_body + (vehicle.b_s + vehicle.b_t) / vehicle.m_wheel);
    let mut ens = Ensemble::new(vehicle);
    for (f, phi0) in [
        (0.6, 0.8),
        (1.0, 1.0),
        (1.5, 1.2),
        (3.0, 0.5),
        (12.0, 0.3),
        (17.0, 2.0),
        (25.0, 1.0),
    ] {
        ens.push(Excitation { phi0, f }, [0.0; 4]);
    }
    let error_at = |steps: u32| {
        let config = with_tangents(RunConfig {
            steps: StepRule::Fixed(steps),
            transient_periods: 20,
            record_periods: 2,
            strobe_keep: 2,
            precision,
            ..RunConfig::default()
        });
        let r = backend.run(&ens, &config, &NoProgress).unwrap();
        let mut worst = 0.0f64;
        for (i, m) in ens.members.iter().enumerate() {
            let mono = r.monodromy(i).unwrap();
            let det = nalgebra::Matrix4::from_fn(|a, b| mono[a][b]).determinant();
            let want = (trace * m.excitation.period()).exp();
            if r.precision == Precision::F64 || want >= 1e-2 {
                worst = worst.max((det / want - 1.0).abs());
            }
        }
        (worst, r.precision)
    };
    let what = backend.describe();
    let (coarse, p) = error_at(3000);
    match p {
        Precision::F64 => {
            let (fine, _) = error_at(6000);
            eprintln!("{what}: Liouville within {coarse:e} (3000 steps), {fine:e} (6000)");
            assert!(fine <= 1e-6, "{what}: {fine:e}");
            assert!(
                fine <= coarse / 8.0 || coarse < 1e-11,
                "{what}: {coarse:e} -> {fine:e}"
            );
        }
        Precision::F32 => {
            eprintln!("{what}: Liouville within {coarse:e}");
            assert!(coarse <= 5e-2, "{what}: {coarse:e}");
        }
    }
}

/// Multipliers and Lyapunov exponents against the reference over the spread ensemble:
/// f64 to 1e-10 of each multiplier's modulus (1e-4 its floor, see `multiplier_error`) and 1e-9 of each exponent
/// (1/s, 1 its floor); f32 by the rule stated in the body.
fn tangents_agree_with_the_reference(backend: &dyn Backend, precision: Precision) {
    let ens = spread_ensemble(512);
    let config = RunConfig {
        transient_periods: 40,
        record_periods: 4,
        strobe_keep: 2,
        ..RunConfig::default()
    };
    let reference = ReferenceBackend::new(None)
        .run(&ens, &with_tangents(config), &NoProgress)
        .unwrap();
    let r = backend
        .run(
            &ens,
            &with_tangents(RunConfig {
                precision,
                ..config
            }),
            &NoProgress,
        )
        .unwrap();
    let what = backend.describe();
    let (mut worst_mu, mut worst_l, mut compared) = ((0.0f64, 0), (0.0f64, 0), 0);
    let mut off = Vec::new();
    for i in 0..ens.len() {
        assert_eq!(
            reference.members[i].status, r.members[i].status,
            "{what}: member {i}"
        );
        let (Some(a), Some(b)) = (reference.monodromy(i), r.monodromy(i)) else {
            continue;
        };
        compared += 1;
        let e = multiplier_error(&multipliers(a), &multipliers(b));
        let (la, lb) = (reference.lyapunov(i).unwrap(), r.lyapunov(i).unwrap());
        let el = (la - lb).abs() / la.abs().max(1.0);
        if e > worst_mu.0 {
            worst_mu = (e, i);
        }
        if el > worst_l.0 {
            worst_l = (el, i);
        }
        // f32: a member agrees when its multipliers are within 1e-2 of the reference's
        // (each relative to its modulus, 1e-3 its floor) and its exponent within 1e-2
        // 1/s (or 1e-2 relative), unless its orbit is sensitive to rounding.
        if r.precision == Precision::F32 {
            let em = {
                let (p, q) = (multipliers(a), multipliers(b));
                (0..4)
                    .map(|k| (p[k] - q[k]).norm() / p[k].norm().max(1e-3))
                    .fold(0.0, f64::max)
            };
            if em > 1e-2 || (la - lb).abs() > 1e-2 * la.abs().max(1.0) {
                off.push(i);
            }
        }
    }
    eprintln!(
        "{what}: {compared} members, multipliers within {:e} (member {}), Lyapunov within {:e} (member {})",
        worst_mu.0, worst_mu.1, worst_l.0, worst_l.1
    );
    assert!(compared > ens.len() / 2);
    match r.precision {
        Precision::F64 => {
            assert!(worst_mu.0 <= 1e-10, "{what}: {:e}", worst_mu.0);
            assert!(worst_l.0 <= 1e-9, "{what}: {:e}", worst_l.0);
        }
        Precision::F32 => {
            eprintln!("{what} f32: {} of {compared} off: {off:?}", off.len());
            for &i in &off {
                let m = &ens.members[i];
                assert!(
                    sensitive(m, ens.vehicles[m.vehicle], &config),
                    "{what}: member {i} (f = {} Hz, phi0 = {} m) differs in f32 without being sensitive",
                    m.excitation.f,
                    m.excitation.phi0
                );
            }
        }
    }
}

// ---------------------------------------------------------------------------------------
// One instance per engine and precision.

/// While the tyre force stays below the wheel load, unilateral contact is the smooth
/// model bit for bit: small amplitudes (`phi0 = 1..5 mm`) over the whole band, every
/// member in contact throughout (checked), the same results as with smooth contact.
fn unilateral_equals_smooth_in_contact(backend: &dyn Backend, precision: Precision) {
    let build = |contact: Contact| {
        let mut e = Ensemble::new(VehicleParams {
            contact,
            ..VehicleParams::default()
        });
        for i in 0..96 {
            e.push(
                Excitation {
                    phi0: 0.001 * (1.0 + (i % 5) as f64),
                    f: 0.5 * 1.04f64.powi(i),
                },
                [0.0; 4],
            );
        }
        e
    };
    let config = with_tangents(lift_off_config(precision));
    let smooth = backend
        .run(&build(Contact::Smooth), &config, &NoProgress)
        .unwrap();
    let one_sided = backend
        .run(&build(Contact::Unilateral), &config, &NoProgress)
        .unwrap();
    for i in 0..smooth.len() {
        assert_eq!(smooth.members[i].contact_lost_samples, 0, "member {i}");
        assert_eq!(
            bits(&smooth, i),
            bits(&one_sided, i),
            "{}: member {i}",
            backend.describe()
        );
        assert_eq!(smooth.monodromy(i), one_sided.monodromy(i));
        assert_eq!(
            smooth.lyapunov(i).map(f64::to_bits),
            one_sided.lyapunov(i).map(f64::to_bits)
        );
    }
}

/// Lift-off against the reference: the wheel-hop ensemble with unilateral contact (most
/// members airborne part of each period, checked), f64 to 1e-12 of each member's scales
/// with airborne samples equal (up to 2 of a window, for a sample within rounding of the
/// switch); f32 by the f32 rule, with airborne fractions within 1e-2. The tangents with
/// the piecewise Jacobian: multipliers f64 within 1e-9, f32 within 1e-2 unless sensitive.
fn unilateral_agrees_with_the_reference(backend: &dyn Backend, precision: Precision) {
    let ens = lift_off_ensemble(384);
    let config = with_tangents(lift_off_config(Precision::F64));
    let reference = ReferenceBackend::new(None)
        .run(&ens, &config, &NoProgress)
        .unwrap();
    let r = backend
        .run(
            &ens,
            &RunConfig {
                precision,
                ..config
            },
            &NoProgress,
        )
        .unwrap();
    let what = backend.describe();
    let airborne = (0..ens.len())
        .filter(|&i| ens.vehicles[ens.members[i].vehicle].contact == Contact::Unilateral)
        .filter(|&i| reference.contact_lost_fraction(i) > 0.0)
        .count();
    let smooth_lost = (0..ens.len())
        .filter(|&i| ens.vehicles[ens.members[i].vehicle].contact == Contact::Smooth)
        .filter(|&i| reference.contact_lost_fraction(i) > 0.0)
        .count();
    eprintln!("{what}: {airborne} unilateral members airborne, {smooth_lost} smooth ones over W");
    assert!(airborne >= ens.len() / 6, "{airborne}");
    assert!(smooth_lost >= ens.len() / 32, "{smooth_lost}");
    let mut off = Vec::new();
    let (mut worst, mut worst_mu) = (0.0f64, 0.0f64);
    for i in 0..ens.len() {
        let (a, b) = (&reference.members[i], &r.members[i]);
        assert_eq!(a.status, b.status, "{what}: member {i}");
        let lost = (a.contact_lost_samples as i64 - b.contact_lost_samples as i64).abs();
        let window = (config.record_periods * u64::from(a.steps_per_period)) as f64;
        match r.precision {
            Precision::F64 => {
                worst = worst.max(difference(&reference, &r, i, ens.members[i].excitation.f));
                assert!(
                    lost <= 2,
                    "{what}: member {i}: {lost} airborne samples apart"
                );
                if let (Some(p), Some(q)) = (reference.monodromy(i), r.monodromy(i)) {
                    worst_mu = worst_mu.max(multiplier_error(&multipliers(p), &multipliers(q)));
                }
            }
            Precision::F32 => {
                let mu_off = match (reference.monodromy(i), r.monodromy(i)) {
                    (Some(p), Some(q)) => {
                        let (p, q) = (multipliers(p), multipliers(q));
                        (0..4).any(|k| (p[k] - q[k]).norm() > 1e-2 * p[k].norm().max(1e-3))
                    }
                    _ => false,
                };
                if lost as f64 > 1e-2 * window || mu_off {
                    off.push(i);
                }
            }
        }
    }
    match r.precision {
        Precision::F64 => {
            eprintln!("{what}: worst {worst:e}, multipliers within {worst_mu:e}");
            assert!(worst <= 1e-12, "{what}: {worst:e}");
            assert!(worst_mu <= 1e-9, "{what}: {worst_mu:e}");
        }
        Precision::F32 => {
            off.extend(f32_mismatches(&reference, &r));
            off.sort_unstable();
            off.dedup();
            eprintln!("{what} f32: {} of {} off: {off:?}", off.len(), ens.len());
            for &i in &off {
                let m = &ens.members[i];
                assert!(
                    sensitive(m, ens.vehicles[m.vehicle], &lift_off_config(Precision::F64)),
                    "{what}: member {i} (f = {} Hz, phi0 = {} m) differs in f32 without being sensitive",
                    m.excitation.f,
                    m.excitation.phi0
                );
            }
        }
    }
}

/// Liouville with lift-off: `ln det DP = integral of trace(J)`, the trace losing the tyre
/// damping `bt/m` while airborne. The airborne time is known from the RK4 samples to
/// about one step per switch, so f64 must agree within `2 (bt/m) T / N` per switch pair
/// (two switches a period), f32 within 1e-3 more; the airborne share must be well inside
/// (0, 1), and the smooth trace must miss by more than twice the tolerance.
fn tangents_obey_liouville_with_lift_off(backend: &dyn Backend, precision: Precision) {
    let vehicle = unilateral(VehicleParams::default());
    let mut ens = Ensemble::new(vehicle);
    for (f, phi0) in [(10.0, 0.05), (12.0, 0.05), (14.0, 0.04), (16.0, 0.08)] {
        ens.push(Excitation { phi0, f }, [0.0; 4]);
    }
    let steps = 2048;
    let config = with_tangents(RunConfig {
        steps: StepRule::Fixed(steps),
        transient_periods: 40,
        record_periods: 1,
        strobe_keep: 2,
        precision,
        ..RunConfig::default()
    });
    let r = backend.run(&ens, &config, &NoProgress).unwrap();
    let what = backend.describe();
    let c = Coefficients::from(&vehicle);
    for (i, m) in ens.members.iter().enumerate() {
        let airborne = r.contact_lost_fraction(i);
        assert!(
            airborne > 0.02 && airborne < 0.9,
            "{what}: member {i}: {airborne}"
        );
        let mono = r.monodromy(i).unwrap();
        let det = nalgebra::Matrix4::from_fn(|a, b| mono[a][b]).determinant();
        let period = m.excitation.period();
        let want = c.mean_jacobian_trace(airborne) * period;
        let got = det.ln();
        let sampling = 2.0 * 2.0 * c.b_t * c.inv_m_wheel * period / steps as f64;
        let allowed = match r.precision {
            Precision::F64 => sampling,
            Precision::F32 => sampling + 1e-3,
        };
        eprintln!(
            "{what}: f = {} Hz airborne {airborne:.4}: ln det {got:.6} vs {want:.6} (allowed {allowed:.1e})",
            m.excitation.f
        );
        assert!((got - want).abs() <= allowed, "{what}: member {i}");
        // Without the airborne correction the check would fail: the test can tell.
        let smooth_trace = c.jacobian_trace() * period;
        assert!(
            (got - smooth_trace).abs() > 2.0 * allowed,
            "{what}: member {i}"
        );
    }
}

// ---------------------------------------------------------------------------------------
// Roads (docs/model.md, "Road input", "Ride comfort"): the road kernels against the
// reference road integrator.

/// A road study's plan: class `class` roads (`realizations` of them) at `speeds`, 200 m
/// recorded after a 2 s transient.
fn iso_road_plan(
    vehicle: VehicleParams,
    gd0: f64,
    realizations: usize,
    speeds: &[f64],
    precision: Precision,
) -> RoadPlan {
    let spec = RoadSpec {
        vehicle,
        source: RoadSource::Iso {
            gd0,
            class: None,
            seed: 7,
            realizations,
            harmonics: 512,
        },
        speeds: speeds.to_vec(),
        length: RunLength::Distance(200.0),
        transient_s: Some(2.0),
        ..RoadSpec::default()
    };
    prepare_road(&spec, precision).unwrap().plan
}

/// Half-sine bumps of the given heights (m, 2 m long, 2 m after the start) crossed at
/// `speeds` for 6 s by the softening vehicle (`e_s = -1e6 N/m^3`): the small ones stay
/// bounded, the large ones escape.
fn bump_road_plan(heights: &[f64], speeds: &[f64], precision: Precision) -> RoadPlan {
    let vehicle = VehicleParams {
        e_s: -1e6,
        ..VehicleParams::default()
    };
    bump_road_plan_for(&vehicle, heights, speeds, 6.0, precision)
}

/// [`bump_road_plan`] for `vehicle`, recording `seconds` (s).
fn bump_road_plan_for(
    vehicle: &VehicleParams,
    heights: &[f64],
    speeds: &[f64],
    seconds: f64,
    precision: Precision,
) -> RoadPlan {
    let vehicle = *vehicle;
    let spacing = DEFAULT_SPACING;
    let f_fast = linear::fastest_mode_hz(&vehicle).unwrap();
    let groups: Vec<RoadGroup> = speeds
        .iter()
        .map(|&v| {
            let grid = RoadGrid::new(v, spacing, road_step(f_fast, v, 1.0)).unwrap();
            let record_steps = (seconds / grid.step).round() as u64;
            RoadGroup {
                grid,
                transient_steps: 0,
                record_steps,
            }
        })
        .collect();
    let samples = groups
        .iter()
        .map(|g| g.grid.samples_read(0, g.total_steps()))
        .max()
        .unwrap();
    let tables: Vec<RoadTable> = heights
        .iter()
        .map(|&h| RoadTable::bump(h, 2.0, 2.0, samples as f64 * spacing, spacing).unwrap())
        .collect();
    let roads = RoadColumns::new(&tables, samples, ROAD_COLUMN_MULTIPLE).unwrap();
    RoadPlan::new(&vehicle, roads, groups, precision).unwrap()
}

/// Each member's metrics against the reference's: every metric but the contact-loss
/// fraction to `relative` of the reference's value, that fraction within `samples`
/// samples of the window; returns the worst relative error and the most samples apart.
fn compare_road(
    plan: &RoadPlan,
    reference: &RoadRun,
    got: &RoadRun,
    relative: f64,
    samples: f64,
) -> (f64, f64) {
    let (mut worst, mut apart) = (0.0f64, 0.0f64);
    for (i, (r, g)) in reference.outcomes.iter().zip(&got.outcomes).enumerate() {
        // (Where members diverge, the caller compares the steps.)
        assert_eq!(
            r.status == MemberStatus::Ok,
            g.status == MemberStatus::Ok,
            "{}: member {i}: {:?}, the reference {:?}",
            got.backend,
            g.status,
            r.status
        );
        if r.status != MemberStatus::Ok {
            continue;
        }
        let window = plan.groups[plan.members[i].group].record_steps as f64;
        let (a, b) = (metric_values(&r.metrics), metric_values(&g.metrics));
        for k in 0..7 {
            let e = (a[k] - b[k]).abs() / a[k].abs().max(1e-300);
            assert!(
                e <= relative,
                "{}: member {i} {}: {} vs the reference's {} ({e:e})",
                got.backend,
                METRIC_COLUMNS[k],
                b[k],
                a[k]
            );
            worst = worst.max(e);
        }
        let off = (a[7] - b[7]).abs() * window;
        assert!(
            off <= samples,
            "{}: member {i}: contact lost in {} samples, the reference {}",
            got.backend,
            b[7] * window,
            a[7] * window
        );
        apart = apart.max(off);
    }
    (worst, apart)
}

/// Class C roads with smooth contact (5 roads: a partial vector everywhere) and class F
/// roads at 25 m/s with unilateral contact (the wheel airborne 2-10 % of the time): every
/// metric agrees with the reference road integrator, f64 to 1e-11 relative, f32 to 2e-4;
/// the airborne samples within 2 (f64) or 40 (f32) of some 10^5.
fn road_agrees_with_the_reference(backend: &dyn Backend, precision: Precision) {
    let (relative, samples) = match precision {
        Precision::F64 => (1e-11, 2.0),
        Precision::F32 => (2e-4, 40.0),
    };
    let plans = [
        iso_road_plan(
            VehicleParams::default(),
            256e-6,
            5,
            &[7.0, 18.0, 33.0],
            precision,
        ),
        iso_road_plan(
            unilateral(VehicleParams::default()),
            16384e-6,
            3,
            &[12.0, 25.0],
            precision,
        ),
    ];
    for plan in &plans {
        let reference = ReferenceBackend::new(None)
            .run_road(plan, &NoProgress)
            .unwrap();
        let got = backend.run_road(plan, &NoProgress).unwrap();
        assert_eq!(got.outcomes.len(), plan.members.len());
        let (worst, apart) = compare_road(plan, &reference, &got, relative, samples);
        eprintln!(
            "{}: road metrics within {worst:e} of the reference, contact samples within {apart}",
            got.backend
        );
    }
    let airborne = ReferenceBackend::new(None)
        .run_road(&plans[1], &NoProgress)
        .unwrap()
        .outcomes
        .iter()
        .map(|o| o.metrics.contact_lost_fraction)
        .fold(0.0, f64::max);
    assert!(
        airborne > 0.02,
        "the rough road lifts the wheel ({airborne})"
    );
}

/// The softening vehicle over bumps: the members that escape are flagged at the
/// reference's step (f64) or within 1 % of it (f32), with NaN metrics, and the others are
/// finite and agree with the reference.
fn road_flags_divergence_like_the_reference(backend: &dyn Backend, precision: Precision) {
    let heights = [0.02, 0.3, 0.01, 0.5, 0.015];
    let plan = bump_road_plan(&heights, &[5.0, 10.0, 20.0], precision);
    let big = |road: usize| [0.3, 0.5].contains(&heights[road]);
    let steps = road_divergence_like_the_reference(backend, &plan, precision, &big, |a| a / 100);
    assert_eq!(steps.len(), 6, "the two large bumps at every speed");
}

/// Runs `plan` on `backend` and on the reference: the members on roads that are `thrown`
/// diverge in both, at the reference's step (f64 exactly, f32 within `f32_steps` of it),
/// with NaN metrics; the others run on in both, every metric against the reference's.
/// Returns the reference's divergence steps.
fn road_divergence_like_the_reference(
    backend: &dyn Backend,
    plan: &RoadPlan,
    precision: Precision,
    thrown: &dyn Fn(usize) -> bool,
    f32_steps: fn(u64) -> u64,
) -> Vec<u64> {
    let reference = ReferenceBackend::new(None)
        .run_road(plan, &NoProgress)
        .unwrap();
    let got = backend.run_road(plan, &NoProgress).unwrap();
    let mut steps = Vec::new();
    for (i, (r, g)) in reference.outcomes.iter().zip(&got.outcomes).enumerate() {
        let thrown = thrown(plan.members[i].road);
        match (r.status, g.status) {
            (MemberStatus::Diverged { period: a }, MemberStatus::Diverged { period: b }) => {
                assert!(thrown, "{}: member {i} escaped on a low bump", got.backend);
                let allowed = if precision == Precision::F64 {
                    0
                } else {
                    f32_steps(a)
                };
                assert!(
                    a.abs_diff(b) <= allowed,
                    "{}: member {i} at step {b}, the reference {a}",
                    got.backend
                );
                assert!(metric_values(&g.metrics).iter().all(|v| v.is_nan()));
                steps.push(a);
            }
            (MemberStatus::Ok, MemberStatus::Ok) => {
                assert!(!thrown, "{}: member {i} ran on", got.backend);
                assert!(metric_values(&g.metrics).iter().all(|v| v.is_finite()));
            }
            (a, b) => panic!("{}: member {i} {b:?}, the reference {a:?}", got.backend),
        }
    }
    let (relative, samples) = match precision {
        Precision::F64 => (1e-11, 2.0),
        Precision::F32 => (2e-4, 40.0),
    };
    compare_road(plan, &reference, &got, relative, samples);
    steps
}

/// An excursion beyond the runaway limit that comes back: a linear vehicle (limit 1e6 m)
/// over a 2e6 m bump follows it past the limit; the bump behind it, the wheel comes back
/// and the body rings below the limit by the end of the step chunk in which it passed
/// (the CPU kernels test for divergence once a chunk while every lane runs; without the
/// chunk's maxima they miss it). Each such member is diverged at the reference's step
/// (f64 exactly) with NaN metrics, and the members on bumps of 1e5 m and 0 m, in the same
/// blocks, run on with the reference's metrics.
fn road_flags_an_excursion_that_returns_within_a_chunk(
    backend: &dyn Backend,
    precision: Precision,
) {
    let linear = VehicleParams {
        e_s: 0.0,
        e_t: 0.0,
        ..VehicleParams::default()
    };
    assert_eq!(linear.runaway_limit(), 1e6);
    let heights = [0.0, 1e5, 2e6, 0.0, 1e5];
    let plan = bump_road_plan_for(&linear, &heights, &[10.0, 20.0], 30.0, precision);
    assert!(
        plan.groups
            .iter()
            .all(|g| g.total_steps() > 2 * ROAD_SUM_CHUNK),
        "the runs span several chunks"
    );
    let thrown = |road: usize| heights[road] > 1e6;
    let steps = road_divergence_like_the_reference(backend, &plan, precision, &thrown, |_| 2);
    assert_eq!(steps.len(), 2, "the high bump at both speeds");
    // The wheel passes the limit on the bump, in the first chunk.
    assert!(steps.iter().all(|&a| a < ROAD_SUM_CHUNK), "{steps:?}");
}

/// A subset of a road plan's members, in reverse order, gives each member's outcome bit
/// for bit as in the whole plan: members are independent of their neighbours in blocks,
/// workgroups and batches.
fn road_independent_of_member_order(backend: &dyn Backend, precision: Precision) {
    // 30 roads in 32 columns: the subset leaves road 29 alone in its block, whose
    // vectors must still stay inside the columns.
    let plan = iso_road_plan(
        VehicleParams::default(),
        1024e-6,
        30,
        &[9.0, 21.0],
        precision,
    );
    let whole = backend.run_road(&plan, &NoProgress).unwrap();
    let mut part = plan.clone();
    part.members = plan.members.iter().rev().step_by(3).copied().collect();
    let got = backend.run_road(&part, &NoProgress).unwrap();
    let picked: Vec<usize> = (0..plan.members.len()).rev().step_by(3).collect();
    for (k, &i) in picked.iter().enumerate() {
        assert_eq!(
            whole.outcomes[i].status, got.outcomes[k].status,
            "member {i}"
        );
        let (a, b) = (
            metric_values(&whole.outcomes[i].metrics),
            metric_values(&got.outcomes[k].metrics),
        );
        assert_eq!(
            a.map(f64::to_bits),
            b.map(f64::to_bits),
            "{}: member {i} alone differs",
            got.backend
        );
    }
}

/// One test of the suite for the instance's engine (skipped where it is missing).
macro_rules! case {
    ($test:ident, $precision:expr) => {
        #[test]
        fn $test() {
            if let Some(b) = backend() {
                super::$test(b.as_ref(), $precision);
            }
        }
    };
}

/// The tests that need no other engine: every instance runs them, the reference too.
macro_rules! independent_cases {
    ($precision:expr) => {
        case!(agrees_with_the_linear_closed_form, $precision);
        case!(keeps_the_strobe_ring, $precision);
        case!(independent_of_chunking_and_batching, $precision);
        case!(tangents_leave_the_state_alone, $precision);
        case!(tangents_of_the_linear_model, $precision);
        case!(tangents_obey_liouville, $precision);
        case!(tangents_span_the_last_k_periods, $precision);
        case!(unilateral_equals_smooth_in_contact, $precision);
        case!(tangents_obey_liouville_with_lift_off, $precision);
        case!(road_independent_of_member_order, $precision);
    };
}

/// The suite for one engine and precision: `independent` instances get the tests that
/// need no other engine (the reference itself), full ones also those that compare with
/// the reference.
macro_rules! conformance {
    (independent $name:ident, $precision:expr, $make:expr) => {
        mod $name {
            use super::*;

            fn backend() -> Option<Box<dyn Backend>> {
                $make
            }

            independent_cases!($precision);
        }
    };
    ($name:ident, $precision:expr, $make:expr) => {
        mod $name {
            use super::*;

            fn backend() -> Option<Box<dyn Backend>> {
                $make
            }

            independent_cases!($precision);
            case!(agrees_with_the_reference, $precision);
            case!(flags_divergence_like_the_reference, $precision);
            case!(flags_an_excursion_that_returns_within_a_period, $precision);
            case!(extremes_of_members_diverging_in_the_window, $precision);
            case!(tangents_agree_with_the_reference, $precision);
            case!(unilateral_agrees_with_the_reference, $precision);
            case!(road_agrees_with_the_reference, $precision);
            case!(road_flags_divergence_like_the_reference, $precision);
            case!(
                road_flags_an_excursion_that_returns_within_a_chunk,
                $precision
            );
        }
    };
}

// The reference is compared with the single-member integrator instead (below).
conformance!(independent reference_f64, Precision::F64, reference());
conformance!(cpu_portable_f64, Precision::F64, cpu(Simd::Portable));
conformance!(cpu_portable_f32, Precision::F32, cpu(Simd::Portable));
conformance!(cpu_avx2_f64, Precision::F64, cpu(Simd::Avx2));
conformance!(cpu_avx2_f32, Precision::F32, cpu(Simd::Avx2));
conformance!(cpu_avx512_f64, Precision::F64, cpu(Simd::Avx512));
conformance!(cpu_avx512_f32, Precision::F32, cpu(Simd::Avx512));
conformance!(gpu_f64, Precision::F64, gpu(Precision::F64));
conformance!(gpu_f32, Precision::F32, gpu(Precision::F32));

#[test]
fn reference_matches_the_integrator() {
    reference_matches_the_single_member_integrator();
}

/// The reference flags divergence where the single-member integrator stops, with its last
/// good state.
#[test]
fn reference_divergence_matches_the_integrator() {
    let ens = softening_ensemble();
    let config = softening_config(Precision::F64, 36, 4);
    let r = ReferenceBackend::new(None)
        .run(&ens, &config, &NoProgress)
        .unwrap();
    let mut diverged = 0;
    for (i, m) in ens.members.iter().enumerate() {
        let table = ForcingTable::new(r.members[i].steps_per_period);
        let member = Rk4Member::new(&ens.vehicles[m.vehicle], &m.excitation, &table);
        let mut y = m.y0;
        let status = member.run(&mut y, 40, &mut ());
        assert_eq!(r.members[i].status, status, "member {i}");
        assert_eq!(r.members[i].final_state, y, "member {i}");
        diverged += usize::from(status != MemberStatus::Ok);
    }
    assert!(
        (20..ens.len() / 2).contains(&diverged),
        "{diverged} diverged"
    );
}
