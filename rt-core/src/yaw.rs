//! Tool heading about the vertical: yaw and tilt of a tool frame, and the
//! 90-degree symmetry of a square cube.

use core::f32::consts::{FRAC_PI_2, PI, TAU};

use nalgebra::{Matrix3, Vector3};

/// `a` wrapped into `(-pi, pi]`.
pub fn wrap_pi(a: f32) -> f32 {
    let mut w = libm::remainderf(a, TAU);
    if w <= -PI {
        w += TAU;
    }
    w
}

/// Yaw and tilt of a tool frame whose z axis is the approach direction.
///
/// Tilt is the angle between the tool z axis and straight down. Yaw is the
/// heading of the tool x axis after the smallest rotation that brings the tool
/// z axis straight down (swing removed, twist kept), measured from world +x
/// towards +y.
pub fn tool_yaw_and_tilt_rad(r: &Matrix3<f32>) -> (f32, f32) {
    let z: Vector3<f32> = r.column(2).into_owned();
    let x: Vector3<f32> = r.column(0).into_owned();
    let down = Vector3::new(0.0, 0.0, -1.0);
    let cos_tilt = z.dot(&down).clamp(-1.0, 1.0);
    let axis = z.cross(&down);
    let s = axis.norm();
    let tilt = libm::atan2f(s, cos_tilt);
    let x_down = if s > 1e-7 {
        let k = axis / s;
        // Rodrigues with sin = s, cos = cos_tilt
        x * cos_tilt + k.cross(&x) * s + k * (k.dot(&x) * (1.0 - cos_tilt))
    } else {
        x
    };
    (libm::atan2f(x_down.y, x_down.x), tilt)
}

/// The yaw among `cube_yaw_rad + k * pi/2` closest to `current_yaw_rad`
/// (a square cube looks the same every quarter turn), wrapped to `(-pi, pi]`.
pub fn cube_yaw_nearest_rad(cube_yaw_rad: f32, current_yaw_rad: f32) -> f32 {
    let d = wrap_pi(cube_yaw_rad - current_yaw_rad);
    // bring the difference into [-pi/4, pi/4]
    let k = libm::roundf(d / FRAC_PI_2);
    wrap_pi(current_yaw_rad + d - k * FRAC_PI_2)
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Rotation3;

    #[test]
    fn wrap_pi_keeps_angles_in_the_half_open_interval() {
        assert!((wrap_pi(3.0 * PI) - PI).abs() < 1e-5);
        assert!((wrap_pi(-PI) - PI).abs() < 1e-5);
        assert!((wrap_pi(0.5) - 0.5).abs() < 1e-7);
        assert!((wrap_pi(-7.0) - (-7.0 + TAU)).abs() < 1e-5);
    }

    #[test]
    fn a_tool_pointing_down_reports_its_heading_and_no_tilt() {
        // tool z down, x at 30 degrees: rotate about x by pi, then about world z
        let r =
            Rotation3::from_axis_angle(&Vector3::z_axis(), 0.5236) * Rotation3::from_axis_angle(&Vector3::x_axis(), PI);
        let (yaw, tilt) = tool_yaw_and_tilt_rad(r.matrix());
        assert!((yaw - 0.5236).abs() < 1e-4, "{yaw}");
        assert!(tilt < 1e-3);
    }

    #[test]
    fn a_tilted_tool_keeps_its_yaw_and_reports_the_tilt() {
        let down =
            Rotation3::from_axis_angle(&Vector3::z_axis(), -1.0) * Rotation3::from_axis_angle(&Vector3::x_axis(), PI);
        let tilted = Rotation3::from_axis_angle(&Vector3::y_axis(), 0.2) * down;
        let (yaw, tilt) = tool_yaw_and_tilt_rad(tilted.matrix());
        assert!((tilt - 0.2).abs() < 1e-4, "{tilt}");
        assert!((yaw + 1.0).abs() < 2e-2, "{yaw}");
    }

    #[test]
    fn cube_yaw_picks_the_closest_quarter_turn() {
        let y = cube_yaw_nearest_rad(0.1, 1.5);
        assert!((y - (0.1 + FRAC_PI_2)).abs() < 1e-5, "{y}");
        let y = cube_yaw_nearest_rad(0.1, -3.0);
        assert!((wrap_pi(y - (0.1 - PI))).abs() < 1e-5, "{y}");
        assert!(wrap_pi(cube_yaw_nearest_rad(0.7, 0.0) - 0.0).abs() <= FRAC_PI_2 / 2.0 + 1e-6);
    }
}
