//! Analysis of integrated members, pure functions of their states: amplitudes from
//! running extrema, stroboscopic period detection and transient length, attractor
//! features, matching and clustering, Floquet multipliers of a monodromy.

pub mod attractors;
pub mod extrema;
pub mod floquet;
pub mod serde_nan;
pub mod strobe;

pub use extrema::Extrema;
pub use strobe::{PeriodOptions, StrobeSummary, detect_period, summarize, transient_length};
