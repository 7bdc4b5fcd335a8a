//! `qcar paper`: the paper's study regenerated for a vehicle (the case study by default),
//! with each of the paper's claims checked against the numbers: a computed verdict with
//! its rule stated. Returns a [`PaperResult`]; `output::paper` writes its figures, CSVs
//! and report.
//!
//! The files follow one way: `spec` (the types and sizes), `scans` (the sweeps and onsets),
//! `claims` (the verdicts), `run` (the study, in order).

mod claims;
mod run;
mod scans;
mod spec;

pub use run::{run_paper, settled_members};
pub use spec::*;
