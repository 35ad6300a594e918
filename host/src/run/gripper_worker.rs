//! The gripper on a thread of its own, so a finger motion (up to a second
//! of Modbus polling) never holds up the servo stream: commands go in by
//! sequence number, and each comes back done (with the grip state) or failed,
//! over wait-free rings (the relay never waits for the thread). The thread
//! runs with normal scheduling (it waits on I/O); the log and the emulated
//! gripper's model it shares with other threads are normal threads' locks.
//! The thread also logs every command it runs, with when it was commanded,
//! when it was done, where the fingers stopped and why it failed, into a
//! [`GripperLog`] the executor turns into a recording's gripper events.

use core::sync::atomic::{AtomicBool, Ordering};
use core::time::Duration;
use std::sync::{Arc, Mutex, PoisonError};
use std::thread::JoinHandle;
use std::time::Instant;

use twinarm_shared::GripperCommand;

use super::error::RunError;
use super::gripper_driver::GripperDriver;
use crate::gripper::{GripState, GripperStatus};
use crate::jaka::spsc;

/// Longest a finger motion may take before it is a fault.
pub const MOTION_TIMEOUT: Duration = Duration::from_secs(2);

/// What a close on nothing (the gripper reports no object) does.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum MissedGrip {
    /// It is a fault: the relay stops the robot and the run ends there.
    #[default]
    Fault,
    /// It is logged (no object held) and the plan goes on with empty
    /// fingers (its path was certified holding the cube, so it is clear
    /// without it); whoever runs the task judges it failed.
    CarryOn,
}

/// A command finished: its sequence number and where the fingers stopped.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GripperDone {
    /// The command's sequence number (the core's `gripper_seq`).
    pub seq: u16,
    /// The status once the fingers stopped.
    pub status: GripperStatus,
}

/// One command as the gripper thread ran it.
#[derive(Clone, Debug, PartialEq)]
pub struct GripperLogEntry {
    /// The command's sequence number.
    pub seq: u16,
    /// Open or close.
    pub command: GripperCommand,
    /// When the relay commanded it.
    pub commanded_at: Instant,
    /// When the fingers stopped or the command failed (none: still running).
    pub done_at: Option<Instant>,
    /// The gap between the fingers once they stopped, metres (none: not known).
    pub opening_m: Option<f32>,
    /// An object was held once the fingers stopped (none: not known).
    pub object_held: Option<bool>,
    /// Why it failed (none: it did not, or it is still running).
    pub fault: Option<String>,
}

/// The gripper thread's log, shared with whoever reads it (it grows until
/// drained with [`take_log`]).
pub type GripperLog = Arc<Mutex<Vec<GripperLogEntry>>>;

/// Takes every entry logged so far out of `log`.
pub fn take_log(log: &GripperLog) -> Vec<GripperLogEntry> {
    core::mem::take(&mut *log.lock().unwrap_or_else(PoisonError::into_inner))
}

/// Enters a finished command's outcome into its log entry.
fn log_outcome(log: &GripperLog, seq: u16, r: &Result<GripperStatus, RunError>) {
    let mut entries = log.lock().unwrap_or_else(PoisonError::into_inner);
    let Some(e) = entries.iter_mut().rev().find(|e| e.seq == seq) else {
        return;
    };
    e.done_at = Some(Instant::now());
    match r {
        Ok(status) => {
            e.opening_m = Some(status.opening_m);
            e.object_held = Some(status.object_held);
        }
        Err(err) => {
            if let RunError::GripperMissed { opening_m, .. } = err {
                // the fingers stopped, but not as commanded: closed on nothing, or opened still holding
                e.opening_m = Some(*opening_m);
                e.object_held = Some(e.command == GripperCommand::Open);
            }
            e.fault = Some(err.to_string());
        }
    }
}

/// Commands in flight at most (the core has one gripper command in force;
/// a new one only after the last is done).
const COMMANDS: usize = 8;

/// A command as queued: its sequence number, open or close, when the relay commanded it.
type Queued = (u16, GripperCommand, Instant);

/// The worker thread and its rings. The relay (real-time) pushes commands
/// into a wait-free SPSC ring and wakes the thread (`unpark`, no lock); the
/// thread pushes each outcome into another ring the relay polls. Neither side
/// waits for the other or allocates per command.
#[derive(Debug)]
pub struct GripperWorker {
    commands: spsc::Producer<Queued, COMMANDS>,
    results: spsc::Consumer<Result<GripperDone, RunError>, COMMANDS>,
    /// Set by the worker to end the thread; set by the thread when it has ended.
    closed: Arc<AtomicBool>,
    ended: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
}

fn run_one(
    gripper: &mut dyn GripperDriver,
    command: GripperCommand,
    open_to_m: f32,
    missed: MissedGrip,
) -> Result<GripperStatus, RunError> {
    let what = match command {
        GripperCommand::Open => "opening",
        GripperCommand::Close => "closing",
    };
    match command {
        GripperCommand::Open => gripper.command_opening_m(open_to_m),
        GripperCommand::Close => gripper.close_fingers(),
    }
    .map_err(|source| RunError::Gripper { what, source })?;
    let status = gripper
        .wait_idle(MOTION_TIMEOUT)
        .map_err(|source| RunError::Gripper { what, source })?;
    if command == GripperCommand::Close && !status.object_held && missed == MissedGrip::Fault {
        return Err(RunError::GripperMissed {
            opening_m: status.opening_m,
            state: format!("{:?}", status.state),
        });
    }
    if command == GripperCommand::Open && status.state == GripState::Caught {
        return Err(RunError::GripperMissed {
            opening_m: status.opening_m,
            state: "still holding after opening".into(),
        });
    }
    Ok(status)
}

impl GripperWorker {
    /// Initialises and opens `gripper` (blocking, before the servo stream
    /// starts), then serves commands on a thread. An open command opens the
    /// fingers to `open_to_m` (the gap the plans were certified with).
    /// Every command it runs is logged in `log`; a close on nothing is as `missed` says.
    pub fn start(
        mut gripper: Box<dyn GripperDriver>,
        log: GripperLog,
        open_to_m: f32,
        missed: MissedGrip,
    ) -> Result<Self, RunError> {
        gripper.init().map_err(|source| RunError::Gripper {
            what: "initialising",
            source,
        })?;
        gripper.wait_idle(MOTION_TIMEOUT).map_err(|source| RunError::Gripper {
            what: "initialising",
            source,
        })?;
        run_one(gripper.as_mut(), GripperCommand::Open, open_to_m, missed)?;
        let (ctx, mut crx) = spsc::channel::<Queued, COMMANDS>();
        let (mut rtx, rrx) = spsc::channel::<Result<GripperDone, RunError>, COMMANDS>();
        let closed = Arc::new(AtomicBool::new(false));
        let ended = Arc::new(AtomicBool::new(false));
        let (cl, en) = (Arc::clone(&closed), Arc::clone(&ended));
        let thread = std::thread::Builder::new()
            .name("gripper".into())
            .spawn(move || {
                // not a real-time thread (it waits on the gripper's I/O), though started by the relay
                if let Err(e) = super::thread_priority::make_this_thread_normal() {
                    eprintln!("twinarm: gripper thread: cannot leave SCHED_FIFO ({e})");
                }
                loop {
                    let Some((seq, command, commanded_at)) = crx.pop() else {
                        if cl.load(Ordering::Acquire) {
                            break;
                        }
                        std::thread::park_timeout(Duration::from_millis(50));
                        continue;
                    };
                    log.lock()
                        .unwrap_or_else(PoisonError::into_inner)
                        .push(GripperLogEntry {
                            seq,
                            command,
                            commanded_at,
                            done_at: None,
                            opening_m: None,
                            object_held: None,
                            fault: None,
                        });
                    let r = run_one(gripper.as_mut(), command, open_to_m, missed);
                    // logged before the relay hears of it: a finished task's log is complete
                    log_outcome(&log, seq, &r);
                    let r = r.map(|status| GripperDone { seq, status });
                    let failed = r.is_err();
                    // the relay takes one outcome per command it sent: the ring has room
                    if rtx.push(r).is_err() || failed {
                        break;
                    }
                }
                en.store(true, Ordering::Release);
            })
            .map_err(|e| RunError::RelayGone(format!("cannot start the gripper thread: {e}")))?;
        Ok(Self {
            commands: ctx,
            results: rrx,
            closed,
            ended,
            thread: Some(thread),
        })
    }

    /// Starts command `seq` (never waits, allocates nothing).
    pub fn command(&mut self, seq: u16, command: GripperCommand) -> Result<(), RunError> {
        if self.ended.load(Ordering::Acquire) {
            return Err(RunError::RelayGone("the gripper thread has ended".into()));
        }
        self.commands
            .push((seq, command, Instant::now()))
            .map_err(|_| RunError::RelayGone(format!("the gripper thread is {COMMANDS} commands behind")))?;
        if let Some(t) = &self.thread {
            t.thread().unpark();
        }
        Ok(())
    }

    /// A finished command, if one finished since the last call (never waits).
    pub fn poll(&mut self) -> Option<Result<GripperDone, RunError>> {
        if let Some(r) = self.results.pop() {
            return Some(r);
        }
        if self.ended.load(Ordering::Acquire) {
            // an outcome pushed just before the thread ended comes first
            return Some(
                self.results
                    .pop()
                    .unwrap_or_else(|| Err(RunError::RelayGone("the gripper thread has ended".into()))),
            );
        }
        None
    }
}

impl Drop for GripperWorker {
    fn drop(&mut self) {
        // the thread ends after its current command
        self.closed.store(true, Ordering::Release);
        if let Some(t) = self.thread.take() {
            t.thread().unpark();
            let _ = t.join();
        }
    }
}
#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

    use super::*;
    use crate::gripper::{CTEK_MAP, Gripper, GripperConfig, SimGripper};
    use crate::run::EmulatedGripper;
    use twinarm_shared::PAPER_CELL;

    fn wait_result(w: &mut GripperWorker) -> Result<GripperDone, RunError> {
        let t0 = Instant::now();
        loop {
            if let Some(r) = w.poll() {
                return r;
            }
            assert!(
                t0.elapsed() < Duration::from_secs(10),
                "no answer from the gripper thread"
            );
            std::thread::sleep(Duration::from_millis(5));
        }
    }

    #[test]
    fn every_command_is_logged_with_its_outcome_and_a_missed_grip_with_its_fault() {
        // over Modbus RTU, to the emulator on a pseudo-terminal
        let sim = SimGripper::spawn(CTEK_MAP, PAPER_CELL.gripper.max_opening_m).unwrap();
        let gripper = Gripper::open(sim.client_path(), GripperConfig::default()).unwrap();
        logs_every_command(Box::new(gripper), &|w| sim.set_cube_width_m(w));
        // the emulated gripper in this process
        let emulated = EmulatedGripper::new(CTEK_MAP, PAPER_CELL.gripper.max_opening_m);
        let handle = emulated.clone();
        logs_every_command(Box::new(emulated), &|w| handle.set_cube_width_m(w));
    }

    fn logs_every_command(gripper: Box<dyn GripperDriver>, set_cube_width_m: &dyn Fn(Option<f32>)) {
        let cube_m = PAPER_CELL.cube_size_m[0];
        set_cube_width_m(Some(cube_m));
        let log = GripperLog::default();
        // open to the planner's approach gap, short of the full stroke
        let open_to_m = 0.045;
        assert!(open_to_m < PAPER_CELL.gripper.max_opening_m);
        let mut w = GripperWorker::start(gripper, log.clone(), open_to_m, MissedGrip::Fault).unwrap();
        assert!(
            take_log(&log).is_empty(),
            "the opening at start is not a task's command"
        );
        w.command(1, GripperCommand::Close).unwrap();
        let done = wait_result(&mut w).unwrap();
        assert_eq!(done.seq, 1);
        w.command(2, GripperCommand::Open).unwrap();
        wait_result(&mut w).unwrap();
        let entries = take_log(&log);
        assert_eq!(entries.len(), 2, "{entries:?}");
        let close = &entries[0];
        assert_eq!((close.seq, close.command), (1, GripperCommand::Close));
        assert!(close.done_at.is_some_and(|d| d >= close.commanded_at));
        assert_eq!(close.object_held, Some(true));
        let gap = close.opening_m.unwrap();
        assert!((gap - cube_m).abs() < 2e-3, "closed on the cube at {gap} m");
        assert!(close.fault.is_none());
        assert_eq!(entries[1].object_held, Some(false));
        let opened = entries[1].opening_m.unwrap();
        assert!((opened - open_to_m).abs() < 1e-3, "opened to {opened} m");
        // no cube between the fingers: the close fails, logged with its fault before it is reported
        set_cube_width_m(None);
        w.command(3, GripperCommand::Close).unwrap();
        assert!(wait_result(&mut w).is_err());
        let entries = take_log(&log);
        assert_eq!(entries.len(), 1, "{entries:?}");
        assert_eq!(entries[0].object_held, Some(false));
        assert!(
            entries[0].fault.as_deref().is_some_and(|f| !f.is_empty()),
            "{entries:?}"
        );
        assert!(entries[0].done_at.is_some());
    }
}
