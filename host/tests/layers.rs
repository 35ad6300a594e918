//! The host's layering rule (`host/src/lib.rs`'s docs), read off the code:
//! every `crate::MODULE` a file names (in `use` lines or paths, outside
//! comments) is checked against the modules its layer may not import.

#![allow(clippy::unwrap_used)]

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

/// The host's layers, bottom first (`host/src/lib.rs`'s docs): a module
/// may import its own layer's modules and the layers below, never above.
const LAYERS: [&[&str]; 8] = [
    // the leaves: files, links, the twin, perception, ONNX, small helpers
    &[
        "atomic_write",
        "bounded_read",
        "cell_file",
        "cell_world",
        "cyclictest",
        "gripper",
        "input",
        "jaka",
        "onnx",
        "perception",
        "plan_stack",
        "plot_font",
        "progress",
        "robot_file",
        "sampling",
        "scene_file",
        "scene_gen",
        "stats",
        "toml_strict",
        "twin",
    ],
    // the pipeline's steps
    &["planner", "reach"],
    &["env"],
    &["train"],
    // the learned methods
    &["methods"],
    &["experiment", "record"],
    &["run", "ui"],
    &["cli"],
];

/// Imports inside one layer that are refused all the same: (importer, imported).
const SIDEWAYS: [(&str, &str); 1] = [("run", "ui")];

fn layer_of(module: &str) -> Option<usize> {
    LAYERS.iter().position(|l| l.contains(&module))
}

fn src() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("src")
}

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        if path.is_dir() {
            rust_files(&path, out);
        } else if path.extension().is_some_and(|e| e == "rs") {
            out.push(path);
        }
    }
}

/// The top-level module a file of `host/src` belongs to (`lib` for lib.rs).
fn module_of(file: &Path) -> String {
    let rel = file.strip_prefix(src()).unwrap();
    let first = rel
        .components()
        .next()
        .unwrap()
        .as_os_str()
        .to_string_lossy()
        .into_owned();
    first.strip_suffix(".rs").map_or(first.clone(), str::to_string)
}

/// The top-level modules `text` names as `crate::NAME` or inside `crate::{...}`.
fn imported_modules(text: &str, known: &BTreeSet<String>) -> BTreeSet<String> {
    let mut out = BTreeSet::new();
    for line in text.lines() {
        let code = line.split("//").next().unwrap_or("");
        let mut rest = code;
        while let Some(i) = rest.find("crate::") {
            rest = &rest[i + "crate::".len()..];
            if let Some(group) = rest.strip_prefix('{') {
                let end = group.find('}').unwrap_or(group.len());
                for name in group[..end].split(|c: char| !(c.is_alphanumeric() || c == '_')) {
                    if known.contains(name) {
                        out.insert(name.to_string());
                    }
                }
            } else {
                let name: String = rest.chars().take_while(|c| c.is_alphanumeric() || *c == '_').collect();
                if known.contains(&name) {
                    out.insert(name);
                }
            }
        }
    }
    out
}

fn known_modules() -> BTreeSet<String> {
    let mut files = Vec::new();
    rust_files(&src(), &mut files);
    files.iter().map(|f| module_of(f)).collect()
}

#[test]
fn every_module_is_in_a_layer() {
    let unplaced: Vec<String> = known_modules()
        .into_iter()
        .filter(|m| !matches!(m.as_str(), "lib" | "main") && layer_of(m).is_none())
        .collect();
    assert!(
        unplaced.is_empty(),
        "modules of host/src in no layer of LAYERS: {unplaced:?}"
    );
}

#[test]
fn every_module_imports_only_downwards() {
    let known = known_modules();
    let mut files = Vec::new();
    rust_files(&src(), &mut files);
    let mut violations = Vec::new();
    for file in &files {
        let module = module_of(file);
        let Some(layer) = layer_of(&module) else {
            continue;
        };
        let text = std::fs::read_to_string(file).unwrap();
        for imported in imported_modules(&text, &known) {
            let up = layer_of(&imported).is_some_and(|l| l > layer);
            let sideways = SIDEWAYS.contains(&(module.as_str(), imported.as_str()));
            if up || sideways {
                violations.push(format!(
                    "{} (in `{module}`) imports `crate::{imported}`",
                    file.strip_prefix(src()).unwrap().display()
                ));
            }
        }
    }
    assert!(
        violations.is_empty(),
        "imports that run back up:\n{}",
        violations.join("\n")
    );
}

#[test]
fn only_the_cli_imports_the_cli() {
    let known = known_modules();
    let mut files = Vec::new();
    rust_files(&src(), &mut files);
    let offenders: Vec<String> = files
        .iter()
        .filter(|f| !matches!(module_of(f).as_str(), "cli" | "lib" | "main"))
        .filter(|f| imported_modules(&std::fs::read_to_string(f).unwrap(), &known).contains("cli"))
        .map(|f| f.strip_prefix(src()).unwrap().display().to_string())
        .collect();
    assert!(
        offenders.is_empty(),
        "library modules that import crate::cli: {offenders:?}"
    );
}

#[test]
fn the_reader_sees_imports_and_skips_comments() {
    let known: BTreeSet<String> = ["cli", "twin", "planner"].iter().map(|s| s.to_string()).collect();
    let text = "use crate::twin::Twin;\n// use crate::cli::Output;\nlet p = crate::{planner::IkMethod, cli};";
    let got = imported_modules(text, &known);
    let want: BTreeSet<String> = ["twin", "planner", "cli"].iter().map(|s| s.to_string()).collect();
    assert_eq!(got, want);
    assert!(imported_modules("/// see crate::cli", &known).is_empty());
}

/// The `super::NAME` modules `text` names outside comments.
fn sibling_modules(text: &str) -> BTreeSet<String> {
    let mut out = BTreeSet::new();
    for line in text.lines() {
        let mut rest = line.split("//").next().unwrap_or("");
        while let Some(i) = rest.find("super::") {
            rest = &rest[i + "super::".len()..];
            let name: String = rest.chars().take_while(|c| c.is_alphanumeric() || *c == '_').collect();
            out.insert(name);
        }
    }
    out
}

#[test]
fn the_driver_traits_know_none_of_their_implementations() {
    // the traits may name the run's errors, nothing else of `run`; the links above them name the implementations
    let implementations = [
        "EmulatedArm",
        "JakaArm",
        "EmulatedGripper",
        "Gripper::",
        "GripperConfig",
        "SimController",
    ];
    for file in ["run/arm_driver.rs", "run/gripper_driver.rs"] {
        let text = std::fs::read_to_string(src().join(file)).unwrap();
        let siblings = sibling_modules(&text);
        assert!(
            siblings.iter().all(|m| m == "error"),
            "{file} imports run's {siblings:?}; a driver trait imports only `super::error`"
        );
        for line in text.lines() {
            let code = line.split("//").next().unwrap_or("");
            for name in implementations {
                assert!(!code.contains(name), "{file} names `{name}`: {line}");
            }
        }
    }
}
