//! Options shared by the studies: the steady-state search, initial conditions, plots.

use std::path::{Path, PathBuf};

use clap::{Args, ValueEnum};

use crate::ensemble::Precision;
use crate::error::Result;
use crate::output::plot::{Figures, Format};
use crate::studies::{AttractorMapper, ConvergeOptions, IcBox, IcMode};

/// How steady states are searched for.
#[derive(Debug, Clone, Args)]
pub struct SteadyArgs {
    /// Periods integrated before the first convergence check.
    #[arg(long, value_name = "P", default_value_t = 64)]
    pub transient: u64,
    /// Periods per convergence check.
    #[arg(long, value_name = "P", default_value_t = 64)]
    pub chunk: u64,
    /// Periods at the end of each chunk over which amplitudes are taken (>= --p-max).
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
    /// Integrate every transient to its end: no jump to the stable periodic orbit that
    /// Newton's method finds next to a member whose stroboscopic points nearly repeat.
    #[arg(long)]
    pub no_newton: bool,
}

impl SteadyArgs {
    /// The attractor mapper these arguments describe, checked.
    pub fn mapper(&self, precision: Precision) -> Result<AttractorMapper> {
        let steps = super::step_rule(self.steps_per_period)?;
        let converge = ConvergeOptions {
            steps,
            precision,
            transient_periods: self.transient,
            chunk_periods: self.chunk,
            record_periods: self.record,
            max_periods: self.max_periods,
            amplitude_tol: self.tol,
            p_max: self.p_max,
            newton: !self.no_newton,
            ..ConvergeOptions::default()
        };
        let mapper = AttractorMapper {
            converge,
            matching: Default::default(),
        };
        mapper.validate()?;
        Ok(mapper)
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
    /// How initial conditions are placed [default: random].
    #[arg(long = "ic", value_enum)]
    pub ic: Option<IcArg>,
    /// Seed of the random initial conditions (with --ic random) [default: 1].
    #[arg(long, value_name = "S")]
    pub seed: Option<u64>,
    /// Box half-width in multiples of phi0: |x| <= G phi0, |v| <= 2 pi f G phi0
    /// [default: 30].
    #[arg(long, value_name = "G")]
    pub ic_gain: Option<f64>,
}

/// The seed of random initial conditions unless --seed gives one.
const DEFAULT_SEED: u64 = 1;

/// The initial conditions' box in multiples of phi0 unless --ic-gain gives one.
const DEFAULT_IC_GAIN: f64 = 30.0;

impl IcArgs {
    /// Mode and box, checked. `used`: whether the run places any initial condition with
    /// them; where it does not, a flag of theirs is refused (it counts with `only_with`;
    /// `why` says why).
    pub fn resolve(&self, used: bool, only_with: &str, why: &str) -> Result<(IcMode, IcBox)> {
        let ic_name = self.ic.map(|ic| format!("{ic:?}").to_lowercase());
        super::refuse_unused("--ic", ic_name, used, only_with, why)?;
        super::refuse_unused("--seed", self.seed, used, only_with, why)?;
        super::refuse_unused("--ic-gain", self.ic_gain, used, only_with, why)?;
        let ic = self.ic.unwrap_or(IcArg::Random);
        super::refuse_unused(
            "--seed",
            self.seed,
            ic == IcArg::Random,
            "--ic random",
            "the lattice draws nothing",
        )?;
        let b = IcBox {
            gain: self.ic_gain.unwrap_or(DEFAULT_IC_GAIN),
        };
        b.validate()?;
        let mode = match ic {
            IcArg::Random => IcMode::Random {
                seed: self.seed.unwrap_or(DEFAULT_SEED),
            },
            IcArg::Lattice => IcMode::Lattice,
        };
        Ok((mode, b))
    }

    /// The seed, when initial conditions are random.
    pub fn seed(&self) -> Option<u64> {
        (self.ic.unwrap_or(IcArg::Random) == IcArg::Random)
            .then_some(self.seed.unwrap_or(DEFAULT_SEED))
    }
}

/// The plots of a study.
#[derive(Debug, Clone, Args)]
pub struct PlotArgs {
    /// Plot file; its extension picks the format (.png or .svg). A study with several
    /// figures names each after it, `--plot f.svg` writing f_FIGURE.svg for each figure
    /// --out lists (default: named after --out, PNG).
    #[arg(long, value_name = "FILE.png|FILE.svg")]
    pub plot: Option<PathBuf>,
    /// Write no plot.
    #[arg(long, conflicts_with = "plot")]
    pub no_plot: bool,
}

impl PlotArgs {
    /// The flag that names the figures: `--plot`, or `--out` when they are named after it.
    pub fn origin(&self) -> &'static str {
        if self.plot.is_some() {
            "--plot"
        } else {
            "--out"
        }
    }

    /// The figures to write (`None` with `--no-plot`): `--plot`, or PNGs named after
    /// `default_stem` (`fallback` in it when it names only a folder).
    pub fn figures(&self, default_stem: &Path, fallback: &str) -> Result<Option<Figures>> {
        if self.no_plot {
            return Ok(None);
        }
        match &self.plot {
            Some(path) => Figures::new(path).map(Some),
            None => Ok(Some(Figures::beside(default_stem, fallback, Format::Png))),
        }
    }
}

/// The prefix of a multi-file study's outputs from `--out`: as given, with a trailing
/// `.csv` dropped (`--out big.csv` and `--out big` both write `big.csv`, `big_jumps.csv`).
pub fn prefix_of(out: &Path) -> PathBuf {
    match out.extension() {
        Some(e) if e.eq_ignore_ascii_case("csv") => out.with_extension(""),
        _ => out.to_path_buf(),
    }
}
