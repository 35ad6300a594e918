//! The JAKA Zu3 as a built-in model, from the official URDF
//! (JakaCobot/jaka_robot, `jaka_robot_v2.2/src/jaka_description/urdf/jaka_zu3.urdf`),
//! with the CTEK two-finger gripper as its tool. `assets/robot/jaka_zu3.toml`
//! holds the same numbers as data; a host test keeps the two equal.

// The URDF writes 1.5708, 3.14 and 6.28 where pi/2, pi and 2 pi are meant; the
// model keeps its digits, so these are not the `core::f32::consts` values.
#![allow(clippy::approx_constant)]

use crate::robot_model::{JointSpec, LinkBox, Origin, RobotModel, ServoSpec, ToolSpec};

const Z: [f32; 3] = [0.0, 0.0, 1.0];

const fn joint(xyz_m: [f32; 3], rpy_rad: [f32; 3], lower_rad: f32, upper_rad: f32, velocity_rad_s: f32) -> JointSpec {
    JointSpec {
        origin: Origin { xyz_m, rpy_rad },
        axis: Z,
        lower_rad,
        upper_rad,
        velocity_rad_s,
    }
}

const fn link_box(min_m: [f32; 3], max_m: [f32; 3]) -> LinkBox {
    LinkBox { min_m, max_m }
}

/// The JAKA Zu3 with the CTEK CTP2F50 gripper.
///
/// Joint origins, axes, limits and velocities are the URDF's, digit for digit
/// (including its 1.5708 for pi/2). Each link's collision box is the bounding
/// box, in its link frame, of the convex hull of the link's official STL mesh
/// (`assets/robot/zu3_link_hulls.json`), rounded outward to 0.5 mm: it holds
/// every hull point, so it contains the real link.
/// The tool lengths are chosen, not measured: measure them on the real cell.
/// The servo link's following-error bound is chosen too (see the robot file):
/// JAKA does not publish the Zu3's servo lag.
pub const JAKA_ZU3: RobotModel = RobotModel {
    base: Origin {
        xyz_m: [-0.002, 0.0, -0.00001],
        rpy_rad: [0.0, 0.0, 0.0],
    },
    joints: [
        joint([0.0, 0.0, 0.15055], [0.0, 0.0, 0.0], -6.28, 6.28, 3.14),
        joint([0.0, 0.0, 0.0], [1.5708, 0.0, 0.0], -1.48, 4.62, 3.14),
        joint([0.248, 0.0, 0.0], [0.0, 0.0, 0.0], -3.05, 3.05, 3.14),
        joint([0.228, 1.1925e-05, -0.115], [0.0, 0.0, 0.0], -1.48, 4.62, 3.84),
        joint([0.0, -0.1175, 0.0], [1.5708, 0.0, 0.0], -6.28, 6.28, 3.84),
        joint([0.0, 0.1065, 0.0], [-1.5708, 0.0, 0.0], -6.28, 6.28, 3.84),
    ],
    link_boxes: [
        link_box([-0.065, -0.0645, -0.0005], [0.065, 0.0645, 0.0865]),
        link_box([-0.0475, -0.0475, -0.065], [0.0475, 0.053, 0.0595]),
        link_box([-0.0475, -0.0475, -0.1765], [0.2905, 0.0475, -0.0485]),
        link_box([-0.041, -0.0405, -0.074], [0.2635, 0.041, 0.051]),
        link_box([-0.0355, -0.0765, -0.0355], [0.0355, 0.0485, 0.042]),
        link_box([-0.0355, -0.0645, -0.042], [0.0355, 0.0765, 0.0355]),
        link_box([-0.034, -0.035, -0.031], [0.034, 0.0345, 0.0005]),
    ],
    tool: ToolSpec {
        tcp: Origin {
            xyz_m: [0.0, 0.0, 0.145],
            rpy_rad: [0.0, 0.0, 0.0],
        },
        fingertip_length_m: 0.160,
    },
    servo: ServoSpec {
        following_error_rad: 0.1,
    },
};
