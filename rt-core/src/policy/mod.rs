//! The policy on the core: the int8 MLP (`OBS_DIM -> HIDDEN -> ReLU ->
//! HIDDEN -> ReLU -> ACT_DIM`) with its allocation-free integer forward pass
//! (weights laid out at load for a `pmaddwd` kernel over input pairs, zero
//! pairs skipped: SSE2, AVX2 when the CPU has it, or portable), greedy and
//! sampled actions, and the blob the host sends it.
//!
//! ```
//! use twinarm_rt_core::policy::{Int8Policy, Pcg32, BLOB_MAX_BYTES, greedy_action, sample_action};
//! use twinarm_shared::OBS_DIM;
//!
//! # fn main() -> Result<(), twinarm_rt_core::policy::BlobError> {
//! let mut buf = [0_u8; BLOB_MAX_BYTES];
//! let mut net = Int8Policy::ZERO;
//! net.l1.out_scale = [1.0; _];
//! net.l2.out_scale = [1.0; _];
//! net.l3.out_scale = [1.0; _];
//! let n = net.encode(&mut buf)?;
//! let policy = Int8Policy::from_blob(&buf[..n])?;
//! let logits = policy.forward(&[0.0; OBS_DIM]);
//! let greedy = greedy_action(&logits);
//! let sampled = sample_action(&logits, &mut Pcg32::new(1, 0));
//! assert_eq!(greedy.joint_steps.len(), sampled.joint_steps.len());
//! # Ok(())
//! # }
//! ```

mod blob;
mod kernel;
mod network;
mod sampler;

pub use blob::{BLOB_MAGIC, BLOB_MAX_BYTES, BLOB_VERSION, BlobError, crc32};
pub use kernel::name as int8_kernel;
pub use network::{Int8Layer, Int8Policy, PolicyAction, argmax, greedy_action, quantize};
pub use sampler::{Pcg32, sample_action, sample_softmax};
