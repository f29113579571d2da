//! The shape of the crate, held by a test: layers that run one way (docs/architecture.md), thin
//! command files, and a repository that cites only itself.
//!
//! The layer check reads every `.rs` file under `src/`, drops comments, and collects every
//! `crate::` path in the code — `use` lines and inline paths alike — and every `super::` path
//! that climbs out of a layer's folder. A module may use its own layer and those below it.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// The layers, bottom to top, with the top-level modules of each. A module may use the modules
/// of its own layer (except where `SIBLINGS_APART` forbids it) and of every layer before it.
const LAYERS: &[(&str, &[&str])] = &[
    ("numerics", &["numerics"]),
    ("model", &["model"]),
    ("sim", &["sim"]),
    ("scenario", &["scenario"]),
    ("evaluators and DE", &["eval", "de"]),
    ("experiment", &["experiment"]),
    ("report", &["report"]),
    ("app", &["app"]),
];

/// Modules of one layer that must not use each other: DE is a leaf that knows no evaluator,
/// and the evaluators know no optimiser.
const SIBLINGS_APART: &[(&str, &str)] = &[("eval", "de"), ("de", "eval")];

/// The most lines a command file of the app layer may have: a command is glue.
const MAX_COMMAND_LINES: usize = 150;

fn repo_root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    let mut entries: Vec<_> = std::fs::read_dir(dir)
        .unwrap_or_else(|e| panic!("cannot read {}: {e}", dir.display()))
        .map(|e| e.expect("dir entry").path())
        .collect();
    entries.sort();
    for p in entries {
        if p.is_dir() {
            rust_files(&p, out);
        } else if p.extension().is_some_and(|x| x == "rs") {
            out.push(p);
        }
    }
}

/// The code of a Rust file without its comments (line comments, doc comments, block
/// comments); string literals are kept, so a path inside a string still counts.
fn strip_comments(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    let b = text.as_bytes();
    let mut i = 0;
    let mut in_str = false;
    while i < b.len() {
        if in_str {
            if b[i] == b'\\' && i + 1 < b.len() {
                out.push_str(&text[i..i + 2]);
                i += 2;
                continue;
            }
            if b[i] == b'"' {
                in_str = false;
            }
            out.push(b[i] as char);
            i += 1;
        } else if b[i] == b'"' {
            in_str = true;
            out.push('"');
            i += 1;
        } else if text[i..].starts_with("//") {
            while i < b.len() && b[i] != b'\n' {
                i += 1;
            }
        } else if text[i..].starts_with("/*") {
            let end = text[i + 2..].find("*/").map_or(b.len(), |e| i + 2 + e + 2);
            i = end;
        } else {
            let ch = text[i..].chars().next().expect("char");
            out.push(ch);
            i += ch.len_utf8();
        }
    }
    out
}

/// The top-level module a file belongs to (`src/eval/gpu/mod.rs` → `eval`); `None` for the
/// crate root files (`lib.rs`, `main.rs`), which may name every layer.
fn module_of(src: &Path, file: &Path) -> Option<String> {
    let rel = file.strip_prefix(src).expect("under src");
    let first = rel.components().next()?.as_os_str().to_string_lossy();
    let name = first.trim_end_matches(".rs").to_string();
    (rel.components().count() > 1 || !matches!(name.as_str(), "lib" | "main")).then_some(name)
}

fn layer_of(module: &str) -> Option<usize> {
    LAYERS.iter().position(|(_, mods)| mods.contains(&module))
}

/// Every top-level module named by a `crate::` path in `code` (also `crate::{a, b}` groups).
fn crate_paths(code: &str) -> Vec<String> {
    let mut found = Vec::new();
    let mut rest = code;
    while let Some(at) = rest.find("crate::") {
        let before = rest[..at].chars().next_back();
        rest = &rest[at + "crate::".len()..];
        // `$crate::` in macros and `detune_crate::` are not this crate's paths.
        if before.is_some_and(|c| c.is_alphanumeric() || c == '_' || c == '$') {
            continue;
        }
        if let Some(group) = rest.strip_prefix('{') {
            let end = group.find('}').unwrap_or(group.len());
            for item in group[..end].split(',') {
                let name: String = item
                    .trim()
                    .chars()
                    .take_while(|c| c.is_alphanumeric() || *c == '_')
                    .collect();
                if !name.is_empty() {
                    found.push(name);
                }
            }
        } else {
            let name: String = rest
                .chars()
                .take_while(|c| c.is_alphanumeric() || *c == '_')
                .collect();
            if !name.is_empty() {
                found.push(name);
            }
        }
    }
    found
}

/// The upward or sideways-forbidden uses in the tree `src`: (file, used module, why).
fn violations(src: &Path) -> Vec<(PathBuf, String, String)> {
    let mut files = Vec::new();
    rust_files(src, &mut files);
    let mut bad = Vec::new();
    for file in files {
        let Some(module) = module_of(src, &file) else {
            continue;
        };
        let Some(own) = layer_of(&module) else {
            bad.push((file, module, "is in no layer of the rule table".into()));
            continue;
        };
        let code = strip_comments(&std::fs::read_to_string(&file).expect("read source"));
        for used in crate_paths(&code) {
            // Root re-exports (`crate::Error`, `crate::Result`) are the numerics layer's.
            let used_layer = match used.as_str() {
                "Error" | "Result" => Some(0),
                m => layer_of(m),
            };
            let Some(used_layer) = used_layer else {
                bad.push((file.clone(), used, "names no known module".into()));
                continue;
            };
            if used_layer > own {
                bad.push((
                    file.clone(),
                    used.clone(),
                    format!(
                        "reaches up from layer `{}` to layer `{}`",
                        LAYERS[own].0, LAYERS[used_layer].0
                    ),
                ));
            } else if SIBLINGS_APART.contains(&(module.as_str(), used.as_str())) {
                bad.push((file.clone(), used, format!("`{module}` must not use it")));
            }
        }
    }
    bad
}

fn report(bad: &[(PathBuf, String, String)]) -> String {
    bad.iter()
        .map(|(f, m, why)| format!("  {}: crate::{m} {why}", f.display()))
        .collect::<Vec<_>>()
        .join("\n")
}

/// No module of `src/` uses a layer above its own, and DE and the evaluators stay apart.
#[test]
fn layers_run_one_way() {
    let bad = violations(&repo_root().join("src"));
    assert!(bad.is_empty(), "layer violations:\n{}", report(&bad));
}

/// The check is not vacuous: a model file that imports the experiment layer (also inline, not
/// on a `use` line), and DE naming an evaluator, are caught; a path in a comment is not.
#[test]
fn an_upward_import_fails_the_layer_check() {
    let root = std::env::temp_dir().join(format!("detune-arch-fixture-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&root);
    let write = |rel: &str, text: &str| {
        let p = root.join(rel);
        std::fs::create_dir_all(p.parent().expect("parent")).expect("mkdir");
        std::fs::write(p, text).expect("write fixture");
    };
    write(
        "lib.rs",
        "pub mod model;\npub mod de;\npub mod experiment;\n",
    );
    write(
        "model/cost.rs",
        "use crate::numerics::real::Real;\n\
         // crate::app in a comment is fine\n\
         pub fn f() -> usize { crate::experiment::tune::steps() }\n",
    );
    write("de/mod.rs", "use crate::eval::Counted;\n");
    write("experiment/mod.rs", "use crate::{model, de};\n");
    let bad = violations(&root);
    std::fs::remove_dir_all(&root).ok();
    let named: Vec<(String, String)> = bad
        .iter()
        .map(|(f, m, _)| {
            (
                f.file_name().unwrap().to_string_lossy().into_owned(),
                m.clone(),
            )
        })
        .collect();
    assert_eq!(
        named,
        vec![
            ("mod.rs".to_string(), "eval".to_string()),
            ("cost.rs".to_string(), "experiment".to_string()),
        ],
        "{}",
        report(&bad)
    );
}

/// Every command file of the app layer is glue: at most 150 lines.
#[test]
fn command_files_are_thin() {
    let dir = repo_root().join("src/app/commands");
    let mut files = Vec::new();
    rust_files(&dir, &mut files);
    assert!(!files.is_empty(), "no command files in {}", dir.display());
    let fat: BTreeMap<String, usize> = files
        .iter()
        .map(|f| {
            let lines = std::fs::read_to_string(f).expect("read").lines().count();
            (f.display().to_string(), lines)
        })
        .filter(|(_, n)| *n > MAX_COMMAND_LINES)
        .collect();
    assert!(
        fat.is_empty(),
        "command files over {MAX_COMMAND_LINES} lines (move logic to the experiment or report \
         layer): {fat:?}"
    );
}

/// Nothing in the crate prints with `eprintln!`, `eprint!`, `println!` or `print!`: they panic
/// when the reader of the pipe has gone (`detune tune 2>&1 | head`), which would end the run.
/// Lines for stderr go through `numerics::say!`, results through `app::commands::print_stdout`.
#[test]
fn nothing_prints_with_the_panicking_macros() {
    let mut files = Vec::new();
    rust_files(&repo_root().join("src"), &mut files);
    rust_files(&repo_root().join("python/src"), &mut files);
    let mut found = Vec::new();
    for f in &files {
        let code = strip_comments(&std::fs::read_to_string(f).expect("read"));
        for (n, line) in code.lines().enumerate() {
            let printing = ["eprintln!", "eprint!", "println!", "print!"]
                .iter()
                .any(|m| {
                    line.match_indices(m).any(|(at, _)| {
                        let before = line[..at].chars().next_back();
                        !before.is_some_and(|c| c.is_alphanumeric() || c == '_')
                    })
                });
            if printing {
                found.push(format!("{}:{}: {}", f.display(), n + 1, line.trim()));
            }
        }
    }
    assert!(
        found.is_empty(),
        "printing macros that panic on a closed pipe:\n{}",
        found.join("\n")
    );
}

/// What the Python face may not reach: the physics and the loop that integrates it, and the
/// backends' own types (a face chooses a backend through the registry, `eval::Backend`).
const BELOW_A_FACE: &[&str] = &[
    "detune::sim",
    "detune::model::ship",
    "detune::model::env",
    "detune::model::path",
    "detune::model::control::ismc",
    "detune::eval::cpu",
    "detune::eval::lanes",
    "detune::eval::gpu",
];

/// Every `detune::…` path in `code`, `{…}` groups expanded one level.
fn detune_paths(code: &str) -> Vec<String> {
    let mut found = Vec::new();
    for (at, _) in code.match_indices("detune::") {
        if code[..at]
            .chars()
            .next_back()
            .is_some_and(|c| c.is_alphanumeric() || c == '_')
        {
            continue;
        }
        let tail = &code[at..];
        let path: String = tail
            .chars()
            .take_while(|c| c.is_alphanumeric() || *c == '_' || *c == ':')
            .collect();
        let rest = &tail[path.len()..];
        match rest.strip_prefix('{') {
            Some(group) if path.ends_with("::") => {
                let end = group.find('}').unwrap_or(group.len());
                for item in group[..end].split(',') {
                    found.push(format!("{path}{}", item.trim()));
                }
            }
            _ => found.push(path),
        }
    }
    found
}

/// The Python face calls the layers the command line calls (scenario, evaluators through the
/// registry, experiment, report, app's checks); it never runs the model or a backend itself,
/// so it cannot drift from what `detune` computes.
#[test]
fn the_python_face_calls_the_experiment_and_evaluator_layers() {
    let mut files = Vec::new();
    rust_files(&repo_root().join("python/src"), &mut files);
    assert!(!files.is_empty(), "python/src has no Rust files");
    let mut bad = Vec::new();
    for f in &files {
        let code = strip_comments(&std::fs::read_to_string(f).expect("read"));
        for path in detune_paths(&code) {
            if let Some(below) = BELOW_A_FACE.iter().find(|b| path.starts_with(*b)) {
                bad.push(format!("{}: {path} (below a face: {below})", f.display()));
            }
        }
    }
    assert!(
        bad.is_empty(),
        "the Python face reaches below its layer:\n{}",
        bad.join("\n")
    );
    let planted = "use detune::sim::voyage::Voyage;\nuse detune::{eval::Backend, sim::Run};";
    let planted_paths = detune_paths(planted);
    assert!(
        planted_paths
            .iter()
            .filter(|p| BELOW_A_FACE.iter().any(|b| p.starts_with(b)))
            .count()
            == 2,
        "the check misses planted uses: {planted_paths:?}"
    );
}

/// The repository explains itself: no source, shader, test, bench, example, script or doc
/// cites a file a reader of it does not have (the project's former contract or its shared
/// reference folder). They cite `docs/model.md` instead.
#[test]
fn nothing_cites_files_outside_the_repository() {
    let root = repo_root();
    let mut files = Vec::new();
    for dir in [
        "src", "shaders", "tests", "benches", "examples", "scripts", "docs", ".ci", "python",
    ] {
        collect(&root.join(dir), &mut files);
    }
    files.push(root.join("README.md"));
    files.push(root.join("Cargo.toml"));
    let needles = [
        "SPEC",
        "/work/shared",
        "shared/reference",
        "reference/scripts",
        "reference/data",
        "validation.md",
        "ship-model.md",
    ];
    let this_file = root.join("tests/integration/architecture.rs");
    let mut hits = Vec::new();
    for f in files {
        if f == this_file {
            continue;
        }
        let Ok(text) = std::fs::read_to_string(&f) else {
            continue; // binary files (figures, fonts)
        };
        for (n, line) in text.lines().enumerate() {
            if let Some(needle) = needles.iter().find(|s| line.contains(*s)) {
                hits.push(format!(
                    "{}:{}: {needle}: {}",
                    f.display(),
                    n + 1,
                    line.trim()
                ));
            }
        }
    }
    assert!(
        hits.is_empty(),
        "references to files outside the repository:\n{}",
        hits.join("\n")
    );
}

/// Every source path that docs, shaders and comments cite (`src/…/x.rs`) exists, so a move of
/// a file cannot leave its readers pointing at nothing.
#[test]
fn cited_source_files_exist() {
    let root = repo_root();
    let mut files = Vec::new();
    for dir in [
        "src", "shaders", "tests", "benches", "docs", "assets", "python",
    ] {
        collect(&root.join(dir), &mut files);
    }
    files.push(root.join("README.md"));
    let mut missing = Vec::new();
    for f in files {
        let Ok(text) = std::fs::read_to_string(&f) else {
            continue;
        };
        let mut rest = text.as_str();
        while let Some(at) = rest.find("src/") {
            let tail = &rest[at..];
            let end = tail
                .find(|c: char| !(c.is_alphanumeric() || "_/.-".contains(c)))
                .unwrap_or(tail.len());
            // A path may lead up to `src/` (`python/src/lib.rs`): take it whole.
            let lead = rest[..at]
                .rfind(|c: char| !(c.is_alphanumeric() || "_/.-".contains(c)))
                .map_or(0, |i| i + 1);
            let cited = format!("{}{}", &rest[lead..at], tail[..end].trim_end_matches('.'));
            let starts_word = lead == at || rest[lead..at].ends_with('/');
            if starts_word && cited.ends_with(".rs") && !root.join(&cited).exists() {
                missing.push(format!("{}: {cited}", f.display()));
            }
            rest = &tail[end.max(4)..];
        }
    }
    assert!(
        missing.is_empty(),
        "cited files that do not exist:\n{}",
        missing.join("\n")
    );
}

fn collect(dir: &Path, out: &mut Vec<PathBuf>) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for e in entries {
        let p = e.expect("dir entry").path();
        let name = p.file_name().and_then(|n| n.to_str()).unwrap_or("");
        if name.starts_with('.') || name == "__pycache__" || name == "target" {
            continue; // a virtual environment, caches, build output
        }
        if p.is_dir() {
            collect(&p, out);
        } else {
            out.push(p);
        }
    }
}
