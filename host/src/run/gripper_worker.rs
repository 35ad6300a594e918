//! The gripper on a thread of its own, so a finger motion (up to a second
//! of Modbus polling) never holds up the servo stream: commands go in by
//! sequence number, and each comes back done (with the grip state) or failed.

use core::time::Duration;
use std::sync::mpsc::{self, Receiver, Sender, TryRecvError};
use std::thread::JoinHandle;

use twinarm_shared::GripperCommand;

use super::error::RunError;
use crate::gripper::{GripState, Gripper, GripperStatus};

/// Longest a finger motion may take before it is a fault.
pub const MOTION_TIMEOUT: Duration = Duration::from_secs(2);

/// A command finished: its sequence number and where the fingers stopped.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GripperDone {
    /// The command's sequence number (the core's `gripper_seq`).
    pub seq: u16,
    /// The status once the fingers stopped.
    pub status: GripperStatus,
}

/// The worker thread and its channels.
#[derive(Debug)]
pub struct GripperWorker {
    commands: Option<Sender<(u16, GripperCommand)>>,
    results: Receiver<Result<GripperDone, RunError>>,
    thread: Option<JoinHandle<()>>,
}

fn run_one(gripper: &mut Gripper, command: GripperCommand) -> Result<GripperStatus, RunError> {
    let what = match command {
        GripperCommand::Open => "opening",
        GripperCommand::Close => "closing",
    };
    match command {
        GripperCommand::Open => gripper.open_fingers(),
        GripperCommand::Close => gripper.close_fingers(),
    }
    .map_err(|source| RunError::Gripper { what, source })?;
    let status = gripper
        .wait_idle(MOTION_TIMEOUT)
        .map_err(|source| RunError::Gripper { what, source })?;
    if command == GripperCommand::Close && !status.object_held {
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
    /// starts), then serves commands on a thread.
    pub fn start(mut gripper: Gripper) -> Result<Self, RunError> {
        gripper.init().map_err(|source| RunError::Gripper {
            what: "initialising",
            source,
        })?;
        gripper.wait_idle(MOTION_TIMEOUT).map_err(|source| RunError::Gripper {
            what: "initialising",
            source,
        })?;
        run_one(&mut gripper, GripperCommand::Open)?;
        let (ctx, crx) = mpsc::channel::<(u16, GripperCommand)>();
        let (rtx, rrx) = mpsc::channel();
        let thread = std::thread::Builder::new()
            .name("gripper".into())
            .spawn(move || {
                for (seq, command) in crx {
                    let r = run_one(&mut gripper, command).map(|status| GripperDone { seq, status });
                    let failed = r.is_err();
                    if rtx.send(r).is_err() || failed {
                        break;
                    }
                }
            })
            .map_err(|e| RunError::RelayGone(format!("cannot start the gripper thread: {e}")))?;
        Ok(Self {
            commands: Some(ctx),
            results: rrx,
            thread: Some(thread),
        })
    }

    /// Starts command `seq`.
    pub fn command(&self, seq: u16, command: GripperCommand) -> Result<(), RunError> {
        self.commands
            .as_ref()
            .and_then(|c| c.send((seq, command)).ok())
            .ok_or_else(|| RunError::RelayGone("the gripper thread has ended".into()))
    }

    /// A finished command, if one finished since the last call.
    pub fn poll(&self) -> Option<Result<GripperDone, RunError>> {
        match self.results.try_recv() {
            Ok(r) => Some(r),
            Err(TryRecvError::Empty) => None,
            Err(TryRecvError::Disconnected) => Some(Err(RunError::RelayGone("the gripper thread has ended".into()))),
        }
    }
}

impl Drop for GripperWorker {
    fn drop(&mut self) {
        // closing the channel ends the thread after its current command
        self.commands = None;
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}
