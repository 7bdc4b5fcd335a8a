//! `qcar basin`: basins of attraction in a plane of initial states.

use std::path::PathBuf;

use clap::Args;

use super::VehicleArgs;
use super::engine::EngineArgs;
use super::study::{SteadyArgs, StudyBar};
use crate::error::{QcarError, Result};
use crate::model::{Excitation, State};
use crate::output::basin::{BasinFiles, describe, write_basin};
use crate::studies::basin::{BasinSpec, Plane, run_basin};
use crate::studies::shard::{ShardId, shard_path, write_shard};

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
    #[arg(long, value_name = "HZ", default_value_t = 0.8)]
    pub f: f64,
    /// Ground amplitude, m.
    #[arg(long, value_name = "M", default_value_t = 1.0)]
    pub phi0: f64,
    /// Plane of initial states: x1:v1, x2:v2 or x1:x2.
    #[arg(long, value_name = "PLANE", default_value = "x1:v1")]
    pub plane: Plane,
    /// Range of the horizontal coordinate MIN,MAX (SI).
    #[arg(long, value_name = "MIN,MAX", value_parser = parse_range, default_value = "-30,30")]
    pub x_range: (f64, f64),
    /// Range of the vertical coordinate MIN,MAX (SI).
    #[arg(long, value_name = "MIN,MAX", value_parser = parse_range, default_value = "-150,150")]
    pub y_range: (f64, f64),
    /// Resolution WxH in pixels.
    #[arg(long, value_name = "WxH", value_parser = parse_res, default_value = "200x200")]
    pub res: (usize, usize),
    /// The full initial state x1,v1,x2,v2 whose two plane coordinates are replaced by the
    /// pixel's (m, m/s).
    #[arg(long, value_name = "X1,V1,X2,V2", value_parser = super::parse_state, default_value = "0,0,0,0")]
    pub fixed: State,
    /// Run only shard I of N (0-based) and write a shard file for `qcar merge`.
    #[arg(long, value_name = "I/N")]
    pub shard: Option<ShardId>,
    /// Output prefix: <prefix>_pixels.csv, <prefix>_attractors.csv, <prefix>.png (or the
    /// shard file <prefix>.shard-I-of-N.json).
    #[arg(long, value_name = "PREFIX", default_value = "basin")]
    pub out: PathBuf,
    #[command(flatten)]
    pub steady: SteadyArgs,
    #[command(flatten)]
    pub engine: EngineArgs,
    #[command(flatten)]
    pub vehicle: VehicleArgs,
}

/// Runs `qcar basin`.
pub fn basin(args: &BasinArgs) -> Result<()> {
    let spec = BasinSpec {
        vehicle: args.vehicle.resolve()?,
        excitation: Excitation {
            phi0: args.phi0,
            f: args.f,
        },
        plane: args.plane,
        x_range: args.x_range,
        y_range: args.y_range,
        res: args.res,
        fixed: args.fixed,
        converge: args.steady.options(args.engine.precision.into())?,
        matching: Default::default(),
    };
    spec.validate()?;
    let shard = args.shard.unwrap_or(ShardId { index: 0, count: 1 });
    let pixels = spec.shard_pixels(shard.index, shard.count);
    if pixels.is_empty() {
        return Err(QcarError::invalid(
            "shard",
            format!("{}/{}", shard.index, shard.count),
            format!("a shard with pixels: {} pixels in all", spec.pixel_count()),
        ));
    }
    let selected = args.engine.open()?;
    let bar = StudyBar::new(pixels.len() as u64);
    let start = std::time::Instant::now();
    let result = run_basin(selected.backend.as_ref(), &spec, pixels.clone(), &bar)?;
    bar.finish();
    println!(
        "{} pixels at f = {} Hz, phi0 = {} m in {:.1} s on {}",
        pixels.len(),
        spec.excitation.f,
        spec.excitation.phi0,
        start.elapsed().as_secs_f64(),
        selected.backend.describe()
    );
    if args.shard.is_some() {
        let path = shard_path(&args.out, shard);
        write_shard(
            &path,
            "basin",
            &spec,
            &selected.backend.describe(),
            shard,
            pixels,
            &result,
        )?;
        println!("wrote {}", path.display());
        return Ok(());
    }
    let files = BasinFiles::new(&args.out);
    let attractors = write_basin(&files, &spec, &result)?;
    for a in &attractors {
        println!("attractor {}", describe(a));
    }
    for f in files.all() {
        println!("wrote {}", f.display());
    }
    Ok(())
}
