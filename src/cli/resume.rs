//! `--resume` and `--checkpoint-every`: long studies (map, basin, sweep) keep each finished chunk
//! in `PREFIX.partial/`; an interrupted or failed run keeps the folder and says how to go
//! on; `--resume` goes on from it, with a result identical to an uninterrupted run's.

use std::ops::Range;
use std::path::Path;

use clap::Args;
use serde::Serialize;
use serde::de::DeserializeOwned;

use super::Console;
use crate::error::{QcarError, Result};
use crate::output::partial::{Opening, Partial};
use crate::studies::checkpoint::run_chunked;

/// Checkpoint options of the long studies.
#[derive(Debug, Clone, Args)]
pub struct ResumeArgs {
    /// Go on from the chunks an interrupted run with the same flags kept in
    /// PREFIX.partial/ (a run with other flags is refused; without a folder it starts
    /// afresh). The result is the same, byte for byte, as an uninterrupted run's.
    #[arg(long)]
    pub resume: bool,
    /// Items (map cells, basin pixels, sweep amplitudes) per checkpoint: a chunk is kept
    /// in PREFIX.partial/ as it finishes (default: a twentieth of the run, at least 65536
    /// members a chunk for maps and basins, 4096 for sweeps).
    #[arg(long, value_name = "N")]
    pub checkpoint_every: Option<usize>,
}

impl ResumeArgs {
    /// Checks `--checkpoint-every` before any work.
    pub fn validate(&self) -> Result<()> {
        match self.checkpoint_every {
            Some(0) => Err(QcarError::invalid(
                "--checkpoint-every",
                0,
                ">= 1 (items per checkpoint)",
            )),
            _ => Ok(()),
        }
    }
}

/// The command line as typed, with `--resume` added: what to run to go on.
fn resume_command() -> String {
    let mut words: Vec<String> = std::env::args_os()
        .map(|a| {
            let a = a.to_string_lossy().into_owned();
            let plain = !a.is_empty()
                && a.chars()
                    .all(|c| c.is_ascii_alphanumeric() || "-_./=,:+@%".contains(c));
            if plain {
                a
            } else {
                format!("'{}'", a.replace('\'', r"'\''"))
            }
        })
        .collect();
    if !words.iter().any(|w| w == "--resume") {
        words.push("--resume".into());
    }
    words.join(" ")
}

/// The checkpoint folder of a study that finished (and its chunk count): removed when the
/// run's files are published, kept when that fails.
static FINISHED: std::sync::Mutex<Option<(std::path::PathBuf, usize)>> =
    std::sync::Mutex::new(None);

/// After a failed run: says how to go on when a study had finished all its chunks but its
/// results could not be written (a full disk), so the folder kept them.
pub fn note_kept_work(out: &Console) {
    let finished = FINISHED.lock().ok().and_then(|mut f| f.take());
    if let Some((dir, count)) = finished
        && dir.is_dir()
    {
        out.note(format!(
            "{} keeps all {count} finished chunks; to write the results without running them \
             again: {}",
            dir.display(),
            resume_command()
        ));
    }
}

/// Checks before the engine opens what [`run_resumable`] with these arguments would
/// refuse about the checkpoint folder `dir` (and `args` themselves).
pub fn check_resumable<S: Serialize>(
    args: &ResumeArgs,
    dir: &Path,
    study: &str,
    spec: &S,
    items: Range<usize>,
) -> Result<()> {
    args.validate()?;
    Partial::check(dir, study, spec, items, args.opening())
}

impl ResumeArgs {
    /// How the user asked for the checkpoint folder.
    fn opening(&self) -> Opening<'static> {
        Opening {
            resume: self.resume,
            out_flag: "--out",
            resume_flag: "--resume",
            per_chunk: self.checkpoint_every.map(|n| ("--checkpoint-every", n)),
        }
    }
}

/// Runs the items `items` of `study` (specification `spec`) in checkpointed chunks in
/// `dir`: `reused` is told of each kept chunk's items, `run` runs the others. On success
/// the folder is removed (with the run's results published); on failure it is kept and a
/// note says how to go on.
#[allow(clippy::too_many_arguments)]
pub fn run_resumable<T: Serialize + DeserializeOwned, S: Serialize>(
    out: &Console,
    args: &ResumeArgs,
    dir: &Path,
    study: &str,
    spec: &S,
    items: Range<usize>,
    default_per_chunk: usize,
    reused: impl FnMut(&[T]),
    run: impl FnMut(Range<usize>) -> Result<Vec<T>>,
) -> Result<Vec<T>> {
    args.validate()?;
    let per_chunk = args.checkpoint_every.unwrap_or(default_per_chunk);
    let (partial, kept) =
        Partial::open(dir, study, spec, items.clone(), per_chunk, args.opening())?;
    if kept > 0 {
        out.note(format!(
            "resuming: {kept} of {} chunks were kept in {}",
            partial.chunk_count(),
            dir.display()
        ));
    }
    let mut reused = reused;
    let result = run_chunked(
        items,
        partial.per_chunk(),
        &partial,
        |kept: &[T]| reused(kept),
        run,
    );
    match result {
        Ok(items) => {
            if let Ok(mut finished) = FINISHED.lock() {
                *finished = Some((dir.to_path_buf(), partial.chunk_count()));
            }
            partial.finish();
            Ok(items)
        }
        Err(e) if partial.kept_count() == 0 => {
            // Nothing finished to go on from: no folder to clean up after.
            partial.discard();
            Err(e)
        }
        Err(e) => {
            out.note(format!(
                "{} keeps {} of {} finished chunks; to go on: {}",
                dir.display(),
                partial.kept_count(),
                partial.chunk_count(),
                resume_command()
            ));
            Err(e)
        }
    }
}
