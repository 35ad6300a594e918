//! Command-line values checked where they enter: comma-separated number
//! lists, finite numbers, joint vectors within the model's limits.

use twinarm_shared::{JOINT_COUNT, JointVector, RobotModel};

/// A refused command-line value: the argument and what is wrong with it.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("{arg}: {message}")]
pub(crate) struct InputError {
    /// The argument, e.g. `--joints`.
    pub(crate) arg: &'static str,
    /// What is wrong, one line.
    pub(crate) message: String,
}

impl InputError {
    pub(crate) fn new(arg: &'static str, message: impl Into<String>) -> Self {
        Self {
            arg,
            message: message.into(),
        }
    }
}

/// Parses one finite number.
pub(crate) fn finite(arg: &'static str, text: &str) -> Result<f32, InputError> {
    let t = text.trim();
    let v: f32 = t
        .parse()
        .map_err(|_| InputError::new(arg, format!("`{t}` is not a number")))?;
    if !v.is_finite() {
        return Err(InputError::new(arg, format!("`{t}` is not a finite number")));
    }
    Ok(v)
}

/// Parses exactly `N` comma-separated finite numbers; `what` names them in
/// errors (e.g. "q1,...,q6 in radians").
pub(crate) fn finite_list<const N: usize>(arg: &'static str, text: &str, what: &str) -> Result<[f32; N], InputError> {
    let parts: Vec<&str> = text.split(',').collect();
    if parts.len() != N {
        return Err(InputError::new(
            arg,
            format!(
                "expected {N} comma-separated values ({what}), got {} in `{text}`",
                parts.len()
            ),
        ));
    }
    let mut out = [0.0; N];
    for (i, (slot, part)) in out.iter_mut().zip(parts).enumerate() {
        *slot = finite(arg, part).map_err(|e| InputError::new(arg, format!("value {}: {}", i + 1, e.message)))?;
    }
    Ok(out)
}

/// Parses six joint angles (radians) and checks them against `model`'s limits.
pub(crate) fn joints(arg: &'static str, text: &str, model: &RobotModel) -> Result<JointVector, InputError> {
    let q = JointVector::from_rad(finite_list::<JOINT_COUNT>(arg, text, "q1,...,q6 in radians")?);
    within_limits(arg, &q, model)?;
    Ok(q)
}

/// Checks every joint of `q` against `model`'s limits, naming the first one outside.
pub(crate) fn within_limits(arg: &'static str, q: &JointVector, model: &RobotModel) -> Result<(), InputError> {
    for (i, (v, j)) in q.rad.iter().zip(model.joints.iter()).enumerate() {
        if !(j.lower_rad..=j.upper_rad).contains(v) {
            return Err(InputError::new(
                arg,
                format!(
                    "q{n} = {v} rad is outside the limits of joint_{n}, [{}, {}] rad",
                    j.lower_rad,
                    j.upper_rad,
                    n = i + 1
                ),
            ));
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used)]

    use super::*;
    use twinarm_shared::JAKA_ZU3;

    #[test]
    fn six_joints_parse_with_spaces_and_signs() {
        let q = joints("--joints", "0, -1.2,3e-1,0,0,+0.5", &JAKA_ZU3).unwrap();
        assert_eq!(q.rad, [0.0, -1.2, 0.3, 0.0, 0.0, 0.5]);
    }

    #[test]
    fn wrong_count_says_how_many_are_expected() {
        let e = joints("--joints", "1,2", &JAKA_ZU3).unwrap_err().to_string();
        assert!(e.starts_with("--joints: expected 6 comma-separated values"), "{e}");
        assert!(e.contains("got 2"), "{e}");
    }

    #[test]
    fn nan_infinity_and_words_are_refused() {
        for (bad, says) in [
            ("nan", "not a finite"),
            ("inf", "not a finite"),
            ("1e39", "not a finite"),
            ("x", "not a number"),
        ] {
            let e = joints("--joints", &format!("0,0,{bad},0,0,0"), &JAKA_ZU3)
                .unwrap_err()
                .to_string();
            assert!(e.contains("value 3") && e.contains(says), "{bad}: {e}");
        }
        assert!(joints("--joints", "0,0,0,0,0,", &JAKA_ZU3).is_err());
    }

    #[test]
    fn joint_outside_its_limits_is_named() {
        let e = joints("--seed", "0,0,3.1,0,0,0", &JAKA_ZU3).unwrap_err().to_string();
        assert!(e.contains("q3 = 3.1 rad") && e.contains("joint_3"), "{e}");
    }
}
