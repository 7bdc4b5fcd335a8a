//! The dimensionless form of docs/model.md: time in forcing periods `tau = t/T`, length
//! `X = x/L` with `L = sqrt(ks/|es|)`.
//!
//! ```text
//! X1'' = -ls2T2 (D + s D^3) - asT D'
//! X2'' =  mu [ls2T2 (D + s D^3) + asT D'] - lt2T2 (E + eps E^3) - atT (X2' - Phi')
//! D = X1 - X2, E = X2 - Phi, Phi = I sin(2 pi tau), Phi' = 2 pi I cos(2 pi tau)
//! ```
//!
//! `s = sign(es)` is +1 for the hardening springs of the case study; it lets a softening
//! suspension (`es < 0`) use the same form.

use super::dynamics::State;
use super::params::{Excitation, VehicleParams};
use crate::error::{QcarError, Result};

/// The seven dimensionless groups.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Groups {
    /// `ks T^2 / M`.
    pub ls2t2: f64,
    /// `bs T / M`.
    pub ast: f64,
    /// `M / m`.
    pub mu: f64,
    /// `kt T^2 / m`.
    pub lt2t2: f64,
    /// `bt T / m`.
    pub att: f64,
    /// `(et/kt) / (|es|/ks)`.
    pub eps: f64,
    /// `phi0 / L`.
    pub i: f64,
}

/// Names of the groups as docs/model.md prints them, in the order of [`Groups::values`].
pub const GROUP_NAMES: [&str; 7] = ["ls2T2", "asT", "mu", "lt2T2", "atT", "eps", "I"];

impl Groups {
    /// Values in the order of [`GROUP_NAMES`].
    pub fn values(&self) -> [f64; 7] {
        [
            self.ls2t2, self.ast, self.mu, self.lt2t2, self.att, self.eps, self.i,
        ]
    }
}

/// Dimensionless description of one (vehicle, excitation) pair, with the scales that
/// convert back to SI.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Dimensionless {
    /// The seven groups.
    pub groups: Groups,
    /// `sign(es)`: +1 hardening, -1 softening suspension.
    pub suspension_sign: f64,
    /// Length scale `L = sqrt(ks/|es|)`, m.
    pub length: f64,
    /// Time scale `T = 1/f`, s.
    pub period: f64,
}

impl Dimensionless {
    /// Groups and scales of `params` forced by `exc`. Needs `es != 0` (`L` is infinite
    /// for a linear suspension).
    pub fn from_si(params: &VehicleParams, exc: &Excitation) -> Result<Self> {
        params.validate()?;
        exc.validate()?;
        if params.e_s == 0.0 {
            return Err(QcarError::invalid(
                "e_s",
                params.e_s,
                "non-zero for the dimensionless form (L = sqrt(k_s/|e_s|))",
            ));
        }
        let t = exc.period();
        let l = (params.k_s / params.e_s.abs()).sqrt();
        let groups = Groups {
            ls2t2: params.k_s * t * t / params.m_body,
            ast: params.b_s * t / params.m_body,
            mu: params.m_body / params.m_wheel,
            lt2t2: params.k_t * t * t / params.m_wheel,
            att: params.b_t * t / params.m_wheel,
            eps: (params.e_t / params.k_t) / (params.e_s.abs() / params.k_s),
            i: exc.phi0 / l,
        };
        Ok(Dimensionless {
            groups,
            suspension_sign: params.e_s.signum(),
            length: l,
            period: t,
        })
    }

    /// Back to SI, given the body mass `m_body` (kg) that the groups do not fix.
    pub fn to_si(&self, m_body: f64) -> (VehicleParams, Excitation) {
        let g = &self.groups;
        let (t, l) = (self.period, self.length);
        let m_wheel = m_body / g.mu;
        let k_s = g.ls2t2 * m_body / (t * t);
        let k_t = g.lt2t2 * m_wheel / (t * t);
        let e_s = self.suspension_sign * k_s / (l * l);
        let params = VehicleParams {
            m_body,
            m_wheel,
            k_s,
            b_s: g.ast * m_body / t,
            e_s,
            k_t,
            b_t: g.att * m_wheel / t,
            e_t: g.eps * k_t * e_s.abs() / k_s,
            // Gravity and contact have no dimensionless group (the smooth model's
            // dynamics do not depend on them).
            ..VehicleParams::default()
        };
        (
            params,
            Excitation {
                phi0: g.i * l,
                f: 1.0 / t,
            },
        )
    }

    /// SI state to dimensionless: `X = x/L`, `X' = v T/L`.
    pub fn state_to_dimensionless(&self, y: &State) -> State {
        let (l, t) = (self.length, self.period);
        [y[0] / l, y[1] * t / l, y[2] / l, y[3] * t / l]
    }

    /// Dimensionless state to SI: `x = L X`, `v = (L/T) X'`.
    pub fn state_to_si(&self, y: &State) -> State {
        let (l, t) = (self.length, self.period);
        [y[0] * l, y[1] * l / t, y[2] * l, y[3] * l / t]
    }

    /// `dY/dtau` with `sin_2pi_tau = sin(2 pi tau)`, `cos_2pi_tau = cos(2 pi tau)`.
    pub fn derivative(&self, y: &State, sin_2pi_tau: f64, cos_2pi_tau: f64) -> State {
        let g = &self.groups;
        let [x1, v1, x2, v2] = *y;
        let phi = g.i * sin_2pi_tau;
        let phid = std::f64::consts::TAU * g.i * cos_2pi_tau;
        let d = x1 - x2;
        let dd = v1 - v2;
        let susp = g.ls2t2 * (d + self.suspension_sign * d * d * d) + g.ast * dd;
        let e = x2 - phi;
        let tyre = g.lt2t2 * (e + g.eps * e * e * e) + g.att * (v2 - phid);
        [v1, -susp, v2, g.mu * susp - tyre]
    }
}
