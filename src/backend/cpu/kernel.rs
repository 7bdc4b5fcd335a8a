//! The CPU kernel: one block of lanes through every period, written once over the
//! [`Vector`] trait and instantiated per instruction set by `super::dispatch`.
//!
//! Step for step it is the algorithm of the reference integrator and of
//! shaders/ensemble.wgsl (classical RK4 with the forcing from the shared per-N table, the
//! forces in the factored form of `KernelConstants` with the shader's multiply-adds,
//! extremes of the five observables refined by a parabola through three samples as in
//! src/analysis/extrema.rs, the stroboscopic ring, divergence with the last good state).
//! Work that cannot change the result is skipped per vector, not per lane: samples on
//! strictly monotone stretches (see [`record`]), parabola vertices unless some lane of
//! the vector has a turning point, and blends for diverged lanes unless some lane of the
//! vector has diverged. The divergence test itself runs once a period while every lane
//! of the block runs: a period's steps go unchecked, carrying only the largest |x1|,
//! |x2|, and a period at whose end some lane is out of bounds runs again from its start
//! with the per-step test (a non-finite state stays non-finite), so the results are
//! those of the per-step test, bit for bit.

use super::simd::Vector;
use super::{Real, State};
use crate::backend::Progress;
use crate::ensemble::{LYAPUNOV_START, MemberOutcome, Tangents, finish_member, ring_shift};
use crate::integrate::{ForcingTable, MemberStatus};
use crate::model::{Matrix, N_OBSERVABLES};

/// The periods of a run: `total_periods` in all, extremes recorded from `record_start`,
/// the tangent dynamics to carry, and where each period's member-steps are reported.
#[derive(Clone, Copy)]
pub(super) struct Window<'a> {
    pub total_periods: u64,
    pub record_start: u64,
    pub tangents: Tangents,
    pub progress: &'a dyn Progress,
}

/// What a block's tangents produced, per member: the monodromy over the last K periods
/// (when carried; else empty) and the summed log-growth of the Lyapunov vector over the
/// window (when carried; else empty).
pub(super) struct TangentOut<'a> {
    pub monodromy: &'a mut [Matrix],
    pub log_growth: &'a mut [f64],
}

/// Vehicle constants of a block, in the kernel's precision, per unit wheel mass (forces
/// over m are accelerations).
#[derive(Clone, Copy, Debug)]
pub(super) struct Vehicle<T> {
    /// -m/M: the body's acceleration over the wheel's suspension term.
    pub body_ratio: T,
    /// m (kg), to turn the tyre force over m back into the tyre force (N).
    pub m_wheel: T,
    /// k_s/m (1/s^2), b_s/m (1/s), e_s/m (1/(m^2 s^2)).
    pub k_s: T,
    pub b_s: T,
    pub e_s: T,
    /// k_t/m (1/s^2), b_t/m (1/s), e_t/m (1/(m^2 s^2)).
    pub k_t: T,
    pub b_t: T,
    pub e_t: T,
    /// W/m (m/s^2): the tyre force over m beyond which contact is lost.
    pub wheel_load: T,
    /// The clamp on the tyre force over m: W/m with unilateral contact, the largest
    /// finite real otherwise (finite forces pass unchanged).
    pub tyre_clamp: T,
    /// Unilateral contact (the tangents then drop the tyre's terms while airborne).
    pub unilateral: bool,
    /// |x1|, |x2| beyond this (m) count as divergence.
    pub limit: T,
}

/// One block: members sharing their step count and vehicle, in `lanes` lanes (a multiple
/// of the vector width); lanes beyond the members repeat the first member and are
/// discarded.
pub(super) struct Block<T> {
    /// Members of the block (ensemble indices).
    pub members: Vec<usize>,
    /// Steps per forcing period.
    pub n: u32,
    /// Lanes, a multiple of the vector width.
    pub lanes: usize,
    pub vehicle: Vehicle<T>,
    /// Initial state per lane.
    pub y0: Vec<State>,
    /// Per lane: -phi0 (m), -phi0 * omega (m/s), h, h/2, h/6 (s).
    pub neg_phi0: Vec<T>,
    pub neg_pw: Vec<T>,
    pub h: Vec<T>,
    pub hh: Vec<T>,
    pub h6: Vec<T>,
}

/// Forcing table of one step count, in the kernel's precision: sin and cos at half-steps
/// `0..=2N` (the last equal to the first).
pub(super) struct Table<T> {
    pub sin: Vec<T>,
    pub cos: Vec<T>,
}

impl<T: Real> Table<T> {
    pub fn new(t: &ForcingTable) -> Self {
        let mut sin: Vec<T> = t.sin_values().iter().map(|&v| T::of(v)).collect();
        let mut cos: Vec<T> = t.cos_values().iter().map(|&v| T::of(v)).collect();
        sin.push(sin[0]);
        cos.push(cos[0]);
        Table { sin, cos }
    }
}

/// The running state of one vector of lanes.
#[derive(Clone, Copy)]
struct Lanes<V> {
    x1: V,
    v1: V,
    x2: V,
    v2: V,
    /// 1 while the lane runs, 0 once it has diverged.
    alive: V,
    /// The largest |x1|, |x2| (m) after the unchecked steps of this period (see
    /// [`run_block`]; once x2 is NaN it may lose earlier values, but NaN lasts to the
    /// period's end, where the state itself is tested); unused by checked steps.
    worst: V,
}

/// Per-lane constants of one vector of lanes: -phi0 (m), -phi0 omega (m/s), h, h/2, h/6 (s).
#[derive(Clone, Copy)]
struct LaneConstants<V> {
    neg_phi0: V,
    neg_pw: V,
    h: V,
    hh: V,
    h6: V,
}

/// The extremes of the five observables of one vector of lanes, and the two previous
/// samples as a ring of two slots (which slot is older alternates with the step's parity).
#[derive(Clone, Copy)]
struct Extremes<V> {
    ring: [[V; N_OBSERVABLES]; 2],
    mn: [V; N_OBSERVABLES],
    mx: [V; N_OBSERVABLES],
    /// Samples of this period with the tyre force over the wheel load (whole numbers
    /// up to N <= 2^24, exact in f32), moved to the lanes' u64 counts at its end.
    lost: V,
}

/// Constants as vectors, made once per block.
#[derive(Clone, Copy)]
pub(super) struct Splat<V> {
    pub(super) body_ratio: V,
    pub(super) m_wheel: V,
    pub(super) ks: V,
    pub(super) bs: V,
    pub(super) es: V,
    pub(super) kt: V,
    pub(super) bt: V,
    pub(super) et: V,
    pub(super) wheel_load: V,
    pub(super) tyre_clamp: V,
    pub(super) unilateral: bool,
    /// 3 e_s/m and 3 e_t/m: the cubic terms' share of the tangent stiffnesses.
    pub(super) es3: V,
    pub(super) et3: V,
    pub(super) limit: V,
    pub(super) max: V,
    pub(super) zero: V,
    pub(super) one: V,
    pub(super) eight: V,
}

impl<V: Vector> Splat<V> {
    /// The vehicle's constants as vectors.
    #[inline(always)]
    pub(super) fn new(c: &Vehicle<V::Scalar>) -> Self {
        let (zero, one) = (V::Scalar::ZERO, V::Scalar::ONE);
        Splat {
            body_ratio: V::splat(c.body_ratio),
            m_wheel: V::splat(c.m_wheel),
            ks: V::splat(c.k_s),
            bs: V::splat(c.b_s),
            es: V::splat(c.e_s),
            kt: V::splat(c.k_t),
            bt: V::splat(c.b_t),
            et: V::splat(c.e_t),
            wheel_load: V::splat(c.wheel_load),
            tyre_clamp: V::splat(c.tyre_clamp),
            unilateral: c.unilateral,
            es3: V::splat(V::Scalar::of(3.0) * c.e_s),
            et3: V::splat(V::Scalar::of(3.0) * c.e_t),
            limit: V::splat(c.limit),
            max: V::splat(V::Scalar::MAX),
            zero: V::splat(zero),
            one: V::splat(one),
            eight: V::splat(V::Scalar::of(8.0)),
        }
    }
}

/// The forcing of one step as vectors: sin and cos at its start, middle and end.
struct StepForcing<V> {
    s0: V,
    c0: V,
    sm: V,
    cm: V,
    s1: V,
    c1: V,
}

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
pub(super) fn accel_with<V: Vector, const CLAMP: bool>(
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

/// `2 s + a` as `(s + s) + a`: the value of the shader's `fma(2, s, a)` (2 s is exact)
/// unless 2 s overflows, from two adds instead of a multiply-add. The step's multiply-adds
/// and multiplies keep the multiply-add ports busy; adds run beside them.
#[inline(always)]
pub(super) fn twice_plus<V: Vector>(s: V, a: V) -> V {
    (s + s) + a
}

/// The tangent columns of one vector of lanes: the monodromy's four (columns 0..4, in the
/// last K periods) and the Lyapunov vector (column 4, through every period), each
/// `(dx1, dv1, dx2, dv2)`.
#[derive(Clone, Copy)]
struct Tangent<V> {
    cols: [[V; 4]; 5],
}

/// One tangent column through one RK4 step, with the stages of the state's step: the
/// Jacobian at stage `s` has the tangent stiffnesses `ks[s]` = (k_s + 3 e_s d^2)/m and
/// `kt[s]` = (k_t + 3 e_t e^2)/m of that stage's deflections, and maps a column to
/// `(dv1, -(m/M) dfs, dv2, dfs - dft)` with `dfs = ks (dx1 - dx2) + bs (dv1 - dv2)`,
/// `dft = kt dx2 + bt dv2` (the rows of docs/model.md's J, per unit wheel mass; `kt` and
/// `bt` are zero at a stage where an unilateral tyre is airborne). The same operations as
/// shaders/ensemble.wgsl.
#[inline(always)]
fn tangent_column<V: Vector>(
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
fn tangent_rate<V: Vector>(k: &Splat<V>, (ks, kt, bt): (V, V, V), v: [V; 4]) -> [V; 4] {
    let dfs = ks.mul_add(v[0] - v[2], k.bs * (v[1] - v[3]));
    let dft = kt.mul_add(v[2], bt * v[3]);
    [v[1], dfs * k.body_ratio, v[3], dfs - dft]
}

/// `c + a t`, per component.
#[inline(always)]
fn tangent_along<V: Vector>(a: V, t: &[V; 4], c: &[V; 4]) -> [V; 4] {
    let mut out = *c;
    for r in 0..4 {
        out[r] = a.mul_add(t[r], c[r]);
    }
    out
}

/// Where a sample lies in the recorded window.
#[derive(Clone, Copy)]
struct Sample {
    /// Two earlier samples exist (index >= 2), so an extremum at the previous sample can
    /// be refined.
    warm: bool,
    /// The parity of the sample's index in the window.
    parity: usize,
    /// The sample must enter the extremes even if it lies on a monotone stretch: it is
    /// one of the first two or the last of the window (or of a lane that stops).
    force: bool,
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
fn record<V: Vector>(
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
fn running_in<V: Vector>(m: V::Mask, alive: Option<V::Mask>) -> V::Mask {
    match alive {
        Some(a) => m & a,
        None => m,
    }
}

/// The lanes where the sample `pb` between `pa` and `v` may be a peak or trough.
#[inline(always)]
fn turns<V: Vector>(k: &Splat<V>, pa: V, pb: V, v: V) -> V::Mask {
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
fn step<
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

/// Renormalises every lane's Lyapunov vector (column 4) to unit length and, with
/// `accumulate`, adds the log of its length to the lane's `log_growth` (in f64: once a
/// period, so exact logarithms cost nothing). A lane whose vector is no longer finite
/// gets NaN.
fn renormalise<V: Vector>(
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

/// Per lane of `lanes` (in lane order), the value `f` picks from each vector. (Inlined
/// into the kernel's `#[target_feature]` function: an out-of-line copy would call the
/// vector store as a function.)
#[inline(always)]
fn unpack<V: Vector, S>(vectors: &[S], f: impl Fn(&S) -> V, out: &mut [V::Scalar]) {
    for (v, chunk) in vectors.iter().zip(out.chunks_exact_mut(V::WIDTH)) {
        f(v).store(chunk);
    }
}

/// The states (f64) of the first `m` lanes.
#[inline(always)]
fn states<V: Vector>(lanes: &[Lanes<V>], scratch: &mut [V::Scalar], m: usize) -> Vec<State> {
    let mut out = vec![[0.0; 4]; m];
    for (c, get) in [
        |s: &Lanes<V>| s.x1,
        |s: &Lanes<V>| s.v1,
        |s: &Lanes<V>| s.x2,
        |s: &Lanes<V>| s.v2,
    ]
    .into_iter()
    .enumerate()
    {
        unpack(lanes, get, scratch);
        for (y, v) in out.iter_mut().zip(scratch.iter()) {
            y[c] = v.to_f64();
        }
    }
    out
}

/// Which work a period's steps do: record the extremes, carry the monodromy's columns,
/// carry the Lyapunov vector.
#[derive(Clone, Copy)]
struct StepKinds {
    record: bool,
    mono: bool,
    lyap: bool,
}

/// A copy of what a period's steps change, taken at its start.
struct Saved<V> {
    lanes: Vec<Lanes<V>>,
    extremes: Vec<Extremes<V>>,
    columns: Vec<Tangent<V>>,
}

/// The `n` steps of one period. `first_sample`: the index in the recorded window of the
/// period's first sample (when it records), and whether it is the last period (whose
/// last sample is forced).
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn period_steps<V: Vector, const CHECKED: bool>(
    k: &Splat<V>,
    table: &Table<V::Scalar>,
    n: usize,
    kinds: StepKinds,
    (first_sample, last_period): (Option<usize>, bool),
    l: &mut [Lanes<V>],
    c: &[LaneConstants<V>],
    x: &mut [Extremes<V>],
    t: &mut [Tangent<V>],
) {
    // Unchecked steps of smooth contact skip the clamp (see `run_block`).
    let free_tyre = !CHECKED && !k.unilateral;
    for i in 0..n {
        let j = 2 * i;
        let f = StepForcing {
            s0: V::splat(table.sin[j]),
            c0: V::splat(table.cos[j]),
            sm: V::splat(table.sin[j + 1]),
            cm: V::splat(table.cos[j + 1]),
            s1: V::splat(table.sin[j + 2]),
            c1: V::splat(table.cos[j + 2]),
        };
        if let (true, Some(first)) = (kinds.record, first_sample) {
            let index = first + i;
            let sample = Sample {
                warm: index >= 2,
                parity: index % 2,
                force: index < 2 || (last_period && i + 1 == n),
            };
            match (kinds.mono, kinds.lyap) {
                (false, false) if free_tyre => {
                    step::<V, false, false, true, false, false>(k, l, c, x, t, &f, sample)
                }
                (false, false) => {
                    step::<V, CHECKED, true, true, false, false>(k, l, c, x, t, &f, sample)
                }
                (true, false) => {
                    step::<V, CHECKED, true, true, true, false>(k, l, c, x, t, &f, sample)
                }
                (false, true) => {
                    step::<V, CHECKED, true, true, false, true>(k, l, c, x, t, &f, sample)
                }
                (true, true) => {
                    step::<V, CHECKED, true, true, true, true>(k, l, c, x, t, &f, sample)
                }
            }
        } else {
            let sample = Sample {
                warm: false,
                parity: 0,
                force: false,
            };
            if kinds.lyap {
                step::<V, CHECKED, true, false, false, true>(k, l, c, x, t, &f, sample);
            } else if free_tyre {
                step::<V, false, false, false, false, false>(k, l, c, x, t, &f, sample);
            } else {
                step::<V, CHECKED, true, false, false, false>(k, l, c, x, t, &f, sample);
            }
        }
    }
}

/// Runs one block through every period with vectors `V` (inlined into the
/// `#[target_feature]` function that instantiates it), and writes its members' outcomes
/// and stroboscopic points (`slots` per member, oldest first) to `out` and `strobe`.
#[inline(always)]
pub(super) fn run_block<V: Vector>(
    b: &Block<V::Scalar>,
    table: &Table<V::Scalar>,
    window: Window<'_>,
    out: &mut [MemberOutcome],
    strobe: &mut [State],
    tangent_out: TangentOut<'_>,
) {
    let (width, m) = (V::WIDTH, b.members.len());
    let slots = strobe.len() / m.max(1);
    let vectors = b.lanes / width;
    let zero = V::Scalar::ZERO;
    let one = V::Scalar::ONE;
    let load = |a: &[V::Scalar], i: usize| V::load(&a[i * width..]);
    let y0 = |c: usize| -> Vec<V::Scalar> { b.y0.iter().map(|y| V::Scalar::of(y[c])).collect() };
    let (y1, w1, y2, w2) = (y0(0), y0(1), y0(2), y0(3));
    let mut lanes: Vec<Lanes<V>> = (0..vectors)
        .map(|i| Lanes {
            x1: load(&y1, i),
            v1: load(&w1, i),
            x2: load(&y2, i),
            v2: load(&w2, i),
            alive: V::splat(one),
            worst: V::splat(zero),
        })
        .collect();
    let constants: Vec<LaneConstants<V>> = (0..vectors)
        .map(|i| LaneConstants {
            neg_phi0: load(&b.neg_phi0, i),
            neg_pw: load(&b.neg_pw, i),
            h: load(&b.h, i),
            hh: load(&b.hh, i),
            h6: load(&b.h6, i),
        })
        .collect();
    let start = Extremes {
        ring: [[V::splat(zero); N_OBSERVABLES]; 2],
        mn: [V::splat(V::Scalar::MAX); N_OBSERVABLES],
        mx: [V::splat(-V::Scalar::MAX); N_OBSERVABLES],
        lost: V::splat(zero),
    };
    let mut extremes = vec![start; vectors];
    let k = Splat::new(&b.vehicle);
    // Point k goes to slot (k + shift) % slots: a member that runs to the end then has
    // its kept points in order already (see `finish_member`).
    let shift = ring_shift(window.total_periods, slots);
    let slot_of = |point: u64| ((point + shift) % slots as u64) as usize;
    for j in 0..m {
        strobe[j * slots + slot_of(0)] = b.y0[j];
    }
    let mut stopped = vec![false; m];
    let mut diverged = vec![0u64; m];
    let mut lost = vec![0u64; m];
    let mut scratch = vec![zero; b.lanes];
    let total = window.total_periods;
    let record_start = window.record_start;
    let n = b.n as usize;
    let tangents = window.tangents;
    let splat = |v: f64| V::splat(V::Scalar::of(v));
    let mut columns: Vec<Tangent<V>> = if tangents.any() {
        let start = LYAPUNOV_START.map(splat);
        vec![Tangent { cols: [start; 5] }; vectors]
    } else {
        Vec::new()
    };
    let mut log_growth = vec![0.0f64; if tangents.lyapunov { b.lanes } else { 0 }];
    // The state at a period's start, to run the period again checked (see below).
    let mut saved = Saved {
        lanes: lanes.clone(),
        extremes: extremes.clone(),
        columns: columns.clone(),
    };
    // Each period's member-steps are reported as it ends, so that a block of a long run
    // shows progress, and a signal stops the block between two periods (the run then
    // fails: what the block wrote is never read).
    let steps_per_period = n as u64 * m as u64;
    let mut reported = 0;
    for period in 0..total {
        if window.progress.stop_requested() {
            return;
        }
        let record = period >= record_start;
        let mono = tangents.monodromy && period + tangents.monodromy_window() >= total;
        // The Lyapunov vector runs through the transient too (aligning it), its growth
        // counts in the window only.
        let lyap = tangents.lyapunov;
        if tangents.monodromy && period + tangents.monodromy_window() == total {
            for t in &mut columns {
                for (q, col) in t.cols[..4].iter_mut().enumerate() {
                    *col = std::array::from_fn(|r| splat(if r == q { 1.0 } else { 0.0 }));
                }
            }
        }
        let kinds = StepKinds { record, mono, lyap };
        let first_sample = (
            record.then(|| (period - record_start) as usize * n),
            period + 1 == total,
        );
        let (l, x, t) = (&mut lanes, &mut extremes, &mut columns);
        if l.iter().all(|s| V::all(s.alive.gt(k.zero))) {
            // Every lane runs: the period's steps go unchecked, and only if some lane
            // left the limits or stopped being finite is the period run again, checked,
            // from its start. Either way the result is that of checked steps throughout
            // (a non-finite state stays non-finite; `worst` holds every step's |x1|, |x2|
            // until x2 turns NaN, which then lasts to the end).
            // Unchecked steps of smooth contact also skip its clamp at the largest finite
            // real: it changes only a free tyre force of +infinity, and that makes the
            // wheel's acceleration -infinity (or NaN), so the lane ends the period
            // non-finite and the period runs again with the clamp.
            saved.lanes.copy_from_slice(l);
            if record {
                saved.extremes.copy_from_slice(x);
            }
            saved.columns.copy_from_slice(t);
            for s in l.iter_mut() {
                s.worst = V::splat(zero);
            }
            period_steps::<V, false>(&k, table, n, kinds, first_sample, l, &constants, x, t);
            let healthy = l.iter().all(|s| {
                let x_ok = s.x1.abs().le_and(k.limit, s.x2.abs().le(k.limit));
                let v_ok = s.v1.abs().le_and(k.max, s.v2.abs().le(k.max));
                V::all(s.worst.le_and(k.limit, x_ok & v_ok))
            });
            if !healthy {
                l.copy_from_slice(&saved.lanes);
                if record {
                    x.copy_from_slice(&saved.extremes);
                }
                t.copy_from_slice(&saved.columns);
                period_steps::<V, true>(&k, table, n, kinds, first_sample, l, &constants, x, t);
            }
        } else {
            period_steps::<V, true>(&k, table, n, kinds, first_sample, l, &constants, x, t);
        }
        if lyap {
            renormalise(&mut columns, &mut log_growth, record, &mut scratch);
        }
        if record {
            unpack(&extremes, |x| x.lost, &mut scratch);
            for (total, count) in lost.iter_mut().zip(&scratch[..m]) {
                *total += count.to_f64() as u64;
            }
            for x in &mut extremes {
                x.lost = V::splat(zero);
            }
        }
        // A lane that stopped in this period diverged in it.
        unpack(&lanes, |s| s.alive, &mut scratch);
        let alive: Vec<bool> = scratch[..m].iter().map(|&a| a > zero).collect();
        for j in 0..m {
            if !alive[j] && !stopped[j] {
                stopped[j] = true;
                diverged[j] = period;
            }
        }
        let slot = slot_of(period + 1);
        for (j, y) in states(&lanes, &mut scratch, m).into_iter().enumerate() {
            if alive[j] {
                strobe[j * slots + slot] = y;
            }
        }
        window.progress.add(steps_per_period);
        reported += 1;
        if !alive.iter().any(|&a| a) {
            break;
        }
    }
    // Periods a block that stopped early did not run count as done.
    window
        .progress
        .add((total - reported).saturating_mul(steps_per_period));
    let state = states(&lanes, &mut scratch, m);
    let mut mn = vec![[0.0; N_OBSERVABLES]; m];
    let mut mx = vec![[0.0; N_OBSERVABLES]; m];
    for c in 0..N_OBSERVABLES {
        unpack(&extremes, |x| x.mn[c], &mut scratch);
        for j in 0..m {
            mn[j][c] = scratch[j].to_f64();
        }
        unpack(&extremes, |x| x.mx[c], &mut scratch);
        for j in 0..m {
            mx[j][c] = scratch[j].to_f64();
        }
    }
    if tangents.monodromy {
        for q in 0..4 {
            for r in 0..4 {
                unpack(&columns, |t| t.cols[q][r], &mut scratch);
                for (mono, v) in tangent_out.monodromy[..m].iter_mut().zip(&scratch[..m]) {
                    mono[r][q] = v.to_f64();
                }
            }
        }
    }
    if tangents.lyapunov {
        tangent_out.log_growth[..m].copy_from_slice(&log_growth[..m]);
    }
    for j in 0..m {
        out[j] = MemberOutcome {
            final_state: state[j],
            min: mn[j],
            max: mx[j],
            status: if stopped[j] {
                MemberStatus::Diverged {
                    period: diverged[j],
                }
            } else {
                MemberStatus::Ok
            },
            steps_per_period: b.n,
            strobe_first: 0,
            strobe_len: 0,
            contact_lost_samples: lost[j],
        };
        finish_member(
            &mut out[j],
            &mut strobe[j * slots..(j + 1) * slots],
            (total, record_start),
            shift,
        );
    }
}
