//! Records the git commit qcar is built from (`QCAR_GIT_COMMIT`, for the sidecars), where
//! it is built in a git checkout; elsewhere the variable is empty.

use std::process::Command;

fn main() {
    let commit = Command::new("git")
        .args(["rev-parse", "HEAD"])
        .output()
        .ok()
        .filter(|o| o.status.success())
        .and_then(|o| String::from_utf8(o.stdout).ok())
        .map(|s| s.trim().to_string())
        .unwrap_or_default();
    println!("cargo:rustc-env=QCAR_GIT_COMMIT={commit}");
    // A new commit moves HEAD or the branch it names. Only files that exist are named: a
    // missing one would rerun this script on every build.
    let mut watched = vec![".git/HEAD".to_string(), ".git/packed-refs".to_string()];
    if let Ok(head) = std::fs::read_to_string(".git/HEAD")
        && let Some(reference) = head.strip_prefix("ref: ")
    {
        watched.push(format!(".git/{}", reference.trim()));
    }
    for path in watched {
        if std::path::Path::new(&path).exists() {
            println!("cargo:rerun-if-changed={path}");
        }
    }
}
