//! The messages between the host and `twinarm-rt` (docs/design.md, "Processes
//! and messages"): one fixed-size `#[repr(C)]` payload per direction, each
//! carrying [`PROTOCOL_VERSION`], and the plan split into fixed-size chunks
//! that are checked field by field on reassembly.
//!
//! With the `ipc` feature the payloads derive iceoryx2's `ZeroCopySend` (that
//! pulls in std: only the two processes enable it; the types themselves are
//! `no_std`).
//!
//! ```
//! use twinarm_shared::ipc::{PlanAssembler, plan_chunks, MAX_PLAN_CHUNKS};
//! use twinarm_shared::{JointVector, Plan, SceneSnapshot};
//!
//! # fn main() -> Result<(), twinarm_shared::ipc::ChunkError> {
//! let plan = Plan { cube_id: 1, start: JointVector::ZERO, segments: heapless::Vec::new(), trajectory_digest: 7 };
//! let scene = SceneSnapshot { target_m: [0.1, 0.45, 0.03], ..SceneSnapshot::EMPTY };
//! let mut buf = [0_u8; twinarm_shared::ipc::MAX_PLAN_BYTES];
//! let chunks = plan_chunks(42, &plan, &scene, &mut buf)?;
//! let mut asm = PlanAssembler::new();
//! let mut done = None;
//! for c in chunks {
//!     done = asm.push(&c)?;
//! }
//! // the last chunk completes it
//! assert_eq!(done, Some((42, plan, scene)));
//! # Ok(())
//! # }
//! ```

mod chunking;
mod core_to_host;
mod crc;
mod host_to_core;

pub use chunking::{
    CHUNK_BYTES, ChunkError, MAX_PLAN_BYTES, MAX_PLAN_CHUNKS, PlanAssembler, PlanChunk, PlanChunks, plan_chunks,
};
pub use core_to_host::{CoreState, CoreToHost, CoreToHostKind, MESSAGE_BYTES, message_text};
pub use crc::crc32;
pub use host_to_core::{HostCommand, HostToCore, HostToCoreKind, RobotState};

/// The protocol version both sides must speak; bumped on any change of a
/// payload's layout or meaning.
pub const PROTOCOL_VERSION: u16 = 3;

/// iceoryx2 service carrying [`HostToCore`].
pub const HOST_TO_CORE_SERVICE: &str = "twinarm/host_to_core";
/// iceoryx2 service carrying [`CoreToHost`].
pub const CORE_TO_HOST_SERVICE: &str = "twinarm/core_to_host";

/// A message in a version this side does not speak.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct VersionMismatch {
    /// The version in the message.
    pub theirs: u16,
    /// [`PROTOCOL_VERSION`].
    pub ours: u16,
}

impl core::fmt::Display for VersionMismatch {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        write!(
            f,
            "protocol version mismatch: the peer speaks version {}, this side version {}; refusing to talk \
             (run a host and a twinarm-rt of the same build)",
            self.theirs, self.ours
        )
    }
}

impl core::error::Error for VersionMismatch {}

/// `Ok` when `version` is [`PROTOCOL_VERSION`].
pub fn check_version(version: u16) -> Result<(), VersionMismatch> {
    if version == PROTOCOL_VERSION {
        Ok(())
    } else {
        Err(VersionMismatch {
            theirs: version,
            ours: PROTOCOL_VERSION,
        })
    }
}

/// Buffer of the core's subscriber to [`HOST_TO_CORE_SERVICE`], messages: a
/// whole plan's chunks fit, with ticks besides.
pub const HOST_TO_CORE_BUFFER: usize = 2 * MAX_PLAN_CHUNKS + 8;
/// Buffer of the host's subscriber to [`CORE_TO_HOST_SERVICE`], messages.
pub const CORE_TO_HOST_BUFFER: usize = 64;
