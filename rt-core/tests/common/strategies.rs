//! Proptest strategies shared by the kinematics tests.
#![allow(dead_code, unreachable_pub)]

use proptest::prelude::*;
use twinarm_shared::JAKA_ZU3;

/// Joint vectors drawn uniformly within the JAKA Zu3's limits.
pub fn joints_within_limits() -> impl Strategy<Value = [f32; 6]> {
    let j = JAKA_ZU3.joints;
    (
        j[0].lower_rad..j[0].upper_rad,
        j[1].lower_rad..j[1].upper_rad,
        j[2].lower_rad..j[2].upper_rad,
        j[3].lower_rad..j[3].upper_rad,
        j[4].lower_rad..j[4].upper_rad,
        j[5].lower_rad..j[5].upper_rad,
    )
        .prop_map(|(a, b, c, d, e, f)| [a, b, c, d, e, f])
}
