//! Marker candidates: an adaptive threshold (dark regions become
//! foreground), the contours of the foreground, and of those the convex
//! quadrilaterals that could be a marker's black square (OpenCV's
//! `_detectCandidates`: polygon approximation with accuracy 0.03 of the
//! perimeter, perimeter limits, corner spacing, distance to the border),
//! their corners ordered clockwise in the image.

use image::{GrayImage, Luma};
use imageproc::contours::{BorderType, find_contours};
use imageproc::geometry::{approximate_polygon_dp, arc_length};
use imageproc::point::Point;
use nalgebra::Vector2;

/// Candidate search settings (OpenCV's `DetectorParameters` names).
#[derive(Clone, Debug, PartialEq)]
pub struct CandidateParams {
    /// Adaptive-threshold window sides, pixels (odd).
    pub threshold_windows_px: Vec<u32>,
    /// A pixel is foreground when it is this much darker than its window's mean.
    pub threshold_constant: i32,
    /// ... and darker than this share of that mean (not in OpenCV; 1.0, the
    /// default, turns it off): ink is far darker than paper, a wooden or
    /// painted side face is not, so with e.g. 0.6 a marker's border stays
    /// apart from the dark side of its own cube across a thin white margin;
    /// measured on the standard groups it costs detections under blur.
    pub max_foreground_ratio: f64,
    /// Smallest contour perimeter, as a fraction of the larger image side.
    pub min_perimeter_rate: f64,
    /// Largest contour perimeter, as a fraction of the larger image side.
    pub max_perimeter_rate: f64,
    /// Polygon approximation accuracy, as a fraction of the perimeter.
    pub polygonal_approx_accuracy_rate: f64,
    /// Smallest distance between two corners, as a fraction of the perimeter.
    pub min_corner_distance_rate: f64,
    /// Smallest distance of a corner to the image border, pixels.
    pub min_distance_to_border_px: f64,
}

impl Default for CandidateParams {
    fn default() -> Self {
        Self {
            threshold_windows_px: vec![13],
            threshold_constant: 7,
            max_foreground_ratio: 1.0,
            min_perimeter_rate: 0.03,
            max_perimeter_rate: 4.0,
            polygonal_approx_accuracy_rate: 0.03,
            min_corner_distance_rate: 0.05,
            min_distance_to_border_px: 3.0,
        }
    }
}

/// A candidate: four corners, clockwise in the image (y down), pixels.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Candidate {
    /// Corners.
    pub corners: [Vector2<f64>; 4],
}

impl Candidate {
    /// Perimeter, pixels.
    pub fn perimeter(&self) -> f64 {
        (0..4)
            .map(|i| (self.corners[(i + 1) % 4] - self.corners[i]).norm())
            .sum()
    }
}

/// The foreground of an adaptive threshold: 255 where the pixel is more than
/// `constant` below the mean of its `window` x `window` neighbourhood
/// (OpenCV's ADAPTIVE_THRESH_MEAN_C with THRESH_BINARY_INV), else 0.
///
/// With `ratio` < 1, a foreground pixel must also be darker than `ratio`
/// times the mean.
pub fn threshold_dark(gray: &GrayImage, window: u32, constant: i32, ratio: f64) -> GrayImage {
    let ratio_q10 = (ratio.clamp(0.0, 1.0) * 1024.0) as i64;
    let (w, h) = gray.dimensions();
    let (wu, hu) = (w as usize, h as usize);
    let r = (window / 2).max(1) as usize;
    // integral image with a zero row and column
    let mut integral = vec![0u32; (wu + 1) * (hu + 1)];
    let src = gray.as_raw();
    for y in 0..hu {
        let mut row = 0u32;
        for x in 0..wu {
            row += u32::from(src[y * wu + x]);
            integral[(y + 1) * (wu + 1) + x + 1] = integral[y * (wu + 1) + x + 1] + row;
        }
    }
    let mut out = vec![0u8; wu * hu];
    for y in 0..hu {
        let (y0, y1) = (y.saturating_sub(r), (y + r + 1).min(hu));
        for x in 0..wu {
            let (x0, x1) = (x.saturating_sub(r), (x + r + 1).min(wu));
            let sum = integral[y1 * (wu + 1) + x1] + integral[y0 * (wu + 1) + x0]
                - integral[y0 * (wu + 1) + x1]
                - integral[y1 * (wu + 1) + x0];
            let n = ((y1 - y0) * (x1 - x0)) as i64;
            // pixel < mean - C  <=>  pixel * n < sum - C * n
            let p = i64::from(src[y * wu + x]);
            if p * n < i64::from(sum) - i64::from(constant) * n && p * n * 1024 < i64::from(sum) * ratio_q10 {
                out[y * wu + x] = 255;
            }
        }
    }
    GrayImage::from_raw(w, h, out).unwrap_or_else(|| GrayImage::from_pixel(w, h, Luma([0])))
}

/// Candidates found in one thresholded image.
pub fn quads_in(binary: &GrayImage, params: &CandidateParams) -> Vec<Candidate> {
    let (w, h) = binary.dimensions();
    let side = f64::from(w.max(h));
    let min_perimeter = params.min_perimeter_rate * side;
    let max_perimeter = params.max_perimeter_rate * side;
    let mut out = Vec::new();
    for contour in find_contours::<i32>(binary) {
        if contour.border_type != BorderType::Outer {
            continue;
        }
        let n = contour.points.len() as f64;
        // a contour's point count is within a factor of its perimeter
        if n < min_perimeter * 0.7 || n > max_perimeter * 1.5 {
            continue;
        }
        let perimeter = arc_length(&contour.points, true);
        if perimeter < min_perimeter || perimeter > max_perimeter {
            continue;
        }
        let poly = approximate_closed(&contour.points, perimeter * params.polygonal_approx_accuracy_rate);
        let poly = uncut_corners(poly, perimeter);
        if poly.len() != 4 || !convex(&poly) {
            continue;
        }
        let mut c: [Vector2<f64>; 4] = [0, 1, 2, 3].map(|i| Vector2::new(f64::from(poly[i].x), f64::from(poly[i].y)));
        let min_side = (0..4)
            .map(|i| (c[(i + 1) % 4] - c[i]).norm_squared())
            .fold(f64::INFINITY, f64::min);
        let min_dist = perimeter * params.min_corner_distance_rate;
        if min_side < min_dist * min_dist {
            continue;
        }
        let b = params.min_distance_to_border_px;
        if c.iter()
            .any(|p| p.x < b || p.y < b || p.x > f64::from(w) - 1.0 - b || p.y > f64::from(h) - 1.0 - b)
        {
            continue;
        }
        // clockwise in the image (y down): (c1 - c0) x (c2 - c0) > 0
        let d1 = c[1] - c[0];
        let d2 = c[2] - c[0];
        if d1.x * d2.y - d1.y * d2.x < 0.0 {
            c.swap(1, 3);
        }
        out.push(Candidate { corners: c });
    }
    out
}

/// Douglas-Peucker on a closed contour, started at the point farthest from
/// the centroid (a corner, where a quad has one; imageproc keeps the start
/// point as a vertex wherever it lies), then without vertices that lie
/// within `epsilon` of the line through their neighbours.
fn approximate_closed(points: &[Point<i32>], epsilon: f64) -> Vec<Point<i32>> {
    let n = points.len().max(1) as f64;
    let (sx, sy) = points
        .iter()
        .fold((0.0, 0.0), |(x, y), p| (x + f64::from(p.x), y + f64::from(p.y)));
    let (cx, cy) = (sx / n, sy / n);
    let far = points
        .iter()
        .enumerate()
        .max_by(|(_, a), (_, b)| {
            let da = (f64::from(a.x) - cx).powi(2) + (f64::from(a.y) - cy).powi(2);
            let db = (f64::from(b.x) - cx).powi(2) + (f64::from(b.y) - cy).powi(2);
            da.total_cmp(&db)
        })
        .map_or(0, |(i, _)| i);
    let mut rotated = points[far..].to_vec();
    rotated.extend_from_slice(&points[..far]);
    let mut poly = approximate_polygon_dp(&rotated, epsilon, true);
    loop {
        let k = poly.len();
        if k <= 3 {
            return poly;
        }
        let collinear = (0..k).find(|&i| {
            let a = poly[(i + k - 1) % k];
            let b = poly[i];
            let c = poly[(i + 1) % k];
            let (abx, aby) = (f64::from(c.x - a.x), f64::from(c.y - a.y));
            let len = (abx * abx + aby * aby).sqrt().max(1e-9);
            let d = (abx * f64::from(b.y - a.y) - aby * f64::from(b.x - a.x)).abs() / len;
            d < epsilon
        });
        match collinear {
            Some(i) => {
                poly.remove(i);
            }
            None => return poly,
        }
    }
}

/// Sides shorter than this share of the mean side of a quad are taken for
/// a corner cut off by blur (see [`uncut_corners`]).
const CUT_SIDE_SHARE: f64 = 0.35;

/// The quad of a polygon whose extra vertices come from cut corners: blur
/// rounds a dark square's corners, and the threshold then cuts each across,
/// so the polygon approximation may keep both ends of the cut (a pentagon or
/// a hexagon with one or two short sides). Each such short side is replaced
/// by the point where its neighbouring sides' lines meet, when that point
/// lies beyond the cut, away from the polygon's centre, by no more than the
/// cut's length. Polygons of 4 vertices, of more than 6, or without such a
/// side come back unchanged (and are refused as quads by the caller).
fn uncut_corners(mut poly: Vec<Point<i32>>, perimeter: f64) -> Vec<Point<i32>> {
    let v = |p: Point<i32>| Vector2::new(f64::from(p.x), f64::from(p.y));
    while (5..=6).contains(&poly.len()) {
        let k = poly.len();
        let side = |i: usize| (v(poly[(i + 1) % k]) - v(poly[i])).norm();
        let Some(short) = (0..k).min_by(|&a, &b| side(a).total_cmp(&side(b))) else {
            return poly;
        };
        let cut = side(short);
        if cut >= CUT_SIDE_SHARE * perimeter / 4.0 {
            return poly;
        }
        // side `short` runs from a = poly[short] to b = poly[short + 1]; the
        // sides before a and after b are extended to meet
        let (ia, ib) = (short, (short + 1) % k);
        let a = v(poly[ia]);
        let b = v(poly[ib]);
        let before = v(poly[(ia + k - 1) % k]);
        let after = v(poly[(ib + 1) % k]);
        let (da, db) = (a - before, after - b);
        let det = da.x * db.y - da.y * db.x;
        if det.abs() < 1e-9 {
            return poly;
        }
        // a + s da = b + t db
        let w = b - a;
        let s = (w.x * db.y - w.y * db.x) / det;
        let corner = a + da * s;
        let centre = poly.iter().map(|p| v(*p)).sum::<Vector2<f64>>() / k as f64;
        let mid = (a + b) * 0.5;
        let beyond = (corner - centre).norm() > (mid - centre).norm();
        if !(s > 0.0 && beyond && (corner - mid).norm() <= cut) {
            return poly;
        }
        let p = Point::new(corner.x.round() as i32, corner.y.round() as i32);
        poly[ia] = p;
        poly.remove(ib);
    }
    poly
}

fn convex(p: &[Point<i32>]) -> bool {
    let mut sign = 0i64;
    for i in 0..p.len() {
        let a = p[i];
        let b = p[(i + 1) % p.len()];
        let c = p[(i + 2) % p.len()];
        let cross = i64::from(b.x - a.x) * i64::from(c.y - b.y) - i64::from(b.y - a.y) * i64::from(c.x - b.x);
        if cross == 0 {
            return false;
        }
        let s = cross.signum();
        if sign == 0 {
            sign = s;
        } else if s != sign {
            return false;
        }
    }
    true
}

/// All candidates over the threshold windows, near-duplicates (corners
/// within 10 % of the perimeter on average) merged, larger first.
pub fn candidates(gray: &GrayImage, params: &CandidateParams) -> Vec<Candidate> {
    let mut all: Vec<Candidate> = Vec::new();
    for &window in &params.threshold_windows_px {
        let binary = threshold_dark(gray, window, params.threshold_constant, params.max_foreground_ratio);
        for c in quads_in(&binary, params) {
            let duplicate = all.iter().any(|o| {
                let mean: f64 = (0..4).map(|i| (o.corners[i] - c.corners[i]).norm()).sum::<f64>() / 4.0;
                mean < 0.1 * o.perimeter() / 4.0
            });
            if !duplicate {
                all.push(c);
            }
        }
    }
    all
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

    use super::*;

    fn square_image() -> GrayImage {
        // a black 20x20 square on white, in a 64x48 image
        let mut img = GrayImage::from_pixel(64, 48, Luma([230]));
        for y in 14..34 {
            for x in 20..40 {
                img.put_pixel(x, y, Luma([20]));
            }
        }
        img
    }

    #[test]
    fn the_threshold_marks_dark_pixels_against_their_neighbourhood() {
        let b = threshold_dark(&square_image(), 13, 7, 1.0);
        assert_eq!(b.get_pixel(20, 14).0[0], 255);
        assert_eq!(b.get_pixel(5, 5).0[0], 0);
        // a mid-grey patch beside white is not dark enough for the ratio
        let mut grey = GrayImage::from_pixel(40, 40, Luma([230]));
        for y in 0..40 {
            for x in 20..40 {
                grey.put_pixel(x, y, Luma([120]));
            }
        }
        assert_eq!(threshold_dark(&grey, 13, 7, 1.0).get_pixel(21, 20).0[0], 255);
        assert_eq!(threshold_dark(&grey, 13, 7, 0.6).get_pixel(21, 20).0[0], 0);
        // a uniform image has no foreground
        let flat = GrayImage::from_pixel(30, 30, Luma([100]));
        assert!(threshold_dark(&flat, 13, 7, 0.6).pixels().all(|p| p.0[0] == 0));
    }

    #[test]
    fn a_black_square_gives_one_clockwise_quad_at_its_corners() {
        let c = candidates(&square_image(), &CandidateParams::default());
        assert_eq!(c.len(), 1, "{c:?}");
        let q = c[0].corners;
        let d1 = q[1] - q[0];
        let d2 = q[2] - q[0];
        assert!(d1.x * d2.y - d1.y * d2.x > 0.0);
        for want in [[20.0, 14.0], [39.0, 14.0], [39.0, 33.0], [20.0, 33.0]] {
            assert!(
                q.iter().any(|p| (p - Vector2::new(want[0], want[1])).norm() < 1.5),
                "{q:?}"
            );
        }
    }

    #[test]
    fn a_corner_cut_by_blur_is_put_back_and_a_true_pentagon_is_kept() {
        let pts = |v: &[(i32, i32)]| v.iter().map(|&(x, y)| Point::new(x, y)).collect::<Vec<_>>();
        let cut = pts(&[(10, 10), (40, 10), (40, 40), (14, 40), (10, 36)]);
        let per = 30.0 * 4.0;
        assert_eq!(uncut_corners(cut, per), pts(&[(10, 10), (40, 10), (40, 40), (10, 40)]));
        // two corners cut
        let cut2 = pts(&[(13, 10), (40, 10), (40, 40), (14, 40), (10, 36), (10, 13)]);
        let mut got = uncut_corners(cut2, per);
        let first = got.iter().position(|p| *p == Point::new(10, 10)).unwrap();
        got.rotate_left(first);
        assert_eq!(got, pts(&[(10, 10), (40, 10), (40, 40), (10, 40)]));
        // a pentagon whose sides are all long is no quad
        let penta = pts(&[(30, 5), (55, 23), (45, 52), (15, 52), (5, 23)]);
        assert_eq!(uncut_corners(penta.clone(), 150.0), penta);
        // a short side whose neighbours meet inside the polygon (a notch) is no cut corner
        let notch = pts(&[(10, 10), (40, 10), (40, 40), (14, 40), (16, 36), (10, 34)]);
        assert_eq!(uncut_corners(notch.clone(), per).len(), notch.len());
    }

    #[test]
    fn a_blurred_square_whose_threshold_cuts_a_corner_is_still_a_candidate() {
        // a dark square with its corner (39, 33) cut off the threshold image
        let mut img = GrayImage::from_pixel(64, 48, Luma([0]));
        for y in 14..34 {
            for x in 20..40 {
                if x + y < 69 {
                    img.put_pixel(x, y, Luma([255]));
                }
            }
        }
        let c = quads_in(&img, &CandidateParams::default());
        assert_eq!(c.len(), 1, "{c:?}");
        assert!(
            c[0].corners.iter().any(|p| (p - Vector2::new(39.0, 33.0)).norm() < 1.5),
            "{c:?}"
        );
    }

    #[test]
    fn triangles_small_blobs_and_shapes_at_the_border_are_not_candidates() {
        let mut img = GrayImage::from_pixel(64, 48, Luma([230]));
        for y in 10..40 {
            for x in 10..(10 + (y - 10)) {
                img.put_pixel(x, y, Luma([20]));
            }
        }
        for y in 2..4 {
            for x in 50..52 {
                img.put_pixel(x, y, Luma([20]));
            }
        }
        for y in 0..20 {
            for x in 44..64 {
                img.put_pixel(x, y, Luma([20]));
            }
        }
        assert!(candidates(&img, &CandidateParams::default()).is_empty());
    }
}
