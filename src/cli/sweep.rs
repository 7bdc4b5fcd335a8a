//! `qcar sweep`: transmission functions with jumps and hysteresis.

use std::path::PathBuf;

use clap::{Args, ValueEnum};

use super::VehicleArgs;
use super::engine::EngineArgs;
use super::study::{IcArgs, SteadyArgs, StudyBar, companion};
use crate::error::Result;
use crate::output::sweep::{jumps_csv, sweep_csv, sweep_plot};
use crate::studies::axis;
use crate::studies::sweep::{Direction, SweepSpec, run_sweep};

/// `--direction` values.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum DirectionArg {
    /// Up from the lowest frequency.
    Up,
    /// Down from the highest frequency.
    Down,
    /// Both.
    Both,
}

/// Arguments of `qcar sweep`.
#[derive(Debug, Args)]
pub struct SweepArgs {
    /// Lowest frequency, Hz.
    #[arg(long, value_name = "HZ", default_value_t = 0.1)]
    pub f_min: f64,
    /// Highest frequency, Hz.
    #[arg(long, value_name = "HZ", default_value_t = 30.0)]
    pub f_max: f64,
    /// Number of frequencies.
    #[arg(long, value_name = "COUNT", default_value_t = 150)]
    pub n: usize,
    /// Log-spaced frequencies (the default).
    #[arg(long, conflicts_with = "linear")]
    pub log: bool,
    /// Evenly spaced frequencies.
    #[arg(long)]
    pub linear: bool,
    /// Ground amplitudes, m (comma-separated: every amplitude is swept).
    #[arg(
        long,
        value_name = "M,M,...",
        value_delimiter = ',',
        default_value = "0.05"
    )]
    pub phi0: Vec<f64>,
    /// Continuation direction.
    #[arg(long, value_enum, default_value_t = DirectionArg::Both)]
    pub direction: DirectionArg,
    /// Also run K initial conditions at every frequency and report every attractor found.
    #[arg(long, value_name = "K", default_value_t = 0)]
    pub multistart: usize,
    /// Sweep CSV (one row per steady state).
    #[arg(long, value_name = "FILE.csv", default_value = "sweep.csv")]
    pub out: PathBuf,
    /// Jumps CSV (default: <out>_jumps.csv).
    #[arg(long, value_name = "FILE.csv")]
    pub jumps_out: Option<PathBuf>,
    /// Plot (default: <out>.png).
    #[arg(long, value_name = "FILE.png")]
    pub plot: Option<PathBuf>,
    #[command(flatten)]
    pub ic: IcArgs,
    #[command(flatten)]
    pub steady: SteadyArgs,
    #[command(flatten)]
    pub engine: EngineArgs,
    #[command(flatten)]
    pub vehicle: VehicleArgs,
}

/// Runs `qcar sweep`.
pub fn sweep(args: &SweepArgs) -> Result<()> {
    let vehicle = args.vehicle.resolve()?;
    let frequencies = axis("f", "n", args.f_min, args.f_max, args.n, !args.linear)?;
    let (ic_mode, ic_box) = args.ic.resolve()?;
    let spec = SweepSpec {
        vehicle,
        frequencies,
        amplitudes: args.phi0.clone(),
        directions: match args.direction {
            DirectionArg::Up => vec![Direction::Up],
            DirectionArg::Down => vec![Direction::Down],
            DirectionArg::Both => vec![Direction::Up, Direction::Down],
        },
        multistart: args.multistart,
        ic_mode,
        ic_box,
        converge: args.steady.options(args.engine.precision.into())?,
        matching: Default::default(),
    };
    spec.validate()?;
    let jumps_path = args
        .jumps_out
        .clone()
        .unwrap_or_else(|| companion(&args.out, "_jumps", "csv"));
    let plot_path = args
        .plot
        .clone()
        .unwrap_or_else(|| companion(&args.out, "", "png"));

    let selected = args.engine.open()?;
    let sweeps = spec.amplitudes.len() * spec.directions.len();
    let members = spec.frequencies.len() * (2 * sweeps + spec.amplitudes.len() * spec.multistart);
    let bar = StudyBar::new(members as u64);
    let start = std::time::Instant::now();
    let result = run_sweep(selected.backend.as_ref(), &spec, &bar)?;
    bar.finish();

    let csv = sweep_csv(&args.out, &result)?;
    let jumps = jumps_csv(&jumps_path, &result)?;
    sweep_plot(&plot_path, &result, &spec.vehicle)?;
    let out = csv.finish()?;
    let jumps_file = jumps.finish()?;
    println!(
        "{} frequencies x {} amplitude(s), {} sweep(s){} in {:.1} s",
        spec.frequencies.len(),
        spec.amplitudes.len(),
        sweeps,
        if spec.multistart > 0 {
            format!(", {} initial conditions per frequency", spec.multistart)
        } else {
            String::new()
        },
        start.elapsed().as_secs_f64()
    );
    if result.jumps.is_empty() {
        println!("jumps: none");
    }
    for j in &result.jumps {
        println!(
            "jump: phi0 = {} m, {} sweep leaves its branch between {:.5} and {:.5} Hz (amp x1 {:.4e} -> {:.4e} m)",
            j.phi0,
            j.direction.label(),
            j.f_from,
            j.f_to,
            j.amp_x1_before,
            j.amp_x1_after
        );
    }
    for w in &result.windows {
        println!(
            "hysteresis: phi0 = {} m, up and down sweeps differ from {:.5} to {:.5} Hz",
            w.phi0, w.f_lo, w.f_hi
        );
    }
    if spec.multistart > 0 {
        let multi = result
            .multistart
            .iter()
            .filter(|(_, a)| a.iter().filter(|x| x.kind.is_attractor()).count() > 1)
            .count();
        println!(
            "multistart: {multi} of {} (frequency, amplitude) pairs have coexisting attractors",
            result.multistart.len()
        );
    }
    let unsettled = result
        .points
        .iter()
        .filter(|p| !p.steady.features.kind.is_attractor())
        .count();
    if unsettled > 0 {
        println!("{unsettled} steady states unconverged or diverged (see the attractor column)");
    }
    println!("wrote {}", out.display());
    println!("wrote {}", jumps_file.display());
    println!("wrote {}", plot_path.display());
    Ok(())
}
