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
pub mod marks;
pub mod meta;
pub mod orbit;
pub mod paper;
pub mod partial;
pub mod plot;
pub mod road;
pub mod shard;
pub mod strobe;
pub mod sweep;
pub mod target;
pub mod trajectory;

pub use csv_out::{CsvOut, fmt_f64, is_stdout};
pub use meta::Provenance;
pub use target::{Target, check_targets};

use std::path::Path;

use crate::error::{QcarError, Result};

/// `amp_x1_m, amp_x2_m, amp_travel_m, amp_tyre_force_n, amp_body_acc_m_s2`: the
/// amplitude columns of every study's CSV ([`crate::studies::table::amplitude_columns`]).
pub fn amp_columns() -> Vec<String> {
    crate::studies::table::amplitude_columns().to_vec()
}

/// `<name><suffix>` beside `prefix`, where `name` is the prefix's file name: the path of
/// one output of a study written under a prefix. A prefix that names a folder (`.`,
/// `out/`, with its trailing separator) puts `<fallback><suffix>` in that folder, as
/// [`plot::Figures::beside`] does with the figures.
pub fn prefixed(prefix: &Path, fallback: &str, suffix: &str) -> std::path::PathBuf {
    match prefix.file_name() {
        Some(name) if !names_folder(prefix) => {
            prefix.with_file_name(format!("{}{suffix}", name.to_string_lossy()))
        }
        _ => prefix.join(format!("{fallback}{suffix}")),
    }
}

/// Whether an output prefix names a folder: it ends with a path separator (`out/`).
pub fn names_folder(prefix: &Path) -> bool {
    let text = prefix.as_os_str().to_string_lossy();
    text.ends_with('/') || text.ends_with(std::path::MAIN_SEPARATOR)
}

/// Writes `bytes` to a temporary file beside `path`, syncs it and renames it into place
/// (see [`target`] for what may be replaced).
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    let mut tmp = target::stage(path)?;
    std::io::Write::write_all(&mut tmp, bytes).map_err(|source| QcarError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    target::publish(tmp, path)
}

/// Why an input CSV could not be read, in words: a missing or unreadable file as
/// `--config` says it (`no such file`), anything else as the csv crate words it.
pub(crate) fn csv_reason(e: &csv::Error) -> String {
    match e.kind() {
        csv::ErrorKind::Io(io) if io.kind() == std::io::ErrorKind::IsADirectory => {
            "it is a directory, not a CSV file".into()
        }
        csv::ErrorKind::Io(io) => crate::error::unreadable_reason(io),
        _ => e.to_string(),
    }
}
