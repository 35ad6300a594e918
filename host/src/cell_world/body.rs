//! A cube of the emulated cell as a body: where it stands (its footprint's
//! centre, the height of its bottom face, its yaw); it stands upright.

use nalgebra::{Matrix3, Rotation3, Vector3};
use serde::Serialize;
use twinarm_rt_core::Iso;
use twinarm_shared::Cube;

/// A cube standing upright somewhere in the cell.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct CubeBody {
    /// Its id (the scene's).
    pub id: u8,
    /// Centre of its footprint, metres.
    pub xy_m: [f32; 2],
    /// Height of its bottom face above the table, metres (0: on the table).
    pub bottom_z_m: f32,
    /// Rotation about the vertical, radians.
    pub yaw_rad: f32,
}

impl CubeBody {
    /// A scene's cube, on the table.
    pub fn on_table(cube: &Cube) -> Self {
        Self {
            id: cube.id,
            xy_m: cube.xy_m,
            bottom_z_m: 0.0,
            yaw_rad: cube.yaw_rad,
        }
    }

    /// As a scene's cube (its height dropped).
    pub fn cube(&self) -> Cube {
        Cube {
            id: self.id,
            xy_m: self.xy_m,
            yaw_rad: self.yaw_rad,
        }
    }

    /// Its centre frame in the world (axes along its edges), for a cube of `size_m`.
    pub fn frame(&self, size_m: &[f32; 3]) -> Iso {
        Iso {
            r: yaw_rotation(self.yaw_rad),
            t: Vector3::new(self.xy_m[0], self.xy_m[1], self.bottom_z_m + size_m[2] / 2.0),
        }
    }
}

/// The rotation by `yaw_rad` about the vertical.
pub fn yaw_rotation(yaw_rad: f32) -> Matrix3<f32> {
    Rotation3::from_axis_angle(&Vector3::z_axis(), yaw_rad).into_inner()
}

/// `a`'s inverse (a rigid transform).
pub fn inverse(a: &Iso) -> Iso {
    let rt = a.r.transpose();
    Iso { r: rt, t: -(rt * a.t) }
}
