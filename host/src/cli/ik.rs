//! `twinarm ik`: full-pose inverse kinematics for one TCP position, tool
//! straight down, cube yaw as given.

use serde::Serialize;
use twinarm_rt_core::{Chain, IkConfig, IkError, IkResult, IkSolver, PoseTarget};
use twinarm_shared::{JOINT_COUNT, RobotModel};

use crate::cli::{CmdError, EXIT_NOT_CONVERGED, Output};
use crate::input::{self, InputError};

pub(crate) use crate::planner::HOME;

/// Largest target coordinate accepted, metres: far beyond the arm's 0.63 m
/// reach (such targets get an honest "not converged"), but small enough that
/// errors stay finite numbers.
const MAX_COORDINATE_M: f32 = 10.0;

/// Arguments of `twinarm ik`.
#[derive(Debug, clap::Args)]
pub(crate) struct IkArgs {
    /// TCP target x,y,z in metres, world frame (table top at z = 0, base at the origin)
    #[arg(long, value_name = "X,Y,Z", allow_hyphen_values = true)]
    position: String,
    /// Cube yaw in degrees: heading of the finger-closing direction, any quarter turn will do
    #[arg(long, value_name = "D", allow_hyphen_values = true, default_value = "0")]
    yaw_deg: String,
    /// Seed joints q1,...,q6 in radians [default: home pose pi/2,pi/2,-pi/2,pi/2,pi/2,0,
    /// MoveIt's pose_1 turned to face the picking area at +y]
    #[arg(long, value_name = "Q1,...,Q6", allow_hyphen_values = true)]
    seed: Option<String>,
}

/// What `twinarm ik` prints.
#[derive(Debug, Serialize)]
struct IkJson {
    joints: [f32; JOINT_COUNT],
    converged: bool,
    position_error_m: f32,
    orientation_error_rad: f32,
    iterations: u32,
    tilt_rad: f32,
    tilted: bool,
}

impl From<&IkResult> for IkJson {
    fn from(r: &IkResult) -> Self {
        Self {
            joints: r.joints.rad,
            converged: r.converged,
            position_error_m: r.position_error_m,
            orientation_error_rad: r.orientation_error_rad,
            iterations: r.iterations,
            tilt_rad: r.tilt_rad,
            tilted: r.tilted,
        }
    }
}

/// The default solver for `model`.
pub(crate) fn solver(model: &RobotModel) -> Result<IkSolver, CmdError> {
    let chain = Chain::new(model).map_err(|e| InputError::new("--robot", e.to_string()))?;
    Ok(IkSolver::new(chain, IkConfig::default()))
}

/// Where the IK seed came from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum SeedSource {
    /// The user's `--seed`.
    Given,
    /// The [`HOME`] pose.
    Home,
}

/// An IK refusal as a command error naming the argument at fault.
pub(crate) fn refused(e: IkError, seed: SeedSource) -> CmdError {
    let error = match (e, seed) {
        (IkError::SeedOutsideLimits(_) | IkError::SeedNotFinite, SeedSource::Home) => InputError::new(
            "--robot",
            format!("the home pose (the default seed) does not fit this robot model: {e}; pass --seed"),
        ),
        (IkError::SeedOutsideLimits(_) | IkError::SeedNotFinite, SeedSource::Given) => {
            InputError::new("--seed", e.to_string())
        }
        (IkError::TargetNotFinite, _) => InputError::new("--position", e.to_string()),
        _ => InputError::new("--robot", e.to_string()),
    };
    CmdError::Input(error)
}

pub(crate) fn run(args: &IkArgs, model: &RobotModel) -> Result<Output, CmdError> {
    let position = input::finite_list::<3>("--position", &args.position, "x,y,z in metres")?;
    if let Some(v) = position.iter().find(|v| v.abs() > MAX_COORDINATE_M) {
        let message = format!("{v} m is beyond +-{MAX_COORDINATE_M} m of the base (the arm reaches about 0.63 m)");
        return Err(InputError::new("--position", message).into());
    }
    let yaw_deg = input::finite("--yaw-deg", &args.yaw_deg)?;
    let (seed, source) = match &args.seed {
        Some(text) => (input::joints("--seed", text, model)?, SeedSource::Given),
        None => (HOME, SeedSource::Home),
    };
    let target = PoseTarget::tool_down(position, yaw_deg.to_radians());
    let result = solver(model)?
        .solve_pose(&target, &seed)
        .map_err(|e| refused(e, source))?;
    let code = if result.converged { 0 } else { EXIT_NOT_CONVERGED };
    Output::json(&IkJson::from(&result), code)
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used)]

    use super::*;
    use twinarm_shared::JAKA_ZU3;

    #[test]
    fn home_pose_is_within_limits_and_points_the_tool_down_over_positive_y() {
        assert!(JAKA_ZU3.within_limits(&HOME));
        let tcp = Chain::new(&JAKA_ZU3).unwrap().forward(&HOME).tcp;
        assert!(tcp.z_axis().z < -0.999, "tool axis {:?}", tcp.z_axis());
        assert!(tcp.t.y > 0.2 && tcp.t.x.abs() < 0.15, "tcp {:?}", tcp.t);
    }
}
