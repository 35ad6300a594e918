//! Robustness of the detector to sensor noise and blur, as measured curves
//! (printed; run with `--nocapture` to see them): a DICT_4X4_50 marker as
//! OpenCV draws it, seen in perspective at about 30 px, 20 noise seeds per
//! point. Only the noise-free point is asserted; the rest is measured.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use nalgebra::Vector2;
use twinarm_host::perception::detect::{DetectorParams, detect};
use twinarm_host::perception::dictionary::{Dictionary, DictionaryName};
use twinarm_host::perception::homography;
use twinarm_host::perception::marker_image::generate;
use twinarm_host::perception::sensor::{Planes, add_noise, blur};

const SIZE: u32 = 96;

/// The marker's corners in the image (a perspective quad), clockwise from its top-left.
fn quad() -> [Vector2<f64>; 4] {
    [
        Vector2::new(30.3, 28.7),
        Vector2::new(62.9, 33.1),
        Vector2::new(60.2, 58.4),
        Vector2::new(27.6, 55.2),
    ]
}

/// The marker image mapped onto `quad` (8x8 supersampled), sharp and noise-free.
fn sharp() -> Planes {
    let d = Dictionary::predefined(DictionaryName::Dict4x4_50);
    let m = generate(&d, 7, 60, 1).unwrap();
    let src = [
        Vector2::new(0.0, 0.0),
        Vector2::new(60.0, 0.0),
        Vector2::new(60.0, 60.0),
        Vector2::new(0.0, 60.0),
    ];
    let h = homography::from_four(&quad(), &src).unwrap();
    let mut planes = Planes::new(SIZE, SIZE);
    for y in 0..SIZE as usize {
        for x in 0..SIZE as usize {
            let mut acc = 0.0;
            for j in 0..8 {
                for i in 0..8 {
                    let p = Vector2::new(
                        x as f64 - 0.5 + (i as f64 + 0.5) / 8.0,
                        y as f64 - 0.5 + (j as f64 + 0.5) / 8.0,
                    );
                    let q = homography::apply(&h, p);
                    acc += if q.x >= 0.0 && q.y >= 0.0 && q.x < 60.0 && q.y < 60.0 {
                        f64::from(m.get_pixel(q.x as u32, q.y as u32).0[0]) * 0.8 + 20.0
                    } else {
                        210.0
                    };
                }
            }
            for k in 0..3 {
                planes.set(k, x, y, (acc / 64.0) as f32);
            }
        }
    }
    planes
}

/// (detection rate, median corner error px) over 20 noise seeds.
fn measure(base: &Planes, noise: f64, blur_px: f64) -> (f64, f64) {
    let mut blurred = base.clone();
    blur(&mut blurred, blur_px);
    let d = Dictionary::predefined(DictionaryName::Dict4x4_50);
    let truth = quad();
    let mut found = 0;
    let mut errors = Vec::new();
    for seed in 0..20 {
        let mut p = blurred.clone();
        add_noise(&mut p, noise, seed);
        let img = image::DynamicImage::ImageRgb8(p.to_rgb()).to_luma8();
        let got = detect(&img, &d, &DetectorParams::default(), None);
        if let Some(m) = got.iter().find(|m| m.id == 7) {
            found += 1;
            for (c, t) in m.corners_px.iter().zip(&truth) {
                errors.push((c - t).norm());
            }
        }
    }
    errors.sort_by(f64::total_cmp);
    (
        f64::from(found) / 20.0,
        errors.get(errors.len() / 2).copied().unwrap_or(f64::NAN),
    )
}

#[test]
fn detection_against_noise_and_blur_is_measured() {
    let base = sharp();
    println!("noise sigma (grey levels) -> detection rate, median corner error (px), blur 0.6 px");
    for noise in [0.0, 2.0, 5.0, 10.0, 20.0, 30.0] {
        let (rate, err) = measure(&base, noise, 0.6);
        println!("  {noise:5.1} -> {rate:4.2}, {err:.3}");
        if noise == 0.0 {
            assert_eq!(rate, 1.0);
            assert!(err < 0.25, "{err}");
        }
    }
    println!("blur sigma (px) -> detection rate, median corner error (px), noise 2");
    for blur_px in [0.0, 0.6, 1.0, 1.5, 2.0, 3.0] {
        let (rate, err) = measure(&base, 2.0, blur_px);
        println!("  {blur_px:5.1} -> {rate:4.2}, {err:.3}");
    }
}
