//! What only the CPU backends have: thread counts, and the calibration by which `auto`
//! chooses between a GPU and the CPU. The properties every engine shares are in
//! tests/conformance.rs.

mod common;

use std::time::Duration;

use common::result_bits as bits;

use qcar::backend::calibrate::{CALIBRATION_MEMBERS, calibration_rate, fastest};
use qcar::backend::{Backend, CpuBackend, NoProgress, Progress, ReferenceBackend};
use qcar::ensemble::{
    Capabilities, Ensemble, EnsembleResult, Plan, Precision, RunConfig, Spare, Tangents,
};
use qcar::integrate::MemberStatus;
use qcar::model::{Excitation, VehicleParams};

#[test]
fn threads_do_not_change_results() {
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
    // Blocks (and members, on the reference) are independent: the thread count changes
    // nothing, bit for bit, NaN extremes of members diverged before the window included.
    for precision in [Precision::F64, Precision::F32] {
        let config = RunConfig {
            precision,
            ..config
        };
        let one = CpuBackend::new(Some(1))
            .run(&ens, &config, &NoProgress)
            .unwrap();
        let two = CpuBackend::new(Some(2))
            .run(&ens, &config, &NoProgress)
            .unwrap();
        let three = CpuBackend::new(Some(3))
            .run(&ens, &config, &NoProgress)
            .unwrap();
        for i in 0..ens.len() {
            assert!(
                bits(&one, i) == bits(&two, i),
                "member {i} depends on the thread count"
            );
            assert!(
                bits(&one, i) == bits(&three, i),
                "member {i} depends on the thread count"
            );
        }
        assert!(
            one.members
                .iter()
                .any(|m| m.status != qcar::integrate::MemberStatus::Ok),
            "the softening case diverges somewhere"
        );
    }
    let a = ReferenceBackend::new(Some(1))
        .run(&ens, &config, &NoProgress)
        .unwrap();
    let b = ReferenceBackend::new(Some(2))
        .run(&ens, &config, &NoProgress)
        .unwrap();
    for i in 0..ens.len() {
        assert!(bits(&a, i) == bits(&b, i), "reference member {i}");
    }
}

/// Results written into a kept result's storage ([`Spare`]) are those of a fresh run, bit
/// for bit, whatever the kept run was (more members, more slots, tangents, diverged
/// members with stale points behind their kept ones), and the storage is really reused.
#[test]
fn a_spare_changes_no_result_and_is_reused() {
    let soft = VehicleParams {
        e_s: -1000.0,
        ..VehicleParams::default()
    };
    let ens = |members: usize, phase: f64| {
        let mut e = Ensemble::new(soft);
        for i in 0..members {
            e.push(
                Excitation {
                    phi0: 0.05 + 1.45 * (i / 20) as f64 / 14.0,
                    f: 0.3 + 1.7 * ((i as f64 + phase) % 20.0) / 19.0,
                },
                [0.0; 4],
            );
        }
        e
    };
    let big = RunConfig {
        transient_periods: 4,
        record_periods: 6,
        strobe_keep: 8,
        tangents: Tangents {
            monodromy: true,
            monodromy_periods: 2,
            lyapunov: true,
        },
        ..RunConfig::default()
    };
    let cpu = CpuBackend::new(Some(2));
    for precision in [Precision::F64, Precision::F32] {
        for (members, config) in [
            (200, RunConfig::default()),
            (
                250,
                RunConfig {
                    strobe_keep: 3,
                    transient_periods: 7,
                    ..big
                },
            ),
        ] {
            let config = RunConfig {
                precision,
                ..config
            };
            let mut spare = Spare::default();
            let kept = cpu.run(&ens(300, 0.0), &RunConfig { precision, ..big }, &NoProgress);
            let kept = kept.unwrap();
            let storage = kept.members.as_ptr();
            assert!(kept.members.iter().any(|m| m.status != MemberStatus::Ok));
            spare.keep(kept);
            assert!(spare.bytes() >= 300 * std::mem::size_of::<qcar::ensemble::MemberOutcome>());
            let e = ens(members, 0.5);
            let reused = cpu
                .run_reusing(&e, &config, &NoProgress, &mut spare)
                .unwrap();
            assert_eq!(spare.bytes(), 0, "the run took the spare's storage");
            let fresh = cpu.run(&e, &config, &NoProgress).unwrap();
            assert_eq!(
                reused.members.as_ptr(),
                storage,
                "the kept storage is reused"
            );
            assert_eq!(reused.len(), fresh.len());
            for i in 0..fresh.len() {
                assert!(bits(&reused, i) == bits(&fresh, i), "member {i}");
                assert_eq!(reused.members[i].status, fresh.members[i].status);
                assert_eq!(reused.members[i].strobe_len, fresh.members[i].strobe_len);
                assert_eq!(
                    reused.monodromy(i).map(|m| m.map(|r| r.map(f64::to_bits))),
                    fresh.monodromy(i).map(|m| m.map(|r| r.map(f64::to_bits)))
                );
                assert_eq!(
                    reused.lyapunov(i).map(f64::to_bits),
                    fresh.lyapunov(i).map(f64::to_bits)
                );
            }
        }
    }
}

/// An engine that cannot reuse a spare releases it, so a caller that keeps every result
/// holds one set of buffers, not two; its results are those of a plain run.
#[test]
fn an_engine_without_reuse_releases_the_spare() {
    let e = qcar::backend::calibrate::workload(40, 0.05);
    let config = RunConfig::default();
    let mut spare = Spare::default();
    spare.keep(
        CpuBackend::new(Some(1))
            .run(&e, &config, &NoProgress)
            .unwrap(),
    );
    assert!(spare.bytes() > 0);
    let reference = ReferenceBackend::new(Some(1));
    let reused = reference
        .run_reusing(&e, &config, &NoProgress, &mut spare)
        .unwrap();
    assert_eq!(spare.bytes(), 0);
    let plain = reference.run(&e, &config, &NoProgress).unwrap();
    for i in 0..e.len() {
        assert!(bits(&reused, i) == bits(&plain, i), "member {i}");
    }
}

/// A backend that runs the CPU backend and then sleeps: its speed is known by
/// construction.
struct Slowed {
    inner: CpuBackend,
    sleep: Duration,
}

impl Backend for Slowed {
    fn describe(&self) -> String {
        format!("{} slowed by {:?}", self.inner.describe(), self.sleep)
    }

    fn capabilities(&self) -> Capabilities {
        self.inner.capabilities()
    }

    fn run_plan(&self, plan: &Plan<'_>, progress: &dyn Progress) -> qcar::Result<EnsembleResult> {
        let r = self.inner.run_plan(plan, progress)?;
        std::thread::sleep(self.sleep);
        Ok(r)
    }

    fn run_road(
        &self,
        plan: &qcar::ensemble::road::RoadPlan,
        progress: &dyn Progress,
    ) -> qcar::Result<qcar::ensemble::road::RoadRun> {
        let r = self.inner.run_road(plan, progress)?;
        std::thread::sleep(self.sleep);
        Ok(r)
    }
}

/// `auto` picks between a hardware GPU and the CPU backend by a calibration run; here
/// the same code measures two engines whose order is known: one takes at least 0.3 s a
/// run, so its rate cannot exceed the calibration's work over 0.3 s.
#[test]
fn calibration_measures_and_picks_the_faster_engine() {
    let fast = CpuBackend::new(None);
    let slow = Slowed {
        inner: CpuBackend::new(None),
        sleep: Duration::from_millis(300),
    };
    for precision in [Precision::F32, Precision::F64] {
        let (best, rates) = fastest(&[&slow, &fast], precision).unwrap();
        eprintln!("{precision:?}: rates {rates:?}");
        assert_eq!(best, 1, "{rates:?}");
        // 32768 members x 256 steps x 2 periods in at least 0.3 s.
        let bound = CALIBRATION_MEMBERS as f64 * 256.0 * 2.0 / 0.3;
        assert!(rates[0] <= bound, "{rates:?}");
        assert!(rates[1] > rates[0]);
        assert!(calibration_rate(&slow, precision).unwrap() <= bound);
    }
}
