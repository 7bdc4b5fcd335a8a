//! `qcar map`: frequency x amplitude (or parameter) maps of coexisting attractors.

use std::path::PathBuf;

use clap::Args;

use super::VehicleArgs;
use super::engine::EngineArgs;
use super::study::{IcArgs, SteadyArgs, StudyBar};
use crate::error::Result;
use crate::output::map::{MapFiles, write_map};
use crate::studies::map::{AxisSpec, MapSpec, SecondAxis, run_map};
use crate::studies::shard::{ShardId, shard_path, write_shard};

/// Arguments of `qcar map`.
#[derive(Debug, Args)]
pub struct MapArgs {
    /// Lowest frequency, Hz.
    #[arg(long, value_name = "HZ", default_value_t = 0.3)]
    pub f_min: f64,
    /// Highest frequency, Hz.
    #[arg(long, value_name = "HZ", default_value_t = 30.0)]
    pub f_max: f64,
    /// Number of frequencies.
    #[arg(long, value_name = "COUNT", default_value_t = 200)]
    pub nf: usize,
    /// Evenly spaced frequencies (default: log-spaced).
    #[arg(long)]
    pub f_linear: bool,
    /// Smallest value of the second axis (phi0 in m, or the --y-param in SI units).
    #[arg(long, value_name = "Y", default_value_t = 0.01)]
    pub y_min: f64,
    /// Largest value of the second axis.
    #[arg(long, value_name = "Y", default_value_t = 2.0)]
    pub y_max: f64,
    /// Number of values of the second axis.
    #[arg(long, value_name = "COUNT", default_value_t = 100)]
    pub ny: usize,
    /// Evenly spaced second axis (default: log-spaced).
    #[arg(long)]
    pub y_linear: bool,
    /// Vary this vehicle parameter on the second axis instead of phi0 (m_body, m_wheel,
    /// k_s, b_s, e_s, k_t, b_t, e_t).
    #[arg(long, value_name = "NAME")]
    pub y_param: Option<String>,
    /// Ground amplitude when the second axis is a parameter, m.
    #[arg(long, value_name = "M", default_value_t = 0.05)]
    pub phi0: f64,
    /// Initial conditions per cell.
    #[arg(long, value_name = "K", default_value_t = 4)]
    pub ics: usize,
    /// Run only shard I of N (0-based) and write a shard file for `qcar merge`.
    #[arg(long, value_name = "I/N")]
    pub shard: Option<ShardId>,
    /// Output prefix: <prefix>_cells.csv, <prefix>_attractors.csv, PNG heatmaps (or the
    /// shard file <prefix>.shard-I-of-N.json).
    #[arg(long, value_name = "PREFIX", default_value = "map")]
    pub out: PathBuf,
    #[command(flatten)]
    pub ic: IcArgs,
    #[command(flatten)]
    pub steady: SteadyArgs,
    #[command(flatten)]
    pub engine: EngineArgs,
    #[command(flatten)]
    pub vehicle: VehicleArgs,
}

/// The map specification of the arguments, checked.
fn spec_of(args: &MapArgs) -> Result<MapSpec> {
    let (ic_mode, ic_box) = args.ic.resolve()?;
    let spec = MapSpec {
        vehicle: args.vehicle.resolve()?,
        f: AxisSpec {
            min: args.f_min,
            max: args.f_max,
            n: args.nf,
            log: !args.f_linear,
        },
        y: AxisSpec {
            min: args.y_min,
            max: args.y_max,
            n: args.ny,
            log: !args.y_linear,
        },
        second: match &args.y_param {
            None => SecondAxis::Amplitude,
            Some(name) => SecondAxis::Parameter {
                name: name.clone(),
                phi0: args.phi0,
            },
        },
        ics: args.ics,
        ic_mode,
        ic_box,
        converge: args.steady.options(args.engine.precision.into())?,
        matching: Default::default(),
    };
    spec.validate()?;
    Ok(spec)
}

/// Runs `qcar map`.
pub fn map(args: &MapArgs) -> Result<()> {
    let spec = spec_of(args)?;
    let shard = args.shard.unwrap_or(ShardId { index: 0, count: 1 });
    let cells = spec.shard_cells(shard.index, shard.count);
    let selected = args.engine.open()?;
    let bar = StudyBar::new((cells.len() * spec.ics) as u64);
    let start = std::time::Instant::now();
    let result = run_map(selected.backend.as_ref(), &spec, cells.clone(), &bar)?;
    bar.finish();
    let seconds = start.elapsed().as_secs_f64();
    println!(
        "{} cells x {} initial conditions ({}) in {seconds:.1} s on {}",
        cells.len(),
        spec.ics,
        match args.shard {
            Some(s) => format!(
                "shard {}/{} of {} cells",
                s.index,
                s.count,
                spec.cell_count()
            ),
            None => format!("{} x {}", spec.f.n, spec.y.n),
        },
        selected.backend.describe()
    );
    if args.shard.is_some() {
        let path = shard_path(&args.out, shard);
        write_shard(
            &path,
            "map",
            &spec,
            &selected.backend.describe(),
            shard,
            cells,
            &result,
        )?;
        println!("wrote {}", path.display());
        return Ok(());
    }
    report(&result);
    let files = MapFiles::new(&args.out);
    write_map(&files, &spec, &result)?;
    for f in files.all() {
        println!("wrote {}", f.display());
    }
    Ok(())
}

/// Prints what a whole map found.
pub fn report(cells: &[crate::studies::map::Cell]) {
    use crate::analysis::attractors::Kind;
    let multi = cells.iter().filter(|c| c.attractor_count() > 1).count();
    let unconverged: usize = cells.iter().map(|c| c.count_of(Kind::Unconverged)).sum();
    let diverged: usize = cells.iter().map(|c| c.count_of(Kind::Diverged)).sum();
    println!(
        "{multi} of {} cells have coexisting attractors; {unconverged} members unconverged, {diverged} diverged",
        cells.len()
    );
}
