//! Output targets: what qcar may write to, checked before any work, and the temporary
//! file every output is staged in.
//!
//! Outputs are only ever regular files. An existing target that is anything else (a
//! symbolic link, a FIFO, a device such as `/dev/null`, a directory, a socket) is refused:
//! renaming a finished file over it would replace it, and as root that destroys
//! `/dev/null`. New files get the mode `0666 & ~umask`, as a shell redirection gives; a
//! file that is replaced keeps its mode.

use std::collections::{HashMap, HashSet};
use std::path::{Path, PathBuf};

use tempfile::NamedTempFile;

use crate::error::{QcarError, Result};

/// One planned output: where it came from (the flag, for the message) and its path.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Target {
    /// Who asked for it, as the user would recognise it (a flag and its value).
    pub origin: String,
    /// The file.
    pub path: PathBuf,
}

impl Target {
    /// An output `path` asked for by `origin`.
    pub fn new(origin: impl Into<String>, path: impl Into<PathBuf>) -> Self {
        Target {
            origin: origin.into(),
            path: path.into(),
        }
    }
}

fn refused(origin: &str, path: &Path, reason: impl Into<String>) -> QcarError {
    QcarError::Output {
        origin: origin.to_string(),
        path: path.to_path_buf(),
        reason: reason.into(),
    }
}

/// The folder a file `path` goes into (`.` for a bare name).
pub fn parent_of(path: &Path) -> &Path {
    match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    }
}

/// What an existing non-regular file is, in words.
fn kind_of(meta: &std::fs::Metadata) -> &'static str {
    let t = meta.file_type();
    #[cfg(unix)]
    {
        use std::os::unix::fs::FileTypeExt as _;
        if t.is_fifo() {
            return "a FIFO";
        }
        if t.is_char_device() || t.is_block_device() {
            return "a device";
        }
        if t.is_socket() {
            return "a socket";
        }
    }
    if t.is_symlink() {
        "a symbolic link"
    } else if t.is_dir() {
        "a directory"
    } else {
        "not a regular file"
    }
}

/// The metadata of an existing regular file at `path`, `None` where nothing is there, and
/// an error naming `origin` where something else is.
fn existing_regular(origin: &str, path: &Path) -> Result<Option<std::fs::Metadata>> {
    match std::fs::symlink_metadata(path) {
        Ok(meta) if meta.file_type().is_file() => Ok(Some(meta)),
        Ok(meta) => Err(refused(
            origin,
            path,
            format!(
                "it exists and is {}; qcar writes only regular files and never replaces \
                 anything else",
                kind_of(&meta)
            ),
        )),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(None),
        Err(e) => Err(refused(origin, path, e.to_string())),
    }
}

/// Checks every target before work starts: each one absent or a regular file, its folder
/// an existing, writable directory (tried by creating and removing a temporary file in
/// it), and no two targets the same file. The leftovers of a dead run that wrote the same
/// targets are removed (see [`remove_leftovers`]).
pub fn check_targets(targets: &[Target]) -> Result<()> {
    let mut seen: HashMap<PathBuf, &Target> = HashMap::new();
    let mut probed: HashSet<PathBuf> = HashSet::new();
    for t in targets {
        if t.path.as_os_str().is_empty() {
            return Err(refused(&t.origin, &t.path, "an empty path"));
        }
        if t.path.file_name().is_none() {
            return Err(refused(&t.origin, &t.path, "it names a folder, not a file"));
        }
        let dir = parent_of(&t.path);
        match std::fs::metadata(dir) {
            Ok(m) if m.is_dir() => {}
            Ok(_) => {
                return Err(refused(
                    &t.origin,
                    &t.path,
                    format!("{} is not a directory", dir.display()),
                ));
            }
            Err(_) => {
                return Err(refused(
                    &t.origin,
                    &t.path,
                    format!("the directory {} does not exist", dir.display()),
                ));
            }
        }
        if existing_regular(&t.origin, &t.path)?.is_some() && !is_qcar_result(&t.path) {
            return Err(refused(
                &t.origin,
                &t.path,
                "it exists and is not a result qcar wrote (a CSV with its qcar sidecar \
                 NAME.meta.json, a sidecar, a figure, a shard file, the paper's report), and \
                 qcar replaces only its own results: move it away or choose another name",
            ));
        }
        // One file under two names (`a.csv` and `./a.csv`) is one target.
        let key = std::fs::canonicalize(dir)
            .unwrap_or_else(|_| dir.to_path_buf())
            .join(t.path.file_name().unwrap_or_default());
        if let Some(first) = seen.get(&key) {
            return Err(refused(
                &t.origin,
                &t.path,
                format!(
                    "also written as {} {}: two outputs of one run cannot share a file",
                    first.origin,
                    first.path.display()
                ),
            ));
        }
        seen.insert(key.clone(), t);
        remove_leftovers(dir, Some(&name_of(&t.path)));
        if probed.insert(key.with_file_name("")) {
            staged_in(dir, "probe").map_err(|e| {
                refused(
                    &t.origin,
                    &t.path,
                    format!("cannot create files in {}: {}", dir.display(), e.kind()),
                )
            })?;
        }
    }
    Ok(())
}

/// Whether the existing file at `path` is one of qcar's results, which a later run may
/// replace: a provenance sidecar, a file with one beside it (every CSV, whatever its
/// name), a figure (PNG or SVG at a `.png` / `.svg` path), a shard file, the paper
/// study's report or a man page of `qcar man`. Anything else (a user's notes, a
/// configuration just read) is kept.
pub fn is_qcar_result(path: &Path) -> bool {
    let sidecar = crate::output::Provenance::sidecar(path);
    if is_qcar_sidecar(path) || (sidecar != path && is_qcar_sidecar(&sidecar)) {
        return true;
    }
    let head = head_of(path, 512);
    let extension = path
        .extension()
        .map(|e| e.to_string_lossy().to_ascii_lowercase())
        .unwrap_or_default();
    let text = String::from_utf8_lossy(&head);
    match extension.as_str() {
        "png" => head.starts_with(b"\x89PNG\r\n\x1a\n"),
        "svg" => text.contains("<svg"),
        "json" => text.starts_with(&format!("{{\"format\":\"{}\"", super::shard::FORMAT)),
        "md" => text.starts_with(super::marks::REPORT_TITLE),
        // A man page of `qcar man` (clap_mangen's preamble, then the title line).
        "1" => text.starts_with(".ie \\n(.g .ds Aq") && text.contains("\n.TH qcar"),
        _ => false,
    }
}

/// Whether `path` is a provenance sidecar qcar wrote: JSON whose `qcar_version` is
/// `qcar ...` (see [`crate::output::Provenance`]).
fn is_qcar_sidecar(path: &Path) -> bool {
    let Ok(meta) = std::fs::metadata(path) else {
        return false;
    };
    // A sidecar is a few hundred bytes to a few kB (the command line).
    if !meta.is_file() || meta.len() > 1 << 20 {
        return false;
    }
    let Ok(text) = std::fs::read_to_string(path) else {
        return false;
    };
    serde_json::from_str::<serde_json::Value>(&text).is_ok_and(|v| {
        v.get("qcar_version")
            .and_then(|q| q.as_str())
            .is_some_and(|q| q.starts_with("qcar "))
    })
}

/// The first `n` bytes of the file at `path` (fewer if it is shorter or unreadable).
fn head_of(path: &Path, n: u64) -> Vec<u8> {
    let mut head = Vec::new();
    if let Ok(file) = std::fs::File::open(path) {
        let _ = std::io::Read::read_to_end(&mut std::io::Read::take(file, n), &mut head);
    }
    head
}

/// [`check_folder`] for a folder that [`create_folder`] makes with every folder missing on
/// the way: the outermost missing one must be one qcar can create.
pub fn check_folder_path(origin: &str, dir: &Path) -> Result<()> {
    let outermost_missing = dir
        .ancestors()
        .take_while(|a| !a.as_os_str().is_empty() && std::fs::symlink_metadata(a).is_err())
        .last()
        .unwrap_or(dir);
    check_folder(origin, outermost_missing)
}

/// Checks a folder a study writes its files into before work starts: an existing,
/// writable directory, or one whose parent is (the study creates it).
pub fn check_folder(origin: &str, dir: &Path) -> Result<()> {
    match std::fs::metadata(dir) {
        Ok(m) if m.is_dir() => {
            staged_in(dir, "probe").map_err(|e| {
                refused(
                    origin,
                    dir,
                    format!("cannot create files in it: {}", e.kind()),
                )
            })?;
            // The folder is the study's own: any dead run's leftovers in it go.
            remove_leftovers(dir, None);
            Ok(())
        }
        Ok(_) => Err(refused(origin, dir, "it exists and is not a directory")),
        Err(_) => {
            let parent = parent_of(dir);
            match std::fs::metadata(parent) {
                Ok(m) if m.is_dir() => staged_in(parent, "probe").map(drop).map_err(|e| {
                    refused(
                        origin,
                        dir,
                        format!("cannot create it in {}: {}", parent.display(), e.kind()),
                    )
                }),
                _ => Err(refused(
                    origin,
                    dir,
                    format!("the directory {} does not exist", parent.display()),
                )),
            }
        }
    }
}

/// A new temporary file in `dir` for the output `name`, named `.qcar-NAME.XXXXXX.tmp`
/// (what a later run recognises as left over), created with mode `0666 & ~umask` and
/// locked for as long as it is open: a leftover whose lock can be taken belongs to no
/// running process (the lock goes with the process, even after SIGKILL).
fn staged_in(dir: &Path, name: &str) -> std::io::Result<NamedTempFile> {
    let mut builder = tempfile::Builder::new();
    let prefix = format!("{TEMP_PREFIX}{}.", truncated(name));
    builder.prefix(&prefix).suffix(TEMP_SUFFIX);
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt as _;
        // open(2) applies the umask to this mode, as it does for `>` in a shell.
        builder.permissions(std::fs::Permissions::from_mode(0o666));
    }
    let tmp = builder.tempfile_in(dir)?;
    // A file system without locks only loses the clean-up of leftovers, not the output.
    let _ = tmp.as_file().try_lock();
    staged().push(tmp.path().to_path_buf());
    Ok(tmp)
}

/// Every temporary file staged so far and not yet renamed into place (one dropped is
/// removed by its own drop, and its entry lingers harmlessly), for [`abandon`].
static STAGED: std::sync::Mutex<Vec<PathBuf>> = std::sync::Mutex::new(Vec::new());

fn staged() -> std::sync::MutexGuard<'static, Vec<PathBuf>> {
    STAGED
        .lock()
        .unwrap_or_else(|poisoned| poisoned.into_inner())
}

/// For a process that ends at once (a second signal): removes every staged temporary file
/// and the folders the run created, where empty, since no destructor will run. (The
/// run's other threads may still be writing: they write into unlinked files.)
pub fn abandon() {
    for path in staged().drain(..) {
        let _ = std::fs::remove_file(path);
    }
    // `try_lock`: the thread that holds the batch cannot be waited for here.
    if let Ok(b) = BATCH.try_lock()
        && let Some(b) = b.as_ref()
    {
        remove_created(&b.folders);
    }
}

/// Removes the folders a failed run created (`folders` outermost first), where empty.
fn remove_created(folders: &[PathBuf]) {
    for dir in folders.iter().rev() {
        let _ = std::fs::remove_dir(dir);
    }
}

/// At most 200 bytes of `name` (whole characters), so that the temporary name stays
/// within the usual 255-byte limit.
fn truncated(name: &str) -> &str {
    let mut end = name.len().min(200);
    while !name.is_char_boundary(end) {
        end -= 1;
    }
    &name[..end]
}

/// The file name of `path` as text, for its temporary file's name.
fn name_of(path: &Path) -> String {
    path.file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default()
}

/// Removes the temporary files a run that died (SIGKILL, an abort, a power cut) left in
/// `dir`: those named for the output `name` (every qcar temporary file there for `None`)
/// whose lock nobody holds. Returns what it removed.
pub fn remove_leftovers(dir: &Path, name: Option<&str>) -> Vec<PathBuf> {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return Vec::new();
    };
    let prefix = match name {
        Some(n) => format!("{TEMP_PREFIX}{}.", truncated(n)),
        None => TEMP_PREFIX.to_string(),
    };
    let mut removed = Vec::new();
    for entry in entries.flatten() {
        let file_name = entry.file_name();
        let file_name = file_name.to_string_lossy();
        let ours = file_name.starts_with(&prefix)
            && file_name.ends_with(TEMP_SUFFIX)
            && entry.file_type().is_ok_and(|t| t.is_file());
        if !ours {
            continue;
        }
        let path = entry.path();
        let Ok(file) = std::fs::File::open(&path) else {
            continue;
        };
        // Held: a running qcar is writing it.
        if file.try_lock().is_ok() && std::fs::remove_file(&path).is_ok() {
            removed.push(path);
        }
    }
    removed
}

/// Staged files waiting to be published together, while [`all_or_nothing`] runs.
struct Batch {
    files: Vec<(NamedTempFile, PathBuf)>,
    /// Folders the run created, removed again (when empty) if it fails.
    folders: Vec<PathBuf>,
    /// Folders removed with their contents once the run has succeeded.
    done_with: Vec<PathBuf>,
}

static BATCH: std::sync::Mutex<Option<Batch>> = std::sync::Mutex::new(None);

fn batch() -> std::sync::MutexGuard<'static, Option<Batch>> {
    // A panic elsewhere cannot leave the list half-updated: each change is one push.
    BATCH
        .lock()
        .unwrap_or_else(|poisoned| poisoned.into_inner())
}

/// Runs `work`, holding back every file it publishes until it has succeeded: then they
/// are all renamed into place, one after another, each already complete and synced. If
/// `work` fails (a full disk, an unwritable name, a signal), none of them appears: the
/// staged files are removed and so are the folders it created, where empty. Nested calls
/// join the outer one.
pub fn all_or_nothing<T>(work: impl FnOnce() -> Result<T>) -> Result<T> {
    {
        let mut b = batch();
        if b.is_some() {
            drop(b);
            return work();
        }
        *b = Some(Batch {
            files: Vec::new(),
            folders: Vec::new(),
            done_with: Vec::new(),
        });
    }
    let result = work();
    let Some(done) = batch().take() else {
        return Err(QcarError::Internal("the output batch vanished".into()));
    };
    match result {
        Ok(value) => {
            for (tmp, path) in done.files {
                rename_into_place(tmp, &path)?;
            }
            for dir in done.done_with {
                let _ = std::fs::remove_dir_all(dir);
            }
            Ok(value)
        }
        Err(e) => {
            drop(done.files);
            remove_created(&done.folders);
            Err(e)
        }
    }
}

/// Creates the folder `dir` (and its missing parents); inside [`all_or_nothing`], a run
/// that fails removes the folders it created again, where empty.
pub fn create_folder(dir: &Path) -> Result<()> {
    let mut missing = Vec::new();
    let mut d = Some(dir);
    while let Some(here) = d {
        if here.as_os_str().is_empty() || here.exists() {
            break;
        }
        missing.push(here.to_path_buf());
        d = here.parent();
    }
    std::fs::create_dir_all(dir).map_err(|source| QcarError::Io {
        path: dir.to_path_buf(),
        source,
    })?;
    if let Some(b) = batch().as_mut() {
        // Outermost first, so that removal in reverse goes innermost first.
        b.folders.extend(missing.into_iter().rev());
    }
    Ok(())
}

/// The names of qcar's temporary files: `.qcar-XXXXXX.tmp`.
pub const TEMP_PREFIX: &str = ".qcar-";
/// See [`TEMP_PREFIX`].
pub const TEMP_SUFFIX: &str = ".tmp";

/// The temporary file an output `path` is staged in, beside it. Refuses a target that
/// exists and is not a regular file.
pub fn stage(path: &Path) -> Result<NamedTempFile> {
    existing_regular("output", path)?;
    staged_in(parent_of(path), &name_of(path)).map_err(|source| QcarError::Io {
        path: path.to_path_buf(),
        source,
    })
}

/// Syncs a staged file and renames it over `path` (inside [`all_or_nothing`], once the
/// whole run has succeeded): a file that was there keeps its mode; anything there that is
/// not a regular file is refused (it may have appeared since the check before work).
pub fn publish(tmp: NamedTempFile, path: &Path) -> Result<()> {
    tmp.as_file().sync_all().map_err(|source| QcarError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    existing_regular("output", path)?;
    match batch().as_mut() {
        Some(b) => {
            b.files.push((tmp, path.to_path_buf()));
            Ok(())
        }
        None => rename_into_place(tmp, path),
    }
}

/// Writes `bytes` to `path` through a staged file renamed into place at once, also inside
/// [`all_or_nothing`]: for what must survive the run's failure (its checkpoints).
pub fn write_now(path: &Path, bytes: &[u8]) -> Result<()> {
    let io = |source| QcarError::Io {
        path: path.to_path_buf(),
        source,
    };
    let mut tmp = stage(path)?;
    std::io::Write::write_all(&mut tmp, bytes).map_err(io)?;
    tmp.as_file().sync_all().map_err(io)?;
    rename_into_place(tmp, path)
}

/// Removes the folder `dir` and everything in it once the run has succeeded (at once
/// outside [`all_or_nothing`]): its checkpoints, no longer needed.
pub fn remove_on_success(dir: &Path) {
    match batch().as_mut() {
        Some(b) => b.done_with.push(dir.to_path_buf()),
        None => {
            let _ = std::fs::remove_dir_all(dir);
        }
    }
}

fn rename_into_place(tmp: NamedTempFile, path: &Path) -> Result<()> {
    let io = |source| QcarError::Io {
        path: path.to_path_buf(),
        source,
    };
    if let Some(meta) = existing_regular("output", path)? {
        std::fs::set_permissions(tmp.path(), meta.permissions()).map_err(io)?;
    }
    let staged_at = tmp.path().to_path_buf();
    tmp.persist(path).map_err(|e| io(e.error))?;
    staged().retain(|p| *p != staged_at);
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A failing run publishes nothing and removes the folders it created; a successful
    /// one publishes every file at the end, not before.
    #[test]
    fn all_or_nothing_publishes_every_file_or_none() {
        let root = tempfile::tempdir().unwrap();
        let dir = root.path().join("a/b");
        let file = dir.join("x.csv");
        let failed: Result<()> = all_or_nothing(|| {
            create_folder(&dir)?;
            let mut tmp = stage(&file)?;
            std::io::Write::write_all(&mut tmp, b"1\n").unwrap();
            publish(tmp, &file)?;
            assert!(!file.exists(), "held back until the run succeeds");
            Err(QcarError::Internal("fails after writing".into()))
        });
        assert!(failed.is_err());
        assert!(
            !root.path().join("a").exists(),
            "the folders it made are gone"
        );
        all_or_nothing(|| {
            create_folder(&dir)?;
            crate::output::write_atomic(&file, b"2\n")?;
            assert!(!file.exists());
            Ok(())
        })
        .unwrap();
        assert_eq!(std::fs::read_to_string(&file).unwrap(), "2\n");
        assert_eq!(
            std::fs::read_dir(&dir).unwrap().count(),
            1,
            "no temporary file"
        );
    }
}
