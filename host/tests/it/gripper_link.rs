//! The gripper client against the emulator over a pseudo-terminal pair:
//! init, close on a cube (caught), open, drop detection, exceptions, timeouts
//! and corrupt replies with retries.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use core::time::Duration;

use twinarm_host::gripper::frame::ExceptionCode;
use twinarm_host::gripper::{CTEK_MAP, GripState, Gripper, GripperConfig, GripperError, SimGripper};
use twinarm_shared::PAPER_CELL;

const WAIT: Duration = Duration::from_secs(5);

fn pair() -> (SimGripper, Gripper) {
    let sim = SimGripper::spawn(CTEK_MAP, PAPER_CELL.gripper.max_opening_m).unwrap();
    // a generous timeout: a loaded test machine must not trip it
    let config = GripperConfig {
        response_timeout: Duration::from_millis(500),
        ..GripperConfig::default()
    };
    let g = Gripper::open(sim.client_path(), config).unwrap();
    (sim, g)
}

#[test]
fn init_close_on_a_cube_is_caught_and_open_releases_it() {
    let (sim, mut g) = pair();
    assert!(!g.status().unwrap().initialized);
    g.init().unwrap();
    let s = g.wait_idle(WAIT).unwrap();
    assert!(s.initialized);
    assert_eq!(s.position_units, 0);
    assert!((s.opening_m - 0.05).abs() < 1e-6);

    let cube_m = PAPER_CELL.cube_size_m[0];
    sim.set_cube_width_m(Some(cube_m));
    g.close_fingers().unwrap();
    let s = g.wait_idle(WAIT).unwrap();
    assert_eq!(s.state, GripState::Caught);
    assert!(s.object_held);
    assert!((s.opening_m - cube_m).abs() < 1e-4, "{} vs {cube_m}", s.opening_m);

    g.open_fingers().unwrap();
    let s = g.wait_idle(WAIT).unwrap();
    assert_eq!(s.state, GripState::Reached);
    assert!(!s.object_held);
    assert!((sim.opening_m() - 0.05).abs() < 1e-6);
}

/// A contact rule that records the thread asking it and answers from a
/// list of widths, one per close.
#[derive(Debug)]
struct Recorded {
    widths: std::sync::Mutex<Vec<Option<f32>>>,
    asked_on: std::sync::Mutex<Vec<String>>,
}

impl Recorded {
    fn note(&self) {
        let name = std::thread::current().name().unwrap_or("unnamed").to_string();
        self.asked_on.lock().unwrap().push(name);
    }
}

impl twinarm_host::gripper::FingerContact for Recorded {
    fn closing(&self, _opening_m: f32) -> Option<f32> {
        self.note();
        self.widths.lock().unwrap().remove(0)
    }
    fn opening(&self) {
        self.note();
    }
}

#[test]
fn a_contact_rule_is_asked_off_the_serving_thread_and_its_width_is_where_the_fingers_stop() {
    let (sim, mut g) = pair();
    let rule = std::sync::Arc::new(Recorded {
        widths: std::sync::Mutex::new(vec![Some(0.03), None]),
        asked_on: std::sync::Mutex::new(Vec::new()),
    });
    sim.set_contact(rule.clone()).unwrap();
    g.init().unwrap();
    g.wait_idle(WAIT).unwrap();
    g.close_fingers().unwrap();
    let s = g.wait_idle(WAIT).unwrap();
    assert_eq!(s.state, GripState::Caught);
    assert!((s.opening_m - 0.03).abs() < 1e-4, "{s:?}");
    g.open_fingers().unwrap();
    assert_eq!(g.wait_idle(WAIT).unwrap().state, GripState::Reached);
    g.close_fingers().unwrap();
    let s = g.wait_idle(WAIT).unwrap();
    assert_eq!((s.state, s.position_units), (GripState::Reached, 9000), "{s:?}");
    // the close, the opening, the second close (init moved nothing): never on
    // the (real-time) serving thread, which shares no lock with the rule's callers
    let asked = rule.asked_on.lock().unwrap().clone();
    assert_eq!(asked.len(), 3, "{asked:?}");
    assert!(asked.iter().all(|t| t == "sim-gripper-contact"), "{asked:?}");
}

#[test]
fn closing_on_nothing_reaches_closed_and_a_lost_cube_reads_dropped() {
    let (sim, mut g) = pair();
    g.init().unwrap();
    g.wait_idle(WAIT).unwrap();
    g.close_fingers().unwrap();
    let s = g.wait_idle(WAIT).unwrap();
    assert_eq!((s.state, s.position_units), (GripState::Reached, 9000));
    g.open_fingers().unwrap();
    g.wait_idle(WAIT).unwrap();
    sim.set_cube_width_m(Some(0.02));
    g.command_opening_m(0.01).unwrap();
    assert_eq!(g.wait_idle(WAIT).unwrap().state, GripState::Caught);
    sim.set_cube_width_m(None);
    assert_eq!(g.status().unwrap().state, GripState::Dropped);
}

#[test]
fn motion_before_init_is_an_exception_naming_the_register() {
    let (_sim, mut g) = pair();
    let e = g.close_fingers().unwrap_err();
    assert!(
        matches!(
            e,
            GripperError::Exception {
                code: ExceptionCode::ServerDeviceFailure,
                register: "trigger motion",
                ..
            }
        ),
        "{e}"
    );
}

#[test]
fn an_opening_outside_the_stroke_is_not_sent() {
    let (_sim, mut g) = pair();
    assert!(matches!(g.command_opening_m(0.06), Err(GripperError::Opening(_))));
    assert!(matches!(g.command_opening_m(f32::NAN), Err(GripperError::Opening(_))));
}

#[test]
fn a_silent_gripper_is_retried_then_reported() {
    let (sim, mut g) = pair();
    // two silent replies: the third try (retries = 2) answers
    sim.silence_next_replies(2);
    assert!(!g.status().unwrap().initialized);
    sim.silence_next_replies(100);
    let e = g.status().unwrap_err();
    assert!(matches!(e, GripperError::NoResponse { attempts: 3, .. }), "{e}");
    assert!(e.to_string().contains("no response"), "{e}");
}

#[test]
fn corrupt_replies_are_retried_then_reported_as_bad_crc() {
    let (sim, mut g) = pair();
    sim.corrupt_next_replies(1);
    assert!(!g.status().unwrap().initialized);
    sim.corrupt_next_replies(100);
    let e = g.status().unwrap_err();
    assert!(
        matches!(
            e,
            GripperError::BadResponse {
                last: twinarm_host::gripper::frame::FrameError::BadCrc { .. },
                attempts: 3,
                ..
            }
        ),
        "{e}"
    );
}

#[test]
fn a_missing_port_is_an_error_naming_it() {
    let e = Gripper::open("/dev/does-not-exist-twinarm", GripperConfig::default()).unwrap_err();
    assert!(e.to_string().contains("/dev/does-not-exist-twinarm"), "{e}");
}
