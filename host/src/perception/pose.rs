//! Planar pose of a square marker from its four corners (undistorted,
//! normalized image coordinates): IPPE (Collins and Bartoli, "Infinitesimal
//! Plane-Based Pose Estimation", IJCV 2014; the square case of OpenCV's
//! SOLVEPNP_IPPE_SQUARE) gives the two candidate poses from the homography's
//! Jacobian at the marker centre, then Levenberg-Marquardt refines the better
//! one on the reprojection error.
//!
//! Model points are OpenCV's: (-s/2, s/2, 0), (s/2, s/2, 0), (s/2, -s/2, 0),
//! (-s/2, -s/2, 0) for the top-left, top-right, bottom-right and bottom-left
//! corners; the pose maps marker coordinates to camera coordinates.

use nalgebra::{Matrix3, Rotation3, SMatrix, SVector, Vector2, Vector3};

use crate::perception::homography;
use crate::perception::lm;

/// A rigid transform: `p_to = rotation * p_from + translation`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Pose {
    /// Rotation.
    pub rotation: Matrix3<f64>,
    /// Translation, metres.
    pub translation: Vector3<f64>,
}

impl Pose {
    /// Applies the transform.
    pub fn apply(&self, p: Vector3<f64>) -> Vector3<f64> {
        self.rotation * p + self.translation
    }
}

/// The marker's pose in the camera and how well it fits.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MarkerPose {
    /// Camera from marker.
    pub camera_from_marker: Pose,
    /// RMS reprojection error of the corners, normalized units.
    pub rms_normalized: f64,
    /// RMS error of the other IPPE solution after refinement (a ratio near 1
    /// means the pose is ambiguous).
    pub other_rms_normalized: f64,
}

/// The four model corners of a marker of side `side_m`.
pub fn square_model(side_m: f64) -> [Vector3<f64>; 4] {
    let h = side_m / 2.0;
    [
        Vector3::new(-h, h, 0.0),
        Vector3::new(h, h, 0.0),
        Vector3::new(h, -h, 0.0),
        Vector3::new(-h, -h, 0.0),
    ]
}

fn reproject(pose: &Pose, model: &[Vector3<f64>; 4], obs: &[Vector2<f64>; 4]) -> Option<Vec<f64>> {
    let mut r = Vec::with_capacity(8);
    for (m, o) in model.iter().zip(obs) {
        let c = pose.apply(*m);
        if c.z <= 1e-9 {
            return None;
        }
        r.push(c.x / c.z - o.x);
        r.push(c.y / c.z - o.y);
    }
    Some(r)
}

fn rms(r: &[f64]) -> f64 {
    (r.iter().map(|v| v * v).sum::<f64>() / (r.len() / 2).max(1) as f64).sqrt()
}

/// The rotation that takes unit vector `u` onto +z.
fn rotate_onto_z(u: Vector3<f64>) -> Matrix3<f64> {
    let z = Vector3::z();
    let axis = u.cross(&z);
    let s = axis.norm();
    let c = u.dot(&z);
    if s < 1e-12 {
        return if c > 0.0 {
            Matrix3::identity()
        } else {
            Matrix3::from_diagonal(&Vector3::new(1.0, -1.0, -1.0))
        };
    }
    Rotation3::from_axis_angle(&nalgebra::Unit::new_normalize(axis), s.atan2(c)).into_inner()
}

/// Translation for a known rotation: linear least squares on the projection
/// equations of the four points.
fn translation_for(r: &Matrix3<f64>, model: &[Vector3<f64>; 4], obs: &[Vector2<f64>; 4]) -> Option<Vector3<f64>> {
    let mut a = SMatrix::<f64, 8, 3>::zeros();
    let mut b = SVector::<f64, 8>::zeros();
    for i in 0..4 {
        let p = r * model[i];
        let (x, y) = (obs[i].x, obs[i].y);
        a.row_mut(2 * i).copy_from_slice(&[1.0, 0.0, -x]);
        a.row_mut(2 * i + 1).copy_from_slice(&[0.0, 1.0, -y]);
        b[2 * i] = x * p.z - p.x;
        b[2 * i + 1] = y * p.z - p.y;
    }
    let ata = a.transpose() * a;
    ata.try_inverse().map(|inv| inv * (a.transpose() * b))
}

/// IPPE's two poses of a planar square (unrefined), better first.
pub fn ippe_square(side_m: f64, obs: &[Vector2<f64>; 4]) -> Option<[Pose; 2]> {
    let model = square_model(side_m);
    let plane = model.map(|p| Vector2::new(p.x, p.y));
    let h = homography::from_four(&plane, obs)?;
    let (p, q) = (h[(0, 2)], h[(1, 2)]);
    // Jacobian of the homography at the model origin (where h3 . x = 1)
    let j = nalgebra::Matrix2::new(
        h[(0, 0)] - h[(2, 0)] * p,
        h[(0, 1)] - h[(2, 1)] * p,
        h[(1, 0)] - h[(2, 0)] * q,
        h[(1, 1)] - h[(2, 1)] * q,
    );
    let rv = rotate_onto_z(Vector3::new(p, q, 1.0).normalize());
    let rvt = rv.transpose();
    // B: the projection's derivative [[1, 0, -p], [0, 1, -q]] times Rv^T, first two columns
    let b = nalgebra::Matrix2::new(
        rvt[(0, 0)] - p * rvt[(2, 0)],
        rvt[(0, 1)] - p * rvt[(2, 1)],
        rvt[(1, 0)] - q * rvt[(2, 0)],
        rvt[(1, 1)] - q * rvt[(2, 1)],
    );
    let a = b.try_inverse()? * j;
    let gamma = a.singular_values().max();
    if !(gamma.is_finite() && gamma > f64::EPSILON) {
        return None;
    }
    let m = a / gamma;
    let b0 = (1.0 - m[(0, 0)].powi(2) - m[(1, 0)].powi(2)).max(0.0).sqrt();
    let mut b1 = (1.0 - m[(0, 1)].powi(2) - m[(1, 1)].powi(2)).max(0.0).sqrt();
    if m[(0, 0)] * m[(0, 1)] + m[(1, 0)] * m[(1, 1)] > 0.0 {
        b1 = -b1;
    }
    let mut out = Vec::with_capacity(2);
    for sign in [1.0, -1.0] {
        let c1 = rvt * Vector3::new(m[(0, 0)], m[(1, 0)], sign * b0);
        let c2 = rvt * Vector3::new(m[(0, 1)], m[(1, 1)], sign * b1);
        let c1 = c1.normalize();
        let c2 = (c2 - c1 * c1.dot(&c2)).normalize();
        let r = Matrix3::from_columns(&[c1, c2, c1.cross(&c2)]);
        let t = translation_for(&r, &model, obs)?;
        out.push(Pose {
            rotation: r,
            translation: t,
        });
    }
    let err = |pose: &Pose| reproject(pose, &model, obs).map_or(f64::INFINITY, |r| rms(&r));
    out.sort_by(|x, y| err(x).total_cmp(&err(y)));
    Some([out[0], out[1]])
}

/// Refines `pose` on the reprojection error of `model` against `obs`
/// (rotation as a local rotation vector, and translation).
pub fn refine(pose: &Pose, model: &[Vector3<f64>; 4], obs: &[Vector2<f64>; 4]) -> Option<(Pose, f64)> {
    let at = |x: &[f64; 6]| Pose {
        rotation: Rotation3::from_scaled_axis(Vector3::new(x[0], x[1], x[2])).into_inner() * pose.rotation,
        translation: pose.translation + Vector3::new(x[3], x[4], x[5]),
    };
    let (x, _) = lm::minimize([0.0; 6], |x| reproject(&at(x), model, obs), 30)?;
    let p = at(&x);
    let r = reproject(&p, model, obs)?;
    Some((p, rms(&r)))
}

/// Both refined poses of a square marker of side `side_m` from its corners
/// in normalized undistorted coordinates (OpenCV's corner order), better
/// first. A small or distant marker's two poses fit almost equally well
/// (the planar ambiguity); a caller with prior knowledge picks between them.
pub fn solve_square_both(side_m: f64, obs: &[Vector2<f64>; 4]) -> Option<[MarkerPose; 2]> {
    let model = square_model(side_m);
    let [a, b] = ippe_square(side_m, obs)?;
    let (pa, ea) = refine(&a, &model, obs)?;
    let (pb, eb) = refine(&b, &model, obs).unwrap_or((b, f64::INFINITY));
    let mk = |p, e, o| MarkerPose {
        camera_from_marker: p,
        rms_normalized: e,
        other_rms_normalized: o,
    };
    let (first, second) = if ea <= eb {
        (mk(pa, ea, eb), mk(pb, eb, ea))
    } else {
        (mk(pb, eb, ea), mk(pa, ea, eb))
    };
    if first.camera_from_marker.translation.z <= 0.0 {
        return None;
    }
    Some([first, second])
}

/// The better of [`solve_square_both`].
pub fn solve_square(side_m: f64, obs: &[Vector2<f64>; 4]) -> Option<MarkerPose> {
    solve_square_both(side_m, obs).map(|[a, _]| a)
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

    use super::*;

    fn project(pose: &Pose, side: f64) -> [Vector2<f64>; 4] {
        square_model(side).map(|m| {
            let c = pose.apply(m);
            Vector2::new(c.x / c.z, c.y / c.z)
        })
    }

    #[test]
    fn a_marker_at_a_known_distance_is_found_there() {
        // a 24 mm marker 0.75 m in front, tilted 40 degrees, turned 25 degrees
        let r = Rotation3::from_euler_angles(40f64.to_radians(), -10f64.to_radians(), 25f64.to_radians()).into_inner();
        let truth = Pose {
            rotation: r,
            translation: Vector3::new(0.05, -0.03, 0.75),
        };
        let obs = project(&truth, 0.024);
        let got = solve_square(0.024, &obs).unwrap();
        let p = got.camera_from_marker;
        assert!((p.translation - truth.translation).norm() < 1e-9, "{:?}", p.translation);
        assert!((p.rotation - truth.rotation).norm() < 1e-7);
        assert!(got.rms_normalized < 1e-10);
        assert!((p.translation.norm() - truth.translation.norm()).abs() < 1e-9);
    }

    #[test]
    fn ippe_alone_is_exact_on_exact_corners_and_gives_the_mirror_pose_second() {
        let r = Rotation3::from_euler_angles(-0.5, 0.3, 2.0).into_inner();
        let truth = Pose {
            rotation: r,
            translation: Vector3::new(-0.1, 0.02, 0.6),
        };
        let [a, b] = ippe_square(0.05, &project(&truth, 0.05)).unwrap();
        assert!((a.rotation - truth.rotation).norm() < 1e-9);
        assert!((a.translation - truth.translation).norm() < 1e-9);
        assert!((b.rotation - truth.rotation).norm() > 1e-3);
    }

    #[test]
    fn noisy_corners_give_a_close_pose() {
        let truth = Pose {
            rotation: Rotation3::from_euler_angles(0.7, 0.1, -0.4).into_inner(),
            translation: Vector3::new(0.0, 0.05, 0.8),
        };
        let mut obs = project(&truth, 0.048);
        // 0.1 px of error at f = 920 px
        let e = 0.1 / 920.0;
        obs[0].x += e;
        obs[1].y -= e;
        obs[2].x -= e;
        obs[3].y += e;
        let got = solve_square(0.048, &obs).unwrap().camera_from_marker;
        assert!(
            (got.translation - truth.translation).norm() < 3e-3,
            "{:?}",
            got.translation
        );
    }

    #[test]
    fn a_degenerate_quad_has_no_pose() {
        let line = [
            Vector2::new(0.0, 0.0),
            Vector2::new(0.1, 0.0),
            Vector2::new(0.2, 0.0),
            Vector2::new(0.3, 0.0),
        ];
        assert!(solve_square(0.05, &line).is_none());
    }
}
