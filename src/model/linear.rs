//! Linearised model (`es = et = 0`): natural frequencies, damping ratios and mode shapes
//! from the eigenvalues of the 4x4 state matrix, and the closed-form frequency response.

use nalgebra::{Complex, Matrix4};

use super::params::VehicleParams;
use crate::error::{QcarError, Result};

/// State matrix `A` of `y' = A y` for `y = (x1, v1, x2, v2)` with the ground at rest.
pub fn state_matrix(p: &VehicleParams) -> Matrix4<f64> {
    let (mb, mw) = (p.m_body, p.m_wheel);
    #[rustfmt::skip]
    let a = Matrix4::new(
        0.0, 1.0, 0.0, 0.0,
        -p.k_s / mb, -p.b_s / mb, p.k_s / mb, p.b_s / mb,
        0.0, 0.0, 0.0, 1.0,
        p.k_s / mw, p.b_s / mw, -(p.k_s + p.k_t) / mw, -(p.b_s + p.b_t) / mw,
    );
    a
}

/// A matrix similar to [`state_matrix`] whose entries are all of the size of its largest
/// eigenvalue, for accurate eigenvalues: mass-normalised coordinates `q = sqrt(m) x` and
/// velocities scaled by `c = sqrt(max K~)`. The SI matrix's entries span `k/m` and 1, so
/// its small eigenvalues lost `eps k/m` absolutely (zeta came out wrong at a 2e-5 kg
/// wheel); these lose `eps c`.
fn balanced_state_matrix(p: &VehicleParams) -> Matrix4<f64> {
    let (sb, sw) = (p.m_body.sqrt(), p.m_wheel.sqrt());
    // K~ = M^-1/2 K M^-1/2 and B~ likewise.
    let k = [
        [p.k_s / p.m_body, -p.k_s / (sb * sw)],
        [-p.k_s / (sb * sw), (p.k_s + p.k_t) / p.m_wheel],
    ];
    let b = [
        [p.b_s / p.m_body, -p.b_s / (sb * sw)],
        [-p.b_s / (sb * sw), (p.b_s + p.b_t) / p.m_wheel],
    ];
    let c = k[0][0].max(k[1][1]).sqrt();
    #[rustfmt::skip]
    let a = Matrix4::new(
        0.0, 0.0, c, 0.0,
        0.0, 0.0, 0.0, c,
        -k[0][0] / c, -k[0][1] / c, -b[0][0], -b[0][1],
        -k[1][0] / c, -k[1][1] / c, -b[1][0], -b[1][1],
    );
    a
}

/// One mode of the linearised quarter car.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Mode {
    /// `body` when the body moves more than the wheel in this mode, else `wheel`.
    pub name: &'static str,
    /// Undamped natural frequency `|lambda| / (2 pi)`, Hz.
    pub f_undamped_hz: f64,
    /// Damped natural frequency `|Im lambda| / (2 pi)`, Hz (0 for an overdamped mode).
    pub f_damped_hz: f64,
    /// Damping ratio `-Re lambda / |lambda|`.
    pub zeta: f64,
    /// Eigenvalue `lambda` (the one with `Im >= 0`), 1/s.
    pub eigenvalue: Complex<f64>,
    /// Mode shape `(X1, X2)`, scaled so that the larger component is 1.
    pub shape: [Complex<f64>; 2],
}

/// The modes of the linearised model, slowest first. Each complex pair gives one mode;
/// an overdamped (real) eigenvalue gives a mode of its own.
pub fn modes(p: &VehicleParams) -> Result<Vec<Mode>> {
    p.validate()?;
    let eig = balanced_state_matrix(p).complex_eigenvalues();
    let mut out: Vec<Mode> = eig
        .iter()
        .filter(|l| l.im >= 0.0)
        .map(|&lambda| {
            let modulus = lambda.norm();
            // Body row of (lambda^2 M + lambda B + K) X = 0.
            let ratio =
                (p.k_s + lambda * p.b_s) / (lambda * lambda * p.m_body + lambda * p.b_s + p.k_s);
            let shape = if ratio.norm() >= 1.0 {
                [Complex::new(1.0, 0.0), Complex::new(1.0, 0.0) / ratio]
            } else {
                [ratio, Complex::new(1.0, 0.0)]
            };
            Mode {
                name: if ratio.norm() >= 1.0 { "body" } else { "wheel" },
                f_undamped_hz: modulus / std::f64::consts::TAU,
                f_damped_hz: lambda.im.abs() / std::f64::consts::TAU,
                zeta: -lambda.re / modulus,
                eigenvalue: lambda,
                shape,
            }
        })
        .collect();
    if out.is_empty() {
        return Err(QcarError::Internal(
            "the state matrix has no eigenvalues".into(),
        ));
    }
    out.sort_by(|a, b| a.f_undamped_hz.total_cmp(&b.f_undamped_hz));
    Ok(out)
}

/// Largest undamped natural frequency of the linearised model, Hz.
pub fn fastest_mode_hz(p: &VehicleParams) -> Result<f64> {
    let m = modes(p)?;
    Ok(m.iter().map(|m| m.f_undamped_hz).fold(0.0, f64::max))
}

/// The highest forcing frequency qcar accepts (every command that integrates: the
/// periodic-orbit studies, ensembles, sweeps, maps, basins, `strobe`, `simulate`), as a
/// multiple of the fastest natural frequency: 10^4 (118 kHz for the paper's vehicle).
/// Far above it the response is below 10^-8 of the ground input, so Newton's method has
/// nothing left to resolve, a continuation towards 10^308 Hz never arrives, and an
/// integration gives rounding noise (`basin --f 1e300` found six "period 1" attractors
/// with tyre forces of 6e301 N).
pub const MAX_FORCING_OVER_FASTEST_MODE: f64 = 1e4;

/// Checks that the forcing frequency `f` (Hz), named `field`, is at most
/// [`MAX_FORCING_OVER_FASTEST_MODE`] times the fastest natural frequency of `p`.
pub fn check_forcing_frequency(p: &VehicleParams, field: &str, f: f64) -> Result<()> {
    let most = MAX_FORCING_OVER_FASTEST_MODE * fastest_mode_hz(p)?;
    if f > most {
        return Err(QcarError::invalid(
            field,
            crate::error::number(f),
            format!(
                "<= {} Hz (10^4 times the fastest natural frequency: far above it there is no \
                 response left to resolve)",
                crate::error::number(most)
            ),
        ));
    }
    Ok(())
}

/// The largest ground amplitude the periodic-orbit studies accept, in units of the
/// model's length scale `L`: 10^3 L (7.1 km for the paper's vehicle), a thousandth of the
/// divergence bound. Beyond it a member crosses the bound before it settles, and Newton's
/// method has no orbit to find.
pub const MAX_ORBIT_AMPLITUDE_OVER_LENGTH: f64 = 1e3;

/// Checks that the ground amplitude `phi0` (m), named `field`, is at most
/// [`MAX_ORBIT_AMPLITUDE_OVER_LENGTH`] times the length scale of `p`.
pub fn check_orbit_amplitude(p: &VehicleParams, field: &str, phi0: f64) -> Result<()> {
    let most = MAX_ORBIT_AMPLITUDE_OVER_LENGTH * p.length_scale();
    if phi0 > most {
        return Err(QcarError::invalid(
            field,
            crate::error::number(phi0),
            format!(
                "<= {} m (10^3 times the length scale sqrt(k/|e|): a member driven harder \
                 runs away before it settles)",
                crate::error::number(most)
            ),
        ));
    }
    Ok(())
}

/// Checks that the initial state `y` (m, m/s), named `field`, is inside the divergence
/// bound: displacements below [`VehicleParams::runaway_limit`], velocities below it times
/// the fastest natural angular frequency (faster, the mass crosses the bound within a
/// period of that mode).
pub fn check_orbit_start(p: &VehicleParams, field: &str, y: &[f64; 4]) -> Result<()> {
    let limit = p.runaway_limit();
    let speed = limit * std::f64::consts::TAU * fastest_mode_hz(p)?;
    let inside =
        y[0].abs() < limit && y[2].abs() < limit && y[1].abs() < speed && y[3].abs() < speed;
    if !inside {
        return Err(QcarError::invalid(
            field,
            y.map(crate::error::number).join(","),
            format!(
                "|x1|, |x2| < {} m (the divergence bound) and |v1|, |v2| < {} m/s",
                crate::error::number(limit),
                crate::error::number(speed)
            ),
        ));
    }
    Ok(())
}

/// Largest undamped natural frequency, Hz, of the model linearised about a suspension
/// deflection `d` and a tyre deflection `e` (m): the tangent stiffnesses `ks + 3 es d^2`
/// and `kt + 3 et e^2` (where one would soften below the linear value, the linear value:
/// the step rule needs the stiffest). This is what RK4's step must resolve on a
/// large-amplitude orbit.
pub fn fastest_tangent_mode_hz(p: &VehicleParams, d: f64, e: f64) -> Result<f64> {
    let tangent = VehicleParams {
        k_s: (p.k_s + 3.0 * p.e_s * d * d).max(p.k_s),
        k_t: (p.k_t + 3.0 * p.e_t * e * e).max(p.k_t),
        ..*p
    };
    fastest_mode_hz(&tangent)
}

/// The static tyre deflection (m) that carries a tyre force of magnitude `force` (N):
/// the root of `kt e + et e^3 = force` (Newton's method from the linear guess; the linear
/// value where the cubic softens).
pub fn tyre_deflection_for_force(p: &VehicleParams, force: f64) -> f64 {
    let force = force.abs();
    let mut e = force / p.k_t;
    if p.e_t <= 0.0 || !e.is_finite() {
        return e;
    }
    for _ in 0..60 {
        let g = p.k_t * e + p.e_t * e * e * e - force;
        let dg = p.k_t + 3.0 * p.e_t * e * e;
        let step = g / dg;
        e -= step;
        if step.abs() <= 1e-14 * e.abs() {
            break;
        }
    }
    e
}

/// Complex steady-state response per metre of ground amplitude at one frequency.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LinearResponse {
    /// Forcing frequency, Hz.
    pub f_hz: f64,
    /// `X1 / phi0` (body displacement), dimensionless.
    pub x1: Complex<f64>,
    /// `X2 / phi0` (wheel displacement), dimensionless.
    pub x2: Complex<f64>,
    /// Suspension travel `(X1 - X2) / phi0`, dimensionless.
    pub travel: Complex<f64>,
    /// Dynamic tyre force per ground amplitude, N/m.
    pub tyre_force: Complex<f64>,
    /// Body acceleration per ground amplitude, 1/s^2.
    pub body_acc: Complex<f64>,
}

/// Closed-form linear frequency response at `f_hz` (docs/model.md):
/// `X1/phi0 = (ks + s bs) F / det`, `X2/phi0 = (ks + s bs + s^2 M) F / det`, `s = i w`.
pub fn frequency_response(p: &VehicleParams, f_hz: f64) -> LinearResponse {
    let s = Complex::new(0.0, std::f64::consts::TAU * f_hz);
    let tyre = p.k_t + s * p.b_t;
    let susp = p.k_s + s * p.b_s;
    let det = (susp + s * s * p.m_body) * (p.k_s + p.k_t + s * (p.b_s + p.b_t) + s * s * p.m_wheel)
        - susp * susp;
    let x1 = susp * tyre / det;
    let x2 = (susp + s * s * p.m_body) * tyre / det;
    LinearResponse {
        f_hz,
        x1,
        x2,
        travel: x1 - x2,
        tyre_force: tyre * (x2 - 1.0),
        body_acc: s * s * x1,
    }
}
