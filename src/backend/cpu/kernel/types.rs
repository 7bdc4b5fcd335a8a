//! What the kernel works on: a run's window, a block of lanes with its constants and
//! forcing table, the lanes' state and extremes, and the constants splat into vectors.

use crate::backend::Progress;
use crate::backend::cpu::Real;
use crate::backend::cpu::simd::Vector;
use crate::ensemble::Tangents;
use crate::integrate::ForcingTable;
use crate::model::State;
use crate::model::{Matrix, N_OBSERVABLES};

/// The periods of a run: `total_periods` in all, extremes recorded from `record_start`,
/// the tangent dynamics to carry, and where each period's member-steps are reported.
#[derive(Clone, Copy)]
pub(in crate::backend::cpu) struct Window<'a> {
    pub total_periods: u64,
    pub record_start: u64,
    pub tangents: Tangents,
    pub progress: &'a dyn Progress,
}

/// What a block's tangents produced, per member: the monodromy over the last K periods
/// (when carried; else empty) and the summed log-growth of the Lyapunov vector over the
/// window (when carried; else empty).
pub(in crate::backend::cpu) struct TangentOut<'a> {
    pub monodromy: &'a mut [Matrix],
    pub log_growth: &'a mut [f64],
}

/// Vehicle constants of a block, in the kernel's precision, per unit wheel mass (forces
/// over m are accelerations).
#[derive(Clone, Copy, Debug)]
pub(in crate::backend::cpu) struct Vehicle<T> {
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
pub(in crate::backend::cpu) struct Block<T> {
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
pub(in crate::backend::cpu) struct Table<T> {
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
pub(in crate::backend::cpu) struct Lanes<V> {
    pub(in crate::backend::cpu) x1: V,
    pub(in crate::backend::cpu) v1: V,
    pub(in crate::backend::cpu) x2: V,
    pub(in crate::backend::cpu) v2: V,
    /// 1 while the lane runs, 0 once it has diverged.
    pub(in crate::backend::cpu) alive: V,
    /// The largest |x1|, |x2| (m) after the unchecked steps of this period (see
    /// [`run_block`]; once x2 is NaN it may lose earlier values, but NaN lasts to the
    /// period's end, where the state itself is tested); unused by checked steps.
    pub(in crate::backend::cpu) worst: V,
}

/// Per-lane constants of one vector of lanes: -phi0 (m), -phi0 omega (m/s), h, h/2, h/6 (s).
#[derive(Clone, Copy)]
pub(in crate::backend::cpu) struct LaneConstants<V> {
    pub(in crate::backend::cpu) neg_phi0: V,
    pub(in crate::backend::cpu) neg_pw: V,
    pub(in crate::backend::cpu) h: V,
    pub(in crate::backend::cpu) hh: V,
    pub(in crate::backend::cpu) h6: V,
}

/// The extremes of the five observables of one vector of lanes, and the two previous
/// samples as a ring of two slots (which slot is older alternates with the step's parity).
#[derive(Clone, Copy)]
pub(in crate::backend::cpu) struct Extremes<V> {
    pub(in crate::backend::cpu) ring: [[V; N_OBSERVABLES]; 2],
    pub(in crate::backend::cpu) mn: [V; N_OBSERVABLES],
    pub(in crate::backend::cpu) mx: [V; N_OBSERVABLES],
    /// Samples of this period with the tyre force over the wheel load (whole numbers
    /// up to N <= 2^24, exact in f32), moved to the lanes' u64 counts at its end.
    pub(in crate::backend::cpu) lost: V,
}

/// Constants as vectors, made once per block.
#[derive(Clone, Copy)]
pub(in crate::backend::cpu) struct Splat<V> {
    pub(in crate::backend::cpu) body_ratio: V,
    pub(in crate::backend::cpu) m_wheel: V,
    pub(in crate::backend::cpu) ks: V,
    pub(in crate::backend::cpu) bs: V,
    pub(in crate::backend::cpu) es: V,
    pub(in crate::backend::cpu) kt: V,
    pub(in crate::backend::cpu) bt: V,
    pub(in crate::backend::cpu) et: V,
    pub(in crate::backend::cpu) wheel_load: V,
    pub(in crate::backend::cpu) tyre_clamp: V,
    pub(in crate::backend::cpu) unilateral: bool,
    /// 3 e_s/m and 3 e_t/m: the cubic terms' share of the tangent stiffnesses.
    pub(in crate::backend::cpu) es3: V,
    pub(in crate::backend::cpu) et3: V,
    pub(in crate::backend::cpu) limit: V,
    pub(in crate::backend::cpu) max: V,
    pub(in crate::backend::cpu) zero: V,
    pub(in crate::backend::cpu) one: V,
    pub(in crate::backend::cpu) eight: V,
}

impl<V: Vector> Splat<V> {
    /// The vehicle's constants as vectors.
    #[inline(always)]
    pub(in crate::backend::cpu) fn new(c: &Vehicle<V::Scalar>) -> Self {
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
pub(in crate::backend::cpu) struct StepForcing<V> {
    pub(in crate::backend::cpu) s0: V,
    pub(in crate::backend::cpu) c0: V,
    pub(in crate::backend::cpu) sm: V,
    pub(in crate::backend::cpu) cm: V,
    pub(in crate::backend::cpu) s1: V,
    pub(in crate::backend::cpu) c1: V,
}

/// `2 s + a` as `(s + s) + a`: the value of the shader's `fma(2, s, a)` (2 s is exact)
/// unless 2 s overflows, from two adds instead of a multiply-add. The step's multiply-adds
/// and multiplies keep the multiply-add ports busy; adds run beside them.
#[inline(always)]
pub(in crate::backend::cpu) fn twice_plus<V: Vector>(s: V, a: V) -> V {
    (s + s) + a
}

/// Per lane of `lanes` (in lane order), the value `f` picks from each vector. (Inlined
/// into the kernel's `#[target_feature]` function: an out-of-line copy would call the
/// vector store as a function.)
#[inline(always)]
pub(in crate::backend::cpu) fn unpack<V: Vector, S>(
    vectors: &[S],
    f: impl Fn(&S) -> V,
    out: &mut [V::Scalar],
) {
    for (v, chunk) in vectors.iter().zip(out.chunks_exact_mut(V::WIDTH)) {
        f(v).store(chunk);
    }
}
