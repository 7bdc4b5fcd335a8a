//! Checkpoints of a long study in `PREFIX.partial/`: a manifest with the study's
//! specification and chunk size, and one file per finished chunk (in the shard format,
//! with its checksums). The files are written at once, not held back with the run's
//! results, so that an interrupted or failed run keeps them; a successful one removes the
//! folder.

use std::ops::Range;
use std::path::{Path, PathBuf};

use serde::Serialize;
use serde::de::DeserializeOwned;

use super::shard::{ShardId, read_shard, shard_text};
use super::target::{remove_on_success, write_now};
use crate::error::{QcarError, Result};
use crate::studies::checkpoint::Checkpoint;

/// The manifest's name in the folder.
const MANIFEST: &str = "manifest.json";

/// The manifest: what the kept chunks are chunks of.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
struct Manifest {
    study: String,
    spec: serde_json::Value,
    /// The run's items (a shard's range).
    start: usize,
    end: usize,
    per_chunk: usize,
}

impl Manifest {
    fn new<S: Serialize>(
        study: &str,
        spec: &S,
        items: Range<usize>,
        per_chunk: usize,
    ) -> Result<Self> {
        Ok(Manifest {
            study: study.to_string(),
            spec: serde_json::to_value(spec).map_err(|e| QcarError::Internal(e.to_string()))?,
            start: items.start,
            end: items.end,
            per_chunk,
        })
    }
}

/// How the user asked for the folder: the flags to name in refusals.
#[derive(Debug, Clone, Copy)]
pub struct Opening<'a> {
    /// Go on from a kept folder (else a kept folder is refused).
    pub resume: bool,
    /// The flag that named the output (the folder's prefix).
    pub out_flag: &'a str,
    /// The flag that asks to resume.
    pub resume_flag: &'a str,
    /// The chunk size the user gave, with its flag (`None`: the default, or a resume's
    /// kept size): a resume with another size is refused.
    pub per_chunk: Option<(&'a str, usize)>,
}

/// What [`Partial::inspect`] found at the folder.
enum Found {
    /// Nothing to go on from: a fresh start (`idle`: in a folder that holds no work).
    Fresh { idle: bool },
    /// The manifest of the interrupted run to go on from.
    Kept(Manifest),
}

/// The checkpoint folder of one run.
pub struct Partial {
    dir: PathBuf,
    manifest: Manifest,
    /// The manifest, open and locked while this run lives: another run sees the folder in
    /// use (the lock goes with the process, even after SIGKILL).
    lock: Option<std::fs::File>,
}

/// The file at `path` (the manifest, or a temporary file) opened and locked (`None` where
/// it cannot be: a file system without locks only loses the detection of a live run).
fn lock_file(path: &Path) -> Option<std::fs::File> {
    let file = std::fs::File::open(path).ok()?;
    file.try_lock().ok()?;
    Some(file)
}

/// Whether a running qcar holds the manifest at `path` (its run uses the folder).
fn held(path: &Path) -> bool {
    std::fs::File::open(path)
        .is_ok_and(|f| matches!(f.try_lock(), Err(std::fs::TryLockError::WouldBlock)))
}

/// True if `dir` is a folder qcar made that holds no finished chunk and no running qcar
/// uses: nothing in it but (at most) a readable qcar manifest and qcar's temporary files
/// of an unfinished write, none of them locked. Anything else in it (a chunk, a file of
/// the user's) keeps it from being reused.
fn holds_no_work(dir: &Path) -> bool {
    let is_dir = std::fs::symlink_metadata(dir).is_ok_and(|m| m.is_dir());
    let Ok(entries) = std::fs::read_dir(dir) else {
        return false;
    };
    is_dir
        && entries.flatten().all(|e| {
            let name = e.file_name();
            let name = name.to_string_lossy();
            let is_file = e.file_type().is_ok_and(|t| t.is_file());
            let manifest = || {
                std::fs::read_to_string(e.path())
                    .ok()
                    .and_then(|t| serde_json::from_str::<Manifest>(&t).ok())
                    .is_some()
            };
            let temporary = name.starts_with(super::target::TEMP_PREFIX)
                && name.ends_with(super::target::TEMP_SUFFIX);
            // (Locked and released at once: only a test that no one holds it.)
            let unheld = || lock_file(&e.path()).is_some();
            is_file && (temporary || (name == MANIFEST && manifest())) && unheld()
        })
}

/// `PREFIX.partial/` for the output prefix (or shard file stem) `prefix`.
pub fn partial_dir(prefix: &Path, fallback: &str) -> PathBuf {
    super::prefixed(prefix, fallback, ".partial")
}

fn refused(origin: &str, dir: &Path, reason: impl Into<String>) -> QcarError {
    QcarError::Output {
        origin: origin.to_string(),
        path: dir.to_path_buf(),
        reason: reason.into(),
    }
}

impl Partial {
    /// Checks, before any work, that [`Partial::open`] with these arguments would open:
    /// the refusals of a kept folder without a resume, of a resume with other flags, of a
    /// folder a running qcar uses. Creates nothing.
    pub fn check<S: Serialize>(
        dir: &Path,
        study: &str,
        spec: &S,
        items: Range<usize>,
        opening: Opening<'_>,
    ) -> Result<()> {
        let manifest = Manifest::new(study, spec, items, 0)?;
        Self::inspect(dir, &manifest, opening).map(|_| ())
    }

    /// Whether `dir` holds checkpoints to go on from (refusing what must be refused).
    fn inspect(dir: &Path, manifest: &Manifest, opening: Opening<'_>) -> Result<Found> {
        let manifest_path = dir.join(MANIFEST);
        // A folder of a run stopped before it kept its first chunk (killed between
        // creating the folder and its first chunk) holds no work: it starts afresh.
        let idle = holds_no_work(dir);
        let exists = std::fs::symlink_metadata(dir).is_ok() && !idle;
        if !exists {
            return Ok(Found::Fresh { idle });
        }
        if held(&manifest_path) {
            return Err(refused(
                opening.out_flag,
                dir,
                "a running qcar keeps its checkpoints there: wait for it to end, or write \
                 elsewhere",
            ));
        }
        if !opening.resume {
            return Err(refused(
                opening.out_flag,
                dir,
                format!(
                    "it holds the finished chunks of an interrupted run: add {} to go on from \
                     them, or remove it to start over",
                    opening.resume_flag
                ),
            ));
        }
        let kept: Manifest = std::fs::read_to_string(&manifest_path)
            .ok()
            .and_then(|t| serde_json::from_str(&t).ok())
            .ok_or_else(|| {
                refused(
                    opening.resume_flag,
                    dir,
                    "it has no readable manifest.json: not a qcar checkpoint folder",
                )
            })?;
        if kept.study != manifest.study
            || kept.spec != manifest.spec
            || (kept.start, kept.end) != (manifest.start, manifest.end)
        {
            return Err(refused(
                opening.resume_flag,
                dir,
                format!(
                    "it holds the checkpoints of another {} (its specification or range \
                     differs from these flags'): resume with the flags of that run, or \
                     remove the folder to start over",
                    kept.study
                ),
            ));
        }
        if let Some((flag, n)) = opening.per_chunk
            && n != kept.per_chunk
        {
            return Err(refused(
                flag,
                dir,
                format!(
                    "its chunks are of {} items, not {n}: resume with {flag} {} or without it",
                    kept.per_chunk, kept.per_chunk
                ),
            ));
        }
        Ok(Found::Kept(kept))
    }

    /// Opens the checkpoints of a run of `study` with `spec` over `items` in chunks of
    /// `per_chunk` items: with `opening.resume`, those an interrupted run with the same
    /// specification kept in `dir` (a different one is refused; none there is a fresh
    /// start); without, a fresh folder (an existing one is refused, not thrown away).
    /// Returns it and the number of chunks already kept.
    pub fn open<S: Serialize>(
        dir: &Path,
        study: &str,
        spec: &S,
        items: Range<usize>,
        per_chunk: usize,
        opening: Opening<'_>,
    ) -> Result<(Partial, usize)> {
        let manifest = Manifest::new(study, spec, items, per_chunk)?;
        let manifest_path = dir.join(MANIFEST);
        let idle = match Self::inspect(dir, &manifest, opening)? {
            Found::Kept(kept) => {
                let partial = Partial {
                    dir: dir.to_path_buf(),
                    manifest: kept,
                    lock: lock_file(&manifest_path),
                };
                let count = partial.kept_count();
                return Ok((partial, count));
            }
            Found::Fresh { idle } => idle,
        };
        if !idle {
            std::fs::create_dir(dir).map_err(|source| QcarError::Io {
                path: dir.to_path_buf(),
                source,
            })?;
        }
        let text = serde_json::to_string_pretty(&manifest)
            .map_err(|e| QcarError::Internal(e.to_string()))?;
        write_now(&manifest_path, format!("{text}\n").as_bytes())?;
        Ok((
            Partial {
                dir: dir.to_path_buf(),
                manifest,
                lock: lock_file(&manifest_path),
            },
            0,
        ))
    }

    /// The folder.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// Items per chunk (the manifest's, on a resume).
    pub fn per_chunk(&self) -> usize {
        self.manifest.per_chunk
    }

    /// Chunks kept so far.
    pub fn kept_count(&self) -> usize {
        std::fs::read_dir(&self.dir)
            .map(|entries| {
                entries
                    .flatten()
                    .filter(|e| e.file_name().to_string_lossy().starts_with("chunk-"))
                    .count()
            })
            .unwrap_or(0)
    }

    /// Chunks of the whole run.
    pub fn chunk_count(&self) -> usize {
        crate::studies::checkpoint::chunks(self.manifest.start..self.manifest.end, self.per_chunk())
            .len()
    }

    /// Removes the folder once the run has succeeded.
    pub fn finish(self) {
        // (Closed first: some systems remove no folder with an open file in it.)
        drop(self.lock);
        remove_on_success(&self.dir);
    }

    /// Removes the folder of a run that failed before it kept any chunk.
    pub fn discard(self) {
        drop(self.lock);
        let _ = std::fs::remove_dir_all(&self.dir);
    }

    fn chunk_path(&self, range: &Range<usize>) -> PathBuf {
        self.dir
            .join(format!("chunk-{}-{}.json", range.start, range.end))
    }
}

impl<T: Serialize + DeserializeOwned> Checkpoint<T> for Partial {
    fn load(&self, range: &Range<usize>) -> Result<Option<Vec<T>>> {
        let path = self.chunk_path(range);
        if !path.exists() {
            return Ok(None);
        }
        let file = read_shard::<T>(&path, &self.manifest.study)?;
        if file.spec != self.manifest.spec || (file.start, file.end) != (range.start, range.end) {
            return Err(QcarError::Shard {
                path,
                message: "a checkpoint of another run or range: remove the folder to start over"
                    .into(),
            });
        }
        Ok(Some(file.items))
    }

    fn keep(&self, range: &Range<usize>, items: &[T]) -> Result<()> {
        let path = self.chunk_path(range);
        let index = range.start / self.per_chunk().max(1);
        let text = shard_text(
            &path,
            &self.manifest.study,
            &self.manifest.spec,
            "checkpoint",
            ShardId {
                index,
                count: self.chunk_count().max(index + 1),
            },
            range.clone(),
            items,
        )?;
        write_now(&path, text.as_bytes())
    }
}
