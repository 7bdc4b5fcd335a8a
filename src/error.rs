//! Typed errors of the library. They carry data, not advice: the command line (`cli`)
//! phrases them for its users, names their flags and picks the exit status (input errors
//! exit with status 2).

use std::path::PathBuf;

/// Everything the library can fail with.
#[derive(Debug, thiserror::Error)]
pub enum QcarError {
    /// A parameter is outside its allowed range. Raised before any work starts.
    #[error("invalid {field} = {value}: must be {allowed}")]
    InvalidParameter {
        /// Name of the field (`k_s`, `f_min`, `steps_per_period`); the command line
        /// replaces it with the flag the user typed.
        field: String,
        /// The offending value, as given.
        value: String,
        /// The allowed range, in words (`> 0 N/m`, `finite`, `>= 4`).
        allowed: String,
    },

    /// A configuration file or override could not be understood.
    #[error("configuration error in {source_name}: {message}")]
    Config {
        /// Where the configuration came from (a path, or the override assignment).
        source_name: String,
        /// What is wrong with it.
        message: String,
    },

    /// The run finished and its files are written, but members were flagged, and the user
    /// asked for that to be a failure.
    #[error("{}", flagged_text(*diverged, *unconverged, *stalled, *unexplained))]
    Flagged {
        /// Members flagged diverged.
        diverged: u64,
        /// Members that did not converge within their budget.
        unconverged: u64,
        /// Fold curves whose corrector stalled before the end of their range.
        stalled: u64,
        /// Results the study could not give: a jump with no event or reason found, a
        /// study that found nothing in its range.
        unexplained: u64,
    },

    /// A run would need more host memory than it may use; refused before work.
    #[error(
        "the run needs about {} of host memory ({what}), more than {limit_from}",
        bytes(*needed)
    )]
    Memory {
        /// Estimated bytes.
        needed: u64,
        /// What it is made of, in words.
        what: String,
        /// The limit, bytes.
        limit: u64,
        /// The limit in words, with where it comes from (the flag's value, or `the 23.0 GiB
        /// available`).
        limit_from: String,
    },

    /// Reading or writing a file failed.
    #[error("{path}: {}", io_reason(source))]
    Io {
        /// The file concerned.
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },

    /// An output target cannot be written (refused before work starts, or at writing when
    /// it changed since).
    #[error("{origin} {path}: {reason}")]
    Output {
        /// Who asked for it (a flag, or `output`).
        origin: String,
        /// The target.
        path: PathBuf,
        /// Why not.
        reason: String,
    },

    /// Writing CSV failed.
    #[error("writing CSV {path}: {source}")]
    Csv {
        /// The file concerned.
        path: PathBuf,
        /// The underlying error.
        source: csv::Error,
    },

    /// An integrator gave up (the message names it).
    #[error("integration failed: {0}")]
    Integration(String),

    /// A computation found its inputs inconsistent in a way validation should have
    /// prevented (a bug, reported instead of a panic).
    #[error("internal error: {0}")]
    Internal(String),

    /// A pool of worker threads could not be started.
    #[error("cannot start {threads} worker threads: {message}")]
    Threads {
        /// Threads asked for.
        threads: usize,
        /// The operating system's reason.
        message: String,
    },

    /// The CPU backend was asked for an instruction set this machine lacks.
    #[error("this CPU cannot run the {requested} kernel (it supports: {supported})")]
    UnsupportedSimd {
        /// The instruction set asked for.
        requested: String,
        /// Those this machine has, comma-separated.
        supported: String,
    },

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

    /// A GPU backend was asked for, but no adapter exists.
    #[error("no GPU adapter found")]
    NoAdapter,

    /// A backend cannot compute in the precision asked for.
    #[error("{backend} cannot run {precision} (it lacks {missing})")]
    UnsupportedPrecision {
        /// The backend or adapter.
        backend: String,
        /// `f32` or `f64`.
        precision: &'static str,
        /// The missing capability (`SHADER_F64`).
        missing: &'static str,
    },

    /// A backend cannot carry the tangent dynamics a run asks for.
    #[error("{backend} cannot carry tangent dynamics (Floquet multipliers, Lyapunov exponents)")]
    UnsupportedTangents {
        /// The backend or adapter.
        backend: String,
    },

    /// One member, or one forcing table, needs more than a device limit allows.
    #[error(
        "{what} needs {needed} bytes in one binding, more than the {limit} bytes {adapter} allows"
    )]
    DeviceLimit {
        /// The adapter.
        adapter: String,
        /// What does not fit (`one member with 64 stroboscopic slots`).
        what: String,
        /// Bytes needed.
        needed: u64,
        /// Bytes allowed.
        limit: u64,
    },

    /// The device ran out of memory.
    #[error("{operation}: out of device memory on {adapter}: {message}")]
    DeviceMemory {
        /// The adapter.
        adapter: String,
        /// What was being done.
        operation: String,
        /// wgpu's message.
        message: String,
    },

    /// The run was stopped by a signal (SIGINT, SIGTERM) at a chunk boundary; nothing was
    /// written.
    #[error("interrupted by {}: stopped, no result written", signal_name(*signal))]
    Interrupted {
        /// The signal's number.
        signal: usize,
    },

    /// A GPU operation failed (device lost, validation, mapping).
    #[error("{operation} on {adapter}: {message}")]
    Gpu {
        /// The adapter.
        adapter: String,
        /// What was being done.
        operation: String,
        /// wgpu's message.
        message: String,
    },
}

/// The signal that asked the run to stop (0: none). Set from a signal handler (the command
/// line registers it); the engines and studies look at it between chunks of work.
pub static INTERRUPT: std::sync::LazyLock<std::sync::Arc<std::sync::atomic::AtomicUsize>> =
    std::sync::LazyLock::new(|| std::sync::Arc::new(std::sync::atomic::AtomicUsize::new(0)));

/// Whether a signal asked the run to stop.
pub fn interrupted() -> bool {
    INTERRUPT.load(std::sync::atomic::Ordering::Relaxed) != 0
}

/// `Err(Interrupted)` once a signal asked the run to stop: called at chunk boundaries.
pub fn check_interrupt() -> Result<()> {
    match INTERRUPT.load(std::sync::atomic::Ordering::Relaxed) {
        0 => Ok(()),
        signal => Err(QcarError::Interrupted { signal }),
    }
}

/// A cancellation token: a program (a notebook's Ctrl-C, a GUI's stop button) asks one
/// run to stop at its next chunk boundary, leaving the process's other runs alone. Clones
/// share the request. A run carries it on its progress (the engines and studies ask it);
/// the process-wide [`INTERRUPT`] (the binary's signal handler) stops every run.
#[derive(Debug, Clone, Default)]
pub struct Cancel(std::sync::Arc<std::sync::atomic::AtomicUsize>);

impl Cancel {
    /// A token nobody has cancelled yet.
    pub fn new() -> Self {
        Self::default()
    }

    /// Asks the run to stop, as SIGINT would (its error reads "interrupted by SIGINT").
    pub fn cancel(&self) {
        self.cancel_as(2);
    }

    /// Asks the run to stop on behalf of signal number `signal` (0 counts as 2, SIGINT).
    pub fn cancel_as(&self, signal: usize) {
        let signal = if signal == 0 { 2 } else { signal };
        self.0.store(signal, std::sync::atomic::Ordering::Relaxed);
    }

    /// The signal that asked to stop: this token's, else the process's; `None` to go on.
    pub fn requested(&self) -> Option<usize> {
        match self.0.load(std::sync::atomic::Ordering::Relaxed) {
            0 => match INTERRUPT.load(std::sync::atomic::Ordering::Relaxed) {
                0 => None,
                s => Some(s),
            },
            s => Some(s),
        }
    }

    /// `Err(Interrupted)` once this token or the process asked to stop.
    pub fn check(&self) -> Result<()> {
        match self.requested() {
            None => Ok(()),
            Some(signal) => Err(QcarError::Interrupted { signal }),
        }
    }
}

/// `SIGINT`, `SIGTERM` or the number.
pub fn signal_name(signal: usize) -> String {
    match signal {
        2 => "SIGINT".into(),
        15 => "SIGTERM".into(),
        s => format!("signal {s}"),
    }
}

/// The text of [`QcarError::Flagged`].
fn flagged_text(diverged: u64, unconverged: u64, stalled: u64, unexplained: u64) -> String {
    let curves = match stalled {
        0 => String::new(),
        1 => ", 1 fold curve stalled".to_string(),
        n => format!(", {n} fold curves stalled"),
    };
    let unknown = match unexplained {
        0 => String::new(),
        1 => ", 1 result unknown (see above)".to_string(),
        n => format!(", {n} results unknown (see above)"),
    };
    format!(
        "{diverged} diverged and {unconverged} unconverged members{curves}{unknown} (the results are written)"
    )
}

/// A number as an error message shows it: shortest round-trip text, scientific outside
/// `1e-4..1e15` (`1e-320`, not three hundred zeros).
pub fn number(x: f64) -> String {
    let a = x.abs();
    if x == 0.0 || !x.is_finite() || (1e-4..1e15).contains(&a) {
        format!("{x}")
    } else {
        format!("{x:e}")
    }
}

impl QcarError {
    /// Shorthand for [`QcarError::InvalidParameter`].
    pub fn invalid(
        field: impl Into<String>,
        value: impl std::fmt::Display,
        allowed: impl Into<String>,
    ) -> Self {
        // A float given as it is (`{}` prints 1e-300 with three hundred digits, 1e-6 as
        // 0.000001) is shown in the short form of `number`; whole numbers (counts) stay
        // as they are, digit for digit.
        let value = value.to_string();
        let fractional = value.contains(['.', 'e', 'E']) || value.len() > 24;
        let value = match value.parse::<f64>() {
            Ok(x) if fractional => number(x),
            _ => value,
        };
        QcarError::InvalidParameter {
            field: field.into(),
            value,
            allowed: allowed.into(),
        }
    }

    /// True for errors caused by the user's input (the CLI exits with status 2 on these).
    pub fn is_input_error(&self) -> bool {
        matches!(
            self,
            QcarError::InvalidParameter { .. }
                | QcarError::Config { .. }
                | QcarError::Shard { .. }
                | QcarError::Memory { .. }
                | QcarError::Output { .. }
                | QcarError::UnsupportedSimd { .. }
                | QcarError::UnsupportedPrecision { .. }
        )
    }

    /// The same error with `prefix` before the field name of an invalid parameter
    /// (`member[3].` + `f`); other errors pass unchanged.
    pub fn with_field_prefix(self, prefix: &str) -> Self {
        match self {
            QcarError::InvalidParameter {
                field,
                value,
                allowed,
            } => QcarError::InvalidParameter {
                field: format!("{prefix}{field}"),
                value,
                allowed,
            },
            other => other,
        }
    }
}

/// Result alias of the library.
pub type Result<T> = std::result::Result<T, QcarError>;

/// The reason of an I/O error, without the temporary file's path that `tempfile` appends
/// (" at path ..."): the user asked for the output, not for its staging name.
pub fn io_reason(e: &std::io::Error) -> String {
    let text = e.to_string();
    match text.find(" at path \"") {
        Some(at) => text[..at].to_string(),
        None => text,
    }
}

/// Why an input file could not be read, in words (`no such file`), not the OS's repeated
/// error text: shared by the configuration file and the CSV inputs.
pub fn unreadable_reason(e: &std::io::Error) -> String {
    match e.kind() {
        std::io::ErrorKind::NotFound => "no such file".into(),
        std::io::ErrorKind::PermissionDenied => "permission denied".into(),
        kind => format!("cannot read it ({kind})"),
    }
}

/// Bytes in words: `812 B`, `3.4 KiB`, `1.25 GiB` (binary units, three significant digits).
pub fn bytes(n: u64) -> String {
    let units = ["B", "KiB", "MiB", "GiB", "TiB", "PiB", "EiB"];
    let mut v = n as f64;
    let mut u = 0;
    while v >= 1024.0 && u + 1 < units.len() {
        v /= 1024.0;
        u += 1;
    }
    if u == 0 {
        format!("{n} B")
    } else if v < 10.0 {
        format!("{v:.2} {}", units[u])
    } else if v < 100.0 {
        format!("{v:.1} {}", units[u])
    } else {
        format!("{v:.0} {}", units[u])
    }
}
