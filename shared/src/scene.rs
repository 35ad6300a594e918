//! A scene: where the cubes and obstacles stand on the table, with the
//! checks that refuse a physically impossible one.

use core::fmt;

use crate::cell::CellSpec;

/// Most cubes a scene holds.
pub const MAX_CUBES: usize = 16;
/// Most obstacles a scene holds.
pub const MAX_OBSTACLES: usize = 8;

/// A target cube standing on the table.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(deny_unknown_fields)
)]
#[repr(C)]
pub struct Cube {
    /// Its id (the task "pick cube k" names it).
    pub id: u8,
    /// Centre of its footprint, metres.
    pub xy_m: [f32; 2],
    /// Rotation about the vertical, radians.
    pub yaw_rad: f32,
}

/// An obstacle block standing on the table (of its own size, or the cell's).
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(deny_unknown_fields)
)]
#[repr(C)]
pub struct Obstacle {
    /// Centre of its footprint, metres.
    pub xy_m: [f32; 2],
    /// Rotation about the vertical, radians.
    pub yaw_rad: f32,
    /// Its size x, y, z, metres; `None`: the cell's
    /// [`CellSpec::obstacle_size_m`] (as in the paper, every obstacle alike).
    #[cfg_attr(feature = "serde", serde(default, skip_serializing_if = "Option::is_none"))]
    pub size_m: Option<[f32; 3]>,
}

impl Obstacle {
    /// An obstacle of the cell's size at `xy_m`, turned by `yaw_rad`.
    pub const fn at(xy_m: [f32; 2], yaw_rad: f32) -> Self {
        Self {
            xy_m,
            yaw_rad,
            size_m: None,
        }
    }

    /// Its size x, y, z in `cell`, metres.
    pub fn size_in(&self, cell: &CellSpec) -> [f32; 3] {
        self.size_m.unwrap_or(cell.obstacle_size_m)
    }
}

/// Cubes and obstacles on the table.
#[derive(Clone, Debug, Default, PartialEq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(deny_unknown_fields)
)]
pub struct Scene {
    /// Target cubes.
    pub cubes: heapless::Vec<Cube, MAX_CUBES>,
    /// Obstacles.
    pub obstacles: heapless::Vec<Obstacle, MAX_OBSTACLES>,
}

/// An item of a scene, by its index in the file.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SceneItem {
    /// `cubes[i]`.
    Cube(u8),
    /// `obstacles[i]`.
    Obstacle(u8),
}

impl fmt::Display for SceneItem {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Self::Cube(i) => write!(f, "cubes[{i}]"),
            Self::Obstacle(i) => write!(f, "obstacles[{i}]"),
        }
    }
}

/// Why a scene was refused.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum SceneError {
    /// A coordinate or yaw is NaN or infinite.
    NotFinite(SceneItem),
    /// The item's footprint is not wholly on the table.
    OffTable(SceneItem),
    /// Two footprints overlap.
    Overlap(SceneItem, SceneItem),
    /// Two cubes share an id.
    DuplicateCubeId(u8),
    /// An obstacle's own size is not finite and positive.
    BadSize(SceneItem),
}

impl fmt::Display for SceneError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Self::NotFinite(i) => write!(f, "{i}: position or yaw is not a finite number"),
            Self::OffTable(i) => write!(f, "{i}: footprint is not wholly on the table"),
            Self::Overlap(a, b) => write!(f, "{a} and {b} overlap"),
            Self::DuplicateCubeId(id) => write!(f, "cube id {id} is used twice"),
            Self::BadSize(i) => write!(f, "{i}: size_m must be three finite sizes above 0 m"),
        }
    }
}

impl core::error::Error for SceneError {}

/// A rectangle footprint on the table: centre, half sizes, yaw.
#[derive(Clone, Copy, Debug)]
pub struct Footprint {
    /// Centre, metres.
    pub xy_m: [f32; 2],
    /// Half sizes along its own x and y, metres.
    pub half_m: [f32; 2],
    /// Rotation about the vertical, radians.
    pub yaw_rad: f32,
}

impl Footprint {
    fn axes(&self) -> [[f32; 2]; 2] {
        let (s, c) = (libm::sinf(self.yaw_rad), libm::cosf(self.yaw_rad));
        [[c, s], [-s, c]]
    }

    /// The four corners, metres.
    pub fn corners(&self) -> [[f32; 2]; 4] {
        let [ax, ay] = self.axes();
        let [hx, hy] = self.half_m;
        let mut out = [[0.0; 2]; 4];
        for (k, (sx, sy)) in [(1.0, 1.0), (-1.0, 1.0), (-1.0, -1.0), (1.0, -1.0)].iter().enumerate() {
            out[k] = [
                self.xy_m[0] + sx * hx * ax[0] + sy * hy * ay[0],
                self.xy_m[1] + sx * hx * ax[1] + sy * hy * ay[1],
            ];
        }
        out
    }

    /// True when the two rectangles overlap (separating-axis test; touching
    /// edges do not count).
    pub fn overlaps(&self, other: &Footprint) -> bool {
        let ca = self.corners();
        let cb = other.corners();
        for axis in self.axes().iter().chain(other.axes().iter()) {
            let project = |cs: &[[f32; 2]; 4]| {
                let mut lo = f32::INFINITY;
                let mut hi = f32::NEG_INFINITY;
                for c in cs {
                    let p = c[0] * axis[0] + c[1] * axis[1];
                    lo = lo.min(p);
                    hi = hi.max(p);
                }
                (lo, hi)
            };
            let (alo, ahi) = project(&ca);
            let (blo, bhi) = project(&cb);
            if ahi <= blo || bhi <= alo {
                return false;
            }
        }
        true
    }
}

impl Scene {
    /// Footprint of `cube` in `cell`.
    pub fn cube_footprint(cell: &CellSpec, cube: &Cube) -> Footprint {
        Footprint {
            xy_m: cube.xy_m,
            half_m: [cell.cube_size_m[0] / 2.0, cell.cube_size_m[1] / 2.0],
            yaw_rad: cube.yaw_rad,
        }
    }

    /// Footprint of `obstacle` in `cell`.
    pub fn obstacle_footprint(cell: &CellSpec, obstacle: &Obstacle) -> Footprint {
        let s = obstacle.size_in(cell);
        Footprint {
            xy_m: obstacle.xy_m,
            half_m: [s[0] / 2.0, s[1] / 2.0],
            yaw_rad: obstacle.yaw_rad,
        }
    }

    /// The cube with id `id`.
    pub fn cube(&self, id: u8) -> Option<&Cube> {
        self.cubes.iter().find(|c| c.id == id)
    }

    /// Checks that every value is finite, every footprint is on the table,
    /// cube ids are unique and no two footprints overlap.
    pub fn validate(&self, cell: &CellSpec) -> Result<(), SceneError> {
        let mut items: heapless::Vec<(SceneItem, Footprint), { MAX_CUBES + MAX_OBSTACLES }> = heapless::Vec::new();
        for (i, c) in self.cubes.iter().enumerate() {
            let item = SceneItem::Cube(i as u8);
            if !c.xy_m.iter().all(|v| v.is_finite()) || !c.yaw_rad.is_finite() {
                return Err(SceneError::NotFinite(item));
            }
            if self.cubes[..i].iter().any(|o| o.id == c.id) {
                return Err(SceneError::DuplicateCubeId(c.id));
            }
            // capacity is MAX_CUBES + MAX_OBSTACLES, the sum of the two vectors' capacities
            let _ = items.push((item, Self::cube_footprint(cell, c)));
        }
        for (i, o) in self.obstacles.iter().enumerate() {
            let item = SceneItem::Obstacle(i as u8);
            if !o.xy_m.iter().all(|v| v.is_finite()) || !o.yaw_rad.is_finite() {
                return Err(SceneError::NotFinite(item));
            }
            if o.size_m.is_some_and(|s| !s.iter().all(|v| v.is_finite() && *v > 0.0)) {
                return Err(SceneError::BadSize(item));
            }
            let _ = items.push((item, Self::obstacle_footprint(cell, o)));
        }
        for (k, (item, fp)) in items.iter().enumerate() {
            if !fp.corners().iter().all(|c| cell.table.contains(*c)) {
                return Err(SceneError::OffTable(*item));
            }
            for (other, ofp) in &items[..k] {
                if fp.overlaps(ofp) {
                    return Err(SceneError::Overlap(*other, *item));
                }
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cell::PAPER_CELL;

    fn scene(cubes: &[([f32; 2], f32)]) -> Scene {
        let mut s = Scene::default();
        for (k, (xy, yaw)) in cubes.iter().enumerate() {
            s.cubes
                .push(Cube {
                    id: k as u8,
                    xy_m: *xy,
                    yaw_rad: *yaw,
                })
                .unwrap();
        }
        for xy in PAPER_CELL.paper_obstacles_xy_m {
            s.obstacles.push(Obstacle::at(xy, 0.0)).unwrap();
        }
        s
    }

    #[test]
    fn a_sensible_scene_is_valid() {
        assert_eq!(
            scene(&[([0.0, 0.40], 0.3), ([0.2, 0.5], -1.0)]).validate(&PAPER_CELL),
            Ok(())
        );
    }

    #[test]
    fn overlapping_cubes_and_a_cube_in_an_obstacle_are_refused() {
        let s = scene(&[([0.0, 0.40], 0.0), ([0.02, 0.41], 0.7)]);
        assert_eq!(
            s.validate(&PAPER_CELL),
            Err(SceneError::Overlap(SceneItem::Cube(0), SceneItem::Cube(1)))
        );
        let s = scene(&[([-0.1, 0.45], 0.0)]);
        assert_eq!(
            s.validate(&PAPER_CELL),
            Err(SceneError::Overlap(SceneItem::Cube(0), SceneItem::Obstacle(0)))
        );
    }

    #[test]
    fn rotated_neighbours_that_only_look_close_are_not_an_overlap() {
        // 3 cm cubes side by side 3.2 cm apart: close, not overlapping
        let s = scene(&[([0.0, 0.40], 0.0), ([0.032, 0.40], 0.0)]);
        assert_eq!(s.validate(&PAPER_CELL), Ok(()));
    }

    #[test]
    fn nan_off_table_and_duplicate_ids_are_refused() {
        let s = scene(&[([f32::NAN, 0.40], 0.0)]);
        assert_eq!(s.validate(&PAPER_CELL), Err(SceneError::NotFinite(SceneItem::Cube(0))));
        let s = scene(&[([0.599, 0.40], 0.0)]);
        assert_eq!(s.validate(&PAPER_CELL), Err(SceneError::OffTable(SceneItem::Cube(0))));
        let mut s = scene(&[([0.0, 0.40], 0.0), ([0.2, 0.40], 0.0)]);
        s.cubes[1].id = 0;
        assert_eq!(s.validate(&PAPER_CELL), Err(SceneError::DuplicateCubeId(0)));
    }
}
