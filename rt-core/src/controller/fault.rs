//! Why the controller stopped (faults, latched until cleared) and why it
//! refused a plan (load errors, nothing moved).

use core::fmt;

/// A fault: the controller decelerates to a stop along its path and latches
/// the fault until a [`super::Command::Clear`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum Fault {
    /// The host's heartbeat counter did not change for this many steps.
    HeartbeatLost {
        /// Steps without a new heartbeat.
        steps: u32,
    },
    /// A measured joint is farther than the bound from the last setpoint.
    FollowingError {
        /// Joint index, 0-based.
        joint: u8,
        /// The error, micro-radians.
        error_urad: u32,
    },
    /// A measured joint is NaN or infinite.
    MeasurementInvalid {
        /// Joint index, 0-based.
        joint: u8,
    },
    /// No fresh measurement for more consecutive steps than the bound while
    /// a plan ran: the following error went unchecked.
    MeasurementStale {
        /// Consecutive steps without a fresh measurement.
        steps: u32,
    },
    /// The servo period in the input is outside 0.5 ms .. 100 ms or changed during a plan.
    PeriodInvalid,
    /// The regenerated trajectory differs from the plan's digest.
    DigestMismatch {
        /// The segment where the difference was seen (the plan's length: at the end).
        segment: u16,
    },
    /// The gripper did not report done in time.
    GripperTimeout {
        /// The segment of the gripper command.
        segment: u16,
    },
    /// A policy decision would leave the joint limits.
    PolicyJointLimit {
        /// The segment.
        segment: u16,
        /// Joint index, 0-based.
        joint: u8,
    },
    /// A policy segment spent its step budget without reaching its goal.
    PolicyGoalNotReached {
        /// The segment.
        segment: u16,
    },
    /// A Cartesian segment spent its CCD step budget without converging.
    CartesianNotReached {
        /// The segment.
        segment: u16,
    },
    /// The IK refused a Cartesian segment's goal (not finite, too far).
    CartesianGoalRefused {
        /// The segment.
        segment: u16,
    },
    /// A setpoint would have broken a joint, velocity or acceleration limit
    /// (a bug upstream: the time parameterisation plans within them); it was clamped.
    LimitGuard {
        /// Joint index, 0-based.
        joint: u8,
    },
    /// The host asked for a stop.
    StopRequested,
}

impl fmt::Display for Fault {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Self::HeartbeatLost { steps } => write!(f, "no host heartbeat for {steps} steps"),
            Self::FollowingError { joint, error_urad } => write!(
                f,
                "joint {} following error {:.4} rad is above the bound",
                joint + 1,
                error_urad as f32 * 1e-6
            ),
            Self::MeasurementInvalid { joint } => write!(f, "measured joint {} is not finite", joint + 1),
            Self::MeasurementStale { steps } => write!(
                f,
                "no fresh measurement for {steps} consecutive steps (stale measurements): the following error went unchecked"
            ),
            Self::PeriodInvalid => write!(f, "servo period outside 0.5..100 ms or changed during a plan"),
            Self::DigestMismatch { segment } => {
                write!(
                    f,
                    "trajectory differs from the plan's digest (seen at segment {segment})"
                )
            }
            Self::GripperTimeout { segment } => write!(f, "gripper did not finish in time (segment {segment})"),
            Self::PolicyJointLimit { segment, joint } => {
                write!(
                    f,
                    "policy step would leave joint {} limits (segment {segment})",
                    joint + 1
                )
            }
            Self::PolicyGoalNotReached { segment } => {
                write!(f, "policy spent its step budget short of its goal (segment {segment})")
            }
            Self::CartesianNotReached { segment } => {
                write!(f, "CCD spent its step budget short of the pose (segment {segment})")
            }
            Self::CartesianGoalRefused { segment } => write!(f, "IK refused the pose of segment {segment}"),
            Self::LimitGuard { joint } => write!(f, "setpoint clamped at joint {} limits", joint + 1),
            Self::StopRequested => write!(f, "stop requested by the host"),
        }
    }
}

impl core::error::Error for Fault {}

impl Fault {
    /// A stable numeric code for the wire (`core_to_host`).
    pub fn code(&self) -> u16 {
        match self {
            Self::HeartbeatLost { .. } => 1,
            Self::FollowingError { .. } => 2,
            Self::MeasurementInvalid { .. } => 3,
            Self::PeriodInvalid => 4,
            Self::DigestMismatch { .. } => 5,
            Self::GripperTimeout { .. } => 6,
            Self::PolicyJointLimit { .. } => 7,
            Self::PolicyGoalNotReached { .. } => 8,
            Self::CartesianNotReached { .. } => 9,
            Self::CartesianGoalRefused { .. } => 10,
            Self::LimitGuard { .. } => 11,
            Self::StopRequested => 12,
            Self::MeasurementStale { .. } => 13,
        }
    }
}

/// Why [`super::Controller::load`] refused a plan. Nothing moved.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum LoadError {
    /// A plan is running, or a fault is latched (clear it first).
    Busy,
    /// The plan has no segments.
    Empty,
    /// The plan's start is not where the arm stands (joint index, 0-based).
    StartMismatch(u8),
    /// The start is not finite or outside the joint limits.
    StartOutsideLimits,
    /// A joint segment has no waypoints.
    EmptyJointSegment(u16),
    /// A waypoint is not finite or outside the joint limits.
    WaypointOutsideLimits {
        /// The segment.
        segment: u16,
        /// The waypoint.
        waypoint: u16,
    },
    /// A Cartesian segment's pose is not finite or its budget is zero.
    BadCartesian(u16),
    /// A policy segment's goal or tolerance is not finite, or its budget is zero.
    BadPolicySegment(u16),
    /// No policy was given for this segment's curriculum.
    PolicyMissing(u16),
}

impl fmt::Display for LoadError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Self::Busy => write!(f, "plan refused: the controller is running a plan or holds a fault"),
            Self::Empty => write!(f, "plan refused: no segments"),
            Self::StartMismatch(j) => write!(f, "plan refused: joint {} does not start where the arm is", j + 1),
            Self::StartOutsideLimits => write!(f, "plan refused: the start is outside the joint limits"),
            Self::EmptyJointSegment(s) => write!(f, "plan refused: joint segment {s} has no waypoints"),
            Self::WaypointOutsideLimits { segment, waypoint } => write!(
                f,
                "plan refused: segment {segment} waypoint {waypoint} is outside the joint limits"
            ),
            Self::BadCartesian(s) => write!(f, "plan refused: Cartesian segment {s} has a bad pose or no budget"),
            Self::BadPolicySegment(s) => {
                write!(
                    f,
                    "plan refused: policy segment {s} has a bad goal, tolerance or budget"
                )
            }
            Self::PolicyMissing(s) => write!(f, "plan refused: no policy for the curriculum of segment {s}"),
        }
    }
}

impl core::error::Error for LoadError {}
