//! Options shared by the studies (steady-state search, initial conditions) and their
//! progress bar.

use std::path::{Path, PathBuf};

use clap::{Args, ValueEnum};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};

use crate::ensemble::Precision;
use crate::error::Result;
use crate::studies::{ConvergeOptions, IcBox, IcMode, StudyProgress};

/// How steady states are searched for.
#[derive(Debug, Clone, Args)]
pub struct SteadyArgs {
    /// Periods integrated before the first convergence check.
    #[arg(long, value_name = "P", default_value_t = 64)]
    pub transient: u64,
    /// Periods per convergence check.
    #[arg(long, value_name = "P", default_value_t = 64)]
    pub chunk: u64,
    /// Periods at the end of each chunk over which amplitudes are taken (>= p_max).
    #[arg(long, value_name = "P", default_value_t = 16)]
    pub record: u64,
    /// Period budget per member; members not converged by then are reported unconverged.
    #[arg(long, value_name = "P", default_value_t = 8192)]
    pub max_periods: u64,
    /// Relative amplitude change between chunks that counts as converged (default 1e-7
    /// in f64, 1e-4 in f32).
    #[arg(long, value_name = "TOL")]
    pub tol: Option<f64>,
    /// Largest stroboscopic period looked for.
    #[arg(long, value_name = "P", default_value_t = 16)]
    pub p_max: usize,
    /// RK4 steps per forcing period for every member (default: each member's own
    /// max(400, ceil(60 f_fast / f))).
    #[arg(long, value_name = "N")]
    pub steps_per_period: Option<u64>,
}

impl SteadyArgs {
    /// The convergence options these arguments describe, checked.
    pub fn options(&self, precision: Precision) -> Result<ConvergeOptions> {
        let steps = super::step_rule(self.steps_per_period)?;
        let opts = ConvergeOptions {
            steps,
            precision,
            transient_periods: self.transient,
            chunk_periods: self.chunk,
            record_periods: self.record,
            max_periods: self.max_periods,
            amplitude_tol: self.tol,
            p_max: self.p_max,
            ..ConvergeOptions::default()
        };
        opts.validate()?;
        Ok(opts)
    }
}

/// `--ic` values.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum IcArg {
    /// Seeded uniform random points in the box.
    Random,
    /// A square lattice in the (x1, v1) plane of the box.
    Lattice,
}

/// Placement of multistart initial conditions.
#[derive(Debug, Clone, Args)]
pub struct IcArgs {
    /// How initial conditions are placed.
    #[arg(long = "ic", value_enum, default_value_t = IcArg::Random)]
    pub ic: IcArg,
    /// Seed of the random initial conditions.
    #[arg(long, value_name = "S", default_value_t = 1)]
    pub seed: u64,
    /// Box half-width in multiples of phi0: |x| <= G phi0, |v| <= 2 pi f G phi0.
    #[arg(long, value_name = "G", default_value_t = 30.0)]
    pub ic_gain: f64,
}

impl IcArgs {
    /// Mode and box, checked.
    pub fn resolve(&self) -> Result<(IcMode, IcBox)> {
        let b = IcBox { gain: self.ic_gain };
        b.validate()?;
        let mode = match self.ic {
            IcArg::Random => IcMode::Random { seed: self.seed },
            IcArg::Lattice => IcMode::Lattice,
        };
        Ok((mode, b))
    }
}

/// A progress bar over settled members; drawn only on a terminal.
pub struct StudyBar(ProgressBar);

impl StudyBar {
    /// A bar for `total` members.
    pub fn new(total: u64) -> Self {
        let bar = ProgressBar::with_draw_target(Some(total), ProgressDrawTarget::stderr());
        let style = ProgressStyle::with_template(
            "{bar:40} {percent:>3}% {human_pos}/{human_len} members settled  {per_sec}  ETA {eta}",
        )
        .unwrap_or_else(|_| ProgressStyle::default_bar());
        bar.set_style(style);
        StudyBar(bar)
    }

    /// Removes the bar.
    pub fn finish(&self) {
        self.0.finish_and_clear();
    }
}

impl StudyProgress for StudyBar {
    fn settled(&self, members: u64) {
        self.0.inc(members);
    }
}

/// `stem_suffix.ext` beside `path`: the default name of a companion output file.
pub fn companion(path: &Path, suffix: &str, ext: &str) -> PathBuf {
    let stem = path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "out".into());
    path.with_file_name(format!("{stem}{suffix}.{ext}"))
}
