//! The marks by which a file that qcar wrote is known on disk where no provenance sidecar
//! names it: the writer puts the mark in, and the publishing code (`target`) reads it to
//! tell a result that a later run may replace from a file of the user's. A leaf, so that
//! the publishing code depends on no writer.

/// The first line of the paper study's `report.md`.
pub const REPORT_TITLE: &str = "# The paper's claims, recomputed";
