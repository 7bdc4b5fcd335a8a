//! The layer rule of ARCHITECTURE.md: every module of the library uses only its own layer
//! and the layers below it. This test reads each source file's `crate::` and `super::`
//! paths (in `use` declarations, groups spread over lines, and inline) and fails on any
//! that reaches up; it also keeps file writing in `output` (and reading configuration in
//! `model::config`), printing and flag names in `cli`.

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

fn ident(text: &str) -> String {
    text.trim_start()
        .chars()
        .take_while(|c| c.is_alphanumeric() || *c == '_')
        .collect()
}

/// The first identifier of each top-level item of a `{...}` group starting at `text[0]`
/// (nested groups belong to their item).
fn group_items(text: &str) -> Vec<String> {
    let mut items = Vec::new();
    let mut depth = 0;
    let mut start = 1;
    for (i, c) in text.char_indices() {
        match c {
            '{' => depth += 1,
            '}' | ',' if depth == 1 => {
                let name = ident(&text[start..i]);
                if !name.is_empty() {
                    items.push(name);
                }
                start = i + 1;
                if c == '}' {
                    break;
                }
            }
            '}' => depth -= 1,
            _ => {}
        }
    }
    items
}

fn line_of(text: &str, at: usize) -> usize {
    text[..at].matches('\n').count() + 1
}

fn word_boundary_before(text: &str, at: usize) -> bool {
    text[..at]
        .chars()
        .last()
        .is_none_or(|c| !(c.is_alphanumeric() || c == '_' || c == ':'))
}

/// The top-level modules a source text names, with their line numbers: `crate::NAME`,
/// each member of a `crate::{..}` group, and `super::..::NAME` paths that climb to the
/// crate root from the module at `module` (its path below `src`, e.g. `[backend, gpu]`).
fn crate_paths(text: &str, module: &[String]) -> Vec<(usize, String)> {
    let mut found = Vec::new();
    let named = |after: &str| -> Vec<String> {
        if after.starts_with('{') {
            group_items(after)
        } else {
            vec![ident(after)]
        }
    };
    for (at, _) in text.match_indices("crate::") {
        if !word_boundary_before(text, at) {
            continue;
        }
        let line = line_of(text, at);
        for name in named(&text[at + "crate::".len()..]) {
            found.push((line, name));
        }
    }
    for (at, _) in text.match_indices("super::") {
        if !word_boundary_before(text, at) {
            continue;
        }
        let mut rest = &text[at..];
        let mut up = 0;
        while let Some(r) = rest.strip_prefix("super::") {
            up += 1;
            rest = r;
        }
        // Climbing to the crate root makes the next names top-level modules.
        if up >= module.len() {
            let line = line_of(text, at);
            for name in named(rest) {
                found.push((line, name));
            }
        }
    }
    found
}

/// The module path of a source file below `src`: `backend/gpu/mod.rs` -> `[backend, gpu]`.
fn module_path(relative: &Path) -> Vec<String> {
    let mut parts: Vec<String> = relative
        .iter()
        .map(|c| c.to_string_lossy().trim_end_matches(".rs").to_string())
        .collect();
    if parts.last().is_some_and(|p| p == "mod") {
        parts.pop();
    }
    parts
}

/// Source text without comments, so that documentation may mention what code may not use.
fn code_only(text: &str) -> String {
    text.lines()
        .map(|l| match l.find("//") {
            Some(i) => &l[..i],
            None => l,
        })
        .collect::<Vec<_>>()
        .join("\n")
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
        let module = module_path(relative);
        let top = module[0].clone();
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
        for (line, name) in crate_paths(&text, &module) {
            // Crate-root re-exports (`crate::Result`, `crate::QcarError`) are the error layer.
            let target = match name.as_str() {
                "Result" | "QcarError" => Some(0),
                other => layer_of(other),
            };
            match target {
                Some(t) if t > own => violations.push(format!(
                    "{}:{line}: {top} (layer {own}) uses {name} (layer {t})",
                    relative.display()
                )),
                Some(_) => {}
                None => violations.push(format!(
                    "{}:{line}: {name} is in no layer",
                    relative.display()
                )),
            }
        }
        // What only some rooms may do.
        let code = code_only(&text);
        let path = relative.to_string_lossy();
        // output writes, config reads the user's file, host reads /proc for the memory.
        let writes_files =
            path.starts_with("output") || path == "model/config.rs" || path == "backend/host.rs";
        if !writes_files && (code.contains("std::fs") || code.contains("File::")) {
            violations.push(format!("{path}: touches files outside output"));
        }
        if top != "cli" && (code.contains("println!") || code.contains("eprintln!")) {
            violations.push(format!("{path}: prints outside cli"));
        }
        if top != "cli" && code.contains("\"--") {
            violations.push(format!("{path}: names a command-line flag outside cli"));
        }
    }
    assert!(checked > 30, "only {checked} files checked");
    assert!(
        violations.is_empty(),
        "upward uses:\n{}",
        violations.join("\n")
    );
}

/// wgpu's types stay inside the GPU engine: no other module names them, so that no
/// signature outside it shows one.
#[test]
fn wgpu_is_named_only_inside_backend_gpu() {
    let src = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut files = Vec::new();
    sources(&src, &mut files);
    let gpu = src.join("backend").join("gpu");
    let outside: Vec<String> = files
        .iter()
        .filter(|f| !f.starts_with(&gpu))
        .filter(|f| code_only(&std::fs::read_to_string(f).unwrap()).contains("wgpu::"))
        .map(|f| f.strip_prefix(&src).unwrap().display().to_string())
        .collect();
    assert!(
        files.iter().any(|f| f.starts_with(&gpu)),
        "no GPU engine found"
    );
    assert!(
        outside.is_empty(),
        "wgpu named outside backend/gpu: {outside:?}"
    );
}

#[test]
fn the_checker_finds_upward_uses() {
    // The parser behind the rule, on a text that reaches up in every form it handles.
    let text = "use crate::studies::axis;\nuse crate::{\n    model::{State, Excitation},\n    output,\n};\nlet x = crate::cli::run();\nuse super::super::backend::Pool;\n// qcar::not_this\n";
    let module = ["model".to_string(), "dynamics".to_string()];
    let names: Vec<String> = crate_paths(text, &module)
        .into_iter()
        .map(|(_, n)| n)
        .collect();
    assert_eq!(names, ["studies", "model", "output", "cli", "backend"]);
    // `super::` within the layer names no top-level module.
    let inner: Vec<String> = crate_paths("use super::kernel::Block;", &module)
        .into_iter()
        .map(|(_, n)| n)
        .collect();
    assert!(inner.is_empty(), "{inner:?}");
}

/// The repository stands alone: the code, shaders, tests and documents cite the model's
/// specification as `docs/model.md`, each cited section (`docs/model.md, "Road input"`)
/// is one of its headings, and nothing cites a specification outside the repository.
#[test]
fn citations_of_the_model_name_sections_of_docs_model_md() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let model = std::fs::read_to_string(root.join("docs/model.md")).unwrap();
    let headings: Vec<&str> = model
        .lines()
        .filter_map(|l| l.strip_prefix("## "))
        .collect();
    let mut files = Vec::new();
    for dir in ["src", "tests", "benches", "shaders", "docs", "python"] {
        let dir = root.join(dir);
        if dir.exists() {
            all_files(&dir, &mut files);
        }
    }
    files.extend(["README.md", "CHANGELOG.md", "ARCHITECTURE.md"].map(|f| root.join(f)));
    // Spelt in two halves, so this file does not cite it itself.
    let outside = concat!("physics", ".md");
    let (mut cited, mut wrong) = (0, Vec::new());
    for path in files {
        let Ok(text) = std::fs::read_to_string(&path) else {
            continue;
        };
        let name = path.strip_prefix(root).unwrap().display().to_string();
        if text.contains(outside) {
            wrong.push(format!(
                "{name} cites {outside}, which is not in the repository"
            ));
        }
        // The model page, a comma and the quoted section (it may follow a line break).
        let flat = text
            .replace("\n//! ", " ")
            .replace("\n/// ", " ")
            .replace("\n// ", " ");
        let mut rest = flat.as_str();
        while let Some(at) = rest.find("docs/model.md, \"") {
            rest = &rest[at + "docs/model.md, \"".len()..];
            let section = &rest[..rest.find('"').unwrap_or(rest.len())];
            cited += 1;
            if !headings.iter().any(|h| h.starts_with(section)) {
                wrong.push(format!(
                    "{name} cites a section \"{section}\" that docs/model.md lacks"
                ));
            }
        }
    }
    assert!(wrong.is_empty(), "{}", wrong.join("\n"));
    assert!(
        cited >= 10,
        "only {cited} section citations found: is the pattern right?"
    );
}

fn all_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        if path.is_dir() {
            all_files(&path, out);
        } else {
            out.push(path);
        }
    }
}
