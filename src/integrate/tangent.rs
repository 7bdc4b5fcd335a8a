//! Tangent dynamics of the stroboscopic map: the monodromy `DP` (the Jacobian of `K`
//! periods of the discrete RK4 map, integrated with the same stages as the state, so it
//! is exact for that map, not an approximation of the flow's) and the largest Lyapunov
//! exponent from a tangent vector renormalised every period.

pub use super::forcing::ForcingParameter;
use super::rk4::Rk4Member;
use super::{MemberStatus, with_avx2};
use crate::model::{Matrix, State, state_norm};

/// The 4x4 identity.
pub const IDENTITY: Matrix = [
    [1.0, 0.0, 0.0, 0.0],
    [0.0, 1.0, 0.0, 0.0],
    [0.0, 0.0, 1.0, 0.0],
    [0.0, 0.0, 0.0, 1.0],
];

with_avx2! {
    /// `periods` periods of the stroboscopic map from `y0` at `t = 0`: `P^k(y0)` and its
    /// Jacobian `D(P^k)(y0)`; a member that runs away stops there (the state and tangent are
    /// then those of its last good step).
    pub fn monodromy(
        member: &Rk4Member<'_>,
        y0: &State,
        periods: u64,
    ) -> (State, Matrix, MemberStatus) {
        let n = member.steps_per_period();
        let (mut y, mut t) = (*y0, IDENTITY);
        for k in 0..periods {
            for i in 0..n {
                let (next, next_t) = member.step_with_tangent(&y, &t, i);
                if member.is_runaway(&next) {
                    return (y, t, MemberStatus::Diverged { period: k });
                }
                (y, t) = (next, next_t);
            }
        }
        (y, t, MemberStatus::Ok)
    }
}

with_avx2! {
    /// [`monodromy`] that also carries the derivatives of the state by forcing parameters:
    /// from `d y0 / d q = sensitivities[k]` at the start (what the caller's start depends on
    /// the parameter `parameters[k]` by), the exact derivative `d P^k(y0) / d q` of the
    /// discrete map at the end. The state and the monodromy are those of [`monodromy`], bit
    /// for bit.
    pub fn monodromy_with_parameters<const P: usize>(
        member: &Rk4Member<'_>,
        y0: &State,
        periods: u64,
        sensitivities: [State; P],
        parameters: &[ForcingParameter; P],
    ) -> (State, Matrix, [State; P], MemberStatus) {
        let n = member.steps_per_period();
        let (mut y, mut t, mut s) = (*y0, IDENTITY, sensitivities);
        for k in 0..periods {
            for i in 0..n {
                let (next, next_t, next_s) =
                    member.step_with_tangent_and_parameters(&y, &t, &s, parameters, i);
                if member.is_runaway(&next) {
                    return (y, t, s, MemberStatus::Diverged { period: k });
                }
                (y, t, s) = (next, next_t, next_s);
            }
        }
        (y, t, s, MemberStatus::Ok)
    }
}

with_avx2! {
    /// [`monodromy_with_parameters`] without the monodromy: the state (bit for bit that of
    /// [`monodromy`]) and the parameter derivatives, for a caller that runs the monodromy
    /// beside it on another core.
    pub fn parameter_derivatives<const P: usize>(
        member: &Rk4Member<'_>,
        y0: &State,
        periods: u64,
        sensitivities: [State; P],
        parameters: &[ForcingParameter; P],
    ) -> (State, [State; P], MemberStatus) {
        let n = member.steps_per_period();
        let (mut y, mut s) = (*y0, sensitivities);
        for k in 0..periods {
            for i in 0..n {
                let (next, next_s) = member.step_with_parameters(&y, &s, parameters, i);
                if member.is_runaway(&next) {
                    return (y, s, MemberStatus::Diverged { period: k });
                }
                (y, s) = (next, next_s);
            }
        }
        (y, s, MemberStatus::Ok)
    }
}

/// `m v` for a 4x4 matrix.
pub fn mat_vec(m: &Matrix, v: &State) -> State {
    std::array::from_fn(|r| m[r][0] * v[0] + m[r][1] * v[1] + m[r][2] * v[2] + m[r][3] * v[3])
}

with_avx2! {
    /// The largest Lyapunov exponent (1/s) over `periods` periods from `y0`: a tangent vector
    /// carried by the tangent map, renormalised at the end of every period, its growth averaged
    /// over the time `periods T`. Returns the end state too; `None` for a member that runs
    /// away.
    pub fn largest_lyapunov(
        member: &Rk4Member<'_>,
        y0: &State,
        periods: u64,
        period_s: f64,
    ) -> Option<(f64, State)> {
        let n = member.steps_per_period();
        let mut y = *y0;
        // A direction no special orbit picks: every component excited.
        let mut v: State = [0.5, 0.5, 0.5, 0.5];
        let mut sum = 0.0;
        for _ in 0..periods {
            let mut t = IDENTITY;
            for i in 0..n {
                let (next, next_t) = member.step_with_tangent(&y, &t, i);
                if member.is_runaway(&next) {
                    return None;
                }
                (y, t) = (next, next_t);
            }
            let w = mat_vec(&t, &v);
            let norm = state_norm(&w);
            if !(norm.is_finite() && norm > 0.0) {
                return None;
            }
            sum += norm.ln();
            v = w.map(|x| x / norm);
        }
        Some((sum / (periods as f64 * period_s), y))
    }
}
