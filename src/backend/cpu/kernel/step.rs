//! One RK4 step of a vector of lanes: the suspension and tyre forces, the samples that
//! refine the extremes, and the step itself with its tangent columns.

use super::tangent::*;
use super::types::*;
use crate::backend::cpu::simd::Vector;
use crate::model::N_OBSERVABLES;

/// The accelerations of body and wheel, the suspension travel, the tyre force over m
/// used (m/s^2), the tyre deflection (m) and the unclamped tyre force over m, at a state
/// and the ground input `phi0 sin`,
/// `phi0 omega cos` given as `-phi0`, `sin`, `-phi0 omega`, `cos` (so that each ground
/// term is one multiply-add).
///
/// The forces in the factored form of `KernelConstants` (src/model/dynamics.rs), the same
/// operations as shaders/ensemble.wgsl. With `CLAMP` the tyre force is clamped at
/// `tyre_clamp` (unilateral contact at W/m; smooth contact's clamp is the largest finite
/// real, which leaves every finite force as it is). Without it, smooth contact's result
/// differs only where the free tyre force is +infinity, and there the state turns
/// non-finite (see [`run_block`]); callers pass `CLAMP` for unilateral contact.
#[inline(always)]
pub(in crate::backend::cpu) fn accel_with<V: Vector, const CLAMP: bool>(
    k: &Splat<V>,
    (x1, v1, x2, v2): (V, V, V, V),
    neg_phi0: V,
    sin: V,
    neg_pw: V,
    cos: V,
) -> (V, V, V, V, V, V) {
    debug_assert!(CLAMP || !k.unilateral, "unilateral contact clamps");
    let d = x1 - x2;
    let fs = d.mul_add(k.es.mul_add(d * d, k.ks), k.bs * (v1 - v2));
    let e = neg_phi0.mul_add(sin, x2);
    let ft_free = e.mul_add(k.et.mul_add(e * e, k.kt), k.bt * neg_pw.mul_add(cos, v2));
    // Clamp first: min returns its second operand unless the first is smaller, so a NaN
    // force stays NaN, as it was before the clamp existed.
    let ft = if CLAMP {
        k.tyre_clamp.min(ft_free)
    } else {
        ft_free
    };
    (fs * k.body_ratio, fs - ft, d, ft, e, ft_free)
}

/// Where a sample lies in the recorded window.
#[derive(Clone, Copy)]
pub(in crate::backend::cpu) struct Sample {
    /// Two earlier samples exist (index >= 2), so an extremum at the previous sample can
    /// be refined.
    pub(in crate::backend::cpu) warm: bool,
    /// The parity of the sample's index in the window.
    pub(in crate::backend::cpu) parity: usize,
    /// The sample must enter the extremes even if it lies on a monotone stretch: it is
    /// one of the first two or the last of the window (or of a lane that stops).
    pub(in crate::backend::cpu) force: bool,
}

/// Enters the observables `obs` (at the start of a step) of one vector of lanes into the
/// extremes, with the reference's rule (src/analysis/extrema.rs): each sample counts,
/// except that an extremum at the previous sample counts as its parabola vertex.
///
/// A sample on a strictly monotone stretch (pa < pb < v or pa > pb > v) is skipped: it
/// cannot change the result, since a rising one is outdone by a later sample or vertex
/// (the next non-monotone step passes the filter, and the window's last sample is
/// forced), and a falling one by an earlier one (symmetrically for the minimum). So the
/// maxima and minima are exactly the reference's, and the common step costs only the
/// filter. `alive`: lanes that were running at this sample (`None`: all of them).
#[inline(always)]
pub(in crate::backend::cpu) fn record<V: Vector>(
    k: &Splat<V>,
    x: &mut Extremes<V>,
    obs: [V; N_OBSERVABLES],
    alive: Option<V::Mask>,
    sample: Sample,
) {
    // (Matches and plain functions, not closures or function values: a closure is a
    // function of its own, not compiled with the kernel's target features, and where it
    // is not inlined its vector operations become calls.)
    let all_alive = match alive {
        Some(a) => V::all(a),
        None => true,
    };
    let [r0, r1] = &mut x.ring;
    // Slot `parity` holds the sample two steps back (and takes this one); the other the
    // previous sample. Diverged lanes never update their extremes again, so their samples
    // need no blend.
    let (older, newer) = if sample.parity == 0 {
        (r0, &*r1)
    } else {
        (r1, &*r0)
    };
    // A peak or trough at `pb` needs pb - pa and pb - v of one sign (or a zero): a
    // cheap test that passes every lane the exact test below can pass. (Only running
    // lanes count: a diverged lane's frozen samples are flat.) One branch for the five
    // observables: on most steps none of them turns in any lane.
    let mut turning = [false; N_OBSERVABLES];
    if sample.warm {
        let t0 = turns(k, older[0], newer[0], obs[0]);
        let t1 = turns(k, older[1], newer[1], obs[1]);
        let t2 = turns(k, older[2], newer[2], obs[2]);
        let t3 = turns(k, older[3], newer[3], obs[3]);
        let t4 = turns(k, older[4], newer[4], obs[4]);
        if V::any(running_in::<V>(t0 | t1 | t2 | t3 | t4, alive)) {
            turning = [
                V::any(running_in::<V>(t0, alive)),
                V::any(running_in::<V>(t1, alive)),
                V::any(running_in::<V>(t2, alive)),
                V::any(running_in::<V>(t3, alive)),
                V::any(running_in::<V>(t4, alive)),
            ];
        }
    }
    for c in 0..N_OBSERVABLES {
        let (pa, pb, v) = (older[c], newer[c], obs[c]);
        older[c] = v;
        let turning = turning[c];
        if !(turning || sample.force) {
            continue;
        }
        let (mut hi, mut lo) = (v, v);
        if turning {
            let curvature = (pb + pb) - pa - v;
            let peak = pb.ge(pa) & pb.ge(v) & curvature.gt(k.zero);
            let trough = pb.le(pa) & pb.le(v) & curvature.lt(k.zero);
            let extremum = peak | trough;
            if V::any(extremum) {
                let slope = v - pa;
                let denominator = V::select(extremum, k.eight * curvature, k.one);
                let vertex = pb + slope * slope / denominator;
                hi = V::select(peak, vertex, v);
                lo = V::select(trough, vertex, v);
            }
        }
        let (mx, mn) = (x.mx[c], x.mn[c]);
        match alive {
            Some(alive) if !all_alive => {
                x.mx[c] = V::select(alive, mx.max(hi), mx);
                x.mn[c] = V::select(alive, mn.min(lo), mn);
            }
            _ => {
                x.mx[c] = mx.max(hi);
                x.mn[c] = mn.min(lo);
            }
        }
    }
}

/// The lanes of `m` that are running (`alive`; `None`: all of them).
#[inline(always)]
pub(in crate::backend::cpu) fn running_in<V: Vector>(
    m: V::Mask,
    alive: Option<V::Mask>,
) -> V::Mask {
    match alive {
        Some(a) => m & a,
        None => m,
    }
}

/// The lanes where the sample `pb` between `pa` and `v` may be a peak or trough.
#[inline(always)]
pub(in crate::backend::cpu) fn turns<V: Vector>(k: &Splat<V>, pa: V, pb: V, v: V) -> V::Mask {
    ((pb - pa) * (pb - v)).ge(k.zero)
}

/// One RK4 step of every vector of lanes; with `RECORD`, the observables at the starting
/// state enter the extremes (`window` says where this sample lies in the recorded window);
/// with `MONO` the monodromy's columns and with `LYAP` the Lyapunov vector of `tangents`
/// go through the same stages. The state, constants and extremes are arrays of vectors,
/// so the loop has no index arithmetic or bounds checks (without tangents).
///
/// `CHECKED` steps test every lane for divergence and stop it at its last good state.
/// Unchecked steps (every lane running) only carry the largest |x1|, |x2| in `worst`, for
/// [`run_block`]'s test at the period's end. Without `CLAMP` the tyre force is not
/// clamped (only for unchecked steps with smooth contact, whose clamp is the largest
/// finite real).
#[inline(always)]
#[allow(clippy::too_many_arguments)]
pub(in crate::backend::cpu) fn step<
    V: Vector,
    const CHECKED: bool,
    const CLAMP: bool,
    const RECORD: bool,
    const MONO: bool,
    const LYAP: bool,
>(
    k: &Splat<V>,
    lanes: &mut [Lanes<V>],
    constants: &[LaneConstants<V>],
    extremes: &mut [Extremes<V>],
    tangents: &mut [Tangent<V>],
    f: &StepForcing<V>,
    window: Sample,
) {
    for (index, ((s, c), x)) in lanes
        .iter_mut()
        .zip(constants)
        .zip(extremes.iter_mut())
        .enumerate()
    {
        let Lanes {
            x1,
            v1,
            x2,
            v2,
            alive,
            worst,
        } = *s;
        let LaneConstants {
            neg_phi0: np,
            neg_pw: nw,
            h,
            hh,
            h6,
        } = *c;
        let (a11, a21, d, ft, e1, free1) =
            accel_with::<V, CLAMP>(k, (x1, v1, x2, v2), np, f.s0, nw, f.c0);
        let (x1b, v1b, x2b, v2b) = (
            hh.mul_add(v1, x1),
            hh.mul_add(a11, v1),
            hh.mul_add(v2, x2),
            hh.mul_add(a21, v2),
        );
        let (a12, a22, d2, _, e2, free2) =
            accel_with::<V, CLAMP>(k, (x1b, v1b, x2b, v2b), np, f.sm, nw, f.cm);
        let (x1c, v1c, x2c, v2c) = (
            hh.mul_add(v1b, x1),
            hh.mul_add(a12, v1),
            hh.mul_add(v2b, x2),
            hh.mul_add(a22, v2),
        );
        // The final combination's partial sums are formed as soon as their terms exist
        // (the same operations in the same order as `h6 (k1 + 2 (k2 + k3) + k4)`): fewer
        // values live across the stages, so fewer spills in the hot loop.
        let (sv1, sv2) = (v1b + v1c, v2b + v2c);
        let (a13, a23, d3, _, e3, free3) =
            accel_with::<V, CLAMP>(k, (x1c, v1c, x2c, v2c), np, f.sm, nw, f.cm);
        let (sa1, sa2) = (twice_plus(a12 + a13, a11), twice_plus(a22 + a23, a21));
        let (x1d, v1d, x2d, v2d) = (
            h.mul_add(v1c, x1),
            h.mul_add(a13, v1),
            h.mul_add(v2c, x2),
            h.mul_add(a23, v2),
        );
        let (sv1, sv2) = (twice_plus(sv1, v1), twice_plus(sv2, v2));
        let (a14, a24, d4, _, e4, free4) =
            accel_with::<V, CLAMP>(k, (x1d, v1d, x2d, v2d), np, f.s1, nw, f.c1);
        if MONO || LYAP {
            // (Loops, not closures: see `tangent_column`.)
            let (deflections, tyre) = ([d, d2, d3, d4], [e1, e2, e3, e4]);
            let (mut ks, mut kt) = ([k.ks; 4], [k.kt; 4]);
            for s in 0..4 {
                ks[s] = k.es3.mul_add(deflections[s] * deflections[s], k.ks);
                kt[s] = k.et3.mul_add(tyre[s] * tyre[s], k.kt);
            }
            let mut bt = [k.bt; 4];
            if k.unilateral {
                // Airborne stages (the force at its clamp) lose the tyre's terms.
                for (s, free) in [free1, free2, free3, free4].into_iter().enumerate() {
                    let airborne = free.gt(k.tyre_clamp);
                    kt[s] = V::select(airborne, k.zero, kt[s]);
                    bt[s] = V::select(airborne, k.zero, bt[s]);
                }
            }
            let t = &mut tangents[index];
            let first = if MONO { 0 } else { 4 };
            let last = if LYAP { 5 } else { 4 };
            for col in &mut t.cols[first..last] {
                *col = tangent_column(k, &ks, (&kt, &bt), *col, (h, hh, h6));
            }
        }
        let n1 = h6.mul_add(sv1 + v1d, x1);
        let m1 = h6.mul_add(sa1 + a14, v1);
        let n2 = h6.mul_add(sv2 + v2d, x2);
        let m2 = h6.mul_add(sa2 + a24, v2);
        // Checked steps test every lane: comparisons are false for NaN, so a NaN state
        // fails them too. (A chain of masked comparisons: no separate mask operations on
        // the FMA ports.) Unchecked steps have every lane running and keeping.
        // (Matches, not closures: see `record`.)
        let (running, keep) = if CHECKED {
            let running = alive.gt(k.zero);
            let keep = n1.abs().le_and(k.limit, running);
            let keep = n2.abs().le_and(k.limit, keep);
            let keep = m1.abs().le_and(k.max, keep);
            (Some(running), Some(m2.abs().le_and(k.max, keep)))
        } else {
            (None, None)
        };
        if RECORD {
            // A lane that stops here has its last sample now: it must count. (Lanes that
            // stopped before are in neither mask.)
            let stops = match (keep, running) {
                (Some(keep), Some(running)) => !V::same(keep, running),
                _ => false,
            };
            let sample = Sample {
                force: window.force || stops,
                ..window
            };
            let obs = [x1, x2, d, ft * k.m_wheel, a11];
            record(k, x, obs, running, sample);
            let lost = running_in::<V>(free1.gt(k.wheel_load), running);
            x.lost = x.lost + V::select(lost, k.one, k.zero);
        }
        let Some(keep) = keep else {
            *s = Lanes {
                x1: n1,
                v1: m1,
                x2: n2,
                v2: m2,
                alive,
                worst: worst.max(n1.abs().max(n2.abs())),
            };
            continue;
        };
        let all_keep = V::all(keep);
        *s = if all_keep {
            Lanes {
                x1: n1,
                v1: m1,
                x2: n2,
                v2: m2,
                alive,
                worst,
            }
        } else {
            // Lanes that stop keep their last good state.
            Lanes {
                x1: V::select(keep, n1, x1),
                v1: V::select(keep, m1, v1),
                x2: V::select(keep, n2, x2),
                v2: V::select(keep, m2, v2),
                alive: V::select(keep, k.one, k.zero),
                worst,
            }
        };
    }
}
