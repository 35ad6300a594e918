//! `twinarm scene generate` and `twinarm scene check` driven as a user drives
//! them: generate to a file, check it; hand-written bad files exit 2 naming
//! the problem.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::path::{Path, PathBuf};

use serde_json::Value;

use crate::cli_common::{Run, twinarm};

/// `text` written under the target's temporary directory as `name`.
fn file(name: &str, text: &str) -> PathBuf {
    let path = Path::new(env!("CARGO_TARGET_TMPDIR")).join(name);
    std::fs::write(&path, text).unwrap();
    path
}

fn check(path: &Path) -> Run {
    twinarm(&["scene", "check", path.to_str().unwrap()])
}

/// A valid scene file: two cubes and the paper's obstacles, compact JSON,
/// with `cube1` as the second cube's text.
fn scene_with(cube1: &str) -> String {
    format!(
        r#"{{"cubes": [{{"id": 0, "xy_m": [0.0, 0.40], "yaw_rad": 0.1}}, {cube1}],
  "obstacles": [{{"xy_m": [-0.10, 0.45], "yaw_rad": 0.0}}, {{"xy_m": [0.10, 0.45], "yaw_rad": 0.0}}]}}
"#
    )
}

#[test]
fn a_generated_scene_checks_valid() {
    for mode in ["paper", "random-obstacles"] {
        let g = twinarm(&["scene", "generate", "--seed", "3", "--mode", mode]);
        assert_eq!(g.code, 0, "{}", g.stderr);
        let path = file(&format!("generated-{mode}.json"), &g.stdout);
        let c = check(&path);
        assert_eq!(c.code, 0, "{}", c.stderr);
        let j: Value = serde_json::from_str(&c.stdout).unwrap();
        assert_eq!(j, serde_json::json!({"cubes": 7, "obstacles": 2, "valid": true}));
    }
}

#[test]
fn the_same_seed_gives_the_same_bytes_and_another_seed_differs() {
    let a = twinarm(&["scene", "generate", "--seed", "7"]);
    let b = twinarm(&["scene", "generate", "--seed", "7", "--mode", "paper"]);
    assert_eq!(a.code, 0, "{}", a.stderr);
    assert_eq!(a.stdout, b.stdout);
    assert!(a.stdout.ends_with("}\n"));
    assert_ne!(a.stdout, twinarm(&["scene", "generate", "--seed", "8"]).stdout);
    assert_ne!(
        a.stdout,
        twinarm(&["scene", "generate", "--seed", "7", "--mode", "random-obstacles"]).stdout
    );
}

#[test]
fn the_shipped_cell_file_gives_the_same_scene_as_the_built_in_cell() {
    let cell = Path::new(env!("CARGO_MANIFEST_DIR")).join("../assets/cell/paper.toml");
    let cell = cell.to_str().unwrap();
    let from_file = twinarm(&["scene", "generate", "--seed", "2", "--cell", cell]);
    assert_eq!(from_file.code, 0, "{}", from_file.stderr);
    assert_eq!(from_file.stdout, twinarm(&["scene", "generate", "--seed", "2"]).stdout);
    let path = file("with-cell.json", &from_file.stdout);
    assert_eq!(
        twinarm(&["scene", "check", path.to_str().unwrap(), "--cell", cell]).code,
        0
    );
}

#[test]
fn overlapping_cubes_are_refused_naming_both() {
    let path = file(
        "overlap.json",
        &scene_with(r#"{"id": 1, "xy_m": [0.02, 0.41], "yaw_rad": 0.7}"#),
    );
    check(&path).assert_bad_input(&["overlap.json", "cubes[0] and cubes[1] overlap"]);
    let path = file(
        "in-obstacle.json",
        &scene_with(r#"{"id": 1, "xy_m": [0.11, 0.46], "yaw_rad": 0.0}"#),
    );
    check(&path).assert_bad_input(&["in-obstacle.json", "cubes[1] and obstacles[1] overlap"]);
}

#[test]
fn a_cube_off_the_table_is_refused() {
    let path = file(
        "off-table.json",
        &scene_with(r#"{"id": 1, "xy_m": [0.2, 0.595], "yaw_rad": 0.0}"#),
    );
    check(&path).assert_bad_input(&["off-table.json", "cubes[1]: footprint is not wholly on the table"]);
}

#[test]
fn malformed_json_is_refused_with_line_and_column() {
    let text = scene_with(r#"{"id": 1, "xy_m": [0.2, 0.5] "yaw_rad": 0.0}"#);
    let path = file("malformed.json", &text);
    check(&path).assert_bad_input(&["malformed.json", "line 1, column ", "expected `,` or `}`"]);
    let path = file("truncated.json", &text[..40]);
    check(&path).assert_bad_input(&["truncated.json", "EOF while parsing"]);
}

#[test]
fn a_null_or_string_coordinate_is_refused_naming_the_field() {
    let path = file(
        "null.json",
        &scene_with(r#"{"id": 1, "xy_m": [null, 0.5], "yaw_rad": 0.0}"#),
    );
    check(&path).assert_bad_input(&["null.json", "at cubes[1].xy_m[0]", "invalid type: null, expected f32"]);
    let path = file(
        "nan.json",
        &scene_with(r#"{"id": 1, "xy_m": [0.2, 0.5], "yaw_rad": "NaN"}"#),
    );
    check(&path).assert_bad_input(&["nan.json", "at cubes[1].yaw_rad", "invalid type: string \"NaN\""]);
    let path = file("missing.json", &scene_with(r#"{"id": 1, "xy_m": [0.2, 0.5]}"#));
    check(&path).assert_bad_input(&["missing.json", "at cubes[1]", "missing field `yaw_rad`"]);
}

#[test]
fn a_missing_scene_or_cell_file_and_bad_arguments_exit_2() {
    twinarm(&["scene", "check", "/nonexistent/s.json"]).assert_bad_input(&["/nonexistent/s.json", "cannot read"]);
    twinarm(&["scene", "generate", "--seed", "1", "--cell", "/nonexistent/c.toml"])
        .assert_bad_input(&["cell file /nonexistent/c.toml", "cannot read"]);
    let cell = file("bad-cell.toml", "cubes_per_group = 7\n");
    twinarm(&["scene", "generate", "--seed", "1", "--cell", cell.to_str().unwrap()])
        .assert_bad_input(&["bad-cell.toml", "missing field"]);
    for args in [
        &["scene", "generate"][..],
        &["scene", "generate", "--seed", "-1"],
        &["scene", "generate", "--seed", "x"],
        &["scene", "generate", "--seed", "1", "--mode", "fancy"],
        &["scene", "check"],
        &["scene", "fly"],
    ] {
        let r = twinarm(args);
        assert_eq!(r.code, 2, "{args:?}: {}", r.stderr);
        assert!(r.stdout.is_empty(), "{args:?}: {}", r.stdout);
    }
}

#[test]
fn a_cell_too_small_for_its_cubes_exits_2_saying_so() {
    let shipped =
        std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("../assets/cell/paper.toml")).unwrap();
    let from = "[picking_area]\nmin_xy_m = [-0.25, 0.35]\nmax_xy_m = [0.25, 0.55]";
    assert!(shipped.contains(from));
    let tiny = shipped.replacen(
        from,
        "[picking_area]\nmin_xy_m = [-0.05, 0.35]\nmax_xy_m = [0.05, 0.40]",
        1,
    );
    let cell = file("tiny-cell.toml", &tiny);
    twinarm(&["scene", "generate", "--seed", "1", "--cell", cell.to_str().unwrap()]).assert_bad_input(&[
        "scene generate --seed 1",
        "cannot place cube",
        "too crowded for 7 cubes",
    ]);
}
