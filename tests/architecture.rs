//! The layer rule of ARCHITECTURE.md: every module of the library uses only its own layer
//! and the layers below it. This test reads each source file's `crate::` paths (in `use`
//! declarations and inline) and fails on any that reaches up.

use std::path::{Path, PathBuf};

/// The layers, lowest first.
const LAYERS: [&str; 9] = [
    "error",
    "model",
    "integrate",
    "analysis",
    "ensemble",
    "backend",
    "studies",
    "output",
    "cli",
];

fn layer_of(name: &str) -> Option<usize> {
    LAYERS.iter().position(|l| *l == name)
}

fn sources(dir: &Path, out: &mut Vec<PathBuf>) {
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        if path.is_dir() {
            sources(&path, out);
        } else if path.extension().is_some_and(|e| e == "rs") {
            out.push(path);
        }
    }
}

/// The top-level modules a source text names as `crate::NAME`, with their line numbers.
/// A `use crate::{a, b::c}` group names each of its members.
fn crate_paths(text: &str) -> Vec<(usize, String)> {
    let mut found = Vec::new();
    for (number, line) in text.lines().enumerate() {
        let mut rest = line;
        while let Some(at) = rest.find("crate::") {
            let before = &rest[..at];
            // `qcar::` in doc examples and identifiers ending in `crate` do not count.
            let boundary = before
                .chars()
                .last()
                .is_none_or(|c| !(c.is_alphanumeric() || c == '_'));
            let after = &rest[at + "crate::".len()..];
            if boundary {
                if let Some(group) = after.strip_prefix('{') {
                    let inner = group.split('}').next().unwrap_or("");
                    for item in inner.split(',') {
                        let name: String = item
                            .trim()
                            .chars()
                            .take_while(|c| c.is_alphanumeric() || *c == '_')
                            .collect();
                        if !name.is_empty() {
                            found.push((number + 1, name));
                        }
                    }
                } else {
                    let name: String = after
                        .chars()
                        .take_while(|c| c.is_alphanumeric() || *c == '_')
                        .collect();
                    found.push((number + 1, name));
                }
            }
            rest = after;
        }
    }
    found
}

#[test]
fn no_module_uses_a_layer_above_its_own() {
    let src = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut files = Vec::new();
    sources(&src, &mut files);
    files.sort();
    let mut violations = Vec::new();
    let mut checked = 0;
    for file in &files {
        let relative = file.strip_prefix(&src).unwrap();
        let top = relative
            .components()
            .next()
            .unwrap()
            .as_os_str()
            .to_string_lossy()
            .trim_end_matches(".rs")
            .to_string();
        // The crate root and the binary sit above every layer.
        if top == "lib" || top == "main" {
            continue;
        }
        let own = layer_of(&top).unwrap_or_else(|| {
            panic!(
                "{}: `{top}` is in no layer of ARCHITECTURE.md",
                relative.display()
            )
        });
        checked += 1;
        let text = std::fs::read_to_string(file).unwrap();
        for (line, name) in crate_paths(&text) {
            // Crate-root re-exports (`crate::Result`, `crate::QcarError`) are the error layer.
            let target = match name.as_str() {
                "Result" | "QcarError" => Some(0),
                other => layer_of(other),
            };
            match target {
                Some(t) if t > own => violations.push(format!(
                    "{}:{line}: {top} (layer {own}) uses crate::{name} (layer {t})",
                    relative.display()
                )),
                Some(_) => {}
                None => violations.push(format!(
                    "{}:{line}: crate::{name} is in no layer",
                    relative.display()
                )),
            }
        }
    }
    assert!(checked > 30, "only {checked} files checked");
    assert!(
        violations.is_empty(),
        "upward uses:\n{}",
        violations.join("\n")
    );
}

#[test]
fn the_checker_finds_upward_uses() {
    // The parser behind the rule, on a text that reaches up in every form it handles.
    let text = "use crate::studies::axis;\nuse crate::{model::State, output};\nlet x = crate::cli::run();\n// qcar::not_this\n";
    let names: Vec<String> = crate_paths(text).into_iter().map(|(_, n)| n).collect();
    assert_eq!(names, ["studies", "model", "output", "cli"]);
}
