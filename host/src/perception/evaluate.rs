//! Measuring perception on rendered images of the standard groups: which
//! visible markers were found with the right id, false detections, position
//! and yaw errors against the ground truth, and the time to detect.

use std::time::Instant;

use serde::Serialize;
use twinarm_shared::{CellSpec, Scene};

use crate::perception::camera::CameraModel;
use crate::perception::detect::{DetectorParams, detect};
use crate::perception::jpeg::{self, JpegError};
use crate::perception::marker_map::{MarkerMap, ObjectKind, object_size_m};
use crate::perception::render::{RenderOptions, render, visible_markers};
use crate::perception::scene_from_markers::{AcceptParams, Perceived, perceive, yaw_difference};
use crate::scene_gen::{GenerateError, standard_group};
use crate::stats::quantile;

/// A detection further than this from its object's true position counts as false, metres.
pub const FALSE_DETECTION_M: f64 = 0.01;

/// One image's outcome.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ImageResult {
    /// The scene's group.
    pub group: u64,
    /// Markers the camera sees whole.
    pub visible: usize,
    /// Of those, accepted with the right object.
    pub found: usize,
    /// Markers decoded whose object is not in the scene (or whose id is not
    /// in the map), or accepted more than 1 cm off.
    pub false_detections: usize,
    /// Markers the visibility test calls partly hidden that were still
    /// decoded and accepted within 1 cm (correct, not counted as found).
    pub found_partly_hidden: usize,
    /// Markers refused (any reason).
    pub refused: usize,
    /// Position errors of the accepted objects, mm.
    pub position_error_mm: Vec<f64>,
    /// Yaw errors (under the footprint's symmetry), degrees.
    pub yaw_error_deg: Vec<f64>,
    /// Detection plus scene building, ms.
    pub detect_ms: f64,
    /// Visible marker ids not found.
    pub missed: Vec<u16>,
    /// Why markers were refused.
    pub refusals: Vec<String>,
}

/// Figures over all images.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Figures {
    /// Images.
    pub images: usize,
    /// Visible markers over all images.
    pub visible_markers: usize,
    /// Of those, found with the right id and object.
    pub found: usize,
    /// found / visible.
    pub detection_rate: f64,
    /// False detections over all images.
    pub false_detections: usize,
    /// Partly hidden markers still found, over all images.
    pub found_partly_hidden: usize,
    /// Median position error, mm.
    pub position_error_median_mm: Option<f64>,
    /// Largest position error, mm.
    pub position_error_max_mm: Option<f64>,
    /// Median yaw error, degrees.
    pub yaw_error_median_deg: Option<f64>,
    /// Largest yaw error, degrees.
    pub yaw_error_max_deg: Option<f64>,
    /// Median time to detect and build the scene, per image, ms.
    pub detect_median_ms: Option<f64>,
    /// Largest time to detect and build the scene, ms.
    pub detect_max_ms: Option<f64>,
}

/// Compares `perceived` with the true `scene`.
pub fn score(
    group: u64,
    scene: &Scene,
    perceived: &Perceived,
    visible: &[u16],
    decoded_ids: &[u16],
    cell: &CellSpec,
    map: &MarkerMap,
) -> ImageResult {
    let mut r = ImageResult {
        group,
        visible: visible.len(),
        found: 0,
        false_detections: decoded_ids
            .iter()
            .filter(|id| {
                map.by_id(**id).is_none_or(|e| {
                    let o = e.object_ref();
                    match o.kind {
                        ObjectKind::Cube => scene.cube(o.index).is_none(),
                        ObjectKind::Obstacle => scene.obstacles.get(usize::from(o.index)).is_none(),
                    }
                })
            })
            .count(),
        found_partly_hidden: 0,
        refused: perceived.refused.len(),
        position_error_mm: Vec::new(),
        yaw_error_deg: Vec::new(),
        detect_ms: 0.0,
        missed: Vec::new(),
        refusals: perceived.refused.iter().map(|x| x.to_string()).collect(),
    };
    for p in &perceived.objects {
        let truth = match p.object.kind {
            ObjectKind::Cube => scene.cube(p.object.index).map(|c| (c.xy_m, c.yaw_rad)),
            ObjectKind::Obstacle => scene
                .obstacles
                .get(usize::from(p.object.index))
                .map(|o| (o.xy_m, o.yaw_rad)),
        };
        let Some((xy, yaw)) = truth else {
            r.false_detections += 1;
            continue;
        };
        let e = ((p.xy_m[0] - f64::from(xy[0])).powi(2) + (p.xy_m[1] - f64::from(xy[1])).powi(2)).sqrt();
        if e > FALSE_DETECTION_M {
            r.false_detections += 1;
            continue;
        }
        let [sx, sy, _] = object_size_m(cell, p.object);
        if visible.contains(&p.marker_id) {
            r.found += 1;
        } else {
            r.found_partly_hidden += 1;
        }
        r.position_error_mm.push(e * 1e3);
        r.yaw_error_deg
            .push(yaw_difference(p.yaw_rad, f64::from(yaw), sx, sy).to_degrees());
    }
    r.missed = visible
        .iter()
        .copied()
        .filter(|id| !perceived.objects.iter().any(|p| p.marker_id == *id))
        .collect();
    r
}

/// Why the standard groups could not be evaluated.
#[derive(Debug)]
pub enum EvaluateError {
    /// A group's scene could not be generated.
    Scene(GenerateError),
    /// A rendered image could not be compressed.
    Jpeg(JpegError),
}

impl core::fmt::Display for EvaluateError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Self::Scene(e) => write!(f, "{e}"),
            Self::Jpeg(e) => write!(f, "{e}"),
        }
    }
}

impl core::error::Error for EvaluateError {}

/// Renders, detects and scores the standard groups `1..=groups` seen by
/// `camera` (group g rendered with seed g and `options`' other settings),
/// each image compressed as a JPEG at `jpeg_quality` first when it is given.
#[allow(clippy::too_many_arguments)]
pub fn evaluate_groups(
    cell: &CellSpec,
    camera: &CameraModel,
    map: &MarkerMap,
    groups: u64,
    options: &RenderOptions,
    jpeg_quality: Option<u8>,
    detector: &DetectorParams,
    repeats: usize,
) -> Result<(Figures, Vec<ImageResult>), EvaluateError> {
    let mut results = Vec::new();
    for g in 1..=groups {
        let scene = standard_group(cell, g).map_err(EvaluateError::Scene)?;
        let o = RenderOptions { seed: g, ..*options };
        let rgb = render(&scene, cell, camera, map, &o);
        let rgb = match jpeg_quality {
            Some(q) => jpeg::round_trip(&rgb, q).map_err(EvaluateError::Jpeg)?,
            None => rgb,
        };
        let img = image::DynamicImage::ImageRgb8(rgb).to_luma8();
        let visible = visible_markers(&scene, cell, camera, map, &o);
        let mut times = Vec::new();
        let mut last = None;
        for _ in 0..repeats.max(1) {
            let t0 = Instant::now();
            let detections = detect(&img, &map.dictionary, detector, Some(camera));
            let perceived = perceive(&detections, camera, map, cell, &AcceptParams::default());
            times.push(t0.elapsed().as_secs_f64() * 1e3);
            last = Some((detections, perceived));
        }
        times.sort_by(f64::total_cmp);
        if let Some((detections, perceived)) = last {
            let ids: Vec<u16> = detections.iter().map(|d| d.id).collect();
            let mut r = score(g, &scene, &perceived, &visible, &ids, cell, map);
            r.detect_ms = quantile(&times, 0.5).unwrap_or(0.0);
            results.push(r);
        }
    }
    Ok((figures(&results), results))
}

/// The figures of `results`.
pub fn figures(results: &[ImageResult]) -> Figures {
    let sorted = |f: &dyn Fn(&ImageResult) -> Vec<f64>| {
        let mut v: Vec<f64> = results.iter().flat_map(f).collect();
        v.sort_by(f64::total_cmp);
        v
    };
    let pos = sorted(&|r| r.position_error_mm.clone());
    let yaw = sorted(&|r| r.yaw_error_deg.clone());
    let times = sorted(&|r| vec![r.detect_ms]);
    let visible: usize = results.iter().map(|r| r.visible).sum();
    let found: usize = results.iter().map(|r| r.found).sum();
    Figures {
        images: results.len(),
        visible_markers: visible,
        found,
        detection_rate: if visible == 0 {
            0.0
        } else {
            found as f64 / visible as f64
        },
        false_detections: results.iter().map(|r| r.false_detections).sum(),
        found_partly_hidden: results.iter().map(|r| r.found_partly_hidden).sum(),
        position_error_median_mm: quantile(&pos, 0.5),
        position_error_max_mm: pos.last().copied(),
        yaw_error_median_deg: quantile(&yaw, 0.5),
        yaw_error_max_deg: yaw.last().copied(),
        detect_median_ms: quantile(&times, 0.5),
        detect_max_ms: times.last().copied(),
    }
}
