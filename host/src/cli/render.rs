//! `twinarm render`: a synthetic camera image of a scene file, PNG on stdout.

use std::path::PathBuf;

use crate::cli::CmdError;
use crate::cli::cell_arg::{CellArg, SceneCmdError};
use crate::cli::perceive::OpticsArgs;
use crate::input::InputError;
use crate::perception::image_input::encode_png;
use crate::perception::jpeg;
use crate::perception::render::{RenderOptions, render};
use crate::scene_file;

/// Arguments of `twinarm render`.
#[derive(Debug, clap::Args)]
pub(crate) struct RenderArgs {
    /// The scene file (JSON, as `twinarm scene generate` prints it)
    #[arg(long, value_name = "FILE")]
    scene: PathBuf,
    #[command(flatten)]
    optics: OpticsArgs,
    #[command(flatten)]
    cell: CellArg,
    /// Seed of the lighting, texture, occluder and noise
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Sensor noise, standard deviation in grey levels
    #[arg(long, value_name = "SIGMA", default_value_t = 2.0)]
    noise: f64,
    /// Optical blur, Gaussian standard deviation in pixels
    #[arg(long, value_name = "SIGMA_PX", default_value_t = 0.6)]
    blur: f64,
    /// Fixed lighting instead of the seed's variation
    #[arg(long)]
    fixed_lighting: bool,
    /// Put a part of the arm over the view
    #[arg(long)]
    occlude: bool,
    /// Write a grey image instead of colour
    #[arg(long)]
    gray: bool,
    /// Compress the image as a JPEG at this quality (1..=100) and write what decodes, as a streaming camera's frame
    #[arg(long, value_name = "Q", value_parser = clap::value_parser!(u8).range(1..=100))]
    jpeg_quality: Option<u8>,
}

/// The PNG bytes of the rendered image.
pub(crate) fn run(args: &RenderArgs) -> Result<Vec<u8>, CmdError> {
    for (arg, v, max) in [("--noise", args.noise, 100.0), ("--blur", args.blur, 20.0)] {
        if !v.is_finite() || !(0.0..=max).contains(&v) {
            return Err(InputError::new(arg, format!("{v} is not in 0..={max}")).into());
        }
    }
    let cell = args.cell.load().map_err(SceneCmdError::from)?;
    let (cam, map) = args.optics.load(&cell)?;
    let scene = scene_file::load(&args.scene, &cell).map_err(SceneCmdError::from)?;
    let options = RenderOptions {
        seed: args.seed,
        noise_sigma: args.noise,
        blur_sigma_px: args.blur,
        lighting_variation: if args.fixed_lighting { 0.0 } else { 1.0 },
        occlusion: args.occlude,
        ..RenderOptions::default()
    };
    let rgb = render(&scene, &cell, &cam, &map, &options);
    let rgb = match args.jpeg_quality {
        Some(q) => jpeg::round_trip(&rgb, q).map_err(|e| CmdError::Output(e.to_string()))?,
        None => rgb,
    };
    let rgb = image::DynamicImage::ImageRgb8(rgb);
    let img = if args.gray {
        image::DynamicImage::ImageLuma8(rgb.to_luma8())
    } else {
        rgb
    };
    encode_png(&img).map_err(|e| CmdError::Output(e.to_string()))
}
