//! Planning a GPU run, pure functions without an adapter: members into batches that
//! respect the device's binding, dispatch and memory limits, and each batch's periods
//! into dispatches short enough for drivers' loop and watchdog limits.

use super::GpuOptions;
use super::layout::{BatchBytes, DispatchParams, table_entries, widest_member_record};
use crate::ensemble::Precision;
use crate::error::{QcarError, Result};

/// The limits batching respects.
#[derive(Debug, Clone, PartialEq)]
pub struct DeviceLimits {
    /// The adapter's name, for errors.
    pub adapter: String,
    /// Bytes of any one storage binding.
    pub binding_bytes: u64,
    /// Bytes of any one buffer (the read-back copy holds three bindings' worth).
    pub buffer_bytes: u64,
    /// Workgroups per dispatch dimension.
    pub max_workgroups: u64,
    /// Invocations per workgroup.
    pub workgroup_size: u32,
    /// Device bytes of one batch (members, state, ring, read-back).
    pub max_batch_bytes: u64,
}

/// Members of one batch, in batch order, as indices into the ensemble.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Batch {
    /// Ensemble indices, by ascending step count.
    pub members: Vec<usize>,
    /// Distinct step counts with the offset of their forcing table (in entries).
    pub tables: Vec<(u32, u32)>,
    /// Table entries in all.
    pub table_entries: usize,
}

impl Batch {
    /// The offset of the forcing table of `n` steps per period (in entries).
    pub fn table_offset(&self, n: u32) -> u32 {
        self.tables
            .binary_search_by_key(&n, |t| t.0)
            .map_or(0, |k| self.tables[k].1)
    }

    /// Largest step count in the batch.
    pub fn max_steps(&self) -> u32 {
        self.tables.last().map_or(1, |t| t.0)
    }
}

/// Splits members (sorted by step count, so that a workgroup shares its loop length) into
/// batches that respect every binding and dispatch limit and the memory budget.
pub fn plan_batches(
    steps: &[u32],
    slots: usize,
    vehicles: usize,
    precision: Precision,
    tangents: bool,
    limits: &DeviceLimits,
) -> Result<Vec<Batch>> {
    let limit = limits.binding_bytes;
    let widest = widest_member_record(slots, precision);
    let bytes = |members: usize| BatchBytes::new(members, slots, 0, 0, precision, tangents);
    let per_member = bytes(1).total() - bytes(0).total();
    let by_binding = limit / widest;
    let read_back = bytes(1).read_back;
    let by_read_back = limits.buffer_bytes / read_back.max(1);
    let by_budget = limits.max_batch_bytes / per_member.max(1);
    let by_dispatch = limits.max_workgroups * limits.workgroup_size as u64;
    let cap = by_binding
        .min(by_read_back)
        .min(by_dispatch)
        .min(by_budget.max(1))
        .min(u32::MAX as u64) as usize;
    if cap == 0 {
        return Err(QcarError::DeviceLimit {
            adapter: limits.adapter.clone(),
            what: format!("one member with {slots} stroboscopic slots"),
            needed: widest,
            limit,
        });
    }
    let vehicle_bytes = BatchBytes::new(0, slots, 0, vehicles, precision, false).bindings[1];
    if vehicle_bytes > limit {
        return Err(QcarError::DeviceLimit {
            adapter: limits.adapter.clone(),
            what: format!("the constants of {vehicles} vehicles"),
            needed: vehicle_bytes,
            limit,
        });
    }
    let mut order: Vec<usize> = (0..steps.len()).collect();
    order.sort_by_key(|&i| (steps[i], i));
    let empty = || Batch {
        members: Vec::new(),
        tables: Vec::new(),
        table_entries: 0,
    };
    let mut batches = Vec::new();
    let mut current = empty();
    for i in order {
        let n = steps[i];
        let new_table = current.tables.last().map(|t| t.0) != Some(n);
        let added = if new_table { table_entries(n) } else { 0 };
        let table_bytes =
            |entries: usize| BatchBytes::new(0, 0, entries, 0, precision, false).bindings[4];
        if table_bytes(added) > limit {
            return Err(QcarError::DeviceLimit {
                adapter: limits.adapter.clone(),
                what: format!("the forcing table of N = {n} steps per period"),
                needed: table_bytes(added),
                limit,
            });
        }
        if !current.members.is_empty()
            && (current.members.len() >= cap || table_bytes(current.table_entries + added) > limit)
        {
            batches.push(std::mem::replace(&mut current, empty()));
        }
        if current.tables.last().map(|t| t.0) != Some(n) {
            current.tables.push((n, current.table_entries as u32));
            current.table_entries += table_entries(n);
        }
        current.members.push(i);
    }
    if !current.members.is_empty() {
        batches.push(current);
    }
    Ok(batches)
}

/// One dispatch of a batch.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Dispatch {
    /// Its uniform block.
    pub params: DispatchParams,
    /// Whether it lies in the recorded window (the kernel with the extremes code).
    pub record: bool,
    /// Member-steps it integrates (for progress).
    pub member_steps: u64,
}

/// The dispatches of a batch of `members` members whose largest step count is `max_n`
/// and whose steps per period sum to `batch_steps`, over `total` periods with the window
/// from `record_start`: whole periods per dispatch where a period fits
/// `options.max_steps_per_dispatch` (about `options.dispatch_member_steps` of work, or
/// `options.chunk_periods`), else even parts of one period; no dispatch straddles the
/// start of the recorded window.
#[allow(clippy::too_many_arguments)]
pub fn dispatches(
    members: usize,
    max_n: u32,
    batch_steps: u64,
    total: u64,
    record_start: u64,
    slots: usize,
    monodromy_window: u64,
    options: &GpuOptions,
) -> Vec<Dispatch> {
    let max_n = max_n.max(1) as u64;
    let step_cap = options.max_steps_per_dispatch.clamp(1, 65535) as u64;
    let split_count = max_n.div_ceil(step_cap);
    let chunk = if split_count > 1 {
        1
    } else {
        let fits = step_cap / max_n;
        match options.chunk_periods {
            Some(c) => (c.max(1) as u64).min(fits),
            None => {
                let by_work = options.dispatch_member_steps / (members as u64 * max_n).max(1);
                by_work.min(fits).max(1)
            }
        }
    };
    let mut out = Vec::new();
    let mut first = 0u64;
    while first < total {
        let end = if first < record_start {
            record_start
        } else {
            total
        };
        let periods = chunk.min(end - first);
        for split_index in 0..split_count {
            out.push(Dispatch {
                params: DispatchParams {
                    member_count: members as u32,
                    first_period: first as u32,
                    periods: periods as u32,
                    record_start: record_start as u32,
                    strobe_slots: slots as u32,
                    split_index: split_index as u32,
                    split_count: split_count as u32,
                    monodromy_start: total.saturating_sub(monodromy_window) as u32,
                },
                record: first >= record_start,
                member_steps: periods * batch_steps / split_count,
            });
        }
        first += periods;
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn limits(binding_bytes: u64, max_batch_bytes: u64) -> DeviceLimits {
        DeviceLimits {
            adapter: "test".into(),
            binding_bytes,
            buffer_bytes: 1 << 40,
            max_workgroups: 65535,
            workgroup_size: 64,
            max_batch_bytes,
        }
    }

    #[test]
    fn batches_cover_every_member_once_within_the_limits() {
        let steps: Vec<u32> = (0..1000).map(|i| [400, 708, 1000][i % 3]).collect();
        let slots = 12;
        let l = limits(128 << 10, 1 << 30);
        let batches = plan_batches(&steps, slots, 2, Precision::F64, false, &l).unwrap();
        let mut seen: Vec<usize> = batches.iter().flat_map(|b| b.members.clone()).collect();
        seen.sort();
        assert_eq!(seen, (0..1000).collect::<Vec<_>>());
        for b in &batches {
            let bytes = BatchBytes::new(
                b.members.len(),
                slots,
                b.table_entries,
                2,
                Precision::F64,
                false,
            );
            assert!(
                bytes.bindings.iter().all(|&x| x <= l.binding_bytes),
                "{bytes:?}"
            );
            // Sorted by step count, each table once, at its offset.
            assert!(b.members.windows(2).all(|w| steps[w[0]] <= steps[w[1]]));
            let mut offset = 0;
            for &(n, o) in &b.tables {
                assert_eq!(o as usize, offset);
                offset += table_entries(n);
            }
            assert_eq!(offset, b.table_entries);
            for &i in &b.members {
                assert!(b.tables.iter().any(|t| t.0 == steps[i]));
            }
        }
        // The widest record is the ring of 12 points of 4 reals of 8 bytes: 341 members
        // fit 128 KiB.
        assert_eq!(batches[0].members.len(), (128 << 10) / (slots * 4 * 8));
        // A memory budget of 100 members' worth gives batches of 100.
        let per = BatchBytes::new(1, slots, 0, 0, Precision::F32, false).total()
            - BatchBytes::new(0, slots, 0, 0, Precision::F32, false).total();
        let b = plan_batches(
            &steps,
            slots,
            2,
            Precision::F32,
            false,
            &limits(1 << 30, 100 * per),
        )
        .unwrap();
        assert!(b.iter().all(|b| b.members.len() <= 100));
        assert_eq!(b.len(), 10);
        // Tangents widen every member: the same budget holds fewer.
        let with = plan_batches(
            &steps,
            slots,
            2,
            Precision::F32,
            true,
            &limits(1 << 30, 100 * per),
        )
        .unwrap();
        assert!(with.len() > 10 && with.iter().all(|b| b.members.len() < 100));
        // A buffer limit that holds the read-back copy of 50 members.
        let read_back = BatchBytes::new(1, slots, 0, 0, Precision::F32, false).read_back;
        let small = DeviceLimits {
            buffer_bytes: 50 * read_back,
            ..limits(1 << 30, 1 << 30)
        };
        let b = plan_batches(&steps, slots, 2, Precision::F32, false, &small).unwrap();
        assert!(b.iter().all(|b| b.members.len() <= 50));
    }

    #[test]
    fn what_cannot_fit_is_an_error_with_the_numbers() {
        let e = plan_batches(
            &[400],
            1024,
            1,
            Precision::F64,
            false,
            &limits(4096, 1 << 30),
        )
        .unwrap_err()
        .to_string();
        assert!(
            e.contains("one member with 1024 stroboscopic slots needs 32768 bytes")
                && e.contains("4096 bytes test"),
            "{e}"
        );
        let e = plan_batches(
            &[1 << 20],
            4,
            1,
            Precision::F32,
            false,
            &limits(1 << 20, 1 << 30),
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("forcing table of N = 1048576"), "{e}");
    }

    /// The steps `[begin, end)` of part `split_index` of `split_count` of a period of `n`
    /// steps, as the shader computes them.
    fn part(n: u32, split_index: u32, split_count: u32) -> (u32, u32) {
        let (p, extra) = (n / split_count, n % split_count);
        let begin = split_index * p + split_index.min(extra);
        (begin, begin + p + u32::from(split_index < extra))
    }

    #[test]
    fn dispatches_cover_every_period_and_step_once() {
        let options = GpuOptions::default();
        for (members, max_n, total, start) in [
            (1000usize, 400u32, 30u64, 26u64),
            (64, 35388, 3, 2),
            (262144, 256, 16, 15),
            (1, 4, 1, 0),
        ] {
            let batch_steps = members as u64 * max_n as u64;
            let d = dispatches(members, max_n, batch_steps, total, start, 8, 1, &options);
            let mut covered = vec![0u32; (total * max_n as u64) as usize];
            for x in &d {
                let p = x.params;
                // Never across the start of the window, never over the per-invocation cap.
                assert_eq!(x.record, p.first_period as u64 >= start);
                let (a, z) = (p.first_period as u64, (p.first_period + p.periods) as u64);
                assert!(a >= start || z <= start, "{a}..{z} straddles {start}");
                let (b, e) = part(max_n, p.split_index, p.split_count);
                assert!((e - b) as u64 * p.periods as u64 <= options.max_steps_per_dispatch as u64);
                for k in p.first_period..p.first_period + p.periods {
                    for i in b..e {
                        covered[(k as u64 * max_n as u64 + i as u64) as usize] += 1;
                    }
                }
            }
            assert!(covered.iter().all(|&c| c == 1), "{members} x {max_n}");
            let work: u64 = d.iter().map(|x| x.member_steps).sum();
            assert!(work <= batch_steps * total && work + d.len() as u64 >= batch_steps * total);
        }
        // Fixed chunks: 1 period each.
        let one = GpuOptions {
            chunk_periods: Some(1),
            ..options
        };
        assert_eq!(dispatches(10, 400, 4000, 30, 26, 8, 1, &one).len(), 30);
    }
}
