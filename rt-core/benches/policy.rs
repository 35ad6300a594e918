//! The core's int8 policy forward pass (goal <= 2 us per step; also with
//! every hidden unit on, the worst case for its zero skipping), greedy and
//! sampled action selection, and decoding a blob.
#![allow(clippy::unwrap_used, clippy::expect_used, missing_docs)]

use core::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use twinarm_rt_core::policy::{BLOB_MAX_BYTES, Int8Policy, Pcg32, greedy_action, sample_action};
use twinarm_shared::{ACT_DIM, HIDDEN, OBS_DIM};

/// A network of pseudo-random int8 weights and plausible scales.
fn network() -> Box<Int8Policy> {
    let mut rng = Pcg32::new(11, 0);
    let mut p = Box::new(Int8Policy::ZERO);
    let mut next = || rng.next_u32() as i8;
    p.l1.set_weights(|_, _| next());
    p.l2.set_weights(|_, _| next());
    p.l3.set_weights(|_, _| next());
    p.l1.input_scale = 1.6 / 127.0;
    p.l2.input_scale = 0.05;
    p.l3.input_scale = 0.05;
    p.l1.out_scale = [1e-4; HIDDEN];
    p.l2.out_scale = [1e-4; HIDDEN];
    p.l3.out_scale = [1e-4; ACT_DIM];
    p
}

fn bench_policy(c: &mut Criterion) {
    let p = network();
    let obs: [f32; OBS_DIM] = core::array::from_fn(|i| ((i as f32) * 0.37).sin());
    c.bench_function("policy/forward_int8", |b| b.iter(|| p.forward(black_box(&obs))));
    // every hidden unit on (no zero inputs to skip): the pass's worst case
    let mut dense = p.clone();
    dense.l1.bias = [3.0; HIDDEN];
    dense.l2.bias = [3.0; HIDDEN];
    c.bench_function("policy/forward_int8_dense", |b| {
        b.iter(|| dense.forward(black_box(&obs)))
    });
    let logits = p.forward(&obs);
    c.bench_function("policy/greedy_action", |b| b.iter(|| greedy_action(black_box(&logits))));
    let mut rng = Pcg32::new(1, 1);
    c.bench_function("policy/sample_action", |b| {
        b.iter(|| sample_action(black_box(&logits), &mut rng))
    });
    let mut buf = vec![0_u8; BLOB_MAX_BYTES];
    let n = p.encode(&mut buf).unwrap();
    let mut target = Box::new(Int8Policy::ZERO);
    c.bench_function("policy/decode_blob", |b| {
        b.iter(|| target.decode_into(black_box(&buf[..n])).unwrap())
    });
}

criterion_group!(benches, bench_policy);
criterion_main!(benches);
