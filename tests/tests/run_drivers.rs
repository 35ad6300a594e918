//! One executor, two kinds of link: the same certified task executed through
//! `twinarm-rt` on the JAKA and gripper protocol emulators (through the real
//! clients, over TCP and a pseudo-terminal) and on the emulated arm and
//! gripper in this process (no socket, no port). The executor is the same;
//! only the [`ArmLink`] and [`GripperLink`] differ, and the outcome must too
//! not: the core runs the certified trajectory (its digest), the arm ends
//! where the trajectory ends, and the gripper events come from the gripper
//! worker with the cube held.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, missing_docs)]

mod common;

use core::time::Duration;

use twinarm_host::gripper::{CTEK_MAP, SimGripper};
use twinarm_host::jaka::{SimController, SimControllerConfig};
use twinarm_host::planner::{HOME, TaskGeometry};
use twinarm_host::run::bounds::following_error_bound_rad;
use twinarm_host::run::{
    ArmLink, EmulatedArm, EmulatedGripper, Executor, ExecutorConfig, GripperLink, RobotAddrs, TaskExecution, TaskInput,
};
use twinarm_shared::{GripperCommand, JAKA_ZU3, JointVector, PAPER_CELL};
use twinarm_tests::twinarm_rt_binary;

static ONE_AT_A_TIME: std::sync::Mutex<()> = std::sync::Mutex::new(());

/// Executes `task` on `arm` and `gripper`; returns the execution and the
/// joints the arm stands at once the executor has finished.
fn execute(name: &str, arm: ArmLink, gripper: GripperLink, task: TaskInput) -> TaskExecution {
    let mut executor = Executor::start(&ExecutorConfig {
        model: JAKA_ZU3,
        arm,
        gripper,
        core_bin: twinarm_rt_binary().unwrap().to_path_buf(),
        period_ms: 8,
        service_prefix: format!("twinarm_drivers_{}_{name}", std::process::id()),
        home: HOME,
        core_timeout: Duration::from_millis(200),
        following_error_rad: Some(following_error_bound_rad(&JAKA_ZU3, 8)),
        open_to_m: TaskGeometry::for_cell(&PAPER_CELL).approach_opening_m,
        velocity_scale: None,
        missed_grip: twinarm_host::run::MissedGrip::Fault,
        stop: None,
        live: None,
    })
    .unwrap();
    let done = executor.execute(task).unwrap();
    executor.finish().unwrap();
    done
}

fn check(what: &str, done: &TaskExecution, end: &JointVector, last_setpoint: &JointVector) {
    assert_eq!(
        done.digest, done.certified_digest,
        "{what}: the core ran another trajectory"
    );
    let bound = following_error_bound_rad(&JAKA_ZU3, 8);
    assert!(
        done.max_deviation_rad <= bound,
        "{what}: deviation {} rad",
        done.max_deviation_rad
    );
    assert!(
        end.max_abs_diff_rad(last_setpoint) < 2e-3,
        "{what}: the arm stands at {end:?}, the trajectory ends at {last_setpoint:?}"
    );
    let closes: Vec<_> = done
        .gripper_events
        .iter()
        .filter(|e| e.command == GripperCommand::Close)
        .collect();
    assert_eq!(closes.len(), 1, "{what}: {:?}", done.gripper_events);
    assert_eq!(closes[0].object_held, Some(true), "{what}: {:?}", closes[0]);
    let gap = closes[0].opening_m.unwrap();
    assert!(
        (gap - PAPER_CELL.cube_size_m[0]).abs() < 2e-3,
        "{what}: closed at {gap} m"
    );
}

#[test]
fn the_executor_drives_the_protocol_emulators_and_the_emulated_links_alike() {
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(std::sync::PoisonError::into_inner);
    let task = common::certified_task();

    // the JAKA controller's and the gripper's protocol emulators, through the real clients
    let mut config = SimControllerConfig::loopback(0, 0);
    config.start = HOME;
    let controller = SimController::spawn(config).unwrap();
    let sim_gripper = SimGripper::spawn(CTEK_MAP, PAPER_CELL.gripper.max_opening_m).unwrap();
    sim_gripper.set_cube_width_m(Some(PAPER_CELL.cube_size_m[0]));
    let arm = ArmLink::Jaka(RobotAddrs {
        command: controller.command_addr(),
        status: controller.status_addr(),
    });
    let over_protocols = execute(
        "protocols",
        arm,
        GripperLink::Modbus(sim_gripper.client_path().to_string()),
        task.clone(),
    );
    let last = over_protocols.samples.last().expect("no core step").1;
    check("over the protocols", &over_protocols, &controller.joints(), &last);

    // the emulated arm and gripper in this process
    let arm = EmulatedArm::new(JAKA_ZU3, HOME);
    let gripper = EmulatedGripper::new(CTEK_MAP, PAPER_CELL.gripper.max_opening_m);
    gripper.set_cube_width_m(Some(PAPER_CELL.cube_size_m[0]));
    let emulated = execute(
        "emulated",
        ArmLink::Emulated(arm.clone()),
        GripperLink::Emulated(gripper),
        task,
    );
    let last = emulated.samples.last().expect("no core step").1;
    check("emulated", &emulated, &arm.joints(), &last);
    assert!(!arm.in_servo_mode(), "the executor left the emulated arm in servo mode");

    // the same trajectory, and the same servo dynamics: the arms stand together
    assert_eq!(emulated.digest, over_protocols.digest);
    assert!(arm.joints().max_abs_diff_rad(&controller.joints()) < 2e-3);
}
