//! The JAKA client against the emulator over loopback TCP: state rules, servo
//! tracking within the first-order model, limit refusals, controlled stops on
//! disconnect and on a stopped servo stream, timeouts, malformed input.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use core::time::Duration;
use std::io::{Read, Write};
use std::net::{TcpListener, TcpStream};
use std::thread;
use std::time::Instant;

use twinarm_host::jaka::protocol::{Command, ErrorKind, SERVO_TICK_S};
use twinarm_host::jaka::sim_robot::{SERVO_TIME_CONSTANT_S, STREAM_FAULT_ERRCODE};
use twinarm_host::jaka::{
    JakaClient, JakaError, SimController, SimControllerConfig, StatusMonitor, StatusReader, Timeouts,
};
use twinarm_shared::{JAKA_ZU3, JointVector};

fn sim() -> SimController {
    SimController::spawn(SimControllerConfig::loopback(0, 0)).unwrap()
}

/// Generous timeouts: a loaded test machine must not trip them (the
/// watchdog's own test sets a short one).
fn timeouts(servo_watchdog: Duration) -> Timeouts {
    Timeouts {
        reply: Duration::from_secs(2),
        servo_watchdog,
        ..Timeouts::default()
    }
}

fn client(s: &SimController) -> JakaClient {
    JakaClient::connect(s.command_addr(), timeouts(Duration::from_secs(2)), JAKA_ZU3).unwrap()
}

fn ready(s: &SimController) -> JakaClient {
    let c = client(s);
    c.power_on().unwrap();
    c.enable().unwrap();
    c.enter_servo().unwrap();
    c
}

/// Waits (bounded) until `f` holds.
fn eventually(what: &str, f: impl Fn() -> bool) {
    let t = Instant::now();
    while !f() {
        assert!(t.elapsed() < Duration::from_secs(5), "never happened: {what}");
        thread::sleep(Duration::from_millis(5));
    }
}

fn q1(v: f32) -> JointVector {
    JointVector::from_rad([v, 0.0, 0.0, 0.0, 0.0, 0.0])
}

#[test]
fn state_follows_power_and_enable() {
    let s = sim();
    let c = client(&s);
    let st = c.state().unwrap();
    assert!(!st.powered_on && !st.enabled);
    c.power_on().unwrap();
    c.enable().unwrap();
    let st = c.state().unwrap();
    assert!(st.powered_on && st.enabled);
    assert_eq!(c.joints().unwrap(), JointVector::ZERO);
}

#[test]
fn enable_before_power_and_servo_j_outside_servo_mode_are_refused() {
    let s = sim();
    let c = client(&s);
    let e = c.enable().unwrap_err();
    assert!(
        matches!(
            e,
            JakaError::Refused {
                kind: ErrorKind::NotPowered,
                ..
            }
        ),
        "{e}"
    );
    c.power_on().unwrap();
    c.enable().unwrap();
    let e = c.servo_j(&q1(0.001)).unwrap_err();
    assert!(e.is_not_in_servo_mode(), "{e}");
    assert!(e.to_string().contains("errorCode -8"), "{e}");
    assert_eq!(s.joints(), JointVector::ZERO);
}

#[test]
fn servo_stream_is_tracked_within_the_first_order_model() {
    let s = sim();
    let c = JakaClient::connect(s.command_addr(), timeouts(Duration::from_millis(300)), JAKA_ZU3).unwrap();
    c.power_on().unwrap();
    c.enable().unwrap();
    c.enter_servo().unwrap();
    let v = 1.0_f32; // rad/s on joint 1, below its 3.14 rad/s limit
    let step = v * SERVO_TICK_S;
    // a ramp followed by a first-order lag of time constant tau trails it by
    // at most v * tau once settled, plus the ramp's own period in transit
    let max_lag = v * (SERVO_TIME_CONSTANT_S + 2.0 * SERVO_TICK_S) + 1e-4;
    let mut target = 0.0_f32;
    for _ in 0..60 {
        target += step;
        c.servo_j(&q1(target)).unwrap();
        let q = s.joints().rad[0];
        assert!(q <= target + 1e-5, "overshoot: {q} > {target}");
        assert!(target - q <= max_lag, "lag {} > {max_lag}", target - q);
        thread::sleep(Duration::from_millis(8));
    }
    // with no servo_j the controller's cycles go on: the setpoint holds the
    // last target and the joint converges on it, until the late cycles pass
    // the bound and the stream fault leaves servo mode
    eventually("servo mode left by the stream fault", || !s.in_servo_mode());
    let st = s.status();
    assert_eq!(st.errcode, STREAM_FAULT_ERRCODE, "{st:?}");
    assert!(st.servo_timing.unwrap().max_consecutive_late > 12, "{st:?}");
    assert!(
        s.joints().rad[0] <= target + 1e-5 && (s.joints().rad[0] - target).abs() <= max_lag,
        "{} vs {target}",
        s.joints().rad[0]
    );
    let at = s.joints();
    thread::sleep(Duration::from_millis(50));
    assert_eq!(s.joints(), at, "robot moves after the controlled stop");
}

#[test]
fn limit_and_speed_violations_get_error_replies_and_nothing_moves() {
    let s = sim();
    let c = ready(&s);
    let beyond = JointVector::from_rad([0.0, 0.0, 3.1, 0.0, 0.0, 0.0]);
    // the client refuses it before sending
    let before = s.commands_answered();
    assert!(matches!(c.servo_j(&beyond), Err(JakaError::BeyondLimits(_))));
    assert!(matches!(c.servo_j(&q1(0.1)), Err(JakaError::BeyondLimits(_))));
    assert_eq!(s.commands_answered(), before, "nothing was sent");
    // sent anyway, the emulator refuses it
    let e = c
        .send_unchecked(&Command::ServoJ {
            joints: beyond,
            step_num: 1,
        })
        .unwrap_err();
    assert!(
        matches!(&e, JakaError::Refused { kind: ErrorKind::InvalidParameter, message, .. } if message.contains("joint 3")),
        "{e}"
    );
    let e = c
        .send_unchecked(&Command::ServoJ {
            joints: q1(0.1),
            step_num: 1,
        })
        .unwrap_err();
    assert!(e.to_string().contains("would need"), "{e}");
    thread::sleep(Duration::from_millis(30));
    assert_eq!(s.joints(), JointVector::ZERO);
    // and the link still works
    c.servo_j(&q1(0.01)).unwrap();
}

#[test]
fn joint_move_is_refused_in_servo_mode() {
    let s = sim();
    let c = ready(&s);
    let e = c.joint_move(&q1(0.2), 1.0, 1.0).unwrap_err();
    assert!(
        matches!(
            e,
            JakaError::Refused {
                kind: ErrorKind::CallFailed,
                ..
            }
        ),
        "{e}"
    );
    c.leave_servo().unwrap();
    c.joint_move(&q1(0.2), 1.0, 1.0).unwrap();
    eventually("joint_move done", || (s.joints().rad[0] - 0.2).abs() < 1e-3);
}

/// Sends `cmd` on `raw` and reads its reply (one JSON object).
fn request(raw: &mut TcpStream, cmd: &str) -> serde_json::Value {
    raw.write_all(cmd.as_bytes()).unwrap();
    let mut b = [0u8; 1024];
    let n = raw.read(&mut b).unwrap();
    serde_json::from_slice(&b[..n]).unwrap()
}

#[test]
fn joint_move_in_servo_mode_is_answered_with_an_error_even_after_the_stream_stopped() {
    let s = SimController::spawn(SimControllerConfig {
        late_limit_cycles: 5,
        ..SimControllerConfig::loopback(0, 0)
    })
    .unwrap();
    let mut raw = TcpStream::connect(s.command_addr()).unwrap();
    for cmd in [
        r#"{"cmdName":"power_on"}"#,
        r#"{"cmdName":"enable_robot"}"#,
        r#"{"cmdName":"servo_move","relFlag":1}"#,
    ] {
        assert_eq!(request(&mut raw, cmd)["errorCode"], "0", "{cmd}");
    }
    let joint_move = r#"{"cmdName":"joint_move","relFlag":0,"jointPosition":[10,0,0,0,0,0],"speed":10,"accel":10}"#;
    // at once, and once the stream has been silent past the emulator's limit (the robot holds)
    for wait_ms in [0, 150] {
        thread::sleep(Duration::from_millis(wait_ms));
        let r = request(&mut raw, joint_move);
        assert_eq!(r["cmdName"], "joint_move", "{r}");
        assert_ne!(r["errorCode"], "0", "after {wait_ms} ms: {r}");
        assert!(r["errorMsg"].as_str().unwrap().contains("servo mode"), "{r}");
    }
    assert_eq!(s.joints(), JointVector::ZERO);
    // out of servo mode it is taken
    assert_eq!(
        request(&mut raw, r#"{"cmdName":"servo_move","relFlag":0}"#)["errorCode"],
        "0"
    );
    assert_eq!(request(&mut raw, joint_move)["errorCode"], "0");
}

#[test]
fn a_client_that_disconnects_in_servo_mode_leaves_the_robot_holding() {
    let s = sim();
    let mut raw = TcpStream::connect(s.command_addr()).unwrap();
    let mut reply = [0u8; 512];
    let mut send = |raw: &mut TcpStream, cmd: &Command| {
        raw.write_all(&serde_json::to_vec(&cmd.to_json()).unwrap()).unwrap();
        let n = raw.read(&mut reply).unwrap();
        assert!(String::from_utf8_lossy(&reply[..n]).contains("\"errorCode\":\"0\""));
    };
    for c in [Command::PowerOn, Command::EnableRobot, Command::ServoMove(true)] {
        send(&mut raw, &c);
    }
    let mut t = 0.0;
    for _ in 0..10 {
        t += 0.02;
        send(
            &mut raw,
            &Command::ServoJ {
                joints: q1(t),
                step_num: 1,
            },
        );
    }
    drop(raw);
    eventually("robot holds", || !s.in_servo_mode());
    let at = s.joints();
    assert!(at.rad[0] <= t + 1e-6, "moved past the last target");
    thread::sleep(Duration::from_millis(50));
    assert_eq!(s.joints(), at);
}

#[test]
fn a_second_client_replaces_the_first() {
    let s = sim();
    let first = ready(&s);
    let second = client(&s);
    // the replaced client's robot was holding: servo mode is left
    eventually("servo mode left", || !s.in_servo_mode());
    assert!(first.state().is_err(), "the first client's connection is closed");
    assert!(second.state().unwrap().powered_on);
}

#[test]
fn dropped_controller_connection_is_an_error_not_a_hang() {
    let s = sim();
    let c = ready(&s);
    s.drop_command_client();
    let e = c.servo_j(&q1(0.001)).unwrap_err();
    assert!(
        matches!(e, JakaError::Disconnected { .. } | JakaError::Io { .. }),
        "{e}"
    );
    assert!(matches!(c.state(), Err(JakaError::Broken { .. })));
    assert!(!s.in_servo_mode());
}

#[test]
fn an_injected_error_reply_is_a_typed_refusal_and_nothing_moves() {
    let s = sim();
    let c = ready(&s);
    s.refuse_next(1, ErrorKind::EmergencyStop, "emergency stop pressed");
    let e = c.servo_j(&q1(0.01)).unwrap_err();
    assert!(
        matches!(&e, JakaError::Refused { kind: ErrorKind::EmergencyStop, code, .. } if code == "-5"),
        "{e}"
    );
    thread::sleep(Duration::from_millis(20));
    assert_eq!(s.joints(), JointVector::ZERO);
    c.servo_j(&q1(0.01)).unwrap();
}

#[test]
fn no_reply_within_the_timeout_is_a_timeout_and_the_link_is_given_up() {
    let l = TcpListener::bind("127.0.0.1:0").unwrap();
    let addr = l.local_addr().unwrap();
    let silent = thread::spawn(move || {
        let (mut s, _) = l.accept().unwrap();
        let mut b = [0u8; 256];
        while s.read(&mut b).map(|n| n > 0).unwrap_or(false) {}
    });
    let t = Timeouts {
        reply: Duration::from_millis(50),
        ..Timeouts::default()
    };
    let c = JakaClient::connect(addr, t, JAKA_ZU3).unwrap();
    let e = c.power_on().unwrap_err();
    assert!(matches!(e, JakaError::Timeout { .. }), "{e}");
    assert!(e.to_string().contains("reply to power_on"), "{e}");
    assert!(matches!(c.power_on(), Err(JakaError::Broken { .. })));
    drop(c);
    silent.join().unwrap();
}

#[test]
fn malformed_and_partial_json_get_error_replies() {
    let s = sim();
    let mut raw = TcpStream::connect(s.command_addr()).unwrap();
    raw.set_read_timeout(Some(Duration::from_secs(5))).unwrap();
    let mut buf = Vec::new();
    let mut read_reply = |raw: &mut TcpStream| {
        let mut b = [0u8; 512];
        let n = raw.read(&mut b).unwrap();
        buf.clear();
        buf.extend_from_slice(&b[..n]);
        serde_json::from_slice::<serde_json::Value>(&buf).unwrap()
    };
    // a command cut into pieces is still one command
    raw.write_all(b"{\"cmdNa").unwrap();
    thread::sleep(Duration::from_millis(20));
    raw.write_all(b"me\":\"power_on\"}").unwrap();
    assert_eq!(read_reply(&mut raw)["errorCode"], "0");
    // balanced braces that are not JSON
    raw.write_all(b"{cmdName: power_on}").unwrap();
    let r = read_reply(&mut raw);
    assert_eq!(r["errorCode"], "1");
    assert!(r["errorMsg"].as_str().unwrap().contains("not a JSON object"), "{r}");
    // an unknown command
    raw.write_all(b"{\"cmdName\":\"fly\"}").unwrap();
    let r = read_reply(&mut raw);
    assert_eq!(
        (r["cmdName"].as_str(), r["errorCode"].as_str()),
        (Some("fly"), Some("1"))
    );
    // bytes outside any object
    raw.write_all(b"hello").unwrap();
    let r = read_reply(&mut raw);
    assert!(r["errorMsg"].as_str().unwrap().contains("outside a JSON object"), "{r}");
}

#[test]
fn a_stream_that_stops_in_servo_mode_is_a_stream_fault_naming_the_late_cycles() {
    let s = SimController::spawn(SimControllerConfig {
        late_limit_cycles: 5,
        ..SimControllerConfig::loopback(0, 0)
    })
    .unwrap();
    // the client's own watchdog (100 ms) is later than the emulator's 6th late cycle (48 ms)
    let c = ready(&s);
    c.servo_j(&q1(0.01)).unwrap();
    eventually("the emulator leaves servo mode", || !s.in_servo_mode());
    let st = s.status();
    assert_eq!(st.errcode, STREAM_FAULT_ERRCODE, "{st:?}");
    assert!(st.errmsg.contains("6 consecutive late cycles"), "{}", st.errmsg);
    let timing = st.servo_timing.unwrap();
    assert_eq!(
        (timing.late_cycles, timing.max_consecutive_late, timing.late_limit),
        (6, 6, 5)
    );
    let e = c.servo_j(&q1(0.01)).unwrap_err();
    assert!(e.is_not_in_servo_mode(), "{e}");
    c.clear_error().unwrap();
    eventually("the error cleared", || s.status().errcode == 0);
}

#[test]
fn the_status_stream_reports_each_target_after_the_cycle_that_took_it() {
    let s = sim();
    let mut st = StatusReader::connect(s.status_addr(), Duration::from_secs(5)).unwrap();
    let first = st.next_status().unwrap();
    assert_eq!(first.joint_actual, JointVector::ZERO);
    let c = ready(&s);
    let mut target = 0.0;
    for _ in 0..5 {
        target += 0.01;
        c.servo_j(&q1(target)).unwrap();
        // within a few status periods a message reports the target taken
        let mut seen = false;
        for _ in 0..20 {
            let msg = st.next_status().unwrap();
            if (msg.joint_command.rad[0] - target).abs() < 1e-5 {
                seen = true;
                break;
            }
        }
        assert!(seen, "target {target} never reported");
    }
    assert!(st.next_status().unwrap().servo_timing.is_some());
}

#[test]
fn status_stream_reports_the_robot() {
    let s = sim();
    let c = ready(&s);
    c.servo_j(&q1(0.02)).unwrap();
    let mut st = StatusReader::connect(s.status_addr(), Duration::from_secs(2)).unwrap();
    // the cycle after the servo_j takes it; the stream then stops (a stream
    // fault 12 late cycles later), so the message read is one of the first
    let mut last = st.next_status().unwrap();
    for _ in 0..10 {
        if (last.joint_command.rad[0] - 0.02).abs() < 1e-5 {
            break;
        }
        last = st.next_status().unwrap();
    }
    assert!(last.powered_on && last.enabled);
    assert!((last.joint_command.rad[0] - 0.02).abs() < 1e-5);
    assert!(last.joint_actual.rad[0] > 0.0 && last.joint_actual.rad[0] <= 0.02 + 1e-5);
}

#[test]
fn status_monitor_keeps_the_latest_and_reports_the_end_of_the_stream() {
    let s = sim();
    let m = StatusMonitor::start(s.status_addr(), Duration::from_millis(500)).unwrap();
    eventually("three status messages", || m.messages() >= 3);
    let (st, _at) = m.latest().unwrap();
    assert!(!st.powered_on);
    assert_eq!(st.joint_actual, JointVector::ZERO);
    assert!(m.ended().is_none());
    drop(s);
    eventually("the stream ends", || m.ended().is_some());
    let why = m.ended().unwrap();
    assert!(
        why.contains("closed the connection") || why.contains("no status message"),
        "{why}"
    );
}

/// Measurement, not a check: servo_j round trips client -> emulator on
/// loopback. Run with `--nocapture` to see the figures.
#[test]
fn servo_j_round_trip_latency() {
    let s = sim();
    let c = JakaClient::connect(s.command_addr(), timeouts(Duration::from_secs(10)), JAKA_ZU3).unwrap();
    c.power_on().unwrap();
    c.enable().unwrap();
    c.enter_servo().unwrap();
    let n = 2000;
    let mut us = Vec::with_capacity(n);
    for i in 0..n {
        // a slow sine on joint 1, well within its speed limit
        let q = q1(0.2 * (i as f32 * 0.01).sin());
        let t = Instant::now();
        c.servo_j(&q).unwrap();
        us.push(t.elapsed().as_secs_f64() * 1e6);
    }
    us.sort_by(f64::total_cmp);
    let p = |f: f64| twinarm_host::stats::quantile(&us, f).unwrap();
    println!(
        "servo_j round trip over {n} commands: p50 {:.1} us, p99 {:.1} us, max {:.1} us",
        p(0.5),
        p(0.99),
        us[n - 1]
    );
    assert_eq!(us.len(), n);
}

/// A peer that accepts and then sends one space every `gap`, for `for_s` seconds.
fn trickler(gap: Duration, for_s: u64) -> core::net::SocketAddr {
    let l = TcpListener::bind("127.0.0.1:0").unwrap();
    let addr = l.local_addr().unwrap();
    thread::spawn(move || {
        let (mut s, _) = l.accept().unwrap();
        let end = Instant::now() + Duration::from_secs(for_s);
        while Instant::now() < end && s.write_all(b" ").is_ok() {
            thread::sleep(gap);
        }
    });
    addr
}

#[test]
fn a_trickling_command_port_times_out_within_the_reply_timeout() {
    let addr = trickler(Duration::from_millis(50), 5);
    let t = Timeouts {
        reply: Duration::from_millis(300),
        ..Timeouts::default()
    };
    let c = JakaClient::connect(addr, t, JAKA_ZU3).unwrap();
    let start = Instant::now();
    let e = c.joints().unwrap_err();
    assert!(matches!(e, JakaError::Timeout { .. }), "{e}");
    assert!(start.elapsed() < Duration::from_millis(1500), "{:?}", start.elapsed());
}

#[test]
fn a_trickling_status_port_times_out_within_the_timeout() {
    let addr = trickler(Duration::from_millis(50), 5);
    let mut r = StatusReader::connect(addr, Duration::from_millis(300)).unwrap();
    let start = Instant::now();
    let e = r.next_status().unwrap_err();
    assert!(matches!(e, JakaError::Timeout { .. }), "{e}");
    assert!(start.elapsed() < Duration::from_millis(1500), "{:?}", start.elapsed());
}
