//! The marker map: marker id -> the object it is on (cube k or obstacle j),
//! its side length, the face it is on and its centre in the object's frame,
//! read from TOML (`assets/cameras/markers.toml`) and checked against the
//! cell's object sizes: the cube size, and each obstacle's block size from the
//! cell's obstacle-block table ([`CellSpec::obstacle_block_size_m`]).

use std::path::{Path, PathBuf};

use nalgebra::{Matrix3, Vector3};
use twinarm_shared::CellSpec;

use crate::perception::dictionary::{Dictionary, DictionaryName};
use crate::robot_file::{Location, one_line};

/// The marker map shipped in `assets/cameras/markers.toml`.
pub const MARKERS_TOML: &str = include_str!("../../../assets/cameras/markers.toml");

/// Most markers a map holds.
pub const MAX_MARKERS: usize = 64;

/// What a marker is on.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, serde::Deserialize, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum ObjectKind {
    /// A target cube, by its scene id.
    Cube,
    /// An obstacle, by its index in the scene.
    Obstacle,
}

/// An object of the cell: kind and index.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct ObjectRef {
    /// Cube or obstacle.
    pub kind: ObjectKind,
    /// Cube id, or obstacle index.
    pub index: u8,
}

impl core::fmt::Display for ObjectRef {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self.kind {
            ObjectKind::Cube => write!(f, "cube {}", self.index),
            ObjectKind::Obstacle => write!(f, "obstacle {}", self.index),
        }
    }
}

/// The face of an object's box a marker is on, in the object's own frame.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Deserialize, serde::Serialize)]
pub enum Face {
    /// The top (+z).
    #[serde(rename = "top")]
    Top,
    /// The +x side.
    #[serde(rename = "+x")]
    PlusX,
    /// The -x side.
    #[serde(rename = "-x")]
    MinusX,
    /// The +y side.
    #[serde(rename = "+y")]
    PlusY,
    /// The -y side.
    #[serde(rename = "-y")]
    MinusY,
}

impl Face {
    /// Columns: the marker's x (right), y (towards its top row) and z (out of
    /// the face) axes in the object frame (OpenCV's marker frame).
    pub fn object_from_marker(self) -> Matrix3<f64> {
        let (x, y, z) = match self {
            Self::Top => (Vector3::x(), Vector3::y(), Vector3::z()),
            Self::PlusX => (Vector3::y(), Vector3::z(), Vector3::x()),
            Self::MinusX => (-Vector3::y(), Vector3::z(), -Vector3::x()),
            Self::PlusY => (-Vector3::x(), Vector3::z(), Vector3::y()),
            Self::MinusY => (Vector3::x(), Vector3::z(), -Vector3::y()),
        };
        Matrix3::from_columns(&[x, y, z])
    }
}

#[derive(Clone, Debug, serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct MapFile {
    dictionary: DictionaryName,
    marker: Vec<MarkerEntry>,
}

/// One marker of the map.
#[derive(Clone, Copy, Debug, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct MarkerEntry {
    /// Id in the dictionary.
    pub id: u16,
    /// Cube or obstacle.
    pub object: ObjectKind,
    /// Cube id or obstacle index.
    pub index: u8,
    /// Side of the black square, metres.
    pub side_m: f64,
    /// The face it is on.
    pub face: Face,
    /// Its centre in the object frame, metres.
    pub offset_m: [f64; 3],
}

impl MarkerEntry {
    /// The object it is on.
    pub fn object_ref(&self) -> ObjectRef {
        ObjectRef {
            kind: self.object,
            index: self.index,
        }
    }

    /// A point given in the marker frame (metres), in the object frame.
    pub fn marker_to_object(&self, p_marker: Vector3<f64>) -> Vector3<f64> {
        self.face.object_from_marker() * p_marker + Vector3::from(self.offset_m)
    }

    /// The four corners in the marker frame, OpenCV's order: top-left,
    /// top-right, bottom-right, bottom-left (x right, y up).
    pub fn corners_marker(&self) -> [Vector3<f64>; 4] {
        let h = self.side_m / 2.0;
        [
            Vector3::new(-h, h, 0.0),
            Vector3::new(h, h, 0.0),
            Vector3::new(h, -h, 0.0),
            Vector3::new(-h, -h, 0.0),
        ]
    }
}

/// A validated marker map.
#[derive(Clone, Debug)]
pub struct MarkerMap {
    /// The dictionary the markers come from.
    pub dictionary: Dictionary,
    /// The markers, in file order.
    pub markers: Vec<MarkerEntry>,
}

/// Why a marker map was refused. Every variant names the file.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum MarkerMapError {
    /// The file could not be read.
    #[error("marker map {}: cannot read it: {source}", .path.display())]
    Read {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// Not TOML, or a field missing, unknown or mistyped.
    #[error("marker map {}{location}: {message}", .path.display())]
    Parse {
        /// The file.
        path: PathBuf,
        /// Where, when known.
        location: Location,
        /// What is wrong.
        message: String,
    },
    /// A marker is refused.
    #[error("marker map {}: marker[{index}] (id {id}): {message}", .path.display())]
    Invalid {
        /// The file.
        path: PathBuf,
        /// Its position in the file.
        index: usize,
        /// Its id.
        id: u16,
        /// Why.
        message: String,
    },
}

/// Reads and validates the marker map at `path` for `cell`.
pub fn load(path: &Path, cell: &CellSpec) -> Result<MarkerMap, MarkerMapError> {
    let text = crate::bounded_read::read_text_file(path).map_err(|source| MarkerMapError::Read {
        path: path.into(),
        source,
    })?;
    parse(&text, path, cell)
}

/// The built-in copy of the shipped map.
pub fn builtin(cell: &CellSpec) -> Result<MarkerMap, MarkerMapError> {
    parse(MARKERS_TOML, Path::new("assets/cameras/markers.toml"), cell)
}

/// The size x, y, z of `object`'s box in `cell`, metres: the cube size, or
/// obstacle j's block size from the cell's table (the cell's obstacle size
/// when the table does not list j).
pub fn object_size_m(cell: &CellSpec, object: ObjectRef) -> [f64; 3] {
    let s = match object.kind {
        ObjectKind::Cube => cell.cube_size_m,
        ObjectKind::Obstacle => cell.obstacle_block_size_m(usize::from(object.index)),
    };
    [f64::from(s[0]), f64::from(s[1]), f64::from(s[2])]
}

/// Parses and validates marker-map `text` for `cell`; `path` is for errors.
pub fn parse(text: &str, path: &Path, cell: &CellSpec) -> Result<MarkerMap, MarkerMapError> {
    let file: MapFile = toml::from_str(text).map_err(|e| MarkerMapError::Parse {
        path: path.into(),
        location: e.span().map(|s| Location::at(text, s.start)).unwrap_or_default(),
        message: one_line(e.message()),
    })?;
    crate::toml_strict::exact_lengths::<MapFile>(text).map_err(|message| MarkerMapError::Parse {
        path: path.into(),
        location: Location::default(),
        message,
    })?;
    let dictionary = Dictionary::predefined(file.dictionary);
    if file.marker.len() > MAX_MARKERS {
        return Err(MarkerMapError::Parse {
            path: path.into(),
            location: Location::default(),
            message: format!(
                "{} markers is more than the {MAX_MARKERS} a map may hold",
                file.marker.len()
            ),
        });
    }
    for (k, m) in file.marker.iter().enumerate() {
        let invalid = |message: String| MarkerMapError::Invalid {
            path: path.into(),
            index: k,
            id: m.id,
            message,
        };
        if usize::from(m.id) >= dictionary.len() {
            return Err(invalid(format!(
                "{} has only ids 0..{}",
                dictionary.name,
                dictionary.len() - 1
            )));
        }
        if let Some(j) = file.marker[..k].iter().position(|o| o.id == m.id) {
            return Err(invalid(format!("the id is used twice (also marker[{j}])")));
        }
        if let Some(j) = file.marker[..k].iter().position(|o| o.object_ref() == m.object_ref()) {
            return Err(invalid(format!(
                "{} already carries marker[{j}] (one marker per object)",
                m.object_ref()
            )));
        }
        if !m.side_m.is_finite() || m.side_m <= 0.0 {
            return Err(invalid(format!("side_m = {} must be greater than zero", m.side_m)));
        }
        if m.offset_m.iter().any(|v| !v.is_finite()) {
            return Err(invalid("offset_m: values must be finite".into()));
        }
        let [sx, sy, sz] = object_size_m(cell, m.object_ref());
        let (hx, hy) = (sx / 2.0, sy / 2.0);
        // the face's plane coordinate, and the half extents of the face
        let o = m.offset_m;
        let (normal_value, plane, u, half_u, v, lo_v, hi_v) = match m.face {
            Face::Top => (o[2], sz, o[0], hx, o[1], -hy, hy),
            Face::PlusX => (o[0], hx, o[1], hy, o[2], 0.0, sz),
            Face::MinusX => (o[0], -hx, o[1], hy, o[2], 0.0, sz),
            Face::PlusY => (o[1], hy, o[0], hx, o[2], 0.0, sz),
            Face::MinusY => (o[1], -hy, o[0], hx, o[2], 0.0, sz),
        };
        if (normal_value - plane).abs() > 1e-4 {
            return Err(invalid(format!(
                "offset_m puts the marker centre {normal_value} m off the {} face's plane at {plane} m",
                face_name(m.face)
            )));
        }
        let h = m.side_m / 2.0;
        if u - h < -half_u - 1e-9 || u + h > half_u + 1e-9 || v - h < lo_v - 1e-9 || v + h > hi_v + 1e-9 {
            return Err(invalid(format!(
                "a {} m marker at this offset does not fit on the {} face of the {} m {}",
                m.side_m,
                face_name(m.face),
                format_size(sx, sy, sz),
                m.object_ref()
            )));
        }
    }
    Ok(MarkerMap {
        dictionary,
        markers: file.marker,
    })
}

fn face_name(f: Face) -> &'static str {
    match f {
        Face::Top => "top",
        Face::PlusX => "+x",
        Face::MinusX => "-x",
        Face::PlusY => "+y",
        Face::MinusY => "-y",
    }
}

/// The size as the cell file gives it (f32, shortest form).
fn format_size(x: f64, y: f64, z: f64) -> String {
    format!("{} x {} x {}", x as f32, y as f32, z as f32)
}

impl MarkerMap {
    /// The entry for marker `id`.
    pub fn by_id(&self, id: u16) -> Option<&MarkerEntry> {
        self.markers.iter().find(|m| m.id == id)
    }

    /// The entry on `object`.
    pub fn for_object(&self, object: ObjectRef) -> Option<&MarkerEntry> {
        self.markers.iter().find(|m| m.object_ref() == object)
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

    use super::*;
    use twinarm_shared::PAPER_CELL;

    fn err(text: &str) -> String {
        parse(text, Path::new("m.toml"), &PAPER_CELL).unwrap_err().to_string()
    }

    #[test]
    fn the_shipped_map_lists_the_papers_seven_cubes_and_two_obstacles() {
        let m = builtin(&PAPER_CELL).unwrap();
        assert_eq!(m.dictionary.name, DictionaryName::Dict4x4_50);
        for k in 0..7 {
            let e = m.for_object(ObjectRef {
                kind: ObjectKind::Cube,
                index: k,
            });
            assert_eq!(e.unwrap().id, u16::from(k));
        }
        assert_eq!(m.by_id(41).unwrap().object_ref().to_string(), "obstacle 1");
        // obstacles 0 to 5, each marker on its own block's top face
        for j in 0..6 {
            let o = ObjectRef {
                kind: ObjectKind::Obstacle,
                index: j,
            };
            let e = m.for_object(o).unwrap();
            assert_eq!(e.id, 40 + u16::from(j));
            assert_eq!(e.face, Face::Top);
            assert!((e.offset_m[2] - object_size_m(&PAPER_CELL, o)[2]).abs() < 1e-6, "{o}");
        }
        assert_eq!(m.markers.len(), 13);
    }

    #[test]
    fn an_obstacle_marker_is_checked_against_its_own_blocks_size() {
        // obstacle 2 is 0.036 x 0.072 x 0.081 m in the shipped cell
        let at_the_cells_height =
            MARKERS_TOML.replacen("offset_m = [0.0, 0.0, 0.081]", "offset_m = [0.0, 0.0, 0.09]", 1);
        let e = err(&at_the_cells_height);
        assert!(
            e.contains("marker[9] (id 42): offset_m puts the marker centre 0.09 m off the top face's plane at 0.081"),
            "{e}"
        );
        let too_wide = MARKERS_TOML.replacen(
            "side_m = 0.024\nface = \"top\"\noffset_m = [0.0, 0.0, 0.081]",
            "side_m = 0.04\nface = \"top\"\noffset_m = [0.0, 0.0, 0.081]",
            1,
        );
        let e = err(&too_wide);
        assert!(
            e.contains("(id 42): a 0.04 m marker at this offset does not fit on the top face of the 0.036")
                && e.contains("obstacle 2"),
            "{e}"
        );
        // without the table, obstacle 2 is the cell's block and the shipped map is refused
        let plain = CellSpec {
            obstacle_blocks: twinarm_shared::ObstacleBlocks::EMPTY,
            ..PAPER_CELL
        };
        let e = parse(MARKERS_TOML, Path::new("m.toml"), &plain)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("(id 42): offset_m puts the marker centre 0.081 m off"),
            "{e}"
        );
    }

    #[test]
    fn face_frames_are_right_handed_and_point_out() {
        for f in [Face::Top, Face::PlusX, Face::MinusX, Face::PlusY, Face::MinusY] {
            let r = f.object_from_marker();
            assert!((r.determinant() - 1.0).abs() < 1e-12, "{f:?}");
        }
        assert_eq!(Face::PlusY.object_from_marker().column(2), Vector3::y());
    }

    #[test]
    fn bad_maps_name_the_marker_and_the_problem() {
        let e = err(&MARKERS_TOML.replacen("id = 1\n", "id = 0\n", 1));
        assert!(e.contains("marker[1] (id 0): the id is used twice"), "{e}");
        let e = err(&MARKERS_TOML.replacen("id = 40\n", "id = 50\n", 1));
        assert!(e.contains("(id 50): DICT_4X4_50 has only ids 0..49"), "{e}");
        let e = err(&MARKERS_TOML.replacen("side_m = 0.024", "side_m = 0.04", 1));
        assert!(
            e.contains("marker[0] (id 0): a 0.04 m marker at this offset does not fit"),
            "{e}"
        );
        let e = err(&MARKERS_TOML.replacen("offset_m = [0.0, 0.0, 0.06]", "offset_m = [0.0, 0.0, 0.05]", 1));
        assert!(e.contains("off the top face's plane"), "{e}");
        let e = err(&MARKERS_TOML.replacen("index = 1\n", "index = 0\n", 1));
        assert!(e.contains("cube 0 already carries marker[0]"), "{e}");
        let e = err(&MARKERS_TOML.replacen("face = \"top\"", "face = \"bottom\"", 1));
        assert!(
            e.contains("m.toml, line") && e.contains("unknown variant `bottom`"),
            "{e}"
        );
        let e = err(&MARKERS_TOML.replacen("DICT_4X4_50", "DICT_9X9_50", 1));
        assert!(e.contains("unknown variant `DICT_9X9_50`"), "{e}");
    }

    #[test]
    fn a_side_marker_fits_and_maps_its_corners_onto_the_face() {
        let text = MARKERS_TOML.replacen(
            "face = \"top\"\noffset_m = [0.0, 0.0, 0.06]",
            "face = \"+x\"\noffset_m = [0.015, 0.0, 0.03]",
            1,
        );
        let m = parse(&text, Path::new("m.toml"), &PAPER_CELL).unwrap();
        let e = m.by_id(0).unwrap();
        for c in e.corners_marker() {
            let p = e.marker_to_object(c);
            assert!((p.x - 0.015).abs() < 1e-12);
        }
        // top-left corner: -y side, upper
        let tl = e.marker_to_object(e.corners_marker()[0]);
        assert!(tl.y < 0.0 && tl.z > 0.03);
    }
}
