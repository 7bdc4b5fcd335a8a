//! The `qcar` command line: argument definitions and one handler per subcommand.

mod basin;
mod bench;
mod devices;
mod engine;
mod ensemble;
mod info;
mod map;
mod merge;
mod paper;
mod simulate;
mod strobe;
mod study;
mod sweep;

use std::path::PathBuf;

use clap::{Args, Parser, Subcommand};

use crate::error::{QcarError, Result};
use crate::model::{State, VehicleParams};

/// qcar: nonlinear quarter-car ensembles (transmission functions, stroboscopic maps).
#[derive(Debug, Parser)]
#[command(name = "qcar", version, about, long_about = None)]
pub struct Cli {
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
}

/// The subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Print the modes of the linearised model (natural frequencies, damping ratios, shapes).
    #[command(allow_negative_numbers = true)]
    Modes(info::ModesArgs),
    /// Print the SI parameters and, with --f, the dimensionless groups.
    #[command(allow_negative_numbers = true)]
    Params(info::ParamsArgs),
    /// Integrate one quarter car and write its trajectory and stroboscopic points.
    #[command(allow_negative_numbers = true)]
    Simulate(simulate::SimulateArgs),
    /// Integrate a frequency-spread ensemble on the CPU or GPU backend.
    #[command(allow_negative_numbers = true)]
    Ensemble(ensemble::EnsembleArgs),
    /// Transmission functions: continuation sweeps up/down, jumps, hysteresis, multistart.
    #[command(allow_negative_numbers = true)]
    Sweep(sweep::SweepArgs),
    /// Regenerate the paper's study (Figs. 2-9, report.md) from the case study.
    Paper(paper::PaperArgs),
    /// Stroboscopic maps of one or a few members, with period and transient.
    #[command(allow_negative_numbers = true)]
    Strobe(strobe::StrobeArgs),
    /// Frequency x amplitude (or parameter) maps of coexisting attractors.
    #[command(allow_negative_numbers = true)]
    Map(map::MapArgs),
    /// Basins of attraction in a plane of initial states.
    #[command(allow_negative_numbers = true)]
    Basin(basin::BasinArgs),
    /// Merge the shard files of a map or basin into the outputs of a whole run.
    Merge(merge::MergeArgs),
    /// List the GPU adapters wgpu reaches.
    Devices(devices::DevicesArgs),
    /// Measure member-steps per second of each backend and precision.
    Bench(bench::BenchArgs),
}

/// Options that choose the vehicle, shared by every command.
#[derive(Debug, Clone, Args)]
pub struct VehicleArgs {
    /// TOML file with a [vehicle] table (keys m_body, m_wheel, k_s, b_s, e_s, k_t, b_t, e_t).
    #[arg(long, value_name = "FILE.toml")]
    pub config: Option<PathBuf>,
    /// Override one vehicle parameter, SI units (repeatable), e.g. --param e_s=250.
    #[arg(long = "param", value_name = "NAME=VALUE")]
    pub params: Vec<String>,
}

impl VehicleArgs {
    /// The validated vehicle these options describe.
    pub fn resolve(&self) -> Result<VehicleParams> {
        crate::config::resolve_vehicle(self.config.as_deref(), &self.params)
    }
}

/// Runs a parsed command line.
pub fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Modes(a) => info::modes(&a),
        Command::Params(a) => info::params(&a),
        Command::Simulate(a) => simulate::simulate(&a),
        Command::Ensemble(a) => ensemble::ensemble(&a),
        Command::Sweep(a) => sweep::sweep(&a),
        Command::Paper(a) => paper::paper(&a),
        Command::Strobe(a) => strobe::strobe(&a),
        Command::Map(a) => map::map(&a),
        Command::Basin(a) => basin::basin(&a),
        Command::Merge(a) => merge::merge(&a),
        Command::Devices(a) => devices::devices(&a),
        Command::Bench(a) => bench::bench(&a),
    }
}

/// Parses `x1,v1,x2,v2` (m, m/s).
pub(crate) fn parse_state(text: &str) -> std::result::Result<State, String> {
    let parts: Vec<&str> = text.split(',').map(str::trim).collect();
    if parts.len() != 4 {
        return Err(format!(
            "expected four comma-separated numbers x1,v1,x2,v2, got `{text}`"
        ));
    }
    let mut y = [0.0; 4];
    for (slot, part) in y.iter_mut().zip(&parts) {
        *slot = part
            .parse::<f64>()
            .map_err(|_| format!("`{part}` is not a number"))?;
    }
    Ok(y)
}

/// The step rule of a `--steps-per-period` option: fixed `N >= 4`, or each member's
/// default `max(400, ceil(60 f_fast / f))`.
pub(crate) fn step_rule(steps_per_period: Option<u64>) -> Result<crate::ensemble::StepRule> {
    use crate::ensemble::StepRule;
    use crate::model::params::{MIN_STEPS_PER_PERIOD, validate_count};
    Ok(match steps_per_period {
        Some(n) => {
            validate_count("steps_per_period", n, MIN_STEPS_PER_PERIOD)?;
            StepRule::Fixed(u32::try_from(n).map_err(|_| {
                QcarError::invalid("steps_per_period", n, format!("<= {}", u32::MAX))
            })?)
        }
        None => StepRule::Default {
            n_min: crate::integrate::DEFAULT_MIN_STEPS_PER_PERIOD,
        },
    })
}

/// Checks that every component of an initial state is finite.
pub(crate) fn validate_state(name: &str, y: &State) -> Result<()> {
    if y.iter().all(|v| v.is_finite()) {
        Ok(())
    } else {
        Err(QcarError::invalid(
            name,
            format!("{},{},{},{}", y[0], y[1], y[2], y[3]),
            "four finite numbers x1,v1,x2,v2 (m, m/s)",
        ))
    }
}

/// Checks that a tolerance is finite and in `(0, 1)`.
pub(crate) fn validate_tolerance(name: &str, tol: f64) -> Result<()> {
    if tol.is_finite() && tol > 0.0 && tol < 1.0 {
        Ok(())
    } else {
        Err(QcarError::invalid(name, tol, "> 0 and < 1"))
    }
}
