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
    // The folders missing on the way are made, as `install -D` does.
    let o = qcar(&["man", "share/man/man1"], dir.path());
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(dir.path().join("share/man/man1/qcar-map.1").is_file());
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

/// One command of a console block: what follows `$ ` (a line ending in `\` goes on on the
/// next), and the output shown under it.
#[derive(Debug)]
struct Shown {
    /// The Markdown file and line of the `$`.
    at: String,
    command: String,
    output: Vec<String>,
    /// In a ```console gpu block: it needs a GPU adapter with f64.
    gpu: bool,
}

/// The kind of a fenced block from its info string: `Some(gpu)` for ```console and
/// ```console gpu, `None` for any other.
fn console_kind(info: &str) -> Option<bool> {
    let mut words = info.split_whitespace();
    match (words.next(), words.next(), words.next()) {
        (Some("console"), None, None) => Some(false),
        (Some("console"), Some("gpu"), None) => Some(true),
        _ => None,
    }
}

/// The commands of every ```console block in `text`.
fn console_commands(name: &str, text: &str) -> Vec<Shown> {
    let mut out: Vec<Shown> = Vec::new();
    let mut in_console: Option<bool> = None;
    let mut fenced = false;
    let mut continued = false;
    for (i, line) in text.lines().enumerate() {
        let trimmed = line.trim_start();
        if trimmed.starts_with("```") {
            in_console = if fenced {
                None
            } else {
                console_kind(trimmed.trim_start_matches('`'))
            };
            fenced = !fenced;
            continued = false;
            continue;
        }
        let Some(gpu) = in_console else {
            continue;
        };
        if continued && let Some(last) = out.last_mut() {
            last.command.push('\n');
            last.command.push_str(line);
            continued = line.ends_with('\\');
        } else if let Some(command) = line.strip_prefix("$ ") {
            out.push(Shown {
                at: format!("{name}:{}", i + 1),
                command: command.to_string(),
                output: Vec::new(),
                gpu,
            });
            continued = line.ends_with('\\');
        } else if let Some(last) = out.last_mut() {
            last.output.push(line.trim_end().to_string());
        }
    }
    out
}

/// Whether `line` is what `pattern` shows, where `[..]` stands for any text.
fn line_matches(pattern: &str, line: &str) -> bool {
    let parts: Vec<&str> = pattern.split("[..]").collect();
    if parts.len() == 1 {
        return pattern == line;
    }
    let (first, last) = (parts[0], parts[parts.len() - 1]);
    if !line.starts_with(first) || line.len() < first.len() + last.len() {
        return false;
    }
    let mut rest = &line[first.len()..];
    if !rest.ends_with(last) {
        return false;
    }
    rest = &rest[..rest.len() - last.len()];
    // Each middle part at its first place: with only "any text" between, the leftmost
    // match leaves the most room for the rest.
    for part in &parts[1..parts.len() - 1] {
        match rest.find(part) {
            Some(at) => rest = &rest[at + part.len()..],
            None => return false,
        }
    }
    true
}

/// Whether `lines` are what `shown` shows, where a line `...` stands for any lines.
fn output_matches(shown: &[String], lines: &[&str]) -> bool {
    match shown.split_first() {
        None => lines.is_empty(),
        Some((first, rest)) if first == "..." => {
            (0..=lines.len()).any(|skip| output_matches(rest, &lines[skip..]))
        }
        Some((first, rest)) => lines
            .split_first()
            .is_some_and(|(line, more)| line_matches(first, line) && output_matches(rest, more)),
    }
}

#[test]
fn the_console_matcher_elides_text_and_lines() {
    assert!(line_matches(
        "in [..] s on cpu[..]",
        "in 1.8 s on cpu (avx2, 2 threads)"
    ));
    assert!(line_matches("a [..]b[..] c", "a xb yb c"));
    assert!(!line_matches("in [..] s", "in 1.8 ms!"));
    assert!(!line_matches("ab[..]ba", "aba"));
    let shown: Vec<String> = ["x", "...", "z"].map(String::from).to_vec();
    assert!(output_matches(&shown, &["x", "z"]));
    assert!(output_matches(&shown, &["x", "y", "y", "z"]));
    assert!(!output_matches(&shown, &["x", "y"]));
    assert!(!output_matches(&shown[..1], &["x", "y"]));
    let text = "```console\n$ qcar a \\\n  --b\nout\n$ qcar c\n```\n```text\n$ qcar d\n```\n\
                ```console gpu\n$ qcar e\n```\n";
    let commands = console_commands("t.md", text);
    assert_eq!(commands.len(), 3);
    assert!(!commands[0].gpu && commands[2].gpu && commands[2].command == "qcar e");
    assert_eq!(commands[0].command, "qcar a \\\n  --b");
    assert_eq!(commands[0].output, ["out"]);
    assert!(commands[1].output.is_empty() && commands[1].at == "t.md:5");
}

/// `sh -c script` in `dir`, with the `qcar` under test first on PATH.
fn shell(script: &str, dir: &Path) -> std::process::Command {
    let bin = Path::new(env!("CARGO_BIN_EXE_qcar")).parent().unwrap();
    let path = std::env::join_paths(std::iter::once(bin.to_path_buf()).chain(
        std::env::split_paths(&std::env::var_os("PATH").unwrap_or_default()),
    ))
    .unwrap();
    let mut command = std::process::Command::new("sh");
    command
        .arg("-c")
        .arg(script)
        .current_dir(dir)
        .env("PATH", path)
        // Mesa complains on stderr without it.
        .env("XDG_RUNTIME_DIR", dir);
    command
}

/// Whether an adapter with f64 is here to run the documentation's GPU examples (`what`);
/// where none is, `QCAR_REQUIRE_GPU` makes that a failure.
fn f64_adapter_for(what: &str) -> bool {
    let gpu = stdout(&qcar(&["devices"], Path::new(REPO))).contains("f64 (SHADER_F64): yes");
    assert!(
        gpu || !common::gpu_required(qcar::ensemble::Precision::F64),
        "QCAR_REQUIRE_GPU is set but no adapter with f64 runs {what}"
    );
    gpu
}

/// Runs one file's console commands in order in a fresh folder (a command may use the
/// files an earlier one wrote), and says where what qcar prints differs from the page.
fn run_console_file(file: &Path, commands: &[Shown]) -> Vec<String> {
    let dir = tempfile::tempdir().unwrap();
    let mut failures = Vec::new();
    for shown in commands {
        let o = shell(&format!("exec 2>&1\n{}", shown.command), dir.path())
            .output()
            .unwrap();
        let printed = String::from_utf8_lossy(&o.stdout).into_owned();
        // The batch log's heartbeat depends on how fast the machine is.
        let lines: Vec<&str> = printed
            .lines()
            .map(str::trim_end)
            .filter(|l| !l.starts_with("progress: "))
            .collect();
        // A command shown failing shows its error; any other must succeed.
        let fails = shown.output.iter().any(|l| l.starts_with("error:"));
        let status_ok = o.status.success() != fails;
        let output_ok = shown.output.is_empty() || output_matches(&shown.output, &lines);
        if !status_ok || !output_ok {
            failures.push(format!(
                "{} ({}): $ {}\n--- shown\n{}\n--- printed (status {:?})\n{}",
                shown.at,
                file.display(),
                shown.command,
                shown.output.join("\n"),
                o.status.code(),
                lines.join("\n")
            ));
        }
    }
    failures
}

#[test]
fn every_console_block_prints_what_it_shows() {
    let mut work = Vec::new();
    let mut escaped = Vec::new();
    for file in markdown_files() {
        let text = std::fs::read_to_string(&file).unwrap();
        let name = file
            .strip_prefix(REPO)
            .unwrap_or(&file)
            .display()
            .to_string();
        // A transcript in any other block would escape this test.
        let mut fence: Option<&str> = None;
        for (i, line) in text.lines().enumerate() {
            let trimmed = line.trim_start();
            if let Some(info) = trimmed.strip_prefix("```") {
                fence = match fence {
                    None => Some(info.trim_start_matches('`').trim()),
                    Some(_) => None,
                };
            } else if fence.is_some_and(|f| console_kind(f).is_none()) && line.starts_with("$ qcar")
            {
                escaped.push(format!("{name}:{}", i + 1));
            }
        }
        let commands = console_commands(&name, &text);
        if !commands.is_empty() {
            work.push((file, commands));
        }
    }
    assert!(
        escaped.is_empty(),
        "transcripts outside a ```console block (not run): {escaped:?}"
    );
    assert!(work.iter().any(|(f, _)| f.ends_with("README.md")));
    // A ```console gpu block runs where an adapter with f64 is; QCAR_REQUIRE_GPU makes
    // skipping it a failure, as it does for the GPU tests.
    if !f64_adapter_for("the ```console gpu blocks") {
        for (_, commands) in &mut work {
            let skipped = commands.iter().filter(|c| c.gpu).count();
            if skipped > 0 {
                eprintln!(
                    "skipping {skipped} command(s) of ```console gpu blocks: no adapter with f64"
                );
            }
            commands.retain(|c| !c.gpu);
        }
    }
    // The files in parallel, each one's commands in order.
    let threads = std::thread::available_parallelism().map_or(2, |n| n.get());
    let next = std::sync::atomic::AtomicUsize::new(0);
    let failures = std::sync::Mutex::new(Vec::new());
    std::thread::scope(|s| {
        for _ in 0..threads {
            s.spawn(|| {
                loop {
                    let k = next.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                    let Some((file, commands)) = work.get(k) else {
                        break;
                    };
                    let found = run_console_file(file, commands);
                    failures.lock().unwrap().extend(found);
                }
            });
        }
    });
    let failures = failures.into_inner().unwrap();
    assert!(failures.is_empty(), "{}", failures.join("\n\n"));
}

#[test]
fn every_example_under_a_commands_help_runs() {
    let root = Path::new(REPO);
    let gpu = f64_adapter_for("the GPU examples");
    let pages = qcar::cli::docs::reference_pages();
    let commands: Vec<String> = pages
        .iter()
        .filter_map(|(name, _)| name.strip_suffix(".md"))
        .filter(|name| *name != "README" && *name != "qcar")
        .map(String::from)
        .collect();
    assert!(commands.len() > 15, "{commands:?}");
    let mut failures = Vec::new();
    for command in &commands {
        let help = stdout(&qcar(&[command, "--help"], root));
        let examples: Vec<&str> = help
            .split_once("\nExamples:\n")
            .map(|(_, e)| {
                e.lines()
                    .filter_map(|l| l.strip_prefix("  qcar "))
                    .collect()
            })
            .unwrap_or_default();
        if examples.is_empty() {
            failures.push(format!("qcar {command} --help has no examples"));
            continue;
        }
        // Each command's examples in order in a folder of their own, which is also the
        // home of `~/...` (completions and man pages), with the folders shells read.
        let dir = tempfile::tempdir().unwrap();
        for folder in [".local/share/bash-completion/completions", ".zfunc"] {
            std::fs::create_dir_all(dir.path().join(folder)).unwrap();
        }
        for example in examples {
            if !gpu && (example.contains("--backend gpu") || example.contains("--backend all")) {
                eprintln!("skipping `qcar {example}`: no adapter with f64");
                continue;
            }
            let o = shell(&format!("qcar {example}"), dir.path())
                .env("HOME", dir.path())
                .output()
                .unwrap();
            if !o.status.success() {
                failures.push(format!(
                    "qcar {example} (from qcar {command} --help): status {:?}\n{}",
                    o.status.code(),
                    stderr(&o)
                ));
                break;
            }
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n\n"));
}
