//! How a study reports its progress ([`StudyProgress`]) and the adapters between it and
//! an engine's progress.

use crate::backend::NoProgress;
use crate::error::Result;

/// Receives a study's progress: the phase it is in and how far that phase has got (rows
/// seeded, members settled: converged, diverged or out of budget).
pub trait StudyProgress: Sync {
    /// `members` more members have settled (or, in another phase, steps of it are done).
    fn settled(&self, members: u64);

    /// The study now knows it settles `members` in all (the current phase's total).
    fn total(&self, _members: u64) {}

    /// A phase begins: `total` steps of `what` (`"rows seeded"`, `"members settled"`),
    /// counted by what follows ([`StudyProgress::advance`], [`StudyProgress::settled`])
    /// until the next phase. Its total is fixed when it begins.
    fn phase(&self, _what: &str, total: u64) {
        self.total(total);
    }

    /// `steps` more steps of the current phase are done (a row seeded).
    fn advance(&self, steps: u64) {
        self.settled(steps);
    }

    /// Whether one run of the mapper shows its own phases here (a map's chunk, a basin's:
    /// the transient in member-steps, then the members settling). `false`: it only counts
    /// members settled, as a sweep's many small runs do on one bar.
    fn phased(&self) -> bool {
        false
    }

    /// The study's cancellation token, where it has one of its own (the process-wide
    /// interrupt stops it either way).
    fn cancel(&self) -> Option<&crate::error::Cancel> {
        None
    }

    /// `Err(Interrupted)` once the study was asked to stop (by its token or the process):
    /// called between chunks of work.
    fn check_stop(&self) -> Result<()> {
        match self.cancel() {
            Some(c) => c.check(),
            None => crate::error::check_interrupt(),
        }
    }
}

impl StudyProgress for NoProgress {
    fn settled(&self, _members: u64) {}
}

/// A study's cancellation token without its progress: for the runs inside a study that
/// report nothing of their own (a sweep's later chunks, a map's stability runs, its row
/// seeds), so that cancelling the study stops them too.
pub(crate) struct Quiet<'a>(pub &'a dyn StudyProgress);

impl crate::backend::Progress for Quiet<'_> {
    fn add(&self, _member_steps: u64) {}

    fn cancel(&self) -> Option<&crate::error::Cancel> {
        self.0.cancel()
    }
}

impl StudyProgress for Quiet<'_> {
    fn settled(&self, _members: u64) {}

    fn phase(&self, _what: &str, _total: u64) {}

    fn cancel(&self) -> Option<&crate::error::Cancel> {
        self.0.cancel()
    }
}

/// A study's progress taking an engine's member-steps as steps of its current phase.
pub(super) struct AsSteps<'a>(pub(super) &'a dyn StudyProgress);

impl crate::backend::Progress for AsSteps<'_> {
    fn add(&self, member_steps: u64) {
        self.0.advance(member_steps);
    }

    fn cancel(&self) -> Option<&crate::error::Cancel> {
        self.0.cancel()
    }
}
