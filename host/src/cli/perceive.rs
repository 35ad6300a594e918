//! `twinarm perceive`: a scene from a camera image. Markers are detected,
//! posed and turned into a scene (JSON on stdout, the format of scene files);
//! refused markers and missing objects are reported on stderr, one line each.

use std::io::Write;
use std::path::PathBuf;

use crate::cli::cell_arg::{CellArg, SceneCmdError};
use crate::cli::{CmdError, Output};
use crate::input::InputError;
use crate::perception::camera::{self, CameraModel};
use crate::perception::detect::{DetectorParams, detect};
use crate::perception::image_input;
use crate::perception::marker_map::{self, MarkerMap};
use crate::perception::scene_from_markers::{AcceptParams, perceive};
use crate::scene_file;

/// Arguments of `twinarm perceive`.
#[derive(Debug, clap::Args)]
pub(crate) struct PerceiveArgs {
    /// The camera image (PNG, the camera's resolution)
    #[arg(long, value_name = "FILE")]
    image: PathBuf,
    #[command(flatten)]
    optics: OpticsArgs,
    #[command(flatten)]
    cell: CellArg,
}

/// The camera and marker-map options shared by `perceive` and `render`.
#[derive(Debug, clap::Args)]
pub(crate) struct OpticsArgs {
    /// The camera: `front`, `rear` (built-in copies of assets/cameras/*.toml) or a camera file
    #[arg(long, value_name = "NAME|FILE", default_value = "front")]
    camera: String,
    /// The marker map (TOML, the format of assets/cameras/markers.toml); default: the built-in copy
    #[arg(long, value_name = "FILE")]
    markers: Option<PathBuf>,
}

impl OpticsArgs {
    pub(crate) fn load(&self, cell: &twinarm_shared::CellSpec) -> Result<(CameraModel, MarkerMap), CmdError> {
        let cam = camera::named_or_file(&self.camera).map_err(|e| InputError::new("--camera", e.to_string()))?;
        let map = match &self.markers {
            Some(p) => marker_map::load(p, cell),
            None => marker_map::builtin(cell),
        }
        .map_err(|e| InputError::new("--markers", e.to_string()))?;
        Ok((cam, map))
    }
}

pub(crate) fn run(args: &PerceiveArgs) -> Result<Output, CmdError> {
    let cell = args.cell.load().map_err(SceneCmdError::from)?;
    let (cam, map) = args.optics.load(&cell)?;
    let gray = image_input::load_gray(&args.image, cam.size_px(), &cam.name)
        .map_err(|e| InputError::new("--image", e.to_string()))?;
    let detections = detect(&gray, &map.dictionary, &DetectorParams::default(), Some(&cam));
    let perceived = perceive(&detections, &cam, &map, &cell, &AcceptParams::default());
    let mut err = std::io::stderr().lock();
    for r in &perceived.refused {
        let _ = writeln!(err, "twinarm: perceive: {r}");
    }
    for m in &perceived.missing {
        let id = map.for_object(*m).map_or(0, |e| e.id);
        let _ = writeln!(err, "twinarm: perceive: missing: {m} (marker {id}) not seen");
    }
    // the scene is built from accepted, non-overlapping, on-table poses; the
    // validation is the last guard, as for any scene file
    perceived
        .scene
        .validate(&cell)
        .map_err(|e| InputError::new("--image", format!("the perceived scene is refused: {e}")))?;
    let json = scene_file::to_json(&perceived.scene).map_err(|e| CmdError::Output(e.to_string()))?;
    Ok(Output { json, exit_code: 0 })
}
