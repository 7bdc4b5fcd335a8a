//! Long studies (maps, basins) in chunks, each kept by a [`Checkpoint`] as it finishes:
//! an interrupted run goes on from the chunks it kept, and since every cell's or pixel's
//! result depends on nothing but its own index, the resumed result is the same, bit for
//! bit, as an uninterrupted one.

use std::ops::Range;

use crate::error::Result;

/// Where finished chunks are kept (the output layer keeps them in files).
pub trait Checkpoint<T> {
    /// The items of the finished chunk `range`, if it was kept.
    fn load(&self, range: &Range<usize>) -> Result<Option<Vec<T>>>;
    /// Keeps the finished chunk `range`.
    fn keep(&self, range: &Range<usize>, items: &[T]) -> Result<()>;
}

/// Keeps nothing: a run without checkpoints.
pub struct NoCheckpoint;

impl<T> Checkpoint<T> for NoCheckpoint {
    fn load(&self, _: &Range<usize>) -> Result<Option<Vec<T>>> {
        Ok(None)
    }

    fn keep(&self, _: &Range<usize>, _: &[T]) -> Result<()> {
        Ok(())
    }
}

/// At most this many chunks per run: a checkpoint every twentieth of the work.
pub const MAX_CHUNKS: usize = 20;

/// Members a chunk holds at least (unless the run is smaller): a GPU needs tens of
/// thousands of members in flight to be busy, and the convergence loop's tail (the last
/// slow members) is paid once per chunk.
pub const MIN_CHUNK_MEMBERS: usize = 65_536;

/// The items per chunk of a run of `items` items of `members_per_item` members each, in
/// whole multiples of `align` items (a map's rows, so that no row's seeds are computed
/// twice).
pub fn chunk_items(items: usize, members_per_item: usize, align: usize) -> usize {
    let by_count = items.div_ceil(MAX_CHUNKS);
    let by_members = MIN_CHUNK_MEMBERS.div_ceil(members_per_item.max(1));
    let align = align.max(1);
    by_count.max(by_members).div_ceil(align).max(1) * align
}

/// The chunks of `range`, `per_chunk` items each (the last one shorter); aligned to
/// multiples of `per_chunk` from 0, so that a shard's chunks are the whole run's.
pub fn chunks(range: Range<usize>, per_chunk: usize) -> Vec<Range<usize>> {
    let per_chunk = per_chunk.max(1);
    let mut out = Vec::new();
    let mut start = range.start;
    while start < range.end {
        let end = ((start / per_chunk + 1) * per_chunk).min(range.end);
        out.push(start..end);
        start = end;
    }
    out
}

/// Runs `range` chunk by chunk with `run`, taking each chunk `checkpoint` kept instead of
/// running it again and keeping each one it runs; `reused` is told of the items a kept
/// chunk gave (for progress). Returns the items in order.
pub fn run_chunked<T>(
    range: Range<usize>,
    per_chunk: usize,
    checkpoint: &dyn Checkpoint<T>,
    mut reused: impl FnMut(&[T]),
    mut run: impl FnMut(Range<usize>) -> Result<Vec<T>>,
) -> Result<Vec<T>> {
    let mut items = Vec::with_capacity(range.len());
    for chunk in chunks(range, per_chunk) {
        crate::error::check_interrupt()?;
        let part = match checkpoint.load(&chunk)? {
            Some(kept) => {
                reused(&kept);
                kept
            }
            None => {
                let done = run(chunk.clone())?;
                checkpoint.keep(&chunk, &done)?;
                done
            }
        };
        items.extend(part);
    }
    Ok(items)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn chunks_tile_the_range_on_a_grid_from_zero() {
        assert_eq!(chunks(0..10, 4), vec![0..4, 4..8, 8..10]);
        assert_eq!(chunks(5..10, 4), vec![5..8, 8..10]);
        assert!(chunks(3..3, 4).is_empty());
        // At most 20 chunks, at least 65536 members each, whole rows of 7.
        assert_eq!(chunk_items(1000, 1, 7), 65_541);
        assert_eq!(chunk_items(2_000_000, 4, 100), 100_000);
        assert_eq!(chunk_items(2_000_000, 4, 7) % 7, 0);
    }

    /// A kept chunk is taken instead of run; every chunk run is kept.
    #[test]
    fn kept_chunks_are_not_run_again() {
        use std::cell::RefCell;
        struct Memory(RefCell<Vec<(Range<usize>, Vec<usize>)>>);
        impl Checkpoint<usize> for Memory {
            fn load(&self, r: &Range<usize>) -> Result<Option<Vec<usize>>> {
                Ok(self
                    .0
                    .borrow()
                    .iter()
                    .find(|(k, _)| k == r)
                    .map(|(_, v)| v.clone()))
            }
            fn keep(&self, r: &Range<usize>, items: &[usize]) -> Result<()> {
                self.0.borrow_mut().push((r.clone(), items.to_vec()));
                Ok(())
            }
        }
        let memory = Memory(RefCell::new(vec![(4..8, vec![40, 50, 60, 70])]));
        let mut ran = Vec::new();
        let mut reused = 0;
        let items = run_chunked(
            0..10,
            4,
            &memory,
            |kept: &[usize]| reused += kept.len(),
            |r| {
                ran.push(r.clone());
                Ok(r.collect())
            },
        )
        .unwrap();
        assert_eq!(items, vec![0, 1, 2, 3, 40, 50, 60, 70, 8, 9]);
        assert_eq!(ran, vec![0..4, 8..10]);
        assert_eq!(reused, 4);
        assert_eq!(memory.0.borrow().len(), 3);
    }
}
