//! Host to core: every message carries the version, a sequence number, the
//! host's heartbeat, the robot state and the host's command; a plan chunk
//! rides in messages of kind [`HostToCoreKind::PlanChunk`].

#[cfg(feature = "ipc")]
use iceoryx2::prelude::ZeroCopySend;

use super::PROTOCOL_VERSION;
use super::chunking::PlanChunk;

/// What a [`HostToCore`] message is for (its `kind` field).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u16)]
pub enum HostToCoreKind {
    /// Heartbeat, robot state and command only.
    Tick = 0,
    /// A plan chunk besides (the `chunk` field).
    PlanChunk = 1,
}

impl HostToCoreKind {
    /// The kind of a wire value, `None` for an unknown one.
    pub fn from_wire(v: u16) -> Option<Self> {
        match v {
            0 => Some(Self::Tick),
            1 => Some(Self::PlanChunk),
            _ => None,
        }
    }
}

/// The host's command (its `command` field).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u8)]
pub enum HostCommand {
    /// Nothing.
    None = 0,
    /// Stop the arm (a latched fault).
    Stop = 1,
    /// Clear a latched fault.
    Clear = 2,
    /// End the core process (after stopping).
    Shutdown = 3,
}

impl HostCommand {
    /// The command of a wire value, `None` for an unknown one.
    pub fn from_wire(v: u8) -> Option<Self> {
        match v {
            0 => Some(Self::None),
            1 => Some(Self::Stop),
            2 => Some(Self::Clear),
            3 => Some(Self::Shutdown),
            _ => None,
        }
    }
}

/// The robot as the host's links measure it.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "ipc", derive(ZeroCopySend))]
#[repr(C)]
pub struct RobotState {
    /// Measured joints, radians.
    pub joints_rad: [f32; 6],
    /// Sequence number of the last gripper command the gripper finished.
    pub gripper_done_seq: u16,
    /// 1 when `joints_rad` holds a measurement, 0 before the first one.
    pub valid: u8,
    /// Zero.
    pub reserved: u8,
}

/// One message from the host to the core.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "ipc", derive(ZeroCopySend))]
#[cfg_attr(feature = "ipc", type_name("twinarm::HostToCore"))]
#[repr(C)]
pub struct HostToCore {
    /// [`PROTOCOL_VERSION`] of the sender.
    pub version: u16,
    /// A [`HostToCoreKind`].
    pub kind: u16,
    /// Message counter (the core echoes it, for round-trip timing).
    pub seq: u32,
    /// The host's heartbeat counter: it changes at least once per servo period.
    pub heartbeat: u32,
    /// A [`HostCommand`].
    pub command: u8,
    /// Zero.
    pub reserved: [u8; 3],
    /// The robot state.
    pub robot: RobotState,
    /// The plan chunk (kind [`HostToCoreKind::PlanChunk`]; zeros otherwise).
    pub chunk: PlanChunk,
}

impl HostToCore {
    /// A tick: heartbeat, robot state and command.
    pub fn tick(seq: u32, heartbeat: u32, robot: RobotState, command: HostCommand) -> Self {
        Self {
            version: PROTOCOL_VERSION,
            kind: HostToCoreKind::Tick as u16,
            seq,
            heartbeat,
            command: command as u8,
            reserved: [0; 3],
            robot,
            chunk: PlanChunk::EMPTY,
        }
    }

    /// A tick carrying `chunk`.
    pub fn with_chunk(mut self, chunk: PlanChunk) -> Self {
        self.kind = HostToCoreKind::PlanChunk as u16;
        self.chunk = chunk;
        self
    }
}
