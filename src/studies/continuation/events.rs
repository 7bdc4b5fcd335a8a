//! Events on a branch: the test functions, their zeros, and the check with twice the steps.

use nalgebra::Matrix4;

use super::map::ScaledMap;
use super::palc::{Converged, Mat5, Vec5, correct};
use super::{ContinuationSpec, Event, EventKind};
use crate::error::{QcarError, Result};
use crate::model::{Matrix, State};
use crate::studies::orbit::multipliers;

/// Test functions whose sign changes mark the events: `det(DP - I)`, `det(DP + I)` and
/// the product of `|mu|^2 - 1` over complex pairs (with their number, so that a pair
/// that turns real is not taken for a crossing).
pub(super) fn test_functions(m: &Matrix) -> ([f64; 3], usize) {
    let a = Matrix4::from_fn(|r, c| m[r][c]);
    let fold = (a - Matrix4::identity()).determinant();
    let flip = (a + Matrix4::identity()).determinant();
    let mu = multipliers(m);
    let mut ns = 1.0;
    let mut pairs = 0;
    for w in mu.iter().filter(|w| w.im > 1e-9 * w.norm().max(1e-300)) {
        ns *= w.norm_sqr() - 1.0;
        pairs += 1;
    }
    ([fold, flip, ns], pairs)
}

/// Locates the zero of test function `k` between `here` and the point `ds` further on,
/// by regula falsi on the step (each trial a corrected point of the branch), to 1e-10 in
/// the parameter; then checks it with twice the steps per period.
pub(super) fn locate(
    map: &ScaledMap,
    spec: &ContinuationSpec,
    (here, dir, row): (&Converged, &Vec5, &Vec5),
    ds: f64,
    k: usize,
    kind: EventKind,
    after_point: usize,
) -> Result<Event> {
    let at = |s: f64| -> Result<(Converged, f64)> {
        let c = correct(map, &(here.u + dir * s), row)?;
        let value = test_functions(&c.monodromy).0[k];
        Ok((c, value))
    };
    let (mut a, mut fa) = (0.0, test_functions(&here.monodromy).0[k]);
    let (mut b, mut fb) = (ds, at(ds)?.1);
    let mut best = here.clone();
    let mut side = 0;
    for _ in 0..60 {
        // Illinois: regula falsi that halves a stale end's value.
        let s = (a * fb - b * fa) / (fb - fa);
        let s = if s.is_finite() && s > a.min(b) && s < a.max(b) {
            s
        } else {
            0.5 * (a + b)
        };
        let (c, fs) = at(s)?;
        let moved = (c.u[4] - best.u[4]).abs();
        best = c;
        if fs.signum() == fa.signum() {
            (a, fa) = (s, fs);
            if side == -1 {
                fb *= 0.5;
            }
            side = -1;
        } else {
            (b, fb) = (s, fs);
            if side == 1 {
                fa *= 0.5;
            }
            side = 1;
        }
        // The parameter to 1e-11 (relative, lambda being a logarithm), or an exact zero.
        if moved <= 1e-11 || fs == 0.0 || (b - a).abs() <= 1e-14 {
            break;
        }
    }
    let point = map.point(
        &[best.u[0], best.u[1], best.u[2], best.u[3]],
        best.u[4],
        &best.monodromy,
    );
    let doubled = check_with_double_steps(map, spec, &best, k).ok();
    Ok(Event {
        kind,
        point,
        after_point,
        parameter_at_double_steps: doubled,
    })
}

/// The event again with twice the steps per period: Newton on `G = 0` and the test
/// function `= 0` together in `(z, lambda)`, from the event found (the test function's
/// gradient by differences); returns the parameter value.
pub(super) fn check_with_double_steps(
    map: &ScaledMap,
    spec: &ContinuationSpec,
    event: &Converged,
    k: usize,
) -> Result<f64> {
    let fine = ScaledMap::new(spec, 2 * map.table.steps_per_period(), map.period as usize);
    let mut u = event.u;
    let psi = |u: &Vec5| -> Result<f64> {
        let e = fine.evaluate(&[u[0], u[1], u[2], u[3]], u[4])?;
        Ok(test_functions(&e.monodromy).0[k])
    };
    for _ in 0..12 {
        let z: State = [u[0], u[1], u[2], u[3]];
        let (e, gl) = fine.evaluate_with_parameter_derivative(&z, u[4])?;
        let value = test_functions(&e.monodromy).0[k];
        let mut grad = Vec5::zeros();
        for c in 0..5 {
            let h = 1e-6 * u[c].abs().max(1e-3);
            let mut up = u;
            up[c] += h;
            grad[c] = (psi(&up)? - value) / h;
        }
        let a = Mat5::from_fn(|r, c| match (r, c) {
            (4, c) => grad[c],
            (r, 4) => gl[r],
            (r, c) => e.dg[r][c],
        });
        let mut rhs = Vec5::zeros();
        for c in 0..4 {
            rhs[c] = -e.g[c];
        }
        rhs[4] = -value;
        let du = a
            .lu()
            .solve(&rhs)
            .ok_or_else(|| QcarError::Integration("singular event system".into()))?;
        u += du;
        if du[4].abs() <= 1e-12 && du.norm() <= 1e-10 * u.norm() {
            return Ok(u[4].exp());
        }
    }
    Err(QcarError::Integration(
        "the event did not converge with twice the steps".into(),
    ))
}
