//! One shielded step of a policy rollout against the twin, shared by the
//! adaptive repair and the pure-RL method: the policy's move is drawn
//! (greedy on the first draw of a greedy try, else sampled from its
//! logits); a move the twin finds colliding or past a joint limit is drawn
//! again, up to [`SHIELD_DRAWS`] times, else the arm stands still for that
//! step. The twin is the planner's screen: nothing it refuses is kept.

use twinarm_rt_core::policy::Int8Policy;
use twinarm_shared::OBS_DIM;

use crate::env::{ACTION_SLOTS, Ending, Env, EnvError, Step};
use crate::sampling::SplitMix64;
use crate::train::heads;

/// Draws per step before a shielded rollout stands still.
pub const SHIELD_DRAWS: u32 = 8;

/// The gripper slot's value that keeps the fingers open.
pub const GRIPPER_OPEN: u8 = 0;

/// One shielded step of `policy` from observation `obs`: `env` is moved
/// on (or left standing) and the step returned. `greedy` takes the
/// policy's most likely move on the first draw; `gripper`, when given,
/// overrides the policy's gripper command.
pub fn shielded_step(
    env: &mut Env,
    policy: &Int8Policy,
    obs: &[f32; OBS_DIM],
    greedy: bool,
    rng: &mut SplitMix64,
    gripper: Option<u8>,
) -> Result<Step, EnvError> {
    let z = policy.forward(obs);
    let mut a = [1u8; ACTION_SLOTS];
    for d in 0..SHIELD_DRAWS {
        if greedy && d == 0 {
            heads::greedy(&z, &mut a);
        } else {
            heads::sample(&z, rng, &mut a);
        }
        if let Some(g) = gripper {
            a[ACTION_SLOTS - 1] = g;
        }
        let mut probe = env.clone();
        let s = probe.step(&a)?;
        if !s.info.collided && s.info.ending != Some(Ending::JointLimit) {
            *env = probe;
            return Ok(s);
        }
    }
    // stand still, the gripper as it is
    let mut stay = [1u8; ACTION_SLOTS];
    stay[ACTION_SLOTS - 1] = gripper.unwrap_or(u8::from(env.gripper_closed()));
    env.step(&stay)
}
