//! Perception's hot path on a rendered 1280x720 front image of standard
//! group 1: the whole detector, its threshold stage, and the scene from the
//! detections.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, missing_docs)]

use core::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use twinarm_host::perception::camera::named_or_file;
use twinarm_host::perception::candidates::threshold_dark;
use twinarm_host::perception::detect::{DetectorParams, detect};
use twinarm_host::perception::marker_map::builtin;
use twinarm_host::perception::render::{RenderOptions, render};
use twinarm_host::perception::scene_from_markers::{AcceptParams, perceive};
use twinarm_host::scene_gen::standard_group;
use twinarm_shared::PAPER_CELL;

fn perception(c: &mut Criterion) {
    let cam = named_or_file("front").unwrap();
    let map = builtin(&PAPER_CELL).unwrap();
    let scene = standard_group(&PAPER_CELL, 1).unwrap();
    let img =
        image::DynamicImage::ImageRgb8(render(&scene, &PAPER_CELL, &cam, &map, &RenderOptions::default())).to_luma8();
    let params = DetectorParams::default();
    let mut group = c.benchmark_group("perception");
    group.sample_size(20);
    group.bench_function("detect_1280x720", |b| {
        b.iter(|| detect(black_box(&img), &map.dictionary, &params, Some(&cam)))
    });
    group.bench_function("threshold_window_13", |b| {
        b.iter(|| threshold_dark(black_box(&img), 13, 7, 0.6))
    });
    let detections = detect(&img, &map.dictionary, &params, Some(&cam));
    group.bench_function("scene_from_markers", |b| {
        b.iter(|| {
            perceive(
                black_box(&detections),
                &cam,
                &map,
                &PAPER_CELL,
                &AcceptParams::default(),
            )
        })
    });
    group.finish();
}

criterion_group!(benches, perception);
criterion_main!(benches);
