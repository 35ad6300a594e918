//! Cross-process: the `twinarm` binary as another process sees it, from a
//! directory that is not the workspace (the built-in model needs no files).
#![allow(clippy::unwrap_used, clippy::expect_used)]

use serde_json::Value;
use twinarm_tests::run_twinarm;

#[test]
fn ik_solution_fed_back_through_fk_reaches_the_target() {
    let ik = run_twinarm(&["ik", "--position", "0.05,0.40,0.10", "--yaw-deg", "-20"]).unwrap();
    assert_eq!(ik.code, Some(0), "{}", ik.stderr);
    let ik: Value = serde_json::from_str(&ik.stdout).unwrap();
    let q: Vec<String> = ik["joints"].as_array().unwrap().iter().map(|v| v.to_string()).collect();
    let fk = run_twinarm(&["fk", "--joints", &q.join(",")]).unwrap();
    assert_eq!(fk.code, Some(0), "{}", fk.stderr);
    let fk: Value = serde_json::from_str(&fk.stdout).unwrap();
    let tcp: Vec<f64> = fk["tcp"]["position"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect();
    for (got, want) in tcp.iter().zip([0.05, 0.40, 0.10]) {
        assert!((got - want).abs() < 1e-4, "fk(ik) = {tcp:?}");
    }
}

#[test]
fn bad_input_exits_2_with_one_error_line() {
    let r = run_twinarm(&["fk", "--joints", "1,2"]).unwrap();
    assert_eq!(r.code, Some(2));
    assert!(r.stdout.is_empty());
    assert_eq!(r.stderr.lines().count(), 1, "{}", r.stderr);
    assert!(r.stderr.contains("6 comma-separated values"), "{}", r.stderr);
}
