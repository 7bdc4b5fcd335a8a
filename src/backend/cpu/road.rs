//! The CPU road kernel: one block of lanes on consecutive roads at one speed, written
//! once over the [`Vector`] trait and instantiated per instruction set by
//! `super::run_road`.
//!
//! Step for step it is the reference road integrator (src/integrate/road.rs) and
//! shaders/road.wgsl: classical RK4 on the vehicle's four states and the `Wk` filter's
//! eight, the ground at each stage from two samples of the road table with the
//! [`RoadGrid`](crate::integrate::road::RoadGrid)'s Hermite weights (the lanes of a block
//! share the speed, so they share the sample and the weights: one broadcast per stage,
//! and the roads side by side make each vector's samples one load), the forces of
//! [`accel_with`], and the metrics summed at each step's start over the recorded window:
//! partial sums over [`ROAD_SUM_CHUNK`] steps in the kernel's precision, their totals in
//! f64. As in the harmonic kernel, the divergence test runs once a chunk while every lane
//! of the block runs (see [`run_road_block`]): the results are those of the per-step test,
//! bit for bit.

use super::Real;
use super::kernel::{Splat, Vehicle, accel_with, twice_plus};
use super::simd::Vector;
use crate::ensemble::road::{ROAD_SUM_CHUNK, RoadOutcome};
use crate::integrate::MemberStatus;
use crate::integrate::road::RideMetrics;

/// One block: lanes on consecutive road columns at one speed, some of them members.
pub(super) struct RoadBlock<'a, T> {
    /// Heights, m, and slopes times the spacing, m, sample-major, `columns` wide.
    pub heights: &'a [T],
    pub slopes: &'a [T],
    pub columns: usize,
    /// The first lane's road column, a multiple of the vector width (lanes are on
    /// consecutive columns).
    pub first_lane: usize,
    /// The lane of the first member: members are lanes `first_member_lane..` on
    /// consecutive roads; the lanes around them run on neighbouring (or padding) roads and
    /// are discarded.
    pub first_member_lane: usize,
    /// Members.
    pub members: usize,
    /// Lanes, a multiple of the vector width (`first_lane + lanes <= columns`).
    pub lanes: usize,
    /// Hermite weights per half-step fraction (height, then ground velocity).
    pub weights: &'a [[T; 8]],
    /// RK4 steps per road sample.
    pub steps_per_sample: u64,
    /// The sample the run starts at.
    pub start: usize,
    /// h, h/2, h/6, s.
    pub h: T,
    pub hh: T,
    pub h6: T,
    /// Steps before recording, and recorded.
    pub transient_steps: u64,
    pub record_steps: u64,
    pub vehicle: Vehicle<T>,
    /// `Wk` per section: a0, a1, b0 - a0 b2, b1 - a1 b2, b2.
    pub filter: [T; 20],
    /// W, N (the dynamic load coefficient's denominator).
    pub wheel_load_n: f64,
    /// Where the run learns that it is asked to stop (between chunks of steps).
    pub progress: &'a dyn crate::backend::Progress,
}

/// The running state of one vector of lanes: the vehicle's, the filter's, whether the
/// lane runs (1) or has diverged (0), and the ground where its next step starts.
#[derive(Clone, Copy)]
struct RoadLanes<V> {
    y: [V; 4],
    q: [V; 8],
    alive: V,
    /// The ground (displacement, velocity) at the start of the next step: the end of the
    /// previous one, the same sample and weights, so it is computed once.
    ground: (V, V),
    /// The largest |x1|, |x2| (m) and filter size |q6| + |q7| after the unchecked steps
    /// of this chunk (see [`run_road_block`]; a NaN may drop earlier values, but it lasts
    /// to the chunk's end, where the state itself is tested); unused by checked steps.
    worst: (V, V),
}

/// Partial sums of one vector of lanes: squares of body acceleration, weighted
/// acceleration, tyre force (N) and travel; peaks of |body acceleration| and |travel|;
/// samples with `F_t > W`.
#[derive(Clone, Copy)]
struct Sums<V> {
    acc2: V,
    acc_peak: V,
    aw2: V,
    ft2: V,
    travel2: V,
    travel_peak: V,
    lost: V,
}

/// The `Wk` filter's rate and output at filter state `q` and input `u` (the body
/// acceleration), section after section: `q0' = q1`, `q1' = x - a0 q0 - a1 q1`, output
/// `c0 q0 + c1 q1 + b2 x` feeding the next section.
#[inline(always)]
fn wk_rate<V: Vector>(f: &[[V; 5]; 4], q: &[V; 8], u: V) -> ([V; 8], V) {
    let mut dq = [u; 8];
    let mut x = u;
    for (s, [neg_a0, neg_a1, c0, c1, b2]) in f.iter().enumerate() {
        let (q0, q1) = (q[2 * s], q[2 * s + 1]);
        dq[2 * s] = q1;
        dq[2 * s + 1] = neg_a0.mul_add(q0, neg_a1.mul_add(q1, x));
        x = c0.mul_add(q0, c1.mul_add(q1, *b2 * x));
    }
    (dq, x)
}

/// The ground's displacement and velocity for the vector of lanes at `i` (its first
/// lane's index into the tables) with the stage's weights `w`.
#[inline(always)]
fn ground<V: Vector>(
    heights: &[V::Scalar],
    slopes: &[V::Scalar],
    columns: usize,
    i: usize,
    w: &[V; 8],
) -> (V, V) {
    let (z0, s0) = (V::load(&heights[i..]), V::load(&slopes[i..]));
    let j = i + columns;
    let (z1, s1) = (V::load(&heights[j..]), V::load(&slopes[j..]));
    (
        w[3].mul_add(s1, w[2].mul_add(z1, w[1].mul_add(s0, w[0] * z0))),
        w[7].mul_add(s1, w[6].mul_add(z1, w[5].mul_add(s0, w[4] * z0))),
    )
}

/// The first lane's index into the tables and the weights (as vectors) of the ground at
/// half-step `half` for a block.
#[inline(always)]
fn locate<V: Vector>(b: &RoadBlock<'_, V::Scalar>, half: u64) -> (usize, [V; 8]) {
    let per = 2 * b.steps_per_sample;
    let (sample, frac) = ((half / per) as usize, (half % per) as usize);
    let w = &b.weights[frac];
    let splats = [
        V::splat(w[0]),
        V::splat(w[1]),
        V::splat(w[2]),
        V::splat(w[3]),
        V::splat(w[4]),
        V::splat(w[5]),
        V::splat(w[6]),
        V::splat(w[7]),
    ];
    ((b.start + sample) * b.columns + b.first_lane, splats)
}

/// One RK4 stage's rates: of the vehicle, of the filter, and the stage's travel, tyre
/// force over m (used and free) and weighted acceleration.
#[inline(always)]
fn stage<V: Vector, const CLAMP: bool>(
    k: &Splat<V>,
    f: &[[V; 5]; 4],
    neg_one: V,
    y: &[V; 4],
    q: &[V; 8],
    (phi, phid): (V, V),
) -> ([V; 4], [V; 8], [V; 4]) {
    let (a1, a2, d, ft, _, free) =
        accel_with::<V, CLAMP>(k, (y[0], y[1], y[2], y[3]), neg_one, phi, neg_one, phid);
    let (dq, weighted) = wk_rate(f, q, a1);
    ([y[1], a1, y[3], a2], dq, [d, ft, free, weighted])
}

/// `y + c dy` and `q + c dq`.
#[inline(always)]
fn along<V: Vector>(c: V, y: &[V; 4], dy: &[V; 4], q: &[V; 8], dq: &[V; 8]) -> ([V; 4], [V; 8]) {
    let (mut ny, mut nq) = (*y, *q);
    for r in 0..4 {
        ny[r] = c.mul_add(dy[r], y[r]);
    }
    for r in 0..8 {
        nq[r] = c.mul_add(dq[r], q[r]);
    }
    (ny, nq)
}

/// What every step of a block shares: the vehicle's and the filter's constants as
/// vectors, -1 (the ground terms' sign), and h, h/2, h/6 (s).
struct StepConstants<'a, V> {
    k: &'a Splat<V>,
    filter: &'a [[V; 5]; 4],
    neg_one: V,
    h: V,
    hh: V,
    h6: V,
}

/// What a block's steps change: the lanes, the chunk's partial sums, each lane's
/// divergence step, and a scratch pair of vectors' lanes.
struct BlockRun<V: Vector> {
    lanes: Vec<RoadLanes<V>>,
    sums: Vec<Sums<V>>,
    diverged_at: Vec<Option<u64>>,
    pair: Vec<V::Scalar>,
}

/// |q6| + |q7|: the filter's last section, which a non-finite state anywhere in the
/// filter reaches within the step (its sections are a cascade, each fed by the one before
/// within the stage), so its two states stand for all eight.
#[inline(always)]
fn filter_size<V: Vector>(q: &[V; 8]) -> V {
    q[6].abs() + q[7].abs()
}

/// The steps `steps` of every vector of lanes. `CHECKED` steps test every lane for
/// divergence and stop it at its last good state (noting the step in `diverged_at`);
/// unchecked ones (every lane running) only carry the largest |x1|, |x2| and filter size
/// in `worst`, for [`run_road_block`]'s test at the chunk's end. Without `CLAMP` the tyre
/// force is not clamped (only for unchecked steps with smooth contact).
#[inline(always)]
fn chunk_steps<V: Vector, const CHECKED: bool, const CLAMP: bool>(
    b: &RoadBlock<'_, V::Scalar>,
    c: &StepConstants<'_, V>,
    run: &mut BlockRun<V>,
    steps: std::ops::Range<u64>,
) {
    let BlockRun {
        lanes,
        sums,
        diverged_at,
        pair,
    } = run;
    let (k, f, neg_one) = (c.k, c.filter, c.neg_one);
    let (h, hh, h6) = (c.h, c.hh, c.h6);
    let width = V::WIDTH;
    let zero = V::Scalar::ZERO;
    for i in steps {
        let record = i >= b.transient_steps;
        let (gm, g1) = (locate::<V>(b, 2 * i + 1), locate::<V>(b, 2 * i + 2));
        for (v, (s, x)) in lanes.iter_mut().zip(sums.iter_mut()).enumerate() {
            let RoadLanes {
                y,
                q,
                alive,
                ground: ground_0,
                worst,
            } = *s;
            let (hs, sl, cols) = (b.heights, b.slopes, b.columns);
            let offset = v * width;
            let (dy1, dq1, [d, ft, free, weighted]) =
                stage::<V, CLAMP>(k, f, neg_one, &y, &q, ground_0);
            let (yb, qb) = along(hh, &y, &dy1, &q, &dq1);
            let ground_m = ground::<V>(hs, sl, cols, gm.0 + offset, &gm.1);
            let (dy2, dq2, _) = stage::<V, CLAMP>(k, f, neg_one, &yb, &qb, ground_m);
            let (yc, qc) = along(hh, &y, &dy2, &q, &dq2);
            let (dy3, dq3, _) = stage::<V, CLAMP>(k, f, neg_one, &yc, &qc, ground_m);
            let (yd, qd) = along(h, &y, &dy3, &q, &dq3);
            let ground_1 = ground::<V>(hs, sl, cols, g1.0 + offset, &g1.1);
            let (dy4, dq4, _) = stage::<V, CLAMP>(k, f, neg_one, &yd, &qd, ground_1);
            let (mut ny, mut nq) = (y, q);
            for r in 0..4 {
                ny[r] = h6.mul_add(twice_plus(dy2[r] + dy3[r], dy1[r]) + dy4[r], y[r]);
            }
            for r in 0..8 {
                nq[r] = h6.mul_add(twice_plus(dq2[r] + dq3[r], dq1[r]) + dq4[r], q[r]);
            }
            if record {
                // (A lane that has diverged sums its frozen state: its metrics are
                // NaN in the end, whatever the sums.)
                let acc = dy1[1];
                let force = ft * k.m_wheel;
                x.acc2 = acc.mul_add(acc, x.acc2);
                x.acc_peak = x.acc_peak.max(acc.abs());
                x.aw2 = weighted.mul_add(weighted, x.aw2);
                x.ft2 = force.mul_add(force, x.ft2);
                x.travel2 = d.mul_add(d, x.travel2);
                x.travel_peak = x.travel_peak.max(d.abs());
                x.lost = x.lost + V::select(free.gt(k.wheel_load), k.one, k.zero);
            }
            let filter_size = filter_size(&nq);
            if !CHECKED {
                *s = RoadLanes {
                    y: ny,
                    q: nq,
                    alive,
                    ground: ground_1,
                    worst: (
                        worst.0.max(ny[0].abs().max(ny[2].abs())),
                        worst.1.max(filter_size),
                    ),
                };
                continue;
            }
            // Comparisons are false for NaN: a NaN state fails them too.
            let running = alive.gt(k.zero);
            let keep = ny[0].abs().le_and(k.limit, running);
            let keep = ny[2].abs().le_and(k.limit, keep);
            let keep = ny[1].abs().le_and(k.max, keep);
            let keep = ny[3].abs().le_and(k.max, keep);
            let keep = filter_size.le_and(k.max, keep);
            if V::all(keep) {
                *s = RoadLanes {
                    y: ny,
                    q: nq,
                    alive,
                    ground: ground_1,
                    worst,
                };
            } else {
                if !V::same(keep, running) {
                    // Some lane stops at this step: note which.
                    V::select(keep, k.one, k.zero).store(&mut pair[..width]);
                    alive.store(&mut pair[width..]);
                    for lane in 0..width {
                        if pair[lane] == zero && pair[width + lane] > zero {
                            diverged_at[v * width + lane].get_or_insert(i);
                        }
                    }
                }
                // Lanes that stop keep their last good state.
                for r in 0..4 {
                    ny[r] = V::select(keep, ny[r], y[r]);
                }
                for r in 0..8 {
                    nq[r] = V::select(keep, nq[r], q[r]);
                }
                *s = RoadLanes {
                    y: ny,
                    q: nq,
                    alive: V::select(keep, k.one, k.zero),
                    ground: ground_1,
                    worst,
                };
            }
        }
    }
}

/// Runs one block through every step and writes its members' outcomes to `out`.
#[inline(always)]
pub(super) fn run_road_block<V: Vector>(b: &RoadBlock<'_, V::Scalar>, out: &mut [RoadOutcome]) {
    let width = V::WIDTH;
    let vectors = b.lanes / width;
    let zero = V::Scalar::ZERO;
    let one = V::Scalar::ONE;
    let k = Splat::<V>::new(&b.vehicle);
    let splat = V::splat;
    let mut f = [[k.zero; 5]; 4];
    for (s, section) in f.iter_mut().enumerate() {
        let c = &b.filter[5 * s..5 * s + 5];
        *section = [
            splat(-c[0]),
            splat(-c[1]),
            splat(c[2]),
            splat(c[3]),
            splat(c[4]),
        ];
    }
    let neg_one = splat(-one);
    let (h, hh, h6) = (splat(b.h), splat(b.hh), splat(b.h6));
    // At rest on the road's height at the start, the filter empty.
    let lanes: Vec<RoadLanes<V>> = (0..vectors)
        .map(|v| {
            let g0 = locate::<V>(b, 0);
            let i = g0.0 + v * width;
            let z = V::load(&b.heights[i..]);
            RoadLanes {
                y: [z, k.zero, z, k.zero],
                q: [k.zero; 8],
                alive: k.one,
                ground: ground::<V>(b.heights, b.slopes, b.columns, i, &g0.1),
                worst: (k.zero, k.zero),
            }
        })
        .collect();
    let blank = Sums {
        acc2: k.zero,
        acc_peak: k.zero,
        aw2: k.zero,
        ft2: k.zero,
        travel2: k.zero,
        travel_peak: k.zero,
        lost: k.zero,
    };
    let mut run = BlockRun {
        lanes,
        sums: vec![blank; vectors],
        diverged_at: vec![None; b.lanes],
        pair: vec![zero; 2 * width],
    };
    let mut totals = vec![[0.0f64; 6]; b.lanes];
    let mut lost = vec![0u64; b.lanes];
    let mut scratch = vec![zero; b.lanes];
    let total = b.transient_steps + b.record_steps;
    let consts = StepConstants {
        k: &k,
        filter: &f,
        neg_one,
        h,
        hh,
        h6,
    };
    let mut saved = run.lanes.clone();
    let mut chunk_start = 0u64;
    while chunk_start < total {
        if b.progress.stop_requested() {
            return;
        }
        let chunk_end = (chunk_start + ROAD_SUM_CHUNK).min(total);
        let steps = chunk_start..chunk_end;
        if run.lanes.iter().all(|s| V::all(s.alive.gt(k.zero))) {
            // Every lane runs: as in the harmonic kernel (src/backend/cpu/kernel.rs), the
            // chunk's steps go unchecked, carrying only the largest |x1|, |x2| and filter
            // size, and a chunk at whose end some lane is out of bounds (the maxima beyond
            // their limits, or the state beyond them or not finite: a non-finite state
            // stays non-finite) runs again from its start with the per-step test. Its
            // sums start blank either way. Smooth contact's clamp is skipped too: a free
            // tyre force of +infinity turns the lane non-finite.
            saved.copy_from_slice(&run.lanes);
            for s in run.lanes.iter_mut() {
                s.worst = (k.zero, k.zero);
            }
            if k.unilateral {
                chunk_steps::<V, false, true>(b, &consts, &mut run, steps.clone());
            } else {
                chunk_steps::<V, false, false>(b, &consts, &mut run, steps.clone());
            }
            let healthy = run.lanes.iter().all(|s| {
                let x_ok = s.y[0].abs().le_and(k.limit, s.y[2].abs().le(k.limit));
                let v_ok = s.y[1].abs().le_and(k.max, s.y[3].abs().le(k.max));
                let q_ok = filter_size(&s.q).le(k.max);
                let worst_ok = s.worst.0.le_and(k.limit, s.worst.1.le(k.max));
                V::all(x_ok & v_ok & q_ok & worst_ok)
            });
            if !healthy {
                run.lanes.copy_from_slice(&saved);
                run.sums.iter_mut().for_each(|x| *x = blank);
                chunk_steps::<V, true, true>(b, &consts, &mut run, steps);
            }
        } else {
            chunk_steps::<V, true, true>(b, &consts, &mut run, steps);
        }
        // The chunk's partial sums into the f64 totals (peaks: the larger).
        let parts: [fn(&Sums<V>) -> V; 6] = [
            |x| x.acc2,
            |x| x.acc_peak,
            |x| x.aw2,
            |x| x.ft2,
            |x| x.travel2,
            |x| x.travel_peak,
        ];
        for (c, part) in parts.iter().enumerate() {
            for (v, x) in run.sums.iter().enumerate() {
                part(x).store(&mut scratch[v * width..(v + 1) * width]);
            }
            for (t, p) in totals.iter_mut().zip(&scratch) {
                let p = p.to_f64();
                t[c] = if c == 1 || c == 5 {
                    t[c].max(p)
                } else {
                    t[c] + p
                };
            }
        }
        for (v, x) in run.sums.iter().enumerate() {
            x.lost.store(&mut scratch[v * width..(v + 1) * width]);
        }
        for (t, p) in lost.iter_mut().zip(&scratch) {
            *t += p.to_f64() as u64;
        }
        run.sums.iter_mut().for_each(|x| *x = blank);
        chunk_start = chunk_end;
    }
    for (k, o) in out.iter_mut().enumerate().take(b.members) {
        let lane = b.first_member_lane + k;
        *o = match run.diverged_at[lane] {
            Some(step) => RoadOutcome {
                status: MemberStatus::Diverged { period: step },
                metrics: RideMetrics::nan(),
            },
            None => RoadOutcome {
                status: MemberStatus::Ok,
                metrics: RideMetrics::from_sums(
                    totals[lane],
                    lost[lane],
                    b.record_steps,
                    b.wheel_load_n,
                ),
            },
        };
    }
}
