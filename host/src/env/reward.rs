//! The rewards of paper eq. 7-11 and their sums per curriculum (Table 1),
//! the grab condition, and the two measures they use: D_gt and O_gt.

use nalgebra::{Matrix3, Vector3};
use twinarm_rt_core::{cube_yaw_nearest_rad, tool_yaw_and_tilt_rad};

use super::config::{GrabConfig, RewardConfig};
use super::curriculum::Curriculum;

/// What one step's reward is computed from.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RewardInputs {
    /// D_gt: gripper catch centre (TCP) to target cube centre, metres.
    pub d_gt_m: f32,
    /// O_gt: angle between the gripper frame and the nearest grasp frame, radians.
    pub o_gt_rad: f32,
    /// The gripper is open (eq. 9's alpha = 1).
    pub gripper_open: bool,
    /// D_tp: target cube centre to the place position, metres.
    pub d_tp_m: f32,
    /// A collision occurred (eq. 11's X_safety = 1).
    pub collided: bool,
}

/// Eq. 7: f1 = -lambda_1 D_gt.
pub fn f1(r: &RewardConfig, s: &RewardInputs) -> f32 {
    -r.lambda1_per_m * s.d_gt_m
}

/// Eq. 8: f2 = -lambda_2 O_gt.
pub fn f2(r: &RewardConfig, s: &RewardInputs) -> f32 {
    -r.lambda2_per_rad * s.o_gt_rad
}

/// Eq. 9: f3 = -lambda_3 alpha, alpha = 1 while the gripper is open.
pub fn f3(r: &RewardConfig, s: &RewardInputs) -> f32 {
    if s.gripper_open { -r.lambda3 } else { 0.0 }
}

/// Eq. 10: f4 = lambda_5 (lambda_4 - D_tp).
pub fn f4(r: &RewardConfig, s: &RewardInputs) -> f32 {
    r.lambda5_per_m * (r.lambda4_m - s.d_tp_m)
}

/// Eq. 11: f5 = -lambda_6 X_safety.
pub fn f5(r: &RewardConfig, s: &RewardInputs) -> f32 {
    if s.collided { -r.lambda6 } else { 0.0 }
}

/// Table 1: approach f1 + f2 + f5, grab f1 + f2 + f3 + f5, place f3 + f4 + f5.
pub fn curriculum_reward(c: Curriculum, r: &RewardConfig, s: &RewardInputs) -> f32 {
    match c {
        Curriculum::Approach => f1(r, s) + f2(r, s) + f5(r, s),
        Curriculum::Grab => f1(r, s) + f2(r, s) + f3(r, s) + f5(r, s),
        Curriculum::Place => f3(r, s) + f4(r, s) + f5(r, s),
    }
}

/// The shaping potential of [`RewardConfig::progress_gain`]: the
/// curriculum's distance measure (approach and grab `lambda_1 D_gt +
/// lambda_2 O_gt`, place `lambda_5 D_tp`).
pub fn potential(c: Curriculum, r: &RewardConfig, s: &RewardInputs) -> f32 {
    match c {
        Curriculum::Approach | Curriculum::Grab => r.lambda1_per_m * s.d_gt_m + r.lambda2_per_rad * s.o_gt_rad,
        Curriculum::Place => r.lambda5_per_m * s.d_tp_m,
    }
}

/// The grab condition (paper 2.5.3): D_gt < distance and O_gt < angle.
pub fn grab_condition(g: &GrabConfig, d_gt_m: f32, o_gt_rad: f32) -> bool {
    d_gt_m < g.distance_m && o_gt_rad < g.angle_deg.to_radians()
}

/// D_gt: the distance from the TCP to the cube centre, metres.
pub fn d_gt_m(tcp_m: &Vector3<f32>, cube_m: &[f32; 3]) -> f32 {
    (tcp_m - Vector3::from(*cube_m)).norm()
}

/// O_gt: the rotation angle between the gripper (TCP) frame `r` and the
/// nearest grasp frame of a square cube with yaw `cube_yaw_rad`: tool z
/// straight down, tool x along a cube edge (of the four quarter turns, the
/// one nearest the gripper's yaw). Radians, in `[0, pi]`.
pub fn o_gt_rad(r: &Matrix3<f32>, cube_yaw_rad: f32) -> f32 {
    let (yaw, _) = tool_yaw_and_tilt_rad(r);
    let psi = cube_yaw_nearest_rad(cube_yaw_rad, yaw);
    let (s, c) = psi.sin_cos();
    // grasp frame G = Rz(psi) Rx(pi) = [[c, s, 0], [s, -c, 0], [0, 0, -1]];
    // trace(G^T R) = 1 + 2 cos(angle)
    let t = c * r[(0, 0)] + s * r[(0, 1)] + s * r[(1, 0)] - c * r[(1, 1)] - r[(2, 2)];
    ((t - 1.0) / 2.0).clamp(-1.0, 1.0).acos()
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

    use core::f32::consts::PI;

    use nalgebra::Rotation3;

    use super::*;
    use crate::env::config::EnvConfig;

    fn rewards() -> RewardConfig {
        RewardConfig {
            lambda1_per_m: 2.0,
            lambda2_per_rad: 0.5,
            lambda3: 0.1,
            lambda4_m: 0.4,
            lambda5_per_m: 3.0,
            lambda6: 100.0,
            ..EnvConfig::default().rewards
        }
    }

    /// 5 cm from the cube, 0.2 rad off, gripper open, cube 0.3 m from the place, no collision.
    fn state() -> RewardInputs {
        RewardInputs {
            d_gt_m: 0.05,
            o_gt_rad: 0.2,
            gripper_open: true,
            d_tp_m: 0.3,
            collided: false,
        }
    }

    #[test]
    fn each_reward_term_matches_its_equation_by_hand() {
        let (r, s) = (rewards(), state());
        assert!((f1(&r, &s) - -0.1).abs() < 1e-7); // -2 * 0.05
        assert!((f2(&r, &s) - -0.1).abs() < 1e-7); // -0.5 * 0.2
        assert!((f3(&r, &s) - -0.1).abs() < 1e-7); // open
        assert!((f4(&r, &s) - 0.3).abs() < 1e-6); // 3 * (0.4 - 0.3)
        assert_eq!(f5(&r, &s), 0.0);
        let closed_hit = RewardInputs {
            gripper_open: false,
            collided: true,
            d_tp_m: 0.5,
            ..s
        };
        assert_eq!(f3(&r, &closed_hit), 0.0);
        assert!((f4(&r, &closed_hit) - -0.3).abs() < 1e-6); // beyond lambda_4: negative
        assert_eq!(f5(&r, &closed_hit), -100.0);
    }

    #[test]
    fn each_curriculum_sums_the_terms_of_table_1() {
        let (r, s) = (rewards(), state());
        // approach: -0.1 - 0.1 + 0; grab: -0.1 - 0.1 - 0.1 + 0; place: -0.1 + 0.3 + 0
        assert!((curriculum_reward(Curriculum::Approach, &r, &s) - -0.2).abs() < 1e-6);
        assert!((curriculum_reward(Curriculum::Grab, &r, &s) - -0.3).abs() < 1e-6);
        assert!((curriculum_reward(Curriculum::Place, &r, &s) - 0.2).abs() < 1e-6);
        let hit = RewardInputs { collided: true, ..s };
        assert!((curriculum_reward(Curriculum::Approach, &r, &hit) - -100.2).abs() < 1e-4);
        assert!((curriculum_reward(Curriculum::Grab, &r, &hit) - -100.3).abs() < 1e-4);
        assert!((curriculum_reward(Curriculum::Place, &r, &hit) - -99.8).abs() < 1e-4);
    }

    #[test]
    fn the_shaping_potential_is_the_curriculum_distance_by_hand() {
        let (r, s) = (rewards(), state());
        // approach and grab: 2 * 0.05 + 0.5 * 0.2 = 0.2; place: 3 * 0.3 = 0.9
        assert!((potential(Curriculum::Approach, &r, &s) - 0.2).abs() < 1e-7);
        assert!((potential(Curriculum::Grab, &r, &s) - 0.2).abs() < 1e-7);
        assert!((potential(Curriculum::Place, &r, &s) - 0.9).abs() < 1e-6);
        // 1 cm closer pays progress_gain * 2 * 0.01 (20 * 0.02 = 0.4 with the shipped gain)
        let closer = RewardInputs { d_gt_m: 0.04, ..s };
        let gain = EnvConfig::default().rewards.progress_gain;
        let paid = gain * (potential(Curriculum::Approach, &r, &s) - potential(Curriculum::Approach, &r, &closer));
        assert!((paid - 0.4).abs() < 1e-5, "{paid}");
    }

    #[test]
    fn the_grab_condition_needs_both_10_mm_and_5_degrees() {
        let g = EnvConfig::default().grab;
        assert!(grab_condition(&g, 0.0099, 4.9f32.to_radians()));
        assert!(!grab_condition(&g, 0.0101, 0.0));
        assert!(!grab_condition(&g, 0.0, 5.1f32.to_radians()));
        assert!(!grab_condition(&g, 0.01, 0.0)); // strictly below
    }

    fn grasp_frame(yaw: f32) -> Rotation3<f32> {
        Rotation3::from_axis_angle(&Vector3::z_axis(), yaw) * Rotation3::from_axis_angle(&Vector3::x_axis(), PI)
    }

    #[test]
    fn o_gt_is_zero_at_any_quarter_turn_and_the_angle_off_it() {
        let cube = 0.3;
        for k in 0..4 {
            let r = grasp_frame(cube + k as f32 * PI / 2.0);
            assert!(o_gt_rad(r.matrix(), cube) < 1e-3, "k = {k}");
        }
        // 0.1 rad of yaw off
        let r = grasp_frame(cube + 0.1);
        assert!((o_gt_rad(r.matrix(), cube) - 0.1).abs() < 1e-3);
        // 0.2 rad of tilt about the world x axis
        let r = Rotation3::from_axis_angle(&Vector3::x_axis(), 0.2) * grasp_frame(cube);
        assert!((o_gt_rad(r.matrix(), cube) - 0.2).abs() < 1e-3);
        // straight up is pi from any grasp frame
        assert!((o_gt_rad(&Matrix3::identity(), 0.0) - PI).abs() < 1e-3);
    }

    #[test]
    fn d_gt_is_the_euclidean_distance() {
        assert!((d_gt_m(&Vector3::new(0.03, 0.04, 0.0), &[0.0, 0.0, 0.0]) - 0.05).abs() < 1e-7);
    }
}
