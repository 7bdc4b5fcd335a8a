//! Analysis of integrated members: amplitudes from running extrema, stroboscopic
//! period detection and transient length.

pub mod attractors;
pub mod extrema;
pub mod strobe;

pub use extrema::Extrema;
pub use strobe::{PeriodOptions, StrobeSummary, detect_period, summarize, transient_length};
