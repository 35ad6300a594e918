//! The cell of the paper (section 3.1) as data: table, picking area, cube and
//! obstacle sizes, the place target, and the gripper's geometry.

use core::fmt;

/// An axis-aligned rectangle on the table, metres.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(deny_unknown_fields)
)]
#[repr(C)]
pub struct Rect {
    /// Smallest x and y, metres.
    pub min_xy_m: [f32; 2],
    /// Largest x and y, metres.
    pub max_xy_m: [f32; 2],
}

impl Rect {
    /// True when `xy` lies inside (borders included).
    pub fn contains(&self, xy: [f32; 2]) -> bool {
        xy[0] >= self.min_xy_m[0] && xy[0] <= self.max_xy_m[0] && xy[1] >= self.min_xy_m[1] && xy[1] <= self.max_xy_m[1]
    }
}

/// The two-finger gripper's collision geometry, in the flange frame (z along
/// the tool axis from the flange face, x the closing direction of the fingers).
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(deny_unknown_fields)
)]
#[repr(C)]
pub struct GripperSpec {
    /// Palm (body) box size x, y, z, metres; it spans z from 0 to `palm_size_m[2]`.
    pub palm_size_m: [f32; 3],
    /// Each finger's box size x (thickness), y (width), z (length), metres; the
    /// fingers hang from the palm's bottom face to the fingertips.
    pub finger_size_m: [f32; 3],
    /// Largest gap between the fingers' inner faces, metres.
    pub max_opening_m: f32,
}

impl GripperSpec {
    /// Distance from the flange face to the fingertips, metres.
    pub fn fingertip_length_m(&self) -> f32 {
        self.palm_size_m[2] + self.finger_size_m[2]
    }
}

impl CellSpec {
    /// The finger gap while approaching a cube: the cube's width and 15 mm,
    /// at most the gripper's full opening, metres.
    pub fn approach_opening_m(&self) -> f32 {
        (self.cube_size_m[0] + 0.015).min(self.gripper.max_opening_m)
    }
}

/// The fixed facts of the cell.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(deny_unknown_fields)
)]
#[repr(C)]
pub struct CellSpec {
    /// The table top (z = 0), metres.
    pub table: Rect,
    /// Where target cubes are placed at random.
    pub picking_area: Rect,
    /// Target cube size x, y, z (standing), metres.
    pub cube_size_m: [f32; 3],
    /// Obstacle size x, y, z, metres.
    pub obstacle_size_m: [f32; 3],
    /// Obstacle centres of the paper's layout, metres.
    pub paper_obstacles_xy_m: [[f32; 2]; 2],
    /// Smallest distance between two cube centres, metres.
    pub min_cube_spacing_m: f32,
    /// Cubes per experiment group.
    pub cubes_per_group: u8,
    /// Place target centre, metres.
    pub place_xy_m: [f32; 2],
    /// A placement succeeds within this distance of the target, metres.
    pub place_success_radius_m: f32,
    /// The gripper.
    pub gripper: GripperSpec,
}

/// The paper's cell (section 3.1; docs/cell-facts.md, "The cell"). Gripper boxes are chosen
/// for a CTEK CTP2F50 (9 cm wide overall, as the paper says) and are to be
/// measured on the real cell; `assets/cell/paper.toml` holds the same numbers.
pub const PAPER_CELL: CellSpec = CellSpec {
    table: Rect {
        min_xy_m: [-0.6, -0.6],
        max_xy_m: [0.6, 0.6],
    },
    picking_area: Rect {
        min_xy_m: [-0.25, 0.35],
        max_xy_m: [0.25, 0.55],
    },
    cube_size_m: [0.03, 0.03, 0.06],
    obstacle_size_m: [0.06, 0.06, 0.09],
    paper_obstacles_xy_m: [[-0.10, 0.45], [0.10, 0.45]],
    min_cube_spacing_m: 0.05,
    cubes_per_group: 7,
    place_xy_m: [0.0, -0.50],
    place_success_radius_m: 0.05,
    gripper: GripperSpec {
        palm_size_m: [0.09, 0.05, 0.105],
        finger_size_m: [0.01, 0.02, 0.055],
        max_opening_m: 0.05,
    },
};

/// Why a cell file was refused.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum CellError {
    /// A value is NaN or infinite (the field's name).
    NotFinite(&'static str),
    /// A size, distance or count is zero or negative (the field's name).
    NotPositive(&'static str),
    /// A rectangle's minimum is not below its maximum (the field's name).
    EmptyRect(&'static str),
    /// The picking area or place target is not on the table (the field's name).
    OffTable(&'static str),
    /// The fingers at full opening are wider than the palm (`gripper`).
    FingersWiderThanPalm,
}

impl fmt::Display for CellError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Self::NotFinite(n) => write!(f, "{n}: value is not a finite number"),
            Self::NotPositive(n) => write!(f, "{n}: must be greater than zero"),
            Self::EmptyRect(n) => write!(f, "{n}: min_xy_m must be below max_xy_m"),
            Self::OffTable(n) => write!(f, "{n}: not on the table"),
            Self::FingersWiderThanPalm => write!(f, "gripper: fingers at full opening are wider than the palm"),
        }
    }
}

impl core::error::Error for CellError {}

fn positive(values: &[f32], name: &'static str) -> Result<(), CellError> {
    if values.iter().any(|v| !v.is_finite()) {
        return Err(CellError::NotFinite(name));
    }
    if values.iter().any(|v| *v <= 0.0) {
        return Err(CellError::NotPositive(name));
    }
    Ok(())
}

fn rect(r: &Rect, name: &'static str) -> Result<(), CellError> {
    if r.min_xy_m.iter().chain(r.max_xy_m.iter()).any(|v| !v.is_finite()) {
        return Err(CellError::NotFinite(name));
    }
    if r.min_xy_m[0] >= r.max_xy_m[0] || r.min_xy_m[1] >= r.max_xy_m[1] {
        return Err(CellError::EmptyRect(name));
    }
    Ok(())
}

impl CellSpec {
    /// Checks every field; the first problem found is returned, naming its field.
    pub fn validate(&self) -> Result<(), CellError> {
        rect(&self.table, "table")?;
        rect(&self.picking_area, "picking_area")?;
        if !self.table.contains(self.picking_area.min_xy_m) || !self.table.contains(self.picking_area.max_xy_m) {
            return Err(CellError::OffTable("picking_area"));
        }
        positive(&self.cube_size_m, "cube_size_m")?;
        positive(&self.obstacle_size_m, "obstacle_size_m")?;
        for xy in &self.paper_obstacles_xy_m {
            if xy.iter().any(|v| !v.is_finite()) {
                return Err(CellError::NotFinite("paper_obstacles_xy_m"));
            }
            if !self.table.contains(*xy) {
                return Err(CellError::OffTable("paper_obstacles_xy_m"));
            }
        }
        positive(&[self.min_cube_spacing_m], "min_cube_spacing_m")?;
        if self.cubes_per_group == 0 {
            return Err(CellError::NotPositive("cubes_per_group"));
        }
        if self.place_xy_m.iter().any(|v| !v.is_finite()) {
            return Err(CellError::NotFinite("place_xy_m"));
        }
        if !self.table.contains(self.place_xy_m) {
            return Err(CellError::OffTable("place_xy_m"));
        }
        positive(&[self.place_success_radius_m], "place_success_radius_m")?;
        let g = &self.gripper;
        positive(&g.palm_size_m, "gripper.palm_size_m")?;
        positive(&g.finger_size_m, "gripper.finger_size_m")?;
        positive(&[g.max_opening_m], "gripper.max_opening_m")?;
        if g.max_opening_m + 2.0 * g.finger_size_m[0] > g.palm_size_m[0] + 1e-6 {
            return Err(CellError::FingersWiderThanPalm);
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_paper_cell_is_valid_and_the_gripper_is_nine_centimetres_wide() {
        assert_eq!(PAPER_CELL.validate(), Ok(()));
        assert!((PAPER_CELL.gripper.palm_size_m[0] - 0.09).abs() < 1e-6);
        assert!((PAPER_CELL.gripper.fingertip_length_m() - 0.160).abs() < 1e-6);
    }

    #[test]
    fn a_place_target_off_the_table_is_refused() {
        let mut c = PAPER_CELL;
        c.place_xy_m = [0.0, -0.9];
        assert_eq!(c.validate(), Err(CellError::OffTable("place_xy_m")));
        let mut c = PAPER_CELL;
        c.cube_size_m[1] = f32::NAN;
        assert_eq!(c.validate(), Err(CellError::NotFinite("cube_size_m")));
    }
}
