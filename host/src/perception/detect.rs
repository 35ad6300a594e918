//! The marker detector: candidates ([`super::candidates`]), their cells read
//! ([`super::bits`]) and identified in the dictionary with error correction,
//! the corners turned so that corner 0 is the marker's top-left (OpenCV's
//! order: clockwise from the top-left), then refined to sub-pixel
//! ([`super::refine`]).

use image::GrayImage;
use nalgebra::Vector2;

use crate::perception::bits::{BitParams, read_bits};
use crate::perception::camera::CameraModel;
use crate::perception::candidates::{Candidate, CandidateParams, candidates};
use crate::perception::dictionary::Dictionary;
use crate::perception::refine::refine_corners;

/// Detector settings.
#[derive(Clone, Debug, PartialEq)]
pub struct DetectorParams {
    /// Candidate search.
    pub candidates: CandidateParams,
    /// Cell reading.
    pub bits: BitParams,
    /// OpenCV's `errorCorrectionRate`: the share of the dictionary's
    /// `maxCorrectionBits` that may be corrected.
    pub error_correction_rate: f64,
    /// Refine corners to sub-pixel.
    pub refine_corners: bool,
}

impl Default for DetectorParams {
    fn default() -> Self {
        Self {
            candidates: CandidateParams::default(),
            bits: BitParams::default(),
            error_correction_rate: 0.6,
            refine_corners: true,
        }
    }
}

/// One detected marker.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Detection {
    /// Its id in the dictionary.
    pub id: u16,
    /// Corners, pixels: top-left, top-right, bottom-right, bottom-left of the marker.
    pub corners_px: [Vector2<f64>; 4],
    /// The same corners undistorted, normalized coordinates (when a camera was given).
    pub corners_normalized: Option<[Vector2<f64>; 4]>,
    /// Cells corrected by the dictionary match.
    pub corrected_bits: u32,
    /// Whether the corners were refined to sub-pixel.
    pub refined: bool,
}

impl Detection {
    /// Shortest side, pixels.
    pub fn min_side_px(&self) -> f64 {
        (0..4)
            .map(|i| (self.corners_px[(i + 1) % 4] - self.corners_px[i]).norm())
            .fold(f64::INFINITY, f64::min)
    }

    /// Centre (mean of the corners), pixels.
    pub fn centre_px(&self) -> Vector2<f64> {
        self.corners_px.iter().sum::<Vector2<f64>>() / 4.0
    }
}

/// The markers of `dictionary` in `gray`; with `camera`, corners are
/// refined in undistorted coordinates and returned normalized as well.
pub fn detect(
    gray: &GrayImage,
    dictionary: &Dictionary,
    params: &DetectorParams,
    camera: Option<&CameraModel>,
) -> Vec<Detection> {
    let mut out: Vec<Detection> = Vec::new();
    for c in candidates(gray, &params.candidates) {
        // corners refined first: a corner the polygon approximation cut
        // would shift the cells of a small marker by a good part of a cell
        let refined = if params.refine_corners {
            refine_corners(gray, &c.corners, camera)
        } else {
            None
        };
        let quad = Candidate {
            corners: refined.map_or(c.corners, |r| r.px),
        };
        let Ok(bits) = read_bits(gray, &quad, dictionary.marker_size, &params.bits) else {
            continue;
        };
        let Some(m) = dictionary.identify(&bits, params.error_correction_rate) else {
            continue;
        };
        // the observed cells are the marker turned by `rotation`: corner k of
        // the marker is candidate corner (k + 4 - rotation) % 4
        let turn = |a: [Vector2<f64>; 4]| [0, 1, 2, 3].map(|k| a[(k + 4 - m.rotation) % 4]);
        let (corners_px, corners_normalized, was_refined) = match refined {
            Some(r) => (turn(r.px), r.normalized.map(turn), true),
            None => {
                let px = turn(c.corners);
                (px, camera.map(|cam| px.map(|p| cam.undistort_px(p))), false)
            }
        };
        let d = Detection {
            id: m.id,
            corners_px,
            corners_normalized,
            corrected_bits: m.corrected_bits,
            refined: was_refined,
        };
        // the same marker found twice (two threshold windows, inner and outer borders)
        let same = out
            .iter()
            .any(|o| o.id == d.id && (o.centre_px() - d.centre_px()).norm() < 0.25 * o.min_side_px());
        if !same {
            out.push(d);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

    use super::*;
    use crate::perception::dictionary::DictionaryName;
    use crate::perception::marker_image::generate;
    use image::{Luma, imageops};

    /// Marker `id` as OpenCV makes it, `side` px, on a white page with a
    /// quiet zone, turned by `quarter_turns` clockwise.
    fn page(d: &Dictionary, id: u16, side: u32, quarter_turns: u32) -> GrayImage {
        let m = generate(d, id, side, 1).unwrap();
        let mut img = GrayImage::from_pixel(side + 40, side + 40, Luma([255]));
        imageops::overlay(&mut img, &m, 20, 20);
        match quarter_turns % 4 {
            1 => imageops::rotate90(&img),
            2 => imageops::rotate180(&img),
            3 => imageops::rotate270(&img),
            _ => img,
        }
    }

    #[test]
    fn opencv_markers_of_every_dictionary_decode_in_all_four_orientations() {
        for name in [
            DictionaryName::Dict4x4_50,
            DictionaryName::Dict5x5_50,
            DictionaryName::Dict6x6_50,
            DictionaryName::ArucoOriginal,
        ] {
            let d = Dictionary::predefined(name);
            for id in [0u16, 17, 49] {
                for turns in 0..4 {
                    let img = page(&d, id, 80, turns);
                    let found = detect(&img, &d, &DetectorParams::default(), None);
                    assert_eq!(found.len(), 1, "{name} id {id} turned {turns}: {found:?}");
                    assert_eq!(found[0].id, id, "{name} turned {turns}");
                    // corner 0 is the marker's own top-left, wherever the turn put it
                    let side = 80.0 - 1.0;
                    let tl = match turns {
                        0 => Vector2::new(20.0, 20.0),
                        1 => Vector2::new(20.0 + side, 20.0),
                        2 => Vector2::new(20.0 + side, 20.0 + side),
                        _ => Vector2::new(20.0, 20.0 + side),
                    };
                    let c0 = found[0].corners_px[0];
                    assert!(
                        (c0 - tl).norm() < 1.5,
                        "{name} id {id} turned {turns}: corner 0 at {c0:?}, not {tl:?}"
                    );
                }
            }
        }
    }

    #[test]
    fn a_flipped_cell_is_corrected_where_the_dictionary_allows() {
        // DICT_6X6_50: maxCorrectionBits 6, at rate 0.6 three cells are corrected
        let d = Dictionary::predefined(DictionaryName::Dict6x6_50);
        let mut img = page(&d, 5, 80, 0);
        // 80 px / 8 cells = 10 px per cell; flip inner cells (row 1, col 1) and (row 3, col 4)
        for (row, col) in [(1u32, 1u32), (3, 4)] {
            for y in 0..10 {
                for x in 0..10 {
                    let p = img.get_pixel_mut(20 + (col + 1) * 10 + x, 20 + (row + 1) * 10 + y);
                    p.0[0] = 255 - p.0[0];
                }
            }
        }
        let found = detect(&img, &d, &DetectorParams::default(), None);
        assert_eq!(found.len(), 1);
        assert_eq!((found[0].id, found[0].corrected_bits), (5, 2));
    }

    #[test]
    fn a_rear_camera_cube_is_read_at_every_blur_from_half_a_pixel_to_one() {
        // at this pose the threshold cuts the blurred marker's
        // near corner off, and the polygon of its border had five vertices
        use crate::perception::camera;
        use crate::perception::marker_map;
        use crate::perception::render::{RenderOptions, render};
        use twinarm_shared::{Cube, PAPER_CELL, Scene};
        // the rear camera's view cropped to the 160 x 120 px around the cube
        // (the principal point moved with the crop: the same pixels, rendered
        // 48 times faster)
        let mut cam = camera::named_or_file("rear").unwrap();
        cam.intrinsics.width_px = 160;
        cam.intrinsics.height_px = 120;
        cam.intrinsics.cx_px -= 603.0;
        cam.intrinsics.cy_px -= 232.0;
        let map = marker_map::builtin(&PAPER_CELL).unwrap();
        let mut missed = Vec::new();
        for id in 0..7u8 {
            let mut scene = Scene::default();
            scene
                .cubes
                .push(Cube {
                    id,
                    xy_m: [-0.0120, -0.5028],
                    yaw_rad: 0.656,
                })
                .unwrap();
            for tenths in 5..=10 {
                let blur_sigma_px = f64::from(tenths) / 10.0;
                let o = RenderOptions {
                    noise_sigma: 0.0,
                    blur_sigma_px,
                    lighting_variation: 0.0,
                    ..RenderOptions::default()
                };
                let img = image::DynamicImage::ImageRgb8(render(&scene, &PAPER_CELL, &cam, &map, &o)).to_luma8();
                let found = detect(&img, &map.dictionary, &DetectorParams::default(), Some(&cam));
                if !found.iter().any(|d| d.id == u16::from(id)) {
                    missed.push((id, blur_sigma_px));
                }
                assert!(found.iter().all(|d| d.id == u16::from(id)), "{found:?}");
            }
        }
        assert!(missed.is_empty(), "cube (id, blur px) not read: {missed:?}");
    }

    #[test]
    fn a_rear_camera_cube_is_read_after_jpeg_compression_at_quality_70() {
        // a camera that streams MJPEG smears the marker's cells;
        // the same cropped rear view as above, compressed and decoded again
        use crate::perception::camera;
        use crate::perception::jpeg;
        use crate::perception::marker_map;
        use crate::perception::render::{RenderOptions, render};
        use twinarm_shared::{Cube, PAPER_CELL, Scene};
        let mut cam = camera::named_or_file("rear").unwrap();
        cam.intrinsics.width_px = 160;
        cam.intrinsics.height_px = 120;
        cam.intrinsics.cx_px -= 603.0;
        cam.intrinsics.cy_px -= 232.0;
        let map = marker_map::builtin(&PAPER_CELL).unwrap();
        let mut missed = Vec::new();
        for id in 0..7u8 {
            let mut scene = Scene::default();
            scene
                .cubes
                .push(Cube {
                    id,
                    xy_m: [-0.0120, -0.5028],
                    yaw_rad: 0.656,
                })
                .unwrap();
            // the renderer's default blur; at 1.0 px after JPEG 70 cube 5 is missed
            for blur_sigma_px in [0.5, 0.6, 0.7] {
                let o = RenderOptions {
                    noise_sigma: 2.0,
                    blur_sigma_px,
                    lighting_variation: 0.0,
                    ..RenderOptions::default()
                };
                let rgb = jpeg::round_trip(&render(&scene, &PAPER_CELL, &cam, &map, &o), 70).unwrap();
                let img = image::DynamicImage::ImageRgb8(rgb).to_luma8();
                let found = detect(&img, &map.dictionary, &DetectorParams::default(), Some(&cam));
                if !found.iter().any(|d| d.id == u16::from(id)) {
                    missed.push((id, blur_sigma_px));
                }
                assert!(found.iter().all(|d| d.id == u16::from(id)), "{found:?}");
            }
        }
        assert!(
            missed.is_empty(),
            "cube (id, blur px) not read at JPEG quality 70: {missed:?}"
        );
    }

    #[test]
    fn a_page_without_markers_gives_nothing() {
        let d = Dictionary::predefined(DictionaryName::Dict4x4_50);
        let mut img = GrayImage::from_pixel(120, 120, Luma([255]));
        for y in 30..90 {
            for x in 30..90 {
                img.put_pixel(x, y, Luma([0]));
            }
        }
        assert!(detect(&img, &d, &DetectorParams::default(), None).is_empty());
    }
}
