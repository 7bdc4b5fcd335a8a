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
/// it), and no two targets the same file.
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
        existing_regular(&t.origin, &t.path)?;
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
        if probed.insert(key.with_file_name("")) {
            staged_in(dir).map_err(|e| {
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

/// Checks a folder a study writes its files into before work starts: an existing,
/// writable directory, or one whose parent is (the study creates it).
pub fn check_folder(origin: &str, dir: &Path) -> Result<()> {
    match std::fs::metadata(dir) {
        Ok(m) if m.is_dir() => staged_in(dir).map(drop).map_err(|e| {
            refused(
                origin,
                dir,
                format!("cannot create files in it: {}", e.kind()),
            )
        }),
        Ok(_) => Err(refused(origin, dir, "it exists and is not a directory")),
        Err(_) => {
            let parent = parent_of(dir);
            match std::fs::metadata(parent) {
                Ok(m) if m.is_dir() => staged_in(parent).map(drop).map_err(|e| {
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

/// A new temporary file in `dir`, named `.qcar-*.tmp` (what a later run recognises as
/// left over), created with mode `0666 & ~umask`.
fn staged_in(dir: &Path) -> std::io::Result<NamedTempFile> {
    let mut builder = tempfile::Builder::new();
    builder.prefix(TEMP_PREFIX).suffix(TEMP_SUFFIX);
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt as _;
        // open(2) applies the umask to this mode, as it does for `>` in a shell.
        builder.permissions(std::fs::Permissions::from_mode(0o666));
    }
    builder.tempfile_in(dir)
}

/// The names of qcar's temporary files: `.qcar-XXXXXX.tmp`.
pub const TEMP_PREFIX: &str = ".qcar-";
/// See [`TEMP_PREFIX`].
pub const TEMP_SUFFIX: &str = ".tmp";

/// The temporary file an output `path` is staged in, beside it. Refuses a target that
/// exists and is not a regular file.
pub fn stage(path: &Path) -> Result<NamedTempFile> {
    existing_regular("output", path)?;
    staged_in(parent_of(path)).map_err(|source| QcarError::Io {
        path: path.to_path_buf(),
        source,
    })
}

/// Syncs a staged file and renames it over `path`: a file that was there keeps its mode;
/// anything there that is not a regular file is refused (it may have appeared since the
/// check before work).
pub fn publish(tmp: NamedTempFile, path: &Path) -> Result<()> {
    let io = |source| QcarError::Io {
        path: path.to_path_buf(),
        source,
    };
    let before = existing_regular("output", path)?;
    if let Some(meta) = before {
        std::fs::set_permissions(tmp.path(), meta.permissions()).map_err(io)?;
    }
    tmp.as_file().sync_all().map_err(io)?;
    tmp.persist(path).map_err(|e| io(e.error))?;
    Ok(())
}
