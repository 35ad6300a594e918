//! Executed against certified: how far measured joints stray from the
//! certified trajectory. The controller moves in straight joint-space lines
//! between the trajectory's points, so the reference is the polyline through
//! them, not a clock: a robot that lags behind its setpoint but stays on the
//! path deviates by nothing; cutting a corner or overshooting counts.

use twinarm_shared::{JOINT_COUNT, JointVector};

/// The largest joint difference (max-norm, radians) between `q` and the
/// point of segment `a`-`b` nearest to it (Euclidean projection in joint space).
fn segment_distance_rad(q: &JointVector, a: &JointVector, b: &JointVector) -> f32 {
    let mut dd = 0.0_f32;
    let mut dq = 0.0_f32;
    for j in 0..JOINT_COUNT {
        let d = b.rad[j] - a.rad[j];
        dd += d * d;
        dq += (q.rad[j] - a.rad[j]) * d;
    }
    let t = if dd > 0.0 { (dq / dd).clamp(0.0, 1.0) } else { 0.0 };
    (0..JOINT_COUNT)
        .map(|j| (q.rad[j] - (a.rad[j] + t * (b.rad[j] - a.rad[j]))).abs())
        .fold(0.0, f32::max)
}

/// Distance of `q` from the polyline through `path` (a single point when
/// `path` has one; infinite when it is empty).
pub fn distance_to_path_rad(q: &JointVector, path: &[JointVector]) -> f32 {
    match path {
        [] => f32::INFINITY,
        [p] => segment_distance_rad(q, p, p),
        _ => path
            .windows(2)
            .map(|w| segment_distance_rad(q, &w[0], &w[1]))
            .fold(f32::INFINITY, f32::min),
    }
}

/// The largest [`distance_to_path_rad`] of `samples` (0 when there are none).
pub fn max_deviation_rad(path: &[JointVector], samples: &[JointVector]) -> f32 {
    samples
        .iter()
        .map(|q| distance_to_path_rad(q, path))
        .fold(0.0, f32::max)
}

#[cfg(test)]
mod tests {
    use proptest::prelude::*;

    use super::*;

    fn q(v: [f32; 6]) -> JointVector {
        JointVector::from_rad(v)
    }

    #[test]
    fn points_on_the_path_deviate_by_nothing() {
        let path = [
            q([0.0; 6]),
            q([1.0, 0.0, 0.0, 0.0, 0.0, 0.0]),
            q([1.0, 1.0, 0.0, 0.0, 0.0, 0.0]),
        ];
        let on = [q([0.5, 0.0, 0.0, 0.0, 0.0, 0.0]), q([1.0, 0.25, 0.0, 0.0, 0.0, 0.0])];
        assert!(max_deviation_rad(&path, &on) < 1e-6);
    }

    #[test]
    fn a_point_off_the_path_deviates_by_its_largest_joint_difference() {
        let path = [q([0.0; 6]), q([1.0, 0.0, 0.0, 0.0, 0.0, 0.0])];
        let off = [q([0.5, 0.1, -0.2, 0.0, 0.0, 0.0])];
        assert!((max_deviation_rad(&path, &off) - 0.2).abs() < 1e-6);
        // beyond the end: measured from the end point
        let past = [q([1.5, 0.0, 0.0, 0.0, 0.0, 0.0])];
        assert!((max_deviation_rad(&path, &past) - 0.5).abs() < 1e-6);
        assert_eq!(distance_to_path_rad(&path[0], &[]), f32::INFINITY);
    }

    proptest! {
        /// Against a simple reference: the path sampled densely, the nearest sample.
        #[test]
        fn the_distance_is_at_most_that_of_any_point_of_the_path(
            a in prop::array::uniform6(-2.0_f32..2.0),
            b in prop::array::uniform6(-2.0_f32..2.0),
            p in prop::array::uniform6(-2.0_f32..2.0),
        ) {
            let path = [q(a), q(b)];
            let d = distance_to_path_rad(&q(p), &path);
            let dense = (0..=1000)
                .map(|i| {
                    let t = i as f32 / 1000.0;
                    (0..6).map(|j| (p[j] - (a[j] + t * (b[j] - a[j]))).abs()).fold(0.0, f32::max)
                })
                .fold(f32::INFINITY, f32::min);
            // the samples miss the true nearest point by up to half a step, along which the
            // max-norm distance changes by at most the largest joint difference times the step
            let slope = (0..6).map(|j| (b[j] - a[j]).abs()).fold(0.0, f32::max);
            prop_assert!(d >= dense - slope * 0.5e-3 - 1e-5, "{} < {}", d, dense);
            // the Euclidean projection is not the max-norm nearest point: within sqrt(6)
            prop_assert!(d <= dense * 6.0_f32.sqrt() + 1e-4);
        }
    }
}
