//! `twinarm bench perception`: perception measured on rendered images of the
//! standard groups (1280x720): detection rate, false detections, position and
//! yaw errors against the ground truth, detection time per image; with
//! `--curves`, the same against sensor noise, blur and JPEG compression.

use serde::Serialize;
use twinarm_shared::PAPER_CELL;

use crate::cli::{CmdError, Output};
use crate::input::InputError;
use crate::perception::camera;
use crate::perception::detect::DetectorParams;
use crate::perception::evaluate::{Figures, ImageResult, evaluate_groups};
use crate::perception::marker_map;
use crate::perception::render::RenderOptions;

/// Arguments of `twinarm bench perception`.
#[derive(Debug, clap::Args)]
pub(crate) struct BenchPerceptionArgs {
    /// Standard groups rendered (group g is scene seed g)
    #[arg(long, default_value_t = 10, value_parser = clap::value_parser!(u64).range(1..=100))]
    groups: u64,
    /// The camera: front, rear, or a camera file
    #[arg(long, default_value = "front")]
    camera: String,
    /// Detections timed per image (the median is kept)
    #[arg(long, default_value_t = 5, value_parser = clap::value_parser!(u64).range(1..=100))]
    repeats: u64,
    /// Also measure against noise, blur and JPEG quality (slower)
    #[arg(long)]
    curves: bool,
    /// Adaptive-threshold window sides, pixels, comma-separated
    #[arg(long, value_name = "W,...", default_value = "13")]
    windows: String,
    /// A foreground pixel must be darker than this share of its window's mean (1 = OpenCV's rule alone)
    #[arg(long, value_name = "R", default_value_t = 1.0)]
    foreground_ratio: f64,
    /// Print every image's outcome too
    #[arg(long)]
    per_image: bool,
}

#[derive(Serialize)]
struct CurvePoint {
    noise_sigma: f64,
    blur_sigma_px: f64,
    #[serde(skip_serializing_if = "Option::is_none")]
    jpeg_quality: Option<u8>,
    detection_rate: f64,
    false_detections: usize,
    position_error_median_mm: Option<f64>,
    yaw_error_median_deg: Option<f64>,
}

#[derive(Serialize)]
struct Json {
    camera: String,
    width_px: u32,
    height_px: u32,
    groups: u64,
    noise_sigma: f64,
    blur_sigma_px: f64,
    figures: Figures,
    #[serde(skip_serializing_if = "Vec::is_empty")]
    noise_curve: Vec<CurvePoint>,
    #[serde(skip_serializing_if = "Vec::is_empty")]
    blur_curve: Vec<CurvePoint>,
    #[serde(skip_serializing_if = "Vec::is_empty")]
    jpeg_curve: Vec<CurvePoint>,
    #[serde(skip_serializing_if = "Vec::is_empty")]
    images: Vec<ImageResult>,
}

pub(crate) fn run(args: &BenchPerceptionArgs) -> Result<Output, CmdError> {
    let cam = camera::named_or_file(&args.camera).map_err(|e| InputError::new("--camera", e.to_string()))?;
    let map = marker_map::builtin(&PAPER_CELL).map_err(|e| InputError::new("--markers", e.to_string()))?;
    let mut detector = DetectorParams::default();
    detector.candidates.threshold_windows_px = args
        .windows
        .split(',')
        .map(|w| match w.trim().parse::<u32>() {
            Ok(v) if (3..=255).contains(&v) && v % 2 == 1 => Ok(v),
            _ => Err(InputError::new(
                "--windows",
                format!("`{w}` is not an odd number in 3..=255"),
            )),
        })
        .collect::<Result<Vec<u32>, InputError>>()?;
    if !(args.foreground_ratio > 0.0 && args.foreground_ratio <= 1.0) {
        return Err(InputError::new(
            "--foreground-ratio",
            format!("{} is not in (0, 1]", args.foreground_ratio),
        )
        .into());
    }
    detector.candidates.max_foreground_ratio = args.foreground_ratio;
    let options = RenderOptions::default();
    let run = |o: &RenderOptions, jpeg_quality: Option<u8>, repeats: usize| {
        evaluate_groups(
            &PAPER_CELL,
            &cam,
            &map,
            args.groups,
            o,
            jpeg_quality,
            &detector,
            repeats,
        )
        .map_err(|e| CmdError::from(InputError::new("--groups", e.to_string())))
    };
    let (figures, per_image) = run(&options, None, args.repeats as usize)?;
    let per_image = if args.per_image { per_image } else { Vec::new() };
    let mut noise_curve = Vec::new();
    let mut blur_curve = Vec::new();
    let mut jpeg_curve = Vec::new();
    if args.curves {
        let point_jpeg = |o: RenderOptions, jpeg_quality: Option<u8>| -> Result<CurvePoint, CmdError> {
            let (f, _) = run(&o, jpeg_quality, 1)?;
            Ok(CurvePoint {
                noise_sigma: o.noise_sigma,
                blur_sigma_px: o.blur_sigma_px,
                jpeg_quality,
                detection_rate: f.detection_rate,
                false_detections: f.false_detections,
                position_error_median_mm: f.position_error_median_mm,
                yaw_error_median_deg: f.yaw_error_median_deg,
            })
        };
        let point = |o: RenderOptions| point_jpeg(o, None);
        for noise_sigma in [0.0, 2.0, 5.0, 10.0, 20.0, 30.0] {
            noise_curve.push(point(RenderOptions { noise_sigma, ..options })?);
        }
        for blur_sigma_px in [0.0, 0.6, 1.0, 1.5, 2.0, 3.0] {
            blur_curve.push(point(RenderOptions {
                blur_sigma_px,
                ..options
            })?);
        }
        for quality in [95, 90, 80, 70, 60, 50] {
            jpeg_curve.push(point_jpeg(options, Some(quality))?);
        }
    }
    let (w, h) = cam.size_px();
    Output::json(
        &Json {
            camera: cam.name.clone(),
            width_px: w,
            height_px: h,
            groups: args.groups,
            noise_sigma: options.noise_sigma,
            blur_sigma_px: options.blur_sigma_px,
            figures,
            noise_curve,
            blur_curve,
            jpeg_curve,
            images: per_image,
        },
        0,
    )
}
