//! Distances between a posed moving body and a static block: a cheap lower
//! bound (bounding volumes) and the exact value (a capsule against a box in
//! closed form; two boxes: 0 when the separating-axis test finds them
//! overlapping, else by parry's separating-axis closest points, taken as the
//! separation along their direction; the table's top face in closed form).
//! Where a value is not exact it errs low, never high.
//!
//! All distances are between the bare shapes (no margins), 0 when they touch
//! or overlap.

use nalgebra::{Matrix3, Vector3};
use parry3d::math::{Mat3, Pose, Rot3, Vector as GVec};
use parry3d::query::ClosestPoints;
use parry3d::query::details::closest_points_cuboid_cuboid;
use parry3d::shape::Cuboid;

use super::bodies::{Posed, Shape};
use super::world::Block;

pub(crate) fn glam(v: &Vector3<f32>) -> GVec {
    GVec::new(v.x, v.y, v.z)
}

fn glam_rot(m: &Matrix3<f32>) -> Rot3 {
    let cols = Mat3::from_cols(
        GVec::new(m[(0, 0)], m[(1, 0)], m[(2, 0)]),
        GVec::new(m[(0, 1)], m[(1, 1)], m[(2, 1)]),
        GVec::new(m[(0, 2)], m[(1, 2)], m[(2, 2)]),
    );
    Rot3::from_mat3(&cols).normalize()
}

/// The point of segment `a`..`b` closest to `p`.
pub(crate) fn closest_on_segment(a: &Vector3<f32>, b: &Vector3<f32>, p: &Vector3<f32>) -> Vector3<f32> {
    let ab = b - a;
    let l2 = ab.norm_squared();
    if l2 <= f32::EPSILON {
        return *a;
    }
    let t = ((p - a).dot(&ab) / l2).clamp(0.0, 1.0);
    a + ab * t
}

/// Distance between two axis-aligned boxes (0 when they overlap).
pub(crate) fn aabb_gap(amin: &Vector3<f32>, amax: &Vector3<f32>, bmin: &Vector3<f32>, bmax: &Vector3<f32>) -> f32 {
    aabb_gap_sq(amin, amax, bmin, bmax).sqrt()
}

/// Squared distance between two axis-aligned boxes (0 when they overlap).
pub(crate) fn aabb_gap_sq(amin: &Vector3<f32>, amax: &Vector3<f32>, bmin: &Vector3<f32>, bmax: &Vector3<f32>) -> f32 {
    let gx = (amin.x - bmax.x).max(bmin.x - amax.x).max(0.0);
    let gy = (amin.y - bmax.y).max(bmin.y - amax.y).max(0.0);
    let gz = (amin.z - bmax.z).max(bmin.z - amax.z).max(0.0);
    gx * gx + gy * gy + gz * gz
}

/// A lower bound on the distance between `p` and `o`: the larger of the
/// bounding-box gap and the gap between the body (a capsule itself, or a
/// box's bounding sphere) and the block's bounding sphere.
pub(crate) fn lower_bound(p: &Posed, o: &Block) -> f32 {
    let boxes = aabb_gap(&p.aabb_min, &p.aabb_max, &o.aabb_min, &o.aabb_max);
    let spheres = match p.shape {
        Shape::Capsule { a, b, radius } => {
            (closest_on_segment(&a, &b, &o.center) - o.center).norm() - radius - o.radius
        }
        Shape::Cuboid { center, .. } => (center - o.center).norm() - p.sphere_radius - o.radius,
    };
    boxes.max(spheres)
}

/// The squared distance between the segment `a`..`b` and the box centred at
/// the origin with half sizes `h` along the axes (both in the box frame).
///
/// Exact, in closed form: along the segment, the squared distance is a convex
/// piecewise quadratic in the segment parameter whose pieces change where a
/// coordinate crosses a face plane (at most six places); each piece is
/// minimised in closed form. (parry's GJK stops on a relative tolerance and
/// was seen to overestimate such a distance by 1 %, which a guarantee cannot
/// use.)
pub(crate) fn segment_box_distance_sq(a: &Vector3<f32>, b: &Vector3<f32>, h: &Vector3<f32>) -> f32 {
    let d = b - a;
    let mut breaks = [0.0_f32; 8];
    let mut n = 0;
    breaks[n] = 0.0;
    n += 1;
    for i in 0..3 {
        if d[i] != 0.0 {
            for face in [-h[i], h[i]] {
                let t = (face - a[i]) / d[i];
                if t > 0.0 && t < 1.0 {
                    breaks[n] = t;
                    n += 1;
                }
            }
        }
    }
    breaks[n] = 1.0;
    n += 1;
    let breaks = &mut breaks[..n];
    breaks.sort_unstable_by(f32::total_cmp);
    let mut best = f32::INFINITY;
    for w in breaks.windows(2) {
        let (t0, t1) = (w[0], w[1]);
        let tm = 0.5 * (t0 + t1);
        // on this piece each coordinate is above, below or within its slab
        let (mut qa, mut qb, mut c) = (0.0_f32, 0.0_f32, [0.0_f32; 3]);
        let mut active = [false; 3];
        for i in 0..3 {
            let x = a[i] + tm * d[i];
            if x > h[i] {
                c[i] = a[i] - h[i];
            } else if x < -h[i] {
                c[i] = a[i] + h[i];
            } else {
                continue;
            }
            active[i] = true;
            qa += d[i] * d[i];
            qb += c[i] * d[i];
        }
        let t = if qa > 0.0 { (-qb / qa).clamp(t0, t1) } else { t0 };
        let mut g = 0.0;
        for i in 0..3 {
            if active[i] {
                let e = c[i] + t * d[i];
                g += e * e;
            }
        }
        best = best.min(g);
    }
    best
}

/// The distance between `p` and `o`.
pub(crate) fn exact(p: &Posed, o: &Block) -> f32 {
    match p.shape {
        Shape::Capsule { a, b, radius } => {
            let d2 = segment_box_distance_sq(&o.local_point(&a), &o.local_point(&b), &o.half);
            (d2.sqrt() - radius).max(0.0)
        }
        Shape::Cuboid { rot, center, half } => {
            // the block's rotation is Rz(yaw); its inverse turns the box into the block frame
            let (r12, t12) = (unyaw(o) * rot, o.local_point(&center));
            box_box_exact(&r12, &t12, &half, &o.half, &o.cuboid)
        }
    }
}

/// [`exact`] the straightforward way, for tests: two boxes by
/// [`box_box_measured`] (no overlap shortcut).
#[cfg(test)]
pub(crate) fn exact_reference(p: &Posed, o: &Block) -> f32 {
    match p.shape {
        Shape::Capsule { .. } => exact(p, o),
        Shape::Cuboid { rot, center, half } => {
            let (r12, t12) = (unyaw(o) * rot, o.local_point(&center));
            box_box_measured(&r12, &t12, &half, &o.half, &o.cuboid)
        }
    }
}

/// The exact distance between box B (half sizes `hb`, posed by `r`, `t` in
/// box A's frame) and box A (half sizes `ha`, parry shape `a`, at the
/// origin): 0 when the separating-axis test finds them overlapping
/// ([`boxes_overlap`]), else [`box_box_measured`].
pub(crate) fn box_box_exact(
    r12: &Matrix3<f32>,
    t12: &Vector3<f32>,
    hb: &Vector3<f32>,
    ha: &Vector3<f32>,
    a: &Cuboid,
) -> f32 {
    if boxes_overlap(r12, t12, hb, ha) {
        return 0.0;
    }
    box_box_measured(r12, t12, hb, ha, a)
}

/// True when box B (half sizes `hb`, posed by `r`, `t` in box A's frame) and
/// box A (half sizes `ha`, at the origin) overlap or touch: no axis of the
/// separating-axis test (the six face normals, the nine edge cross
/// products) separates them. Two boxes are disjoint exactly when one of
/// these axes separates them, so this is the test parry's closest points
/// make before they answer "intersecting" (distance 0), without its
/// normalisations: only the sign of each axis's separation matters. An axis
/// of two parallel edges has length 0 and proves nothing; its separation
/// computes as 0 and does not count.
pub(crate) fn boxes_overlap(r: &Matrix3<f32>, t: &Vector3<f32>, hb: &Vector3<f32>, ha: &Vector3<f32>) -> bool {
    let ar = r.abs();
    // along A's axes: |t_i| > ha_i + sum_j |r_ij| hb_j separates
    if (t.abs() - ha - ar * hb).max() > 0.0 {
        return false;
    }
    // along B's axes: |(r^T t)_j| > hb_j + sum_i |r_ij| ha_i separates
    if ((r.transpose() * t).abs() - hb - ar.transpose() * ha).max() > 0.0 {
        return false;
    }
    // along A_i x B_j, unnormalised
    for i in 0..3 {
        let (i1, i2) = ((i + 1) % 3, (i + 2) % 3);
        for j in 0..3 {
            let (j1, j2) = ((j + 1) % 3, (j + 2) % 3);
            let dist = (t[i2] * r[(i1, j)] - t[i1] * r[(i2, j)]).abs();
            let ra = ha[i1] * ar[(i2, j)] + ha[i2] * ar[(i1, j)];
            let rb = hb[j1] * ar[(i, j2)] + hb[j2] * ar[(i, j1)];
            if dist > ra + rb {
                return false;
            }
        }
    }
    true
}

/// The exact distance between box B (half sizes `hb`, posed by `r`, `t` in
/// box A's frame) and box A (half sizes `ha`, parry shape `a`, at the
/// origin), for any two boxes: the separating-axis bracket when it settles
/// it, else parry's closest points checked against the separation along
/// their direction, else edge by edge. (Slower than [`box_box_exact`] on
/// overlapping boxes, where parry finds the overlap after its own
/// separating-axis test; the tests' reference.)
pub(crate) fn box_box_measured(
    r12: &Matrix3<f32>,
    t12: &Vector3<f32>,
    hb: &Vector3<f32>,
    ha: &Vector3<f32>,
    a: &Cuboid,
) -> f32 {
    if let Some(d) = box_box_fast(r12, t12, hb, ha) {
        return d;
    }
    let pos12 = Pose::from_parts(glam(t12), glam_rot(r12));
    let body = Cuboid::new(glam(hb));
    let ClosestPoints::WithinMargin(p1, p2) = closest_points_cuboid_cuboid(&pos12, a, &body, f32::MAX) else {
        return 0.0;
    };
    // parry's witnesses lie on the boxes, so their distance is an upper
    // bound; the boxes' separation along their direction is a lower
    // bound. Mostly the two agree; where they do not (parry's double
    // projection is not exact in every case: seen 0.3 mm apart), the
    // distance is measured edge by edge.
    let p1 = Vector3::new(p1.x, p1.y, p1.z);
    let p2 = r12 * Vector3::new(p2.x, p2.y, p2.z) + t12;
    let gap = p2 - p1;
    let upper = gap.norm();
    if upper <= 1e-9 {
        return 0.0;
    }
    let n = gap / upper;
    let body_extent = (r12.transpose() * n).abs().dot(hb);
    let block_extent = n.abs().dot(ha);
    let lower = n.dot(t12) - body_extent - block_extent;
    if upper - lower <= BOX_BOX_TOLERANCE_M {
        lower.max(0.0)
    } else {
        box_box_by_edges(r12, t12, hb, ha)
    }
}

/// A bracket on the distance between box B (half sizes `hb`, posed by `r`,
/// `t` in box A's frame) and box A (half sizes `ha`, at the origin):
/// `(lower, upper)`. The lower bound is the largest separation along the 15
/// axes of the separating-axis test (the six face normals and the nine edge
/// cross products); the upper bound, the distance to the other box of each
/// box's point nearest the other's centre. When they meet (a face against a
/// vertex, an edge or a parallel face: the usual case near contact), the
/// lower bound is the distance.
pub(crate) fn box_box_bracket(r: &Matrix3<f32>, t: &Vector3<f32>, hb: &Vector3<f32>, ha: &Vector3<f32>) -> (f32, f32) {
    let ar = r.abs();
    // along A's axes: |t_i| - ha_i - sum_j |r_ij| hb_j
    let along_a = t.abs() - ha - ar * hb;
    // along B's axes: |(r^T t)_j| - hb_j - sum_i |r_ij| ha_i
    let tb = r.transpose() * t;
    let along_b = tb.abs() - hb - ar.transpose() * ha;
    let mut lower = along_a.max().max(along_b.max());
    let clamp = |p: &Vector3<f32>, h: &Vector3<f32>| {
        Vector3::new(p.x.clamp(-h.x, h.x), p.y.clamp(-h.y, h.y), p.z.clamp(-h.z, h.z))
    };
    let excess = |p: &Vector3<f32>, h: &Vector3<f32>| (p - clamp(p, h)).norm();
    // B's point nearest A's centre, in A's frame; A's point nearest B's centre, in B's frame
    let b_pt = r * clamp(&-tb, hb) + t;
    let a_pt_in_b = r.transpose() * (clamp(t, ha) - t);
    let upper = excess(&b_pt, ha).min(excess(&a_pt_in_b, hb));
    if upper - lower <= BOX_BOX_TOLERANCE_M {
        // a face settles it; the edge axes cannot raise the bound further
        return (lower.max(0.0), upper);
    }
    // along A_i x B_j
    for i in 0..3 {
        let (i1, i2) = ((i + 1) % 3, (i + 2) % 3);
        for j in 0..3 {
            let (j1, j2) = ((j + 1) % 3, (j + 2) % 3);
            let len2 = 1.0 - r[(i, j)] * r[(i, j)];
            if len2 <= 1e-6 {
                continue;
            }
            let dist = (t[i2] * r[(i1, j)] - t[i1] * r[(i2, j)]).abs();
            let ra = ha[i1] * ar[(i2, j)] + ha[i2] * ar[(i1, j)];
            let rb = hb[j1] * ar[(i, j2)] + hb[j2] * ar[(i, j1)];
            lower = lower.max((dist - ra - rb) / len2.sqrt());
        }
    }
    (lower.max(0.0), upper)
}

/// The distance between two boxes when [`box_box_bracket`] settles it.
pub(crate) fn box_box_fast(r: &Matrix3<f32>, t: &Vector3<f32>, hb: &Vector3<f32>, ha: &Vector3<f32>) -> Option<f32> {
    let (lower, upper) = box_box_bracket(r, t, hb, ha);
    (lower > 0.0 && upper - lower <= BOX_BOX_TOLERANCE_M).then_some(lower)
}

/// Where an upper and a lower bound on a box-box distance are within this,
/// the lower bound is taken as the distance, metres.
const BOX_BOX_TOLERANCE_M: f32 = 1e-5;

/// Corner `k` (bits x, y, z) of the box with half sizes `h`.
fn corner(k: usize, h: &Vector3<f32>) -> Vector3<f32> {
    let sign = |bit: usize| if k & bit == 0 { -1.0 } else { 1.0 };
    Vector3::new(sign(1) * h.x, sign(2) * h.y, sign(4) * h.z)
}

/// The twelve edges of a box, as pairs of corner indices.
const EDGES: [(usize, usize); 12] = [
    (0, 1),
    (2, 3),
    (4, 5),
    (6, 7),
    (0, 2),
    (1, 3),
    (4, 6),
    (5, 7),
    (0, 4),
    (1, 5),
    (2, 6),
    (3, 7),
];

/// The exact distance between box B (half sizes `hb`, posed by `r`, `t` in
/// box A's frame) and box A (half sizes `ha`, at the origin): two disjoint
/// boxes have a closest pair with a point on an edge of one of them, so it
/// is the least distance from any edge of either box to the other box.
pub(crate) fn box_box_by_edges(r: &Matrix3<f32>, t: &Vector3<f32>, hb: &Vector3<f32>, ha: &Vector3<f32>) -> f32 {
    let rt = r.transpose();
    let mut best = f32::INFINITY;
    for (i, j) in EDGES {
        let (bi, bj) = (r * corner(i, hb) + t, r * corner(j, hb) + t);
        best = best.min(segment_box_distance_sq(&bi, &bj, ha));
        let (ai, aj) = (rt * (corner(i, ha) - t), rt * (corner(j, ha) - t));
        best = best.min(segment_box_distance_sq(&ai, &aj, hb));
    }
    best.sqrt()
}

/// A lower bound on the distance between `p` and `o`, at least `fraction` of
/// the distance: the exact distance for a capsule (it is cheap); for a box,
/// the separating-axis bound when it is within `fraction` of the bracket's
/// upper end, else the exact distance. Also says whether an exact distance
/// was computed.
pub(crate) fn tight_lower_bound(p: &Posed, o: &Block, fraction: f32) -> (f32, bool) {
    match p.shape {
        Shape::Capsule { .. } => (exact(p, o), true),
        Shape::Cuboid { rot, center, half } => {
            let (r12, t12) = (unyaw(o) * rot, o.local_point(&center));
            let (lower, upper) = box_box_bracket(&r12, &t12, &half, &o.half);
            if lower >= fraction * upper || upper - lower <= BOX_BOX_TOLERANCE_M {
                (lower, false)
            } else {
                (exact(p, o), true)
            }
        }
    }
}

/// The rotation that undoes a block's yaw.
fn unyaw(o: &Block) -> Matrix3<f32> {
    let (s, c) = (o.sin_yaw, o.cos_yaw);
    Matrix3::new(c, s, 0.0, -s, c, 0.0, 0.0, 0.0, 1.0)
}

/// The distance between `p` and the table slab `t`: in closed form (the
/// height of the body's lowest point above the top face) when the body is
/// over the table, by [`exact`] when it overhangs an edge.
pub(crate) fn table_distance(p: &Posed, t: &Block) -> f32 {
    if over(p, t) {
        (p.aabb_min.z - t.aabb_max.z).max(0.0)
    } else {
        exact(p, t)
    }
}

/// True when `p`'s bounding box is within the table slab `t`'s footprint.
fn over(p: &Posed, t: &Block) -> bool {
    p.aabb_min.x >= t.aabb_min.x
        && p.aabb_max.x <= t.aabb_max.x
        && p.aabb_min.y >= t.aabb_min.y
        && p.aabb_max.y <= t.aabb_max.y
}

/// True when `p` touches or enters the table slab `t`: [`table_distance`]
/// is 0 (over the table, its lowest point at or below the top face; over
/// an edge, as the separating-axis test finds it), found without a distance.
pub(crate) fn touches_table(p: &Posed, t: &Block) -> bool {
    if over(p, t) {
        p.aabb_min.z <= t.aabb_max.z
    } else {
        aabb_gap_sq(&p.aabb_min, &p.aabb_max, &t.aabb_min, &t.aabb_max) <= 0.0 && touches(p, t)
    }
}

/// True when `p` touches or overlaps `o`: [`exact`] is 0, as its
/// separating-axis test (two boxes) or closed form (a capsule) finds it.
pub(crate) fn touches(p: &Posed, o: &Block) -> bool {
    match p.shape {
        Shape::Capsule { a, b, radius } => {
            segment_box_distance_sq(&o.local_point(&a), &o.local_point(&b), &o.half).sqrt() <= radius
        }
        Shape::Cuboid { rot, center, half } => {
            boxes_overlap(&(unyaw(o) * rot), &o.local_point(&center), &half, &o.half)
        }
    }
}

/// A lower bound on the distance to the table slab: its bounding-box gap
/// (equal to the distance when the body is over the table).
pub(crate) fn table_lower_bound(p: &Posed, t: &Block) -> f32 {
    aabb_gap(&p.aabb_min, &p.aabb_max, &t.aabb_min, &t.aabb_max)
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

    use proptest::prelude::*;

    use super::*;
    use crate::twin::body::Body;

    fn cube_at(x: f32, y: f32, yaw: f32) -> Block {
        Block::standing(Body::Cube(0), [x, y], yaw, [0.03, 0.03, 0.06])
    }

    #[test]
    fn a_capsule_above_a_cube_is_its_height_minus_radius_away() {
        let o = cube_at(0.0, 0.0, 0.4);
        let p = Posed::new(Shape::Capsule {
            a: Vector3::new(-0.1, 0.0, 0.1),
            b: Vector3::new(0.1, 0.0, 0.1),
            radius: 0.01,
        });
        assert!((exact(&p, &o) - 0.03).abs() < 1e-5, "{}", exact(&p, &o));
        assert!(lower_bound(&p, &o) <= exact(&p, &o) + 1e-6);
    }

    #[test]
    fn a_box_beside_a_cube_is_the_face_gap_away_and_overlap_is_zero() {
        let o = cube_at(0.0, 0.0, 0.0);
        let mk = |x: f32| {
            Posed::new(Shape::Cuboid {
                rot: Matrix3::identity(),
                center: Vector3::new(x, 0.0, 0.03),
                half: Vector3::new(0.01, 0.01, 0.01),
            })
        };
        assert!((exact(&mk(0.05), &o) - 0.025).abs() < 1e-5);
        assert_eq!(exact(&mk(0.02), &o), 0.0);
    }

    #[test]
    fn a_box_above_a_box_is_settled_by_the_fast_bracket() {
        let id = Matrix3::identity();
        let h = Vector3::new(0.01, 0.02, 0.03);
        // stacked with a 2 cm gap, turned a little about z: face against face
        let r = nalgebra::Rotation3::from_axis_angle(&Vector3::z_axis(), 0.3).into_inner();
        let d = box_box_fast(&r, &Vector3::new(0.003, 0.0, 0.08), &h, &h).unwrap();
        assert!((d - 0.02).abs() < 1e-6, "{d}");
        // corner against corner: no face settles it
        let t = Vector3::new(0.05, 0.06, 0.09);
        assert_eq!(box_box_fast(&id, &t, &h, &h), None);
        let e = box_box_by_edges(&id, &t, &h, &h);
        assert!(
            (e - (0.03_f32.powi(2) + 0.02_f32.powi(2) + 0.03_f32.powi(2)).sqrt()).abs() < 1e-6,
            "{e}"
        );
    }

    #[test]
    fn boxes_measured_edge_by_edge_match_the_face_gap() {
        let id = Matrix3::identity();
        let h = Vector3::new(0.01, 0.02, 0.03);
        // B beside A along x, 5 cm between centres: 3 cm face gap
        let d = box_box_by_edges(&id, &Vector3::new(0.05, 0.0, 0.0), &h, &h);
        assert!((d - 0.03).abs() < 1e-6, "{d}");
        // turned 45 degrees about z: its edge points at A
        let r = nalgebra::Rotation3::from_axis_angle(&Vector3::z_axis(), core::f32::consts::FRAC_PI_4).into_inner();
        let hb = Vector3::new(0.01, 0.01, 0.01);
        let d = box_box_by_edges(&r, &Vector3::new(0.05, 0.0, 0.0), &hb, &h);
        assert!((d - (0.04 - 0.01 * 2.0_f32.sqrt())).abs() < 1e-6, "{d}");
        assert_eq!(box_box_by_edges(&id, &Vector3::new(0.01, 0.0, 0.0), &h, &h), 0.0);
    }

    #[test]
    fn the_table_distance_is_the_lowest_point_height_over_the_table() {
        let t = Block::new(Body::Table, Vector3::new(0.0, 0.0, -0.01), 0.0, [1.2, 1.2, 0.02]);
        let p = Posed::new(Shape::Capsule {
            a: Vector3::new(0.1, 0.1, 0.05),
            b: Vector3::new(0.2, 0.1, 0.2),
            radius: 0.02,
        });
        assert!((table_distance(&p, &t) - 0.03).abs() < 1e-6);
        // beyond the edge
        let q = Posed::new(Shape::Capsule {
            a: Vector3::new(0.7, 0.0, -0.05),
            b: Vector3::new(0.7, 0.0, -0.1),
            radius: 0.02,
        });
        // closest: the table's bottom edge at (0.6, 0, -0.02)
        let want = (0.1_f32.powi(2) + 0.03_f32.powi(2)).sqrt() - 0.02;
        assert!(
            (table_distance(&q, &t) - want).abs() < 1e-5,
            "{}",
            table_distance(&q, &t)
        );
        assert!(table_lower_bound(&q, &t) <= table_distance(&q, &t) + 1e-6);
    }

    /// A brute-force reference distance from `p` to `o`, an upper bound on the
    /// true distance, and how far above the true distance it may be.
    fn reference(p: &Posed, o: &Block) -> (f32, f32) {
        match p.shape {
            Shape::Capsule { a, b, radius } => {
                let n = 400;
                let d = (0..=n)
                    .map(|i| point_block(&(a + (b - a) * (i as f32 / n as f32)), o))
                    .fold(f32::INFINITY, f32::min);
                ((d - radius).max(0.0), (b - a).norm() / n as f32 + 1e-5)
            }
            Shape::Cuboid { rot, center, half } => {
                let n = 12;
                let f = |t: usize| 2.0 * t as f32 / n as f32 - 1.0;
                let mut d = f32::INFINITY;
                for i in 0..=n {
                    for j in 0..=n {
                        for k in 0..=n {
                            let q = center + rot * Vector3::new(f(i) * half.x, f(j) * half.y, f(k) * half.z);
                            d = d.min(point_block(&q, o));
                        }
                    }
                }
                (d, 2.0 * half.norm() / n as f32 + 1e-5)
            }
        }
    }

    /// Distance from a point to a block (exact, closed form).
    fn point_block(q: &Vector3<f32>, o: &Block) -> f32 {
        let l = o.local_point(q);
        let h = o.half;
        let d = Vector3::new(
            (l.x.abs() - h.x).max(0.0),
            (l.y.abs() - h.y).max(0.0),
            (l.z.abs() - h.z).max(0.0),
        );
        d.norm()
    }

    fn shape_strategy() -> impl Strategy<Value = Posed> {
        let v = || (-0.15f32..0.15, -0.15f32..0.15, -0.05f32..0.2).prop_map(|(x, y, z)| Vector3::new(x, y, z));
        let capsule = (v(), v(), 0.005f32..0.05).prop_map(|(a, b, radius)| Posed::new(Shape::Capsule { a, b, radius }));
        let cuboid = (
            v(),
            (0.005f32..0.05, 0.005f32..0.05, 0.005f32..0.06),
            (-3.0f32..3.0, -3.0f32..3.0, -3.0f32..3.0),
        )
            .prop_map(|(center, (hx, hy, hz), (r, p, y))| {
                Posed::new(Shape::Cuboid {
                    rot: nalgebra::Rotation3::from_euler_angles(r, p, y).into_inner(),
                    center,
                    half: Vector3::new(hx, hy, hz),
                })
            });
        prop_oneof![capsule, cuboid]
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(512))]

        /// Against a brute-force reference (the closest of many sampled points
        /// of the body): the cheap bound never exceeds the exact distance, and
        /// the exact distance matches the reference within its sampling step.
        #[test]
        fn lower_bound_and_exact_distance_agree_with_sampled_points(
            p in shape_strategy(),
            (x, y, yaw) in (-0.1f32..0.1, -0.1f32..0.1, -3.2f32..3.2),
        ) {
            let o = cube_at(x, y, yaw);
            let e = exact(&p, &o);
            prop_assert!(lower_bound(&p, &o) <= e + 1e-5, "lb {} > exact {}", lower_bound(&p, &o), e);
            let (reference, tolerance) = reference(&p, &o);
            let (tight, _) = tight_lower_bound(&p, &o, 0.7);
            prop_assert!(tight <= reference + 1e-5, "tight bound {} > reference {}", tight, reference);
            prop_assert!(tight >= 0.0);
            prop_assert!(e <= reference + 1e-5, "exact {} > reference {}", e, reference);
            prop_assert!(e >= reference - tolerance, "exact {} < reference {} - {}", e, reference, tolerance);
        }

        /// The contact tests answer what the distances do: `touches` means
        /// `exact == 0`, and `touches_table` means `table_distance == 0`,
        /// over the table and over its edge; a distance of 0 without a
        /// contact is a pair within the closest points' tolerance of it.
        #[test]
        fn the_contact_tests_are_the_distances_at_zero(
            p in shape_strategy(),
            (x, y, yaw) in (-0.1f32..0.1, -0.1f32..0.1, -3.2f32..3.2),
            (tx, ty, tz) in (-0.8f32..0.8, -0.8f32..0.8, -0.15f32..0.1),
        ) {
            let o = cube_at(x, y, yaw);
            let table = Block::new(Body::Table, Vector3::new(tx, ty, tz - 0.01), 0.0, [1.2, 1.2, 0.02]);
            for (touching, d, block) in [(touches(&p, &o), exact(&p, &o), &o), (touches_table(&p, &table), table_distance(&p, &table), &table)] {
                if touching {
                    prop_assert_eq!(d, 0.0);
                } else if d == 0.0 {
                    let (sampled, step) = reference(&p, block);
                    prop_assert!(sampled <= step + 1e-4, "distance 0, no contact, sampled {}", sampled);
                }
            }
        }
    }
}
