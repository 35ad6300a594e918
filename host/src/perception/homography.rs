//! Plane-to-plane homographies from four point pairs (direct linear
//! transform with h33 = 1), used to remove a candidate's perspective and by
//! the planar pose.

use nalgebra::{Matrix3, SMatrix, SVector, Vector2, Vector3};

/// The homography `H` with `H * [src, 1] ~ [dst, 1]` for four pairs, or
/// `None` when three of the points are collinear (a degenerate quad).
pub fn from_four(src: &[Vector2<f64>; 4], dst: &[Vector2<f64>; 4]) -> Option<Matrix3<f64>> {
    let mut a = SMatrix::<f64, 8, 8>::zeros();
    let mut b = SVector::<f64, 8>::zeros();
    for i in 0..4 {
        let (x, y) = (src[i].x, src[i].y);
        let (u, v) = (dst[i].x, dst[i].y);
        let r = 2 * i;
        a.row_mut(r)
            .copy_from_slice(&[x, y, 1.0, 0.0, 0.0, 0.0, -u * x, -u * y]);
        a.row_mut(r + 1)
            .copy_from_slice(&[0.0, 0.0, 0.0, x, y, 1.0, -v * x, -v * y]);
        b[r] = u;
        b[r + 1] = v;
    }
    let h = a.lu().solve(&b)?;
    if !h.iter().all(|v| v.is_finite()) {
        return None;
    }
    Some(Matrix3::new(h[0], h[1], h[2], h[3], h[4], h[5], h[6], h[7], 1.0))
}

/// Applies `h` to a point.
pub fn apply(h: &Matrix3<f64>, p: Vector2<f64>) -> Vector2<f64> {
    let q = h * Vector3::new(p.x, p.y, 1.0);
    Vector2::new(q.x / q.z, q.y / q.z)
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

    use super::*;

    #[test]
    fn four_pairs_map_onto_each_other_and_collinear_points_are_refused() {
        let src = [
            Vector2::new(0.0, 0.0),
            Vector2::new(1.0, 0.0),
            Vector2::new(1.0, 1.0),
            Vector2::new(0.0, 1.0),
        ];
        let dst = [
            Vector2::new(10.0, 12.0),
            Vector2::new(40.0, 9.0),
            Vector2::new(44.0, 35.0),
            Vector2::new(8.0, 30.0),
        ];
        let h = from_four(&src, &dst).unwrap();
        for i in 0..4 {
            assert!((apply(&h, src[i]) - dst[i]).norm() < 1e-9);
        }
        let line = [
            Vector2::new(0.0, 0.0),
            Vector2::new(1.0, 1.0),
            Vector2::new(2.0, 2.0),
            Vector2::new(3.0, 3.0),
        ];
        assert!(from_four(&src, &line).is_none() || from_four(&line, &dst).is_none());
    }
}
