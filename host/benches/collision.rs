//! The twin's collision queries: one configuration check (least clearance,
//! and the yes/no form), and certifying a whole pick-and-place path.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, missing_docs)]

use core::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use twinarm_host::twin::{Grasp, TwinState};

#[path = "../tests/twin_common/mod.rs"]
mod twin_common;

use twin_common::{HOME, OPEN, joint_travel_rad, paper_scene, pick_and_place, twin};

fn check(c: &mut Criterion) {
    let t = twin(&paper_scene());
    let (before, _, _) = pick_and_place(&t, 0);
    let home = TwinState::new(HOME, OPEN).with_grasp(Grasp::AtCube(0));
    let grasp = before[2];
    let carry = before[6];
    let mut group = c.benchmark_group("twin/check");
    for (name, s) in [("home", home), ("at_grasp", grasp), ("carrying", carry)] {
        group.bench_function(name, |b| b.iter(|| t.check(black_box(&s)).unwrap()));
    }
    group.finish();
    let mut group = c.benchmark_group("twin/collides");
    for (name, s) in [("home", home), ("at_grasp", grasp), ("carrying", carry)] {
        group.bench_function(name, |b| b.iter(|| t.collides(black_box(&s)).unwrap()));
    }
    group.finish();
}

/// The configurations `twinarm bench collision` checks (group 1, joints
/// uniform within the limits, gripper open, seed 1), split into those in
/// collision and those clear; one iteration checks a whole share.
fn check_drawn(c: &mut Criterion) {
    use twinarm_host::sampling::SplitMix64;
    use twinarm_host::scene_gen;
    use twinarm_host::twin::{Twin, TwinConfig};
    use twinarm_shared::{JAKA_ZU3, JOINT_COUNT, JointVector, PAPER_CELL};
    let scene = scene_gen::standard_group(&PAPER_CELL, 1).unwrap();
    let t = Twin::new(&JAKA_ZU3, &PAPER_CELL, &scene, TwinConfig::default()).unwrap();
    let mut rng = SplitMix64::new(1);
    let (mut colliding, mut clear) = (Vec::new(), Vec::new());
    for _ in 0..1000 {
        let mut q = [0.0_f32; JOINT_COUNT];
        for (v, j) in q.iter_mut().zip(JAKA_ZU3.joints.iter()) {
            *v = rng.uniform(f64::from(j.lower_rad), f64::from(j.upper_rad)) as f32;
        }
        let s = TwinState::new(JointVector::from_rad(q), OPEN);
        if t.check(&s).unwrap().is_collision() {
            colliding.push(s);
        } else {
            clear.push(s);
        }
    }
    eprintln!(
        "twin/check_drawn: {} colliding, {} clear of 1000",
        colliding.len(),
        clear.len()
    );
    let mut group = c.benchmark_group("twin/check_drawn");
    for (name, states) in [("colliding", colliding), ("clear", clear)] {
        group.bench_function(name, |b| {
            b.iter(|| {
                for s in &states {
                    black_box(t.check(black_box(s)).unwrap());
                }
            })
        });
    }
    group.finish();
}

fn certify(c: &mut Criterion) {
    let t = twin(&paper_scene());
    let (before, t_after, after) = pick_and_place(&t, 0);
    let a = t.certify_path(&before).unwrap();
    let b = t_after.certify_path(&after).unwrap();
    let mut travel = joint_travel_rad(&before);
    travel.extend(joint_travel_rad(&after));
    eprintln!(
        "pick and place: {} joint segments, travel (sum |dq|) {:?} rad; {} + {} steps, {} + {} body checks, {} + {} exact distances, min clearance {:.4} m",
        travel.len(),
        travel.iter().map(|v| (v * 100.0).round() / 100.0).collect::<Vec<_>>(),
        a.steps,
        b.steps,
        a.body_checks,
        b.body_checks,
        a.exact_queries,
        b.exact_queries,
        a.min_clearance_m.min(b.min_clearance_m)
    );
    c.bench_function("twin/certify/pick_and_place", |bch| {
        bch.iter(|| {
            t.certify_path(black_box(&before)).unwrap();
            t_after.certify_path(black_box(&after)).unwrap()
        })
    });
}

criterion_group!(benches, check, check_drawn, certify);
criterion_main!(benches);
