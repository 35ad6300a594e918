//! What the sensor adds to a rendered image: optical blur (a separable
//! Gaussian) and noise (Gaussian, seeded), on float planes.

use image::RgbImage;

use crate::sampling::SplitMix64;

/// Three float planes (r, g, b), grey levels 0..255.
#[derive(Clone, Debug, PartialEq)]
pub struct Planes {
    width: usize,
    height: usize,
    data: [Vec<f32>; 3],
}

impl Planes {
    /// Zeroed planes of `width` x `height`.
    pub fn new(width: u32, height: u32) -> Self {
        let n = width as usize * height as usize;
        Self {
            width: width as usize,
            height: height as usize,
            data: [vec![0.0; n], vec![0.0; n], vec![0.0; n]],
        }
    }

    /// Sets channel `k` at (`u`, `v`).
    pub fn set(&mut self, k: usize, u: usize, v: usize, value: f32) {
        if let Some(p) = self.data.get_mut(k).and_then(|d| d.get_mut(v * self.width + u)) {
            *p = value;
        }
    }

    /// The planes as an 8-bit image, rounded and clamped.
    pub fn to_rgb(&self) -> RgbImage {
        let mut img = RgbImage::new(self.width as u32, self.height as u32);
        for (i, p) in img.pixels_mut().enumerate() {
            for k in 0..3 {
                p.0[k] = self.data[k][i].round().clamp(0.0, 255.0) as u8;
            }
        }
        img
    }
}

/// Blurs every plane with a Gaussian of `sigma_px` (borders clamp); no-op at 0.
pub fn blur(p: &mut Planes, sigma_px: f64) {
    if sigma_px <= 0.0 || !sigma_px.is_finite() {
        return;
    }
    let radius = (3.0 * sigma_px).ceil() as isize;
    let kernel: Vec<f32> = (-radius..=radius)
        .map(|i| (-(i * i) as f64 / (2.0 * sigma_px * sigma_px)).exp() as f32)
        .collect();
    let sum: f32 = kernel.iter().sum();
    let kernel: Vec<f32> = kernel.iter().map(|k| k / sum).collect();
    let (w, h) = (p.width as isize, p.height as isize);
    for plane in &mut p.data {
        let mut tmp = vec![0.0f32; plane.len()];
        for y in 0..h {
            for x in 0..w {
                let mut acc = 0.0;
                for (i, k) in kernel.iter().enumerate() {
                    let xx = (x + i as isize - radius).clamp(0, w - 1);
                    acc += k * plane[(y * w + xx) as usize];
                }
                tmp[(y * w + x) as usize] = acc;
            }
        }
        for y in 0..h {
            for x in 0..w {
                let mut acc = 0.0;
                for (i, k) in kernel.iter().enumerate() {
                    let yy = (y + i as isize - radius).clamp(0, h - 1);
                    acc += k * tmp[(yy * w + x) as usize];
                }
                plane[(y * w + x) as usize] = acc;
            }
        }
    }
}

/// Adds Gaussian noise of `sigma` grey levels to every sample (Box-Muller on
/// a SplitMix64 seeded with `seed`); no-op at 0.
pub fn add_noise(p: &mut Planes, sigma: f64, seed: u64) {
    if sigma <= 0.0 || !sigma.is_finite() {
        return;
    }
    let mut rng = SplitMix64::new(seed);
    for plane in &mut p.data {
        for v in plane.iter_mut() {
            let u1 = rng.next_f64().max(1e-300);
            let u2 = rng.next_f64();
            let z = (-2.0 * u1.ln()).sqrt() * (2.0 * core::f64::consts::PI * u2).cos();
            *v += (z * sigma) as f32;
        }
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

    use super::*;

    #[test]
    fn blur_keeps_the_mean_and_spreads_a_step() {
        let mut p = Planes::new(20, 3);
        for v in 0..3 {
            for u in 10..20 {
                p.set(0, u, v, 200.0);
            }
        }
        let before: f32 = p.data[0].iter().sum();
        blur(&mut p, 1.0);
        let after: f32 = p.data[0].iter().sum();
        assert!((before - after).abs() < 1.0);
        assert!(p.data[0][9] > 10.0 && p.data[0][9] < 100.0);
    }

    #[test]
    fn noise_has_the_asked_spread_and_is_seeded() {
        let mut p = Planes::new(100, 100);
        add_noise(&mut p, 3.0, 7);
        let n = p.data[0].len() as f64;
        let var = p.data[0].iter().map(|v| f64::from(*v).powi(2)).sum::<f64>() / n;
        assert!((var.sqrt() - 3.0).abs() < 0.1, "{}", var.sqrt());
        let mut q = Planes::new(100, 100);
        add_noise(&mut q, 3.0, 7);
        assert_eq!(p, q);
    }
}
