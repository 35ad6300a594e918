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

#[cfg(test)]
mod tests {
    use std::vec::Vec;

    use proptest::prelude::*;

    use super::*;
    use crate::joints::JointVector;
    use crate::plan::{GripperCommand, MAX_WAYPOINTS, Method, Phase, PlanSegment, Segment};

    fn scene() -> SceneSnapshot {
        SceneSnapshot {
            target_m: [0.1, 0.45, 0.03],
            target_yaw_rad: 0.3,
            place_m: [0.0, -0.5, 0.03],
            goal_m: [0.0, 0.4, 0.1],
            goal_joints_rad: [0.1, 0.2, 0.3, 0.4, 0.5, 0.6],
            ..SceneSnapshot::EMPTY
        }
        .with_obstacle([-0.1, 0.45, 0.045], 0.3, [0.06, 0.06, 0.09])
        .with_cube([0.05, 0.4, 0.03], 0.2)
    }

    fn plan(waypoints_per_segment: &[usize], digest: u64) -> Plan {
        let mut p = Plan {
            cube_id: 3,
            start: JointVector::from_rad([0.1, 0.2, 0.3, 0.4, 0.5, 0.6]),
            segments: heapless::Vec::new(),
            trajectory_digest: digest,
        };
        for (k, &n) in waypoints_per_segment.iter().enumerate() {
            let segment = if n == 0 {
                Segment::Gripper {
                    command: GripperCommand::Close,
                }
            } else {
                let mut w = heapless::Vec::new();
                for i in 0..n.min(MAX_WAYPOINTS) {
                    w.push(JointVector::from_rad([i as f32 * 0.01, k as f32, -0.5, 1.0, 2.0, 3.0]))
                        .unwrap();
                }
                Segment::Joint { waypoints: w }
            };
            p.segments
                .push(PlanSegment {
                    segment,
                    made_by: Method::Ik,
                    phase: Phase::Transfer,
                })
                .unwrap();
        }
        p
    }

    fn chunks_of(p: &Plan) -> Vec<PlanChunk> {
        let mut buf = [0_u8; MAX_PLAN_BYTES];
        plan_chunks(9, p, &scene(), &mut buf).unwrap().collect()
    }

    fn assemble(chunks: &[PlanChunk]) -> Result<Option<(u32, Plan, SceneSnapshot)>, ChunkError> {
        let mut a = PlanAssembler::new();
        let mut last = None;
        for c in chunks {
            last = a.push(c)?;
        }
        Ok(last)
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(64))]

        #[test]
        fn any_plan_round_trips_through_its_chunks(
            sizes in prop::collection::vec(0_usize..=64, 1..=32),
            digest in any::<u64>(),
        ) {
            let p = plan(&sizes, digest);
            let chunks = chunks_of(&p);
            prop_assert!(chunks.len() <= MAX_PLAN_CHUNKS);
            let (id, back, s) = assemble(&chunks).unwrap().unwrap();
            prop_assert_eq!(id, 9);
            prop_assert_eq!(back, p);
            prop_assert_eq!(s, scene());
        }

        #[test]
        fn a_flipped_bit_anywhere_in_the_bytes_is_a_crc_error(
            sizes in prop::collection::vec(1_usize..=64, 1..=8),
            which in any::<prop::sample::Index>(),
            bit in 0_u8..8,
        ) {
            let mut chunks = chunks_of(&plan(&sizes, 5));
            let k = which.index(chunks.len());
            let at = which.index(usize::from(chunks[k].len));
            chunks[k].bytes[at] ^= 1 << bit;
            prop_assert_eq!(assemble(&chunks), Err(ChunkError::BadCrc { index: k as u16 }));
        }

        #[test]
        fn random_chunks_never_panic(
            plan_id in any::<u32>(), index in any::<u16>(), count in any::<u16>(), len in any::<u16>(),
            total_len in any::<u32>(), digest in any::<u64>(), fill in any::<u8>(),
        ) {
            let mut c = PlanChunk { plan_id, index, count, len, total_len, trajectory_digest: digest, ..PlanChunk::EMPTY };
            c.bytes = [fill; CHUNK_BYTES];
            c.crc = crc32(&c.bytes[..usize::from(len).min(CHUNK_BYTES)]);
            let _ = PlanAssembler::new().push(&c);
        }
    }

    #[test]
    fn out_of_order_missing_and_inconsistent_chunks_are_typed_errors() {
        let p = plan(&[64; 12], 77);
        let chunks = chunks_of(&p);
        assert!(chunks.len() >= 3);
        // chunk 1 missing
        let skip: Vec<_> = [chunks[0], chunks[2]].into();
        assert_eq!(assemble(&skip), Err(ChunkError::OutOfOrder { expected: 1, got: 2 }));
        // no chunk 0
        assert_eq!(
            assemble(&chunks[1..]),
            Err(ChunkError::OutOfOrder { expected: 0, got: 1 })
        );
        // another plan's id midway
        let mut mixed = chunks.clone();
        mixed[1].plan_id = 10;
        assert_eq!(assemble(&mixed), Err(ChunkError::Inconsistent { index: 1 }));
        // a short middle chunk
        let mut short = chunks.clone();
        short[1].len -= 1;
        assert_eq!(
            assemble(&short),
            Err(ChunkError::BadLength {
                index: 1,
                len: short[1].len
            })
        );
        // count and index nonsense
        let mut c = chunks[0];
        c.count = 0;
        assert!(matches!(assemble(&[c]), Err(ChunkError::BadCount { .. })));
        let mut c = chunks[0];
        c.index = c.count;
        assert!(matches!(assemble(&[c]), Err(ChunkError::IndexOutOfRange { .. })));
        // a digest in the chunks that is not the plan's
        let mut lied = chunks.clone();
        for c in lied.iter_mut() {
            c.trajectory_digest = 78;
        }
        assert_eq!(assemble(&lied), Err(ChunkError::DigestMismatch));
        // after an error, a clean resend works
        let mut a = PlanAssembler::new();
        assert!(a.push(&chunks[1]).is_err());
        let mut done = None;
        for c in &chunks {
            done = a.push(c).unwrap();
        }
        assert_eq!(done.unwrap().1, p);
    }

    #[test]
    fn bytes_that_are_no_plan_are_a_decode_error() {
        let mut c = PlanChunk {
            plan_id: 1,
            count: 1,
            len: 16,
            total_len: 16,
            ..PlanChunk::EMPTY
        };
        c.bytes[..16].copy_from_slice(&[0xff; 16]);
        c.crc = crc32(&c.bytes[..16]);
        assert_eq!(PlanAssembler::new().push(&c), Err(ChunkError::Decode));
    }
}
