//! What an ensemble run returns, the same type for every backend.

use rayon::prelude::*;

use crate::integrate::MemberStatus;
use crate::model::{Matrix, N_OBSERVABLES, State};

use super::{Plan, Precision};

/// Per-member results of a run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MemberOutcome {
    /// State at the end of the run (`t = P T`), or the last good state of a diverged member.
    pub final_state: State,
    /// Minimum over the recorded window of x1 (m), x2 (m), travel (m), tyre force (N),
    /// body acceleration (m/s^2). NaN when the member diverged before the window.
    pub min: [f64; N_OBSERVABLES],
    /// Maxima of the same observables.
    pub max: [f64; N_OBSERVABLES],
    /// Whether all periods were integrated.
    pub status: MemberStatus,
    /// RK4 steps per forcing period this member used.
    pub steps_per_period: u32,
    /// Period index `k` of the first kept stroboscopic point `y(kT)`.
    pub strobe_first: u64,
    /// Number of kept stroboscopic points.
    pub strobe_len: usize,
    /// Samples of the recorded window (the start of each RK4 step) at which the dynamic
    /// tyre force exceeded the static wheel load, `F_t > W`: airborne with unilateral
    /// contact, where a real tyre would have left the road with smooth contact.
    pub contact_lost_samples: u64,
}

impl MemberOutcome {
    /// `(max - min)/2` of each observable over the recorded window.
    pub fn amplitudes(&self) -> [f64; N_OBSERVABLES] {
        std::array::from_fn(|c| 0.5 * (self.max[c] - self.min[c]))
    }

    /// The fraction of a recorded window of `record_periods` periods in which the tyre
    /// force exceeded the wheel load (see [`MemberOutcome::contact_lost_samples`]); NaN
    /// for a member that diverged (its window is incomplete).
    pub fn contact_lost_fraction(&self, record_periods: u64) -> f64 {
        if self.status != MemberStatus::Ok {
            return f64::NAN;
        }
        self.contact_lost_samples as f64 / (record_periods as f64 * self.steps_per_period as f64)
    }
}

/// The results of one ensemble run.
#[derive(Debug, Clone, PartialEq)]
pub struct EnsembleResult {
    /// Which engine ran it, in words (backend, adapter).
    pub engine: String,
    /// Precision the numbers were computed in.
    pub precision: Precision,
    /// Periods integrated, `P`.
    pub total_periods: u64,
    /// First period of the recorded window.
    pub record_start: u64,
    /// Stroboscopic slots per member.
    pub slots: usize,
    /// One entry per member, in ensemble order.
    pub members: Vec<MemberOutcome>,
    /// Kept stroboscopic points, `slots` per member, oldest first.
    strobe: Vec<State>,
    /// Per member, the monodromy over the last `K` periods (empty unless the run carried
    /// it).
    monodromy: Vec<Matrix>,
    /// Per member, the largest Lyapunov exponent over the window, 1/s (empty unless the
    /// run carried it).
    lyapunov: Vec<f64>,
}

/// The storage of an earlier result, for the next run to fill instead of fresh memory.
///
/// A study that runs chunk after chunk (or a benchmark that runs again) hands each
/// result back with [`Spare::keep`] once it has read it, and passes the spare to the
/// backend's `run_reusing`: the next run's outcomes, stroboscopic points and tangents
/// then land in pages already mapped. Fresh pages cost the kernel a fault and a clear
/// each (about 15 ms per 38 MB, 131072 members, on one core of the development machine).
/// The allocator keeps freed buffers below 32 MB for reuse by itself, so this matters
/// for large runs: 524288 members, 2 periods, ran 10-20 % faster with it. Engines that
/// cannot use it release it (so it holds no memory beside their own results); the results
/// are the same either way.
#[derive(Debug, Default)]
pub struct Spare {
    pub(crate) members: Vec<MemberOutcome>,
    pub(crate) strobe: Vec<State>,
    pub(crate) monodromy: Vec<Matrix>,
    pub(crate) lyapunov: Vec<f64>,
}

impl Spare {
    /// Keeps `result`'s storage for the next run (each buffer replaces the spare's own
    /// only when it is at least as large, so a small run in between loses nothing).
    pub fn keep(&mut self, result: EnsembleResult) {
        fn larger<T>(kept: &mut Vec<T>, offered: Vec<T>) {
            if offered.capacity() >= kept.capacity() {
                *kept = offered;
            }
        }
        larger(&mut self.members, result.members);
        larger(&mut self.strobe, result.strobe);
        larger(&mut self.monodromy, result.monodromy);
        larger(&mut self.lyapunov, result.lyapunov);
    }

    /// The storage the spare holds, bytes (its buffers' capacity).
    pub fn bytes(&self) -> usize {
        fn of<T>(v: &Vec<T>) -> usize {
            v.capacity() * std::mem::size_of::<T>()
        }
        of(&self.members) + of(&self.strobe) + of(&self.monodromy) + of(&self.lyapunov)
    }
}

/// `buffer` filled with `len` copies of `value`, on the caller's rayon pool: in its own
/// capacity where that suffices, so a kept buffer takes no fresh pages.
pub(crate) fn filled<T: Copy + Send + Sync>(mut buffer: Vec<T>, len: usize, value: T) -> Vec<T> {
    buffer.clear();
    buffer.par_extend(rayon::iter::repeat_n(value, len));
    buffer
}

/// `buffer` holding `len` zeros (`T::default()` of a type of floats): in its own capacity
/// where that suffices (filled on the caller's rayon pool); otherwise a fresh buffer, which
/// `vec!` takes zeroed from the allocator, so its pages are touched only where written.
pub(crate) fn zeroed<T: Copy + Default + Send + Sync>(buffer: Vec<T>, len: usize) -> Vec<T> {
    if buffer.capacity() < len {
        return vec![T::default(); len];
    }
    filled(buffer, len, T::default())
}

/// Per-member tangent results of a run, in member order: each empty when the run did not
/// carry it.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct TangentResults {
    /// Monodromy over the last `K` periods ([`super::Tangents::monodromy_window`]).
    pub monodromy: Vec<Matrix>,
    /// Largest Lyapunov exponent over the recorded window, 1/s.
    pub lyapunov: Vec<f64>,
}

/// Range of stroboscopic indices a member keeps: the last `slots` valid points. The last
/// valid point is `y(PT)`, or `y(kT)` for a member that diverged during period `k`.
pub fn kept_range(status: MemberStatus, total_periods: u64, slots: usize) -> (u64, usize) {
    let last = match status {
        MemberStatus::Ok => total_periods,
        MemberStatus::Diverged { period } => period.min(total_periods),
    };
    let len = (slots as u64).min(last + 1);
    (last + 1 - len, len as usize)
}

/// Completes one member's outcome from its ring buffer (`slots` points, point `k` in slot
/// `(k + shift) % slots`), which is rotated in place into chronological order: sets the
/// kept stroboscopic range, and NaN extremes for a member that diverged before the window.
/// (An engine that knows where a member's kept points will start can choose `shift` so
/// that a member that runs to the end needs no rotation: [`ring_shift`].)
pub(crate) fn finish_member(
    m: &mut MemberOutcome,
    ring: &mut [State],
    (total_periods, record_start): (u64, u64),
    shift: u64,
) {
    let slots = ring.len();
    let (first, len) = kept_range(m.status, total_periods, slots);
    m.strobe_first = first;
    m.strobe_len = len;
    let rotation = ((first + shift) % slots.max(1) as u64) as usize;
    if rotation != 0 {
        ring.rotate_left(rotation);
    }
    if let MemberStatus::Diverged { period } = m.status
        && period < record_start
    {
        m.min = [f64::NAN; N_OBSERVABLES];
        m.max = [f64::NAN; N_OBSERVABLES];
    }
}

/// The ring shift (see [`finish_member`]) that puts the first kept point of a member that
/// runs all `total_periods` periods in slot 0, so that its ring is already in order.
pub(crate) fn ring_shift(total_periods: u64, slots: usize) -> u64 {
    let slots = slots.max(1) as u64;
    let (first, _) = kept_range(MemberStatus::Ok, total_periods, slots as usize);
    (slots - first % slots) % slots
}

impl EnsembleResult {
    /// Assembles a result from per-member outcomes and ring buffers (`plan.slots()` per
    /// member, point `k` in slot `k % slots`), which are rotated in place into
    /// chronological order.
    pub(crate) fn from_rings(
        plan: &Plan<'_>,
        engine: String,
        precision: Precision,
        mut members: Vec<MemberOutcome>,
        mut rings: Vec<State>,
    ) -> Self {
        let (total, start, slots) = (plan.total_periods(), plan.record_start(), plan.slots());
        // In parallel (on the caller's rayon pool): for big ensembles this pass over the
        // results is a noticeable share of a short run.
        members
            .par_iter_mut()
            .zip(rings.par_chunks_mut(slots.max(1)))
            .for_each(|(m, ring)| finish_member(m, ring, (total, start), 0));
        Self::from_finished(plan, engine, precision, members, rings)
    }

    /// Assembles a result from members already completed by [`finish_member`].
    pub(crate) fn from_finished(
        plan: &Plan<'_>,
        engine: String,
        precision: Precision,
        members: Vec<MemberOutcome>,
        strobe: Vec<State>,
    ) -> Self {
        EnsembleResult {
            engine,
            precision,
            total_periods: plan.total_periods(),
            record_start: plan.record_start(),
            slots: plan.slots(),
            members,
            strobe,
            monodromy: Vec::new(),
            lyapunov: Vec::new(),
        }
    }

    /// The result with the tangent results of its members.
    pub(crate) fn with_tangents(mut self, tangents: TangentResults) -> Self {
        self.monodromy = tangents.monodromy;
        self.lyapunov = tangents.lyapunov;
        self
    }

    /// The contact-lost fraction of member `i`'s recorded window
    /// ([`MemberOutcome::contact_lost_fraction`]).
    pub fn contact_lost_fraction(&self, i: usize) -> f64 {
        self.members[i].contact_lost_fraction(self.total_periods - self.record_start)
    }

    /// The monodromy `D P^K` over the last `K` periods of member `i`; `None` when the run did not
    /// carry it or the member diverged.
    pub fn monodromy(&self, i: usize) -> Option<&Matrix> {
        let m = self.monodromy.get(i)?;
        (self.members[i].status == MemberStatus::Ok).then_some(m)
    }

    /// The largest Lyapunov exponent of member `i` over the recorded window, 1/s; `None`
    /// when the run did not carry it or the member diverged.
    pub fn lyapunov(&self, i: usize) -> Option<f64> {
        let l = *self.lyapunov.get(i)?;
        (self.members[i].status == MemberStatus::Ok).then_some(l)
    }

    /// Number of members.
    pub fn len(&self) -> usize {
        self.members.len()
    }

    /// True without members.
    pub fn is_empty(&self) -> bool {
        self.members.is_empty()
    }

    /// The kept stroboscopic points of member `i`, oldest first; the first is
    /// `y(strobe_first T)`.
    pub fn strobe(&self, i: usize) -> &[State] {
        let start = i * self.slots;
        &self.strobe[start..start + self.members[i].strobe_len]
    }
}
