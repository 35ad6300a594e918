//! `--record` on `plan` and `experiment`, and `twinarm replay`: recordings
//! are written, read back, summarised; bad, truncated and other-version
//! files are refused with the reason.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::path::{Path, PathBuf};

use crate::cli_common::twinarm;

fn tmp(name: &str) -> PathBuf {
    Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("record-cli-{name}"))
}

#[test]
fn plan_and_experiment_recordings_replay_with_their_summary() {
    let scene = tmp("scene.json");
    let generated = twinarm(&["scene", "generate", "--seed", "1"]);
    assert_eq!(generated.code, 0);
    std::fs::write(&scene, &generated.stdout).unwrap();
    let rec = tmp("plan.json");
    let plan = twinarm(&[
        "plan",
        "--scene",
        scene.to_str().unwrap(),
        "--cube",
        "0",
        "--record",
        rec.to_str().unwrap(),
    ]);
    assert_eq!(plan.code, 0, "{}", plan.stderr);
    let r = twinarm(&["replay", rec.to_str().unwrap()]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    let s = r.json();
    assert_eq!(s["source"], "plan");
    assert_eq!(s["version"], 1);
    assert_eq!(s["tasks"], 1);
    // the plan's own figures and the recording agree
    let planned = plan.json();
    let certified = planned["screening"]["result"] == "certified";
    assert_eq!(s["certified"], u64::from(certified));
    assert_eq!(s["trajectory_points"], planned["trajectory"].as_array().unwrap().len());

    let rec = tmp("experiment.json");
    let e = twinarm(&[
        "experiment",
        "--method",
        "ik",
        "--groups",
        "1",
        "--record",
        rec.to_str().unwrap(),
    ]);
    assert_eq!(e.code, 0, "{}", e.stderr);
    let r = twinarm(&["replay", rec.to_str().unwrap()]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    let s = r.json();
    assert_eq!(s["source"], "experiment");
    assert_eq!(s["tasks"], 7);
    assert_eq!(
        s["certified"].as_u64().unwrap() + s["collided"].as_u64().unwrap() + s["not_planned"].as_u64().unwrap(),
        7
    );
    assert_eq!(s["experiment"]["tasks"], 7);
    // every segment of the IK method is made by IK
    assert_eq!(s["policy_segments"], 0);
    assert!(s["ik_segments"].as_u64().unwrap() > 0);
}

#[test]
fn bad_truncated_and_other_version_recordings_are_refused() {
    let rec = tmp("good.json");
    let scene = tmp("scene2.json");
    std::fs::write(&scene, twinarm(&["scene", "generate", "--seed", "2"]).stdout).unwrap();
    let plan = twinarm(&[
        "plan",
        "--scene",
        scene.to_str().unwrap(),
        "--cube",
        "1",
        "--record",
        rec.to_str().unwrap(),
    ]);
    assert_eq!(plan.code, 0, "{}", plan.stderr);
    let text = std::fs::read_to_string(&rec).unwrap();

    let truncated = tmp("truncated.json");
    std::fs::write(&truncated, &text[..text.len() / 3]).unwrap();
    twinarm(&["replay", truncated.to_str().unwrap()]).assert_bad_input(&["truncated.json", "truncated"]);

    let v9 = tmp("v9.json");
    std::fs::write(&v9, text.replacen("\"version\":1", "\"version\":9", 1)).unwrap();
    twinarm(&["replay", v9.to_str().unwrap()]).assert_bad_input(&["v9.json", "version 9", "reads version 1"]);

    twinarm(&["replay", scene.to_str().unwrap()]).assert_bad_input(&["not a twinarm recording"]);
    let garbage = tmp("garbage.json");
    std::fs::write(&garbage, b"\x00\x01 not json").unwrap();
    twinarm(&["replay", garbage.to_str().unwrap()]).assert_bad_input(&["garbage.json", "malformed JSON"]);
    twinarm(&["replay", "/nonexistent/r.json"]).assert_bad_input(&["/nonexistent/r.json", "cannot read"]);
}

#[test]
fn an_experiment_without_record_leaves_a_new_recording_in_recordings_and_no_record_leaves_none() {
    let dir = tmp("record-cli-default");
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let run = |extra: &[&str]| {
        let out = std::process::Command::new(env!("CARGO_BIN_EXE_twinarm"))
            .args(["experiment", "--method", "ik", "--groups", "1"])
            .args(extra)
            .current_dir(&dir)
            .output()
            .unwrap();
        assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
        String::from_utf8(out.stdout).unwrap()
    };
    let listing = || {
        let mut v: Vec<String> = std::fs::read_dir(dir.join("recordings"))
            .map(|d| {
                d.map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
                    .collect()
            })
            .unwrap_or_default();
        v.sort();
        v
    };
    let first = run(&[]);
    let files = listing();
    assert_eq!(files.len(), 1, "{files:?}");
    assert!(
        files[0].starts_with("experiment-g1-1-seed1-ik-") && files[0].ends_with(".json"),
        "{files:?}"
    );
    assert!(
        first.contains(&format!("recording: recordings/{}", files[0])),
        "{first}"
    );
    let path = dir.join("recordings").join(&files[0]);
    let r = twinarm(&["replay", path.to_str().unwrap()]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    assert_eq!(r.json()["tasks"], 7);
    let before = std::fs::read(&path).unwrap();
    // a second run (perhaps in the same second) gets a new file and leaves the first alone
    run(&[]);
    assert_eq!(listing().len(), 2, "{:?}", listing());
    assert_eq!(std::fs::read(&path).unwrap(), before);
    // --no-record: none
    let out = run(&["--no-record"]);
    assert!(!out.contains("recording:"), "{out}");
    assert_eq!(listing().len(), 2, "{:?}", listing());
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_recording_in_lines_replays_as_its_one_object_form_and_a_torn_last_line_is_left_out_with_a_note() {
    let scene = tmp("lines-scene.json");
    let generated = twinarm(&["scene", "generate", "--seed", "2"]);
    assert_eq!(generated.code, 0);
    std::fs::write(&scene, &generated.stdout).unwrap();
    let (object, lines) = (tmp("lines-object.json"), tmp("lines.json"));
    let plan = twinarm(&[
        "plan",
        "--scene",
        scene.to_str().unwrap(),
        "--cube",
        "0",
        "--record",
        object.to_str().unwrap(),
    ]);
    assert_eq!(plan.code, 0, "{}", plan.stderr);
    // the same recording appended as lines, as `ui --record` writes it
    let (from, to) = (object.clone(), lines.clone());
    std::thread::Builder::new()
        .stack_size(twinarm_host::ui::STACK_BYTES)
        .spawn(move || {
            let rec = twinarm_host::record::Recording::load(&from).unwrap();
            twinarm_host::record::Journal::new(&to).append_new(&rec).unwrap();
        })
        .unwrap()
        .join()
        .unwrap();
    let summary = |path: &Path| {
        let r = twinarm(&["replay", path.to_str().unwrap()]);
        assert_eq!(r.code, 0, "{}", r.stderr);
        let mut s = r.json();
        s["file"] = serde_json::Value::Null;
        (s, r.stderr)
    };
    let (whole, _) = summary(&object);
    let (as_lines, stderr) = summary(&lines);
    assert_eq!(as_lines, whole);
    assert!(stderr.is_empty(), "{stderr}");
    assert_eq!(whole["tasks"], 1);
    // a write cut short in the task's line: the scene is kept, the task left out, and replay says so
    let bytes = std::fs::read(&lines).unwrap();
    std::fs::write(&lines, &bytes[..bytes.len() - 100]).unwrap();
    let (torn, stderr) = summary(&lines);
    assert_eq!(
        (torn["tasks"].as_u64(), torn["scenes"].as_u64()),
        (Some(0), Some(1)),
        "{torn}"
    );
    let note = torn["note"].as_str().unwrap();
    assert!(
        note.contains("lines.json") && note.contains("line 3") && note.contains("cut short"),
        "{note}"
    );
    assert!(stderr.contains("warning") && stderr.contains("cut short"), "{stderr}");
}
