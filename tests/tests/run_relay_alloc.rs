//! The relay's answer to a core step allocates nothing once a plan runs: a
//! certified task executed through `twinarm-rt`, on the JAKA and gripper
//! protocol emulators (the real clients, `servo_j` over TCP, the status
//! stream, Modbus on a pseudo-terminal) and on the emulated arm and gripper
//! in this process. A counting global allocator counts the allocations made
//! on the relay thread (the thread named `relay`) while the plan is between
//! a tenth and nine tenths done (the live view says where it is); the plan's
//! start (its buffers sized) and its end (the result handed back) lie
//! outside that window, every step inside it (gripper commands among them)
//! counts.
//!
//! One allocation per step is not the relay's: iceoryx2 0.10's publisher
//! allocates a 48-byte `Rc` for every sample it loans (`send_copy` ->
//! `loan_uninit` -> `ChunkMutSharedState::new`), so each tick the relay sends
//! costs one. The test tells it apart by its size and holds it to one per
//! step; any other allocation on the relay thread fails it.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, missing_docs)]

mod common;

use core::alloc::{GlobalAlloc, Layout};
use core::cell::Cell;
use core::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use core::time::Duration;
use std::alloc::System;
use std::sync::mpsc;

use twinarm_host::gripper::{CTEK_MAP, SimGripper};
use twinarm_host::jaka::{SimController, SimControllerConfig};
use twinarm_host::planner::{HOME, TaskGeometry};
use twinarm_host::run::bounds::following_error_bound_rad;
use twinarm_host::run::{
    ArmLink, EmulatedArm, EmulatedGripper, Executor, ExecutorConfig, GripperLink, LiveStep, RobotAddrs, TaskInput,
};
use twinarm_shared::{GripperCommand, JAKA_ZU3, PAPER_CELL};
use twinarm_tests::twinarm_rt_binary;

struct Counting;

static COUNTING: AtomicBool = AtomicBool::new(false);
static RELAY_ALLOCATIONS: AtomicU64 = AtomicU64::new(0);
/// Allocations of another size than iceoryx2's sample loan.
static RELAY_OTHER: AtomicU64 = AtomicU64::new(0);
static LAST_OTHER_SIZE: AtomicU64 = AtomicU64::new(0);

/// The size of the `Rc` iceoryx2 0.10's publisher allocates per loaned sample.
const IPC_LOAN_BYTES: usize = 48;

fn count(layout: Layout) {
    RELAY_ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
    if layout.size() != IPC_LOAN_BYTES {
        RELAY_OTHER.fetch_add(1, Ordering::Relaxed);
        LAST_OTHER_SIZE.store(layout.size() as u64, Ordering::Relaxed);
    }
}

thread_local! {
    /// 0: not known yet, 1: the relay thread, 2: another thread, 3: being found out.
    static THREAD_KIND: Cell<u8> = const { Cell::new(0) };
}

/// Whether the calling thread is the relay (found out once per thread; an
/// allocation made while finding out is not counted).
fn on_relay_thread() -> bool {
    THREAD_KIND
        .try_with(|kind| match kind.get() {
            1 => true,
            0 => {
                kind.set(3);
                let relay = std::thread::current().name() == Some("relay");
                kind.set(if relay { 1 } else { 2 });
                relay
            }
            _ => false,
        })
        .unwrap_or(false)
}

// SAFETY: forwards to the system allocator, only counting calls.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        if COUNTING.load(Ordering::Relaxed) && on_relay_thread() {
            count(layout);
        }
        // SAFETY: the caller's layout contract is passed on unchanged.
        unsafe { System.alloc(layout) }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: `ptr` came from `System.alloc` with this layout.
        unsafe { System.dealloc(ptr, layout) }
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        if COUNTING.load(Ordering::Relaxed) && on_relay_thread() {
            count(Layout::from_size_align(new_size, layout.align()).unwrap_or(layout));
        }
        // SAFETY: `ptr` came from `System.alloc` with this layout; the caller upholds the rest.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

static ONE_AT_A_TIME: std::sync::Mutex<()> = std::sync::Mutex::new(());

/// What the window saw.
#[derive(Debug)]
struct Window {
    steps: u64,
    allocations: u64,
    /// Of another size than iceoryx2's sample loan.
    other: u64,
    last_other_size: u64,
    gripper_changes: u32,
}

/// Executes `task` on `arm` and `gripper`, counting the relay thread's
/// allocations over the steps between a tenth and nine tenths of the plan.
fn count_allocations(name: &str, arm: ArmLink, gripper: GripperLink, task: TaskInput) -> Window {
    let (live_tx, live_rx) = mpsc::sync_channel::<LiveStep>(1 << 16);
    let watcher = std::thread::spawn(move || {
        let mut steps = 0_u64;
        let mut gripper_changes = 0_u32;
        let mut last_gripper: Option<GripperCommand> = None;
        let mut at_start = (0, 0);
        let mut at_end = None;
        let counts = || {
            (
                RELAY_ALLOCATIONS.load(Ordering::Relaxed),
                RELAY_OTHER.load(Ordering::Relaxed),
            )
        };
        for s in live_rx {
            let total = u64::from(s.points_total.max(1));
            let done = u64::from(s.points_done);
            if at_end.is_some() {
                continue;
            }
            if !COUNTING.load(Ordering::Relaxed) && done * 10 >= total && done * 10 < total * 9 {
                at_start = counts();
                COUNTING.store(true, Ordering::Relaxed);
                last_gripper = Some(s.gripper);
                continue;
            }
            if COUNTING.load(Ordering::Relaxed) {
                if done * 10 >= total * 9 {
                    COUNTING.store(false, Ordering::Relaxed);
                    at_end = Some(counts());
                    continue;
                }
                steps += 1;
                if last_gripper != Some(s.gripper) {
                    gripper_changes += 1;
                    last_gripper = Some(s.gripper);
                }
            }
        }
        COUNTING.store(false, Ordering::Relaxed);
        let end = at_end.unwrap_or_else(counts);
        Window {
            steps,
            allocations: end.0 - at_start.0,
            other: end.1 - at_start.1,
            last_other_size: LAST_OTHER_SIZE.load(Ordering::Relaxed),
            gripper_changes,
        }
    });
    let mut executor = Executor::start(&ExecutorConfig {
        model: JAKA_ZU3,
        arm,
        gripper,
        core_bin: twinarm_rt_binary().unwrap().to_path_buf(),
        period_ms: 8,
        service_prefix: format!("twinarm_relay_alloc_{}_{name}", std::process::id()),
        home: HOME,
        core_timeout: Duration::from_millis(500),
        following_error_rad: Some(following_error_bound_rad(&JAKA_ZU3, 8)),
        open_to_m: TaskGeometry::for_cell(&PAPER_CELL).approach_opening_m,
        velocity_scale: None,
        missed_grip: twinarm_host::run::MissedGrip::Fault,
        stop: None,
        live: Some(live_tx),
    })
    .unwrap();
    let done = executor.execute(task).unwrap();
    assert_eq!(
        done.digest, done.certified_digest,
        "{name}: the core ran another trajectory"
    );
    executor.finish().unwrap();
    watcher.join().unwrap()
}

fn report(what: &str, w: &Window) {
    eprintln!(
        "{what}: {} relay-thread allocations over {} core steps ({:.2} per step; {} ({:.2} per step) besides \
         iceoryx2's {IPC_LOAN_BYTES}-byte sample loans), {} gripper commands among them",
        w.allocations,
        w.steps,
        w.allocations as f64 / w.steps.max(1) as f64,
        w.other,
        w.other as f64 / w.steps.max(1) as f64,
        w.gripper_changes
    );
}

fn assert_no_allocation_per_step(what: &str, w: &Window) {
    assert!(w.steps >= 100, "{what}: a window of only {} steps: {w:?}", w.steps);
    assert_eq!(
        w.other, 0,
        "{what}: the relay allocated on its step path (the last of {} bytes): {w:?}",
        w.last_other_size
    );
    // one tick per step, one loan per tick (the window's edges may hold a few ticks more than steps)
    assert!(
        w.allocations <= w.steps + 4,
        "{what}: more sample loans than ticks: {w:?}"
    );
}

#[test]
fn a_relay_step_allocates_nothing_over_the_protocols_or_in_process() {
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(std::sync::PoisonError::into_inner);
    let task = common::certified_task();

    let mut config = SimControllerConfig::loopback(0, 0);
    config.start = HOME;
    let controller = SimController::spawn(config).unwrap();
    let sim_gripper = SimGripper::spawn(CTEK_MAP, PAPER_CELL.gripper.max_opening_m).unwrap();
    sim_gripper.set_cube_width_m(Some(PAPER_CELL.cube_size_m[0]));
    let arm = ArmLink::Jaka(RobotAddrs {
        command: controller.command_addr(),
        status: controller.status_addr(),
    });
    let over_protocols = count_allocations(
        "protocols",
        arm,
        GripperLink::Modbus(sim_gripper.client_path().to_string()),
        task.clone(),
    );

    let arm = EmulatedArm::new(JAKA_ZU3, HOME);
    let gripper = EmulatedGripper::new(CTEK_MAP, PAPER_CELL.gripper.max_opening_m);
    gripper.set_cube_width_m(Some(PAPER_CELL.cube_size_m[0]));
    let in_process = count_allocations("emulated", ArmLink::Emulated(arm), GripperLink::Emulated(gripper), task);

    report("over the protocols", &over_protocols);
    report("in process", &in_process);
    assert_no_allocation_per_step("over the protocols", &over_protocols);
    assert_no_allocation_per_step("in process", &in_process);
}
