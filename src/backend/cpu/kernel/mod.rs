//! The CPU kernel: one block of lanes through every period, written once over the
//! [`Vector`] trait and instantiated per instruction set by `super::dispatch`.
//!
//! Step for step it is the algorithm of the reference integrator and of
//! shaders/ensemble.wgsl (classical RK4 with the forcing from the shared per-N table, the
//! forces in the factored form of `KernelConstants` with the shader's multiply-adds,
//! extremes of the five observables refined by a parabola through three samples as in
//! src/analysis/extrema.rs, the stroboscopic ring, divergence with the last good state).
//! Work that cannot change the result is skipped per vector, not per lane: samples on
//! strictly monotone stretches (see `step::record`), parabola vertices unless some lane of
//! the vector has a turning point, and blends for diverged lanes unless some lane of the
//! vector has diverged. The divergence test itself runs once a period while every lane
//! of the block runs: a period's steps go unchecked, carrying only the largest |x1|,
//! |x2|, and a period at whose end some lane is out of bounds runs again from its start
//! with the per-step test (a non-finite state stays non-finite), so the results are
//! those of the per-step test, bit for bit.
//!
//! The files follow one way: `types` (the block and its constants), `tangent` (the
//! tangent columns), `step` (one step), and here the periods and the block's run.

mod step;
mod tangent;
mod types;

use crate::backend::cpu::Real;
use crate::backend::cpu::simd::Vector;
use crate::ensemble::{LYAPUNOV_START, MemberOutcome, finish_member, ring_shift};
use crate::integrate::MemberStatus;
use crate::model::N_OBSERVABLES;
use crate::model::State;
pub(super) use step::accel_with;
use step::*;
use tangent::*;
use types::*;
pub(super) use types::{Block, Splat, Table, TangentOut, Vehicle, Window, twice_plus};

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
