//! Outputs: CSV files written atomically (a temporary file beside the target, renamed
//! into place only when complete, so no half-written file is ever left behind).

pub mod csv_out;

pub use csv_out::{CsvOut, fmt_f64};
