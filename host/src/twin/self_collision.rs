//! Self-collision: the arm's links against each other, and the gripper and
//! the held cube against the links.
//!
//! Pairs counted: two links that are not neighbours in the chain (`Link_i`
//! and `Link_j` with `|i - j| >= 2`); the palm, each finger and the held cube
//! against `Link_0` ..= `Link_4`. Left out: neighbours (they meet at their
//! joint, where their boxes, larger than the real links, overlap); the
//! gripper and the held cube against `Link_5` and `Link_6` and each other
//! (the flange carries them rigidly, and `Link_5` ends at the flange); and
//! `Link_2` against `Link_0`: the real upper arm is round about joint 2 and
//! never comes within the margin of the base's box whatever joints 1 and 2
//! do (a test in `host/tests/it/link_hulls.rs` sweeps them), while its box's
//! corners near joint 2 would sweep into it as the shoulder turns.
//!
//! Clearance of a pair = distance between the bare shapes minus the larger of
//! the two bodies' margins (once per pair, not once per body).

use nalgebra::{Matrix3, Vector3};
use parry3d::shape::Cuboid;

use super::bodies::{BodySet, FLANGE_LINK, MAX_BODIES, MovingBody, Posed, Shape};
use super::body::Body;
use super::distance::{aabb_gap, aabb_gap_sq, box_box_exact, boxes_overlap, glam};

/// The highest link the gripper and the held cube are checked against.
const GRIPPER_CHECKED_UP_TO_LINK: u8 = 4;

/// Link pairs (lower, upper) that cannot meet on the real robot although
/// their boxes can (see the module docs).
pub const NEVER_MEET: [(u8, u8); 1] = [(0, 2)];

/// Whether the pair `a`, `b` is checked against each other.
pub(crate) fn counted(a: &MovingBody, b: &MovingBody) -> bool {
    match (a.body, b.body) {
        (Body::Link(i), Body::Link(j)) => i.abs_diff(j) >= 2 && !NEVER_MEET.contains(&(i.min(j), i.max(j))),
        (Body::Link(k), _) => b.link == FLANGE_LINK && k <= GRIPPER_CHECKED_UP_TO_LINK,
        (_, Body::Link(k)) => a.link == FLANGE_LINK && k <= GRIPPER_CHECKED_UP_TO_LINK,
        _ => false,
    }
}

/// The margin of a counted pair: the larger of the two bodies' margins.
pub(crate) fn pair_margin(a: &MovingBody, b: &MovingBody) -> f32 {
    a.margin_m.max(b.margin_m)
}

/// The two links of a pair, lower first: only the joints between them move
/// one body relative to the other.
pub(crate) fn links_of(a: &MovingBody, b: &MovingBody) -> (u8, u8) {
    (a.link.min(b.link), a.link.max(b.link))
}

/// Every counted pair of `set`, as indices into it; at most `MAX_BODIES`
/// choose 2.
pub(crate) fn pairs(set: &BodySet) -> impl Iterator<Item = (usize, usize)> + '_ {
    let bodies = set.as_slice();
    (0..bodies.len()).flat_map(move |i| {
        (i + 1..bodies.len())
            .filter(move |&j| counted(&bodies[i], &bodies[j]))
            .map(move |j| (i, j))
    })
}

/// Most counted pairs of one body set.
const MAX_PAIRS: usize = MAX_BODIES * (MAX_BODIES - 1) / 2;

/// The counted pairs of a body set, in the order of [`pairs`], listed once
/// per twin: which pairs count depends only on which bodies the set has,
/// and a set holds the same bodies in the same order for every state with
/// (or every state without) a held cube.
#[derive(Clone, Copy, Debug)]
pub(crate) struct PairList {
    /// The length of the body sets the list is for.
    bodies: usize,
    items: [(u8, u8); MAX_PAIRS],
    len: usize,
}

impl PairList {
    /// The counted pairs of `set`.
    pub(crate) fn of(set: &BodySet) -> Self {
        let mut list = Self {
            bodies: set.as_slice().len(),
            items: [(0, 0); MAX_PAIRS],
            len: 0,
        };
        for (i, j) in pairs(set) {
            if let Some(slot) = list.items.get_mut(list.len) {
                // indices below MAX_BODIES fit in a u8
                *slot = (i as u8, j as u8);
                list.len += 1;
            }
        }
        list
    }

    /// True when the list is for sets with the bodies of `set`.
    pub(crate) fn fits(&self, set: &BodySet) -> bool {
        self.bodies == set.as_slice().len()
    }

    /// The pairs.
    pub(crate) fn as_slice(&self) -> &[(u8, u8)] {
        &self.items[..self.len]
    }
}

/// The least clearance any pair of `set` can have: minus the largest margin
/// of any body (distances are never below 0, and a pair's margin is one of
/// its bodies' margins). Once a query's best clearance is at or below this,
/// no pair left can beat it.
pub(crate) fn clearance_floor(set: &BodySet) -> f32 {
    let mut m = 0.0_f32;
    for b in set.as_slice() {
        m = m.max(b.margin_m).max(b.table_margin_m.unwrap_or(0.0));
    }
    -m
}

/// A box standing for `shape`: the box itself, or a capsule's axis-aligned
/// bounding box (it contains the capsule, so distances to it err low).
fn as_box(p: &Posed) -> (Matrix3<f32>, Vector3<f32>, Vector3<f32>) {
    match p.shape {
        Shape::Cuboid { rot, center, half } => (rot, center, half),
        Shape::Capsule { .. } => (
            Matrix3::identity(),
            (p.aabb_min + p.aabb_max) * 0.5,
            (p.aabb_max - p.aabb_min) * 0.5,
        ),
    }
}

/// A cheap lower bound on the distance between two posed bodies: the larger
/// of their bounding boxes' gap and their bounding spheres' gap (a box's
/// sphere about its centre, a capsule's about its bounding box's centre).
pub(crate) fn lower_bound(a: &Posed, b: &Posed) -> f32 {
    let boxes = aabb_gap(&a.aabb_min, &a.aabb_max, &b.aabb_min, &b.aabb_max);
    let spheres = (a.sphere_center - b.sphere_center).norm() - a.sphere_radius - b.sphere_radius;
    boxes.max(spheres)
}

/// True when [`lower_bound`]`(a, b) >= limit`, without its square roots:
/// the spheres first (the cheaper test, and the one that rules out most
/// pairs of the arm), then the bounding boxes.
fn bound_reaches(a: &Posed, b: &Posed, limit: f32) -> bool {
    if limit <= 0.0 {
        return true;
    }
    let reach = limit + a.sphere_radius + b.sphere_radius;
    if (a.sphere_center - b.sphere_center).norm_squared() >= reach * reach {
        return true;
    }
    aabb_gap_sq(&a.aabb_min, &a.aabb_max, &b.aabb_min, &b.aabb_max) >= limit * limit
}

/// Two posed bodies as boxes (see [`as_box`]) in `a`'s box frame: `b`'s
/// rotation and centre there, then `b`'s and `a`'s half sizes.
fn in_a_frame(a: &Posed, b: &Posed) -> (Matrix3<f32>, Vector3<f32>, Vector3<f32>, Vector3<f32>) {
    let (ra, ca, ha) = as_box(a);
    let (rb, cb, hb) = as_box(b);
    let rt = ra.transpose();
    (rt * rb, rt * (cb - ca), hb, ha)
}

/// The distance between two posed bodies (0 when they touch or overlap).
pub(crate) fn distance(a: &Posed, b: &Posed) -> f32 {
    let (r12, t12, hb, ha) = in_a_frame(a, b);
    box_box_exact(&r12, &t12, &hb, &ha, &Cuboid::new(glam(&ha)))
}

/// The least clearance over the counted pairs of `set` (posed as `posed`;
/// `pairs`, the list for sets like `set`) that may be below `cutoff`, and
/// its pair; with `first_hit`, returns at the first pair at or below 0.
/// `cutoff` when every pair has more. Pairs are measured in list order and a
/// pair replaces the best only when strictly below it, so of pairs with the
/// same clearance the first one is reported; the loop stops once the best
/// is at `floor` (see [`clearance_floor`]), which no later pair can beat.
/// (The twin's query looks for a pair at the floor first, by
/// [`first_overlap`].)
pub(crate) fn least_clearance(
    set: &BodySet,
    pairs: &PairList,
    posed: &[Posed],
    cutoff: f32,
    floor: f32,
    first_hit: bool,
) -> (f32, Option<(Body, Body)>) {
    let bodies = set.as_slice();
    let mut best = cutoff;
    let mut pair = None;
    if best <= floor {
        return (best, pair);
    }
    debug_assert!(pairs.fits(set), "pair list for another body set");
    for &(i, j) in pairs.as_slice() {
        let (i, j) = (usize::from(i), usize::from(j));
        let (a, b) = (&bodies[i], &bodies[j]);
        let m = pair_margin(a, b);
        let (pa, pb) = (&posed[i], &posed[j]);
        // lower_bound - m >= best: the pair cannot beat the best
        if bound_reaches(pa, pb, best + m) {
            continue;
        }
        let c = distance(pa, pb) - m;
        if c < best {
            best = c;
            pair = Some(ordered(a.body, b.body));
            if (first_hit && c <= 0.0) || best <= floor {
                return (best, pair);
            }
        }
    }
    (best, pair)
}

/// The first pair of `pairs` in list order whose bodies overlap (as
/// [`distance`] finds it: 0 by the separating-axis test) and whose
/// clearance there, minus its margin, is at `floor` and below `best` (with
/// `first_hit`: whose margin is any), with that clearance. The
/// separating-axis test finds an overlapping pair without a distance.
pub(crate) fn first_overlap(
    set: &BodySet,
    pairs: &PairList,
    posed: &[Posed],
    best: f32,
    floor: f32,
    first_hit: bool,
) -> Option<(f32, Option<(Body, Body)>)> {
    let bodies = set.as_slice();
    for &(i, j) in pairs.as_slice() {
        let (i, j) = (usize::from(i), usize::from(j));
        let (a, b) = (&bodies[i], &bodies[j]);
        // an overlapping pair's distance is 0, its clearance minus its margin
        let c = -pair_margin(a, b);
        if !(c < best && (first_hit || c <= floor)) {
            continue;
        }
        let (pa, pb) = (&posed[i], &posed[j]);
        let reach = pa.sphere_radius + pb.sphere_radius;
        if (pa.sphere_center - pb.sphere_center).norm_squared() > reach * reach
            || aabb_gap_sq(&pa.aabb_min, &pa.aabb_max, &pb.aabb_min, &pb.aabb_max) > 0.0
        {
            continue;
        }
        if overlap(pa, pb) {
            return Some((c, Some(ordered(a.body, b.body))));
        }
    }
    None
}

/// True when two posed bodies (a capsule as its bounding box, as in
/// [`distance`]) overlap or touch: [`distance`] is 0.
fn overlap(a: &Posed, b: &Posed) -> bool {
    let (r12, t12, hb, ha) = in_a_frame(a, b);
    boxes_overlap(&r12, &t12, &hb, &ha)
}

/// [`least_clearance`] the straightforward way, for tests: every counted
/// pair in [`pairs`] order, its distance measured without the overlap
/// shortcut, no bounds, no early stop.
#[cfg(test)]
pub(crate) fn least_clearance_reference(set: &BodySet, posed: &[Posed], cutoff: f32) -> (f32, Option<(Body, Body)>) {
    let bodies = set.as_slice();
    let mut best = cutoff;
    let mut pair = None;
    for (i, j) in pairs(set) {
        let (a, b) = (&bodies[i], &bodies[j]);
        let c = distance_reference(&posed[i], &posed[j]) - pair_margin(a, b);
        if c < best {
            best = c;
            pair = Some(ordered(a.body, b.body));
        }
    }
    (best, pair)
}

/// [`distance`] by [`super::distance::box_box_measured`] (no overlap
/// shortcut), for tests.
#[cfg(test)]
pub(crate) fn distance_reference(a: &Posed, b: &Posed) -> f32 {
    let (r12, t12, hb, ha) = in_a_frame(a, b);
    super::distance::box_box_measured(&r12, &t12, &hb, &ha, &Cuboid::new(glam(&ha)))
}

/// A pair as reports print it: the body farther along the chain first.
pub(crate) fn ordered(a: Body, b: Body) -> (Body, Body) {
    match (a, b) {
        (Body::Link(i), Body::Link(j)) => {
            if i < j {
                (b, a)
            } else {
                (a, b)
            }
        }
        (Body::Link(_), _) => (b, a),
        _ => (a, b),
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used)]

    use proptest::prelude::*;

    use super::*;

    fn posed_box(rot: Matrix3<f32>, center: Vector3<f32>, half: Vector3<f32>) -> Posed {
        Posed::new(Shape::Cuboid { rot, center, half })
    }

    fn link(k: u8) -> MovingBody {
        MovingBody::link_box(k, &twinarm_shared::JAKA_ZU3.link_boxes[usize::from(k)], 0.005)
    }

    #[test]
    fn neighbours_are_left_out_and_the_gripper_meets_links_0_to_4() {
        assert!(!counted(&link(2), &link(3)));
        assert!(counted(&link(2), &link(4)));
        assert!(!counted(&link(2), &link(0)) && counted(&link(3), &link(0)));
        assert!(counted(&link(6), &link(0)));
        let palm = MovingBody::palm(&twinarm_shared::PAPER_CELL.gripper, 0.002);
        assert!(counted(&palm, &link(4)) && counted(&link(0), &palm));
        assert!(!counted(&palm, &link(5)) && !counted(&palm, &link(6)));
        assert!(!counted(&palm, &palm));
        assert_eq!(pair_margin(&palm, &link(3)), 0.005);
    }

    #[test]
    fn two_boxes_side_by_side_are_their_face_gap_apart() {
        let a = posed_box(Matrix3::identity(), Vector3::zeros(), Vector3::new(0.1, 0.1, 0.1));
        let b = posed_box(
            Matrix3::identity(),
            Vector3::new(0.3, 0.0, 0.0),
            Vector3::new(0.05, 0.1, 0.1),
        );
        assert!((distance(&a, &b) - 0.15).abs() < 1e-6);
        assert!(lower_bound(&a, &b) <= distance(&a, &b) + 1e-6);
        let c = posed_box(
            Matrix3::identity(),
            Vector3::new(0.12, 0.0, 0.0),
            Vector3::new(0.05, 0.1, 0.1),
        );
        assert_eq!(distance(&a, &c), 0.0);
    }

    #[test]
    fn links_report_the_farther_one_first() {
        assert_eq!(ordered(Body::Link(0), Body::Link(4)), (Body::Link(4), Body::Link(0)));
        assert_eq!(ordered(Body::Link(4), Body::Link(2)), (Body::Link(4), Body::Link(2)));
        assert_eq!(ordered(Body::Link(2), Body::Palm), (Body::Palm, Body::Link(2)));
        assert_eq!(
            ordered(Body::HeldCube(1), Body::Link(2)),
            (Body::HeldCube(1), Body::Link(2))
        );
    }

    /// The least distance between points sampled on two boxes' surfaces: an
    /// upper bound on their distance.
    fn sampled(a: &Posed, b: &Posed) -> f32 {
        let points = |p: &Posed| {
            let (r, c, h) = as_box(p);
            let mut out = Vec::new();
            let n = 8;
            for i in 0..=n {
                for j in 0..=n {
                    let (u, v) = (2.0 * i as f32 / n as f32 - 1.0, 2.0 * j as f32 / n as f32 - 1.0);
                    for face in 0..6 {
                        let s = if face % 2 == 0 { 1.0 } else { -1.0 };
                        let local = match face / 2 {
                            0 => Vector3::new(s, u, v),
                            1 => Vector3::new(u, s, v),
                            _ => Vector3::new(u, v, s),
                        };
                        out.push(c + r * local.component_mul(&h));
                    }
                }
            }
            out
        };
        let (pa, pb) = (points(a), points(b));
        pa.iter()
            .flat_map(|x| pb.iter().map(move |y| (x - y).norm()))
            .fold(f32::INFINITY, f32::min)
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(200))]
        #[test]
        fn the_distance_is_bracketed_by_the_bound_and_sampled_points(
            ax in -3.0f32..3.0, ay in -3.0f32..3.0, az in -3.0f32..3.0,
            tx in -0.3f32..0.3, ty in -0.3f32..0.3, tz in -0.3f32..0.3,
            h1 in 0.01f32..0.1, h2 in 0.01f32..0.1, h3 in 0.01f32..0.1,
        ) {
            let rot = nalgebra::Rotation3::from_euler_angles(ax, ay, az).into_inner();
            let a = posed_box(Matrix3::identity(), Vector3::zeros(), Vector3::new(0.05, 0.08, 0.03));
            let b = posed_box(rot, Vector3::new(tx, ty, tz), Vector3::new(h1, h2, h3));
            let d = distance(&a, &b);
            let lb = lower_bound(&a, &b);
            prop_assert!(lb <= d + 1e-5, "bound {lb} above distance {d}");
            let s = sampled(&a, &b);
            prop_assert!(d <= s + 1e-5, "distance {d} above a sampled pair {s}");
            if d > 0.0 {
                // the samples are 1/8 of a box side apart: their least distance is near
                prop_assert!(s - d <= 0.05, "distance {d}, samples {s}");
            }
            // the overlap test is the distance at 0 (or a pair within the
            // closest points' tolerance of touching, as near as the samples show)
            if overlap(&a, &b) {
                prop_assert_eq!(d, 0.0);
            } else if d == 0.0 {
                prop_assert!(s <= 0.05, "distance 0, no overlap, samples {s}");
            }
        }
    }
}
