//! The model: validation rules, dimensionless groups, linear analysis against the closed
//! form and tests/data/linear_frf.csv, and the small-amplitude limit of the nonlinear model.

mod common;

use common::{num, read_records};
use qcar::QcarError;
use qcar::analysis::Extrema;
use qcar::integrate::{
    DEFAULT_MIN_STEPS_PER_PERIOD, ForcingTable, MemberStatus, Observer, Rk4Member,
    default_steps_per_period, steps_for_fast_mode,
};
use qcar::model::params::validate_count;
use qcar::model::{
    Coefficients, Dimensionless, Excitation, State, VEHICLE_PARAM_NAMES, VehicleParams, linear,
    observables,
};

fn field_of(err: QcarError) -> String {
    match err {
        QcarError::InvalidParameter { field, .. } => field,
        other => panic!("expected InvalidParameter, got {other}"),
    }
}

fn with(name: &str, value: f64) -> VehicleParams {
    let mut p = VehicleParams::default();
    *p.field_mut(name).unwrap() = value;
    p
}

#[test]
fn case_study_is_valid() {
    VehicleParams::default().validate().unwrap();
    Excitation::case_study().validate().unwrap();
}

#[test]
fn masses_and_linear_stiffnesses_must_be_positive_and_finite() {
    for name in ["m_body", "m_wheel", "k_s", "k_t"] {
        for bad in [0.0, -1.0, f64::NAN, f64::INFINITY] {
            let err = with(name, bad).validate().unwrap_err();
            let msg = err.to_string();
            assert_eq!(field_of(err), name, "{name} = {bad}");
            assert!(msg.contains("> 0"), "{msg}");
        }
        with(name, 1e-3).validate().unwrap();
    }
}

#[test]
fn dampings_must_be_non_negative_and_finite() {
    for name in ["b_s", "b_t"] {
        for bad in [-1e-9, f64::NAN, f64::NEG_INFINITY] {
            let err = with(name, bad).validate().unwrap_err();
            let msg = err.to_string();
            assert_eq!(field_of(err), name);
            assert!(msg.contains(">= 0"), "{msg}");
        }
        with(name, 0.0).validate().unwrap();
    }
}

#[test]
fn cubic_coefficients_may_be_negative_but_must_be_finite() {
    for name in ["e_s", "e_t"] {
        with(name, -500.0).validate().unwrap();
        with(name, 0.0).validate().unwrap();
        for bad in [f64::NAN, f64::INFINITY] {
            assert_eq!(field_of(with(name, bad).validate().unwrap_err()), name);
        }
    }
}

#[test]
fn error_message_names_field_value_and_range() {
    let msg = with("k_s", -5.0).validate().unwrap_err().to_string();
    assert_eq!(msg, "invalid k_s = -5: must be finite and > 0 (N/m)");
}

#[test]
fn excitation_rules() {
    for f in [0.0, -1.0, f64::NAN] {
        let e = Excitation { phi0: 0.05, f };
        assert_eq!(field_of(e.validate().unwrap_err()), "f");
    }
    for phi0 in [-0.01, f64::INFINITY] {
        let e = Excitation { phi0, f: 1.0 };
        assert_eq!(field_of(e.validate().unwrap_err()), "phi0");
    }
    Excitation { phi0: 0.0, f: 1.0 }.validate().unwrap();
}

#[test]
fn count_rules() {
    assert_eq!(
        field_of(validate_count("steps_per_period", 3, 4).unwrap_err()),
        "steps_per_period"
    );
    validate_count("steps_per_period", 4, 4).unwrap();
    assert_eq!(
        field_of(validate_count("periods", 0, 1).unwrap_err()),
        "periods"
    );
    validate_count("periods", 1, 1).unwrap();
}

#[test]
fn parameter_names_cover_every_field() {
    let p = VehicleParams::default();
    for (name, value) in VEHICLE_PARAM_NAMES.iter().zip(p.values()) {
        let mut q = p;
        assert_eq!(*q.field_mut(name).unwrap(), value);
    }
    assert!(VehicleParams::default().field_mut("mass").is_none());
}

#[test]
fn dimensionless_groups_of_case_study() {
    let d = Dimensionless::from_si(&VehicleParams::default(), &Excitation::case_study()).unwrap();
    let g = d.groups;
    let want = [12.5, 0.5, 40.0, 5000.0, 1.0, 1.0, 0.05 / 50f64.sqrt()];
    for (got, want) in g.values().iter().zip(want) {
        assert!((got - want).abs() <= 1e-14 * want, "{got} vs {want}");
    }
    assert!((d.length - 50f64.sqrt()).abs() < 1e-14);
    assert_eq!(d.period, 1.0);
    // docs/model.md: I = 0.0070711.
    assert!((g.i - 0.0070711).abs() < 1e-7);
}

#[test]
fn dimensionless_conversion_round_trips() {
    let p = VehicleParams {
        m_body: 350.0,
        m_wheel: 42.0,
        k_s: 21000.0,
        b_s: 1300.0,
        e_s: -250.0,
        k_t: 180000.0,
        b_t: 30.0,
        e_t: 4.0e5,
        ..VehicleParams::default()
    };
    let exc = Excitation { phi0: 0.03, f: 2.7 };
    let d = Dimensionless::from_si(&p, &exc).unwrap();
    let (p2, exc2) = d.to_si(p.m_body);
    for (a, b) in p.values().iter().zip(p2.values()) {
        assert!((a - b).abs() <= 1e-13 * a.abs(), "{a} vs {b}");
    }
    assert!((exc.phi0 - exc2.phi0).abs() <= 1e-15);
    assert!((exc.f - exc2.f).abs() <= 1e-14);
    let y = [0.01, -0.2, 0.003, 0.4];
    let back = d.state_to_si(&d.state_to_dimensionless(&y));
    for c in 0..4 {
        assert!((y[c] - back[c]).abs() <= 1e-16 + 1e-15 * y[c].abs());
    }
    // The right-hand sides agree after scaling: X'' = (T^2/L) x''.
    let table = ForcingTable::new(64);
    let c = Coefficients::from(&p);
    for j in [0usize, 7, 31, 100] {
        let (s, co) = table.at(j);
        let si = c.derivative(&y, exc.phi0 * s, exc.phi0 * exc.omega() * co);
        let dl = d.derivative(&d.state_to_dimensionless(&y), s, co);
        let scale = d.period * d.period / d.length;
        assert!((dl[1] - si[1] * scale).abs() <= 1e-12 * dl[1].abs().max(1.0));
        assert!((dl[3] - si[3] * scale).abs() <= 1e-12 * dl[3].abs().max(1.0));
    }
}

#[test]
fn dimensionless_form_needs_cubic_suspension() {
    let err = Dimensionless::from_si(&with("e_s", 0.0), &Excitation::case_study()).unwrap_err();
    assert_eq!(field_of(err), "e_s");
}

/// The characteristic polynomial of docs/model.md's closed form, evaluated at complex `s`.
fn characteristic(p: &VehicleParams, s: nalgebra::Complex<f64>) -> nalgebra::Complex<f64> {
    (p.k_s + s * p.b_s + s * s * p.m_body)
        * (p.k_s + p.k_t + s * (p.b_s + p.b_t) + s * s * p.m_wheel)
        - (p.k_s + s * p.b_s) * (p.k_s + s * p.b_s)
}

fn characteristic_derivative(
    p: &VehicleParams,
    s: nalgebra::Complex<f64>,
) -> nalgebra::Complex<f64> {
    let a = p.k_s + s * p.b_s + s * s * p.m_body;
    let b = p.k_s + p.k_t + s * (p.b_s + p.b_t) + s * s * p.m_wheel;
    let c = p.k_s + s * p.b_s;
    (p.b_s + 2.0 * s * p.m_body) * b + a * (p.b_s + p.b_t + 2.0 * s * p.m_wheel) - 2.0 * c * p.b_s
}

#[test]
fn linear_modes_match_the_documented_values() {
    let p = VehicleParams::default();
    let m = linear::modes(&p).unwrap();
    assert_eq!(m.len(), 2);
    assert_eq!((m[0].name, m[1].name), ("body", "wheel"));
    // docs/model.md prints 0.5369 Hz and 11.796 Hz (four and five digits).
    assert!((m[0].f_undamped_hz - 0.5369).abs() <= 1e-4 * 0.5369);
    assert!((m[1].f_undamped_hz - 11.796).abs() <= 1e-4 * 11.796);
    // ...and zeta 0.0613 and 0.142, to the digits printed.
    assert!((m[0].zeta - 0.0613).abs() <= 0.5e-4);
    assert!((m[1].zeta - 0.142).abs() <= 0.5e-3);
    // Independent check: each eigenvalue is a root of the closed form's determinant.
    for mode in &m {
        let l = mode.eigenvalue;
        // Newton on the quartic from the eigenvalue: the root it converges to is the eigenvalue.
        let mut root = l;
        for _ in 0..20 {
            root -= characteristic(&p, root) / characteristic_derivative(&p, root);
        }
        assert!(
            (root - l).norm() <= 1e-10 * l.norm(),
            "{}: eigenvalue {l} vs root {root}",
            mode.name
        );
        let w = std::f64::consts::TAU * mode.f_undamped_hz;
        assert!((l.re + mode.zeta * w).abs() <= 1e-12 * w);
        assert!(mode.f_damped_hz < mode.f_undamped_hz);
    }
}

/// Rates far apart (a mass of 1e-30 kg beside 10 kg) are refused, naming the parameter
/// furthest from the case study: `modes` printed NaN and a negative damping ratio there.
#[test]
fn rates_far_apart_are_refused() {
    for (name, value) in [
        ("m_body", 1e-30),
        ("m_wheel", 1e-12),
        ("b_s", 1e9),
        ("k_t", 1e15),
        ("k_s", 1e-9),
    ] {
        let err = with(name, value).validate().unwrap_err();
        let msg = err.to_string();
        assert_eq!(field_of(err), name, "{name} = {value}: {msg}");
        assert!(msg.contains("within a factor 1e5"), "{msg}");
    }
    // A stiff tyre near rigid contact and a heavy damper are still accepted.
    with("k_t", 1e9).validate().unwrap();
    with("b_s", 1e5).validate().unwrap();
}

/// Wherever the rates are within the accepted spread, the modes are what the closed
/// form's determinant says: seeded vehicles with log-uniform parameters over 12 decades,
/// kept when they validate.
#[test]
fn modes_are_accurate_over_the_accepted_range() {
    let mut state = 0x9e37_79b9_7f4a_7c15_u64;
    let mut uniform = || {
        state = state.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = state;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
    };
    let mut kept = 0;
    for _ in 0..4000 {
        let mut p = VehicleParams::default();
        for name in ["m_body", "m_wheel", "k_s", "b_s", "k_t", "b_t"] {
            let v = p.field_mut(name).unwrap();
            *v *= 10f64.powf(12.0 * uniform() - 6.0);
        }
        if p.validate().is_err() {
            continue;
        }
        kept += 1;
        let modes = linear::modes(&p).unwrap();
        for mode in &modes {
            let l = mode.eigenvalue;
            assert!(l.re.is_finite() && l.im.is_finite(), "{p:?}");
            assert!(
                (0.0..=1.0 + 1e-12).contains(&mode.zeta),
                "zeta {} of {p:?}",
                mode.zeta
            );
            assert!(mode.shape.iter().all(|c| c.norm().is_finite()), "{p:?}");
            // Newton on the closed form's quartic from the eigenvalue: the root it settles
            // on is the eigenvalue, and its damping ratio the mode's.
            let mut root = l;
            for _ in 0..30 {
                let step = characteristic(&p, root) / characteristic_derivative(&p, root);
                if !(step.re.is_finite() && step.im.is_finite()) {
                    break;
                }
                root -= step;
            }
            // A backward-stable eigensolver errs by eps times the matrix's norm (here the
            // fastest rate) times the eigenvectors' condition: at most 1e-11 of the fastest
            // rate, so a slow mode at the 1e5 spread keeps six digits.
            let fastest = [
                (p.k_s / p.m_body).sqrt(),
                (p.k_s / p.m_wheel).sqrt(),
                ((p.k_s + p.k_t) / p.m_wheel).sqrt(),
                p.b_s / p.m_body,
                (p.b_s + p.b_t) / p.m_wheel,
            ]
            .into_iter()
            .fold(0.0, f64::max);
            let tol = 1e-12 * l.norm() + 1e-11 * fastest;
            assert!(
                (root - l).norm() <= tol,
                "{}: eigenvalue {l} vs root {root} of {p:?}",
                mode.name
            );
            let zeta = -root.re / root.norm();
            assert!(
                (mode.zeta - zeta).abs() <= 2.0 * tol / root.norm(),
                "{}: zeta {} vs {zeta} of {p:?}",
                mode.name,
                mode.zeta
            );
        }
    }
    assert!(kept > 400, "the range is exercised: {kept} vehicles");
}

#[test]
fn closed_form_frf_equals_reference() {
    let p = VehicleParams::default();
    let rows = read_records("linear_frf.csv");
    assert_eq!(rows.len(), 400);
    for r in rows {
        let f = num(&r[0]);
        let resp = linear::frequency_response(&p, f);
        for (got, want) in [(resp.x1.norm(), num(&r[1])), (resp.x2.norm(), num(&r[2]))] {
            assert!(
                (got - want).abs() <= 1e-10 * want,
                "f = {f}: {got} vs {want}"
            );
        }
        // Derived responses are consistent with x1, x2.
        let s = nalgebra::Complex::new(0.0, std::f64::consts::TAU * f);
        assert!((resp.body_acc - s * s * resp.x1).norm() <= 1e-12 * resp.body_acc.norm());
        assert!((resp.travel - (resp.x1 - resp.x2)).norm() <= 1e-15);
    }
}

struct Window {
    from_step: u64,
    coeffs: Coefficients,
    extrema: Extrema,
}

impl Observer for Window {
    fn step(&mut self, n: u64, y: &State, phi: f64, phid: f64) {
        if n >= self.from_step {
            self.extrema.push(&observables(&self.coeffs, y, phi, phid));
        }
    }
}

#[test]
fn small_amplitude_nonlinear_response_equals_closed_form() {
    let p = VehicleParams::default();
    let phi0 = 1e-6;
    let (f_lo, f_hi) = (0.1f64, 30.0f64);
    for i in 0..20 {
        let f = f_lo * (f_hi / f_lo).powf(i as f64 / 19.0);
        let exc = Excitation { phi0, f };
        let n = default_steps_per_period(&p, f, DEFAULT_MIN_STEPS_PER_PERIOD).unwrap();
        // Transients decay as exp(-0.207 t): 90 s leaves ~1e-8 of them.
        let transient = (90.0 * f).ceil() as u64;
        let record = 4;
        let table = ForcingTable::new(n);
        let member = Rk4Member::new(&p, &exc, &table);
        let mut w = Window {
            from_step: transient * n as u64,
            coeffs: Coefficients::from(&p),
            extrema: Extrema::new(),
        };
        let mut y = [0.0; 4];
        assert_eq!(
            member.run(&mut y, transient + record, &mut w),
            MemberStatus::Ok
        );
        let amp = w.extrema.amplitudes();
        let resp = linear::frequency_response(&p, f);
        for (k, want) in [(0usize, resp.x1.norm()), (1, resp.x2.norm())] {
            let got = amp[k] / phi0;
            assert!(
                (got - want).abs() <= 1e-4 * want,
                "f = {f} Hz, x{}: {got} vs closed form {want}",
                k + 1
            );
        }
        // Travel, tyre force and body acceleration follow the closed form too.
        for (k, want) in [
            (2usize, resp.travel.norm()),
            (3, resp.tyre_force.norm()),
            (4, resp.body_acc.norm()),
        ] {
            let got = amp[k] / phi0;
            assert!(
                (got - want).abs() <= 1e-4 * want,
                "f = {f} Hz, observable {k}: {got} vs {want}"
            );
        }
    }
}

#[test]
fn default_step_rule() {
    let p = VehicleParams::default();
    // 60 * 11.7956 Hz / 1 Hz = 707.7 -> 708; at 30 Hz the floor of 400 applies.
    assert_eq!(default_steps_per_period(&p, 1.0, 400).unwrap(), 708);
    assert_eq!(default_steps_per_period(&p, 30.0, 400).unwrap(), 400);
    assert_eq!(default_steps_per_period(&p, 0.1, 400).unwrap(), 7078);
    assert_eq!(steps_for_fast_mode(10.0, 1e-30, 400), u32::MAX);
}

#[test]
fn softening_member_diverges_without_nan() {
    let p = with("e_s", -1000.0);
    let exc = Excitation { phi0: 1.0, f: 0.5 };
    let table = ForcingTable::new(1416);
    let member = Rk4Member::new(&p, &exc, &table);
    let mut y = [0.0; 4];
    let status = member.run(&mut y, 50, &mut ());
    assert_eq!(status, MemberStatus::Diverged { period: 1 });
    assert!(y.iter().all(|v| v.is_finite()), "state kept finite: {y:?}");
    assert!(y[0].abs() <= p.runaway_limit() && y[2].abs() <= p.runaway_limit());
    // The same model with hardening springs stays bounded.
    let ok =
        Rk4Member::new(&VehicleParams::default(), &exc, &table).run(&mut [0.0; 4], 50, &mut ());
    assert_eq!(ok, MemberStatus::Ok);
}

#[test]
fn extrema_refinement_recovers_sampled_sine_peak() {
    // A coarsely sampled sine: the raw samples miss the peak by ~(pi/N)^2/2, the refined
    // extremum finds it to O(h^4).
    let n = 50;
    let mut e = Extrema::new();
    let mut raw_max = f64::NEG_INFINITY;
    for k in 0..=2 * n {
        let t = (k as f64 + 0.37) / n as f64;
        let v = (std::f64::consts::TAU * t).sin();
        raw_max = raw_max.max(v);
        e.push(&[v, -v, 2.0 * v, v, v]);
    }
    let amp = e.amplitudes();
    assert!((amp[0] - 1.0).abs() < 2e-5, "{}", amp[0]);
    assert!((amp[1] - 1.0).abs() < 2e-5, "{}", amp[1]);
    assert!((amp[2] - 2.0).abs() < 4e-5);
    let raw_err = 1.0 - raw_max;
    assert!(raw_err > 1e-4, "the raw samples would be off by {raw_err}");
}
