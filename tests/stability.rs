//! Periodic orbits and their Floquet multipliers, each against something independent:
//! the linear closed form `mu = exp(lambda T)`, Liouville's identity, central finite
//! differences of the stroboscopic map, and the period the ensemble finds.

use qcar::integrate::tangent::monodromy;
use qcar::integrate::{ForcingTable, Rk4Member};
use qcar::model::{Excitation, VehicleParams, linear};
use qcar::studies::orbit::{OrbitSpec, find_orbit};

fn spec(vehicle: VehicleParams, f: f64, phi0: f64) -> OrbitSpec {
    OrbitSpec {
        vehicle,
        excitation: Excitation { phi0, f },
        period: 1,
        y0: None,
        steps_per_period: None,
    }
}

/// Without the cubic terms `DP = exp(A T)`: the multipliers are `exp(lambda_i T)` of the
/// state matrix's eigenvalues (to RK4's truncation, made small with many steps).
#[test]
fn linear_multipliers_are_the_exponentials_of_the_eigenvalues() {
    let linear_vehicle = VehicleParams {
        e_s: 0.0,
        e_t: 0.0,
        ..VehicleParams::default()
    };
    for f in [0.7, 1.0, 3.0] {
        let orbit = find_orbit(&OrbitSpec {
            steps_per_period: Some(12000),
            ..spec(linear_vehicle, f, 0.05)
        })
        .unwrap();
        let a = linear::state_matrix(&linear_vehicle);
        let mut want: Vec<_> = a
            .complex_eigenvalues()
            .iter()
            .map(|l| (l / f).exp())
            .collect();
        want.sort_by(|p, q| q.norm().total_cmp(&p.norm()).then(q.im.total_cmp(&p.im)));
        for (got, w) in orbit.multipliers.iter().zip(&want) {
            let e = (got - w).norm() / w.norm();
            eprintln!("f = {f}: mu {got:.6e} vs exp(lambda T) {w:.6e}: {e:.1e}");
            assert!(e <= 1e-8, "f = {f}: {got} vs {w}");
        }
        assert!(orbit.is_stable());
        assert!(orbit.residual <= 1e-12);
    }
}

/// Liouville: `det DP = exp(-(bs/M + (bs + bt)/m) T)` whatever the amplitude. The
/// discrete map meets it to its truncation error, which falls with the fourth power of
/// the step: doubling N divides the error by about 16.
#[test]
fn the_monodromy_obeys_liouville() {
    let v = VehicleParams::default();
    for (f, phi0) in [(1.0, 0.05), (0.8, 1.0), (1.2, 1.0), (5.0, 0.5), (12.0, 0.3)] {
        let first = find_orbit(&spec(v, f, phi0)).unwrap();
        let mut errors = Vec::new();
        let mut y0 = first.fixed_point;
        for scale in [1, 2, 4] {
            let n = first.steps_per_period * scale;
            let orbit = find_orbit(&OrbitSpec {
                y0: Some(y0),
                steps_per_period: Some(n),
                ..spec(v, f, phi0)
            })
            .unwrap();
            y0 = orbit.fixed_point;
            errors.push((orbit.det_monodromy / orbit.liouville - 1.0).abs());
            // The product of the multipliers is the determinant.
            let product = orbit
                .multipliers
                .iter()
                .fold(nalgebra::Complex::new(1.0, 0.0), |p, m| p * m);
            assert!((product.re / orbit.det_monodromy - 1.0).abs() <= 1e-8);
            assert!(product.im.abs() <= 1e-8 * orbit.det_monodromy.abs());
        }
        eprintln!(
            "f = {f} Hz, phi0 = {phi0} m, N = {}: |det DP / Liouville - 1| = {:.1e}, {:.1e}, {:.1e} at N, 2N, 4N",
            first.steps_per_period, errors[0], errors[1], errors[2]
        );
        assert!(errors[0] <= 2e-4, "{errors:?}");
        for w in errors.windows(2) {
            let ratio = w[0] / w[1];
            assert!(
                (12.0..=20.0).contains(&ratio) || w[1] <= 1e-10,
                "order: {errors:?}"
            );
        }
    }
}

/// The monodromy is the Jacobian of the stroboscopic map: central finite differences of
/// the map agree with it.
#[test]
fn the_monodromy_is_the_jacobian_of_the_stroboscopic_map() {
    let v = VehicleParams::default();
    for (f, phi0) in [(0.8, 1.0), (1.0, 0.05), (6.0, 0.4)] {
        let exc = Excitation { phi0, f };
        let orbit = find_orbit(&spec(v, f, phi0)).unwrap();
        let table = ForcingTable::new(orbit.steps_per_period);
        let member = Rk4Member::new(&v, &exc, &table);
        let y = orbit.fixed_point;
        let (_, dp, _) = monodromy(&member, &y, 1);
        let scale: f64 = dp.iter().flatten().map(|x| x.abs()).fold(0.0, f64::max);
        let mut worst = 0.0f64;
        for c in 0..4 {
            let eps = 1e-6 * y[c].abs().max(1e-3);
            let mut plus = y;
            let mut minus = y;
            plus[c] += eps;
            minus[c] -= eps;
            let (p, _, _) = monodromy(&member, &plus, 1);
            let (m, _, _) = monodromy(&member, &minus, 1);
            for r in 0..4 {
                let fd = (p[r] - m[r]) / (2.0 * eps);
                worst = worst.max((fd - dp[r][c]).abs() / scale);
            }
        }
        eprintln!("f = {f} Hz, phi0 = {phi0} m: monodromy vs finite differences {worst:.1e}");
        assert!(worst <= 1e-6, "{worst:e}");
    }
}

/// The exact parameter derivatives of the stroboscopic map (`d P / d ln f`, `d P / d ln
/// phi0`, with the start's own dependence carried in) are its central finite differences
/// in the parameters, on orbits in contact and, with unilateral contact, airborne for
/// part of the period; the state and monodromy they come with are those of `monodromy`.
#[test]
fn the_parameter_derivatives_are_those_of_the_stroboscopic_map() {
    use qcar::integrate::tangent::{
        ForcingParameter, monodromy_with_parameters, parameter_derivatives,
    };
    use qcar::model::Contact;
    let smooth = VehicleParams::default();
    let lifting = VehicleParams {
        contact: Contact::Unilateral,
        ..smooth
    };
    let params = [ForcingParameter::Frequency, ForcingParameter::Amplitude];
    for (v, f, phi0) in [
        (smooth, 0.8, 1.0),
        (smooth, 6.0, 0.4),
        (lifting, 12.0, 0.05),
    ] {
        let orbit = find_orbit(&spec(v, f, phi0)).unwrap();
        if v.contact == Contact::Unilateral {
            assert!(orbit.contact_lost_fraction > 0.05, "{orbit:?}");
        }
        let table = ForcingTable::new(orbit.steps_per_period);
        let y = orbit.fixed_point;
        // A start that moves with the parameters (as a scaled state does).
        let s0 = [[0.0, y[1], 0.0, y[3]], y];
        let start =
            |q: usize, dl: f64| -> [f64; 4] { std::array::from_fn(|c| y[c] + dl * s0[q][c]) };
        let member = Rk4Member::new(&v, &Excitation { phi0, f }, &table);
        let (p, m, s, status) = monodromy_with_parameters(&member, &y, 2, s0, &params);
        assert_eq!(status, qcar::integrate::MemberStatus::Ok);
        let (p_plain, m_plain, _) = monodromy(&member, &y, 2);
        assert_eq!((p, m), (p_plain, m_plain));
        assert_eq!(
            parameter_derivatives(&member, &y, 2, s0, &params),
            (p, s, status)
        );
        for (q, param) in params.iter().enumerate() {
            let dl = 1e-6;
            let end = |dl: f64| {
                let exc = match param {
                    ForcingParameter::Frequency => Excitation {
                        phi0,
                        f: f * dl.exp(),
                    },
                    ForcingParameter::Amplitude => Excitation {
                        phi0: phi0 * dl.exp(),
                        f,
                    },
                };
                let mut z = start(q, dl);
                Rk4Member::new(&v, &exc, &table).run(&mut z, 2, &mut ());
                z
            };
            let (up, down) = (end(dl), end(-dl));
            let scale = s[q].iter().fold(0.0f64, |a, x| a.max(x.abs()));
            let worst = (0..4)
                .map(|r| ((up[r] - down[r]) / (2.0 * dl) - s[q][r]).abs() / scale)
                .fold(0.0, f64::max);
            eprintln!(
                "{:?} f = {f}, phi0 = {phi0}, {param:?}: vs differences {worst:.1e}",
                v.contact
            );
            assert!(worst <= 1e-6, "{param:?} at f = {f}: {worst:e}");
        }
    }
}

/// At the paper's case (1 Hz, 0.05 m) the orbit is period 1 and stable, its fixed point
/// the one the reference data settles on, its body pair of modulus about 0.81.
#[test]
fn the_case_study_orbit_is_stable_with_the_documented_multipliers() {
    let orbit = find_orbit(&spec(VehicleParams::default(), 1.0, 0.05)).unwrap();
    assert!(orbit.is_stable());
    let body = orbit.multipliers[0].norm();
    assert!((body - 0.81).abs() < 0.01, "{:?}", orbit.multipliers);
    assert_eq!(orbit.multipliers[0].norm(), orbit.multipliers[1].norm());
    // tests/data/strobe_1hz.csv ends on the fixed point (to the data's accuracy).
    let text = std::fs::read_to_string(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/strobe_1hz.csv"),
    )
    .unwrap();
    let last: Vec<f64> = text
        .lines()
        .last()
        .unwrap()
        .split(',')
        .skip(1)
        .map(|v| v.parse().unwrap())
        .collect();
    for c in 0..4 {
        assert!(
            (orbit.fixed_point[c] - last[c]).abs() <= 1e-5 * last[c].abs(),
            "{:?} vs {last:?}",
            orbit.fixed_point
        );
    }
}

/// Inside the body resonance's window at 1 m, Newton from rest finds the lower branch and
/// from the upper branch's basin the upper one; both stable, with very different
/// amplitudes.
#[test]
fn both_stable_branches_of_the_hysteresis_window() {
    let v = VehicleParams::default();
    let lower = find_orbit(&spec(v, 0.8, 1.0)).unwrap();
    let upper = find_orbit(&OrbitSpec {
        y0: Some([-20.0, -128.57142857142858, 0.0, 0.0]),
        ..spec(v, 0.8, 1.0)
    })
    .unwrap();
    // Newton from a state that is not on the orbit needs a settled start: integrate first.
    assert!(
        lower.is_stable() && upper.is_stable(),
        "{lower:?} {upper:?}"
    );
    assert!(upper.amplitudes()[0] > 10.0 * lower.amplitudes()[0]);
}

/// The branch at 1 m from 0.3 to 3 Hz passes through both folds of the body resonance;
/// they are where the independent reference continuation puts them (to 1e-4), the middle
/// branch between them is unstable, and doubling the steps per period moves them little.
#[test]
fn continuation_finds_the_folds_of_the_reference() {
    use qcar::studies::continuation::{
        ContinuationSpec, EventKind, Parameter, continue_branch, continue_seeds,
    };
    let t = std::time::Instant::now();
    let spec = ContinuationSpec {
        vehicle: VehicleParams::default(),
        parameter: Parameter::Frequency { phi0: 1.0 },
        range: (0.3, 3.0),
        period: 1,
        start: None,
        steps_per_period: None,
        max_points: 2000,
        switch_at_period_doubling: false,
        ..Default::default()
    };
    let branch = continue_branch(&spec).unwrap();
    eprintln!(
        "{} points, {} events in {:.2} s",
        branch.points.len(),
        branch.events.len(),
        t.elapsed().as_secs_f64()
    );
    for e in &branch.events {
        eprintln!(
            "{} at f = {:.9} Hz (x1 amplitude {:.4} m), with 2N: {:?}",
            e.kind.label(),
            e.point.excitation.f,
            e.point.amplitudes()[0],
            e.refinement
        );
    }
    let folds: Vec<f64> = branch
        .events
        .iter()
        .filter(|e| e.kind == EventKind::Fold)
        .map(|e| e.point.excitation.f)
        .collect();
    assert_eq!(folds.len(), 2, "{folds:?}");
    let text = std::fs::read_to_string(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/folds_phi0_1.csv"),
    )
    .unwrap();
    let row: Vec<&str> = text.lines().nth(1).unwrap().split(',').collect();
    let (low, high): (f64, f64) = (row[2].parse().unwrap(), row[3].parse().unwrap());
    // The continuation meets the high fold first (the upper branch), then the low one.
    assert!((folds[0] / high - 1.0).abs() <= 1e-4, "{folds:?} vs {high}");
    assert!((folds[1] / low - 1.0).abs() <= 1e-4, "{folds:?} vs {low}");
    for e in &branch.events {
        let change = e.relative_change_at_double_steps().unwrap();
        assert!(change <= 1e-5, "{change:e}");
    }
    // The seeds' branch, at its coarser resolution: no events, and orbits that Newton at
    // the studies' resolution moves by little (except next to a fold, which the
    // resolution shifts: 1.2e-3 within 0.03 % of it), stable where the branch is.
    let seeds = continue_seeds(&spec).unwrap();
    assert!(seeds.events.is_empty());
    let mut worst = 0.0f64;
    for p in seeds.points.iter().step_by(5) {
        let fine = find_orbit(&OrbitSpec {
            y0: Some(p.fixed_point),
            ..spec_at(spec.vehicle, p.excitation.f, 1.0)
        })
        .unwrap();
        let size = p.fixed_point.iter().map(|v| v * v).sum::<f64>().sqrt();
        let moved = (0..4)
            .map(|c| (fine.fixed_point[c] - p.fixed_point[c]).powi(2))
            .sum::<f64>()
            .sqrt();
        let near_fold = folds
            .iter()
            .any(|f| (p.excitation.f / f - 1.0).abs() < 1e-2);
        if !near_fold {
            worst = worst.max(moved / size);
        }
        assert_eq!(fine.is_stable(), p.is_stable(), "at f = {}", p.excitation.f);
    }
    eprintln!(
        "seeds: {} points (full: {}), orbits off the folds within {worst:.1e} of the full \
         resolution's",
        seeds.points.len(),
        branch.points.len()
    );
    assert!(worst <= 1e-4, "{worst:e}");
    // Between the folds (on the middle branch) the orbits are unstable, elsewhere stable.
    let i_high = branch.events[0].after_point;
    let i_low = branch.events[1].after_point;
    for (i, p) in branch.points.iter().enumerate() {
        let middle = i > i_high && i <= i_low;
        assert_eq!(
            p.is_stable(),
            !middle,
            "point {i} at f = {}",
            p.excitation.f
        );
    }
}

/// Folds are points of the (f, phi0) plane, whichever parameter the continuation varies:
/// continued in phi0 at 1.6 Hz from the upper branch at 1 m, the branch ends in a fold at
/// some phi0*; continued in f at that phi0*, the upper branch ends at 1.6 Hz.
#[test]
fn folds_agree_whichever_parameter_varies() {
    use qcar::studies::continuation::{ContinuationSpec, EventKind, Parameter, continue_branch};
    let v = VehicleParams::default();
    let spec = |parameter, range, start| ContinuationSpec {
        vehicle: v,
        parameter,
        range,
        period: 1,
        start,
        steps_per_period: None,
        max_points: 3000,
        switch_at_period_doubling: false,
        ..Default::default()
    };
    // The upper branch at 1.6 Hz, 1 m: Newton from the nearest upper orbit of the branch
    // at 1 m.
    let at_one =
        continue_branch(&spec(Parameter::Frequency { phi0: 1.0 }, (0.3, 3.0), None)).unwrap();
    let near = at_one
        .points
        .iter()
        .filter(|p| p.is_stable() && p.amplitudes()[0] > 20.0)
        .min_by(|a, b| {
            (a.excitation.f - 1.6)
                .abs()
                .total_cmp(&(b.excitation.f - 1.6).abs())
        })
        .unwrap();
    let upper = find_orbit(&OrbitSpec {
        y0: Some(near.fixed_point),
        ..spec_at(v, 1.6, 1.0)
    })
    .unwrap();
    assert!(upper.amplitudes()[0] > 20.0, "{:?}", upper.amplitudes());
    let down = continue_branch(&spec(
        Parameter::Amplitude { f: 1.6 },
        (1.0, 0.3),
        Some(upper.fixed_point),
    ))
    .unwrap();
    let fold = down
        .events
        .iter()
        .find(|e| e.kind == EventKind::Fold)
        .expect("the upper branch ends in a fold");
    let phi0 = fold.point.excitation.phi0;
    eprintln!("in phi0 at 1.6 Hz: fold at phi0 = {phi0:.10} m");
    let across = continue_branch(&spec(Parameter::Frequency { phi0 }, (0.3, 3.0), None)).unwrap();
    let high = across
        .events
        .iter()
        .filter(|e| e.kind == EventKind::Fold)
        .map(|e| e.point.excitation.f)
        .fold(0.0, f64::max);
    eprintln!("in f at phi0 = {phi0:.10} m: the high fold at {high:.10} Hz");
    assert!((high / 1.6 - 1.0).abs() <= 1e-6, "{high}");
}

fn spec_at(vehicle: VehicleParams, f: f64, phi0: f64) -> OrbitSpec {
    spec(vehicle, f, phi0)
}

fn branch_folds(phi0: f64) -> Vec<f64> {
    use qcar::studies::continuation::{ContinuationSpec, EventKind, Parameter, continue_branch};
    let branch = continue_branch(&ContinuationSpec {
        vehicle: VehicleParams::default(),
        parameter: Parameter::Frequency { phi0 },
        range: (0.3, 3.0),
        period: 1,
        start: None,
        steps_per_period: None,
        max_points: 3000,
        switch_at_period_doubling: false,
        ..Default::default()
    })
    .unwrap();
    let mut folds: Vec<f64> = branch
        .events
        .iter()
        .filter(|e| e.kind == EventKind::Fold)
        .map(|e| e.point.excitation.f)
        .collect();
    folds.sort_by(f64::total_cmp);
    folds
}

/// The fold curve of the body resonance, traced by the extended system: every point on it
/// is a fold of the one-parameter branch at its amplitude (to 1e-6 in f), and at its cusp
/// the window closes as the cusp's normal form says, its width growing as
/// `(phi0 - phi0_cusp)^(3/2)`.
#[test]
fn the_fold_curve_and_its_cusp() {
    use qcar::studies::folds::{FoldSpec, fold_curves};
    let t = std::time::Instant::now();
    let folds = fold_curves(&FoldSpec {
        vehicle: VehicleParams::default(),
        f_range: (0.3, 3.0),
        phi0_range: (0.05, 1.0),
        max_points: 400,
    })
    .unwrap();
    eprintln!("traced in {:.2} s", t.elapsed().as_secs_f64());
    // One curve joins the two folds at 1 m through the cusp.
    assert_eq!(folds.curves.len(), 1);
    let curve = &folds.curves[0];
    assert_eq!(curve.cusps.len(), 1);
    let cusp = &curve.cusps[0];
    let (f_c, phi0_c) = (cusp.excitation.f, cusp.excitation.phi0);
    eprintln!(
        "{} points; cusp at f = {f_c:.9} Hz, phi0 = {phi0_c:.9} m",
        curve.points.len()
    );
    let ends = [&curve.points[0], curve.points.last().unwrap()];
    for end in ends {
        assert!((end.excitation.phi0 - 1.0).abs() <= 1e-9);
    }
    // Points of the curve on both sides of the cusp, checked by one-parameter continuation.
    let n = curve.points.len();
    for p in [&curve.points[n / 5], &curve.points[4 * n / 5]] {
        let (f, phi0) = (p.excitation.f, p.excitation.phi0);
        let found = branch_folds(phi0);
        let nearest = found
            .iter()
            .map(|g| (g / f - 1.0).abs())
            .fold(f64::INFINITY, f64::min);
        eprintln!("curve point f = {f:.9} Hz at phi0 = {phi0:.6} m: branch folds {found:?}");
        assert!(nearest <= 1e-6, "{nearest:e}");
        assert!(p.multipliers.iter().any(|m| (m - 1.0).norm() <= 1e-6));
    }
    // Below the cusp no window; above it one whose width follows the 3/2 law.
    assert!(branch_folds(phi0_c * 0.99).is_empty());
    let width = |delta: f64| {
        let found = branch_folds(phi0_c * (1.0 + delta));
        assert_eq!(found.len(), 2, "at delta {delta}: {found:?}");
        (found[1] / found[0]).ln()
    };
    let (w1, w2) = (width(0.01), width(0.04));
    let exponent = (w2 / w1).ln() / 4f64.ln();
    eprintln!("window widths {w1:.3e}, {w2:.3e} in ln f: exponent {exponent:.4}");
    assert!((exponent - 1.5).abs() <= 0.05, "{exponent}");
}

/// Past the Neimark-Sacker point of the upper body branch at 2 m (6.8643 Hz, located by
/// `qcar continue --phi0 2`), a member started on the now unstable orbit settles on a
/// torus: its stroboscopic points never repeat, and a torus's largest Lyapunov exponent
/// is exactly 0. The ensemble's estimate over 1000 periods is within 0.01 e-folds per
/// period of it (the map's chaos threshold is 0.1), and the map calls it quasi-periodic;
/// the same estimate on the stable lower branch is clearly negative.
#[test]
fn a_torus_has_a_zero_lyapunov_exponent() {
    use qcar::analysis::attractors::Kind;
    use qcar::analysis::{PeriodOptions, detect_period};
    use qcar::backend::{Backend, CpuBackend, NoProgress};
    use qcar::ensemble::{Ensemble, RunConfig, Tangents};
    use qcar::studies::map::CellAttractor;
    let f = 6.870419959931764;
    let mut ens = Ensemble::new(VehicleParams::default());
    // The upper branch's orbit at f (point 2188 of that continuation), and rest.
    ens.push(
        Excitation { phi0: 2.0, f },
        [
            -177.75480350852442,
            -705.5852884864745,
            -56.778766469109215,
            -6726.098515690316,
        ],
    );
    ens.push(Excitation { phi0: 2.0, f }, [0.0; 4]);
    let config = RunConfig {
        transient_periods: 2000,
        record_periods: 1000,
        strobe_keep: 256,
        tangents: Tangents {
            lyapunov: true,
            ..Tangents::default()
        },
        ..RunConfig::default()
    };
    let r = CpuBackend::new(None)
        .run(&ens, &config, &NoProgress)
        .unwrap();
    let opts = PeriodOptions {
        p_max: 64,
        tol: 1e-6,
        window: 128,
    };
    assert_eq!(detect_period(r.strobe(0), &opts), None, "the torus");
    let per_period = r.lyapunov(0).unwrap() / f;
    eprintln!(
        "torus: {per_period:e} e-folds per period; lower branch {:e}",
        r.lyapunov(1).unwrap() / f
    );
    assert!(per_period.abs() < 0.01, "{per_period:e}");
    assert!(detect_period(r.strobe(1), &opts).is_some());
    assert!(r.lyapunov(1).unwrap() / f < -0.01);
    let torus = CellAttractor {
        label: 1,
        kind: Kind::NonPeriodic,
        count: 1,
        seeded: 0,
        amplitudes: [0.0; 5],
        contact_lost_fraction: None,
        max_abs_mu: None,
        lyapunov_1_s: r.lyapunov(0),
    };
    assert_eq!(torus.motion(f), Some("quasiperiodic"));
}

/// Each located event's error estimate (its move in the last doubling of the steps per
/// period) bounds its real error, taken against the same branch continued at eight times
/// the event's final steps per period: on the case study at 1 m (the two folds) and on a
/// heavier, stiffer vehicle at 0.2 m (two folds of its body resonance).
#[test]
fn the_error_estimate_of_an_event_bounds_its_error_at_eight_times_the_steps() {
    use qcar::studies::continuation::{ContinuationSpec, Parameter, continue_branch};
    let heavy = heavy_vehicle();
    for (vehicle, phi0, range) in [
        (VehicleParams::default(), 1.0, (0.3, 3.0)),
        (heavy, 0.2, (0.3, 5.0)),
    ] {
        let spec = ContinuationSpec {
            vehicle,
            parameter: Parameter::Frequency { phi0 },
            range,
            ..Default::default()
        };
        let branch = continue_branch(&spec).unwrap();
        assert!(branch.events.len() >= 2, "{:?}", branch.events);
        let finest = branch
            .events
            .iter()
            .map(|e| e.refinement.last().unwrap().0)
            .max()
            .unwrap();
        let fine = continue_branch(&ContinuationSpec {
            steps_per_period: Some(8 * finest),
            ..spec
        })
        .unwrap();
        assert_eq!(fine.events.len(), branch.events.len());
        for (e, truth) in branch.events.iter().zip(&fine.events) {
            assert_eq!(e.kind, truth.kind);
            // The fine branch's own value at 8N, before any doubling of its own.
            let exact = truth.refinement[0].1;
            let error = (e.value() - exact).abs();
            let estimate = e.error_estimate().unwrap();
            eprintln!(
                "phi0 = {phi0} m: {} at {:.10} Hz ({:?}), at {} steps {exact:.10}: error {error:.1e} <= estimate {estimate:.1e}",
                e.kind.label(),
                e.value(),
                e.refinement,
                8 * finest
            );
            assert!(error <= estimate, "{error:e} > {estimate:e}");
        }
    }
}

/// An undamped vehicle conserves phase-space volume (`det DP = 1`): its orbit is neutral,
/// not stable, though RK4's own damping puts `max |mu|` a little inside the circle. The
/// damped case study is stable, far outside the tolerance.
#[test]
fn an_undamped_orbit_is_neutral_and_a_damped_one_stable() {
    use qcar::studies::orbit::Stability;
    let undamped = VehicleParams {
        b_s: 0.0,
        b_t: 0.0,
        ..VehicleParams::default()
    };
    let orbit = find_orbit(&spec(undamped, 1.0, 0.05)).unwrap();
    eprintln!(
        "undamped: max |mu| = {:.12}, tolerance {:.1e}",
        orbit.max_abs_multiplier(),
        orbit.neutral_tolerance()
    );
    assert!(orbit.max_abs_multiplier() < 1.0);
    assert_eq!(orbit.stability(), Stability::Neutral);
    assert!(orbit.neutral_tolerance() < 1e-3);
    let damped = find_orbit(&spec(VehicleParams::default(), 1.0, 0.05)).unwrap();
    assert_eq!(damped.stability(), Stability::Stable);
    assert!(1.0 - damped.max_abs_multiplier() > 1e3 * damped.neutral_tolerance());
}

/// Every attractor on a branch, on a vehicle nobody tuned for (heavier wheel, much stiffer
/// cubic springs) at 0.3 m: a multistart at 13 and 18 Hz finds the period-1 orbits of the
/// branch from rest and a period-3 subharmonic, whose branch `continue_attractors` adds
/// (stable at 18 Hz). The period-3 orbit is checked by direct integration at eight times
/// its steps: it returns after 3 forcing periods, not after 1. And no member settling on
/// it slowly passes for quasi-periodic motion (the mapper once took a period-3 transient,
/// whose successive strobe points stay apart, for a non-periodic attractor).
#[test]
fn every_attractor_of_a_heavy_vehicle_lies_on_a_branch_a_period_3_one_included() {
    use qcar::analysis::attractors::Kind;
    use qcar::backend::{CpuBackend, NoProgress};
    use qcar::studies::continuation::{
        AttractorSearch, ContinuationSpec, Parameter, continue_attractors,
    };
    use qcar::studies::{AttractorMapper, IcBox, IcMode};
    let heavy = heavy_vehicle();
    let phi0 = 0.3;
    let spec = ContinuationSpec {
        vehicle: heavy,
        parameter: Parameter::Frequency { phi0 },
        range: (0.3, 30.0),
        ..Default::default()
    };
    let search = AttractorSearch {
        at: vec![13.0, 18.0],
        ics: 32,
        ic_mode: IcMode::Random { seed: 1 },
        ic_box: IcBox::default(),
        mapper: AttractorMapper::default(),
    };
    let (branches, found) =
        continue_attractors(&CpuBackend::new(None), &spec, &search, &NoProgress).unwrap();
    let periodic: Vec<_> = found
        .iter()
        .filter(|a| matches!(a.kind, Kind::Periodic(_)))
        .collect();
    assert!(periodic.len() >= 4, "{found:?}");
    for a in &periodic {
        assert!(a.branch.is_some(), "{a:?}");
    }
    for a in found.iter().filter(|a| a.kind == Kind::NonPeriodic) {
        let twin = periodic.iter().any(|p| {
            p.at == a.at && (p.amplitudes[0] - a.amplitudes[0]).abs() < 1e-3 * p.amplitudes[0]
        });
        assert!(
            !twin,
            "a periodic orbit taken for non-periodic motion: {a:?}"
        );
    }
    let p3 = branches
        .iter()
        .find(|b| b.points[0].period == 3)
        .expect("a period-3 branch");
    let at18 = p3
        .points
        .iter()
        .filter(|p| p.is_stable())
        .min_by(|a, b| {
            (a.excitation.f - 18.0)
                .abs()
                .total_cmp(&(b.excitation.f - 18.0).abs())
        })
        .unwrap();
    assert!(
        (at18.excitation.f - 18.0).abs() < 1.0,
        "{:?}",
        at18.excitation
    );
    let n = 8 * at18.steps_per_period;
    let table = ForcingTable::new(n);
    let member = Rk4Member::new(&heavy, &at18.excitation, &table);
    let y0 = at18.fixed_point;
    let scale = y0.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    let after = |periods: u64| {
        let mut y = y0;
        member.run(&mut y, periods, &mut ());
        (0..4).map(|c| (y[c] - y0[c]).abs()).fold(0.0, f64::max) / scale
    };
    assert!(after(3) < 1e-6, "after 3 periods: {}", after(3));
    assert!(after(1) > 1e-2, "after 1 period: {}", after(1));
}

/// The folds of a heavier, stiffer vehicle at 0.3 m against an independent oracle
/// (tests/data/heavy_folds_phi0_0.3.csv: the extended system `P(y) = y`, `det(DP - I) = 0`
/// solved by finite-difference Newton at N and 2N steps and extrapolated to h -> 0, in
/// plain Python): each of the three folds of `continue` (the body resonance's, the low one,
/// and the wheel resonance's on the stretch that comes back from beyond 30 Hz) lies within
/// its own printed error estimate (plus the oracle's) of the continuous-time fold.
#[test]
fn the_heavy_vehicles_folds_agree_with_an_independent_oracle_within_their_error_estimates() {
    use qcar::studies::continuation::{ContinuationSpec, EventKind, Parameter, continue_branch};
    let heavy = heavy_vehicle();
    let branch = continue_branch(&ContinuationSpec {
        vehicle: heavy,
        parameter: Parameter::Frequency { phi0: 0.3 },
        range: (0.3, 30.0),
        ..Default::default()
    })
    .unwrap();
    let text = std::fs::read_to_string(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("tests/data/heavy_folds_phi0_0.3.csv"),
    )
    .unwrap();
    let mut checked = 0;
    for line in text.lines().skip(1) {
        let row: Vec<&str> = line.split(',').collect();
        let (oracle, oracle_error): (f64, f64) = (row[2].parse().unwrap(), row[3].parse().unwrap());
        let fold = branch
            .events
            .iter()
            .filter(|e| e.kind == EventKind::Fold)
            .min_by(|a, b| {
                (a.value() - oracle)
                    .abs()
                    .total_cmp(&(b.value() - oracle).abs())
            })
            .unwrap();
        let estimate = fold.error_estimate().unwrap();
        let off = (fold.value() - oracle).abs();
        assert!(
            off <= estimate + oracle_error && off < 1e-6 * oracle,
            "{}: qcar {} (error <= {estimate:e}) vs oracle {oracle} (+- {oracle_error:e}): off by {off:e}",
            row[0],
            fold.value()
        );
        checked += 1;
    }
    assert_eq!(checked, 3);
}

/// The heavier, stiffer vehicle of the issue that asked for answers on any vehicle: a
/// heavier wheel and much stiffer cubic springs than the paper's.
fn heavy_vehicle() -> VehicleParams {
    VehicleParams {
        m_body: 300.0,
        m_wheel: 40.0,
        k_s: 2e4,
        b_s: 1500.0,
        e_s: 2e5,
        k_t: 2e5,
        b_t: 100.0,
        e_t: 1e6,
        ..VehicleParams::default()
    }
}

/// A library caller's empty attractor search is refused by name before any work, not
/// passed on to the mapper as an empty ensemble.
#[test]
fn an_empty_attractor_search_is_refused_by_name() {
    use qcar::backend::{CpuBackend, NoProgress};
    use qcar::studies::continuation::{AttractorSearch, ContinuationSpec, continue_attractors};
    use qcar::studies::{AttractorMapper, IcBox, IcMode};
    let search = AttractorSearch {
        at: Vec::new(),
        ics: 16,
        ic_mode: IcMode::Random { seed: 1 },
        ic_box: IcBox::default(),
        mapper: AttractorMapper::default(),
    };
    let err = continue_attractors(
        &CpuBackend::new(Some(1)),
        &ContinuationSpec::default(),
        &search,
        &NoProgress,
    )
    .unwrap_err()
    .to_string();
    assert!(
        err.contains("from_attractors") && err.contains("at least one"),
        "{err}"
    );
}
