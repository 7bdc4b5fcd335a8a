//! Members into blocks and back: the block size, a block's lanes and constants in the
//! kernel's precision, and the results put back into ensemble order.

use super::BLOCK;
use super::kernel::{Block, Vehicle};
use super::real::Real;
use crate::ensemble::Plan;

/// Puts `data` (one chunk of `chunk` entries per member, in block order; or empty when
/// not carried) into ensemble order in place: chunk `i` becomes the one that was at
/// `position[i]` (`position` a permutation). It follows the permutation's cycles, so the
/// result stays in the buffer the blocks wrote (a kept [`Spare`]'s: no fresh pages).
pub(super) fn permute_chunks<T: Copy>(data: &mut [T], chunk: usize, position: &[usize]) {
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
pub(super) fn block_size(members: usize, threads: usize, width: usize) -> usize {
    let share = members.div_ceil(threads.max(1)).div_ceil(width) * width;
    share.clamp(width, BLOCK.max(width))
}

/// A vehicle's kernel constants in the kernel's precision.
pub(super) fn kernel_vehicle<T: Real>(v: &crate::ensemble::VehicleConstants) -> Vehicle<T> {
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
        tyre_clamp: of(v.tyre_clamp(T::MAX.to_f64())),
        unilateral: c.unilateral,
        limit: of(v.runaway_limit),
    }
}

/// The block of `chunk` (members sharing `n` and a vehicle) in `lanes` lanes; padding
/// lanes repeat the first member. The constants come from the plan.
pub(super) fn make_block<T: Real>(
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
        let c = plan.kernel_member(i);
        b.y0.push(plan.ensemble().members[i].y0);
        b.neg_phi0.push(T::of(c.neg_phi0));
        b.neg_pw.push(T::of(c.neg_phid_amp));
        b.h.push(T::of(c.h));
        b.hh.push(T::of(c.hh));
        b.h6.push(T::of(c.h6));
    }
    b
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
