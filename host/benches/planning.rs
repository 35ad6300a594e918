//! Planning one task from home on the standard groups: the IK method with
//! the tool upright and with a tilted lift, and the adaptive method on a
//! task whose IK path collides and is repaired by the approach policy
//! (rollouts through the core's path generator, rejoins, shortcuts and the
//! fused path's certification).
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, missing_docs)]

use core::hint::black_box;
use std::path::Path;

use criterion::{Criterion, criterion_group, criterion_main};
use twinarm_host::env::EnvConfig;
use twinarm_host::methods::AdaptiveMethod;
use twinarm_host::planner::{HOME, IkMethod};
use twinarm_host::scene_gen::standard_group;
use twinarm_host::twin::{Twin, TwinConfig};
use twinarm_rt_core::policy::Int8Policy;
use twinarm_shared::{JAKA_ZU3, PAPER_CELL};

fn ik(c: &mut Criterion) {
    let m = IkMethod::new(&JAKA_ZU3, &PAPER_CELL).unwrap();
    let mut group = c.benchmark_group("plan/ik");
    // group 7: cube 5 upright all the way, cube 2 lifted with a tilted tool
    let s = standard_group(&PAPER_CELL, 7).unwrap();
    for (name, cube, tilted) in [("upright", 5, false), ("tilted_lift", 2, true)] {
        assert_eq!(m.plan(&s, cube, &HOME).unwrap().tilted, tilted);
        group.bench_function(name, |b| b.iter(|| m.plan(black_box(&s), cube, &HOME).unwrap()));
    }
    group.finish();
}

fn adaptive(c: &mut Criterion) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../policies/adaptive_approach.int8.onnx");
    let bytes = twinarm_host::onnx::blob_from_onnx_file(&path).unwrap();
    let mut p = Box::new(Int8Policy::ZERO);
    p.decode_into(&bytes).unwrap();
    let env = EnvConfig::load(&EnvConfig::shipped_path()).unwrap();
    let m = AdaptiveMethod::new(&JAKA_ZU3, &PAPER_CELL, p, env, 16, 1).unwrap();
    // group 22, cube 6 from home: no grasp's IK path is clear, the policy repairs it (the UI's browser test plans the same task)
    let s = standard_group(&PAPER_CELL, 22).unwrap();
    let t = Twin::new(&JAKA_ZU3, &PAPER_CELL, &s, TwinConfig::default()).unwrap();
    let (_, _, r) = m.plan(&s, &t, 6, &HOME).unwrap();
    assert!(r.needed && r.tries >= 1, "{r:?}");
    c.bench_function("plan/adaptive/policy_repair", |b| {
        b.iter(|| m.plan(black_box(&s), &t, 6, &HOME).unwrap())
    });
}

criterion_group!(benches, ik, adaptive);
criterion_main!(benches);
