//! Outputs: CSV files written atomically (a temporary file beside the target, renamed
//! into place only when complete, so no half-written file is ever left behind).

pub mod basin;
pub mod csv_out;
pub mod map;
pub mod plot;
pub mod strobe;
pub mod sweep;

pub use csv_out::{CsvOut, fmt_f64};

use std::path::Path;

use crate::error::{QcarError, Result};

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
