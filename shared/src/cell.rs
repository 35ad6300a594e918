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
    /// Obstacle size x, y, z, metres: the size of every obstacle the
    /// [`Self::obstacle_blocks`] table does not list.
    pub obstacle_size_m: [f32; 3],
    /// The obstacle blocks of their own size, by obstacle index (the scene's
    /// obstacle j, the marker map's `obstacle` j); TOML `[[obstacle_block]]`,
    /// none by default.
    #[cfg_attr(
        feature = "serde",
        serde(rename = "obstacle_block", default, skip_serializing_if = "ObstacleBlocks::is_empty")
    )]
    pub obstacle_blocks: ObstacleBlocks,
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

/// Most entries of the obstacle-block table (a scene's most obstacles).
pub const MAX_OBSTACLE_BLOCKS: usize = crate::scene::MAX_OBSTACLES;

/// One obstacle block of its own size.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(deny_unknown_fields)
)]
#[repr(C)]
pub struct ObstacleBlock {
    /// The obstacle's index (below [`MAX_OBSTACLE_BLOCKS`]).
    pub index: u8,
    /// Its size x, y, z, metres.
    pub size_m: [f32; 3],
}

/// The table of obstacle blocks of their own size: at most
/// [`MAX_OBSTACLE_BLOCKS`] entries, in file order (no allocation).
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(
        from = "heapless::Vec<ObstacleBlock, MAX_OBSTACLE_BLOCKS>",
        into = "heapless::Vec<ObstacleBlock, MAX_OBSTACLE_BLOCKS>"
    )
)]
#[repr(C)]
pub struct ObstacleBlocks {
    len: u8,
    entries: [ObstacleBlock; MAX_OBSTACLE_BLOCKS],
}

impl Default for ObstacleBlocks {
    fn default() -> Self {
        Self::EMPTY
    }
}

impl ObstacleBlocks {
    /// No entries.
    pub const EMPTY: Self = Self {
        len: 0,
        entries: [ObstacleBlock {
            index: 0,
            size_m: [0.0; 3],
        }; MAX_OBSTACLE_BLOCKS],
    };

    /// The first [`MAX_OBSTACLE_BLOCKS`] of `entries`, in order.
    pub const fn new(entries: &[ObstacleBlock]) -> Self {
        let mut t = Self::EMPTY;
        while (t.len as usize) < entries.len() && (t.len as usize) < MAX_OBSTACLE_BLOCKS {
            t.entries[t.len as usize] = entries[t.len as usize];
            t.len += 1;
        }
        t
    }

    /// The entries, in order.
    pub fn as_slice(&self) -> &[ObstacleBlock] {
        &self.entries[..usize::from(self.len).min(MAX_OBSTACLE_BLOCKS)]
    }

    /// True when nothing is listed.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// The listed size of obstacle `index`, metres (the first entry for it).
    pub fn size_of(&self, index: usize) -> Option<[f32; 3]> {
        self.as_slice()
            .iter()
            .find(|b| usize::from(b.index) == index)
            .map(|b| b.size_m)
    }
}

impl From<heapless::Vec<ObstacleBlock, MAX_OBSTACLE_BLOCKS>> for ObstacleBlocks {
    fn from(v: heapless::Vec<ObstacleBlock, MAX_OBSTACLE_BLOCKS>) -> Self {
        Self::new(&v)
    }
}

impl From<ObstacleBlocks> for heapless::Vec<ObstacleBlock, MAX_OBSTACLE_BLOCKS> {
    fn from(t: ObstacleBlocks) -> Self {
        // as many as the table holds: the capacities are equal
        heapless::Vec::from_slice(t.as_slice()).unwrap_or_default()
    }
}

impl CellSpec {
    /// The size obstacle `index` has when the table lists it, metres;
    /// `None`: the cell's [`Self::obstacle_size_m`].
    pub fn listed_obstacle_size_m(&self, index: usize) -> Option<[f32; 3]> {
        self.obstacle_blocks.size_of(index)
    }

    /// The block size of obstacle `index`: the table's, else the cell's, metres.
    pub fn obstacle_block_size_m(&self, index: usize) -> [f32; 3] {
        self.listed_obstacle_size_m(index).unwrap_or(self.obstacle_size_m)
    }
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
    obstacle_blocks: SHIPPED_OBSTACLE_BLOCKS,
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

/// The blocks of their own size of the shipped cell (`assets/cell/paper.toml`):
/// obstacles 2 to 5, which only the cluttered scenes use (the paper's two
/// obstacles, 0 and 1, are the cell's 6 cm x 6 cm x 9 cm blocks). Sides 0.6
/// to 1.2 times the cell's, heights 0.8 to 1.0 times (chosen).
const SHIPPED_OBSTACLE_BLOCKS: ObstacleBlocks = ObstacleBlocks::new(&[
    ObstacleBlock {
        index: 2,
        size_m: [0.036, 0.072, 0.081],
    },
    ObstacleBlock {
        index: 3,
        size_m: [0.072, 0.048, 0.09],
    },
    ObstacleBlock {
        index: 4,
        size_m: [0.042, 0.042, 0.072],
    },
    ObstacleBlock {
        index: 5,
        size_m: [0.066, 0.054, 0.0765],
    },
]);

/// What is wrong with an entry of the obstacle-block table.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum BlockProblem {
    /// The index is not below [`MAX_OBSTACLE_BLOCKS`].
    IndexOutOfRange,
    /// An earlier entry (its position given) lists the same index.
    Duplicate(u8),
    /// A size is NaN or infinite.
    NotFinite,
    /// A size is zero or negative.
    NotPositive,
    /// Taller than [`CellSpec::obstacle_size_m`]: the transfer height and
    /// the high grasp are made for that height.
    TallerThanTheCells,
}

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
    /// An entry of the obstacle-block table is refused.
    ObstacleBlock {
        /// Its position in the table.
        entry: u8,
        /// The obstacle index it lists.
        index: u8,
        /// What is wrong.
        problem: BlockProblem,
    },
}

impl fmt::Display for CellError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Self::NotFinite(n) => write!(f, "{n}: value is not a finite number"),
            Self::NotPositive(n) => write!(f, "{n}: must be greater than zero"),
            Self::EmptyRect(n) => write!(f, "{n}: min_xy_m must be below max_xy_m"),
            Self::OffTable(n) => write!(f, "{n}: not on the table"),
            Self::FingersWiderThanPalm => write!(f, "gripper: fingers at full opening are wider than the palm"),
            Self::ObstacleBlock { entry, index, problem } => {
                write!(f, "obstacle_block[{entry}] (obstacle {index}): ")?;
                match problem {
                    BlockProblem::IndexOutOfRange => {
                        write!(f, "index: a scene holds obstacles 0 to {}", MAX_OBSTACLE_BLOCKS - 1)
                    }
                    BlockProblem::Duplicate(j) => write!(f, "index: obstacle_block[{j}] lists it already"),
                    BlockProblem::NotFinite => write!(f, "size_m: value is not a finite number"),
                    BlockProblem::NotPositive => write!(f, "size_m: must be greater than zero"),
                    BlockProblem::TallerThanTheCells => write!(
                        f,
                        "size_m: taller than obstacle_size_m (the transfer height and the high grasp are made for it)"
                    ),
                }
            }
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
        self.validate_obstacle_blocks()?;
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

    fn validate_obstacle_blocks(&self) -> Result<(), CellError> {
        let blocks = self.obstacle_blocks.as_slice();
        for (k, b) in blocks.iter().enumerate() {
            let refuse = |problem| CellError::ObstacleBlock {
                // at most MAX_OBSTACLE_BLOCKS (8) entries
                entry: k as u8,
                index: b.index,
                problem,
            };
            if usize::from(b.index) >= MAX_OBSTACLE_BLOCKS {
                return Err(refuse(BlockProblem::IndexOutOfRange));
            }
            if let Some(j) = blocks[..k].iter().position(|o| o.index == b.index) {
                return Err(refuse(BlockProblem::Duplicate(j as u8)));
            }
            if b.size_m.iter().any(|v| !v.is_finite()) {
                return Err(refuse(BlockProblem::NotFinite));
            }
            if b.size_m.iter().any(|v| *v <= 0.0) {
                return Err(refuse(BlockProblem::NotPositive));
            }
            if b.size_m[2] > self.obstacle_size_m[2] {
                return Err(refuse(BlockProblem::TallerThanTheCells));
            }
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

    fn with_blocks(blocks: &[ObstacleBlock]) -> CellSpec {
        CellSpec {
            obstacle_blocks: ObstacleBlocks::new(blocks),
            ..PAPER_CELL
        }
    }

    const fn block(index: u8, size_m: [f32; 3]) -> ObstacleBlock {
        ObstacleBlock { index, size_m }
    }

    #[test]
    fn the_block_table_gives_listed_sizes_and_the_cells_size_otherwise() {
        let c = with_blocks(&[block(3, [0.04, 0.05, 0.08]), block(0, [0.07, 0.07, 0.09])]);
        assert_eq!(c.validate(), Ok(()));
        assert_eq!(c.obstacle_block_size_m(3), [0.04, 0.05, 0.08]);
        assert_eq!(c.obstacle_block_size_m(0), [0.07, 0.07, 0.09]);
        assert_eq!(c.obstacle_block_size_m(1), c.obstacle_size_m);
        assert_eq!(c.listed_obstacle_size_m(7), None);
        // the paper's two obstacles are the cell's blocks
        assert_eq!(PAPER_CELL.listed_obstacle_size_m(0), None);
        assert_eq!(PAPER_CELL.listed_obstacle_size_m(1), None);
        assert_eq!(PAPER_CELL.obstacle_blocks.as_slice().len(), 4);
        // more entries than the table holds: the first ones
        let many = [block(0, [0.01; 3]); MAX_OBSTACLE_BLOCKS + 3];
        assert_eq!(ObstacleBlocks::new(&many).as_slice().len(), MAX_OBSTACLE_BLOCKS);
    }

    #[test]
    fn bad_block_entries_are_refused_naming_the_entry_and_the_problem() {
        let ok = block(2, [0.04, 0.04, 0.08]);
        let cases = [
            (
                block(8, [0.04; 3]),
                BlockProblem::IndexOutOfRange,
                "index: a scene holds obstacles 0 to 7",
            ),
            (
                block(2, [0.04; 3]),
                BlockProblem::Duplicate(0),
                "index: obstacle_block[0] lists it already",
            ),
            (
                block(4, [0.04, f32::NAN, 0.05]),
                BlockProblem::NotFinite,
                "size_m: value is not a finite number",
            ),
            (
                block(4, [0.04, 0.0, 0.05]),
                BlockProblem::NotPositive,
                "size_m: must be greater than zero",
            ),
            (
                block(4, [0.04, 0.04, 0.1]),
                BlockProblem::TallerThanTheCells,
                "size_m: taller than obstacle_size_m",
            ),
        ];
        for (bad, problem, text) in cases {
            let e = with_blocks(&[ok, bad]).validate().unwrap_err();
            assert_eq!(
                e,
                CellError::ObstacleBlock {
                    entry: 1,
                    index: bad.index,
                    problem
                }
            );
            let shown = e.to_string();
            assert!(
                shown.starts_with(&format!("obstacle_block[1] (obstacle {}): ", bad.index)) && shown.contains(text),
                "{shown}"
            );
        }
    }
}
