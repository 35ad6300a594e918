//! A task's joint-space route for the scripted teacher: the IK plan's
//! vertices, interpolated so no joint moves more than one action step
//! between neighbours, and the sign-step rule that follows it.
//!
//! The teacher may use this privileged route (the policy never sees it):
//! it finds the route point nearest the arm, aims at the first point after
//! it that lies beyond the dead band, and steps every joint one degree
//! towards it ([`sign_step`]).

use twinarm_shared::{JOINT_COUNT, JOINT_STEP_RAD, JointVector};

/// A joint is "there" when within this of its target: half an action step, radians.
pub const DEAD_BAND_RAD: f32 = 0.5 * JOINT_STEP_RAD;

/// Dense joint-space route points, in order.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Route {
    points: Vec<JointVector>,
}

/// The largest joint difference between `a` and `b`, radians.
pub fn max_abs_diff_rad(a: &JointVector, b: &JointVector) -> f32 {
    a.rad
        .iter()
        .zip(b.rad.iter())
        .fold(0.0f32, |m, (x, y)| m.max((x - y).abs()))
}

impl Route {
    /// The polyline through `vertices` (joint-space straight lines between
    /// them, as the plan moves), sampled so no joint moves more than one
    /// action step between neighbouring points; repeated vertices are dropped.
    pub fn through(vertices: &[JointVector]) -> Self {
        let mut points: Vec<JointVector> = Vec::new();
        for v in vertices {
            let Some(last) = points.last().copied() else {
                points.push(*v);
                continue;
            };
            let d = max_abs_diff_rad(&last, v);
            if d <= 1e-6 {
                continue;
            }
            let n = (d / JOINT_STEP_RAD).ceil().max(1.0) as usize;
            for k in 1..=n {
                let u = k as f32 / n as f32;
                let mut p = last;
                for (x, (a, b)) in p.rad.iter_mut().zip(last.rad.iter().zip(v.rad.iter())) {
                    *x = a + (b - a) * u;
                }
                points.push(p);
            }
        }
        Self { points }
    }

    /// The points.
    pub fn points(&self) -> &[JointVector] {
        &self.points
    }

    /// The index of the point nearest `q` (largest joint difference; the
    /// later point on a tie) and that difference, radians; `None` when empty.
    pub fn nearest(&self, q: &JointVector) -> Option<(usize, f32)> {
        let mut best: Option<(usize, f32)> = None;
        for (i, p) in self.points.iter().enumerate() {
            let d = max_abs_diff_rad(p, q);
            if best.is_none_or(|(_, b)| d <= b) {
                best = Some((i, d));
            }
        }
        best
    }

    /// Where the teacher aims from `q`: the first point after the nearest
    /// one that some joint of `q` is more than [`DEAD_BAND_RAD`] away from,
    /// then `lookahead` points further (a steadier heading: the same joints
    /// keep moving), or the last point; with whether it is the last.
    pub fn aim(&self, q: &JointVector, lookahead: usize) -> Option<(JointVector, bool)> {
        let (i, _) = self.nearest(q)?;
        let last = self.points.len() - 1;
        let j = (i + 1..=last)
            .find(|&j| max_abs_diff_rad(&self.points[j], q) > DEAD_BAND_RAD)
            .unwrap_or(last);
        let j = (j + lookahead).min(last);
        Some((self.points[j], j == last))
    }
}

/// Action choices (0: -1 degree, 1: stay, 2: +1 degree) moving every joint
/// of `q` one step towards `target`, a joint within [`DEAD_BAND_RAD`] staying.
pub fn sign_step(q: &JointVector, target: &JointVector) -> [u8; JOINT_COUNT] {
    let mut a = [1u8; JOINT_COUNT];
    for (v, (x, t)) in a.iter_mut().zip(q.rad.iter().zip(target.rad.iter())) {
        let d = t - x;
        *v = if d > DEAD_BAND_RAD {
            2
        } else if d < -DEAD_BAND_RAD {
            0
        } else {
            1
        };
    }
    a
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

    use super::*;

    fn deg(v: [f32; 6]) -> JointVector {
        JointVector::from_rad(v.map(f32::to_radians))
    }

    #[test]
    fn a_route_is_sampled_at_most_one_step_apart_through_its_vertices() {
        let r = Route::through(&[deg([0.0; 6]), deg([0.0; 6]), deg([10.0, -3.0, 0.0, 0.0, 0.0, 0.0])]);
        // 10 degrees of joint 1: 10 segments, 11 points, the repeat dropped
        assert_eq!(r.points().len(), 11);
        for w in r.points().windows(2) {
            assert!(max_abs_diff_rad(&w[0], &w[1]) <= JOINT_STEP_RAD + 1e-6);
        }
        assert_eq!(*r.points().last().unwrap(), deg([10.0, -3.0, 0.0, 0.0, 0.0, 0.0]));
        // by hand: point 5 is half way
        assert!((r.points()[5].rad[1] - (-1.5f32).to_radians()).abs() < 1e-6);
    }

    #[test]
    fn the_aim_is_the_first_point_past_the_dead_band_after_the_nearest() {
        let r = Route::through(&[deg([0.0; 6]), deg([5.0, 0.0, 0.0, 0.0, 0.0, 0.0])]);
        // at 2.2 degrees: nearest is point 2, point 3 is 0.8 degrees away
        let (aim, last) = r.aim(&deg([2.2, 0.0, 0.0, 0.0, 0.0, 0.0]), 0).unwrap();
        assert_eq!(aim, r.points()[3]);
        assert!(!last);
        // at 2.8: nearest is point 3 (0.2 away), point 4 is 1.2 away
        let (aim, _) = r.aim(&deg([2.8, 0.0, 0.0, 0.0, 0.0, 0.0]), 0).unwrap();
        assert_eq!(aim, r.points()[4]);
        // at the end the aim is the last point
        let (aim, last) = r.aim(&deg([5.1, 0.0, 0.0, 0.0, 0.0, 0.0]), 0).unwrap();
        assert_eq!(aim, r.points()[5]);
        assert!(last);
        // a lookahead aims further along, never past the end
        assert_eq!(r.aim(&deg([2.2, 0.0, 0.0, 0.0, 0.0, 0.0]), 1).unwrap().0, r.points()[4]);
        assert_eq!(
            r.aim(&deg([2.2, 0.0, 0.0, 0.0, 0.0, 0.0]), 9).unwrap(),
            (r.points()[5], true)
        );
        assert!(Route::default().aim(&deg([0.0; 6]), 0).is_none());
    }

    #[test]
    fn sign_step_moves_each_joint_towards_the_target_outside_the_dead_band() {
        let q = deg([0.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
        let t = deg([3.0, -3.0, 0.4, -0.4, 0.6, -0.6]);
        assert_eq!(sign_step(&q, &t), [2, 0, 1, 1, 2, 0]);
        assert_eq!(sign_step(&q, &q), [1; 6]);
    }
}
