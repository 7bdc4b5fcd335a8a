//! `qcar map`: frequency x amplitude (or parameter) maps of coexisting attractors.

use std::path::PathBuf;

use clap::Args;

use super::engine::{EngineArgs, StudyBar, provenance};
use super::flags::with_flags;
use super::progress::ChunkProgress;
use super::resume::{ResumeArgs, run_resumable};
use super::study::{IcArgs, PlotArgs, SteadyArgs};
use super::{Console, Scale, VehicleArgs};
use crate::error::{QcarError, Result};
use crate::output::folds::read_fold_curves;
use crate::output::map::{MapFiles, write_map};
use crate::output::shard::{ShardId, shard_path, write_shard};
use crate::studies::checkpoint::chunk_items;
use crate::studies::map::{
    AxisSpec, Cell, MapSpec, SEED_SLOTS, SecondAxis, Seeding, run_map, summary,
};

/// Arguments of `qcar map`.
#[derive(Debug, Args)]
pub struct MapArgs {
    /// Lowest frequency, Hz [default: the body mode / 1.79 to two digits, 0.3 Hz for the
    /// paper's vehicle].
    #[arg(long, value_parser = super::units::frequency, value_name = "HZ")]
    pub f_min: Option<f64>,
    /// Highest frequency, Hz [default: 2.54 times the wheel mode to two digits, 30 Hz for
    /// the paper's vehicle].
    #[arg(long, value_parser = super::units::frequency, value_name = "HZ")]
    pub f_max: Option<f64>,
    /// Number of frequencies.
    #[arg(long, value_name = "COUNT", default_value_t = 200)]
    pub nf: usize,
    /// Spacing of the frequencies.
    #[arg(long, value_enum, default_value_t = Scale::Log)]
    pub f_scale: Scale,
    /// Old spelling of --f-scale linear.
    #[arg(long, hide = true)]
    pub f_linear: bool,
    /// Smallest value of the second axis (phi0 in m, or the --y-param in SI units).
    #[arg(long, value_name = "Y", default_value_t = 0.01)]
    pub y_min: f64,
    /// Largest value of the second axis.
    #[arg(long, value_name = "Y", default_value_t = 2.0)]
    pub y_max: f64,
    /// Smallest amplitude, m, where the second axis is phi0 (the default): --y-min in the
    /// name every amplitude range has.
    #[arg(long, value_parser = super::units::length, value_name = "M", conflicts_with_all = ["y_min", "y_param"])]
    pub phi0_min: Option<f64>,
    /// Largest amplitude, m, where the second axis is phi0: --y-max.
    #[arg(long, value_parser = super::units::length, value_name = "M", conflicts_with_all = ["y_max", "y_param"])]
    pub phi0_max: Option<f64>,
    /// Number of values of the second axis.
    #[arg(long, value_name = "COUNT", default_value_t = 100)]
    pub ny: usize,
    /// Spacing of the second axis.
    #[arg(long, value_enum, default_value_t = Scale::Log)]
    pub y_scale: Scale,
    /// Old spelling of --y-scale linear.
    #[arg(long, hide = true)]
    pub y_linear: bool,
    /// Vary this vehicle parameter on the second axis instead of phi0 (m_body, m_wheel,
    /// k_s, b_s, e_s, k_t, b_t, e_t).
    #[arg(long, value_name = "NAME")]
    pub y_param: Option<String>,
    /// Ground amplitude when the second axis is a parameter, m.
    #[arg(long, value_parser = super::units::length, value_name = "M", default_value_t = 0.05, requires = "y_param")]
    pub phi0: f64,
    /// Random initial conditions per cell (besides the orbit seeds).
    #[arg(long, value_name = "K", default_value_t = 4)]
    pub ics: usize,
    /// Where members start besides the random ones: `orbits` adds up to 3 stable orbits
    /// of a continuation in f at the row's amplitude (and scales the random box by their
    /// size, --ic-margin); `none`: random states in the --ic-gain box only.
    #[arg(long, value_enum, default_value_t = SeedingArg::Orbits)]
    pub seeding: SeedingArg,
    /// With --seeding orbits: the random box's half-width over the seeds' displacement
    /// amplitude (x1 and x2 each, at least phi0; velocities 2 pi f times that)
    /// [default: 2].
    #[arg(long, value_name = "M")]
    pub ic_margin: Option<f64>,
    /// Run only shard I of N (0-based) and write a shard file for `qcar merge` (which
    /// draws the plots).
    #[arg(long, value_name = "I/N", conflicts_with = "plot")]
    pub shard: Option<ShardId>,
    #[command(flatten)]
    pub checkpoints: ResumeArgs,
    /// Output prefix (several files; `DIR/` puts them in DIR under the command's name):
    /// <prefix>_cells.csv, <prefix>_attractors.csv and the heatmaps <prefix>_attractors.png,
    /// _transmissibility_x1, _transmissibility_x2, _period (or the shard file
    /// <prefix>.shard-I-of-N.json).
    #[arg(long, value_name = "PREFIX", default_value = "map")]
    pub out: PathBuf,
    /// Draw the fold curves of this CSV (from `qcar folds`) over the heatmaps; needs the
    /// amplitude axis.
    #[arg(long, value_name = "CURVES.csv", conflicts_with_all = ["y_param", "shard", "no_plot"])]
    pub folds: Option<PathBuf>,
    #[command(flatten)]
    pub plot: PlotArgs,
    #[command(flatten)]
    pub ic: IcArgs,
    #[command(flatten)]
    pub steady: SteadyArgs,
    #[command(flatten)]
    pub engine: EngineArgs,
    #[command(flatten)]
    pub vehicle: VehicleArgs,
}

/// The random box around the orbit seeds over their amplitude unless --ic-margin says.
const DEFAULT_IC_MARGIN: f64 = 2.0;

/// `--seeding` values.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum SeedingArg {
    /// Stable continuation orbits plus random states in a box scaled by them.
    Orbits,
    /// Random states in the --ic-gain box only.
    None,
}

pub(super) const FLAGS: [(&str, &str); 11] = [
    ("ic_margin", "--ic-margin"),
    ("f_min", "--f-min"),
    ("f_max", "--f-max"),
    ("nf", "--nf"),
    ("y_min", "--y-min"),
    ("y_max", "--y-max"),
    ("ny", "--ny"),
    ("y_param", "--y-param"),
    ("phi0", "--phi0"),
    ("ics", "--ics"),
    ("member.f", "--f-min"),
];

/// The map specification of the arguments, checked.
fn spec_of(args: &MapArgs) -> Result<MapSpec> {
    // (Every map places random states: --ics >= 1.)
    let (ic_mode, ic_box) = args.ic.resolve(true, "--ics K >= 1", "")?;
    let vehicle = args.vehicle.resolve()?;
    let (f_min, f_max) = super::scan_range(&vehicle, args.f_min, args.f_max)?;
    let spec = MapSpec {
        vehicle,
        f: AxisSpec {
            min: f_min,
            max: f_max,
            n: args.nf,
            log: args.f_scale.resolve(false, args.f_linear).is_log(),
        },
        y: AxisSpec {
            min: args.phi0_min.unwrap_or(args.y_min),
            max: args.phi0_max.unwrap_or(args.y_max),
            n: args.ny,
            log: args.y_scale.resolve(false, args.y_linear).is_log(),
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
        mapper: args.steady.mapper(args.engine.precision())?,
        seeding: {
            super::refuse_unused(
                "ic_margin",
                args.ic_margin,
                args.seeding == SeedingArg::Orbits,
                "--seeding orbits",
                "it scales the box around the orbit seeds",
            )?;
            match args.seeding {
                SeedingArg::Orbits => Seeding::Orbits {
                    margin: args.ic_margin.unwrap_or(DEFAULT_IC_MARGIN),
                },
                SeedingArg::None => Seeding::None,
            }
        },
    };
    spec.validate()?;
    args.engine.validate()?;
    args.checkpoints.validate()?;
    Ok(spec)
}

/// The map the flags (or a sidecar's `recorded` settings) describe, checked, with the
/// cells this run (or shard) computes, within the run-size and memory limits: everything
/// before any file or engine is touched.
pub(crate) fn checked(
    args: &MapArgs,
    recorded: Option<MapSpec>,
    out: &Console,
) -> Result<(MapSpec, std::ops::Range<usize>)> {
    let spec = with_flags(&FLAGS, || {
        let spec = spec_of(args)?;
        super::rerun::recorded_or(spec, recorded, MapSpec::validate)
    })?;
    let shard = args.shard.unwrap_or(ShardId { index: 0, count: 1 });
    let cells = spec.shard_cells(shard.index, shard.count);
    let most = crate::ensemble::MAX_AXIS_POINTS;
    if cells.len().saturating_mul(spec.ics) > most {
        // The flag the user can change: the shard count if given, else the count that
        // pushed the run over.
        let (flag, value) = match args.shard {
            Some(s) => ("--shard", format!("{}/{}", s.index, s.count)),
            None if cells.len() <= most => ("--ics", spec.ics.to_string()),
            None => ("--nf", spec.f.n.to_string()),
        };
        return Err(QcarError::invalid(
            flag,
            value,
            format!(
                "a run of at most {most} members: {} cells x {} initial states here (fewer, \
                 or split the map into shards with --shard I/N)",
                cells.len(),
                spec.ics
            ),
        ));
    }
    out.check_memory(
        spec.host_bytes(cells.len() as u64),
        format!(
            "{} cells x {} initial states{}",
            cells.len(),
            spec.ics,
            if args.shard.is_some() {
                " in this shard"
            } else {
                ""
            }
        ),
    )?;
    Ok((spec, cells))
}

/// Runs `qcar map`; with the settings a sidecar `recorded` (`qcar rerun`) instead of the
/// flags' own.
pub fn map(args: &MapArgs, recorded: Option<MapSpec>, out: &Console) -> Result<()> {
    let (spec, cells) = checked(args, recorded, out)?;
    let shard = args.shard.unwrap_or(ShardId { index: 0, count: 1 });
    let mut files = MapFiles::new(
        &args.out,
        with_flags(&FLAGS, || args.plot.figures(&args.out, "map"))?,
    );
    super::check_prefix("--out", &args.out)?;
    if args.shard.is_some() {
        super::check_outputs([("--out", shard_path(&args.out, shard))])?;
    } else {
        super::check_outputs(files.all().into_iter().map(|p| ("--out", p)))?;
    }
    if let Some(path) = &args.folds {
        files.fold_curves = read_fold_curves(path).map_err(super::input_flag("--folds"))?;
    }
    let partial = match args.shard {
        Some(s) => shard_path(&args.out, s).with_extension("partial"),
        None => crate::output::partial::partial_dir(&args.out, "map"),
    };
    super::resume::check_resumable(&args.checkpoints, &partial, "map", &spec, cells.clone())?;
    let selected = args.engine.open(out)?;
    let backend = selected.backend.as_ref();
    let bar = StudyBar::new(out, (cells.len() * spec.ics) as u64);
    let start = std::time::Instant::now();
    let result = run_resumable(
        out,
        &args.checkpoints,
        &partial,
        "map",
        &spec,
        cells.clone(),
        chunk_items(cells.len(), spec.ics + SEED_SLOTS, spec.f.n),
        // Kept chunks are not run again: each chunk's phases count its own work.
        |_kept: &[Cell]| {},
        |chunk| {
            let label = super::progress::chunk_label("cells", &chunk, cells.len());
            run_map(backend, &spec, chunk, &ChunkProgress { bar: &bar, label })
        },
    )?;
    bar.finish();
    let seconds = start.elapsed().as_secs_f64();
    let seeds: usize = result.iter().map(|c| c.seeds).sum();
    out.say(format!(
        "{} cells x {} initial conditions{} ({}) in {seconds:.1} s on {}",
        cells.len(),
        spec.ics,
        match spec.seeding {
            Seeding::Orbits { .. } => format!(", plus {seeds} stable continuation orbits"),
            Seeding::None => String::new(),
        },
        match args.shard {
            Some(s) => format!(
                "shard {}/{} of {} cells",
                s.index,
                s.count,
                spec.cell_count()
            ),
            None => format!("{} x {}", spec.f.n, spec.y.n),
        },
        backend.describe()
    ));
    if args.shard.is_some() {
        let path = shard_path(&args.out, shard);
        write_shard(
            &path,
            "map",
            &spec,
            &backend.describe(),
            shard,
            cells,
            &result,
        )?;
        out.say(format!("wrote {}", path.display()));
        return Ok(());
    }
    report(&result, out);
    super::report_contact(
        out,
        &spec.vehicle,
        result.iter().map(|c| (c.f, c.max_contact_lost_fraction())),
    );
    let meta = provenance(
        Some(&spec.vehicle),
        Some(backend),
        Some(spec.mapper.converge.precision),
        args.ic.seed(),
    )
    .with_study(&spec);
    write_map(&files, &spec, &result, &meta)?;
    for f in files.all() {
        out.say(format!("wrote {}", f.display()));
    }
    Ok(())
}

/// Prints what a whole map found.
pub fn report(cells: &[Cell], out: &Console) {
    let (multi, unconverged, diverged) = summary(cells);
    super::flag_members(diverged as u64, unconverged as u64);
    out.say(format!(
        "{multi} of {} cells have coexisting attractors; {unconverged} members unconverged, {diverged} diverged",
        cells.len()
    ));
}
