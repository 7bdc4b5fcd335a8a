//! The reference integrators against independent high-accuracy data
//! (tests/data, made with scipy's DOP853 at rtol 1e-13; see tests/data/README.txt).

mod common;

use common::{max_rel_error, num, read_records, trajectory_case};
use qcar::analysis::{PeriodOptions, detect_period, transient_length};
use qcar::integrate::dimensionless::rk4_step_dimensionless;
use qcar::integrate::dop853::run_dop853;
use qcar::integrate::{Dop853Options, ForcingTable, Observer, Rk4Member, strobe_rk4};
use qcar::model::{Dimensionless, Excitation, State, VehicleParams};

/// Collects the state after every `every`-th step.
struct Sampler {
    every: u64,
    states: Vec<State>,
}

impl Observer for Sampler {
    fn step(&mut self, n: u64, y: &State, _phi: f64, _phid: f64) {
        if (n + 1).is_multiple_of(self.every) {
            self.states.push(*y);
        }
    }
}

/// Steps between the 0.01 s output times of trajectories.csv at `n` steps per period.
fn steps_per_output(f_hz: f64, n: u32) -> u64 {
    let s = 0.01 * f_hz * n as f64;
    assert!(
        (s - s.round()).abs() < 1e-9,
        "N = {n} does not hit the 0.01 s grid"
    );
    s.round() as u64
}

/// RK4 trajectory of a case at `n` steps per period, sampled at the reference times.
fn rk4_trajectory(case: &common::TrajectoryCase, y0: State, n: u32) -> Vec<State> {
    let exc = Excitation {
        phi0: case.phi0,
        f: case.f_hz,
    };
    let every = steps_per_output(case.f_hz, n);
    let t_end = *case.t.last().unwrap();
    let steps = (t_end / 0.01).round() as u64 * every;
    let periods = steps.div_ceil(n as u64);
    let table = ForcingTable::new(n);
    let member = Rk4Member::new(&VehicleParams::default(), &exc, &table);
    let mut sampler = Sampler {
        every,
        states: vec![y0],
    };
    let mut y = y0;
    member.run(&mut y, periods, &mut sampler);
    sampler.states.truncate(case.t.len());
    sampler.states
}

#[test]
fn rk4_converges_with_order_four_and_matches_reference() {
    for name in ["A", "B"] {
        let case = trajectory_case(name);
        let y0 = case.y[0];
        let errors: Vec<f64> = [500u32, 1000, 2000]
            .iter()
            .map(|&n| max_rel_error(&rk4_trajectory(&case, y0, n), &case.y))
            .collect();
        eprintln!("case {name}: max relative errors at N = 500, 1000, 2000: {errors:?}");
        for w in errors.windows(2) {
            let ratio = w[0] / w[1];
            assert!(
                (14.0..=18.0).contains(&ratio),
                "case {name}: error ratio {ratio} when N doubles (errors {errors:?})"
            );
        }
        assert!(
            errors[2] <= 1e-6,
            "case {name}: error {} at N = 2000",
            errors[2]
        );
    }
}

#[test]
fn dop853_matches_reference_trajectories() {
    for name in ["A", "B"] {
        let case = trajectory_case(name);
        let exc = Excitation {
            phi0: case.phi0,
            f: case.f_hz,
        };
        // Output grid: N = 500 steps per period, every `steps_per_output` steps.
        let n = 500;
        let every = steps_per_output(case.f_hz, n);
        let periods = (10.0 * case.f_hz).ceil() as u64;
        let mut sampler = Sampler {
            every,
            states: vec![case.y[0]],
        };
        let mut y = case.y[0];
        let opts = Dop853Options {
            rtol: 1e-12,
            atol: 1e-15,
        };
        run_dop853(
            &VehicleParams::default(),
            &exc,
            &mut y,
            n,
            every,
            periods,
            &opts,
            &mut sampler,
        )
        .expect("DOP853 runs");
        sampler.states.truncate(case.t.len());
        let err = max_rel_error(&sampler.states, &case.y);
        assert!(err <= 1e-9, "case {name}: DOP853 error {err}");
    }
}

#[test]
fn dimensionless_form_equals_si_form() {
    let params = VehicleParams::default();
    for name in ["A", "B"] {
        let case = trajectory_case(name);
        let exc = Excitation {
            phi0: case.phi0,
            f: case.f_hz,
        };
        let n = 1000;
        let si = rk4_trajectory(&case, case.y[0], n);
        let dimless = Dimensionless::from_si(&params, &exc).unwrap();
        let table = ForcingTable::new(n);
        let every = steps_per_output(case.f_hz, n);
        let mut y = dimless.state_to_dimensionless(&case.y[0]);
        let mut scaled = vec![case.y[0]];
        let mut step: u64 = 0;
        while scaled.len() < si.len() {
            y = rk4_step_dimensionless(&dimless, &y, (step % n as u64) as u32, &table);
            step += 1;
            if step.is_multiple_of(every) {
                scaled.push(dimless.state_to_si(&y));
            }
        }
        let err = max_rel_error(&scaled, &si);
        assert!(err <= 1e-10, "case {name}: dimensionless vs SI {err}");
        // And both are the physics: the rescaled run is as close to the reference as RK4 is.
        assert!(max_rel_error(&scaled, &case.y) <= 1e-5);
    }
}

fn strobe_reference() -> Vec<State> {
    read_records("strobe_1hz.csv")
        .iter()
        .map(|r| [num(&r[1]), num(&r[2]), num(&r[3]), num(&r[4])])
        .collect()
}

fn norm(y: &State) -> f64 {
    y.iter().map(|v| v * v).sum::<f64>().sqrt()
}

#[test]
fn strobe_at_1hz_matches_reference_period_one_transient_29() {
    let reference = strobe_reference();
    assert_eq!(reference.len(), 5001);
    let (points, status) = strobe_rk4(
        &VehicleParams::default(),
        &Excitation::case_study(),
        [0.0; 4],
        1000,
        5000,
    );
    assert_eq!(status, qcar::integrate::MemberStatus::Ok);
    assert_eq!(points.len(), reference.len());
    let last = points.last().unwrap();
    let want = reference.last().unwrap();
    let diff: State = std::array::from_fn(|c| last[c] - want[c]);
    let rel = norm(&diff) / norm(want);
    assert!(rel <= 1e-8, "final point differs by {rel}");
    for c in 0..4 {
        assert!(
            (last[c] - want[c]).abs() <= 1e-8 * want[c].abs(),
            "component {c}: {} vs {}",
            last[c],
            want[c]
        );
    }
    // Every point, transient included, follows the reference closely.
    let worst = points
        .iter()
        .zip(&reference)
        .map(|(a, b)| norm(&std::array::from_fn(|c| a[c] - b[c])) / norm(want))
        .fold(0.0, f64::max);
    assert!(worst <= 1e-7, "worst point differs by {worst}");

    let period = detect_period(&points, &PeriodOptions::default());
    assert_eq!(period, Some(1));
    let transient = transient_length(&points, 1, 1e-3).unwrap();
    assert!(
        (25..=35).contains(&transient),
        "transient {transient} periods"
    );
    // The reference itself gives the same transient under the same measure.
    assert_eq!(transient_length(&reference, 1, 1e-3), Some(transient));
}

#[test]
fn strobe_dop853_agrees_with_rk4() {
    // The two integrators are independent: their stroboscopic points agree to RK4's error.
    struct Strobe(Vec<State>);
    impl Observer for Strobe {
        fn period_end(&mut self, _k: u64, y: &State) {
            self.0.push(*y);
        }
    }
    let params = VehicleParams::default();
    let exc = Excitation::case_study();
    let mut s = Strobe(vec![]);
    let mut y = [0.0; 4];
    run_dop853(
        &params,
        &exc,
        &mut y,
        1000,
        1000,
        200,
        &Dop853Options::default(),
        &mut s,
    )
    .unwrap();
    let reference = strobe_reference();
    let want = reference[200];
    let rel = norm(&std::array::from_fn(|c| y[c] - want[c])) / norm(&want);
    assert!(rel <= 1e-10, "DOP853 strobe point 200 differs by {rel}");
}
