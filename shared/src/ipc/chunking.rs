//! A plan (with its scene snapshot) as fixed-size chunks: postcard-encoded,
//! split into [`CHUNK_BYTES`] pieces with sequence numbers, a CRC each and
//! the plan's digest, and reassembled with every field checked. Bad, garbled
//! or out-of-order chunks give a [`ChunkError`], never a panic.

#[cfg(feature = "ipc")]
use iceoryx2::prelude::ZeroCopySend;

use super::crc::crc32;
use crate::plan::Plan;
use crate::policy_io::SceneSnapshot;

/// Payload bytes of one chunk.
pub const CHUNK_BYTES: usize = 4096;
/// Most bytes an encoded plan and snapshot take (32 joint segments of 64 waypoints fit).
pub const MAX_PLAN_BYTES: usize = 13 * CHUNK_BYTES;
/// Most chunks of one plan.
pub const MAX_PLAN_CHUNKS: usize = MAX_PLAN_BYTES / CHUNK_BYTES;

/// One piece of an encoded plan.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "ipc", derive(ZeroCopySend))]
#[repr(C)]
pub struct PlanChunk {
    /// The plan's id, chosen by the host (the same in every chunk of a plan).
    pub plan_id: u32,
    /// This chunk's index, 0-based.
    pub index: u16,
    /// Chunks of the plan.
    pub count: u16,
    /// Bytes used in `bytes`.
    pub len: u16,
    /// Zero.
    pub reserved: u16,
    /// Bytes of the whole encoded plan.
    pub total_len: u32,
    /// CRC-32 of `bytes[..len]`.
    pub crc: u32,
    /// Zero.
    pub reserved2: u32,
    /// The plan's trajectory digest.
    pub trajectory_digest: u64,
    /// The bytes.
    pub bytes: [u8; CHUNK_BYTES],
}

impl PlanChunk {
    /// A chunk of zeros (in messages that carry none).
    pub const EMPTY: Self = Self {
        plan_id: 0,
        index: 0,
        count: 0,
        len: 0,
        reserved: 0,
        total_len: 0,
        crc: 0,
        reserved2: 0,
        trajectory_digest: 0,
        bytes: [0; CHUNK_BYTES],
    };
}

/// Why a plan could not be split or a chunk was refused.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum ChunkError {
    /// The plan and snapshot do not encode into [`MAX_PLAN_BYTES`].
    PlanTooLarge,
    /// `count` is 0 or above [`MAX_PLAN_CHUNKS`], or `total_len` does not
    /// fit `count` chunks.
    BadCount {
        /// The chunk's `count`.
        count: u16,
        /// The chunk's `total_len`.
        total_len: u32,
    },
    /// `index` is not below `count`.
    IndexOutOfRange {
        /// The chunk's `index`.
        index: u16,
        /// The chunk's `count`.
        count: u16,
    },
    /// A chunk came out of order (the assembly starts again at index 0).
    OutOfOrder {
        /// The index expected.
        expected: u16,
        /// The index received.
        got: u16,
    },
    /// `len` is not what `total_len` and `index` make it.
    BadLength {
        /// The chunk's index.
        index: u16,
        /// The chunk's `len`.
        len: u16,
    },
    /// `plan_id`, `count`, `total_len` or the digest differ from the plan's first chunk.
    Inconsistent {
        /// The chunk's index.
        index: u16,
    },
    /// The chunk's bytes do not match its CRC (garbled).
    BadCrc {
        /// The chunk's index.
        index: u16,
    },
    /// The reassembled bytes do not decode as a plan and snapshot.
    Decode,
    /// Bytes are left over after the plan and snapshot.
    TrailingBytes,
    /// The decoded plan's digest differs from the chunks' digest.
    DigestMismatch,
}

impl core::fmt::Display for ChunkError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match *self {
            Self::PlanTooLarge => write!(f, "plan: does not encode into {MAX_PLAN_BYTES} bytes"),
            Self::BadCount { count, total_len } => write!(
                f,
                "plan chunk: count {count} with total length {total_len} is invalid (1..={MAX_PLAN_CHUNKS} chunks of {CHUNK_BYTES} bytes)"
            ),
            Self::IndexOutOfRange { index, count } => {
                write!(f, "plan chunk: index {index} is not below the count {count}")
            }
            Self::OutOfOrder { expected, got } => {
                write!(
                    f,
                    "plan chunk: index {got} arrived where {expected} was expected; resend from 0"
                )
            }
            Self::BadLength { index, len } => write!(f, "plan chunk {index}: length {len} is inconsistent"),
            Self::Inconsistent { index } => {
                write!(
                    f,
                    "plan chunk {index}: plan id, count, length or digest differ from chunk 0"
                )
            }
            Self::BadCrc { index } => write!(f, "plan chunk {index}: CRC mismatch (garbled)"),
            Self::Decode => write!(f, "plan: the reassembled bytes are not a valid plan and scene"),
            Self::TrailingBytes => write!(f, "plan: bytes left over after the plan and scene"),
            Self::DigestMismatch => write!(f, "plan: its digest differs from the digest in its chunks"),
        }
    }
}

impl core::error::Error for ChunkError {}

/// The chunks of an encoded plan, in order.
#[derive(Clone, Debug)]
pub struct PlanChunks<'a> {
    bytes: &'a [u8],
    plan_id: u32,
    digest: u64,
    next: u16,
    count: u16,
}

impl PlanChunks<'_> {
    /// Chunks of the plan.
    pub fn count(&self) -> u16 {
        self.count
    }
}

impl Iterator for PlanChunks<'_> {
    type Item = PlanChunk;

    fn next(&mut self) -> Option<PlanChunk> {
        if self.next >= self.count {
            return None;
        }
        let at = usize::from(self.next) * CHUNK_BYTES;
        let end = (at + CHUNK_BYTES).min(self.bytes.len());
        let piece = self.bytes.get(at..end)?;
        let mut c = PlanChunk {
            plan_id: self.plan_id,
            index: self.next,
            count: self.count,
            len: piece.len() as u16,
            total_len: self.bytes.len() as u32,
            crc: crc32(piece),
            trajectory_digest: self.digest,
            ..PlanChunk::EMPTY
        };
        c.bytes[..piece.len()].copy_from_slice(piece);
        self.next += 1;
        Some(c)
    }
}

/// Encodes `plan` and `scene` into `buf` and returns its chunks.
pub fn plan_chunks<'a>(
    plan_id: u32,
    plan: &Plan,
    scene: &SceneSnapshot,
    buf: &'a mut [u8; MAX_PLAN_BYTES],
) -> Result<PlanChunks<'a>, ChunkError> {
    let used = postcard::to_slice(&(plan, scene), &mut buf[..]).map_err(|_| ChunkError::PlanTooLarge)?;
    let n = used.len();
    let count = n.div_ceil(CHUNK_BYTES).max(1) as u16;
    Ok(PlanChunks {
        bytes: &buf[..n],
        plan_id,
        digest: plan.trajectory_digest,
        next: 0,
        count,
    })
}

/// Reassembles chunks into a plan. Fixed size; no allocation.
#[derive(Clone, Debug)]
pub struct PlanAssembler {
    buf: [u8; MAX_PLAN_BYTES],
    first: Option<PlanChunk>,
    next: u16,
}

impl Default for PlanAssembler {
    fn default() -> Self {
        Self::new()
    }
}

impl PlanAssembler {
    /// An assembler waiting for chunk 0.
    pub fn new() -> Self {
        Self {
            buf: [0; MAX_PLAN_BYTES],
            first: None,
            next: 0,
        }
    }

    /// Forgets a partial plan.
    pub fn reset(&mut self) {
        self.first = None;
        self.next = 0;
    }

    /// Takes `chunk`; `Ok(Some((plan_id, plan, scene)))` when it completes a
    /// plan. Chunk 0 always starts a new plan. On an error the partial plan
    /// is dropped (resend from chunk 0).
    pub fn push(&mut self, chunk: &PlanChunk) -> Result<Option<(u32, Plan, SceneSnapshot)>, ChunkError> {
        let r = self.take(chunk);
        if !matches!(r, Ok(None)) {
            self.reset();
        }
        r
    }

    fn take(&mut self, c: &PlanChunk) -> Result<Option<(u32, Plan, SceneSnapshot)>, ChunkError> {
        let count = usize::from(c.count);
        let total = c.total_len as usize;
        if count == 0
            || count > MAX_PLAN_CHUNKS
            || total > MAX_PLAN_BYTES
            || total.div_ceil(CHUNK_BYTES).max(1) != count
        {
            return Err(ChunkError::BadCount {
                count: c.count,
                total_len: c.total_len,
            });
        }
        if c.index >= c.count {
            return Err(ChunkError::IndexOutOfRange {
                index: c.index,
                count: c.count,
            });
        }
        if c.index == 0 {
            self.first = Some(*c);
            self.next = 0;
        }
        let Some(first) = self.first else {
            return Err(ChunkError::OutOfOrder {
                expected: 0,
                got: c.index,
            });
        };
        if c.index != self.next {
            return Err(ChunkError::OutOfOrder {
                expected: self.next,
                got: c.index,
            });
        }
        if c.plan_id != first.plan_id
            || c.count != first.count
            || c.total_len != first.total_len
            || c.trajectory_digest != first.trajectory_digest
        {
            return Err(ChunkError::Inconsistent { index: c.index });
        }
        let at = usize::from(c.index) * CHUNK_BYTES;
        let want = (total - at.min(total)).min(CHUNK_BYTES);
        if usize::from(c.len) != want {
            return Err(ChunkError::BadLength {
                index: c.index,
                len: c.len,
            });
        }
        let piece = &c.bytes[..want];
        if crc32(piece) != c.crc {
            return Err(ChunkError::BadCrc { index: c.index });
        }
        self.buf[at..at + want].copy_from_slice(piece);
        self.next += 1;
        if self.next < c.count {
            return Ok(None);
        }
        let ((plan, scene), rest): ((Plan, SceneSnapshot), &[u8]) =
            postcard::take_from_bytes(&self.buf[..total]).map_err(|_| ChunkError::Decode)?;
        if !rest.is_empty() {
            return Err(ChunkError::TrailingBytes);
        }
        if plan.trajectory_digest != first.trajectory_digest {
            return Err(ChunkError::DigestMismatch);
        }
        Ok(Some((first.plan_id, plan, scene)))
    }
}
