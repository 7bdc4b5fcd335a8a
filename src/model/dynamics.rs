//! Right-hand side of the SI model and the derived outputs users want.
//!
//! ```text
//! d = x1 - x2, e = x2 - phi
//! F_s = ks d + es d^3 + bs (v1 - v2)
//! F_t = kt e + et e^3 + bt (v2 - phidot)
//! M x1'' = -F_s,   m x2'' = F_s - F_t
//! ```
//!
//! With unilateral contact the tyre force used is `min(F_t, W)`, `W = (M + m) g` the
//! static wheel load: a tyre can only push (docs/model.md, "Wheel lift-off"). The
//! right-hand side stays continuous; its Jacobian loses the tyre's terms while the wheel
//! is airborne.
//!
//! [`Coefficients`] is the textbook form the reference integrator uses. The ensemble
//! kernels (the CPU backend's and `shaders/ensemble.wgsl`) use the factored
//! [`KernelConstants`], which round differently by a few ulps.

use super::params::{Contact, VehicleParams};

/// State `y = (x1 m, v1 m/s, x2 m, v2 m/s)`: displacements of body and wheel from static
/// equilibrium and their velocities.
pub type State = [f64; 4];

/// The Euclidean norm of a state (mixed units: for relative sizes and distances only).
pub fn state_norm(y: &State) -> f64 {
    y.iter().map(|v| v * v).sum::<f64>().sqrt()
}

/// The Euclidean distance between two states (mixed units, as [`state_norm`]).
pub fn state_distance(a: &State, b: &State) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y) * (x - y))
        .sum::<f64>()
        .sqrt()
}

/// Model constants in the form the integrators use (reciprocal masses, so a step has
/// no division).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Coefficients {
    /// `1/M`, 1/kg.
    pub inv_m_body: f64,
    /// `1/m`, 1/kg.
    pub inv_m_wheel: f64,
    /// `ks`, N/m.
    pub k_s: f64,
    /// `bs`, N s/m.
    pub b_s: f64,
    /// `es`, N/m^3.
    pub e_s: f64,
    /// `kt`, N/m.
    pub k_t: f64,
    /// `bt`, N s/m.
    pub b_t: f64,
    /// `et`, N/m^3.
    pub e_t: f64,
    /// The static wheel load `W = (M + m) g`, N.
    pub wheel_load: f64,
    /// Whether the tyre force is clamped at `W` (unilateral contact).
    pub unilateral: bool,
}

impl From<&VehicleParams> for Coefficients {
    fn from(p: &VehicleParams) -> Self {
        Coefficients {
            inv_m_body: 1.0 / p.m_body,
            inv_m_wheel: 1.0 / p.m_wheel,
            k_s: p.k_s,
            b_s: p.b_s,
            e_s: p.e_s,
            k_t: p.k_t,
            b_t: p.b_t,
            e_t: p.e_t,
            wheel_load: p.wheel_load(),
            unilateral: p.contact == Contact::Unilateral,
        }
    }
}

/// The constants of the ensemble kernels (CPU and GPU): forces per unit wheel mass, so
/// that with `d = x1 - x2`, `e = x2 - phi`
///
/// `fs/m = d (k_s/m + e_s/m d^2) + b_s/m (v1 - v2)`, likewise `ft/m`,
/// `x2'' = fs/m - ft/m`, `x1'' = (fs/m) (-m/M)`:
///
/// the forces of [`Coefficients::forces`] in fewer operations (four multiply-adds and
/// two products per force), rounded differently by a few ulps. The tyre force over `m`
/// used is `min(ft/m, tyre_clamp)`: `W/m` with unilateral contact, the largest finite
/// real otherwise (so a smooth run's finite forces pass unchanged, bit for bit, with no
/// branch).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct KernelConstants {
    /// `-m/M`.
    pub body_ratio: f64,
    /// `m`, kg (turns the tyre force per unit wheel mass back into newtons).
    pub m_wheel: f64,
    /// `k_s/m`, 1/s^2.
    pub k_s: f64,
    /// `b_s/m`, 1/s.
    pub b_s: f64,
    /// `e_s/m`, 1/(m^2 s^2).
    pub e_s: f64,
    /// `k_t/m`, 1/s^2.
    pub k_t: f64,
    /// `b_t/m`, 1/s.
    pub b_t: f64,
    /// `e_t/m`, 1/(m^2 s^2).
    pub e_t: f64,
    /// `W/m`, m/s^2: beyond it the tyre has left the road (or, with smooth contact, would).
    pub wheel_load: f64,
    /// Whether the tyre force over `m` is clamped at `wheel_load` (unilateral contact);
    /// the kernels clamp at the largest finite real otherwise.
    pub unilateral: bool,
}

impl From<&VehicleParams> for KernelConstants {
    fn from(p: &VehicleParams) -> Self {
        let m = p.m_wheel;
        KernelConstants {
            body_ratio: -m / p.m_body,
            m_wheel: m,
            k_s: p.k_s / m,
            b_s: p.b_s / m,
            e_s: p.e_s / m,
            k_t: p.k_t / m,
            b_t: p.b_t / m,
            e_t: p.e_t / m,
            wheel_load: p.wheel_load() / m,
            unilateral: p.contact == Contact::Unilateral,
        }
    }
}

/// Everything the right-hand side computes at one instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Forces {
    /// Suspension deflection (travel) `d = x1 - x2`, m.
    pub travel: f64,
    /// Suspension force `F_s`, N.
    pub suspension_force: f64,
    /// Tyre deflection `e = x2 - phi`, m.
    pub tyre_deflection: f64,
    /// Dynamic tyre force `F_t`, N (deviation from the static wheel load): the force the
    /// wheel feels, `min(F_t, W)` with unilateral contact.
    pub tyre_force: f64,
    /// `F_t > W` (before any clamp): the wheel is airborne (unilateral contact), or a real
    /// tyre would be (smooth contact, where the tyre pulls the wheel down instead).
    pub contact_lost: bool,
    /// Body acceleration `x1''`, m/s^2.
    pub body_acc: f64,
    /// Wheel acceleration `x2''`, m/s^2.
    pub wheel_acc: f64,
}

impl Coefficients {
    /// Forces and accelerations at state `y` with ground displacement `phi` (m) and
    /// ground velocity `phid` (m/s).
    #[inline(always)]
    pub fn forces(&self, y: &State, phi: f64, phid: f64) -> Forces {
        let [x1, v1, x2, v2] = *y;
        let d = x1 - x2;
        let fs = self.k_s * d + self.e_s * d * d * d + self.b_s * (v1 - v2);
        let e = x2 - phi;
        let ft_free = self.k_t * e + self.e_t * e * e * e + self.b_t * (v2 - phid);
        let contact_lost = ft_free > self.wheel_load;
        // Not `min`: while in contact the force is the smooth one bit for bit.
        let ft = if self.unilateral && contact_lost {
            self.wheel_load
        } else {
            ft_free
        };
        Forces {
            travel: d,
            suspension_force: fs,
            tyre_deflection: e,
            tyre_force: ft,
            contact_lost,
            body_acc: -fs * self.inv_m_body,
            wheel_acc: (fs - ft) * self.inv_m_wheel,
        }
    }

    /// The dynamic tyre force before any clamp, `kt e + et e^3 + bt (v2 - phid)` (N): its
    /// crossing of the wheel load is a contact switch.
    pub fn free_tyre_force(&self, y: &State, phi: f64, phid: f64) -> f64 {
        let e = y[2] - phi;
        self.k_t * e + self.e_t * e * e * e + self.b_t * (y[3] - phid)
    }

    /// The time derivative `y' = (v1, x1'', v2, x2'')`.
    #[inline(always)]
    pub fn derivative(&self, y: &State, phi: f64, phid: f64) -> State {
        let f = self.forces(y, phi, phid);
        [y[1], f.body_acc, y[3], f.wheel_acc]
    }
}

/// The Jacobian of the time derivative with respect to the state, `J[r][c] = d y'_r / d y_c`
/// (1/s^2 and 1/s entries), from the tangent stiffnesses `ks + 3 es d^2` and `kt + 3 et e^2`,
/// at ground input `phi` (m), `phid` (m/s).
///
/// With unilateral contact and the wheel airborne (`F_t > W`) the clamped tyre force is
/// constant, so the tyre's stiffness and damping drop out: the one-sided Jacobian of the
/// piece the state is on. The right-hand side is continuous across the switch, so a
/// transversal crossing adds no saltation term and the monodromy is the product of the
/// pieces' flows (docs/model.md, "Wheel lift-off").
pub fn jacobian_of(c: &Coefficients, y: &State, phi: f64, phid: f64) -> Matrix {
    let d = y[0] - y[2];
    let e = y[2] - phi;
    let ks = c.k_s + 3.0 * c.e_s * d * d;
    let airborne = c.unilateral && c.forces(y, phi, phid).contact_lost;
    let (kt, bt) = if airborne {
        (0.0, 0.0)
    } else {
        (c.k_t + 3.0 * c.e_t * e * e, c.b_t)
    };
    let (im, iw) = (c.inv_m_body, c.inv_m_wheel);
    [
        [0.0, 1.0, 0.0, 0.0],
        [-ks * im, -c.b_s * im, ks * im, c.b_s * im],
        [0.0, 0.0, 0.0, 1.0],
        [ks * iw, c.b_s * iw, -(ks + kt) * iw, -(c.b_s + bt) * iw],
    ]
}

/// How the wheel's acceleration depends on the ground input at state `y`, ground `phi`
/// (m) and `phid` (m/s): `(d x2''/d phi, d x2''/d phid)` = `((kt + 3 et e^2)/m, bt/m)`
/// (1/s^2, 1/s), the tyre's tangent stiffness and damping as [`jacobian_of`] takes
/// them; zero while airborne with unilateral contact (the clamped force does not see the
/// ground). The body's acceleration does not depend on the ground.
#[inline(always)]
pub fn ground_sensitivity_of(c: &Coefficients, y: &State, phi: f64, phid: f64) -> (f64, f64) {
    if c.unilateral && c.forces(y, phi, phid).contact_lost {
        return (0.0, 0.0);
    }
    let e = y[2] - phi;
    let kt = c.k_t + 3.0 * c.e_t * e * e;
    (kt * c.inv_m_wheel, c.b_t * c.inv_m_wheel)
}

/// A 4x4 matrix, row-major (the tangent of the state, `Y[r][c] = d y_r / d y0_c`).
pub type Matrix = [[f64; 4]; 4];

impl Coefficients {
    /// The trace of the Jacobian, `-(bs/M + (bs + bt)/m)` (1/s), the same at every state:
    /// by Liouville's formula a flow over a time `t` scales volumes by `exp(trace t)`.
    pub fn jacobian_trace(&self) -> f64 {
        -(self.b_s * self.inv_m_body + (self.b_s + self.b_t) * self.inv_m_wheel)
    }

    /// The trace's time average over a motion that is airborne a fraction `airborne` of
    /// the time (1/s): with unilateral contact an airborne wheel loses the tyre damping
    /// `bt/m` from the trace; with smooth contact the trace never changes. (The fraction is
    /// sampled at the RK4 steps, so this is exact to O(h) near the switches.)
    pub fn mean_jacobian_trace(&self, airborne: f64) -> f64 {
        let lift = if self.unilateral { airborne } else { 0.0 };
        self.jacobian_trace() + lift * self.b_t * self.inv_m_wheel
    }
}

/// Number of tracked observables.
pub const N_OBSERVABLES: usize = 5;

/// The five observables whose extremes the ensemble engines track, in this order, as CSV
/// column stems with their units: body and wheel displacement (m), suspension travel
/// (m), dynamic tyre force (N), body acceleration (m/s^2). Every CSV writer builds its
/// `amp_`, `_min` and `_max` columns from this one list.
pub const OBSERVABLE_COLUMNS: [(&str, &str); N_OBSERVABLES] = [
    ("x1", "m"),
    ("x2", "m"),
    ("travel", "m"),
    ("tyre_force", "n"),
    ("body_acc", "m_s2"),
];

/// The tracked observables (x1 m, x2 m, travel m, tyre force N, body acceleration m/s^2)
/// at state `y` and ground input (`phi` m, `phid` m/s).
#[inline(always)]
pub fn observables(c: &Coefficients, y: &State, phi: f64, phid: f64) -> [f64; N_OBSERVABLES] {
    let f = c.forces(y, phi, phid);
    [y[0], y[2], f.travel, f.tyre_force, f.body_acc]
}

/// True when `y` is not finite or |x1| or |x2| exceeds `limit` (m). Written so that NaN
/// fails the test.
#[inline(always)]
pub fn is_runaway(y: &State, limit: f64) -> bool {
    !(y[0].abs() <= limit && y[2].abs() <= limit && y[1].is_finite() && y[3].is_finite())
}
