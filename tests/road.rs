//! Road input against closed forms (docs/model.md, "Road input", "Ride comfort"): the linear
//! vehicle (`es = et = 0`, smooth contact) on an ISO 8608 class C realisation, integrated
//! by the reference road integrator (RK4 on the road table, `Wk` as extra states), has the
//! RMS body acceleration, `a_w`, travel and tyre force of the realisation's own harmonics,
//! `sqrt(sum_i |H_q(v n_i)|^2 A_i^2 / 2)`, within an averaging error that shrinks with the
//! run's length; and the Wk filter's states, the dynamic load coefficient and the peaks
//! are consistent with them.

use qcar::integrate::road::{RoadGrid, RoadMember, road_step};
use qcar::model::comfort::wk;
use qcar::model::road::{
    DEFAULT_SPACING, N_MAX, N_MIN, Realisation, RoadColumns, RoadTable, class_gd0,
    linear_response_rms,
};
use qcar::model::{Coefficients, VehicleParams, linear};

fn linear_vehicle() -> VehicleParams {
    VehicleParams {
        e_s: 0.0,
        e_t: 0.0,
        ..VehicleParams::default()
    }
}

/// The averaging error of a window of `seconds` s, stated: a response
/// `sum_i c_i cos(w_i t + theta_i)` has mean square `sum c_i^2 / 2` over a long run; over
/// a window `T` each cross term's mean is at most `min(1, 2 / (|w_i -+ w_j| T))` of its
/// amplitude `c_i c_j` (and each square's oscillating part `min(1, 2 / (2 w_i T))` of
/// `c_i^2 / 2`), so the RMS differs by at most that sum over `sum c_i^2 / 2`: a bound that
/// falls as `1/T`. Returned per metric (body acceleration, a_w, travel, tyre force), with
/// `c_i = |H_q(v n_i)| A_i`.
///
/// With the phases random (as they are), the cross terms add like a random walk: the
/// second array is the standard deviation that gives, the square root of the squared
/// terms' sum over 2, the error one expects rather than the worst.
fn averaging_bound(road: &Realisation, speed: f64, seconds: f64) -> ([f64; 4], [f64; 4]) {
    let p = linear_vehicle();
    let parts: Vec<(f64, [f64; 4])> = road
        .harmonics
        .iter()
        .map(|h| {
            let f = speed * h.n;
            let r = linear::frequency_response(&p, f);
            let acc = r.body_acc.norm();
            (
                std::f64::consts::TAU * f,
                [
                    acc,
                    acc * wk(f).norm(),
                    r.travel.norm(),
                    r.tyre_force.norm(),
                ]
                .map(|g| g * h.amplitude),
            )
        })
        .collect();
    let mean = |w: f64| (2.0 / (w.abs() * seconds)).min(1.0);
    let mut worst = [0.0; 4];
    let mut sigma = [0.0; 4];
    for q in 0..4 {
        let ms: f64 = parts.iter().map(|(_, c)| 0.5 * c[q] * c[q]).sum();
        let (mut dev, mut var) = (0.0, 0.0);
        for (i, (wi, ci)) in parts.iter().enumerate() {
            let own = 0.5 * ci[q] * ci[q] * mean(2.0 * wi);
            dev += own;
            var += own * own / 2.0;
            for (wj, cj) in &parts[i + 1..] {
                let cross = ci[q] * cj[q] * (mean(wi - wj) + mean(wi + wj));
                dev += cross;
                var += cross * cross / 2.0;
            }
        }
        worst[q] = dev / ms;
        sigma[q] = var.sqrt() / ms;
    }
    (worst, sigma)
}

/// The relative difference of the four RMS metrics from the closed form, at `speed` m/s
/// over `distance` m (after a 30 s transient).
fn rms_error(road: &Realisation, table: &RoadTable, speed: f64, distance: f64) -> [f64; 4] {
    let p = linear_vehicle();
    let f_fast = linear::fastest_mode_hz(&p).unwrap();
    let grid = RoadGrid::new(speed, table.spacing, road_step(f_fast, speed, N_MAX)).unwrap();
    let step = grid.step;
    let transient = (30.0 / step).ceil() as u64;
    let record = (distance / speed / step).ceil() as u64;
    let samples = grid.samples_read(0, transient + record);
    let roads = RoadColumns::new(std::slice::from_ref(table), samples, 16).unwrap();
    let member = RoadMember {
        coeffs: Coefficients::from(&p),
        runaway_limit: p.runaway_limit(),
        roads: &roads,
        road: 0,
        grid: &grid,
        start: 0,
        transient_steps: transient,
        record_steps: record,
    };
    let (status, m) = member.run();
    assert_eq!(status, qcar::integrate::MemberStatus::Ok);
    let want = linear_response_rms(&p, road, speed);
    // Internal consistency: dlc is RMS(F_t) / W; the peaks bound the RMS from above.
    assert!((m.dlc - m.tyre_force_rms_n / p.wheel_load()).abs() < 1e-15);
    assert!(m.body_acc_peak_m_s2 > m.body_acc_rms_m_s2 && m.travel_peak_m > m.travel_rms_m);
    assert_eq!(
        m.contact_lost_fraction, 0.0,
        "class C at {speed} m/s keeps contact"
    );
    [
        (m.body_acc_rms_m_s2, want.body_acc_m_s2),
        (m.a_w_m_s2, want.a_w_m_s2),
        (m.travel_rms_m, want.travel_m),
        (m.tyre_force_rms_n, want.tyre_force_n),
    ]
    .map(|(got, want)| (got / want - 1.0).abs())
}

/// Two run lengths, 4 km and 16 km, at 10 and 25 m/s: every metric within the stated
/// averaging bound and within four times the expected averaging error
/// ([`averaging_bound`]; both fall as 1/T), plus 2e-3 for RK4, the road table's
/// interpolation and the transient's remnant; and within 1 % outright at 16 km.
#[test]
fn linear_vehicle_on_a_random_road_matches_the_harmonic_sum() {
    let gd0 = class_gd0("C").unwrap();
    let road = Realisation::new(gd0, N_MIN, N_MAX, 128, 2026, 0).unwrap();
    for speed in [10.0, 25.0] {
        let longest = 16_000.0;
        let table =
            RoadTable::from_realisation(&road, longest + 30.0 * speed + 10.0, DEFAULT_SPACING)
                .unwrap();
        for distance in [4_000.0, longest] {
            let error = rms_error(&road, &table, speed, distance);
            let (bound, sigma) = averaging_bound(&road, speed, distance / speed);
            eprintln!(
                "{speed} m/s, {} km: relative errors (body acc, a_w, travel, tyre force) {error:.4?}, averaging bound {bound:.4?}, expected {sigma:.4?}",
                distance / 1000.0
            );
            for q in 0..4 {
                assert!(error[q] <= bound[q] + 2e-3, "{q}: {error:?} {bound:?}");
                assert!(
                    error[q] <= 4.0 * sigma[q] + 2e-3,
                    "{q}: {error:?} {sigma:?}"
                );
            }
            if distance == longest {
                assert!(error.iter().all(|e| *e < 0.01), "{error:?}");
            }
        }
    }
}

/// A half-sine bump (8 cm high, 0.6 m long, at 15 m/s) against a direct DOP853 integration
/// of the same vehicle with the bump's analytic profile (its height and slope at every
/// stage, no table), split at the bump's two edges, where the ground velocity jumps:
/// peak body acceleration, peak travel and RMS tyre force over the passage, sampled on the
/// same time grid, agree within 2e-3 (the table at 5 mm holds the edge's slope jump over
/// one cell), for the case-study vehicle with smooth and with unilateral contact (which
/// leaves the road for about 9 ms after the bump's crest: the tyre force's RMS differs by
/// 1.2 % from the smooth model's, and both integrators see the same).
#[test]
fn a_bump_matches_a_direct_dop853_integration() {
    use ode_solvers::{OutputType, SVector, System};
    type Extended = SVector<f64, 5>;
    let (height, length, start, speed) = (0.08, 0.6, 5.0, 15.0);
    let total = start + length + 25.0;
    let spacing = 0.005;
    let table = RoadTable::bump(height, length, start, total, spacing).unwrap();
    struct Bumpy {
        coeffs: Coefficients,
        height: f64,
        length: f64,
        start: f64,
        speed: f64,
    }
    impl Bumpy {
        fn ground(&self, t: f64) -> (f64, f64) {
            let x = self.speed * t;
            if x < self.start || x > self.start + self.length {
                return (0.0, 0.0);
            }
            let k = std::f64::consts::PI / self.length;
            let u = k * (x - self.start);
            (
                self.height * u.sin(),
                self.speed * self.height * k * u.cos(),
            )
        }
    }
    impl System<f64, Extended> for Bumpy {
        fn system(&self, _t: f64, y: &Extended, dy: &mut Extended) {
            let (phi, phid) = self.ground(y[4]);
            let d = self.coeffs.derivative(&[y[0], y[1], y[2], y[3]], phi, phid);
            *dy = Extended::from([d[0], d[1], d[2], d[3], 1.0]);
        }
    }
    for contact in [
        qcar::model::Contact::Smooth,
        qcar::model::Contact::Unilateral,
    ] {
        let p = VehicleParams {
            contact,
            ..VehicleParams::default()
        };
        let coeffs = Coefficients::from(&p);
        let f_fast = linear::fastest_mode_hz(&p).unwrap();
        let grid =
            RoadGrid::new(speed, table.spacing, road_step(f_fast, speed, 1.0 / length)).unwrap();
        let step = grid.step;
        let steps = ((total - 1.0) / speed / step).floor() as u64;
        let samples = grid.samples_read(0, steps);
        let roads = RoadColumns::new(std::slice::from_ref(&table), samples, 16).unwrap();
        let member = RoadMember {
            coeffs,
            runaway_limit: p.runaway_limit(),
            roads: &roads,
            road: 0,
            grid: &grid,
            start: 0,
            transient_steps: 0,
            record_steps: steps,
        };
        let (_, m) = member.run();
        // DOP853 from grid point to grid point (segments split at the edges).
        let edges = [start / speed, (start + length) / speed];
        let mut y = [0.0f64; 4];
        let bumpy = Bumpy {
            coeffs,
            height,
            length,
            start,
            speed,
        };
        let (mut acc_peak, mut travel_peak, mut ft2) = (0.0f64, 0.0f64, 0.0);
        for i in 0..steps {
            let (a, b) = (i as f64 * step, (i + 1) as f64 * step);
            let (phi, phid) = bumpy.ground(a);
            let f = coeffs.forces(&y, phi, phid);
            acc_peak = acc_peak.max(f.body_acc.abs());
            travel_peak = travel_peak.max(f.travel.abs());
            ft2 += f.tyre_force * f.tyre_force;
            let mut cuts = vec![a];
            cuts.extend(edges.iter().copied().filter(|&e| e > a && e < b));
            cuts.push(b);
            for w in cuts.windows(2) {
                let mut solver = ode_solvers::Dop853::from_param(
                    Bumpy { ..bumpy },
                    w[0],
                    w[1],
                    w[1] - w[0],
                    Extended::from([y[0], y[1], y[2], y[3], w[0]]),
                    1e-12,
                    1e-15,
                    0.9,
                    0.0,
                    0.333,
                    6.0,
                    w[1] - w[0],
                    0.0,
                    1_000_000,
                    u32::MAX,
                    OutputType::Sparse,
                );
                solver.integrate().expect("DOP853 runs");
                let end = solver.y_out().last().copied().unwrap();
                y = [end[0], end[1], end[2], end[3]];
            }
        }
        let ft_rms = (ft2 / steps as f64).sqrt();
        let pairs = [
            ("body acc peak", m.body_acc_peak_m_s2, acc_peak),
            ("travel peak", m.travel_peak_m, travel_peak),
            ("tyre force rms", m.tyre_force_rms_n, ft_rms),
        ];
        eprintln!(
            "{contact:?}: {}; airborne {:.4}",
            pairs
                .iter()
                .map(|(n, a, b)| format!("{n} {a:.6} vs {b:.6} (DOP853)"))
                .collect::<Vec<_>>()
                .join(", "),
            m.contact_lost_fraction
        );
        for (name, a, b) in pairs {
            assert!((a / b - 1.0).abs() < 2e-3, "{contact:?} {name}: {a} vs {b}");
        }
        assert!(
            m.contact_lost_fraction > 0.0,
            "the bump lifts the wheel off"
        );
    }
}

/// In-place radix-2 FFT (length a power of two).
fn fft(re: &mut [f64], im: &mut [f64]) {
    let n = re.len();
    let mut j = 0;
    for i in 1..n {
        let mut bit = n >> 1;
        while j & bit != 0 {
            j ^= bit;
            bit >>= 1;
        }
        j |= bit;
        if i < j {
            re.swap(i, j);
            im.swap(i, j);
        }
    }
    let mut len = 2;
    while len <= n {
        let angle = -std::f64::consts::TAU / len as f64;
        for start in (0..n).step_by(len) {
            for k in 0..len / 2 {
                let (s, c) = (angle * k as f64).sin_cos();
                let (a, b) = (start + k, start + k + len / 2);
                let (tr, ti) = (re[b] * c - im[b] * s, re[b] * s + im[b] * c);
                re[b] = re[a] - tr;
                im[b] = im[a] - ti;
                re[a] += tr;
                im[a] += ti;
            }
        }
        len <<= 1;
    }
}

/// The road's own spectrum: a Welch estimate (Hann window, segments of 4096 samples at
/// 0.05 m, half overlapping) of a class C road table 26 km long, integrated over octave
/// bands from 0.05 to 2.4 cycles/m, equals ISO 8608's `Gd(n)` integrated over the same
/// bands (its closed form) within 6 % (the estimate's scatter over some 250 segments and
/// the harmonics' leakage at the band edges; seen: 0.4-3.9 %), and the table's RMS
/// equals the spectrum's over the whole band within 1 % (seen: 0.3 %).
#[test]
fn the_roads_welch_spectrum_is_iso_8608s() {
    use qcar::model::road::mean_square;
    let gd0 = class_gd0("C").unwrap();
    let road = Realisation::new(gd0, N_MIN, N_MAX, 512, 77, 0).unwrap();
    let samples = 1usize << 19;
    let dx = DEFAULT_SPACING;
    let table = RoadTable::from_realisation(&road, (samples - 1) as f64 * dx, dx).unwrap();
    let z = &table.heights;
    assert_eq!(z.len(), samples);
    let rms = (z.iter().map(|v| v * v).sum::<f64>() / samples as f64).sqrt();
    let want_rms = mean_square(gd0, N_MIN, N_MAX).sqrt();
    eprintln!("road RMS {rms:.6} m, spectrum {want_rms:.6} m");
    assert!((rms / want_rms - 1.0).abs() < 0.01, "{rms} vs {want_rms}");
    let seg = 4096usize;
    let window: Vec<f64> = (0..seg)
        .map(|i| 0.5 - 0.5 * (std::f64::consts::TAU * i as f64 / seg as f64).cos())
        .collect();
    let u = window.iter().map(|w| w * w).sum::<f64>() / seg as f64;
    let mut psd = vec![0.0; seg / 2 + 1];
    let mut count = 0;
    let mut start = 0;
    while start + seg <= samples {
        let mut re: Vec<f64> = (0..seg).map(|i| z[start + i] * window[i]).collect();
        let mut im = vec![0.0; seg];
        fft(&mut re, &mut im);
        for (k, p) in psd.iter_mut().enumerate() {
            let one_sided = if k == 0 || k == seg / 2 { 1.0 } else { 2.0 };
            *p += one_sided * (re[k] * re[k] + im[k] * im[k]) * dx / (seg as f64 * u);
        }
        count += 1;
        start += seg / 2;
    }
    let dn = 1.0 / (seg as f64 * dx);
    for p in &mut psd {
        *p /= count as f64;
    }
    for (lo, hi) in [
        (0.05, 0.1),
        (0.1, 0.2),
        (0.2, 0.4),
        (0.4, 0.8),
        (0.8, 1.6),
        (1.6, 2.4),
    ] {
        let estimated: f64 = psd
            .iter()
            .enumerate()
            .filter(|(k, _)| (*k as f64 * dn) >= lo && (*k as f64 * dn) < hi)
            .map(|(_, p)| p * dn)
            .sum();
        let exact = mean_square(gd0, lo, hi);
        eprintln!("{lo}-{hi} cycles/m: Welch {estimated:.4e} m^2, Gd {exact:.4e} m^2");
        assert!(
            (estimated / exact - 1.0).abs() < 0.06,
            "{lo}-{hi}: {estimated} vs {exact}"
        );
    }
}
