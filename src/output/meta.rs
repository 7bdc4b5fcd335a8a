//! Provenance: every CSV qcar writes gets a sidecar `NAME.meta.json` beside it (same
//! stem) that says what made it: qcar's version and git commit, the full command line and
//! the directory it ran in, the vehicle, the backend and adapter, the precision, the seed,
//! the study's resolved settings where it records them, the date, and each column's unit.
//! [`read_sidecar`] reads one back, for `qcar rerun`.

use std::path::{Path, PathBuf};
use std::sync::Mutex;

use serde::{Deserialize, Serialize};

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
    /// The directory the command ran in: its relative paths are relative to it.
    pub working_directory: Option<String>,
    /// The git commit qcar was built from (`None`: built outside a git checkout).
    pub git_commit: Option<String>,
    /// The study's resolved settings (its specification, SI units: grids, tolerances,
    /// steps per period, transient, seeds), where the study records them.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub study: Option<serde_json::Value>,
    /// Each column of the CSV with its unit (see [`column_unit`]).
    pub columns: Vec<Column>,
    /// For a rerun (`qcar rerun`): the run it repeated.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub rerun_of: Option<RerunOf>,
}

/// The run a rerun repeated: where its sidecar was, and the command line and working
/// directory of the study itself (a rerun of a rerun names the first run's).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RerunOf {
    /// The sidecar the rerun read, as given.
    pub sidecar: String,
    /// The study's command line, program name first.
    pub command_line: Vec<String>,
    /// The directory it ran in.
    pub working_directory: Option<String>,
}

/// What a sidecar recorded, as [`read_sidecar`] reads it back (fields qcar does not use
/// to rerun a study are left out; unknown fields are ignored).
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct Recorded {
    /// The command line, program name first.
    pub command_line: Vec<String>,
    /// The directory it ran in.
    #[serde(default)]
    pub working_directory: Option<String>,
    /// The vehicle.
    #[serde(default)]
    pub vehicle: Option<VehicleParams>,
    /// The engine in words.
    #[serde(default)]
    pub backend: Option<String>,
    /// The GPU adapter.
    #[serde(default)]
    pub adapter: Option<String>,
    /// `f32` or `f64`.
    #[serde(default)]
    pub precision: Option<String>,
    /// The git commit of the build that wrote it.
    #[serde(default)]
    pub git_commit: Option<String>,
    /// The study's resolved settings.
    #[serde(default)]
    pub study: Option<serde_json::Value>,
    /// The run it repeated, for a rerun's sidecar.
    #[serde(default)]
    pub rerun_of: Option<RerunOf>,
}

impl Recorded {
    /// The study's own command line and working directory: this run's, or for a rerun
    /// the run it repeated.
    pub fn study_run(&self) -> (&[String], Option<&str>) {
        match &self.rerun_of {
            Some(r) => (&r.command_line, r.working_directory.as_deref()),
            None => (&self.command_line, self.working_directory.as_deref()),
        }
    }
}

/// The largest sidecar [`read_sidecar`] reads, bytes: far above any qcar writes (a sweep of
/// 10^5 frequencies records some 2.5 MB), and a bound on what an endless file can cost.
pub const MAX_SIDECAR_BYTES: u64 = 64 << 20;

/// Reads a sidecar back (at most [`MAX_SIDECAR_BYTES`]).
pub fn read_sidecar(path: &Path) -> Result<Recorded> {
    use std::io::Read as _;
    let bad = |message: String| QcarError::Config {
        source_name: path.display().to_string(),
        message,
    };
    let file = std::fs::File::open(path).map_err(|e| bad(crate::error::unreadable_reason(&e)))?;
    let mut bytes = Vec::new();
    file.take(MAX_SIDECAR_BYTES + 1)
        .read_to_end(&mut bytes)
        .map_err(|e| bad(crate::error::unreadable_reason(&e)))?;
    if bytes.len() as u64 > MAX_SIDECAR_BYTES {
        return Err(bad(format!(
            "larger than {}: not a sidecar qcar wrote",
            crate::error::bytes(MAX_SIDECAR_BYTES)
        )));
    }
    serde_json::from_slice(&bytes)
        .map_err(|e| bad(format!("not a qcar sidecar (NAME.meta.json): {e}")))
}

/// The run a rerun repeats, recorded in every sidecar it writes.
static RERUN_OF: Mutex<Option<RerunOf>> = Mutex::new(None);

/// Marks this process as a rerun of `of`: every sidecar it writes records it.
pub fn set_rerun_of(of: RerunOf) {
    *RERUN_OF.lock().unwrap_or_else(|p| p.into_inner()) = Some(of);
}

/// A CSV column and its unit.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Column {
    /// The column's name, as in the header.
    pub name: String,
    /// Its unit (`m/s^2`); empty for a count, a ratio, a label or a flag.
    pub unit: String,
}

/// The unit of a CSV column, read off its name (the tables' rule,
/// [`crate::studies::table::column_unit`]).
pub fn column_unit(name: &str) -> &'static str {
    crate::studies::table::column_unit(name)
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
            working_directory: std::env::current_dir()
                .ok()
                .map(|d| d.to_string_lossy().into_owned()),
            git_commit: option_env!("QCAR_GIT_COMMIT")
                .filter(|c| !c.is_empty())
                .map(str::to_string),
            study: None,
            columns: Vec::new(),
            rerun_of: RERUN_OF.lock().unwrap_or_else(|p| p.into_inner()).clone(),
        }
    }

    /// The same, recording the study's resolved settings `spec`.
    pub fn with_study(mut self, spec: &impl Serialize) -> Self {
        self.study = serde_json::to_value(spec).ok();
        self
    }

    /// The same, with the columns of `header` and their units.
    pub fn with_columns(mut self, header: &[&str]) -> Self {
        self.columns = header
            .iter()
            .map(|name| Column {
                name: name.to_string(),
                unit: column_unit(name).to_string(),
            })
            .collect();
        self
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

#[cfg(test)]
mod tests {
    use super::column_unit;

    #[test]
    fn units_are_read_off_the_column_names() {
        for (name, unit) in [
            ("f_hz", "Hz"),
            ("amp_x1_m", "m"),
            ("v1_m_s", "m/s"),
            ("amp_body_acc_m_s2", "m/s^2"),
            ("amp_tyre_force_n", "N"),
            ("k_s", "N/m"),
            ("e_t_n_m3", "N/m^3"),
            ("b_s_n_s_m", "N s/m"),
            ("max_lyapunov_1_s", "1/s"),
            ("contact_lost_fraction", "1"),
            ("t_s", "s"),
            ("mu1_re", ""),
            ("kind", ""),
            ("steps_per_period", ""),
        ] {
            assert_eq!(column_unit(name), unit, "{name}");
        }
    }
}
