//! The fast CPU backend: members in structure-of-arrays blocks of 64 (16 for small
//! groups) that share their step count and vehicle, every step of a block computed lane-parallel (the loops
//! over lanes are written so that the compiler vectorizes them: AVX-512 or AVX2 with FMA
//! chosen at run time on x86-64, NEON on aarch64), blocks spread over cores with rayon.
//! A block's state stays in L1 cache for the whole run, and the forcing comes from the
//! shared per-N table as one broadcast per step.
//!
//! It computes the same quantities as the reference backend (extremes with the same
//! refinement, the stroboscopic ring, divergence with the last good state), in f32 or
//! f64; the only differences are rounding (it fuses multiply-adds), which the tests bound
//! against the reference.

use std::collections::BTreeMap;

use rayon::prelude::*;

use super::{Backend, Progress};
use crate::ensemble::{
    Ensemble, EnsembleResult, MemberOutcome, Precision, RunConfig, member_steps,
};
use crate::error::{QcarError, Result};
use crate::integrate::{ForcingTable, MemberStatus};
use crate::model::{Coefficients, N_OBSERVABLES, State};

/// Members per block.
pub const BLOCK: usize = 64;
/// Lanes of the small blocks used for groups of at most this many members.
const SMALL_BLOCK: usize = 16;

/// The fast CPU backend.
#[derive(Debug, Clone, Default)]
pub struct CpuBackend {
    /// Worker threads; `None` uses rayon's default (one per core, or `RAYON_NUM_THREADS`).
    pub threads: Option<usize>,
}

impl CpuBackend {
    /// A backend on `threads` worker threads (`None`: all cores).
    pub fn new(threads: Option<usize>) -> Self {
        CpuBackend { threads }
    }

    fn thread_count(&self) -> usize {
        self.threads.unwrap_or_else(rayon::current_num_threads)
    }
}

/// The instruction set the kernel runs with on this machine.
pub fn simd_level() -> &'static str {
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx512f")
            && std::arch::is_x86_feature_detected!("fma")
        {
            return "avx512+fma";
        }
        if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma")
        {
            return "avx2+fma";
        }
        "sse2"
    }
    #[cfg(target_arch = "aarch64")]
    {
        "neon+fma"
    }
    #[cfg(not(any(target_arch = "x86_64", target_arch = "aarch64")))]
    {
        "scalar"
    }
}

/// Floating-point numbers the kernel runs on.
pub trait Real:
    Copy
    + PartialOrd
    + Send
    + Sync
    + std::ops::Add<Output = Self>
    + std::ops::Sub<Output = Self>
    + std::ops::Mul<Output = Self>
    + std::ops::Div<Output = Self>
    + std::ops::Neg<Output = Self>
{
    /// 0.
    const ZERO: Self;
    /// 1.
    const ONE: Self;
    /// The largest finite value.
    const MAX: Self;
    /// Conversion from f64 (rounding).
    fn of(v: f64) -> Self;
    /// Conversion to f64 (exact).
    fn to_f64(self) -> f64;
    /// Absolute value.
    fn abs(self) -> Self;
    /// Fused multiply-add `self * a + b`.
    fn fused(self, a: Self, b: Self) -> Self;
}

impl Real for f64 {
    const ZERO: Self = 0.0;
    const ONE: Self = 1.0;
    const MAX: Self = f64::MAX;
    #[inline(always)]
    fn of(v: f64) -> Self {
        v
    }
    #[inline(always)]
    fn to_f64(self) -> f64 {
        self
    }
    #[inline(always)]
    fn abs(self) -> Self {
        f64::abs(self)
    }
    #[inline(always)]
    fn fused(self, a: Self, b: Self) -> Self {
        self.mul_add(a, b)
    }
}

impl Real for f32 {
    const ZERO: Self = 0.0;
    const ONE: Self = 1.0;
    const MAX: Self = f32::MAX;
    #[inline(always)]
    fn of(v: f64) -> Self {
        v as f32
    }
    #[inline(always)]
    fn to_f64(self) -> f64 {
        self as f64
    }
    #[inline(always)]
    fn abs(self) -> Self {
        f32::abs(self)
    }
    #[inline(always)]
    fn fused(self, a: Self, b: Self) -> Self {
        self.mul_add(a, b)
    }
}

/// Multiply-add: fused where the hardware has FMA, else a plain multiply and add (a
/// software `fma` would be far slower than both).
trait MulAdd {
    fn mad<T: Real>(a: T, b: T, c: T) -> T;
}

struct Fused;
impl MulAdd for Fused {
    #[inline(always)]
    fn mad<T: Real>(a: T, b: T, c: T) -> T {
        a.fused(b, c)
    }
}

#[allow(dead_code)]
struct Unfused;
impl MulAdd for Unfused {
    #[inline(always)]
    fn mad<T: Real>(a: T, b: T, c: T) -> T {
        a * b + c
    }
}

#[inline(always)]
fn max<T: Real>(a: T, b: T) -> T {
    if a > b { a } else { b }
}

#[inline(always)]
fn min<T: Real>(a: T, b: T) -> T {
    if a < b { a } else { b }
}

/// Everything one block of `L` lanes needs, in the kernel's precision.
struct Block<T: Real, const L: usize> {
    /// Members of the block (ensemble indices); lanes beyond `members.len()` repeat the
    /// first member and are discarded.
    members: Vec<usize>,
    n: u32,
    /// Vehicle constants: 1/M, 1/m, ks, bs, es, kt, bt, et, runaway limit.
    c: [T; 9],
    y0: Vec<State>,
    phi0: [T; L],
    pw: [T; L],
    h: [T; L],
    hh: [T; L],
    h6: [T; L],
}

/// What a block returns: per member the final state, extremes, status, and its ring.
struct BlockOut {
    states: Vec<State>,
    min: Vec<[f64; N_OBSERVABLES]>,
    max: Vec<[f64; N_OBSERVABLES]>,
    status: Vec<MemberStatus>,
    rings: Vec<State>,
}

/// Forcing table of one block, in its precision: sin and cos at half-steps `0..=2N`.
struct Table<T> {
    sin: Vec<T>,
    cos: Vec<T>,
}

fn table<T: Real>(t: &ForcingTable) -> Table<T> {
    let mut sin: Vec<T> = t.sin_values().iter().map(|&v| T::of(v)).collect();
    let mut cos: Vec<T> = t.cos_values().iter().map(|&v| T::of(v)).collect();
    sin.push(sin[0]);
    cos.push(cos[0]);
    Table { sin, cos }
}

/// Lane state of the running block.
struct Lanes<T: Real, const L: usize> {
    x1: [T; L],
    v1: [T; L],
    x2: [T; L],
    v2: [T; L],
    /// 1 while the lane runs, 0 once it has diverged (a number, not a bool, so that the
    /// lane loop stays in one vector type and vectorizes).
    alive: [T; L],
    /// Lanes whose divergence period is already recorded.
    stopped: [bool; L],
    diverged: [u64; L],
    mn: [[T; L]; N_OBSERVABLES],
    mx: [[T; L]; N_OBSERVABLES],
    prev: [[T; L]; N_OBSERVABLES],
    prev2: [[T; L]; N_OBSERVABLES],
}

/// One RK4 step of every lane; with `RECORD`, the observables at the starting state enter
/// the extremes (refined as in src/analysis/extrema.rs). `warm`: two earlier samples of
/// the window exist. The loop over lanes has no dependencies between iterations and only
/// selects, no branches, so it vectorizes.
#[inline(always)]
fn step<T: Real, F: MulAdd, const RECORD: bool, const L: usize>(
    b: &Block<T, L>,
    s: &mut Lanes<T, L>,
    forcing: [T; 6],
    warm: bool,
) {
    let [inv_mb, inv_mw, ks, bs, es, kt, bt, et, limit] = b.c;
    let [s0, c0, sm, cm, s1, c1] = forcing;
    let two = T::ONE + T::ONE;
    let eight = two * two * two;
    let accel = |x1: T, v1: T, x2: T, v2: T, p: T, q: T| {
        let d = x1 - x2;
        let fs = F::mad(es * d * d, d, F::mad(ks, d, bs * (v1 - v2)));
        let e = x2 - p;
        let ft = F::mad(et * e * e, e, F::mad(kt, e, bt * (v2 - q)));
        (-fs * inv_mb, (fs - ft) * inv_mw, d, ft)
    };
    for j in 0..L {
        let (x1, v1, x2, v2) = (s.x1[j], s.v1[j], s.x2[j], s.v2[j]);
        let (phi0, pw, h, hh, h6) = (b.phi0[j], b.pw[j], b.h[j], b.hh[j], b.h6[j]);
        let (a11, a21, d, ft) = accel(x1, v1, x2, v2, phi0 * s0, pw * c0);
        if RECORD {
            let alive = s.alive[j] > T::ZERO;
            let obs = [x1, x2, d, ft, a11];
            // `c` indexes five parallel arrays; this exact shape vectorizes (the lane loop
            // is fragile: an iterator here or a bool lane mask made it scalar).
            #[allow(clippy::needless_range_loop)]
            for c in 0..N_OBSERVABLES {
                let (pa, pb, v) = (s.prev2[c][j], s.prev[c][j], obs[c]);
                let curvature = two * pb - pa - v;
                let peak = warm && pb >= pa && pb >= v && curvature > T::ZERO;
                let trough = warm && pb <= pa && pb <= v && curvature < T::ZERO;
                let slope = v - pa;
                let denominator = if peak || trough {
                    eight * curvature
                } else {
                    T::ONE
                };
                let vertex = pb + slope * slope / denominator;
                let hi = if peak { vertex } else { v };
                let lo = if trough { vertex } else { v };
                let (mx, mn) = (s.mx[c][j], s.mn[c][j]);
                s.mx[c][j] = if alive { max(mx, hi) } else { mx };
                s.mn[c][j] = if alive { min(mn, lo) } else { mn };
                s.prev2[c][j] = if alive { pb } else { pa };
                s.prev[c][j] = if alive { v } else { pb };
            }
        }
        let (pm, qm) = (phi0 * sm, pw * cm);
        let (x1b, v1b, x2b, v2b) = (
            F::mad(hh, v1, x1),
            F::mad(hh, a11, v1),
            F::mad(hh, v2, x2),
            F::mad(hh, a21, v2),
        );
        let (a12, a22, _, _) = accel(x1b, v1b, x2b, v2b, pm, qm);
        let (x1c, v1c, x2c, v2c) = (
            F::mad(hh, v1b, x1),
            F::mad(hh, a12, v1),
            F::mad(hh, v2b, x2),
            F::mad(hh, a22, v2),
        );
        let (a13, a23, _, _) = accel(x1c, v1c, x2c, v2c, pm, qm);
        let (x1d, v1d, x2d, v2d) = (
            F::mad(h, v1c, x1),
            F::mad(h, a13, v1),
            F::mad(h, v2c, x2),
            F::mad(h, a23, v2),
        );
        let (a14, a24, _, _) = accel(x1d, v1d, x2d, v2d, phi0 * s1, pw * c1);
        let n1 = F::mad(h6, v1 + two * (v1b + v1c) + v1d, x1);
        let m1 = F::mad(h6, a11 + two * (a12 + a13) + a14, v1);
        let n2 = F::mad(h6, v2 + two * (v2b + v2c) + v2d, x2);
        let m2 = F::mad(h6, a21 + two * (a22 + a23) + a24, v2);
        // Comparisons are false for NaN: a NaN state fails them too.
        let bounded =
            n1.abs() <= limit && n2.abs() <= limit && m1.abs() <= T::MAX && m2.abs() <= T::MAX;
        let keep = s.alive[j] > T::ZERO && bounded;
        s.alive[j] = if keep { T::ONE } else { T::ZERO };
        s.x1[j] = if keep { n1 } else { x1 };
        s.v1[j] = if keep { m1 } else { v1 };
        s.x2[j] = if keep { n2 } else { x2 };
        s.v2[j] = if keep { m2 } else { v2 };
    }
}

/// Runs one block through every period.
#[inline(always)]
fn run_block<T: Real, F: MulAdd, const L: usize>(
    b: &Block<T, L>,
    table: &Table<T>,
    config: &RunConfig,
    slots: usize,
) -> BlockOut {
    let zero = [T::ZERO; L];
    let mut s = Lanes {
        x1: zero,
        v1: zero,
        x2: zero,
        v2: zero,
        alive: [T::ONE; L],
        stopped: [false; L],
        diverged: [0; L],
        mn: [[T::MAX; L]; N_OBSERVABLES],
        mx: [[-T::MAX; L]; N_OBSERVABLES],
        prev: [zero; N_OBSERVABLES],
        prev2: [zero; N_OBSERVABLES],
    };
    for (j, y) in b.y0.iter().enumerate().take(L) {
        s.x1[j] = T::of(y[0]);
        s.v1[j] = T::of(y[1]);
        s.x2[j] = T::of(y[2]);
        s.v2[j] = T::of(y[3]);
    }
    let m = b.members.len();
    let mut rings = vec![[0.0; 4]; m * slots];
    for j in 0..m {
        rings[j * slots] = b.y0[j];
    }
    let total = config.total_periods();
    let record_start = config.transient_periods;
    let n = b.n as usize;
    for k in 0..total {
        let record = k >= record_start;
        for i in 0..n {
            let j2 = 2 * i;
            let forcing = [
                table.sin[j2],
                table.cos[j2],
                table.sin[j2 + 1],
                table.cos[j2 + 1],
                table.sin[j2 + 2],
                table.cos[j2 + 2],
            ];
            if record {
                step::<T, F, true, L>(b, &mut s, forcing, k > record_start || i >= 2);
            } else {
                step::<T, F, false, L>(b, &mut s, forcing, false);
            }
        }
        // A lane that stopped in this period diverged in it.
        for j in 0..L {
            if s.alive[j] == T::ZERO && !s.stopped[j] {
                s.stopped[j] = true;
                s.diverged[j] = k;
            }
        }
        let slot = ((k + 1) % slots as u64) as usize;
        for j in 0..m {
            if s.alive[j] > T::ZERO {
                rings[j * slots + slot] = [
                    s.x1[j].to_f64(),
                    s.v1[j].to_f64(),
                    s.x2[j].to_f64(),
                    s.v2[j].to_f64(),
                ];
            }
        }
        if !s.alive[..m].iter().any(|&a| a > T::ZERO) {
            break;
        }
    }
    BlockOut {
        states: (0..m)
            .map(|j| {
                [
                    s.x1[j].to_f64(),
                    s.v1[j].to_f64(),
                    s.x2[j].to_f64(),
                    s.v2[j].to_f64(),
                ]
            })
            .collect(),
        min: (0..m)
            .map(|j| std::array::from_fn(|c| s.mn[c][j].to_f64()))
            .collect(),
        max: (0..m)
            .map(|j| std::array::from_fn(|c| s.mx[c][j].to_f64()))
            .collect(),
        status: (0..m)
            .map(|j| {
                if s.alive[j] > T::ZERO {
                    MemberStatus::Ok
                } else {
                    MemberStatus::Diverged {
                        period: s.diverged[j],
                    }
                }
            })
            .collect(),
        rings,
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx512vl,avx2,fma")]
fn run_block_avx512<T: Real, const L: usize>(
    b: &Block<T, L>,
    t: &Table<T>,
    c: &RunConfig,
    slots: usize,
) -> BlockOut {
    run_block::<T, Fused, L>(b, t, c, slots)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn run_block_avx2<T: Real, const L: usize>(
    b: &Block<T, L>,
    t: &Table<T>,
    c: &RunConfig,
    slots: usize,
) -> BlockOut {
    run_block::<T, Fused, L>(b, t, c, slots)
}

/// Runs a block with the best instruction set of this machine.
fn dispatch<T: Real, const L: usize>(
    b: &Block<T, L>,
    t: &Table<T>,
    c: &RunConfig,
    slots: usize,
) -> BlockOut {
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx512f")
            && std::arch::is_x86_feature_detected!("avx512vl")
            && std::arch::is_x86_feature_detected!("fma")
        {
            // SAFETY: the features the function needs were detected just above.
            return unsafe { run_block_avx512(b, t, c, slots) };
        }
        if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma")
        {
            // SAFETY: as above.
            return unsafe { run_block_avx2(b, t, c, slots) };
        }
        run_block::<T, Unfused, L>(b, t, c, slots)
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        run_block::<T, Fused, L>(b, t, c, slots)
    }
}

/// A block of 64 lanes, or of 16 for small groups (so that a member alone with its step
/// count and vehicle does not cost 64 lanes).
enum AnyBlock<T: Real> {
    Big(Block<T, BLOCK>),
    Small(Block<T, SMALL_BLOCK>),
}

impl<T: Real> AnyBlock<T> {
    fn shape(&self) -> (u32, &[usize]) {
        match self {
            AnyBlock::Big(b) => (b.n, &b.members),
            AnyBlock::Small(b) => (b.n, &b.members),
        }
    }

    fn run(&self, t: &Table<T>, c: &RunConfig, slots: usize) -> BlockOut {
        match self {
            AnyBlock::Big(b) => dispatch(b, t, c, slots),
            AnyBlock::Small(b) => dispatch(b, t, c, slots),
        }
    }
}

/// The block of `chunk` (members sharing `n` and the vehicle whose constants are `c`).
/// Padding lanes repeat the first member.
fn make_block<T: Real, const L: usize>(
    ensemble: &Ensemble,
    chunk: &[usize],
    n: u32,
    c: [T; 9],
) -> Block<T, L> {
    let mut b = Block {
        members: chunk.to_vec(),
        n,
        c,
        y0: (0..L)
            .map(|j| ensemble.members[chunk[if j < chunk.len() { j } else { 0 }]].y0)
            .collect(),
        phi0: [T::ZERO; L],
        pw: [T::ZERO; L],
        h: [T::ZERO; L],
        hh: [T::ZERO; L],
        h6: [T::ZERO; L],
    };
    for j in 0..L {
        let m = &ensemble.members[chunk[if j < chunk.len() { j } else { 0 }]];
        let h = m.excitation.period() / n as f64;
        b.phi0[j] = T::of(m.excitation.phi0);
        b.pw[j] = T::of(m.excitation.phi0 * m.excitation.omega());
        b.h[j] = T::of(h);
        b.hh[j] = T::of(0.5 * h);
        b.h6[j] = T::of(h / 6.0);
    }
    b
}

impl CpuBackend {
    fn run_precision<T: Real>(
        &self,
        ensemble: &Ensemble,
        config: &RunConfig,
        progress: &dyn Progress,
    ) -> Result<EnsembleResult> {
        let steps = member_steps(ensemble, config.steps)?;
        let slots = config.strobe_slots();
        let total = config.total_periods();
        // Blocks of members sharing (N, vehicle), in that order.
        let mut groups: BTreeMap<(u32, usize), Vec<usize>> = BTreeMap::new();
        for (i, (m, &n)) in ensemble.members.iter().zip(&steps).enumerate() {
            groups.entry((n, m.vehicle)).or_default().push(i);
        }
        let mut tables: BTreeMap<u32, Table<T>> = BTreeMap::new();
        let mut blocks: Vec<AnyBlock<T>> = Vec::new();
        for (&(n, vehicle), members) in &groups {
            tables
                .entry(n)
                .or_insert_with(|| table::<T>(&ForcingTable::new(n)));
            let v = &ensemble.vehicles[vehicle];
            let c = Coefficients::from(v);
            let consts = [
                c.inv_m_body,
                c.inv_m_wheel,
                c.k_s,
                c.b_s,
                c.e_s,
                c.k_t,
                c.b_t,
                c.e_t,
                v.runaway_limit(),
            ]
            .map(T::of);
            for chunk in members.chunks(BLOCK) {
                blocks.push(if chunk.len() <= SMALL_BLOCK {
                    AnyBlock::Small(make_block(ensemble, chunk, n, consts))
                } else {
                    AnyBlock::Big(make_block(ensemble, chunk, n, consts))
                });
            }
        }
        let work = || -> Vec<BlockOut> {
            blocks
                .par_iter()
                .map(|b| {
                    let (n, members) = b.shape();
                    let out = b.run(&tables[&n], config, slots);
                    progress.add(total * n as u64 * members.len() as u64);
                    out
                })
                .collect()
        };
        let outs = super::in_pool(self.threads, work)?;
        let mut outcomes = vec![None; ensemble.len()];
        let mut rings = vec![[0.0; 4]; ensemble.len() * slots];
        for (b, out) in blocks.iter().zip(outs) {
            let (n, members) = b.shape();
            for (j, &i) in members.iter().enumerate() {
                outcomes[i] = Some(MemberOutcome {
                    final_state: out.states[j],
                    min: out.min[j],
                    max: out.max[j],
                    status: out.status[j],
                    steps_per_period: n,
                    strobe_first: 0,
                    strobe_len: 0,
                });
                rings[i * slots..(i + 1) * slots]
                    .copy_from_slice(&out.rings[j * slots..(j + 1) * slots]);
            }
        }
        let outcomes = outcomes
            .into_iter()
            .collect::<Option<Vec<_>>>()
            .ok_or_else(|| QcarError::Cpu("a member was left out of every block".into()))?;
        Ok(EnsembleResult::from_rings(
            self.describe(),
            config.precision,
            total,
            config.transient_periods,
            slots,
            outcomes,
            rings,
        ))
    }
}

impl Backend for CpuBackend {
    fn describe(&self) -> String {
        format!("cpu ({}, {} threads)", simd_level(), self.thread_count())
    }

    fn run(
        &self,
        ensemble: &Ensemble,
        config: &RunConfig,
        progress: &dyn Progress,
    ) -> Result<EnsembleResult> {
        ensemble.validate()?;
        config.validate()?;
        match config.precision {
            Precision::F64 => self.run_precision::<f64>(ensemble, config, progress),
            Precision::F32 => self.run_precision::<f32>(ensemble, config, progress),
        }
    }
}
