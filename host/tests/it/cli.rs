//! The `twinarm` binary driven as a user drives it: arguments in, JSON on
//! stdout, one error line on stderr, exit codes 0 / 2 / 3.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::path::{Path, PathBuf};

use serde_json::Value;

use crate::cli_common::twinarm;

fn floats(v: &Value) -> Vec<f64> {
    v.as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect()
}

fn shipped_robot_file() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../assets/robot/jaka_zu3.toml")
}

/// The shipped robot file with `from` replaced by `to`, written under the
/// target's temporary directory as `name`.
fn broken_robot_file(name: &str, from: &str, to: &str) -> PathBuf {
    let text = std::fs::read_to_string(shipped_robot_file()).unwrap();
    assert!(text.contains(from));
    let path = Path::new(env!("CARGO_TARGET_TMPDIR")).join(name);
    std::fs::write(&path, text.replacen(from, to, 1)).unwrap();
    path
}

fn tcp_of(joints: &[f64]) -> Vec<f64> {
    let q = joints.iter().map(f64::to_string).collect::<Vec<_>>().join(",");
    let fk = twinarm(&["fk", "--joints", &q]);
    assert_eq!(fk.code, 0, "{}", fk.stderr);
    floats(&fk.json()["tcp"]["position"])
}

#[test]
fn help_lists_the_commands() {
    let r = twinarm(&["--help"]);
    assert_eq!(r.code, 0);
    for cmd in ["fk", "ik", "bench", "--robot", "built-in JAKA Zu3"] {
        assert!(r.stdout.contains(cmd), "--help lacks {cmd}: {}", r.stdout);
    }
}

#[test]
fn unknown_command_is_a_usage_error_with_exit_2() {
    assert_eq!(twinarm(&["fly"]).code, 2);
    assert_eq!(twinarm(&["fk"]).code, 2);
}

#[test]
fn fk_at_zero_gives_the_tcp_computed_by_hand_from_the_urdf() {
    // base (-0.002, 0, -1e-5); shoulder 0.15055 up; 0.248 + 0.228 along x;
    // 0.115 lateral (+y); 0.1175 down; 0.1065 back (-y); tool 0.145 along -y.
    let r = twinarm(&["fk", "--joints", "0,0,0,0,0,0"]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    let j = r.json();
    let tcp = floats(&j["tcp"]["position"]);
    for (got, want) in tcp.iter().zip([0.474, -0.1365, 0.03304]) {
        assert!((got - want).abs() < 1e-4, "tcp {tcp:?}");
    }
    let q = floats(&j["tcp"]["quaternion"]);
    assert!((q.iter().map(|v| v * v).sum::<f64>() - 1.0).abs() < 1e-5);
    assert_eq!(floats(&j["flange"]["position"]).len(), 3);
    let frames = j["frames"].as_array().unwrap();
    assert_eq!(frames.len(), 6);
    assert!(frames.iter().all(|f| floats(f).len() == 3));
    assert!((floats(&frames[0])[2] - 0.15054).abs() < 1e-5);
}

#[test]
fn fk_with_two_joints_asks_for_six_values() {
    twinarm(&["fk", "--joints", "1,2"]).assert_bad_input(&["--joints", "6 comma-separated values", "got 2"]);
}

#[test]
fn fk_refuses_nan_infinity_words_and_joints_beyond_limits() {
    twinarm(&["fk", "--joints", "0,0,NaN,0,0,0"]).assert_bad_input(&["--joints", "value 3", "not a finite number"]);
    twinarm(&["fk", "--joints", "0,0,0,inf,0,0"]).assert_bad_input(&["--joints", "not a finite number"]);
    twinarm(&["fk", "--joints", "0,zero,0,0,0,0"]).assert_bad_input(&["--joints", "not a number"]);
    twinarm(&["fk", "--joints", "0,-1.6,0,0,0,0"]).assert_bad_input(&["--joints", "joint_2", "limits"]);
}

#[test]
fn ik_result_goes_back_to_its_target_through_fk() {
    let r = twinarm(&["ik", "--position", "0.1,0.45,0.05", "--yaw-deg", "30"]);
    assert_eq!(r.code, 0, "{} {}", r.stdout, r.stderr);
    let j = r.json();
    assert_eq!(j["converged"], Value::Bool(true));
    for key in ["position_error_m", "orientation_error_rad", "iterations", "tilt_rad"] {
        assert!(j[key].is_number(), "{key} missing: {j}");
    }
    assert!(j["tilted"].is_boolean());
    let joints = floats(&j["joints"]);
    assert_eq!(joints.len(), 6);
    let tcp = tcp_of(&joints);
    for (got, want) in tcp.iter().zip([0.1, 0.45, 0.05]) {
        assert!((got - want).abs() < 1e-4, "fk(ik) = {tcp:?}");
    }
}

#[test]
fn ik_takes_negative_coordinates_and_a_seed() {
    let r = twinarm(&[
        "ik",
        "--position",
        "-0.1,0.45,0.05",
        "--seed",
        "1.5708,1.5708,-1.5708,1.5708,1.5708,0",
    ]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    let tcp = tcp_of(&floats(&r.json()["joints"]));
    assert!((tcp[0] + 0.1).abs() < 1e-4, "{tcp:?}");
}

#[test]
fn ik_out_of_reach_exits_3_with_the_json_still_printed() {
    let r = twinarm(&["ik", "--position", "2,0,0"]);
    assert_eq!(r.code, 3, "{}", r.stderr);
    let j = r.json();
    assert_eq!(j["converged"], Value::Bool(false));
    assert!(j["position_error_m"].as_f64().unwrap() > 1.0);
}

#[test]
fn ik_refuses_bad_positions_yaws_and_seeds() {
    twinarm(&["ik", "--position", "0.1,0.45"]).assert_bad_input(&["--position", "3 comma-separated values"]);
    twinarm(&["ik", "--position", "0.1,nan,0.05"]).assert_bad_input(&["--position", "not a finite number"]);
    twinarm(&["ik", "--position", "1e30,0,0"]).assert_bad_input(&["--position", "beyond"]);
    twinarm(&["ik", "--position", "0.1,0.45,0.05", "--yaw-deg", "inf"]).assert_bad_input(&["--yaw-deg"]);
    twinarm(&["ik", "--position", "0.1,0.45,0.05", "--seed", "0,0,0,0,0,9"]).assert_bad_input(&["--seed", "joint_6"]);
}

#[test]
fn shipped_robot_file_gives_the_same_fk_as_the_built_in_model() {
    let path = shipped_robot_file();
    let args = ["fk", "--joints", "0.3,1.0,-0.7,2.0,1.1,-0.4"];
    let from_file = twinarm(&[&["--robot", path.to_str().unwrap()], &args[..]].concat());
    assert_eq!(from_file.code, 0, "{}", from_file.stderr);
    assert_eq!(from_file.stdout, twinarm(&args).stdout);
}

#[test]
fn malformed_robot_file_is_refused_naming_the_field() {
    let path = broken_robot_file("wrong_type.toml", "lower_rad = -6.28", "lower_rad = \"thick\"");
    let r = twinarm(&["--robot", path.to_str().unwrap(), "fk", "--joints", "0,0,0,0,0,0"]);
    r.assert_bad_input(&["wrong_type.toml", "line ", "lower_rad = \"thick\"", "invalid type"]);

    let path = broken_robot_file(
        "inverted.toml",
        "lower_rad = -3.05\nupper_rad = 3.05",
        "lower_rad = 3\nupper_rad = -3",
    );
    let r = twinarm(&["ik", "--position", "0.1,0.45,0.05", "--robot", path.to_str().unwrap()]);
    r.assert_bad_input(&["inverted.toml", "joints[2].lower_rad/upper_rad (joint_3)"]);

    let r = twinarm(&["--robot", "/nonexistent/robot.toml", "fk", "--joints", "0,0,0,0,0,0"]);
    r.assert_bad_input(&["/nonexistent/robot.toml", "cannot read"]);
}

#[test]
fn bench_ik_prints_its_figures() {
    let r = twinarm(&["bench", "ik", "--samples", "50", "--seed", "3"]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    let j = r.json();
    assert_eq!(j["samples"].as_u64(), Some(50));
    for key in [
        "success_rate",
        "median_us",
        "p99_us",
        "max_position_error_m",
        "tilted_rate",
        "median_iterations",
    ] {
        assert!(j[key].is_number(), "{key} missing: {j}");
    }
    let rate = j["success_rate"].as_f64().unwrap();
    assert!((0.0..=1.0).contains(&rate));
    assert!(j["median_us"].as_f64().unwrap() <= j["p99_us"].as_f64().unwrap());
    assert_eq!(twinarm(&["bench", "ik", "--samples", "0"]).code, 2);
}

#[test]
fn bench_ik_draws_the_same_targets_for_the_same_seed() {
    let a = twinarm(&["bench", "ik", "--samples", "20", "--seed", "9"]).json();
    let b = twinarm(&["bench", "ik", "--samples", "20", "--seed", "9"]).json();
    for key in [
        "success_rate",
        "max_position_error_m",
        "tilted_rate",
        "median_iterations",
    ] {
        assert_eq!(a[key], b[key], "{key}");
    }
}
