//! From a period doubling onto the period-doubled branch.

use nalgebra::Matrix4;

use super::palc::continue_from;
use super::{ALONE, Branch, ContinuationSpec, Event};
use crate::error::{QcarError, Result};
use crate::integrate::tangent::monodromy;
use crate::integrate::{ForcingTable, Rk4Member};
use crate::model::{State, state_norm};
use crate::studies::orbit::newton;

/// From a period doubling onto the period-2K branch: Newton on `P^2K` from the event's
/// orbit pushed along the eigenvector of the multiplier near -1, on the side where the
/// new orbit exists, then its continuation to the end of the range.
pub(super) fn switch_branch(
    spec: &ContinuationSpec,
    pd: &Event,
    p_end: f64,
    n: u32,
    progress: &dyn crate::studies::StudyProgress,
) -> Result<Branch> {
    let k = pd.point.period;
    let exc = pd.point.excitation;
    let table = ForcingTable::new(n);
    let member = Rk4Member::new(&spec.vehicle, &exc, &table);
    let (_, m, _) = monodromy(&member, &pd.point.fixed_point, k as u64);
    let a = Matrix4::from_fn(|r, c| m[r][c]);
    // The eigenvector of the multiplier nearest -1: the null vector of DP + I.
    let svd = (a + Matrix4::identity()).svd(true, true);
    let v_t = svd
        .v_t
        .ok_or_else(|| QcarError::Internal("no SVD of DP + I".into()))?;
    let (i_min, _) = svd
        .singular_values
        .iter()
        .enumerate()
        .min_by(|x, y| x.1.total_cmp(y.1))
        .ok_or_else(|| QcarError::Internal("no singular values".into()))?;
    let v: State = std::array::from_fn(|c| v_t[(i_min, c)]);
    let y = pd.point.fixed_point;
    let size = state_norm(&y).max(1e-6);
    let p0 = spec.parameter.value(&exc);
    for (dp, eps) in [(1e-3, 1e-2), (-1e-3, 1e-2), (1e-2, 3e-2), (-1e-2, 3e-2)] {
        let p = p0 * (1.0 + dp);
        let trial_exc = spec.parameter.excitation(p);
        let trial_member = Rk4Member::new(&spec.vehicle, &trial_exc, &table);
        let start: State = std::array::from_fn(|c| y[c] + eps * size * v[c]);
        if let Ok((y2, _, _, _)) = newton(&trial_member, &start, 2 * k as u64, 1e-11, 40) {
            // A new orbit, not the period-K one taken twice.
            let mut once = y2;
            trial_member.run(&mut once, k as u64, &mut ());
            let apart: f64 = state_norm(&std::array::from_fn(|c| once[c] - y2[c])) / size;
            if apart > 1e-4 {
                let doubled = ContinuationSpec {
                    switch_at_period_doubling: false,
                    period: 2 * k,
                    start: Some(y2),
                    ..*spec
                };
                return continue_from(&doubled, (2 * k, ALONE), y2, (p, p_end), n, progress);
            }
        }
    }
    Err(QcarError::Integration(
        "no period-doubled orbit found next to the period doubling".into(),
    ))
}
