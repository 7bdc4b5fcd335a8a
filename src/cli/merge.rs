//! `qcar merge`: combines the shard files of a map or basin into the outputs of a whole run.

use std::path::PathBuf;

use clap::Args;

use crate::error::{QcarError, Result};
use crate::output::basin::{BasinFiles, describe, write_basin};
use crate::output::map::{MapFiles, write_map};
use crate::studies::basin::{BasinSpec, Pixel};
use crate::studies::map::{Cell, MapSpec};
use crate::studies::shard::{merge_shards, shard_study};

/// Arguments of `qcar merge`.
#[derive(Debug, Args)]
pub struct MergeArgs {
    /// Shard files (all N of one study, any order).
    #[arg(required = true, value_name = "SHARD.json")]
    pub shards: Vec<PathBuf>,
    /// Output prefix (default: `map` or `basin`).
    #[arg(long, value_name = "PREFIX")]
    pub out: Option<PathBuf>,
}

fn spec_err(e: serde_json::Error) -> QcarError {
    QcarError::Config {
        source_name: "shard specification".into(),
        message: e.to_string(),
    }
}

/// Runs `qcar merge`.
pub fn merge(args: &MergeArgs) -> Result<()> {
    let study = shard_study(&args.shards[0])?;
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from(study.clone()));
    match study.as_str() {
        "map" => {
            let (spec, engines, cells) = merge_shards::<Cell>(&args.shards, "map")?;
            let spec: MapSpec = serde_json::from_value(spec).map_err(spec_err)?;
            println!(
                "merged {} shards, {} cells ({engines})",
                args.shards.len(),
                cells.len()
            );
            super::map::report(&cells);
            let files = MapFiles::new(&out);
            write_map(&files, &spec, &cells)?;
            for f in files.all() {
                println!("wrote {}", f.display());
            }
        }
        "basin" => {
            let (spec, engines, pixels) = merge_shards::<Pixel>(&args.shards, "basin")?;
            let spec: BasinSpec = serde_json::from_value(spec).map_err(spec_err)?;
            println!(
                "merged {} shards, {} pixels ({engines})",
                args.shards.len(),
                pixels.len()
            );
            let files = BasinFiles::new(&out);
            for a in write_basin(&files, &spec, &pixels)? {
                println!("attractor {}", describe(&a));
            }
            for f in files.all() {
                println!("wrote {}", f.display());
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
