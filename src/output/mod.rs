//! Outputs: the files of every study, written from its results (this layer only writes:
//! it computes nothing the studies did not). CSV files and plots are written atomically
//! (a temporary file beside the target, renamed into place only when complete, so no
//! half-written file is ever left behind); shard files carry a map or basin computed in
//! parts to `qcar merge`.

pub mod basin;
pub mod continuation;
pub mod csv_out;
pub mod ensemble;
pub mod folds;
pub mod map;
pub mod meta;
pub mod orbit;
pub mod paper;
pub mod plot;
pub mod shard;
pub mod strobe;
pub mod sweep;
pub mod trajectory;

pub use csv_out::{CsvOut, fmt_f64};
pub use meta::Provenance;

use std::path::Path;

use crate::error::{QcarError, Result};
use crate::model::OBSERVABLE_COLUMNS;

/// `amp_x1_m, amp_x2_m, amp_travel_m, amp_tyre_force_n, amp_body_acc_m_s2`: the
/// amplitude columns of every study's CSV, from the model's list of observables.
pub fn amp_columns() -> Vec<String> {
    OBSERVABLE_COLUMNS
        .iter()
        .map(|(name, unit)| format!("amp_{name}_{unit}"))
        .collect()
}

/// `<name><suffix>` beside `prefix`, where `name` is the prefix's file name (`fallback`
/// when it has none): the path of one output of a study written under a prefix.
pub fn prefixed(prefix: &Path, fallback: &str, suffix: &str) -> std::path::PathBuf {
    let name = prefix
        .file_name()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| fallback.into());
    prefix.with_file_name(format!("{name}{suffix}"))
}

/// Writes `bytes` to a temporary file beside `path`, syncs it and renames it into place.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    let io = |source| QcarError::Io {
        path: path.to_path_buf(),
        source,
    };
    let mut tmp = tempfile::Builder::new()
        .prefix(".qcar-")
        .suffix(".tmp")
        .tempfile_in(dir)
        .map_err(io)?;
    std::io::Write::write_all(&mut tmp, bytes).map_err(io)?;
    tmp.as_file().sync_all().map_err(io)?;
    tmp.persist(path).map_err(|e| io(e.error))?;
    Ok(())
}
