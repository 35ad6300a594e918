//! Cross-process faults of `twinarm run`'s execution path: `twinarm-rt` as
//! its own process, the host executor (in this process, or `twinarm run` as a
//! process) and the JAKA and gripper emulators. Every fault must end in a
//! stop and a clear message, with no panic and no shared memory left behind.
//! Plan digest and protocol version mismatches are in `rt_process.rs`. Each
//! test is bounded in time; they run one at a time.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, missing_docs)]

mod common;

use core::time::Duration;
use std::process::{Command, Stdio};
use std::sync::Arc;
use std::sync::mpsc::{SyncSender, sync_channel};
use std::time::Instant;

use iceoryx2::prelude::*;
use twinarm_host::gripper::{CTEK_MAP, SimGripper};
use twinarm_host::jaka::protocol::ErrorKind;
use twinarm_host::jaka::{SimController, SimControllerConfig};
use twinarm_host::planner::{HOME, TaskGeometry};
use twinarm_host::run::bounds::following_error_bound_rad;
use twinarm_host::run::thread_priority::{EMULATOR_PRIORITY, spawn_realtime};
use twinarm_host::run::{ArmLink, Executor, ExecutorConfig, GripperLink, LiveStep, RobotAddrs, RunError, StopHandle};
use twinarm_rt_core::{Controller, ControllerConfig};
use twinarm_shared::ipc::{CORE_TO_HOST_BUFFER, CoreState, CoreToHost, CoreToHostKind, message_text};
use twinarm_shared::{JAKA_ZU3, JointVector, PAPER_CELL};
use twinarm_tests::{twinarm_binary, twinarm_rt_binary};

/// Every wait gives up after this.
const TEST_TIMEOUT: Duration = Duration::from_secs(60);

static ONE_AT_A_TIME: std::sync::Mutex<()> = std::sync::Mutex::new(());

fn serial() -> std::sync::MutexGuard<'static, ()> {
    ONE_AT_A_TIME.lock().unwrap_or_else(std::sync::PoisonError::into_inner)
}

/// The emulators (in this process) and an executor driving `twinarm-rt`.
struct Rig {
    controller: SimController,
    gripper: SimGripper,
    executor: Executor,
}

fn rig(name: &str) -> Rig {
    rig_with(name, None, None)
}

/// A rig whose executor takes the operator's `stop` and sends its steps to `live`.
fn rig_with(name: &str, stop: Option<Arc<StopHandle>>, live: Option<SyncSender<LiveStep>>) -> Rig {
    let mut config = SimControllerConfig::loopback(0, 0);
    config.start = HOME;
    // as `twinarm run` starts them: the emulators' threads real-time where permitted
    let (controller, _) = spawn_realtime("controller emulator", EMULATOR_PRIORITY, || {
        SimController::spawn(config)
    });
    let controller = controller.unwrap();
    let (gripper, _) = spawn_realtime("gripper emulator", EMULATOR_PRIORITY, || {
        SimGripper::spawn(CTEK_MAP, PAPER_CELL.gripper.max_opening_m)
    });
    let gripper = gripper.unwrap();
    gripper.set_cube_width_m(Some(PAPER_CELL.cube_size_m[0]));
    let executor = Executor::start(&ExecutorConfig {
        model: JAKA_ZU3,
        arm: ArmLink::Jaka(RobotAddrs {
            command: controller.command_addr(),
            status: controller.status_addr(),
        }),
        gripper: GripperLink::Modbus(gripper.client_path().to_string()),
        core_bin: twinarm_rt_binary().unwrap().to_path_buf(),
        period_ms: 8,
        service_prefix: format!("twinarm_faults_{}_{name}", std::process::id()),
        home: HOME,
        core_timeout: Duration::from_millis(200),
        following_error_rad: Some(following_error_bound_rad(&JAKA_ZU3, 8)),
        open_to_m: TaskGeometry::for_cell(&PAPER_CELL).approach_opening_m,
        velocity_scale: None,
        missed_grip: twinarm_host::run::MissedGrip::Fault,
        stop,
        live,
    })
    .unwrap();
    Rig {
        controller,
        gripper,
        executor,
    }
}

fn moved(q: &JointVector) -> bool {
    q.rad.iter().zip(HOME.rad.iter()).any(|(a, b)| (a - b).abs() > 0.02)
}

/// Runs `inject` on a thread once the emulated arm has moved, while this
/// thread executes the task; returns the execution's error.
fn fault_mid_motion(rig: &mut Rig, inject: impl FnOnce(&SimController, &SimGripper) + Send) -> RunError {
    let task = common::certified_task();
    let controller = &rig.controller;
    let gripper = &rig.gripper;
    let executor = &mut rig.executor;
    std::thread::scope(|s| {
        s.spawn(|| {
            let t0 = Instant::now();
            while !moved(&controller.joints()) {
                assert!(t0.elapsed() < TEST_TIMEOUT, "the arm never moved");
                std::thread::sleep(Duration::from_millis(2));
            }
            inject(controller, gripper);
        });
        executor.execute(task).expect_err("the fault did not end the task")
    })
}

/// The arm stands: out of servo mode, joints unchanged for a while.
fn assert_stopped(controller: &SimController) {
    std::thread::sleep(Duration::from_millis(150));
    assert!(!controller.in_servo_mode(), "the controller is still in servo mode");
    let a = controller.joints();
    std::thread::sleep(Duration::from_millis(100));
    let b = controller.joints();
    for j in 0..6 {
        assert!((a.rad[j] - b.rad[j]).abs() < 1e-3, "joint {j} still moves");
    }
}

fn dead_nodes() -> usize {
    let mut n = 0;
    Node::<ipc::Service>::list(Config::global_config(), |s| {
        if matches!(s, NodeState::Dead(_)) {
            n += 1;
        }
        CallbackProgression::Continue
    })
    .unwrap();
    n
}

/// Creating a node removes what dead nodes left; then none is left.
fn assert_no_shared_memory_left() {
    let node = NodeBuilder::new().create::<ipc::Service>().unwrap();
    assert_eq!(dead_nodes(), 0, "shared memory of a dead node is left behind");
    drop(node);
}

#[test]
fn an_operator_stop_mid_motion_reaches_the_core_which_stops_the_arm_and_live_steps_flow() {
    let _serial = serial();
    let stop = Arc::new(StopHandle::new());
    let (tx, rx) = sync_channel(1 << 16);
    let mut rig = rig_with("operator_stop", Some(Arc::clone(&stop)), Some(tx));
    stop.arm();
    let asked = Arc::clone(&stop);
    let e = fault_mid_motion(&mut rig, move |_, _| asked.request(Instant::now()));
    assert!(matches!(e, RunError::OperatorStop { .. }), "{e}");
    assert!(e.to_string().contains("stopped by the operator"), "{e}");
    assert!(stop.latency_us().is_some(), "the relay never saw the stop");
    assert_stopped(&rig.controller);
    assert!(
        moved(&rig.controller.joints()),
        "the arm went back home instead of standing where it stopped"
    );
    let steps: Vec<LiveStep> = rx.try_iter().collect();
    assert!(steps.len() > 10, "{} live steps", steps.len());
    assert!(steps.iter().any(|s| s.state == CoreState::Running));
    assert!(
        steps
            .iter()
            .any(|s| s.state == CoreState::Stopping || s.state == CoreState::Faulted),
        "no live step shows the core stopping"
    );
    assert!(
        steps
            .windows(2)
            .all(|w| w[0].t_s <= w[1].t_s && w[0].plan_id == w[1].plan_id)
    );
    let last = steps.last().unwrap();
    assert!(
        last.points_total > 0 && last.points_done < last.points_total,
        "{last:?}"
    );
    drop(rig);
    assert_no_shared_memory_left();
}

#[test]
fn a_core_killed_mid_motion_is_reported_and_the_host_stops_the_robot() {
    let _serial = serial();
    let mut rig = rig("core_killed");
    let pid = rig.executor.core_pid().unwrap();
    let e = fault_mid_motion(&mut rig, |_, _| {
        let status = Command::new("kill").args(["-KILL", &pid.to_string()]).status().unwrap();
        assert!(status.success());
    });
    let text = e.to_string();
    assert!(matches!(e, RunError::CoreLost { .. }), "{text}");
    assert!(
        text.contains("twinarm-rt went silent") && text.contains("the robot was stopped"),
        "{text}"
    );
    assert!(text.contains("signal: 9"), "the exit is named: {text}");
    assert_stopped(&rig.controller);
    drop(rig);
    assert_no_shared_memory_left();
}

#[test]
fn a_dropped_controller_connection_stops_the_core_and_names_the_link() {
    let _serial = serial();
    let mut rig = rig("dropped");
    let e = fault_mid_motion(&mut rig, |c, _| c.drop_command_client());
    let text = e.to_string();
    assert!(
        matches!(e, RunError::Robot { .. } | RunError::RobotStopped(_)),
        "{text}"
    );
    assert!(text.contains("robot link"), "{text}");
    assert_stopped(&rig.controller);
    drop(rig);
    assert_no_shared_memory_left();
}

#[test]
fn a_controller_error_reply_stops_the_run_with_the_controllers_message() {
    let _serial = serial();
    let mut rig = rig("refused");
    let e = fault_mid_motion(&mut rig, |c, _| {
        c.refuse_next(1, ErrorKind::MotionAbnormal, "injected: motion abnormal");
    });
    let text = e.to_string();
    assert!(matches!(e, RunError::Robot { what: "servo_j", .. }), "{text}");
    assert!(text.contains("injected: motion abnormal"), "{text}");
    assert_stopped(&rig.controller);
    drop(rig);
    assert_no_shared_memory_left();
}

#[test]
fn a_silent_gripper_is_a_timeout_that_stops_the_arm() {
    let _serial = serial();
    let mut rig = rig("gripper_silent");
    // every reply of the first gripper command is lost (1 try + 2 retries and more)
    let e = fault_mid_motion(&mut rig, |_, g| g.silence_next_replies(10));
    let text = e.to_string();
    assert!(matches!(e, RunError::Gripper { .. }), "{text}");
    assert!(text.contains("no response"), "{text}");
    assert_stopped(&rig.controller);
    // the failed command is the task's last gripper event, with its fault, for the recording
    let events = rig.executor.take_failed_gripper_events();
    let last = events.last().expect("no gripper event of the failed task");
    assert!(
        last.fault.as_deref().is_some_and(|f| f.contains("no response")),
        "{events:?}"
    );
    assert!(last.done_t_s.is_some_and(|d| d >= last.t_s), "{events:?}");
    assert!(rig.executor.take_failed_gripper_events().is_empty(), "taken once");
    drop(rig);
    assert_no_shared_memory_left();
}

#[test]
fn a_gripper_reply_with_a_bad_crc_stops_the_arm() {
    let _serial = serial();
    let mut rig = rig("gripper_crc");
    let e = fault_mid_motion(&mut rig, |_, g| g.corrupt_next_replies(10));
    let text = e.to_string();
    assert!(matches!(e, RunError::Gripper { .. }), "{text}");
    assert!(text.to_lowercase().contains("crc"), "{text}");
    assert_stopped(&rig.controller);
    drop(rig);
    assert_no_shared_memory_left();
}

#[test]
fn a_host_killed_mid_motion_leaves_a_core_that_stops_within_the_watchdog_bound() {
    let _serial = serial();
    let mut host = Command::new(twinarm_binary().unwrap())
        .args(["run", "--method", "ik", "--groups", "1"])
        .env("TWINARM_RT_BIN", twinarm_rt_binary().unwrap())
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let prefix = format!("twinarm_run_{}", host.id());
    // this process listens to the core's messages
    let node = NodeBuilder::new().create::<ipc::Service>().unwrap();
    let service = node
        .service_builder(&format!("{prefix}/core_to_host").as_str().try_into().unwrap())
        .publish_subscribe::<CoreToHost>()
        .subscriber_max_buffer_size(CORE_TO_HOST_BUFFER)
        .open_or_create()
        .unwrap();
    let rx = service
        .subscriber_builder()
        .buffer_size(CORE_TO_HOST_BUFFER)
        .create()
        .unwrap();
    let next = |within: Duration, what: &str, until: &mut dyn FnMut(&CoreToHost) -> bool| -> CoreToHost {
        let t0 = Instant::now();
        loop {
            while let Some(s) = rx.receive().unwrap() {
                let m = *s.payload();
                if until(&m) {
                    return m;
                }
            }
            assert!(t0.elapsed() < within, "{what} within {within:?}");
            std::thread::sleep(Duration::from_millis(1));
        }
    };
    let running = next(TEST_TIMEOUT, "the core running a plan", &mut |m| {
        m.kind == CoreToHostKind::Step as u16 && m.state == CoreState::Running as u8 && m.points_done >= 3
    });
    host.kill().unwrap(); // SIGKILL
    host.wait().unwrap();
    let c = Controller::new(&JAKA_ZU3, ControllerConfig::default(), [None; 3], HOME).unwrap();
    let bound = c.config().watchdog_steps + c.stop_bound_steps(0.008) + 2;
    let stopped = next(Duration::from_secs(10), "the core stopping", &mut |m| {
        m.kind == CoreToHostKind::Step as u16 && m.state == CoreState::Faulted as u8
    });
    let took = stopped.heartbeat - running.heartbeat;
    assert!(took <= bound, "stopped {took} steps after the host died, bound {bound}");
    let text = message_text(&stopped.message).to_string();
    assert!(!text.is_empty(), "the stop says why");
    // the core ends by itself (its parent's death is a SIGTERM to it)
    next(Duration::from_secs(10), "the core's goodbye", &mut |m| {
        m.kind == CoreToHostKind::Goodbye as u16
    });
    drop(rx);
    drop(service);
    drop(node);
    std::thread::sleep(Duration::from_millis(100));
    assert_no_shared_memory_left();
}
