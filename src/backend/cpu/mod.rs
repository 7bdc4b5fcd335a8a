//! The fast CPU backend: members in structure-of-arrays blocks that share their step
//! count and vehicle, every step of a block computed with explicit SIMD vectors (AVX-512
//! or AVX2 with FMA, chosen at run time on x86-64; a portable form elsewhere), blocks
//! spread over cores with rayon. A block's state stays in L1 cache for the whole run, and
//! the forcing comes from the shared per-N table as one broadcast per step.
//!
//! It computes the same quantities as the reference backend (extremes with the same
//! refinement, the stroboscopic ring, divergence with the last good state), in f32 or
//! f64; the only differences are rounding (it fuses multiply-adds), which the tests bound
//! against the reference.

mod kernel;
mod road;
// Private: its x86 vector types are sound only inside the kernels `dispatch` runs
// under `#[target_feature]` after detecting the features.
mod simd;

use std::collections::BTreeMap;
use std::fmt;

use rayon::prelude::*;

use self::kernel::{Block, Table, TangentOut, Vehicle, Window};
use self::road::RoadBlock;
use self::simd::{Portable, Vector};
use super::{Backend, Pool, Progress};
use crate::ensemble::road::{RoadOutcome, RoadPlan, RoadRun, wk_kernel_constants};
use crate::ensemble::{
    Capabilities, EnsembleResult, MemberOutcome, Plan, Precision, Spare, TangentResults,
};
use crate::ensemble::{filled, zeroed};
use crate::error::{QcarError, Result};
use crate::integrate::{MAX_STEPS_PER_PERIOD, MemberStatus};
use crate::model::{N_OBSERVABLES, State};

/// Members per block: 8 to 32 vectors, enough independent work per step to hide the
/// latency of the RK4 stages, while a block's state, constants and extremes (about 30 KB
/// in f64) stay in L1 cache. Measured best among 32..256 on AVX-512.
pub const BLOCK: usize = 128;

/// An instruction set the kernel can run with.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Simd {
    /// Plain arrays that the compiler vectorizes as it can (any machine).
    Portable,
    /// x86-64 AVX2 with FMA: 4 f64 or 8 f32 lanes per vector.
    Avx2,
    /// x86-64 AVX-512F with FMA: 8 f64 or 16 f32 lanes per vector.
    Avx512,
}

impl fmt::Display for Simd {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Simd::Portable if cfg!(target_arch = "aarch64") => "portable (neon)",
            Simd::Portable => "portable",
            Simd::Avx2 => "avx2+fma",
            Simd::Avx512 => "avx512+fma",
        })
    }
}

impl Simd {
    /// Whether this machine can run it.
    pub fn is_supported(self) -> bool {
        match self {
            Simd::Portable => true,
            #[cfg(target_arch = "x86_64")]
            Simd::Avx2 => {
                std::arch::is_x86_feature_detected!("avx2")
                    && std::arch::is_x86_feature_detected!("fma")
            }
            #[cfg(target_arch = "x86_64")]
            Simd::Avx512 => {
                std::arch::is_x86_feature_detected!("avx512f")
                    && std::arch::is_x86_feature_detected!("avx2")
                    && std::arch::is_x86_feature_detected!("fma")
            }
            #[cfg(not(target_arch = "x86_64"))]
            _ => false,
        }
    }

    /// Every instruction set this machine can run, best last.
    pub fn supported() -> Vec<Simd> {
        [Simd::Portable, Simd::Avx2, Simd::Avx512]
            .into_iter()
            .filter(|s| s.is_supported())
            .collect()
    }

    /// The best instruction set of this machine.
    pub fn best() -> Simd {
        Simd::supported().pop().unwrap_or(Simd::Portable)
    }
}

/// The fast CPU backend.
#[derive(Debug, Clone, Default)]
pub struct CpuBackend {
    pool: Pool,
    /// Instruction set; `None`: the best this machine has.
    simd: Option<Simd>,
}

impl CpuBackend {
    /// A backend on `threads` worker threads (`None`: all cores, or `RAYON_NUM_THREADS`).
    pub fn new(threads: Option<usize>) -> Self {
        CpuBackend {
            pool: Pool::new(threads),
            simd: None,
        }
    }

    /// The same backend restricted to the instruction set `simd` (for tests and
    /// benchmarks; running fails if the machine lacks it).
    pub fn with_simd(mut self, simd: Simd) -> Self {
        self.simd = Some(simd);
        self
    }

    fn thread_count(&self) -> usize {
        self.pool.threads()
    }

    /// The instruction set it runs with.
    pub fn simd(&self) -> Simd {
        self.simd.unwrap_or_else(Simd::best)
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
    /// `v` in this precision: borrowed where it already is, else converted (in parallel).
    fn from_f64_slice(v: &[f64]) -> std::borrow::Cow<'_, [Self]>
    where
        Self: Clone;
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
    fn from_f64_slice(v: &[f64]) -> std::borrow::Cow<'_, [Self]> {
        std::borrow::Cow::Borrowed(v)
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
    fn from_f64_slice(v: &[f64]) -> std::borrow::Cow<'_, [Self]> {
        std::borrow::Cow::Owned(v.par_iter().map(|&x| x as f32).collect())
    }
}

/// A block kernel: runs one block through every period and writes its members' outcomes
/// and stroboscopic points.
type Kernel<T> =
    fn(&Block<T>, &Table<T>, Window<'_>, &mut [MemberOutcome], &mut [State], TangentOut<'_>);

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx2,fma")]
fn block_avx512<V: Vector>(
    b: &Block<V::Scalar>,
    t: &Table<V::Scalar>,
    c: Window<'_>,
    out: &mut [MemberOutcome],
    strobe: &mut [State],
    tangents: TangentOut<'_>,
) {
    kernel::run_block::<V>(b, t, c, out, strobe, tangents)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn block_avx2<V: Vector>(
    b: &Block<V::Scalar>,
    t: &Table<V::Scalar>,
    c: Window<'_>,
    out: &mut [MemberOutcome],
    strobe: &mut [State],
    tangents: TangentOut<'_>,
) {
    kernel::run_block::<V>(b, t, c, out, strobe, tangents)
}

fn block_portable<V: Vector>(
    b: &Block<V::Scalar>,
    t: &Table<V::Scalar>,
    c: Window<'_>,
    out: &mut [MemberOutcome],
    strobe: &mut [State],
    tangents: TangentOut<'_>,
) {
    kernel::run_block::<V>(b, t, c, out, strobe, tangents)
}

/// Puts `data` (one chunk of `chunk` entries per member, in block order; or empty when
/// not carried) into ensemble order in place: chunk `i` becomes the one that was at
/// `position[i]` (`position` a permutation). It follows the permutation's cycles, so the
/// result stays in the buffer the blocks wrote (a kept [`Spare`]'s: no fresh pages).
fn permute_chunks<T: Copy>(data: &mut [T], chunk: usize, position: &[usize]) {
    if data.is_empty() || chunk == 0 {
        return;
    }
    debug_assert_eq!(data.len(), chunk * position.len());
    let mut done = vec![false; position.len()];
    let mut held: Vec<T> = Vec::with_capacity(chunk);
    for start in 0..position.len() {
        if done[start] {
            continue;
        }
        // Each chunk of the cycle is read before it is overwritten, except the first,
        // which is held.
        held.clear();
        held.extend_from_slice(&data[start * chunk..(start + 1) * chunk]);
        let mut i = start;
        loop {
            done[i] = true;
            let k = position[i];
            if k == start {
                data[i * chunk..(i + 1) * chunk].copy_from_slice(&held);
                break;
            }
            data.copy_within(k * chunk..(k + 1) * chunk, i * chunk);
            i = k;
        }
    }
}

/// Members per block for `members` members on `threads` threads with vectors of
/// `width` lanes: [`BLOCK`], or fewer (whole vectors) so that every thread gets a block.
fn block_size(members: usize, threads: usize, width: usize) -> usize {
    let share = members.div_ceil(threads.max(1)).div_ceil(width) * width;
    share.clamp(width, BLOCK.max(width))
}

/// A vehicle's kernel constants in the kernel's precision.
fn kernel_vehicle<T: Real>(v: &crate::ensemble::VehicleConstants) -> Vehicle<T> {
    let c = &v.kernel;
    let of = T::of;
    Vehicle {
        body_ratio: of(c.body_ratio),
        m_wheel: of(c.m_wheel),
        k_s: of(c.k_s),
        b_s: of(c.b_s),
        e_s: of(c.e_s),
        k_t: of(c.k_t),
        b_t: of(c.b_t),
        e_t: of(c.e_t),
        wheel_load: of(c.wheel_load),
        tyre_clamp: if c.unilateral {
            of(c.wheel_load)
        } else {
            T::MAX
        },
        unilateral: c.unilateral,
        limit: of(v.runaway_limit),
    }
}

/// A road block kernel.
type RoadKernel<T> = fn(&RoadBlock<'_, T>, &mut [RoadOutcome]);

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx2,fma")]
fn road_avx512<V: Vector>(b: &RoadBlock<'_, V::Scalar>, out: &mut [RoadOutcome]) {
    road::run_road_block::<V>(b, out)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn road_avx2<V: Vector>(b: &RoadBlock<'_, V::Scalar>, out: &mut [RoadOutcome]) {
    road::run_road_block::<V>(b, out)
}

fn road_portable<V: Vector>(b: &RoadBlock<'_, V::Scalar>, out: &mut [RoadOutcome]) {
    road::run_road_block::<V>(b, out)
}

/// The block of `chunk` (members sharing `n` and a vehicle) in `lanes` lanes; padding
/// lanes repeat the first member. The constants come from the plan.
fn make_block<T: Real>(
    plan: &Plan<'_>,
    chunk: &[usize],
    n: u32,
    lanes: usize,
    vehicle: Vehicle<T>,
) -> Block<T> {
    let mut b = Block {
        members: chunk.to_vec(),
        n,
        lanes,
        vehicle,
        y0: Vec::with_capacity(lanes),
        neg_phi0: Vec::with_capacity(lanes),
        neg_pw: Vec::with_capacity(lanes),
        h: Vec::with_capacity(lanes),
        hh: Vec::with_capacity(lanes),
        h6: Vec::with_capacity(lanes),
    };
    // Lanes beyond the members repeat the first one.
    for j in 0..lanes {
        let i = chunk[if j < chunk.len() { j } else { 0 }];
        let c = plan.member(i);
        b.y0.push(plan.ensemble().members[i].y0);
        b.neg_phi0.push(T::of(-c.phi0));
        b.neg_pw.push(T::of(-c.phid_amp));
        b.h.push(T::of(c.h));
        b.hh.push(T::of(c.hh));
        b.h6.push(T::of(c.h6));
    }
    b
}

impl CpuBackend {
    /// Runs the plan with vectors `V` and the block kernel `kernel` made for them.
    /// Setting up blocks and gathering results run on the worker threads too: for short
    /// runs of big ensembles they are a real share of the time.
    fn run_vectors<V: Vector>(
        &self,
        plan: &Plan<'_>,
        precision: Precision,
        progress: &dyn Progress,
        kernel: Kernel<V::Scalar>,
        spare: &mut Spare,
    ) -> Result<EnsembleResult> {
        let ensemble = plan.ensemble();
        let steps = plan.all_steps();
        let slots = plan.slots();
        let total = plan.total_periods();
        let tangents = plan.tangents();
        let window = Window {
            total_periods: total,
            record_start: plan.record_start(),
            tangents,
            progress,
        };
        let width = V::WIDTH;
        // Members ordered by (N, vehicle), cut into blocks within each group.
        let key = |i: usize| (steps[i], ensemble.members[i].vehicle);
        let mut order: Vec<usize> = (0..ensemble.len()).collect();
        let identity = order.is_sorted_by_key(|&i| key(i));
        if !identity {
            order.sort_by_key(|&i| key(i));
        }
        // Small ensembles (a continuation or sweep step holds a few dozen members) are cut
        // into as many blocks as there are threads, so they use every core; large ones
        // into blocks of BLOCK. (Lanes are independent: the cut changes no result.)
        let block = block_size(order.len(), self.thread_count(), width);
        let mut chunks: Vec<std::ops::Range<usize>> = Vec::new();
        let mut start = 0;
        for end in 1..=order.len() {
            if end == order.len() || end - start == block || key(order[end]) != key(order[start]) {
                chunks.push(start..end);
                start = end;
            }
        }
        let tables: BTreeMap<u32, Table<V::Scalar>> = plan
            .tables()
            .iter()
            .map(|t| (t.steps_per_period(), Table::new(t)))
            .collect();
        let vehicles: Vec<Vehicle<V::Scalar>> =
            plan.vehicles().iter().map(kernel_vehicle).collect();
        // Filled by `filled` and `zeroed`, which clear them first.
        let buffers = std::mem::take(spare);
        let work = || -> EnsembleResult {
            // Outcomes and points in block order, written in place by the blocks.
            let blank = MemberOutcome {
                final_state: [0.0; 4],
                min: [0.0; N_OBSERVABLES],
                max: [0.0; N_OBSERVABLES],
                status: MemberStatus::Ok,
                steps_per_period: 0,
                strobe_first: 0,
                strobe_len: 0,
                contact_lost_samples: 0,
            };
            // In the spare's buffers where they are large enough (no fresh pages).
            let Spare {
                members,
                strobe,
                monodromy,
                lyapunov,
            } = buffers;
            let per_member = |on: bool| if on { order.len() } else { 0 };
            let mut outcomes = filled(members, order.len(), blank);
            let mut strobe = zeroed(strobe, order.len() * slots);
            let mut monodromy = zeroed(monodromy, per_member(tangents.monodromy));
            let mut log_growth = zeroed(lyapunov, per_member(tangents.lyapunov));
            let mut jobs = Vec::with_capacity(chunks.len());
            let (mut rest_out, mut rest_strobe) = (&mut outcomes[..], &mut strobe[..]);
            let (mut rest_mono, mut rest_log) = (&mut monodromy[..], &mut log_growth[..]);
            for range in &chunks {
                let len = range.len();
                let (o, r) = std::mem::take(&mut rest_out).split_at_mut(len);
                let (p, q) = std::mem::take(&mut rest_strobe).split_at_mut(len * slots);
                let cut = |on: bool| if on { len } else { 0 };
                let (a, b) = std::mem::take(&mut rest_mono).split_at_mut(cut(tangents.monodromy));
                let (c, d) = std::mem::take(&mut rest_log).split_at_mut(cut(tangents.lyapunov));
                jobs.push((
                    range.clone(),
                    o,
                    p,
                    TangentOut {
                        monodromy: a,
                        log_growth: c,
                    },
                ));
                (rest_out, rest_strobe, rest_mono, rest_log) = (r, q, b, d);
            }
            // One block per task: rayon otherwise runs runs of neighbouring blocks as one
            // task, and at the end of a run one thread finished its share while the other
            // still ran such a run alone (8-13 ms of a 77 ms run on 2 threads).
            jobs.into_par_iter()
                .with_max_len(1)
                .for_each(|(range, out, points, tangent_out)| {
                    // A signal: the blocks not started yet are skipped (the run fails below).
                    if progress.stop_requested() {
                        return;
                    }
                    let members = &order[range];
                    let (n, vehicle) = key(members[0]);
                    let lanes = members.len().div_ceil(width) * width;
                    let block = make_block(plan, members, n, lanes, vehicles[vehicle]);
                    kernel(&block, &tables[&n], window, out, points, tangent_out);
                });
            // The Lyapunov exponent: the log-growth over the window's time, 1/s.
            for (g, &i) in log_growth.iter_mut().zip(&order) {
                *g /= plan.window_seconds(i);
            }
            let mut lyapunov = log_growth;
            if !identity {
                // Back to ensemble order.
                let mut position = vec![0; order.len()];
                for (k, &i) in order.iter().enumerate() {
                    position[i] = k;
                }
                permute_chunks(&mut outcomes, 1, &position);
                permute_chunks(&mut strobe, slots, &position);
                permute_chunks(&mut monodromy, 1, &position);
                permute_chunks(&mut lyapunov, 1, &position);
            }
            EnsembleResult::from_finished(plan, self.describe(), precision, outcomes, strobe)
                .with_tangents(TangentResults {
                    monodromy,
                    lyapunov,
                })
        };
        let result = self.pool.install(work)?;
        // Blocks skipped after a signal: the run stops here.
        progress.check_stop()?;
        Ok(result)
    }

    /// Runs a road plan with vectors `V` and the road kernel made for them: blocks of up
    /// to [`BLOCK`] consecutive roads at one speed, spread over the worker threads.
    fn run_road_vectors<V: Vector>(
        &self,
        plan: &RoadPlan,
        precision: Precision,
        progress: &dyn Progress,
        kernel: RoadKernel<V::Scalar>,
    ) -> Result<RoadRun> {
        let width = V::WIDTH;
        let roads = &plan.roads;
        let of = V::Scalar::of;
        let work = || -> Vec<(Vec<usize>, Vec<RoadOutcome>)> {
            // In f64 the plan's tables themselves; in f32 one copy.
            let heights = V::Scalar::from_f64_slice(&roads.heights);
            let slopes = V::Scalar::from_f64_slice(&roads.scaled_slopes);
            let weights: Vec<Vec<[V::Scalar; 8]>> = plan
                .groups
                .iter()
                .map(|g| g.grid.weights.iter().map(|w| w.map(of)).collect())
                .collect();
            let filter = wk_kernel_constants().map(of);
            let vehicle = kernel_vehicle::<V::Scalar>(&plan.vehicle);
            // Members ordered by (speed group, road), cut into blocks of consecutive roads
            // (fewer than BLOCK where that gives every thread a block).
            let road_block = block_size(plan.members.len(), self.thread_count(), width);
            let mut order: Vec<usize> = (0..plan.members.len()).collect();
            order.sort_by_key(|&i| (plan.members[i].group, plan.members[i].road));
            let mut jobs: Vec<&[usize]> = Vec::new();
            let mut rest = &order[..];
            while let Some(&first) = rest.first() {
                let m0 = plan.members[first];
                let len = rest
                    .iter()
                    .enumerate()
                    .take(road_block)
                    .take_while(|&(j, &i)| {
                        let m = plan.members[i];
                        m.group == m0.group && m.road == m0.road + j
                    })
                    .count();
                let (block, tail) = rest.split_at(len);
                jobs.push(block);
                rest = tail;
            }
            // One block per task (see `run_vectors`).
            jobs.into_par_iter()
                .with_max_len(1)
                .map(|indices| {
                    let m0 = plan.members[indices[0]];
                    let group = &plan.groups[m0.group];
                    let members = indices.len();
                    let h = group.grid.step;
                    // Lanes start at a column that is a multiple of the width, so every
                    // vector's load stays within the columns (a multiple of 16).
                    let base = m0.road - m0.road % width;
                    let block = RoadBlock {
                        heights: &heights,
                        slopes: &slopes,
                        columns: roads.columns,
                        first_lane: base,
                        first_member_lane: m0.road - base,
                        members,
                        lanes: (m0.road + members - base).div_ceil(width) * width,
                        weights: &weights[m0.group],
                        steps_per_sample: group.grid.steps_per_sample as u64,
                        start: plan.start,
                        h: of(h),
                        hh: of(0.5 * h),
                        h6: of(h / 6.0),
                        transient_steps: group.transient_steps,
                        record_steps: group.record_steps,
                        vehicle,
                        filter,
                        wheel_load_n: plan.vehicle.coefficients.wheel_load,
                        progress,
                    };
                    let blank = RoadOutcome {
                        status: MemberStatus::Ok,
                        metrics: crate::integrate::road::RideMetrics::nan(),
                    };
                    let mut out = vec![blank; members];
                    if !progress.stop_requested() {
                        kernel(&block, &mut out);
                        progress.add(group.total_steps() * members as u64);
                    }
                    (indices.to_vec(), out)
                })
                .collect()
        };
        let blocks = self.pool.install(work)?;
        progress.check_stop()?;
        let blank = RoadOutcome {
            status: MemberStatus::Ok,
            metrics: crate::integrate::road::RideMetrics::nan(),
        };
        let mut outcomes = vec![blank; plan.members.len()];
        for (indices, out) in blocks {
            for (&i, o) in indices.iter().zip(out) {
                outcomes[i] = o;
            }
        }
        Ok(RoadRun {
            outcomes,
            backend: self.describe(),
            precision,
        })
    }

    /// Picks the vectors and road kernel for the instruction set and precision.
    fn dispatch_road(&self, plan: &RoadPlan, progress: &dyn Progress) -> Result<RoadRun> {
        let simd = self.checked_simd()?;
        let precision = plan.precision_on(&self.capabilities())?;
        let (e, c, p) = (plan, precision, progress);
        match (simd, precision) {
            #[cfg(target_arch = "x86_64")]
            (Simd::Avx512, Precision::F64) => {
                type V = simd::Avx512F64;
                // SAFETY: AVX-512F, AVX2 and FMA were detected (checked_simd).
                self.run_road_vectors::<V>(e, c, p, |b, o| unsafe { road_avx512::<V>(b, o) })
            }
            #[cfg(target_arch = "x86_64")]
            (Simd::Avx512, Precision::F32) => {
                type V = simd::Avx512F32;
                // SAFETY: as above.
                self.run_road_vectors::<V>(e, c, p, |b, o| unsafe { road_avx512::<V>(b, o) })
            }
            #[cfg(target_arch = "x86_64")]
            (Simd::Avx2, Precision::F64) => {
                type V = simd::Avx2F64;
                // SAFETY: AVX2 and FMA were detected.
                self.run_road_vectors::<V>(e, c, p, |b, o| unsafe { road_avx2::<V>(b, o) })
            }
            #[cfg(target_arch = "x86_64")]
            (Simd::Avx2, Precision::F32) => {
                type V = simd::Avx2F32;
                // SAFETY: as above.
                self.run_road_vectors::<V>(e, c, p, |b, o| unsafe { road_avx2::<V>(b, o) })
            }
            (_, Precision::F64) => self.run_road_vectors::<Portable<f64, 4>>(
                e,
                c,
                p,
                road_portable::<Portable<f64, 4>>,
            ),
            (_, Precision::F32) => self.run_road_vectors::<Portable<f32, 8>>(
                e,
                c,
                p,
                road_portable::<Portable<f32, 8>>,
            ),
        }
    }

    /// The instruction set, or an error when this machine lacks it.
    fn checked_simd(&self) -> Result<Simd> {
        let simd = self.simd();
        if !simd.is_supported() {
            return Err(QcarError::UnsupportedSimd {
                requested: simd.to_string(),
                supported: Simd::supported()
                    .iter()
                    .map(|s| s.to_string())
                    .collect::<Vec<_>>()
                    .join(", "),
            });
        }
        Ok(simd)
    }

    /// Picks the vectors and kernel for the instruction set and precision.
    fn dispatch(
        &self,
        plan: &Plan<'_>,
        progress: &dyn Progress,
        spare: &mut Spare,
    ) -> Result<EnsembleResult> {
        let simd = self.checked_simd()?;
        let precision = plan.precision_on(&self.capabilities())?;
        let (e, c, p, r) = (plan, precision, progress, spare);
        match (simd, precision) {
            #[cfg(target_arch = "x86_64")]
            (Simd::Avx512, Precision::F64) => {
                type V = simd::Avx512F64;
                // SAFETY: AVX-512F, AVX2 and FMA were detected (is_supported above).
                self.run_vectors::<V>(
                    e,
                    c,
                    p,
                    |b, t, c, o, s, g| unsafe { block_avx512::<V>(b, t, c, o, s, g) },
                    r,
                )
            }
            #[cfg(target_arch = "x86_64")]
            (Simd::Avx512, Precision::F32) => {
                type V = simd::Avx512F32;
                // SAFETY: as above.
                self.run_vectors::<V>(
                    e,
                    c,
                    p,
                    |b, t, c, o, s, g| unsafe { block_avx512::<V>(b, t, c, o, s, g) },
                    r,
                )
            }
            #[cfg(target_arch = "x86_64")]
            (Simd::Avx2, Precision::F64) => {
                type V = simd::Avx2F64;
                // SAFETY: AVX2 and FMA were detected.
                self.run_vectors::<V>(
                    e,
                    c,
                    p,
                    |b, t, c, o, s, g| unsafe { block_avx2::<V>(b, t, c, o, s, g) },
                    r,
                )
            }
            #[cfg(target_arch = "x86_64")]
            (Simd::Avx2, Precision::F32) => {
                type V = simd::Avx2F32;
                // SAFETY: as above.
                self.run_vectors::<V>(
                    e,
                    c,
                    p,
                    |b, t, c, o, s, g| unsafe { block_avx2::<V>(b, t, c, o, s, g) },
                    r,
                )
            }
            (_, Precision::F64) => {
                self.run_vectors::<Portable<f64, 4>>(e, c, p, block_portable::<Portable<f64, 4>>, r)
            }
            (_, Precision::F32) => {
                self.run_vectors::<Portable<f32, 8>>(e, c, p, block_portable::<Portable<f32, 8>>, r)
            }
        }
    }
}

impl Backend for CpuBackend {
    fn describe(&self) -> String {
        let threads = self.thread_count();
        let plural = if threads == 1 { "" } else { "s" };
        format!("cpu ({}, {threads} thread{plural})", self.simd())
    }

    fn capabilities(&self) -> Capabilities {
        Capabilities {
            name: format!("cpu ({})", self.simd()),
            precisions: vec![Precision::F32, Precision::F64],
            max_steps_per_period: MAX_STEPS_PER_PERIOD,
            adapter: None,
            tangents: true,
        }
    }

    fn run_plan(&self, plan: &Plan<'_>, progress: &dyn Progress) -> Result<EnsembleResult> {
        self.dispatch(plan, progress, &mut Spare::default())
    }

    fn run_plan_reusing(
        &self,
        plan: &Plan<'_>,
        progress: &dyn Progress,
        spare: &mut Spare,
    ) -> Result<EnsembleResult> {
        self.dispatch(plan, progress, spare)
    }

    fn run_road(&self, plan: &RoadPlan, progress: &dyn Progress) -> Result<RoadRun> {
        self.dispatch_road(plan, progress)
    }
}

#[cfg(test)]
mod tests {
    use super::permute_chunks;

    /// The in-place permutation gives what gathering into a new buffer gives: for the
    /// identity, a swap, one long cycle, and a scramble of many cycles, in chunks of 1
    /// and 3.
    #[test]
    fn permute_chunks_gathers_in_place() {
        let n = 97;
        let scramble: Vec<usize> = (0..n).map(|i| (i * 37 + 11) % n).collect();
        let mut shuffled: Vec<usize> = (0..n).collect();
        shuffled.swap(3, 90);
        shuffled[10..60].reverse();
        let cases = [
            (0..n).collect::<Vec<_>>(),
            {
                let mut p: Vec<usize> = (0..n).collect();
                p.swap(5, 40);
                p
            },
            (0..n).map(|i| (i + 1) % n).collect(),
            scramble,
            shuffled,
        ];
        for position in &cases {
            for chunk in [1, 3] {
                let data: Vec<u32> = (0..(n * chunk) as u32).map(|v| v * 7 + 1).collect();
                let gathered: Vec<u32> = position
                    .iter()
                    .flat_map(|&k| data[k * chunk..(k + 1) * chunk].iter().copied())
                    .collect();
                let mut permuted = data.clone();
                permute_chunks(&mut permuted, chunk, position);
                assert_eq!(permuted, gathered, "chunk {chunk}");
            }
        }
        let mut empty: Vec<u32> = Vec::new();
        permute_chunks(&mut empty, 4, &[]);
        assert!(empty.is_empty());
    }
}
