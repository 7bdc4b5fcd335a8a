//! Tangent dynamics of the stroboscopic map: the monodromy `DP` (the Jacobian of `K`
//! periods of the discrete RK4 map, integrated with the same stages as the state, so it
//! is exact for that map, not an approximation of the flow's) and the largest Lyapunov
//! exponent from a tangent vector renormalised every period.

use super::MemberStatus;
use super::rk4::Rk4Member;
use crate::model::{Matrix, State};

/// The 4x4 identity.
pub const IDENTITY: Matrix = [
    [1.0, 0.0, 0.0, 0.0],
    [0.0, 1.0, 0.0, 0.0],
    [0.0, 0.0, 1.0, 0.0],
    [0.0, 0.0, 0.0, 1.0],
];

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

/// `m v` for a 4x4 matrix.
pub fn mat_vec(m: &Matrix, v: &State) -> State {
    std::array::from_fn(|r| m[r][0] * v[0] + m[r][1] * v[1] + m[r][2] * v[2] + m[r][3] * v[3])
}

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
        let norm = w.iter().map(|x| x * x).sum::<f64>().sqrt();
        if !(norm.is_finite() && norm > 0.0) {
            return None;
        }
        sum += norm.ln();
        v = w.map(|x| x / norm);
    }
    Some((sum / (periods as f64 * period_s), y))
}
