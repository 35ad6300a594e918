//! The following error of an execution's samples.

use twinarm_shared::JointVector;

use crate::record::ExecutedSample;

/// The largest distance of a measured joint from its setpoint. A step's
/// measurement is the status stream's latest before it (the stream runs at
/// the servo period on its own clock), so it shows the robot after one of the
/// two setpoints before: the nearer of the two is its setpoint.
pub(super) fn following_error_rad(samples: &[ExecutedSample]) -> f32 {
    samples
        .windows(3)
        .map(|w| {
            let q = JointVector::from_rad(w[2].measured);
            let a = max_diff(&q, &JointVector::from_rad(w[1].setpoint));
            let b = max_diff(&q, &JointVector::from_rad(w[0].setpoint));
            a.min(b)
        })
        .fold(0.0, f32::max)
}

pub(super) fn max_diff(a: &JointVector, b: &JointVector) -> f32 {
    a.rad
        .iter()
        .zip(b.rad.iter())
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f32::max)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample(setpoint: f32, measured: f32) -> ExecutedSample {
        ExecutedSample {
            t_s: 0.0,
            setpoint: [setpoint; 6],
            measured: [measured; 6],
        }
    }

    #[test]
    fn a_measurement_one_or_two_steps_behind_its_setpoint_is_no_error_and_a_real_lag_is() {
        // the robot is where the setpoint two steps before sent it
        let behind: Vec<ExecutedSample> = (0..10)
            .map(|k| sample(k as f32 * 0.01, (k as f32 - 2.0).max(0.0) * 0.01))
            .collect();
        assert!(following_error_rad(&behind) < 1e-6);
        // five steps behind: 0.03 rad from the nearer of the two
        let late: Vec<ExecutedSample> = (0..10)
            .map(|k| sample(k as f32 * 0.01, (k as f32 - 5.0).max(0.0) * 0.01))
            .collect();
        assert!(
            (following_error_rad(&late) - 0.03).abs() < 1e-5,
            "{}",
            following_error_rad(&late)
        );
    }
}
