//! Sub-pixel corners: each side of a candidate is located along its normal
//! at many points (the peak of the intensity gradient, a parabola through
//! its neighbours), a line is fitted to those points (total least squares,
//! refitted without outliers) in undistorted image coordinates when the
//! camera is known (where the sides are straight), and adjacent lines are
//! intersected.

use image::GrayImage;
use nalgebra::{Matrix2, Vector2};

use crate::perception::bits::sample;
use crate::perception::camera::CameraModel;

/// Half-length of the search along each normal, pixels.
const SEARCH_PX: f64 = 2.5;
/// Step of the profile along the normal, pixels.
const STEP_PX: f64 = 0.25;
/// Smallest gradient peak accepted (grey levels per 0.5 px).
const MIN_GRADIENT: f64 = 8.0;
/// Largest move of a corner by the refinement, pixels, at least; or this
/// share of the quad's shortest side if that is more (the polygon
/// approximation may cut a corner of a large marker by more than 3 px).
const MAX_MOVE_PX: f64 = 3.0;
/// See [`MAX_MOVE_PX`].
const MAX_MOVE_SIDE_SHARE: f64 = 0.2;

fn max_move_px(corners: &[Vector2<f64>; 4]) -> f64 {
    let side = (0..4)
        .map(|i| (corners[(i + 1) % 4] - corners[i]).norm())
        .fold(f64::INFINITY, f64::min);
    MAX_MOVE_PX.max(MAX_MOVE_SIDE_SHARE * side)
}

/// Refined corners: pixels, and normalized undistorted coordinates when a
/// camera was given.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Refined {
    /// Corners, pixels.
    pub px: [Vector2<f64>; 4],
    /// Corners, normalized undistorted coordinates (with a camera).
    pub normalized: Option<[Vector2<f64>; 4]>,
}

/// A line `n . p = d` with unit normal `n`.
#[derive(Clone, Copy, Debug)]
struct Line {
    n: Vector2<f64>,
    d: f64,
}

fn fit_line(points: &[Vector2<f64>]) -> Option<Line> {
    if points.len() < 3 {
        return None;
    }
    let c = points.iter().sum::<Vector2<f64>>() / points.len() as f64;
    let mut cov = Matrix2::zeros();
    for p in points {
        let q = p - c;
        cov += q * q.transpose();
    }
    let eig = cov.symmetric_eigen();
    // the normal is the eigenvector of the smaller eigenvalue
    let k = if eig.eigenvalues[0] < eig.eigenvalues[1] { 0 } else { 1 };
    let n = eig.eigenvectors.column(k).into_owned();
    Some(Line { n, d: n.dot(&c) })
}

fn fit_robust(points: &[Vector2<f64>]) -> Option<Line> {
    let l = fit_line(points)?;
    let mut res: Vec<f64> = points.iter().map(|p| (l.n.dot(p) - l.d).abs()).collect();
    res.sort_by(f64::total_cmp);
    let med = res[res.len() / 2].max(1e-12);
    let kept: Vec<Vector2<f64>> = points
        .iter()
        .copied()
        .filter(|p| (l.n.dot(p) - l.d).abs() <= 3.0 * med + 1e-9)
        .collect();
    fit_line(&kept).or(Some(l))
}

fn intersect(a: &Line, b: &Line) -> Option<Vector2<f64>> {
    let m = Matrix2::new(a.n.x, a.n.y, b.n.x, b.n.y);
    let inv = m.try_inverse()?;
    Some(inv * Vector2::new(a.d, b.d))
}

/// Edge points of the side from `p` to `q` (clockwise quad, y down: the
/// outside is to the left of the direction of travel), dark inside.
fn edge_points(gray: &GrayImage, p: Vector2<f64>, q: Vector2<f64>) -> Vec<Vector2<f64>> {
    let len = (q - p).norm();
    if len < 4.0 {
        return Vec::new();
    }
    let dir = (q - p) / len;
    let out = Vector2::new(dir.y, -dir.x);
    let m = (len / 1.0).clamp(6.0, 60.0) as usize;
    let steps = (2.0 * SEARCH_PX / STEP_PX) as usize + 1;
    let mut pts = Vec::with_capacity(m);
    let mut profile = vec![0.0; steps];
    for k in 0..m {
        let t = 0.12 + 0.76 * (k as f64 + 0.5) / m as f64;
        let base = p + (q - p) * t;
        for (i, v) in profile.iter_mut().enumerate() {
            *v = sample(gray, base + out * (i as f64 * STEP_PX - SEARCH_PX));
        }
        let mut best = 0;
        let mut best_g = f64::NEG_INFINITY;
        for i in 1..steps - 1 {
            let g = profile[i + 1] - profile[i - 1];
            if g > best_g {
                best_g = g;
                best = i;
            }
        }
        if best_g < MIN_GRADIENT || best < 2 || best > steps - 3 {
            continue;
        }
        // the crossing of the level halfway between the dark and the bright side
        let dark = profile[..=best].iter().copied().fold(f64::INFINITY, f64::min);
        let bright = profile[best..].iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let level = 0.5 * (dark + bright);
        let mut i = best;
        while i > 0 && profile[i] > level {
            i -= 1;
        }
        while i + 1 < steps && profile[i + 1] <= level {
            i += 1;
        }
        if i + 1 >= steps {
            continue;
        }
        let (a, b) = (profile[i], profile[i + 1]);
        let frac = if (b - a).abs() > 1e-12 {
            ((level - a) / (b - a)).clamp(0.0, 1.0)
        } else {
            0.5
        };
        let s = (i as f64 + frac) * STEP_PX - SEARCH_PX;
        pts.push(base + out * s);
    }
    pts
}

/// Refines the four corners of a clockwise quad; `None` when a side could
/// not be located or a corner would move more than [`MAX_MOVE_PX`] (or the
/// [`MAX_MOVE_SIDE_SHARE`] of the shortest side).
pub fn refine_corners(gray: &GrayImage, corners: &[Vector2<f64>; 4], camera: Option<&CameraModel>) -> Option<Refined> {
    // a second pass searches profiles centred on the first pass's sides
    let first = refine_once(gray, corners, camera)?;
    match refine_once(gray, &first.px, camera) {
        Some(second) if (0..4).all(|i| (second.px[i] - corners[i]).norm() <= max_move_px(corners)) => Some(second),
        _ => Some(first),
    }
}

fn refine_once(gray: &GrayImage, corners: &[Vector2<f64>; 4], camera: Option<&CameraModel>) -> Option<Refined> {
    let mut lines = [Line {
        n: Vector2::zeros(),
        d: 0.0,
    }; 4];
    for i in 0..4 {
        let pts = edge_points(gray, corners[i], corners[(i + 1) % 4]);
        let pts: Vec<Vector2<f64>> = match camera {
            Some(cam) => pts.iter().map(|p| cam.undistort_px(*p)).collect(),
            None => pts,
        };
        lines[i] = fit_robust(&pts)?;
    }
    let mut px = [Vector2::zeros(); 4];
    let mut normalized = [Vector2::zeros(); 4];
    for i in 0..4 {
        // corner i is where side i-1 (ending at it) meets side i (starting at it)
        let c = intersect(&lines[(i + 3) % 4], &lines[i])?;
        let c_px = match camera {
            Some(cam) => cam.normalized_to_px(c),
            None => c,
        };
        if !c_px.iter().all(|v| v.is_finite()) || (c_px - corners[i]).norm() > max_move_px(corners) {
            return None;
        }
        px[i] = c_px;
        normalized[i] = c;
    }
    Some(Refined {
        px,
        normalized: camera.map(|_| normalized),
    })
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

    use super::*;
    use image::Luma;

    /// A dark quad with exact, sub-pixel corners, antialiased by 8x8 supersampling.
    fn quad_image(corners: &[Vector2<f64>; 4]) -> GrayImage {
        let inside = |x: f64, y: f64| {
            (0..4).all(|i| {
                let a = corners[i];
                let b = corners[(i + 1) % 4];
                (b.x - a.x) * (y - a.y) - (b.y - a.y) * (x - a.x) >= 0.0
            })
        };
        let mut img = GrayImage::new(60, 60);
        for y in 0..60 {
            for x in 0..60 {
                let mut dark = 0;
                for j in 0..8 {
                    for i in 0..8 {
                        let sx = f64::from(x) - 0.5 + (f64::from(i) + 0.5) / 8.0;
                        let sy = f64::from(y) - 0.5 + (f64::from(j) + 0.5) / 8.0;
                        dark += i32::from(inside(sx, sy));
                    }
                }
                let v = 230.0 - 210.0 * f64::from(dark) / 64.0;
                img.put_pixel(x, y, Luma([v.round() as u8]));
            }
        }
        img
    }

    #[test]
    fn corners_are_found_to_a_tenth_of_a_pixel_from_rough_ones() {
        let truth = [
            Vector2::new(15.3, 12.7),
            Vector2::new(44.6, 16.2),
            Vector2::new(41.1, 45.8),
            Vector2::new(12.4, 40.35),
        ];
        let img = quad_image(&truth);
        let rough = [
            Vector2::new(16.0, 13.0),
            Vector2::new(44.0, 17.0),
            Vector2::new(41.0, 45.0),
            Vector2::new(13.0, 40.0),
        ];
        let r = refine_corners(&img, &rough, None).unwrap();
        for (i, (got, want)) in r.px.iter().zip(&truth).enumerate() {
            let e = (got - want).norm();
            assert!(e < 0.1, "corner {i}: {got:?} vs {want:?} ({e})");
        }
    }

    #[test]
    fn a_blank_image_has_no_sides_to_refine() {
        let img = GrayImage::from_pixel(60, 60, Luma([128]));
        let c = [
            Vector2::new(10.0, 10.0),
            Vector2::new(40.0, 10.0),
            Vector2::new(40.0, 40.0),
            Vector2::new(10.0, 40.0),
        ];
        assert!(refine_corners(&img, &c, None).is_none());
    }
}
