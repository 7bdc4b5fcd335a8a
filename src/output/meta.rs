//! Provenance: every CSV qcar writes gets a sidecar `NAME.meta.json` beside it (same
//! stem) that says what made it: qcar's version, the full command line, the vehicle, the
//! backend and adapter, the precision, the seed and the date.

use std::path::{Path, PathBuf};

use serde::Serialize;

use crate::error::{QcarError, Result};
use crate::model::VehicleParams;

/// What made an output.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Provenance {
    /// `qcar` and its version.
    pub qcar_version: String,
    /// The command line, program name first.
    pub command_line: Vec<String>,
    /// The vehicle (SI units); for a map over a vehicle parameter, the one whose
    /// parameter the second axis replaces.
    pub vehicle: Option<VehicleParams>,
    /// The engine in words.
    pub backend: Option<String>,
    /// The GPU adapter, when a GPU ran it.
    pub adapter: Option<String>,
    /// `f32` or `f64`.
    pub precision: Option<String>,
    /// Seed of random initial conditions, where the run drew any.
    pub seed: Option<u64>,
    /// When the output was made, RFC 3339 (UTC).
    pub date: String,
}

impl Provenance {
    /// Provenance of the running process's command line, now; the rest is filled in by
    /// the caller.
    pub fn of_this_run() -> Self {
        Provenance {
            qcar_version: format!("qcar {}", env!("CARGO_PKG_VERSION")),
            // Arguments need not be UTF-8 (paths); they are recorded as text either way.
            command_line: std::env::args_os()
                .map(|a| a.to_string_lossy().into_owned())
                .collect(),
            vehicle: None,
            backend: None,
            adapter: None,
            precision: None,
            seed: None,
            date: humantime::format_rfc3339_seconds(std::time::SystemTime::now()).to_string(),
        }
    }

    /// The sidecar of `csv`: `NAME.meta.json` for `NAME.csv`.
    pub fn sidecar(csv: &Path) -> PathBuf {
        csv.with_extension("meta.json")
    }

    /// Writes the sidecar of `csv` atomically.
    pub fn write_for(&self, csv: &Path) -> Result<PathBuf> {
        let path = Self::sidecar(csv);
        let text = serde_json::to_string_pretty(self).map_err(|e| QcarError::Io {
            path: path.clone(),
            source: std::io::Error::other(e),
        })?;
        super::write_atomic(&path, format!("{text}\n").as_bytes())?;
        Ok(path)
    }
}
