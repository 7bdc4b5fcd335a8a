//! Scale-out: a map or basin runs as N shards (one per job of a cluster scheduler, a
//! Slurm job array say), each writing a shard file; `qcar merge` checks that the shards
//! belong together and cover the study exactly once, and writes the same outputs as a
//! whole run. Shard files are JSON; numbers are written in shortest round-trip form, so
//! merging reproduces every value bit for bit.

use std::path::{Path, PathBuf};

use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};

use crate::error::{QcarError, Result};

/// `I/N`: shard `I` (0-based) of `N`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct ShardId {
    /// 0-based index.
    pub index: usize,
    /// Number of shards.
    pub count: usize,
}

impl std::str::FromStr for ShardId {
    type Err = String;

    fn from_str(s: &str) -> std::result::Result<Self, String> {
        let (i, n) = s
            .split_once('/')
            .ok_or_else(|| format!("expected I/N (0-based I < N), got `{s}`"))?;
        let index: usize = i
            .trim()
            .parse()
            .map_err(|_| format!("`{i}` is not a shard index"))?;
        let count: usize = n
            .trim()
            .parse()
            .map_err(|_| format!("`{n}` is not a shard count"))?;
        if count == 0 || index >= count {
            return Err(format!("shard {index}/{count}: need N >= 1 and 0 <= I < N"));
        }
        Ok(ShardId { index, count })
    }
}

/// The contents of a shard file (its body; see [`Envelope`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ShardFile<T> {
    /// `map` or `basin`.
    pub study: String,
    /// SHA-256 of the specification's canonical JSON (keys sorted): shards of one study
    /// have equal digests, and a shard whose specification was edited has a digest that
    /// no longer matches it.
    pub spec_sha256: String,
    /// The study's full specification: shards merge only with equal specifications.
    pub spec: serde_json::Value,
    /// Engine and precision that computed it.
    pub engine: String,
    /// Which shard this is.
    pub shard: ShardId,
    /// Items (cells or pixels) `[start, end)` it covers.
    pub start: usize,
    /// End of the range.
    pub end: usize,
    /// The items.
    pub items: Vec<T>,
}

/// A shard file: its format, version, and the SHA-256 of its body's exact text, then the
/// body. Any change to the body (an amplitude, a count, a label, a cell index, the range)
/// or a cut (a truncated copy) makes the file fail its check at `merge`.
#[derive(Serialize, Deserialize)]
struct Envelope<B> {
    /// Always `qcar-shard`.
    format: String,
    /// Format version.
    version: u32,
    /// SHA-256 (hex) of the text of `body`, byte for byte as written.
    body_sha256: String,
    /// A [`ShardFile`].
    body: B,
}

pub(crate) const FORMAT: &str = "qcar-shard";
// 2: the studies' specifications hold an attractor mapper. 3: an envelope with the
// body's digest, and the specification's digest.
const VERSION: u32 = 3;

/// Lower-case hex SHA-256 of `bytes`.
fn sha256_hex(bytes: &[u8]) -> String {
    use sha2::Digest as _;
    sha2::Sha256::digest(bytes)
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

/// The digest of a specification: SHA-256 of its JSON with sorted keys (serde_json's
/// `Value` keeps its objects sorted), so equal specifications have equal digests.
fn spec_digest(spec: &serde_json::Value) -> String {
    sha256_hex(spec.to_string().as_bytes())
}

/// Default name of a shard file: `<prefix>.shard-I-of-N.json`.
pub fn shard_path(prefix: &Path, id: ShardId) -> PathBuf {
    super::prefixed(
        prefix,
        "study",
        &format!(".shard-{}-of-{}.json", id.index, id.count),
    )
}

/// Writes a shard file atomically.
#[allow(clippy::too_many_arguments)]
pub fn write_shard<T: Serialize, S: Serialize>(
    path: &Path,
    study: &str,
    spec: &S,
    engine: &str,
    shard: ShardId,
    range: std::ops::Range<usize>,
    items: &[T],
) -> Result<()> {
    let text = shard_text(path, study, spec, engine, shard, range, items)?;
    super::write_atomic(path, text.as_bytes())
}

/// The text of a shard file (see [`write_shard`]); `path` names it in errors.
#[allow(clippy::too_many_arguments)]
pub fn shard_text<T: Serialize, S: Serialize>(
    path: &Path,
    study: &str,
    spec: &S,
    engine: &str,
    shard: ShardId,
    range: std::ops::Range<usize>,
    items: &[T],
) -> Result<String> {
    let spec = serde_json::to_value(spec).map_err(|e| shard_err(path, e))?;
    let body = ShardFile {
        study: study.into(),
        spec_sha256: spec_digest(&spec),
        spec,
        engine: engine.into(),
        shard,
        start: range.start,
        end: range.end,
        items: items.iter().collect::<Vec<&T>>(),
    };
    let body = serde_json::to_string(&body).map_err(|e| shard_err(path, e))?;
    let body = serde_json::value::RawValue::from_string(body).map_err(|e| shard_err(path, e))?;
    let file = Envelope {
        format: FORMAT.into(),
        version: VERSION,
        body_sha256: sha256_hex(body.get().as_bytes()),
        body,
    };
    let text = serde_json::to_string(&file).map_err(|e| shard_err(path, e))?;
    Ok(format!("{text}\n"))
}

fn shard_err(path: &Path, e: impl std::fmt::Display) -> QcarError {
    QcarError::Shard {
        path: path.to_path_buf(),
        message: e.to_string(),
    }
}

/// The checked body of the shard file at `path`, as raw JSON: the envelope's format and
/// version, and the body's digest.
fn checked_body(path: &Path) -> Result<Box<serde_json::value::RawValue>> {
    let text = std::fs::read_to_string(path).map_err(|e| {
        shard_err(
            path,
            format!("cannot be read: {}", crate::error::io_reason(&e)),
        )
    })?;
    let envelope: Envelope<Box<serde_json::value::RawValue>> = serde_json::from_str(&text)
        .map_err(|e| {
            let why = if e.is_eof() {
                "is cut short (truncated)".to_string()
            } else {
                format!("is not a qcar shard file ({e})")
            };
            shard_err(path, why)
        })?;
    if envelope.format != FORMAT || envelope.version != VERSION {
        return Err(shard_err(
            path,
            format!(
                "not a qcar shard of version {VERSION} (format `{}`, version {})",
                envelope.format, envelope.version
            ),
        ));
    }
    if sha256_hex(envelope.body.get().as_bytes()) != envelope.body_sha256 {
        return Err(shard_err(
            path,
            "its contents do not match their checksum: the file was changed or damaged \
             after qcar wrote it; run that shard again",
        ));
    }
    Ok(envelope.body)
}

/// Reads one shard file of `study`, checking its body's digest, its study (before its
/// items are read as that study's), its specification's digest and that its items fill
/// its range.
pub fn read_shard<T: DeserializeOwned>(path: &Path, study: &str) -> Result<ShardFile<T>> {
    let body = checked_body(path)?;
    let found = study_of(path, &body)?;
    if found != study {
        return Err(shard_err(
            path,
            format!("is a {found} shard, not a {study} shard"),
        ));
    }
    let file: ShardFile<T> = serde_json::from_str(body.get()).map_err(|e| shard_err(path, e))?;
    if spec_digest(&file.spec) != file.spec_sha256 {
        return Err(shard_err(
            path,
            "its specification does not match its digest",
        ));
    }
    if file.end < file.start || file.items.len() != file.end - file.start {
        return Err(shard_err(
            path,
            format!(
                "holds {} items for the range {}..{}",
                file.items.len(),
                file.start,
                file.end
            ),
        ));
    }
    Ok(file)
}

/// The size of the files at `paths`, bytes (those that cannot be read count 0: reading
/// them fails later, with its reason).
pub fn shard_bytes(paths: &[PathBuf]) -> u64 {
    paths
        .iter()
        .map(|p| std::fs::metadata(p).map_or(0, |m| m.len()))
        .sum()
}

/// The study name of a shard file (its digest checked), without reading its items.
pub fn shard_study(path: &Path) -> Result<String> {
    study_of(path, &checked_body(path)?)
}

/// The study named in a shard's checked `body`.
fn study_of(path: &Path, body: &serde_json::value::RawValue) -> Result<String> {
    #[derive(Deserialize)]
    struct Head {
        study: String,
    }
    let head: Head = serde_json::from_str(body.get()).map_err(|e| shard_err(path, e))?;
    Ok(head.study)
}

/// Checks that `files` are all shards of one study with one specification, one of each
/// index `0..N`, and that their ranges tile `0..total` in order; returns them sorted by
/// index, with the items concatenated.
pub fn merge_shards<T: DeserializeOwned>(
    paths: &[PathBuf],
    study: &str,
) -> Result<(serde_json::Value, String, Vec<T>)> {
    let first = paths
        .first()
        .ok_or_else(|| QcarError::invalid("shards", 0, "at least one shard file"))?;
    let mut files: Vec<(PathBuf, ShardFile<T>)> = Vec::new();
    for p in paths {
        let f: ShardFile<T> = read_shard(p, study)?;
        files.push((p.clone(), f));
    }
    let spec = files[0].1.spec.clone();
    let count = files[0].1.shard.count;
    for (p, f) in &files {
        if f.spec_sha256 != files[0].1.spec_sha256 || f.spec != spec {
            return Err(shard_err(
                p,
                format!("has another specification than {}", first.display()),
            ));
        }
        if f.shard.count != count {
            return Err(shard_err(
                p,
                format!(
                    "is one of {} shards, {} one of {count}",
                    f.shard.count,
                    first.display()
                ),
            ));
        }
    }
    files.sort_by_key(|(_, f)| f.shard.index);
    if let Some(w) = files
        .windows(2)
        .find(|w| w[0].1.shard.index == w[1].1.shard.index)
    {
        return Err(shard_err(
            &w[1].0,
            format!(
                "shard {}/{count} is repeated (also {}); merging needs each of 0..{count} exactly once",
                w[1].1.shard.index,
                w[0].0.display()
            ),
        ));
    }
    let missing: Vec<String> = (0..count)
        .filter(|i| !files.iter().any(|(_, f)| f.shard.index == *i))
        .map(|i| format!("{i}/{count}"))
        .collect();
    if !missing.is_empty() {
        return Err(QcarError::invalid(
            "shards",
            format!("{} files", files.len()),
            format!(
                "all {count} shards of the study (missing: shard {})",
                missing.join(", ")
            ),
        ));
    }
    let mut expected = 0;
    let mut engines: Vec<String> = Vec::new();
    let mut items = Vec::new();
    for (p, f) in files {
        if f.start != expected {
            return Err(shard_err(
                &p,
                format!("starts at item {}, expected {expected}", f.start),
            ));
        }
        expected = f.end;
        if !engines.contains(&f.engine) {
            engines.push(f.engine.clone());
        }
        items.extend(f.items);
    }
    Ok((spec, engines.join("; "), items))
}
