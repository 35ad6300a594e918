//! `twinarm ui` refuses bad arguments before it serves: exit 2 naming the
//! argument, exit 4 when the arm cannot be reached.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use crate::cli_common::twinarm;

#[test]
fn bad_ui_arguments_exit_2_naming_the_argument() {
    twinarm(&["ui", "--link", "udp://somewhere"]).assert_bad_input(&["--link", "neither `sim` nor `tcp://HOST:PORT`"]);
    twinarm(&["ui", "--robot", "sim", "--link", "sim"]).assert_bad_input(&["--link", "give the arm once"]);
    twinarm(&["ui", "--velocity-scale", "1.5"]).assert_bad_input(&["--velocity-scale", "(0, 1]"]);
    twinarm(&["ui", "--scene", "/no/such/scene.json"]).assert_bad_input(&["/no/such/scene.json"]);
    // not `sim` or `tcp://...`: a robot model file, which is not there
    twinarm(&["ui", "--robot", "/no/such/robot.toml"]).assert_bad_input(&["/no/such/robot.toml"]);
    // the emulated cell's world options, parsed as `twinarm run` parses them
    twinarm(&["ui", "--displace-cube", "0:0.02"]).assert_bad_input(&["--displace-cube", "ID:DX_M,DY_M"]);
    twinarm(&["ui", "--gripper", "/dev/null", "--displace-cube", "0:0.02,0"])
        .assert_bad_input(&["--displace-cube", "needs --robot sim with --gripper sim or emulated"]);
}

#[test]
fn an_unreachable_arm_is_a_link_failure() {
    // a port nothing listens on (bound, then closed)
    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let r = twinarm(&[
        "ui",
        "--addr",
        "127.0.0.1:0",
        "--robot",
        &format!("tcp://127.0.0.1:{port}"),
    ]);
    assert_eq!(r.code, 4, "stdout: {} stderr: {}", r.stdout, r.stderr);
    assert!(r.stderr.contains(&format!("tcp://127.0.0.1:{port}")), "{}", r.stderr);
}
