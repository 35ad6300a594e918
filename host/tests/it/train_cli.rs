//! `twinarm train` and `twinarm policy eval` driven as a user drives them,
//! on a tiny PPO configuration: the files of a curriculum are written and
//! load, a second run refuses to overwrite them, `--resume` carries on from
//! the checkpoint, the same seed and threads give the same bytes, and bad
//! settings are refused naming the field.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::path::{Path, PathBuf};

use crate::cli_common::twinarm;

fn tmp(name: &str) -> PathBuf {
    let p = Path::new(env!("CARGO_TARGET_TMPDIR")).join(name);
    let _ = std::fs::remove_dir_all(&p);
    p
}

/// Table 2 shrunk: 16 environments x 32 steps per update, minibatches of 256.
fn tiny_config(dir: &Path) -> PathBuf {
    std::fs::create_dir_all(dir).unwrap();
    let text = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("../assets/policy/ppo.toml"))
        .unwrap()
        .replace("batch_size = 512", "batch_size = 256")
        .replace("buffer_size = 10240", "buffer_size = 512")
        .replace("time_horizon = 64", "time_horizon = 32");
    let p = dir.join("tiny_ppo.toml");
    std::fs::write(&p, text).unwrap();
    p
}

fn train(out: &Path, cfg: &Path, steps: &str, extra: &[&str]) -> crate::cli_common::Run {
    let mut args = vec![
        "train",
        "--start",
        "adaptive",
        "--curriculum",
        "approach",
        "--steps",
        steps,
        "--threads",
        "2",
        "--eval-episodes",
        "4",
        "--quiet",
        "--checkpoint-every",
        "1",
        "--ppo-config",
        cfg.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    twinarm(&args)
}

#[test]
fn a_curriculum_trains_writes_its_files_refuses_to_overwrite_and_resumes() {
    let out = tmp("train-cli-a");
    let cfg = tiny_config(&out.with_extension("cfg"));
    let r = train(&out, &cfg, "1024", &[]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    let j = r.json();
    let c = &j["curricula"][0];
    assert_eq!(c["steps"], 1024);
    assert_eq!(c["updates"], 2);
    assert_eq!(c["eval_int8_greedy"]["episodes"], 4);
    for f in [
        "adaptive_approach.onnx",
        "adaptive_approach.int8.onnx",
        "adaptive_approach.md",
        "adaptive_approach.csv",
    ] {
        assert!(out.join(f).exists(), "{f} missing");
    }
    let log = std::fs::read_to_string(out.join("adaptive_approach.csv")).unwrap();
    assert_eq!(log.lines().count(), 3, "{log}");
    assert!(out.join("fig6_cumulative_reward.png").exists());
    let card = std::fs::read_to_string(out.join("adaptive_approach.md")).unwrap();
    assert!(card.contains("sha256") && card.contains("| steps | 1024 |"), "{card}");

    // the files load, and run: float through tract, int8 through the core
    let obs = vec!["0.1"; twinarm_shared::OBS_DIM].join(",");
    for f in ["adaptive_approach.onnx", "adaptive_approach.int8.onnx"] {
        let p = out.join(f);
        let r = twinarm(&["policy", "run", "--policy", p.to_str().unwrap(), "--obs", &obs]);
        assert_eq!(r.code, 0, "{}", r.stderr);
        assert_eq!(r.json()["outputs"].as_array().unwrap().len(), twinarm_shared::ACT_DIM);
        let r = twinarm(&[
            "policy",
            "eval",
            "--policy",
            p.to_str().unwrap(),
            "--curriculum",
            "approach",
            "--episodes",
            "3",
        ]);
        assert_eq!(r.code, 0, "{}", r.stderr);
        assert_eq!(r.json()["report"]["episodes"], 3);
    }

    // a second run would overwrite: refused, nothing touched
    let before = std::fs::read(out.join("adaptive_approach.onnx")).unwrap();
    let r = train(&out, &cfg, "1024", &[]);
    r.assert_bad_input(&["adaptive_approach.ckpt.json", "--resume"]);
    assert_eq!(std::fs::read(out.join("adaptive_approach.onnx")).unwrap(), before);

    // --resume with a larger budget carries on from update 2
    let r = train(&out, &cfg, "1536", &["--resume"]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    assert_eq!(r.json()["curricula"][0]["updates"], 3);
    let log = std::fs::read_to_string(out.join("adaptive_approach.csv")).unwrap();
    assert_eq!(log.lines().count(), 4, "{log}");
}

#[test]
fn the_same_seed_and_threads_give_the_same_policy_and_another_seed_another() {
    let a = tmp("train-cli-seed-a");
    let b = tmp("train-cli-seed-b");
    let c = tmp("train-cli-seed-c");
    let cfg = tiny_config(&a.with_extension("cfg"));
    for (dir, seed) in [(&a, "5"), (&b, "5"), (&c, "6")] {
        let r = train(dir, &cfg, "512", &["--seed", seed]);
        assert_eq!(r.code, 0, "{}", r.stderr);
    }
    let read = |d: &Path| std::fs::read(d.join("adaptive_approach.int8.onnx")).unwrap();
    assert_eq!(read(&a), read(&b));
    assert_ne!(read(&a), read(&c));
}

#[test]
fn bad_settings_and_arguments_are_refused() {
    let out = tmp("train-cli-bad");
    let cfg = tiny_config(&out.with_extension("cfg"));
    let bad = out.with_extension("bad.toml");
    std::fs::write(
        &bad,
        std::fs::read_to_string(&cfg)
            .unwrap()
            .replace("epsilon = 0.2", "epsilon = 7.0"),
    )
    .unwrap();
    let r = train(&out, &bad, "512", &[]);
    r.assert_bad_input(&["--ppo-config", "ppo.epsilon"]);
    let r = twinarm(&["train", "--start", "sideways"]);
    assert_eq!(r.code, 2);
    let r = twinarm(&[
        "policy",
        "eval",
        "--policy",
        "/nonexistent.onnx",
        "--curriculum",
        "grab",
    ]);
    r.assert_bad_input(&["--policy", "/nonexistent.onnx"]);
    assert!(!out.join("adaptive_approach.onnx").exists());
}

#[test]
fn the_teacher_is_evaluated_as_a_policy_would_be_and_needs_no_policy_file() {
    let args = [
        "policy",
        "eval",
        "--teacher",
        "--curriculum",
        "grab",
        "--episodes",
        "6",
        "--groups",
        "1",
    ];
    let r = twinarm(&args);
    assert_eq!(r.code, 0, "{}", r.stderr);
    let j = r.json();
    assert_eq!(j["kind"], "teacher");
    assert!(j.get("policy").is_none() && j.get("pick").is_none(), "{j}");
    let rep = &j["report"];
    assert_eq!(rep["episodes"], 6);
    let ended: u64 = ["success", "collision", "joint_limit", "dropped", "timeout"]
        .iter()
        .map(|k| rep[*k].as_u64().unwrap())
        .sum();
    assert_eq!(ended, 6, "{rep}");
    // the same seed, the same episodes
    let again = twinarm(&args);
    assert_eq!(again.json()["report"], j["report"]);
    // neither a policy and the teacher together, nor neither
    let both = twinarm(&[
        "policy",
        "eval",
        "--teacher",
        "--policy",
        "x.onnx",
        "--curriculum",
        "grab",
    ]);
    assert_eq!(both.code, 2, "{}", both.stderr);
    let none = twinarm(&["policy", "eval", "--curriculum", "grab"]);
    assert_eq!(none.code, 2, "{}", none.stderr);
    assert!(none.stderr.contains("--policy"), "{}", none.stderr);
}
