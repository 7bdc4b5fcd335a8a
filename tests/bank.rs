//! The studies agree on vehicles nobody tuned for: a seeded bank of random vehicles over
//! realistic ranges and beyond (masses 200-500 and 10-60 kg, stiffnesses 1e4-5e4 and
//! 1e5-3e5 N/m, damping ratios 0.05-0.5, cubic terms from none to strongly hardening),
//! each at a ground amplitude drawn from 0.03-0.3 m. On each:
//! - the branches of `continue --from-attractors` (from rest and through every periodic
//!   attractor a multistart finds at three frequencies);
//! - at the middle of every stable stretch of every branch, an independent multistart
//!   (other initial conditions) must find that orbit;
//! - every periodic attractor that multistart finds must lie on a branch;
//! - every jump of an up and a down sweep must name an event inside its interval (widened
//!   by a grid step each side) or say why not.
//!
//! The counts are printed (`cargo test --test bank -- --nocapture`). What the bank asserts
//! is what the tools promise: nothing is claimed that is not so, and what they cannot
//! place is said. The rates are asserted against floors that leave room for small basins
//! a finite multistart misses (each missed orbit is printed).

use qcar::analysis::attractors::Kind;
use qcar::backend::{CpuBackend, NoProgress};
use qcar::ensemble::{Ensemble, Member};
use qcar::model::{Excitation, VehicleParams, linear};
use qcar::studies::continuation::{
    AttractorSearch, Branch, ContinuationSpec, Parameter, continue_attractors, lies_on,
};
use qcar::studies::explain::{Explanation, explain_jumps, widened_interval};
use qcar::studies::orbit::{OrbitSpec, find_orbit};
use qcar::studies::sweep::{Direction, SweepSpec, run_sweep};
use qcar::studies::{AttractorMapper, IcBox, IcMode, initial_condition};

/// Vehicles in the bank.
const VEHICLES: u64 = 20;

/// A small, fixed generator (splitmix64): the bank is the same on every machine.
struct Draw(u64);

impl Draw {
    fn next(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
    }

    fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.next()
    }

    fn log_uniform(&mut self, lo: f64, hi: f64) -> f64 {
        (lo.ln() + (hi.ln() - lo.ln()) * self.next()).exp()
    }
}

/// Vehicle `i` of the bank and its ground amplitude, m.
fn vehicle(i: u64) -> (VehicleParams, f64) {
    let mut d = Draw(0x5eed_0000 + i);
    let m_body = d.uniform(200.0, 500.0);
    let m_wheel = d.uniform(10.0, 60.0);
    let k_s = d.uniform(1e4, 5e4);
    let k_t = d.uniform(1e5, 3e5);
    let zeta_s = d.uniform(0.05, 0.5);
    let zeta_t = d.uniform(0.05, 0.5);
    // Cubic terms as the deflection where the cubic force equals the linear one: 0.05 m
    // is strongly hardening for the suspension, 0.01 m for the tyre; one in five linear.
    let cubic = |d: &mut Draw, k: f64, lo: f64, hi: f64| {
        if d.next() < 0.2 {
            0.0
        } else {
            k / d.log_uniform(lo, hi).powi(2)
        }
    };
    let e_s = cubic(&mut d, k_s, 0.05, 1.0);
    let e_t = cubic(&mut d, k_t, 0.01, 0.2);
    let phi0 = d.log_uniform(0.03, 0.3);
    let v = VehicleParams {
        m_body,
        m_wheel,
        k_s,
        b_s: 2.0 * zeta_s * (k_s * m_body).sqrt(),
        e_s,
        k_t,
        b_t: 2.0 * zeta_t * (k_t * m_wheel).sqrt(),
        e_t,
        ..VehicleParams::default()
    };
    (v, phi0)
}

/// The frequency range of a vehicle: from half its lower linear mode to one and a half
/// times its upper one, Hz.
fn range_of(v: &VehicleParams) -> (f64, f64) {
    let modes = linear::modes(v).expect("the bank's vehicles are valid");
    let fs: Vec<f64> = modes.iter().map(|m| m.f_undamped_hz).collect();
    let lo = fs.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = fs.iter().copied().fold(0.0, f64::max);
    (0.5 * lo, 1.5 * hi)
}

fn log_spaced(lo: f64, hi: f64, n: usize) -> Vec<f64> {
    (0..n)
        .map(|i| lo * (hi / lo).powf(i as f64 / (n - 1) as f64))
        .collect()
}

#[derive(Default, Debug)]
struct Counts {
    branches: usize,
    stretches: usize,
    stretches_found: usize,
    attractors: usize,
    attractors_on_branch: usize,
    attractors_not_periodic: usize,
    jumps: usize,
    jumps_event: usize,
    jumps_basin: usize,
    jumps_said_why: usize,
}

impl Counts {
    fn add(&mut self, o: &Counts) {
        self.branches += o.branches;
        self.stretches += o.stretches;
        self.stretches_found += o.stretches_found;
        self.attractors += o.attractors;
        self.attractors_on_branch += o.attractors_on_branch;
        self.attractors_not_periodic += o.attractors_not_periodic;
        self.jumps += o.jumps;
        self.jumps_event += o.jumps_event;
        self.jumps_basin += o.jumps_basin;
        self.jumps_said_why += o.jumps_said_why;
    }
}

/// The middle point of every stable stretch inside the range of every branch (at most
/// `most`): `(f, branch, point index)`.
fn stable_stretches(branches: &[Branch], most: usize) -> Vec<(f64, usize, usize)> {
    let mut out = Vec::new();
    for (bi, b) in branches.iter().enumerate() {
        let mut k = 0;
        while k < b.points.len() {
            let stable = b.points[k].is_stable()
                && b.spec.in_range(b.points[k].excitation.f)
                // Clear of the edge of stability: a multiplier at 0.999 is a basin too
                // thin, and a transient too slow, for any multistart.
                && b.points[k].max_abs_multiplier() < 0.99;
            let start = k;
            while k < b.points.len()
                && (b.points[k].is_stable()
                    && b.spec.in_range(b.points[k].excitation.f)
                    && b.points[k].max_abs_multiplier() < 0.99)
                    == stable
            {
                k += 1;
            }
            if stable && k - start >= 3 {
                let mid = (start + k) / 2;
                out.push((b.points[mid].excitation.f, bi, mid));
            }
        }
    }
    out.truncate(most);
    out
}

fn check_vehicle(i: u64, backend: &CpuBackend) -> Counts {
    let (v, phi0) = vehicle(i);
    let (f_lo, f_hi) = range_of(&v);
    let mut c = Counts::default();
    let spec = ContinuationSpec {
        vehicle: v,
        parameter: Parameter::Frequency { phi0 },
        range: (f_lo, f_hi),
        ..ContinuationSpec::default()
    };
    let mapper = AttractorMapper::default();
    let search = AttractorSearch {
        at: log_spaced(f_lo * 1.5, f_hi / 1.5, 3),
        ics: 16,
        ic_mode: IcMode::Random { seed: 1 },
        ic_box: IcBox::default(),
        mapper,
    };
    let (branches, _) = match continue_attractors(backend, &spec, &search, &NoProgress) {
        Ok(r) => r,
        Err(e) => panic!("vehicle {i} ({v:?}, phi0 {phi0}): continuation failed: {e}"),
    };
    c.branches = branches.len();

    // An independent multistart (another seed, twice the starts) at the middle of every
    // stable stretch.
    let samples = stable_stretches(&branches, 8);
    c.stretches = samples.len();
    let ics = 32;
    let mut ens = Ensemble::new(v);
    for (s, &(f, _, _)) in samples.iter().enumerate() {
        let half = IcBox::default().half_widths(phi0, f);
        for j in 0..ics {
            ens.members.push(Member {
                excitation: Excitation { phi0, f },
                y0: initial_condition(IcMode::Random { seed: 7 }, &half, s as u64, j, ics),
                vehicle: 0,
            });
        }
    }
    let groups = if ens.is_empty() {
        Vec::new()
    } else {
        mapper
            .map_groups(backend, &ens, ics, &NoProgress)
            .expect("the multistart runs")
    };
    for (&(f, bi, k), (mapped, states)) in samples.iter().zip(&groups) {
        let p = &branches[bi].points[k];
        let want = p.amplitudes();
        let found = mapped.attractors.iter().any(|a| {
            a.kind == Kind::Periodic(p.period)
                && (0..2).all(|o| (a.amplitudes[o] - want[o]).abs() <= 1e-2 * want[o].max(1e-9))
        });
        if found {
            c.stretches_found += 1;
        } else {
            println!(
                "vehicle {i}: the stable orbit of branch {bi} at f = {f:.4} Hz (period {}, amp x1 {:.4e} m, |mu| {:.3}) was not found by {ics} starts",
                p.period,
                want[0],
                p.max_abs_multiplier()
            );
        }
        for a in &mapped.attractors {
            let Kind::Periodic(period) = a.kind else {
                if a.kind.is_attractor() {
                    c.attractors += 1;
                    c.attractors_not_periodic += 1;
                    println!(
                        "vehicle {i}: a non-periodic attractor at f = {f:.4} Hz (amp x1 {:.4e} m)",
                        a.amplitudes[0]
                    );
                }
                continue;
            };
            c.attractors += 1;
            let orbit = find_orbit(&OrbitSpec {
                vehicle: v,
                excitation: Excitation { phi0, f },
                period,
                y0: Some(states[a.representative].final_state),
                steps_per_period: None,
            });
            let on = orbit
                .as_ref()
                .is_ok_and(|o| branches.iter().any(|b| lies_on(o, b, &spec)));
            if on {
                c.attractors_on_branch += 1;
            } else {
                println!(
                    "vehicle {i}: the period-{period} attractor at f = {f:.4} Hz (amp x1 {:.4e} m) lies on no branch ({})",
                    a.amplitudes[0],
                    orbit.map_or_else(|e| e.to_string(), |_| "its orbit was found".into())
                );
            }
        }
    }

    // Up and down sweeps, every jump explained or said why not.
    let sweep = SweepSpec {
        vehicle: v,
        frequencies: log_spaced(f_lo, f_hi, 40),
        amplitudes: vec![phi0],
        directions: vec![Direction::Up, Direction::Down],
        multistart: 0,
        ic_mode: IcMode::Random { seed: 1 },
        ic_box: IcBox::default(),
        mapper,
    };
    let result = run_sweep(backend, &sweep, &NoProgress).expect("the sweep runs");
    let before: Vec<_> = result
        .jumps
        .iter()
        .map(|j| result.state_before(j).cloned())
        .collect();
    let explained = explain_jumps(&sweep, &result.jumps, &before).expect("the jumps explain");
    for (jump, x) in result.jumps.iter().zip(&explained) {
        c.jumps += 1;
        match &x.explanation {
            Explanation::Event(e) => {
                // The old fault: an "exact" event far from the jump it explains.
                let (lo, hi) = widened_interval(&sweep.frequencies, jump);
                assert!(
                    e.f >= lo && e.f <= hi,
                    "vehicle {i}: the jump {:.4} -> {:.4} Hz names an event at {} Hz, outside {lo} .. {hi}",
                    jump.f_from,
                    jump.f_to,
                    e.f
                );
                c.jumps_event += 1;
            }
            Explanation::StillStable { .. } => c.jumps_basin += 1,
            other => {
                c.jumps_said_why += 1;
                println!(
                    "vehicle {i}: the {} jump {:.4} -> {:.4} Hz: {} ({other:?})",
                    jump.direction.label(),
                    jump.f_from,
                    jump.f_to,
                    other.code()
                );
            }
        }
    }
    c
}

#[test]
fn the_studies_agree_on_a_bank_of_random_vehicles() {
    let backend = CpuBackend::new(None);
    let mut total = Counts::default();
    for i in 0..VEHICLES {
        let (v, phi0) = vehicle(i);
        let c = check_vehicle(i, &backend);
        println!(
            "vehicle {i}: m {:.0}/{:.1} kg, k {:.3e}/{:.3e} N/m, e {:.3e}/{:.3e} N/m^3, phi0 {phi0:.3} m: {c:?}",
            v.m_body, v.m_wheel, v.k_s, v.k_t, v.e_s, v.e_t
        );
        total.add(&c);
    }
    println!("bank of {VEHICLES} vehicles: {total:?}");
    // Floors, set below what the bank measured when it was written (36 of 45 stretches
    // found, 68 of 70 attractors on a branch, 20 of 23 jumps at an event and 3 at a basin's
    // edge, none unknown): a multistart misses small basins (most misses are period-3 to 8
    // subharmonics), and the branches are those of the attractors found at three
    // frequencies only, so an isola between them can be missing.
    let rate = |a: usize, b: usize| a as f64 / b.max(1) as f64;
    assert!(total.stretches >= 20 && total.attractors >= 20 && total.jumps >= 10);
    assert!(
        rate(total.stretches_found, total.stretches) >= 0.7,
        "stable stretches found: {} of {}",
        total.stretches_found,
        total.stretches
    );
    assert!(
        rate(total.attractors_on_branch, total.attractors) >= 0.9,
        "attractors on a branch: {} of {}",
        total.attractors_on_branch,
        total.attractors
    );
    assert!(
        rate(total.jumps_said_why, total.jumps) <= 0.1,
        "jumps neither at an event nor at a basin's edge: {} of {}",
        total.jumps_said_why,
        total.jumps
    );
}
