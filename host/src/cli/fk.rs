//! `twinarm fk`: forward kinematics for one joint vector.

use serde::Serialize;
use twinarm_rt_core::{Chain, Iso};
use twinarm_shared::{JOINT_COUNT, RobotModel};

use crate::cli::{CmdError, Output};
use crate::input::{self, InputError};

/// Arguments of `twinarm fk`.
#[derive(Debug, clap::Args)]
pub(crate) struct FkArgs {
    /// Joint angles q1,...,q6 in radians, within the model's limits
    #[arg(long, value_name = "Q1,...,Q6", allow_hyphen_values = true)]
    joints: String,
}

/// A pose as printed: position in metres, unit quaternion `[w, x, y, z]`.
#[derive(Debug, Serialize)]
pub(crate) struct PoseJson {
    pub(crate) position: [f32; 3],
    pub(crate) quaternion: [f32; 4],
}

impl From<&Iso> for PoseJson {
    fn from(iso: &Iso) -> Self {
        let p = iso.to_pose();
        Self {
            position: p.position_m,
            quaternion: p.quaternion_wxyz,
        }
    }
}

/// What `twinarm fk` prints.
#[derive(Debug, Serialize)]
struct FkJson {
    flange: PoseJson,
    tcp: PoseJson,
    /// The six joint origins in world coordinates, metres, joint 1 first.
    frames: [[f32; 3]; JOINT_COUNT],
}

pub(crate) fn run(args: &FkArgs, model: &RobotModel) -> Result<Output, CmdError> {
    let q = input::joints("--joints", &args.joints, model)?;
    let chain = Chain::new(model).map_err(|e| InputError::new("--robot", e.to_string()))?;
    let f = chain.forward(&q);
    let frames = f.joints.map(|j| [j.t.x, j.t.y, j.t.z]);
    Output::json(
        &FkJson {
            flange: (&f.flange).into(),
            tcp: (&f.tcp).into(),
            frames,
        },
        0,
    )
}
