//! `qcar basin`: basins of attraction in a plane of initial states.

use std::path::PathBuf;

use clap::Args;

use super::engine::{EngineArgs, StudyBar, provenance};
use super::flags::with_flags;
use super::study::{PlotArgs, SteadyArgs};
use super::{Console, VehicleArgs};
use crate::error::{QcarError, Result, number};
use crate::model::{Excitation, State};
use crate::output::basin::{BasinFiles, describe, write_basin};
use crate::output::shard::{ShardId, shard_path, write_shard};
use crate::studies::basin::{BasinSpec, Pixel, Plane, label_basin, run_basin};

fn parse_range(s: &str) -> std::result::Result<(f64, f64), String> {
    let (a, b) = s
        .split_once(',')
        .ok_or_else(|| format!("expected MIN,MAX, got `{s}`"))?;
    let a: f64 = a
        .trim()
        .parse()
        .map_err(|_| format!("`{a}` is not a number"))?;
    let b: f64 = b
        .trim()
        .parse()
        .map_err(|_| format!("`{b}` is not a number"))?;
    Ok((a, b))
}

fn parse_res(s: &str) -> std::result::Result<(usize, usize), String> {
    let (w, h) = s
        .split_once(['x', 'X'])
        .ok_or_else(|| format!("expected WxH, got `{s}`"))?;
    let w: usize = w
        .trim()
        .parse()
        .map_err(|_| format!("`{w}` is not a pixel count"))?;
    let h: usize = h
        .trim()
        .parse()
        .map_err(|_| format!("`{h}` is not a pixel count"))?;
    Ok((w, h))
}

/// Arguments of `qcar basin`.
#[derive(Debug, Args)]
pub struct BasinArgs {
    /// Forcing frequency, Hz.
    #[arg(long, value_parser = super::units::frequency, value_name = "HZ", default_value_t = 0.8)]
    pub f: f64,
    /// Ground amplitude, m.
    #[arg(long, value_parser = super::units::length, value_name = "M", default_value_t = 1.0)]
    pub phi0: f64,
    /// Plane of initial states: x1:v1, x2:v2 or x1:x2.
    #[arg(long, value_name = "PLANE", default_value = "x1:v1")]
    pub plane: Plane,
    /// Smallest horizontal coordinate (SI units of the plane's first coordinate).
    #[arg(long, value_name = "X", default_value_t = -30.0, allow_hyphen_values = true)]
    pub x_min: f64,
    /// Largest horizontal coordinate.
    #[arg(
        long,
        value_name = "X",
        default_value_t = 30.0,
        allow_hyphen_values = true
    )]
    pub x_max: f64,
    /// Smallest vertical coordinate (SI units of the plane's second coordinate).
    #[arg(long, value_name = "Y", default_value_t = -150.0, allow_hyphen_values = true)]
    pub y_min: f64,
    /// Largest vertical coordinate.
    #[arg(
        long,
        value_name = "Y",
        default_value_t = 150.0,
        allow_hyphen_values = true
    )]
    pub y_max: f64,
    /// Old spelling of --x-min MIN --x-max MAX.
    #[arg(long, value_name = "MIN,MAX", value_parser = parse_range, hide = true, allow_hyphen_values = true, conflicts_with_all = ["x_min", "x_max"])]
    pub x_range: Option<(f64, f64)>,
    /// Old spelling of --y-min MIN --y-max MAX.
    #[arg(long, value_name = "MIN,MAX", value_parser = parse_range, hide = true, allow_hyphen_values = true, conflicts_with_all = ["y_min", "y_max"])]
    pub y_range: Option<(f64, f64)>,
    /// Resolution WxH in pixels.
    #[arg(long, value_name = "WxH", value_parser = parse_res, default_value = "200x200")]
    pub res: (usize, usize),
    /// The full initial state x1,v1,x2,v2 whose two plane coordinates are replaced by the
    /// pixel's (m, m/s).
    #[arg(long, value_name = "X1,V1,X2,V2", value_parser = super::parse_state, default_value = "0,0,0,0", allow_hyphen_values = true)]
    pub fixed: State,
    /// Run only shard I of N (0-based) and write a shard file for `qcar merge` (which
    /// draws the plot).
    #[arg(long, value_name = "I/N", conflicts_with = "plot")]
    pub shard: Option<ShardId>,
    #[command(flatten)]
    pub checkpoints: super::resume::ResumeArgs,
    /// Output prefix (several files; `DIR/` puts them in DIR under the command's name):
    /// <prefix>_pixels.csv, <prefix>_attractors.csv and the raster <prefix>.png (or the shard file
    /// <prefix>.shard-I-of-N.json).
    #[arg(long, value_name = "PREFIX", default_value = "basin")]
    pub out: PathBuf,
    #[command(flatten)]
    pub plot: PlotArgs,
    #[command(flatten)]
    pub steady: SteadyArgs,
    #[command(flatten)]
    pub engine: EngineArgs,
    #[command(flatten)]
    pub vehicle: VehicleArgs,
}

pub(super) const FLAGS: [(&str, &str); 10] = [
    ("f", "--f"),
    ("member.f", "--f"),
    ("phi0", "--phi0"),
    ("x_min", "--x-min"),
    ("x_max", "--x-max"),
    ("y_min", "--y-min"),
    ("y_max", "--y-max"),
    ("res", "--res"),
    ("fixed", "--fixed"),
    ("shard", "--shard"),
];

/// The basin specification of the arguments, checked.
fn spec_of(args: &BasinArgs) -> Result<BasinSpec> {
    let spec = BasinSpec {
        vehicle: args.vehicle.resolve()?,
        excitation: Excitation {
            phi0: args.phi0,
            f: args.f,
        },
        plane: args.plane,
        x_range: args.x_range.unwrap_or((args.x_min, args.x_max)),
        y_range: args.y_range.unwrap_or((args.y_min, args.y_max)),
        res: args.res,
        fixed: args.fixed,
        mapper: args.steady.mapper(args.engine.precision())?,
    };
    spec.validate()?;
    args.engine.validate()?;
    args.checkpoints.validate()?;
    Ok(spec)
}

/// The basin the flags (or a sidecar's `recorded` settings) describe, checked, with the
/// pixels this run (or shard) computes, within the memory: everything before any file or
/// engine is touched.
pub(crate) fn checked(
    args: &BasinArgs,
    recorded: Option<BasinSpec>,
    out: &Console,
) -> Result<(BasinSpec, std::ops::Range<usize>)> {
    let spec = with_flags(&FLAGS, || {
        let spec = spec_of(args)?;
        super::rerun::recorded_or(spec, recorded, BasinSpec::validate)
    })?;
    let shard = args.shard.unwrap_or(ShardId { index: 0, count: 1 });
    let pixels = spec.shard_pixels(shard.index, shard.count);
    if pixels.is_empty() {
        return Err(QcarError::invalid(
            "--shard",
            format!("{}/{}", shard.index, shard.count),
            format!("a shard with pixels: {} pixels in all", spec.pixel_count()),
        ));
    }
    out.check_memory(
        spec.host_bytes(pixels.len() as u64),
        format!(
            "{} pixels{}",
            pixels.len(),
            if args.shard.is_some() {
                " in this shard"
            } else {
                ""
            }
        ),
    )?;
    Ok((spec, pixels))
}

/// Runs `qcar basin`; with the settings a sidecar `recorded` (`qcar rerun`) instead of the
/// flags' own.
pub fn basin(args: &BasinArgs, recorded: Option<BasinSpec>, out: &Console) -> Result<()> {
    let (spec, pixels) = checked(args, recorded, out)?;
    let shard = args.shard.unwrap_or(ShardId { index: 0, count: 1 });
    let figures = with_flags(&FLAGS, || args.plot.figures(&args.out, "basin"))?;
    let files = BasinFiles::new(&args.out, figures.map(|f| f.path("")));
    super::check_prefix("--out", &args.out)?;
    if args.shard.is_some() {
        super::check_outputs([("--out", shard_path(&args.out, shard))])?;
    } else {
        super::check_outputs(files.all().into_iter().map(|p| ("--out", p)))?;
    }
    let partial = match args.shard {
        Some(s) => shard_path(&args.out, s).with_extension("partial"),
        None => crate::output::partial::partial_dir(&args.out, "basin"),
    };
    super::resume::check_resumable(&args.checkpoints, &partial, "basin", &spec, pixels.clone())?;
    let selected = args.engine.open(out)?;
    let backend = selected.backend.as_ref();
    let bar = StudyBar::new(out, pixels.len() as u64);
    let start = std::time::Instant::now();
    let result = super::resume::run_resumable(
        out,
        &args.checkpoints,
        &partial,
        "basin",
        &spec,
        pixels.clone(),
        crate::studies::checkpoint::chunk_items(pixels.len(), 1, 1),
        // Kept chunks are not run again: each chunk's phases count its own work.
        |_kept: &[Pixel]| {},
        |chunk| {
            let label = super::progress::chunk_label("pixels", &chunk, pixels.len());
            let progress = super::progress::ChunkProgress { bar: &bar, label };
            run_basin(backend, &spec, chunk, &progress)
        },
    )?;
    bar.finish();
    out.say(format!(
        "{} pixels at f = {} Hz, phi0 = {} m in {:.1} s on {}",
        pixels.len(),
        number(spec.excitation.f),
        number(spec.excitation.phi0),
        start.elapsed().as_secs_f64(),
        backend.describe()
    ));
    if args.shard.is_some() {
        let path = shard_path(&args.out, shard);
        write_shard(
            &path,
            "basin",
            &spec,
            &backend.describe(),
            shard,
            pixels,
            &result,
        )?;
        out.say(format!("wrote {}", path.display()));
        return Ok(());
    }
    super::flag_kinds(result.iter().map(|p| p.kind));
    super::report_contact(
        out,
        &spec.vehicle,
        result.iter().map(|p| {
            (
                spec.excitation.f,
                p.contact_lost_fraction.unwrap_or(f64::NAN),
            )
        }),
    );
    let basin = label_basin(&spec, result);
    let meta = provenance(
        Some(&spec.vehicle),
        Some(backend),
        Some(spec.mapper.converge.precision),
        None,
    )
    .with_study(&spec);
    write_basin(&files, &spec, &basin, &meta)?;
    for a in &basin.attractors {
        out.say(format!("attractor {}", describe(a)));
    }
    for f in files.all() {
        out.say(format!("wrote {}", f.display()));
    }
    Ok(())
}
