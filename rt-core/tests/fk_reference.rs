//! FK against an independent f64 implementation of the URDF chain: 4x4
//! homogeneous matrices, rpy expanded by hand, no nalgebra.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::needless_range_loop, missing_docs)]

use proptest::prelude::*;
use twinarm_rt_core::Chain;
use twinarm_shared::{JAKA_ZU3, JointVector, Origin};

type M4 = [[f64; 4]; 4];

fn mul(a: &M4, b: &M4) -> M4 {
    let mut c = [[0.0; 4]; 4];
    for i in 0..4 {
        for j in 0..4 {
            c[i][j] = (0..4).map(|k| a[i][k] * b[k][j]).sum();
        }
    }
    c
}

/// URDF origin: translation, then R = Rz(yaw) * Ry(pitch) * Rx(roll).
fn origin(o: &Origin) -> M4 {
    let [r, p, y] = o.rpy_rad.map(f64::from);
    let [x, yy, z] = o.xyz_m.map(f64::from);
    let (sr, cr) = r.sin_cos();
    let (sp, cp) = p.sin_cos();
    let (sy, cy) = y.sin_cos();
    [
        [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr, x],
        [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr, yy],
        [-sp, cp * sr, cp * cr, z],
        [0.0, 0.0, 0.0, 1.0],
    ]
}

fn rot_z(q: f64) -> M4 {
    let (s, c) = q.sin_cos();
    [
        [c, -s, 0.0, 0.0],
        [s, c, 0.0, 0.0],
        [0.0, 0.0, 1.0, 0.0],
        [0.0, 0.0, 0.0, 1.0],
    ]
}

/// Frames of links 1..6 and the TCP, f64.
fn reference_fk(q: &[f64; 6]) -> Vec<M4> {
    let mut t = origin(&JAKA_ZU3.base);
    let mut out = Vec::new();
    for (j, qj) in JAKA_ZU3.joints.iter().zip(q.iter()) {
        assert_eq!(
            j.axis,
            [0.0, 0.0, 1.0],
            "the reference handles z axes only, as the URDF has"
        );
        t = mul(&mul(&t, &origin(&j.origin)), &rot_z(*qj));
        out.push(t);
    }
    out.push(mul(&t, &origin(&JAKA_ZU3.tool.tcp)));
    out
}

#[path = "common/strategies.rs"]
mod strategies;

use strategies::joints_within_limits;

proptest! {
    #![proptest_config(ProptestConfig::with_cases(2000))]

    #[test]
    fn fk_matches_the_f64_urdf_chain(q in joints_within_limits()) {
        let chain = Chain::new(&JAKA_ZU3).unwrap();
        let f = chain.forward(&JointVector::from_rad(q));
        let r = reference_fk(&q.map(f64::from));
        let ours: Vec<_> = f.joints.iter().chain(core::iter::once(&f.tcp)).collect();
        for (k, (a, b)) in ours.iter().zip(r.iter()).enumerate() {
            for i in 0..3 {
                let dt = (f64::from(a.t[i]) - b[i][3]).abs();
                prop_assert!(dt < 2e-6, "frame {k} translation {i}: {} vs {}", a.t[i], b[i][3]);
                for c in 0..3 {
                    let dr = (f64::from(a.r[(i, c)]) - b[i][c]).abs();
                    prop_assert!(dr < 2e-5, "frame {k} rotation ({i},{c}): {} vs {}", a.r[(i, c)], b[i][c]);
                }
            }
        }
    }
}
