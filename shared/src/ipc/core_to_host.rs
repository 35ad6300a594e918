//! Core to host: every message carries the version, the core's heartbeat,
//! the setpoint, the gripper command and the controller's status; faults and
//! refusals carry a code and a clear text message.

#[cfg(feature = "ipc")]
use iceoryx2::prelude::ZeroCopySend;

use super::PROTOCOL_VERSION;

/// Length of the text message field, bytes (UTF-8, zero padded).
pub const MESSAGE_BYTES: usize = 160;

/// What a [`CoreToHost`] message is for (its `kind` field).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u16)]
pub enum CoreToHostKind {
    /// One servo step: setpoint and status.
    Step = 0,
    /// A plan was accepted (`plan_id`); the core verifies, then runs it.
    PlanAccepted = 1,
    /// A plan was refused (`plan_id`, `code`, `message`).
    PlanRefused = 2,
    /// A message in another protocol version was refused (`code` = its version, `message`).
    VersionRefused = 3,
    /// The core is ending (after a shutdown command or a signal).
    Goodbye = 4,
}

impl CoreToHostKind {
    /// The kind of a wire value, `None` for an unknown one.
    pub fn from_wire(v: u16) -> Option<Self> {
        match v {
            0 => Some(Self::Step),
            1 => Some(Self::PlanAccepted),
            2 => Some(Self::PlanRefused),
            3 => Some(Self::VersionRefused),
            4 => Some(Self::Goodbye),
            _ => None,
        }
    }
}

/// The controller's state on the wire (`state` field), as `rt_core::State`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u8)]
pub enum CoreState {
    /// No plan, standing still.
    Idle = 0,
    /// Verifying a plan's digest, standing still.
    Verifying = 1,
    /// Executing.
    Running = 2,
    /// Plan complete.
    Done = 3,
    /// Decelerating after a fault.
    Stopping = 4,
    /// Fault latched, standing still.
    Faulted = 5,
}

impl CoreState {
    /// The state of a wire value, `None` for an unknown one.
    pub fn from_wire(v: u8) -> Option<Self> {
        match v {
            0 => Some(Self::Idle),
            1 => Some(Self::Verifying),
            2 => Some(Self::Running),
            3 => Some(Self::Done),
            4 => Some(Self::Stopping),
            5 => Some(Self::Faulted),
            _ => None,
        }
    }
}

/// One message from the core to the host.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "ipc", derive(ZeroCopySend))]
#[cfg_attr(feature = "ipc", type_name("twinarm::CoreToHost"))]
#[repr(C)]
pub struct CoreToHost {
    /// [`PROTOCOL_VERSION`] of the sender.
    pub version: u16,
    /// A [`CoreToHostKind`].
    pub kind: u16,
    /// The core's heartbeat counter (its step count).
    pub heartbeat: u32,
    /// The `seq` of the last host message the core took.
    pub host_seq_echo: u32,
    /// The plan the message is about (the last one accepted, for steps).
    pub plan_id: u32,
    /// Joint setpoint, radians.
    pub setpoint_rad: [f32; 6],
    /// Gripper command: 0 open, 1 close.
    pub gripper: u8,
    /// A [`CoreState`].
    pub state: u8,
    /// Sequence number of the gripper command.
    pub gripper_seq: u16,
    /// The segment being executed.
    pub segment: u16,
    /// The fault code (`rt_core::Fault::code`; 0 none), refusal code, or refused version.
    pub code: u16,
    /// Trajectory points executed.
    pub points_done: u32,
    /// Trajectory points of the plan.
    pub points_total: u32,
    /// Digest of the trajectory points executed so far.
    pub digest: u64,
    /// Steps whose deadline was missed so far.
    pub overruns: u32,
    /// Zero.
    pub reserved: u32,
    /// The fault or refusal in words (UTF-8, zero padded); empty otherwise.
    pub message: [u8; MESSAGE_BYTES],
}

impl CoreToHost {
    /// A message of `kind` with everything else zero.
    pub fn new(kind: CoreToHostKind) -> Self {
        Self {
            version: PROTOCOL_VERSION,
            kind: kind as u16,
            heartbeat: 0,
            host_seq_echo: 0,
            plan_id: 0,
            setpoint_rad: [0.0; 6],
            gripper: 0,
            state: CoreState::Idle as u8,
            gripper_seq: 0,
            segment: 0,
            code: 0,
            points_done: 0,
            points_total: 0,
            digest: 0,
            overruns: 0,
            reserved: 0,
            message: [0; MESSAGE_BYTES],
        }
    }

    /// Puts `text` in the message field (cut at a character boundary to fit).
    pub fn set_message(&mut self, text: &str) {
        self.message = [0; MESSAGE_BYTES];
        let mut end = text.len().min(MESSAGE_BYTES);
        while !text.is_char_boundary(end) {
            end -= 1;
        }
        self.message[..end].copy_from_slice(&text.as_bytes()[..end]);
    }
}

/// The text of a message field: up to the first zero, invalid UTF-8 cut off.
pub fn message_text(message: &[u8; MESSAGE_BYTES]) -> &str {
    let n = message.iter().position(|&b| b == 0).unwrap_or(MESSAGE_BYTES);
    match core::str::from_utf8(&message[..n]) {
        Ok(s) => s,
        Err(e) => core::str::from_utf8(&message[..e.valid_up_to()]).unwrap_or(""),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_long_message_is_cut_at_a_character_boundary() {
        let mut m = CoreToHost::new(CoreToHostKind::PlanRefused);
        let text = "é".repeat(100);
        m.set_message(&text);
        let back = message_text(&m.message);
        assert_eq!(back.len(), MESSAGE_BYTES);
        assert!(text.starts_with(back));
        m.set_message("short");
        assert_eq!(message_text(&m.message), "short");
    }
}
