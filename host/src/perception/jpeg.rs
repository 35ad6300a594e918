//! JPEG compression of a camera's image: what a camera that streams MJPEG
//! does to the markers before the detector sees them.

use core::fmt;

use image::codecs::jpeg::JpegEncoder;
use image::{ImageFormat, RgbImage};

/// The qualities a JPEG encoder takes.
pub const QUALITY_RANGE: core::ops::RangeInclusive<u8> = 1..=100;

/// Why an image could not be compressed and read back.
#[derive(Debug)]
pub enum JpegError {
    /// The quality is outside [`QUALITY_RANGE`].
    Quality(u8),
    /// The encoder or the decoder refused the image.
    Codec(image::ImageError),
}

impl fmt::Display for JpegError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Quality(q) => write!(f, "JPEG quality {q} is not in 1..=100"),
            Self::Codec(e) => write!(f, "JPEG round trip: {e}"),
        }
    }
}

impl core::error::Error for JpegError {}

/// `img` compressed as a baseline JPEG at `quality` (1..=100) and decoded
/// again: the pixels a detector reading that camera's stream gets.
pub fn round_trip(img: &RgbImage, quality: u8) -> Result<RgbImage, JpegError> {
    if !QUALITY_RANGE.contains(&quality) {
        return Err(JpegError::Quality(quality));
    }
    let mut bytes = Vec::new();
    JpegEncoder::new_with_quality(&mut bytes, quality)
        .encode_image(img)
        .map_err(JpegError::Codec)?;
    let decoded = image::load_from_memory_with_format(&bytes, ImageFormat::Jpeg).map_err(JpegError::Codec)?;
    Ok(decoded.to_rgb8())
}

#[cfg(test)]
mod tests {
    use super::*;
    use image::Rgb;

    fn checkerboard() -> RgbImage {
        RgbImage::from_fn(64, 48, |x, y| {
            if (x / 8 + y / 8) % 2 == 0 {
                Rgb([230, 230, 230])
            } else {
                Rgb([20, 20, 20])
            }
        })
    }

    fn mean_abs_difference(a: &RgbImage, b: &RgbImage) -> f64 {
        let sum: u64 = a
            .as_raw()
            .iter()
            .zip(b.as_raw())
            .map(|(p, q)| u64::from(p.abs_diff(*q)))
            .sum();
        sum as f64 / a.as_raw().len() as f64
    }

    #[test]
    fn the_round_trip_keeps_the_size_and_loses_more_at_lower_quality() {
        let img = checkerboard();
        let high = round_trip(&img, 95).unwrap();
        let low = round_trip(&img, 20).unwrap();
        assert_eq!(high.dimensions(), img.dimensions());
        assert_eq!(low.dimensions(), img.dimensions());
        let (e_high, e_low) = (mean_abs_difference(&img, &high), mean_abs_difference(&img, &low));
        assert!(e_high < e_low, "quality 95 error {e_high} vs quality 20 error {e_low}");
        assert!(e_low > 0.5, "quality 20 changed almost nothing: {e_low}");
    }

    #[test]
    fn a_quality_outside_the_range_is_refused() {
        let img = checkerboard();
        assert!(matches!(round_trip(&img, 0), Err(JpegError::Quality(0))));
        assert!(matches!(round_trip(&img, 101), Err(JpegError::Quality(101))));
    }
}
