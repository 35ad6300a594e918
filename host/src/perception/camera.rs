//! The camera model: pinhole intrinsics, Brown-Conrady distortion (OpenCV's
//! k1 k2 p1 p2 k3) and the extrinsic pose in the world frame, read from a
//! TOML file (`assets/cameras/*.toml`) with validation.
//!
//! Pixel coordinates follow OpenCV: the centre of pixel (u, v) is at (u, v).
//! The camera frame is OpenCV's: x right, y down, z along the optical axis.

use std::io;
use std::path::{Path, PathBuf};

use nalgebra::{Matrix3, Vector2, Vector3};

use crate::robot_file::{Location, one_line};

/// The front camera file shipped in `assets/cameras/front.toml`.
pub const FRONT_TOML: &str = include_str!("../../../assets/cameras/front.toml");
/// The rear camera file shipped in `assets/cameras/rear.toml`.
pub const REAR_TOML: &str = include_str!("../../../assets/cameras/rear.toml");

/// Largest image side accepted, pixels.
pub const MAX_SIDE_PX: u32 = 8192;

/// The camera file as written.
#[derive(Clone, Debug, PartialEq, serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct CameraFile {
    name: String,
    intrinsics: Intrinsics,
    distortion: Distortion,
    extrinsics: Extrinsics,
}

/// Pinhole intrinsics.
#[derive(Clone, Copy, Debug, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct Intrinsics {
    /// Image width, pixels.
    pub width_px: u32,
    /// Image height, pixels.
    pub height_px: u32,
    /// Focal length along x, pixels.
    pub fx_px: f64,
    /// Focal length along y, pixels.
    pub fy_px: f64,
    /// Principal point x, pixels.
    pub cx_px: f64,
    /// Principal point y, pixels.
    pub cy_px: f64,
}

/// Brown-Conrady distortion coefficients, OpenCV's order and meaning.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct Distortion {
    /// Radial r^2.
    pub k1: f64,
    /// Radial r^4.
    pub k2: f64,
    /// Tangential 1.
    pub p1: f64,
    /// Tangential 2.
    pub p2: f64,
    /// Radial r^6.
    pub k3: f64,
}

/// The camera's pose in the world frame.
#[derive(Clone, Copy, Debug, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct Extrinsics {
    /// Optical centre, metres.
    pub position_m: [f64; 3],
    /// Heading of the optical axis in the table plane, from +x towards +y, degrees.
    pub yaw_deg: f64,
    /// Tilt of the optical axis below the horizontal, degrees.
    pub pitch_deg: f64,
    /// Rotation about the optical axis, degrees.
    pub roll_deg: f64,
}

/// A validated camera.
#[derive(Clone, Debug, PartialEq)]
pub struct CameraModel {
    /// Its name (`front`, `rear`).
    pub name: String,
    /// Intrinsics.
    pub intrinsics: Intrinsics,
    /// Distortion.
    pub distortion: Distortion,
    /// Extrinsics as written.
    pub extrinsics: Extrinsics,
    /// Columns: the camera's x, y, z axes in the world frame.
    pub world_from_camera: Matrix3<f64>,
    /// Optical centre in the world, metres.
    pub position_m: Vector3<f64>,
}

/// Why a camera file was refused. Every variant names the file.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum CameraFileError {
    /// The file could not be read.
    #[error("camera file {}: cannot read it: {source}", .path.display())]
    Read {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        source: io::Error,
    },
    /// Not TOML, or a field missing, unknown or mistyped.
    #[error("camera file {}{location}: {message}", .path.display())]
    Parse {
        /// The file.
        path: PathBuf,
        /// Where, when known.
        location: Location,
        /// What is wrong.
        message: String,
    },
    /// A value is refused.
    #[error("camera file {}: {field}: {message}", .path.display())]
    Invalid {
        /// The file.
        path: PathBuf,
        /// The field, e.g. `intrinsics.fx_px`.
        field: &'static str,
        /// Why.
        message: String,
    },
}

/// Reads and validates the camera file at `path`.
pub fn load(path: &Path) -> Result<CameraModel, CameraFileError> {
    let text = crate::bounded_read::read_text_file(path).map_err(|source| CameraFileError::Read {
        path: path.into(),
        source,
    })?;
    parse(&text, path)
}

/// The camera named `name` (`front` or `rear`: the built-in copies of the
/// shipped files), or else the camera file at path `name`.
pub fn named_or_file(name: &str) -> Result<CameraModel, CameraFileError> {
    match name {
        "front" => parse(FRONT_TOML, Path::new("assets/cameras/front.toml")),
        "rear" => parse(REAR_TOML, Path::new("assets/cameras/rear.toml")),
        path => load(Path::new(path)),
    }
}

/// Parses and validates camera-file `text`; `path` is only used in errors.
pub fn parse(text: &str, path: &Path) -> Result<CameraModel, CameraFileError> {
    let file: CameraFile = toml::from_str(text).map_err(|e| CameraFileError::Parse {
        path: path.into(),
        location: e.span().map(|s| Location::at(text, s.start)).unwrap_or_default(),
        message: one_line(e.message()),
    })?;
    crate::toml_strict::exact_lengths::<CameraFile>(text).map_err(|message| CameraFileError::Parse {
        path: path.into(),
        location: Location::default(),
        message,
    })?;
    let invalid = |field: &'static str, message: String| CameraFileError::Invalid {
        path: path.into(),
        field,
        message,
    };
    let i = &file.intrinsics;
    for (field, v) in [
        ("intrinsics.width_px", i.width_px),
        ("intrinsics.height_px", i.height_px),
    ] {
        if v == 0 || v > MAX_SIDE_PX {
            return Err(invalid(field, format!("{v} is not in 1..={MAX_SIDE_PX}")));
        }
    }
    for (field, v) in [("intrinsics.fx_px", i.fx_px), ("intrinsics.fy_px", i.fy_px)] {
        if !v.is_finite() || v <= 0.0 {
            return Err(invalid(field, format!("{v} must be a finite number greater than zero")));
        }
    }
    for (field, v, side) in [
        ("intrinsics.cx_px", i.cx_px, i.width_px),
        ("intrinsics.cy_px", i.cy_px, i.height_px),
    ] {
        if !v.is_finite() || v < 0.0 || v > f64::from(side) {
            return Err(invalid(field, format!("{v} is not inside the image (0..={side})")));
        }
    }
    let d = &file.distortion;
    for (field, v) in [
        ("distortion.k1", d.k1),
        ("distortion.k2", d.k2),
        ("distortion.p1", d.p1),
        ("distortion.p2", d.p2),
        ("distortion.k3", d.k3),
    ] {
        if !v.is_finite() || v.abs() > 10.0 {
            return Err(invalid(field, format!("{v} is not a finite number within +-10")));
        }
    }
    let e = &file.extrinsics;
    if e.position_m.iter().any(|v| !v.is_finite() || v.abs() > 100.0) {
        return Err(invalid(
            "extrinsics.position_m",
            "values must be finite, within +-100 m".into(),
        ));
    }
    for (field, v) in [
        ("extrinsics.yaw_deg", e.yaw_deg),
        ("extrinsics.pitch_deg", e.pitch_deg),
        ("extrinsics.roll_deg", e.roll_deg),
    ] {
        if !v.is_finite() || v.abs() > 360.0 {
            return Err(invalid(
                field,
                format!("{v} is not a finite angle within +-360 degrees"),
            ));
        }
    }
    if e.pitch_deg.abs() >= 90.0 {
        return Err(invalid(
            "extrinsics.pitch_deg",
            format!(
                "{} must be strictly between -90 and 90 (the heading is undefined straight down)",
                e.pitch_deg
            ),
        ));
    }
    let cam = CameraModel::new(file.name, *i, *d, *e);
    // the distortion must be invertible over the image: undistort(distort(x)) = x
    for (u, v) in [
        (0.0, 0.0),
        (f64::from(i.width_px), 0.0),
        (0.0, f64::from(i.height_px)),
        (f64::from(i.width_px), f64::from(i.height_px)),
        (f64::from(i.width_px) / 2.0, 0.0),
        (0.0, f64::from(i.height_px) / 2.0),
    ] {
        let n = cam.undistort_px(Vector2::new(u, v));
        let back = cam.normalized_to_px(n);
        if !(back - Vector2::new(u, v)).norm().is_finite() || (back - Vector2::new(u, v)).norm() > 1e-3 {
            return Err(invalid(
                "distortion",
                format!(
                    "the distortion cannot be inverted at pixel ({u}, {v}) of the image (the lens model folds over)"
                ),
            ));
        }
    }
    Ok(cam)
}

impl CameraModel {
    /// A camera from its parts (no validation; [`parse`] validates).
    pub fn new(name: String, intrinsics: Intrinsics, distortion: Distortion, extrinsics: Extrinsics) -> Self {
        let (yaw, pitch, roll) = (
            extrinsics.yaw_deg.to_radians(),
            extrinsics.pitch_deg.to_radians(),
            extrinsics.roll_deg.to_radians(),
        );
        let f = Vector3::new(pitch.cos() * yaw.cos(), pitch.cos() * yaw.sin(), -pitch.sin());
        let r0 = Vector3::new(yaw.sin(), -yaw.cos(), 0.0);
        let d0 = f.cross(&r0);
        let (s, c) = roll.sin_cos();
        let r = r0 * c + d0 * s;
        let d = d0 * c - r0 * s;
        Self {
            name,
            intrinsics,
            distortion,
            extrinsics,
            world_from_camera: Matrix3::from_columns(&[r, d, f]),
            position_m: Vector3::from(extrinsics.position_m),
        }
    }

    /// Image size, pixels.
    pub fn size_px(&self) -> (u32, u32) {
        (self.intrinsics.width_px, self.intrinsics.height_px)
    }

    /// Applies the distortion to normalized (undistorted) image coordinates.
    pub fn distort(&self, n: Vector2<f64>) -> Vector2<f64> {
        let Distortion { k1, k2, p1, p2, k3 } = self.distortion;
        let (x, y) = (n.x, n.y);
        let r2 = x * x + y * y;
        let radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3));
        Vector2::new(
            x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x),
            y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y,
        )
    }

    /// The Jacobian of [`Self::distort`] at `n`.
    pub fn distortion_jacobian(&self, n: Vector2<f64>) -> nalgebra::Matrix2<f64> {
        let Distortion { k1, k2, p1, p2, k3 } = self.distortion;
        let (x, y) = (n.x, n.y);
        let r2 = x * x + y * y;
        let radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3));
        let dr = k1 + r2 * (2.0 * k2 + 3.0 * k3 * r2);
        let xy = 2.0 * x * y * dr + 2.0 * p1 * x + 2.0 * p2 * y;
        nalgebra::Matrix2::new(
            radial + 2.0 * x * x * dr + 2.0 * p1 * y + 6.0 * p2 * x,
            xy,
            xy,
            radial + 2.0 * y * y * dr + 6.0 * p1 * y + 2.0 * p2 * x,
        )
    }

    /// Normalized (undistorted) coordinates to pixels, through the distortion.
    pub fn normalized_to_px(&self, n: Vector2<f64>) -> Vector2<f64> {
        let d = self.distort(n);
        let i = &self.intrinsics;
        Vector2::new(i.fx_px * d.x + i.cx_px, i.fy_px * d.y + i.cy_px)
    }

    /// A pixel to normalized (undistorted) coordinates: Gauss-Newton on the
    /// distortion, starting from the distorted coordinates.
    pub fn undistort_px(&self, px: Vector2<f64>) -> Vector2<f64> {
        let i = &self.intrinsics;
        let target = Vector2::new((px.x - i.cx_px) / i.fx_px, (px.y - i.cy_px) / i.fy_px);
        let mut n = target;
        for _ in 0..12 {
            let f = self.distort(n) - target;
            if f.norm() < 1e-14 {
                break;
            }
            let j = self.distortion_jacobian(n);
            match j.try_inverse() {
                Some(inv) => n -= inv * f,
                None => break,
            }
        }
        n
    }

    /// A world point in the camera frame.
    pub fn world_to_camera(&self, p_world: Vector3<f64>) -> Vector3<f64> {
        self.world_from_camera.transpose() * (p_world - self.position_m)
    }

    /// Projects a world point to pixels; `None` behind the camera.
    pub fn project(&self, p_world: Vector3<f64>) -> Option<Vector2<f64>> {
        let c = self.world_to_camera(p_world);
        if c.z <= 1e-9 {
            return None;
        }
        Some(self.normalized_to_px(Vector2::new(c.x / c.z, c.y / c.z)))
    }

    /// The unit ray through a pixel, in the world frame (from [`Self::position_m`]).
    pub fn ray_world(&self, px: Vector2<f64>) -> Vector3<f64> {
        let n = self.undistort_px(px);
        (self.world_from_camera * Vector3::new(n.x, n.y, 1.0)).normalize()
    }

    /// True when `px` is inside the image with `margin_px` to spare.
    pub fn in_image(&self, px: Vector2<f64>, margin_px: f64) -> bool {
        let (w, h) = self.size_px();
        px.x >= margin_px
            && px.y >= margin_px
            && px.x <= f64::from(w) - 1.0 - margin_px
            && px.y <= f64::from(h) - 1.0 - margin_px
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

    use super::*;

    fn err(text: &str) -> String {
        parse(text, Path::new("bad.toml")).unwrap_err().to_string()
    }

    #[test]
    fn the_shipped_cameras_load_and_see_their_areas() {
        let front = named_or_file("front").unwrap();
        let rear = named_or_file("rear").unwrap();
        assert_eq!(front.size_px(), (1280, 720));
        // the picking area, grown by a cube's half size, floor to obstacle tops
        for x in [-0.265, 0.0, 0.265] {
            for y in [0.335, 0.45, 0.565] {
                for z in [0.0, 0.06, 0.09] {
                    let px = front.project(Vector3::new(x, y, z)).unwrap();
                    assert!(front.in_image(px, 20.0), "front: ({x}, {y}, {z}) at {px:?}");
                }
            }
        }
        // the place area: 5 cm around the target, floor to a cube's top
        for x in [-0.065, 0.0, 0.065] {
            for y in [-0.565, -0.5, -0.435] {
                for z in [0.0, 0.06] {
                    let px = rear.project(Vector3::new(x, y, z)).unwrap();
                    assert!(rear.in_image(px, 100.0), "rear: ({x}, {y}, {z}) at {px:?}");
                }
            }
        }
    }

    #[test]
    fn projection_and_ray_agree_and_undistort_inverts_distort() {
        let cam = named_or_file("front").unwrap();
        for (u, v) in [(0.0, 0.0), (640.0, 360.0), (1279.0, 719.0), (100.0, 650.0)] {
            let px = Vector2::new(u, v);
            let ray = cam.ray_world(px);
            let p = cam.position_m + ray * 0.8;
            let back = cam.project(p).unwrap();
            assert!((back - px).norm() < 1e-6, "{px:?} -> {back:?}");
        }
    }

    #[test]
    fn the_distortion_jacobian_matches_finite_differences() {
        let cam = named_or_file("rear").unwrap();
        for n in [
            Vector2::new(0.3, -0.2),
            Vector2::new(-0.5, 0.35),
            Vector2::new(0.0, 0.0),
        ] {
            let h = 1e-6;
            let jx = (cam.distort(n + Vector2::new(h, 0.0)) - cam.distort(n - Vector2::new(h, 0.0))) / (2.0 * h);
            let jy = (cam.distort(n + Vector2::new(0.0, h)) - cam.distort(n - Vector2::new(0.0, h))) / (2.0 * h);
            let j = cam.distortion_jacobian(n);
            assert!(
                (j.column(0) - jx).norm() < 1e-7 && (j.column(1) - jy).norm() < 1e-7,
                "{n:?}"
            );
        }
    }

    #[test]
    fn the_optical_axis_is_the_camera_z_and_looks_down() {
        let cam = named_or_file("front").unwrap();
        let z = cam.world_from_camera.column(2);
        assert!(z.z < -0.7);
        let r = cam.world_from_camera;
        assert!((r.transpose() * r - Matrix3::identity()).norm() < 1e-12);
        assert!((r.determinant() - 1.0).abs() < 1e-12);
    }

    #[test]
    fn bad_camera_files_name_file_and_field() {
        let e = err(&FRONT_TOML.replacen("fx_px = 920.7", "fx_px = -1.0", 1));
        assert!(e.contains("camera file bad.toml: intrinsics.fx_px:"), "{e}");
        let e = err(&FRONT_TOML.replacen("width_px = 1280", "width_px = 0", 1));
        assert!(e.contains("intrinsics.width_px"), "{e}");
        let e = err(&FRONT_TOML.replacen("cx_px = 635.6", "cx_px = 5000.0", 1));
        assert!(e.contains("intrinsics.cx_px"), "{e}");
        let e = err(&FRONT_TOML.replacen("pitch_deg = 55.0", "pitch_deg = 90.0", 1));
        assert!(e.contains("extrinsics.pitch_deg"), "{e}");
        let e = err(&FRONT_TOML.replacen("k1 = 0.10", "k1 = -3.0", 1));
        assert!(e.contains("distortion: the distortion cannot be inverted"), "{e}");
        let e = err(&FRONT_TOML.replacen("k2 = -0.22", "k2 = \"x\"", 1));
        assert!(e.contains("bad.toml, line") && e.contains("invalid type"), "{e}");
        let e = err(&FRONT_TOML.replacen("k3 = 0.09", "k3 = 0.09\nk4 = 0.0", 1));
        assert!(e.contains("unknown field `k4`"), "{e}");
        let e = load(Path::new("/nonexistent/cam.toml")).unwrap_err().to_string();
        assert!(e.contains("camera file /nonexistent/cam.toml: cannot read it"), "{e}");
    }
}
