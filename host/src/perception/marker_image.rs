//! Marker images as OpenCV's `Dictionary::generateImageMarker` makes them:
//! the cells (inner bits, `border_bits` of black around them) at one pixel
//! each, resized to `side_px` with nearest-neighbour sampling (OpenCV's
//! `INTER_NEAREST`: destination pixel x takes source pixel
//! floor(x * cells / side_px)). White is 255, black 0.

use image::{GrayImage, Luma};

use crate::perception::dictionary::Dictionary;

/// The image of marker `id`, or `None` when the id is not in the dictionary
/// or `side_px` is smaller than the cell count.
pub fn generate(dictionary: &Dictionary, id: u16, side_px: u32, border_bits: u32) -> Option<GrayImage> {
    let bits = dictionary.marker(id)?;
    let n = dictionary.marker_size as u32;
    let cells = n + 2 * border_bits;
    if side_px < cells || border_bits == 0 {
        return None;
    }
    let mut img = GrayImage::new(side_px, side_px);
    for y in 0..side_px {
        let row = (u64::from(y) * u64::from(cells) / u64::from(side_px)) as u32;
        for x in 0..side_px {
            let col = (u64::from(x) * u64::from(cells) / u64::from(side_px)) as u32;
            let inner = row >= border_bits && col >= border_bits && row < border_bits + n && col < border_bits + n;
            let white = inner && bits.get((row - border_bits) as usize, (col - border_bits) as usize);
            img.put_pixel(x, y, Luma([if white { 255 } else { 0 }]));
        }
    }
    Some(img)
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

    use super::*;
    use crate::perception::dictionary::DictionaryName;

    #[test]
    fn the_image_has_the_border_and_the_bits_in_their_cells() {
        let d = Dictionary::predefined(DictionaryName::Dict4x4_50);
        let img = generate(&d, 0, 60, 1).unwrap();
        // 6 cells of 10 px; border black
        assert_eq!(img.get_pixel(5, 5).0[0], 0);
        assert_eq!(img.get_pixel(55, 30).0[0], 0);
        // DICT_4X4_50 id 0 = 181 = 1011 0101, 50 = 0011 0010: row 0 = 1 0 1 1
        assert_eq!(img.get_pixel(15, 15).0[0], 255);
        assert_eq!(img.get_pixel(25, 15).0[0], 0);
        assert_eq!(img.get_pixel(35, 15).0[0], 255);
        assert!(generate(&d, 50, 60, 1).is_none());
        assert!(generate(&d, 0, 5, 1).is_none());
    }
}
