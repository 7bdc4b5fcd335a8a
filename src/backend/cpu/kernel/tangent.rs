//! The tangent dynamics of the kernel: a column through one RK4 step with the state's
//! stages, and the Lyapunov vector's renormalisation once a period.

use super::types::*;
use crate::backend::cpu::Real;
use crate::backend::cpu::simd::Vector;

/// The tangent columns of one vector of lanes: the monodromy's four (columns 0..4, in the
/// last K periods) and the Lyapunov vector (column 4, through every period), each
/// `(dx1, dv1, dx2, dv2)`.
#[derive(Clone, Copy)]
pub(in crate::backend::cpu) struct Tangent<V> {
    pub(in crate::backend::cpu) cols: [[V; 4]; 5],
}

/// One tangent column through one RK4 step, with the stages of the state's step: the
/// Jacobian at stage `s` has the tangent stiffnesses `ks[s]` = (k_s + 3 e_s d^2)/m and
/// `kt[s]` = (k_t + 3 e_t e^2)/m of that stage's deflections, and maps a column to
/// `(dv1, -(m/M) dfs, dv2, dfs - dft)` with `dfs = ks (dx1 - dx2) + bs (dv1 - dv2)`,
/// `dft = kt dx2 + bt dv2` (the rows of docs/model.md's J, per unit wheel mass; `kt` and
/// `bt` are zero at a stage where an unilateral tyre is airborne). The same operations as
/// shaders/ensemble.wgsl.
#[inline(always)]
pub(in crate::backend::cpu) fn tangent_column<V: Vector>(
    k: &Splat<V>,
    ks: &[V; 4],
    (kt, bt): (&[V; 4], &[V; 4]),
    c: [V; 4],
    (h, hh, h6): (V, V, V),
) -> [V; 4] {
    // Plain functions and loops, no closures: a closure is a function of its own, not
    // compiled with the kernel's target features, and where it is not inlined its vector
    // operations become calls (the tangent kernels ran 6x slower once).
    let t1 = tangent_rate(k, (ks[0], kt[0], bt[0]), c);
    let t2 = tangent_rate(k, (ks[1], kt[1], bt[1]), tangent_along(hh, &t1, &c));
    let t3 = tangent_rate(k, (ks[2], kt[2], bt[2]), tangent_along(hh, &t2, &c));
    let t4 = tangent_rate(k, (ks[3], kt[3], bt[3]), tangent_along(h, &t3, &c));
    let mut next = c;
    for r in 0..4 {
        next[r] = h6.mul_add(twice_plus(t2[r] + t3[r], t1[r]) + t4[r], c[r]);
    }
    next
}

/// The Jacobian (at a stage with tangent stiffnesses `ks`, `kt` and tyre damping `bt`)
/// times the column `v`: see [`tangent_column`].
#[inline(always)]
pub(in crate::backend::cpu) fn tangent_rate<V: Vector>(
    k: &Splat<V>,
    (ks, kt, bt): (V, V, V),
    v: [V; 4],
) -> [V; 4] {
    let dfs = ks.mul_add(v[0] - v[2], k.bs * (v[1] - v[3]));
    let dft = kt.mul_add(v[2], bt * v[3]);
    [v[1], dfs * k.body_ratio, v[3], dfs - dft]
}

/// `c + a t`, per component.
#[inline(always)]
pub(in crate::backend::cpu) fn tangent_along<V: Vector>(a: V, t: &[V; 4], c: &[V; 4]) -> [V; 4] {
    let mut out = *c;
    for r in 0..4 {
        out[r] = a.mul_add(t[r], c[r]);
    }
    out
}

/// Renormalises every lane's Lyapunov vector (column 4) to unit length and, with
/// `accumulate`, adds the log of its length to the lane's `log_growth` (in f64: once a
/// period, so exact logarithms cost nothing). A lane whose vector is no longer finite
/// gets NaN.
pub(in crate::backend::cpu) fn renormalise<V: Vector>(
    columns: &mut [Tangent<V>],
    log_growth: &mut [f64],
    accumulate: bool,
    scratch: &mut [V::Scalar],
) {
    let width = V::WIDTH;
    let lanes = columns.len() * width;
    let mut parts = [
        vec![0.0f64; lanes],
        vec![0.0; lanes],
        vec![0.0; lanes],
        vec![0.0; lanes],
    ];
    for (r, part) in parts.iter_mut().enumerate() {
        unpack(columns, |t| t.cols[4][r], scratch);
        for (p, v) in part.iter_mut().zip(scratch.iter()) {
            *p = v.to_f64();
        }
    }
    let mut scale = vec![V::Scalar::ZERO; lanes];
    for lane in 0..lanes {
        let norm = (0..4)
            .map(|r| parts[r][lane] * parts[r][lane])
            .sum::<f64>()
            .sqrt();
        if !(norm.is_finite() && norm > 0.0) {
            log_growth[lane] = f64::NAN;
        } else if accumulate {
            log_growth[lane] += norm.ln();
        }
        scale[lane] = V::Scalar::of(1.0 / norm);
    }
    for (i, t) in columns.iter_mut().enumerate() {
        let s = V::load(&scale[i * width..]);
        for r in 0..4 {
            t.cols[4][r] = t.cols[4][r] * s;
        }
    }
}
