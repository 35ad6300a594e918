//! Forward kinematics: all joint frames, flange and TCP at a few joint vectors.
#![allow(clippy::unwrap_used, clippy::expect_used, missing_docs)]

use core::f32::consts::FRAC_PI_2;
use core::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use twinarm_rt_core::Chain;
use twinarm_shared::{JAKA_ZU3, JointVector};

/// (name, joints): q = 0 (arm along +x), MoveIt's `pose_1` (flange down),
/// the home pose over the picking area, and an arbitrary bent pose.
const POSES: [(&str, [f32; 6]); 4] = [
    ("zero", [0.0; 6]),
    ("pose_1", [0.0, FRAC_PI_2, -FRAC_PI_2, FRAC_PI_2, FRAC_PI_2, 0.0]),
    ("home", [FRAC_PI_2, FRAC_PI_2, -FRAC_PI_2, FRAC_PI_2, FRAC_PI_2, 0.0]),
    ("bent", [0.3, 1.0, -0.7, 2.0, 1.1, -0.4]),
];

fn forward(c: &mut Criterion) {
    let chain = Chain::new(&JAKA_ZU3).expect("the built-in model is valid");
    let mut group = c.benchmark_group("fk/forward");
    for (name, q) in POSES {
        let q = JointVector::from_rad(q);
        group.bench_function(name, |b| b.iter(|| chain.forward(black_box(&q))));
    }
    group.finish();
    c.bench_function("fk/tcp/bent", |b| {
        let q = JointVector::from_rad(POSES[3].1);
        b.iter(|| chain.tcp(black_box(&q)));
    });
}

criterion_group!(benches, forward);
criterion_main!(benches);
