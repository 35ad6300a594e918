//! Why a run stopped: one typed error per part that can fail, each naming
//! what failed. Every one of them ends the run in a controlled stop.

use std::path::PathBuf;

use crate::gripper::GripperError;
use crate::jaka::JakaError;

/// Why executing on the robot stopped.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// The `twinarm-rt` binary is not where it was looked for.
    #[error(
        "twinarm-rt not found (looked at {}); `cargo xtask run -- ARGS` builds twinarm and twinarm-rt \
         and runs the job (`cargo xtask ui -- ARGS` the page), `cargo build --release --bins` builds both; \
         or give its path with --rt-bin or TWINARM_RT_BIN",
        looked.iter().map(|p| p.display().to_string()).collect::<Vec<_>>().join(", ")
    )]
    CoreBinaryMissing {
        /// Every path tried.
        looked: Vec<PathBuf>,
    },
    /// The core process could not be started.
    #[error("cannot start twinarm-rt {path}: {source}")]
    CoreSpawn {
        /// The binary.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// The core stopped answering (its process died or hangs): the robot was stopped.
    #[error("twinarm-rt went silent for {silent_ms} ms{}: the robot was stopped", exit.as_deref().map(|e| format!(" ({e})")).unwrap_or_default())]
    CoreLost {
        /// How long no step came, milliseconds.
        silent_ms: u64,
        /// How the process ended, when it has.
        exit: Option<String>,
    },
    /// The core latched a fault and stopped the arm.
    #[error("twinarm-rt faulted (code {code}) on plan {plan_id}: {message}")]
    CoreFault {
        /// The plan.
        plan_id: u32,
        /// `rt_core::Fault::code`.
        code: u16,
        /// The fault in words.
        message: String,
    },
    /// The core refused a plan.
    #[error("twinarm-rt refused plan {plan_id} (code {code}): {message}")]
    PlanRefused {
        /// The plan.
        plan_id: u32,
        /// The refusal code.
        code: u16,
        /// Why.
        message: String,
    },
    /// The core speaks another protocol version.
    #[error("twinarm-rt refused to talk: {0}")]
    VersionRefused(String),
    /// A message from the core that is not what the protocol says.
    #[error("bad message from twinarm-rt: {0}")]
    BadCoreMessage(String),
    /// The regenerated trajectory's digest is not the certified one.
    #[error("plan {plan_id}: the core ran digest {got:#018x}, the certified trajectory is {expected:#018x}")]
    DigestMismatch {
        /// The plan.
        plan_id: u32,
        /// The certified digest.
        expected: u64,
        /// The core's.
        got: u64,
    },
    /// The iceoryx2 link failed.
    #[error("iceoryx2 link to twinarm-rt ({what}): {problem}")]
    Ipc {
        /// Which part (node, service, port, send, receive).
        what: String,
        /// The iceoryx2 error.
        problem: String,
    },
    /// A task is not fit to execute (uncertified or too large for the core).
    #[error("task of cube {cube} not executed: {problem}")]
    NotExecutable {
        /// The cube.
        cube: u8,
        /// Why.
        problem: String,
    },
    /// The JAKA controller link failed.
    #[error("robot link, {what}: {source}")]
    Robot {
        /// What the host was doing.
        what: &'static str,
        /// The link error.
        source: JakaError,
    },
    /// The host sent no `servo_j` for longer than the link's servo watchdog,
    /// which then stopped the robot and left servo mode.
    #[error(
        "the servo stream stopped: no servo_j for more than {watchdog_ms} ms (the host stalled), \
         so the link's watchdog stopped the robot and left servo mode"
    )]
    ServoStreamStopped {
        /// The watchdog's limit, milliseconds.
        watchdog_ms: u64,
    },
    /// The controller's status stream failed or went silent.
    #[error("robot status stream: {0}")]
    StatusStream(String),
    /// The controller reports an error or a stop.
    #[error("robot reports {0}")]
    RobotStopped(String),
    /// The robot does not stand where the experiment starts.
    #[error(
        "the robot stands at {joints_rad:?} rad, not at the home pose {home_rad:?} rad (within {tolerance_rad} rad); \
         move it there first (the emulator: `twinarm sim-controller --start ...`)"
    )]
    NotAtHome {
        /// Measured joints.
        joints_rad: [f32; 6],
        /// The home pose.
        home_rad: [f32; 6],
        /// Accepted distance per joint.
        tolerance_rad: f32,
    },
    /// The gripper link failed.
    #[error("gripper link, {what}: {source}")]
    Gripper {
        /// What the host was doing.
        what: &'static str,
        /// The link error.
        source: GripperError,
    },
    /// The gripper closed on nothing.
    #[error("gripper closed without catching the cube (stopped at {opening_m} m, state {state})")]
    GripperMissed {
        /// Where the fingers stopped.
        opening_m: f32,
        /// The grip state.
        state: String,
    },
    /// The operator stopped the motion: the core decelerated along its path
    /// and the robot stands.
    #[error("plan {plan_id}: stopped by the operator")]
    OperatorStop {
        /// The plan that was running.
        plan_id: u32,
    },
    /// The relay thread ended unexpectedly.
    #[error("the relay thread ended: {0}")]
    RelayGone(String),
}
