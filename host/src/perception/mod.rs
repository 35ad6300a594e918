//! Perception: ArUco markers seen by the cell's two cameras, turned into a
//! scene (front camera) and into measured placements (rear camera).
//!
//! The pipeline, one stage per file: [`dictionary`] (OpenCV's marker
//! definitions), [`camera`] (intrinsics, Brown-Conrady distortion, extrinsics),
//! [`marker_map`] (which marker is on which object), [`detect`] (adaptive
//! threshold, contours, quads, bits, identification, sub-pixel corners),
//! [`pose`] (planar PnP: IPPE then Levenberg-Marquardt), [`scene_from_markers`]
//! (object poses, outliers refused with a reason, missing objects reported).
//! [`jpeg`] compresses an image as a streaming camera would.
//! [`render`] makes synthetic camera images of a scene; the detector never
//! uses it.

pub mod bits;
pub mod camera;
pub mod candidates;
pub mod detect;
pub mod dictionary;
pub mod evaluate;
pub mod homography;
pub mod image_input;
pub mod jpeg;
pub mod lm;
pub mod marker_image;
pub mod marker_map;
pub mod pose;
pub mod refine;
pub mod render;
pub mod rendered_view;
pub mod scene_from_markers;
pub mod sensor;
