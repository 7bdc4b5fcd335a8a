//! Typed errors of the library. The binary maps them to exit codes:
//! input errors (bad parameters, bad configuration) exit with status 2.

use std::path::PathBuf;

/// Everything the library can fail with.
#[derive(Debug, thiserror::Error)]
pub enum QcarError {
    /// A parameter is outside its allowed range. Raised before any work starts.
    #[error("invalid {field} = {value}: must be {allowed}")]
    InvalidParameter {
        /// Name of the field as the user spells it (`k_s`, `f`, `steps_per_period`).
        field: String,
        /// The offending value, as given.
        value: String,
        /// The allowed range, in words (`> 0 N/m`, `finite`, `>= 4`).
        allowed: String,
    },

    /// A configuration file or override could not be understood.
    #[error("configuration error in {source_name}: {message}")]
    Config {
        /// Where the configuration came from (a path or `--param`).
        source_name: String,
        /// What is wrong with it.
        message: String,
    },

    /// Reading or writing a file failed.
    #[error("{path}: {source}")]
    Io {
        /// The file concerned.
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },

    /// Writing CSV failed.
    #[error("writing CSV {path}: {source}")]
    Csv {
        /// The file concerned.
        path: PathBuf,
        /// The underlying error.
        source: csv::Error,
    },

    /// The adaptive reference integrator gave up.
    #[error("adaptive integrator (DOP853) failed: {0}")]
    Integration(String),

    /// The CPU backend could not start its threads.
    #[error("CPU backend: {0}")]
    Cpu(String),

    /// Drawing or encoding a plot failed.
    #[error("plot: {0}")]
    Plot(String),

    /// A shard file is malformed, or shards do not fit together.
    #[error("shard {path}: {message}")]
    Shard {
        /// The shard file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },

    /// A GPU adapter, device or buffer operation failed.
    #[error("GPU: {0}")]
    Gpu(String),
}

impl QcarError {
    /// Shorthand for [`QcarError::InvalidParameter`].
    pub fn invalid(
        field: impl Into<String>,
        value: impl std::fmt::Display,
        allowed: impl Into<String>,
    ) -> Self {
        QcarError::InvalidParameter {
            field: field.into(),
            value: value.to_string(),
            allowed: allowed.into(),
        }
    }

    /// True for errors caused by the user's input (the CLI exits with status 2 on these).
    pub fn is_input_error(&self) -> bool {
        matches!(
            self,
            QcarError::InvalidParameter { .. } | QcarError::Config { .. } | QcarError::Shard { .. }
        )
    }
}

/// Result alias of the library.
pub type Result<T> = std::result::Result<T, QcarError>;
