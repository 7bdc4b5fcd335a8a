//! Steady states: every member is integrated in chunks of periods until its amplitudes
//! stop changing, then identified (period, orbit, amplitudes). Members that converge
//! leave the ensemble; the others go on from where they stopped (runs restart at forcing
//! phase 0, which is where every chunk ends, so chaining chunks is exact). Members that
//! exhaust the period budget are reported as unconverged, never silently counted.
//!
//! A member that has not converged after a chunk (its first included) but whose
//! stroboscopic points already nearly repeat (within the first of [`NEWTON_START_TOLS`])
//! jumps to the stable periodic orbit that Newton's method finds next to it
//! ([`ConvergeOptions::newton`]): a lightly damped transient (the body mode at high forcing
//! frequencies) otherwise takes dozens of chunks to fall below the amplitude tolerance. The
//! jump only shortens the transient: the member is then integrated on, and its next
//! chunk's extremes must agree with those of the orbit it jumped to (sampled as the
//! engines sample them) within the same tolerance as two chunks of any other member, or it
//! goes on from there like any other. Where Newton finds no such orbit, the member tries
//! once more when its points repeat within the next, tighter tolerance; a member jumps at
//! most once. The jumps of a chunk are solved together through the engine where it runs
//! f64 tangents (see `jumps`), so that a jump costs a few member-periods: it pays already
//! after the first chunk, whose comparison it replaces.
//!
//! The files follow one way: `options` (what is asked and what a member's result is),
//! `progress` (how a study reports), `jumps` (the Newton jumps) and `settle` (the search).

mod jumps;
mod options;
mod progress;
mod settle;

pub use options::{
    ConvergeOptions, NEWTON_JUMP_TOL, NEWTON_START_TOLS, SteadyState, check_lowest_frequency,
};
pub(crate) use progress::Quiet;
pub use progress::StudyProgress;
pub use settle::converge;
