//! `qcar merge`: combines the shard files of a map or basin into the outputs of a whole run.

use std::path::PathBuf;

use clap::Args;

use super::Console;
use super::engine::provenance;
use super::flags::with_flags;
use super::study::PlotArgs;
use crate::error::{QcarError, Result};
use crate::output::basin::{BasinFiles, describe, write_basin};
use crate::output::map::{MapFiles, write_map};
use crate::output::shard::{merge_shards, shard_bytes, shard_study};
use crate::studies::basin::{BasinSpec, Pixel, label_basin};
use crate::studies::map::{Cell, MapSpec};

/// Arguments of `qcar merge`.
#[derive(Debug, Args)]
pub struct MergeArgs {
    /// Shard files (all N of one study, any order).
    #[arg(required = true, value_name = "SHARD.json")]
    pub shards: Vec<PathBuf>,
    /// Output prefix (several files, as the study writes them; default: `map` or `basin`).
    #[arg(long, value_name = "PREFIX")]
    pub out: Option<PathBuf>,
    #[command(flatten)]
    pub plot: PlotArgs,
}

fn spec_err(e: serde_json::Error) -> QcarError {
    QcarError::Config {
        source_name: "shard specification".into(),
        message: e.to_string(),
    }
}

const FLAGS: [(&str, &str); 1] = [("shards", "SHARD.json")];

/// Host bytes the merge takes per byte of shard file (see `merge_files`).
const MEMORY_PER_SHARD_BYTE: u64 = 3;

/// Runs `qcar merge`.
pub fn merge(args: &MergeArgs, out: &Console) -> Result<()> {
    with_flags(&FLAGS, || merge_files(args, out))
}

fn merge_files(args: &MergeArgs, out: &Console) -> Result<()> {
    // The plot's format is checked before any shard is read.
    if let Some(path) = &args.plot.plot {
        crate::output::plot::Figures::new(path)?;
    }
    // A shard's text, its parsed items and the merged tables are in memory at once: about
    // three times the files' size (an estimate that errs high, as the others do).
    let bytes = shard_bytes(&args.shards);
    out.check_memory(
        bytes.saturating_mul(MEMORY_PER_SHARD_BYTE),
        format!(
            "{} shard files of {} x {MEMORY_PER_SHARD_BYTE}",
            args.shards.len(),
            crate::error::bytes(bytes)
        ),
    )?;
    let study = shard_study(&args.shards[0])?;
    let prefix = args
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from(study.clone()));
    super::check_prefix("--out", &prefix)?;
    let figures = args.plot.figures(&prefix, &study)?;
    match study.as_str() {
        "map" => {
            let files = MapFiles::new(&prefix, figures);
            super::check_outputs(files.all().into_iter().map(|p| ("--out", p)))?;
            let (spec, engines, cells) = merge_shards::<Cell>(&args.shards, "map")?;
            let spec: MapSpec = serde_json::from_value(spec).map_err(spec_err)?;
            out.say(format!(
                "merged {} shards, {} cells ({engines})",
                args.shards.len(),
                cells.len()
            ));
            super::map::report(&cells, out);
            let mut meta = provenance(
                Some(&spec.vehicle),
                None,
                Some(spec.mapper.converge.precision),
                match spec.ic_mode {
                    crate::studies::IcMode::Random { seed } => Some(seed),
                    crate::studies::IcMode::Lattice => None,
                },
            )
            .with_study(&spec);
            meta.backend = Some(engines);
            write_map(&files, &spec, &cells, &meta)?;
            for f in files.all() {
                out.say(format!("wrote {}", f.display()));
            }
        }
        "basin" => {
            let files = BasinFiles::new(&prefix, figures.map(|f| f.path("")));
            super::check_outputs(files.all().into_iter().map(|p| ("--out", p)))?;
            let (spec, engines, pixels) = merge_shards::<Pixel>(&args.shards, "basin")?;
            let spec: BasinSpec = serde_json::from_value(spec).map_err(spec_err)?;
            out.say(format!(
                "merged {} shards, {} pixels ({engines})",
                args.shards.len(),
                pixels.len()
            ));
            super::flag_kinds(pixels.iter().map(|p| p.kind));
            let basin = label_basin(&spec, pixels);
            let mut meta = provenance(
                Some(&spec.vehicle),
                None,
                Some(spec.mapper.converge.precision),
                None,
            )
            .with_study(&spec);
            meta.backend = Some(engines);
            write_basin(&files, &spec, &basin, &meta)?;
            for a in &basin.attractors {
                out.say(format!("attractor {}", describe(a)));
            }
            for f in files.all() {
                out.say(format!("wrote {}", f.display()));
            }
        }
        other => {
            return Err(QcarError::Shard {
                path: args.shards[0].clone(),
                message: format!("unknown study `{other}`"),
            });
        }
    }
    Ok(())
}
