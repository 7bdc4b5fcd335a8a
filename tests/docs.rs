//! The documentation against the program: the command reference in docs/reference is
//! what the clap definitions print (`QCAR_BLESS=1 cargo test --test docs` rewrites it),
//! every relative link and `#anchor` in the Markdown resolves, and the man pages and
//! shell completions come out as the README says.

mod common;

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

use common::{files, qcar, stderr, stdout};

const REPO: &str = env!("CARGO_MANIFEST_DIR");

#[test]
fn the_command_reference_is_what_the_commands_print() {
    let dir = Path::new(REPO).join(qcar::cli::docs::REFERENCE_DIR);
    let pages = qcar::cli::docs::reference_pages();
    let bless = std::env::var_os("QCAR_BLESS").is_some_and(|v| v == "1");
    if bless {
        std::fs::create_dir_all(&dir).unwrap();
    }
    let mut stale = Vec::new();
    for (name, text) in &pages {
        let path = dir.join(name);
        if std::fs::read_to_string(&path).ok().as_deref() != Some(text.as_str()) {
            if bless {
                std::fs::write(&path, text).unwrap();
            } else {
                stale.push(name.clone());
            }
        }
    }
    // And no page of a command that is gone.
    let expected: BTreeSet<&str> = pages.iter().map(|(n, _)| n.as_str()).collect();
    for name in files(&dir) {
        if !expected.contains(name.as_str()) {
            if bless {
                std::fs::remove_file(dir.join(&name)).unwrap();
            } else {
                stale.push(format!("{name} (no such command)"));
            }
        }
    }
    assert!(
        stale.is_empty(),
        "docs/reference is stale: {stale:?}; run QCAR_BLESS=1 cargo test --test docs"
    );
    // Every command has its page, and each page its --help.
    let index = &pages[0].1;
    for command in [
        "sweep",
        "map",
        "basin",
        "road",
        "continue",
        "man",
        "completions",
    ] {
        assert!(index.contains(&format!("[`qcar {command}`]({command}.md)")));
    }
    let sweep = &pages.iter().find(|(n, _)| n == "sweep.md").unwrap().1;
    assert!(sweep.contains("$ qcar sweep --help\nTransmission functions"));
    assert!(sweep.contains("Usage: qcar sweep [OPTIONS]"));
    assert!(sweep.contains("--phi0 <M,...>") || sweep.contains("--phi0"));
}

/// The Markdown files of the repository (not the build's, not the peers' data).
fn markdown_files() -> Vec<PathBuf> {
    fn walk(dir: &Path, out: &mut Vec<PathBuf>) {
        let Ok(entries) = std::fs::read_dir(dir) else {
            return;
        };
        for e in entries.flatten() {
            let path = e.path();
            let name = e.file_name().to_string_lossy().into_owned();
            if path.is_dir() {
                if !name.starts_with('.') && name != "target" {
                    walk(&path, out);
                }
            } else if name.ends_with(".md") {
                out.push(path);
            }
        }
    }
    let mut out = Vec::new();
    walk(Path::new(REPO), &mut out);
    out.sort();
    out
}

/// The text outside fenced code blocks and inline code spans.
fn prose(text: &str) -> String {
    let mut out = String::new();
    let mut fenced = false;
    for line in text.lines() {
        if line.trim_start().starts_with("```") {
            fenced = !fenced;
            out.push('\n');
            continue;
        }
        if fenced {
            out.push('\n');
            continue;
        }
        // Inline code: drop what lies between backticks.
        let mut code = false;
        for c in line.chars() {
            if c == '`' {
                code = !code;
            } else if !code {
                out.push(c);
            }
        }
        out.push('\n');
    }
    out
}

/// The targets of the inline links `[text](target)` and images `![alt](target)`.
fn links(text: &str) -> Vec<String> {
    let prose = prose(text);
    let mut out = Vec::new();
    let mut rest = prose.as_str();
    while let Some(i) = rest.find("](") {
        rest = &rest[i + 2..];
        if let Some(end) = rest.find(')') {
            let target = rest[..end].split_whitespace().next().unwrap_or("");
            out.push(target.to_string());
            rest = &rest[end..];
        }
    }
    out
}

/// GitHub's anchor of a heading: lower case, punctuation dropped (but `-` and `_`),
/// spaces as `-`.
fn slug(heading: &str) -> String {
    heading
        .trim()
        .to_lowercase()
        .chars()
        .filter(|c| c.is_alphanumeric() || *c == '-' || *c == '_' || *c == ' ')
        .map(|c| if c == ' ' { '-' } else { c })
        .collect()
}

/// The anchors of a Markdown file's headings (a repeated heading gets `-1`, `-2`, ...).
fn anchors(text: &str) -> BTreeSet<String> {
    let mut seen = BTreeSet::new();
    let mut fenced = false;
    for line in text.lines() {
        if line.trim_start().starts_with("```") {
            fenced = !fenced;
        }
        if fenced || !line.starts_with('#') {
            continue;
        }
        let heading = line.trim_start_matches('#');
        if !heading.starts_with(' ') {
            continue;
        }
        let heading: String = heading.chars().filter(|c| *c != '`').collect();
        let base = slug(&heading);
        let mut anchor = base.clone();
        let mut k = 1;
        while seen.contains(&anchor) {
            anchor = format!("{base}-{k}");
            k += 1;
        }
        seen.insert(anchor);
    }
    seen
}

#[test]
fn every_relative_link_and_anchor_in_the_markdown_resolves() {
    let files = markdown_files();
    assert!(files.iter().any(|f| f.ends_with("README.md")));
    let mut broken = Vec::new();
    for file in &files {
        let text = std::fs::read_to_string(file).unwrap();
        let here = file.parent().unwrap();
        for target in links(&text) {
            if target.is_empty()
                || target.contains("://")
                || target.starts_with("mailto:")
                || target.starts_with('<')
            {
                continue;
            }
            let (path, anchor) = match target.split_once('#') {
                Some((p, a)) => (p, Some(a)),
                None => (target.as_str(), None),
            };
            let resolved = if path.is_empty() {
                file.clone()
            } else {
                here.join(path)
            };
            let shown = format!(
                "{}: {target}",
                file.strip_prefix(REPO).unwrap_or(file).display()
            );
            if !resolved.exists() {
                broken.push(format!("{shown} (no such file)"));
                continue;
            }
            if let Some(anchor) = anchor
                && resolved.extension().is_some_and(|e| e == "md")
            {
                let target_text = std::fs::read_to_string(&resolved).unwrap();
                if !anchors(&target_text).contains(anchor) {
                    broken.push(format!("{shown} (no such heading)"));
                }
            }
        }
    }
    assert!(broken.is_empty(), "broken links:\n{}", broken.join("\n"));
}

#[test]
fn the_link_checker_sees_links_and_anchors() {
    let text = "# A title\n\nSee [b](b.md#the-part), `[not](code.md)`, ![fig](f.png).\n\n\
                ```\n[not](fenced.md)\n```\n## The part (2)\n## The part (2)\n";
    assert_eq!(links(text), ["b.md#the-part", "f.png"]);
    let a = anchors(text);
    assert!(a.contains("a-title") && a.contains("the-part-2") && a.contains("the-part-2-1"));
}

#[test]
fn man_pages_and_completions_come_out() {
    let dir = tempfile::tempdir().unwrap();
    let o = qcar(&["man", "man"], dir.path());
    assert!(o.status.success(), "{}", stderr(&o));
    let pages = files(&dir.path().join("man"));
    assert!(pages.contains(&"qcar.1".to_string()) && pages.contains(&"qcar-sweep.1".to_string()));
    let sweep = std::fs::read_to_string(dir.path().join("man/qcar-sweep.1")).unwrap();
    assert!(sweep.contains(".TH qcar-sweep 1") && sweep.contains("phi0"));
    // Again: its own pages are replaced; a file of the user's is not.
    let o = qcar(&["man", "man"], dir.path());
    assert!(o.status.success(), "{}", stderr(&o));
    std::fs::write(dir.path().join("man/qcar-map.1"), "my notes\n").unwrap();
    let o = qcar(&["man", "man"], dir.path());
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("qcar-map.1"), "{}", stderr(&o));
    assert_eq!(
        std::fs::read_to_string(dir.path().join("man/qcar-map.1")).unwrap(),
        "my notes\n"
    );
    for (shell, mark) in [
        ("bash", "_qcar()"),
        ("zsh", "#compdef qcar"),
        ("fish", "complete -c qcar"),
    ] {
        let o = qcar(&["completions", shell], dir.path());
        assert!(o.status.success(), "{}", stderr(&o));
        let script = stdout(&o);
        assert!(script.contains(mark) && script.contains("sweep"), "{shell}");
    }
}
