//! Unilateral tyre contact (docs/model.md, "Wheel lift-off") against independent checks:
//! the right-hand side equals the smooth one bit for bit while `F_t <= W` and feels only
//! `W` beyond it; its piecewise Jacobian is the finite-difference one on each side; RK4
//! trajectories converge to a DOP853 integration that locates every switch (so its
//! accuracy does not suffer from the kink), and RK4's order when `N` doubles drops from
//! four to two at the kinks (reported and checked). The engines'
//! agreement is in the conformance suite (tests/conformance.rs).

use qcar::integrate::dop853::run_dop853;
use qcar::integrate::{Dop853Options, ForcingTable, Observer, Rk4Member};
use qcar::model::seeded::{splitmix64, unit};
use qcar::model::{
    Coefficients, Contact, Excitation, State, VehicleParams, ground_sensitivity_of, jacobian_of,
};

fn unilateral() -> VehicleParams {
    VehicleParams {
        contact: Contact::Unilateral,
        ..VehicleParams::default()
    }
}

/// Random states and ground inputs on the scale of the wheel-hop band at the paper's
/// amplitude (|x| to 0.1 m, |v| to 5 m/s, |phi| to 0.1 m, |phid| to 8 m/s).
fn samples(n: usize) -> Vec<(State, f64, f64)> {
    let mut key = 0x5eed_u64;
    let mut next = |scale: f64| {
        key = key.wrapping_add(1);
        scale * (2.0 * unit(splitmix64(key)) - 1.0)
    };
    (0..n)
        .map(|_| {
            (
                [next(0.1), next(5.0), next(0.1), next(5.0)],
                next(0.1),
                next(8.0),
            )
        })
        .collect()
}

#[test]
fn unilateral_right_hand_side_is_smooth_in_contact_and_clamped_beyond() {
    let smooth = Coefficients::from(&VehicleParams::default());
    let one_sided = Coefficients::from(&unilateral());
    let w = unilateral().wheel_load();
    assert!((w - 410.0 * 9.81).abs() < 1e-9, "{w}");
    let (mut in_contact, mut airborne) = (0, 0);
    for (y, phi, phid) in samples(20000) {
        let a = smooth.forces(&y, phi, phid);
        let b = one_sided.forces(&y, phi, phid);
        assert_eq!(a.contact_lost, b.contact_lost);
        assert_eq!(a.contact_lost, a.tyre_force > w);
        if !a.contact_lost {
            in_contact += 1;
            assert_eq!(
                smooth.derivative(&y, phi, phid).map(f64::to_bits),
                one_sided.derivative(&y, phi, phid).map(f64::to_bits),
                "{y:?}"
            );
            assert_eq!(a.tyre_force.to_bits(), b.tyre_force.to_bits());
        } else {
            airborne += 1;
            // The wheel feels the suspension and the wheel load only.
            assert_eq!(b.tyre_force, w);
            let want = (b.suspension_force - w) / 10.0;
            assert!((b.wheel_acc - want).abs() <= 1e-12 * want.abs().max(1.0));
            assert_eq!(a.body_acc.to_bits(), b.body_acc.to_bits());
        }
    }
    assert!(
        in_contact > 2000 && airborne > 2000,
        "{in_contact} {airborne}"
    );
}

#[test]
fn piecewise_jacobian_is_the_finite_difference_one_on_each_side() {
    let c = Coefficients::from(&unilateral());
    let mut checked = [0, 0];
    for (y, phi, phid) in samples(2000) {
        let lost = c.forces(&y, phi, phid).contact_lost;
        let j = jacobian_of(&c, &y, phi, phid);
        for col in 0..4 {
            let h = 1e-7 * y[col].abs().max(1e-3);
            let (mut up, mut down) = (y, y);
            up[col] += h;
            down[col] -= h;
            // Only where both probes stay on the state's side of the switch.
            if c.forces(&up, phi, phid).contact_lost != lost
                || c.forces(&down, phi, phid).contact_lost != lost
            {
                continue;
            }
            let (fu, fd) = (c.derivative(&up, phi, phid), c.derivative(&down, phi, phid));
            for row in 0..4 {
                let fd_entry = (fu[row] - fd[row]) / (2.0 * h);
                let scale = j[row].iter().fold(1.0f64, |m, v| m.max(v.abs()));
                assert!(
                    (fd_entry - j[row][col]).abs() <= 1e-6 * scale,
                    "J[{row}][{col}] = {} vs {fd_entry} (airborne {lost})",
                    j[row][col]
                );
            }
        }
        checked[usize::from(lost)] += 1;
    }
    // Airborne, the wheel row has no tyre terms.
    assert!(checked[0] > 100 && checked[1] > 100, "{checked:?}");
}

/// The derivatives of the rates by the ground input (what the continuation's exact
/// parameter derivatives add to the tangent steps): the finite-difference ones on each
/// side of the switch; only the wheel's acceleration sees the ground.
#[test]
fn ground_sensitivity_is_the_finite_difference_one_on_each_side() {
    let c = Coefficients::from(&unilateral());
    let mut checked = [0, 0];
    for (y, phi, phid) in samples(2000) {
        let lost = c.forces(&y, phi, phid).contact_lost;
        let sensitivity = ground_sensitivity_of(&c, &y, phi, phid);
        let mut each_side = true;
        for (k, exact) in [sensitivity.0, sensitivity.1].into_iter().enumerate() {
            let base = if k == 0 { phi } else { phid };
            let h = 1e-7 * base.abs().max(1e-3);
            let at = |g: f64| {
                let (p, pd) = if k == 0 { (g, phid) } else { (phi, g) };
                (c.forces(&y, p, pd).contact_lost, c.derivative(&y, p, pd))
            };
            let ((lu, fu), (ld, fd)) = (at(base + h), at(base - h));
            if lu != lost || ld != lost {
                each_side = false;
                continue;
            }
            for row in 0..4 {
                let fd_entry = (fu[row] - fd[row]) / (2.0 * h);
                let want = if row == 3 { exact } else { 0.0 };
                let scale = jacobian_of(&c, &y, phi, phid)[3]
                    .iter()
                    .fold(1.0f64, |m, v| m.max(v.abs()));
                assert!(
                    (fd_entry - want).abs() <= 1e-6 * scale,
                    "d rate[{row}] / d ground[{k}] = {want} vs {fd_entry} (airborne {lost})"
                );
            }
        }
        if each_side {
            checked[usize::from(lost)] += 1;
        }
    }
    assert!(checked[0] > 100 && checked[1] > 100, "{checked:?}");
}

/// The state at every period end.
struct Ends(Vec<State>);

impl Observer for Ends {
    fn period_end(&mut self, _k: u64, y: &State) {
        self.0.push(*y);
    }
}

/// Largest difference over the period ends, relative to the largest |x| (displacements)
/// and 2 pi f times it (velocities).
fn distance(a: &[State], b: &[State], f: f64) -> f64 {
    let x = a
        .iter()
        .flat_map(|y| [y[0].abs(), y[2].abs()])
        .fold(1e-300, f64::max);
    let scale = [
        x,
        std::f64::consts::TAU * f * x,
        x,
        std::f64::consts::TAU * f * x,
    ];
    a.iter()
        .zip(b)
        .flat_map(|(p, q)| (0..4).map(move |c| (p[c] - q[c]).abs() / scale[c]))
        .fold(0.0, f64::max)
}

/// The period ends of `periods` periods from rest, DOP853 with switches located.
fn dop853_ends(v: &VehicleParams, exc: &Excitation, periods: u64, rtol: f64) -> Vec<State> {
    let mut ends = Ends(Vec::new());
    let mut y = [0.0; 4];
    let opts = Dop853Options { rtol, atol: 1e-15 };
    run_dop853(v, exc, &mut y, 4096, 4096, periods, &opts, &mut ends).expect("DOP853 runs");
    ends.0
}

fn rk4_ends(v: &VehicleParams, exc: &Excitation, periods: u64, n: u32) -> Vec<State> {
    let table = ForcingTable::new(n);
    let member = Rk4Member::new(v, exc, &table);
    let mut ends = Ends(Vec::new());
    let mut y = [0.0; 4];
    member.run(&mut y, periods, &mut ends);
    ends.0
}

/// Lift-off at the paper's amplitude in the wheel-hop band (12 Hz, 0.05 m: airborne about
/// a third of each period), 12 periods from rest: RK4 converges to the event-located
/// DOP853 trajectory, with the order when `N` doubles reported. At a switch the
/// velocity's slope jumps (y'' is discontinuous), and RK4's quadrature of a step that
/// straddles it is only exact for the linear part: its local error is O(h^2) instead of
/// O(h^5), so with two switches a period the global order falls from four to two (the
/// fitted slope over N = 256..4096; single doublings scatter with where the switches fall
/// within a step). An integrator that stepped across the switches would lose order the
/// same way, which is why the DOP853 locates them (its own accuracy: 1e-12 and 1e-10
/// relative tolerances agree to 1e-8 of the scale).
#[test]
fn rk4_converges_to_event_located_dop853_with_the_order_falling_at_the_kinks() {
    let exc = Excitation {
        phi0: 0.05,
        f: 12.0,
    };
    let periods = 12;
    let v = unilateral();
    let reference = dop853_ends(&v, &exc, periods, 1e-12);
    let coarse_reference = dop853_ends(&v, &exc, periods, 1e-10);
    let own = distance(&reference, &coarse_reference, exc.f);
    eprintln!("DOP853 at rtol 1e-12 vs 1e-10: {own:e}");
    assert!(own <= 1e-8, "{own:e}");
    // The smooth model's run for comparison: RK4's full order four.
    let smooth = VehicleParams::default();
    let smooth_reference = dop853_ends(&smooth, &exc, periods, 1e-12);
    let ns = [256u32, 512, 1024, 2048, 4096];
    let errors = |v: &VehicleParams, r: &[State]| -> Vec<f64> {
        ns.iter()
            .map(|&n| distance(r, &rk4_ends(v, &exc, periods, n), exc.f))
            .collect()
    };
    let lifted = errors(&v, &reference);
    let smooth_errors = errors(&smooth, &smooth_reference);
    let orders = |e: &[f64]| -> Vec<f64> { e.windows(2).map(|w| (w[0] / w[1]).log2()).collect() };
    eprintln!("N = {ns:?}");
    let sci = |e: &[f64]| e.iter().map(|v| format!("{v:.3e}")).collect::<Vec<_>>();
    eprintln!(
        "unilateral: errors {:?}, orders {:.2?}",
        sci(&lifted),
        orders(&lifted)
    );
    eprintln!(
        "smooth:     errors {:?}, orders {:.2?}",
        sci(&smooth_errors),
        orders(&smooth_errors)
    );
    // Converges, to 1e-6 of the scale at N = 4096.
    assert!(lifted[4] <= 1e-6, "{lifted:?}");
    for w in lifted.windows(2) {
        assert!(w[1] < w[0], "{lifted:?}");
    }
    // The smooth run keeps order four; the unilateral one falls to two: the least-squares
    // slope of log error against log N.
    let slope = |e: &[f64]| {
        let xs: Vec<f64> = ns.iter().map(|&n| (n as f64).log2()).collect();
        let ys: Vec<f64> = e.iter().map(|v| v.log2()).collect();
        let (mx, my) = (xs.iter().sum::<f64>() / 5.0, ys.iter().sum::<f64>() / 5.0);
        let sxy: f64 = xs.iter().zip(&ys).map(|(x, y)| (x - mx) * (y - my)).sum();
        let sxx: f64 = xs.iter().map(|x| (x - mx) * (x - mx)).sum();
        -sxy / sxx
    };
    let (lifted_order, smooth_order) = (slope(&lifted), slope(&smooth_errors));
    eprintln!("fitted order: unilateral {lifted_order:.2}, smooth {smooth_order:.2}");
    assert!((3.7..=4.4).contains(&smooth_order), "{smooth_order}");
    assert!((1.4..=2.6).contains(&lifted_order), "{lifted_order}");
    // And the airborne stretches are real: the wheel leaves the road in every period.
    let table = ForcingTable::new(1024);
    let member = Rk4Member::new(&v, &exc, &table);
    let c = Coefficients::from(&v);
    struct Airborne<'a> {
        c: &'a Coefficients,
        lost: u64,
        steps: u64,
    }
    impl Observer for Airborne<'_> {
        fn step(&mut self, _n: u64, y: &State, phi: f64, phid: f64) {
            self.steps += 1;
            self.lost += u64::from(self.c.forces(y, phi, phid).contact_lost);
        }
    }
    let mut seen = Airborne {
        c: &c,
        lost: 0,
        steps: 0,
    };
    let mut y = reference[periods as usize - 2];
    member.run(&mut y, 1, &mut seen);
    let share = seen.lost as f64 / seen.steps as f64;
    eprintln!("airborne share of the last period: {share:.3}");
    assert!(share > 0.1 && share < 0.6, "{share}");
}

/// The in-kernel airborne share against the event-located DOP853: at 10, 12 and 16 Hz
/// (0.05 m) the CPU backend's `contact_lost_fraction` over 4 settled periods (default
/// steps) equals the share of 4096 DOP853 samples per period with `F_t > W` over the same
/// periods, within two RK4 steps per switch (two switches a period).
#[test]
fn airborne_share_matches_the_event_located_dop853() {
    use qcar::backend::{Backend, CpuBackend, NoProgress};
    use qcar::ensemble::{Ensemble, RunConfig};
    let v = unilateral();
    let c = Coefficients::from(&v);
    let frequencies = [10.0, 12.0, 16.0];
    let mut ens = Ensemble::new(v);
    for &f in &frequencies {
        ens.push(Excitation { phi0: 0.05, f }, [0.0; 4]);
    }
    let (transient, record) = (60u64, 4u64);
    let config = RunConfig {
        transient_periods: transient,
        record_periods: record,
        strobe_keep: 2,
        ..RunConfig::default()
    };
    let r = CpuBackend::new(Some(1))
        .run(&ens, &config, &NoProgress)
        .unwrap();
    struct Share<'a> {
        c: &'a Coefficients,
        from: u64,
        lost: u64,
        seen: u64,
    }
    impl Observer for Share<'_> {
        fn step(&mut self, n: u64, y: &State, phi: f64, phid: f64) {
            if n + 1 > self.from {
                self.seen += 1;
                self.lost += u64::from(self.c.forces(y, phi, phid).contact_lost);
            }
        }
    }
    for (i, &f) in frequencies.iter().enumerate() {
        let exc = Excitation { phi0: 0.05, f };
        let samples = 4096u32;
        let mut share = Share {
            c: &c,
            from: transient * samples as u64,
            lost: 0,
            seen: 0,
        };
        let mut y = [0.0; 4];
        let opts = Dop853Options {
            rtol: 1e-11,
            atol: 1e-14,
        };
        run_dop853(
            &v,
            &exc,
            &mut y,
            samples,
            1,
            transient + record,
            &opts,
            &mut share,
        )
        .expect("DOP853 runs");
        let exact = share.lost as f64 / share.seen as f64;
        let kernel = r.contact_lost_fraction(i);
        let n = r.members[i].steps_per_period as f64;
        eprintln!("{f} Hz: airborne {kernel:.5} (RK4, N = {n}) vs {exact:.5} (DOP853)");
        assert!(exact > 0.1, "{f} Hz: {exact}");
        assert!(
            (kernel - exact).abs() <= 4.0 / n,
            "{f} Hz: {kernel} vs {exact}"
        );
    }
}

/// The peak over one settled period of the free tyre force over the wheel load, minus
/// one, by DOP853 (switches located) from `y0`: `settle` periods first, then 16384 samples
/// of the last period, the peak read off the parabola through the largest and its
/// neighbours.
fn dop853_lift_off_margin(v: &VehicleParams, exc: &Excitation, y0: State, settle: u64) -> f64 {
    struct Samples<'a> {
        c: &'a Coefficients,
        from: u64,
        forces: Vec<f64>,
    }
    impl Observer for Samples<'_> {
        fn step(&mut self, n: u64, y: &State, phi: f64, phid: f64) {
            if n + 1 > self.from {
                self.forces.push(self.c.free_tyre_force(y, phi, phid));
            }
        }
    }
    let c = Coefficients::from(v);
    let n = 16384u32;
    let mut seen = Samples {
        c: &c,
        from: settle * n as u64,
        forces: Vec::new(),
    };
    let mut y = y0;
    let opts = Dop853Options {
        rtol: 1e-12,
        atol: 1e-15,
    };
    run_dop853(v, exc, &mut y, n, 1, settle + 1, &opts, &mut seen).expect("DOP853 runs");
    let f = &seen.forces;
    let i = (0..f.len())
        .max_by(|&a, &b| f[a].total_cmp(&f[b]))
        .expect("samples");
    let (l, m, r) = (f[(i + f.len() - 1) % f.len()], f[i], f[(i + 1) % f.len()]);
    let peak = m - (r - l) * (r - l) / (8.0 * (l - 2.0 * m + r));
    peak / c.wheel_load - 1.0
}

/// Where the orbit starts and stops leaving the road (the `contact` events of a
/// continuation with unilateral contact, the paper's vehicle at 0.05 m): a DOP853 orbit
/// (switches located, 16384 samples a period) keeps its tyre force below the wheel load
/// on one side of each event and exceeds it on the other, 1e-5 of the frequency away (a
/// hundred times the events' printed error estimates), and the frequency where its peak
/// reaches the wheel load (interpolated) lies within each event's error estimate. The
/// estimates also bound the errors against a run at 8 times the finest steps.
#[test]
fn contact_events_are_where_the_orbit_starts_and_stops_leaving_the_road() {
    use qcar::studies::continuation::{ContinuationSpec, EventKind, Parameter, continue_branch};
    let v = unilateral();
    let spec = ContinuationSpec {
        vehicle: v,
        parameter: Parameter::Frequency { phi0: 0.05 },
        range: (5.0, 20.0),
        ..ContinuationSpec::default()
    };
    let branch = continue_branch(&spec).expect("the branch continues");
    let contacts: Vec<_> = branch
        .events
        .iter()
        .filter(|e| e.kind == EventKind::Contact)
        .collect();
    let at: Vec<f64> = contacts.iter().map(|e| e.value()).collect();
    eprintln!("contact events at {at:?} Hz");
    assert_eq!(contacts.len(), 2, "{at:?}");
    // Lift-off begins in the wheel-hop band and ends above it (as the sweep's grid says:
    // airborne between 9.7716 and 17.8180 Hz on 61 points from 5 to 20 Hz).
    assert!(at[0] > 9.5 && at[0] < 9.78, "{at:?}");
    assert!(at[1] > 17.8 && at[1] < 18.5, "{at:?}");
    for (e, leaves_going_up) in contacts.iter().zip([true, false]) {
        let error = e.error_estimate().expect("the refinement converged");
        assert!(error < 1e-6 * e.value(), "{error:e}");
        let f = e.value();
        let margin = |f: f64| {
            let exc = Excitation { phi0: 0.05, f };
            dop853_lift_off_margin(&v, &exc, e.point.fixed_point, 30)
        };
        let (below, here, above) = (
            margin(f * (1.0 - 1e-5)),
            margin(f),
            margin(f * (1.0 + 1e-5)),
        );
        eprintln!("f = {f:.9} Hz: DOP853 margins {below:.3e}, {here:.3e}, {above:.3e}");
        if leaves_going_up {
            assert!(below < 0.0 && above > 0.0, "{below:e} {above:e}");
        } else {
            assert!(below > 0.0 && above < 0.0, "{below:e} {above:e}");
        }
        // The DOP853 orbit grazes where its margin, linear over +-1e-5 f, is zero.
        let grazes_at = f - here / (above - below) * 2e-5 * f;
        eprintln!(
            "DOP853 grazes at {grazes_at:.9} Hz: off by {:.2e}, estimate {error:.2e}",
            (grazes_at - f).abs()
        );
        assert!((grazes_at - f).abs() <= error, "{grazes_at} vs {f}");
    }
    // Against 8 times the finest steps: each within its estimate.
    let n = contacts
        .iter()
        .map(|e| e.point.steps_per_period)
        .max()
        .expect("two events");
    let fine = continue_branch(&ContinuationSpec {
        steps_per_period: Some(8 * n),
        ..spec
    })
    .expect("the fine branch continues");
    let fine_at: Vec<f64> = fine
        .events
        .iter()
        .filter(|e| e.kind == EventKind::Contact)
        .map(|e| e.value())
        .collect();
    assert_eq!(fine_at.len(), 2, "{fine_at:?}");
    for (e, f8) in contacts.iter().zip(&fine_at) {
        let error = e.error_estimate().expect("converged");
        eprintln!(
            "{} Hz against {f8} Hz at 8N: off by {:.2e}, estimate {error:.2e}",
            e.value(),
            (e.value() - f8).abs()
        );
        assert!((e.value() - f8).abs() <= error, "{} vs {f8}", e.value());
    }
}

/// A sweep jump whose interval holds the point where the orbit starts to leave the road,
/// and no other event of its branch, is explained by that contact event. No sweep of the
/// paper's vehicle jumps there (the branch stays stable through it), so the jump is made
/// up from the sweep's own states on either side of the event: the decision is what is
/// tested, not that such jumps occur.
#[test]
fn a_jump_across_the_lift_off_point_names_the_contact_event() {
    use qcar::analysis::attractors::Kind;
    use qcar::backend::{CpuBackend, NoProgress};
    use qcar::studies::continuation::EventKind;
    use qcar::studies::explain::{Explanation, explain};
    use qcar::studies::sweep::{Direction, Jump, SweepSpec, run_sweep};
    use qcar::studies::{AttractorMapper, IcBox, IcMode};
    let v = unilateral();
    let frequencies: Vec<f64> = (0..7).map(|i| 9.4 + 0.1 * i as f64).collect();
    let spec = SweepSpec {
        vehicle: v,
        frequencies: frequencies.clone(),
        amplitudes: vec![0.05],
        directions: vec![Direction::Up],
        multistart: 0,
        ic_mode: IcMode::Random { seed: 1 },
        ic_box: IcBox::default(),
        mapper: AttractorMapper::default(),
    };
    let result = run_sweep(&CpuBackend::new(Some(1)), &spec, &NoProgress).expect("sweeps");
    // 9.7 -> 9.8 Hz straddles the lift-off point (9.7505 Hz).
    let state = |f: f64| {
        result
            .points
            .iter()
            .find(|p| (p.f - f).abs() < 1e-9)
            .expect("a sweep point")
    };
    let (a, b) = (state(frequencies[3]), state(frequencies[4]));
    assert_eq!(a.steady.features.kind, Kind::Periodic(1));
    let jump = Jump {
        phi0: 0.05,
        direction: Direction::Up,
        f_from: a.f,
        f_to: b.f,
        amp_x1_before: a.steady.features.amplitudes()[0],
        amp_x1_after: b.steady.features.amplitudes()[0],
        attractor_after: Some(b.steady.features.kind),
    };
    let explained = explain(&spec, &jump, &a.steady).expect("explains");
    match explained.explanation {
        Explanation::Event(e) => {
            assert_eq!(e.kind, EventKind::Contact);
            assert_eq!(e.leaves_road, Some(true));
            assert!((e.f - 9.7505).abs() < 1e-3, "{}", e.f);
        }
        other => panic!("not the contact event: {other:?}"),
    }
}
