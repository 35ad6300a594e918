//! `twinarm experiment`, `plan`, `check` and `reach` driven as a user drives
//! them: the paper's protocol prints its table and writes per-task records;
//! a plan is screened and names its colliding pair; bad input exits 2.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::path::{Path, PathBuf};

use serde_json::Value;

use crate::cli_common::twinarm;

fn tmp(name: &str) -> PathBuf {
    Path::new(env!("CARGO_TARGET_TMPDIR")).join(name)
}

fn scene_file(seed: &str) -> PathBuf {
    let r = twinarm(&["scene", "generate", "--seed", seed]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    let p = tmp(&format!("experiment-cli-scene-{seed}.json"));
    std::fs::write(&p, r.stdout).unwrap();
    p
}

#[test]
fn the_ik_experiment_prints_the_table_and_writes_every_task() {
    let json = tmp("experiment-cli-ik.json");
    let r = twinarm(&[
        "experiment",
        "--no-record",
        "--method",
        "ik",
        "--groups",
        "2",
        "--json",
        json.to_str().unwrap(),
    ]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    assert!(
        r.stdout
            .contains("| IK (CCD) | paper, physical cell | 43 % | 43 % | 3 |"),
        "{}",
        r.stdout
    );
    assert!(r.stdout.contains("| IK (CCD) | twinarm, twin |"), "{}", r.stdout);
    let report: Value = serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    let tasks = report["tasks"].as_array().unwrap();
    assert_eq!(tasks.len(), 14);
    for t in tasks {
        for key in [
            "group",
            "cube",
            "collided",
            "first_attempt_success",
            "placing_error_mm",
            "plan_time_us",
            "pair",
        ] {
            assert!(t.get(key).is_some(), "missing {key} in {t}");
        }
        // a collided task names its pair; a clear one does not
        assert_eq!(t["collided"].as_bool().unwrap(), !t["pair"].is_null(), "{t}");
        if t["first_attempt_success"].as_bool().unwrap() {
            assert!(t["placing_error_mm"].as_f64().unwrap() <= 50.0);
        }
    }
    // the same run twice gives the same outcomes (timings aside)
    let again = tmp("experiment-cli-ik-again.json");
    twinarm(&[
        "experiment",
        "--no-record",
        "--groups",
        "2",
        "--json",
        again.to_str().unwrap(),
    ]);
    let b: Value = serde_json::from_str(&std::fs::read_to_string(&again).unwrap()).unwrap();
    let outcome = |v: &Value| -> Vec<(Value, Value, Value)> {
        v["tasks"]
            .as_array()
            .unwrap()
            .iter()
            .map(|t| (t["cube"].clone(), t["collided"].clone(), t["pair"].clone()))
            .collect()
    };
    assert_eq!(outcome(&report), outcome(&b));
}

#[test]
fn the_rl_method_runs_and_bad_arguments_exit_2() {
    let r = twinarm(&[
        "experiment",
        "--no-record",
        "--method",
        "rl",
        "--groups",
        "1",
        "--tries",
        "2",
    ]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    assert!(r.stdout.contains("| RL (PPO) | twinarm, twin |"), "{}", r.stdout);
    assert!(r.stdout.contains("7 tasks;"), "{}", r.stdout);
    let r = twinarm(&[
        "experiment",
        "--no-record",
        "--method",
        "adaptive",
        "--groups",
        "1",
        "--policy",
        "/nonexistent.int8.onnx",
    ]);
    r.assert_bad_input(&["--policy", "/nonexistent.int8.onnx"]);
    assert_eq!(twinarm(&["experiment", "--groups", "0"]).code, 2);
    assert_eq!(twinarm(&["experiment", "--scenes", "moon"]).code, 2);
}

#[test]
fn a_plan_is_screened_and_reports_a_certified_path_or_the_colliding_pair() {
    let scene = scene_file("3");
    let r = twinarm(&[
        "plan",
        "--scene",
        scene.to_str().unwrap(),
        "--cube",
        "0",
        "--method",
        "ik",
    ]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    let v: Value = serde_json::from_str(&r.stdout).unwrap();
    assert!(v["plan"]["segments"].as_array().unwrap().len() >= 8);
    assert!(v["trajectory"].as_array().unwrap().len() > 10);
    match v["screening"]["result"].as_str().unwrap() {
        "certified" => assert!(v["screening"]["placing_error_mm"].as_f64().unwrap() < 1.0),
        "collision" => assert_eq!(v["screening"]["pair"].as_array().unwrap().len(), 2),
        other => panic!("unexpected screening {other}"),
    }
    let r = twinarm(&["plan", "--scene", scene.to_str().unwrap(), "--cube", "42"]);
    assert_eq!(r.code, 2);
    assert!(r.stderr.contains("no cube 42"), "{}", r.stderr);
}

#[test]
fn plan_takes_the_ik_grasps_method_and_certifies_or_refuses_each_cube() {
    let scene = scene_file("1");
    let mut regrasped = 0;
    for cube in 0..7 {
        let cube = cube.to_string();
        let r = twinarm(&[
            "plan",
            "--scene",
            scene.to_str().unwrap(),
            "--cube",
            &cube,
            "--method",
            "ik-grasps",
        ]);
        if r.code == 2 {
            assert!(
                r.stderr.contains("no grasp's IK path is collision-free") || r.stderr.contains("out of reach"),
                "{}",
                r.stderr
            );
            continue;
        }
        assert_eq!(r.code, 0, "{}", r.stderr);
        let v: Value = serde_json::from_str(&r.stdout).unwrap();
        // never a colliding path: another grasp's, or nothing
        assert_eq!(v["screening"]["result"], "certified", "cube {cube}: {v}");
        if v["repair"]["needed"] == Value::Bool(true) {
            assert_eq!(v["repair"]["tries"], 0, "no policy: {v}");
            regrasped += 1;
        }
    }
    assert!(regrasped > 0, "group 1 has cubes whose own grasp collides");
}

#[test]
fn check_reports_collision_pair_and_clearance() {
    let scene = scene_file("4");
    let home = "1.5708,1.5708,-1.5708,1.5708,1.5708,0";
    let r = twinarm(&["check", "--scene", scene.to_str().unwrap(), "--joints", home]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    let v: Value = serde_json::from_str(&r.stdout).unwrap();
    assert_eq!(v["collision"], Value::Bool(false));
    assert!(v["pair"].is_null());
    assert!(v["clearance_m"].as_f64().unwrap() > 0.0);
    // the arm folded down into the table
    let r = twinarm(&["check", "--scene", scene.to_str().unwrap(), "--joints", "0,0,0,0,0,0"]);
    let v: Value = serde_json::from_str(&r.stdout).unwrap();
    assert_eq!(v["collision"], Value::Bool(true), "{v}");
    assert_eq!(v["pair"].as_array().unwrap().len(), 2);
    assert!(v["clearance_m"].as_f64().unwrap() <= 0.0);
    assert_eq!(
        twinarm(&["check", "--scene", scene.to_str().unwrap(), "--joints", "1,2"]).code,
        2
    );
    assert_eq!(
        twinarm(&["check", "--scene", "/nonexistent.json", "--joints", home]).code,
        2
    );
    let r = twinarm(&[
        "check",
        "--scene",
        scene.to_str().unwrap(),
        "--joints",
        home,
        "--opening-m",
        "0.5",
    ]);
    assert_eq!(r.code, 2, "{}", r.stdout);
}

#[test]
fn reach_maps_the_picking_area() {
    let r = twinarm(&["reach", "--step-m", "0.05", "--groups", "2"]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    let v: Value = serde_json::from_str(&r.stdout).unwrap();
    let m = &v["map"];
    let total = m["straight"].as_u64().unwrap() + m["tilted"].as_u64().unwrap() + m["unreachable"].as_u64().unwrap();
    assert_eq!(total, 55);
    assert!(m["straight"].as_u64().unwrap() > 40);
    assert_eq!(v["cubes_checked"].as_u64().unwrap(), 14);
    assert_eq!(twinarm(&["reach", "--step-m", "nan"]).code, 2);
}

#[test]
fn the_adaptive_experiment_is_deterministic_and_never_executes_an_unrepaired_path() {
    let run = |name: &str| {
        let json = tmp(name);
        let r = twinarm(&[
            "experiment",
            "--no-record",
            "--method",
            "adaptive",
            "--groups",
            "2",
            "--tries",
            "3",
            "--json",
            json.to_str().unwrap(),
        ]);
        assert_eq!(r.code, 0, "{}", r.stderr);
        assert!(r.stdout.contains("repairs:"), "{}", r.stdout);
        let v: Value = serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
        v
    };
    let a = run("experiment-cli-adaptive-a.json");
    let b = run("experiment-cli-adaptive-b.json");
    let tasks = a["tasks"].as_array().unwrap();
    assert_eq!(tasks.len(), 14);
    for t in tasks {
        // every executed path was certified: an adaptive task either succeeds clear or is not executed
        assert_eq!(t["collided"], false, "{t}");
        if let Some(f) = t["failure"].as_str() {
            assert!(t["placing_error_mm"].is_null());
            if let Some(rest) = f.split("no collision-free repair of the approach span in ").nth(1) {
                // --tries bounds the tries at each grasp repaired
                let words: Vec<&str> = rest.split_whitespace().collect();
                let tries: u32 = words[0].parse().unwrap();
                let grasps: u32 = words[3].parse().unwrap();
                assert!(words[1] == "tries" && words[4].starts_with("grasp"), "{f}");
                assert_eq!(tries, 3 * grasps, "{f}");
                assert!(
                    f.contains("IK collided with") && f.contains("the closest a try got"),
                    "{f}"
                );
            }
        }
    }
    let outcome = |v: &Value| -> Vec<(Value, Value, Value)> {
        v["tasks"]
            .as_array()
            .unwrap()
            .iter()
            .map(|t| (t["cube"].clone(), t["failure"].clone(), t["repair"].clone()))
            .collect()
    };
    assert_eq!(outcome(&a), outcome(&b));
}

#[test]
fn all_four_methods_run_on_the_same_scenes_and_write_a_report() {
    let out = tmp("experiment-cli-report");
    let _ = std::fs::remove_dir_all(&out);
    let r = twinarm(&[
        "experiment",
        "--method",
        "all",
        "--groups",
        "1",
        "--seed",
        "4",
        "--tries",
        "4",
        "--report",
        out.to_str().unwrap(),
    ]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    for row in [
        "| IK (CCD) | twinarm, twin |",
        "| IK, other grasps (CCD) | twinarm, twin |",
        "| RL (PPO) | twinarm, twin |",
        "| adaptive (CCD+PPO) | twinarm, twin |",
    ] {
        assert!(r.stdout.contains(row), "no row {row}: {}", r.stdout);
    }
    for f in ["report.md", "fig9.png", "results.json"] {
        let p = out.join(f);
        assert!(
            std::fs::metadata(&p).map(|m| m.len() > 0).unwrap_or(false),
            "{} missing",
            p.display()
        );
    }
    let md = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(md.contains("![Fig. 9](fig9.png)"), "{md}");
    // group 4 cube 0 is repaired from home (see adaptive_repair.rs): its paths are drawn
    assert!(out.join("paths/g1_c0_adaptive.png").exists(), "{md}");
    let results: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("results.json")).unwrap()).unwrap();
    assert_eq!(results.as_array().map(Vec::len), Some(4));
    // the report folder holds the run's recording: every method's tasks and the four summaries
    let rec = out.join("recording.json");
    assert!(
        r.stdout.contains(&format!("recording: {}", rec.display())),
        "{}",
        r.stdout
    );
    let s = twinarm(&["replay", rec.to_str().unwrap()]);
    assert_eq!(s.code, 0, "{}", s.stderr);
    let s = s.json();
    assert_eq!(s["source"], "experiment");
    assert_eq!(s["tasks"], 28);
    assert_eq!(s["experiment"].as_array().map(Vec::len), Some(4), "{s}");
}
