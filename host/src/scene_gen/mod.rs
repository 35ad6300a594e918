//! The scene generator: the paper's random layouts (section 3.1) from a seed.
//!
//! In [`SceneMode::Paper`], as in the paper's experiment:
//!
//! - the obstacles stand at the cell's fixed positions
//!   ([`CellSpec::paper_obstacles_xy_m`]), yaw 0;
//!
//! - [`CellSpec::cubes_per_group`] cubes (7), ids 0, 1, ... in order, each at a
//!   position drawn uniformly in the picking area with a yaw drawn uniformly in
//!   [-pi/4, pi/4) (a square footprint repeats every quarter turn; a
//!   rectangular one every half turn, so it draws in [-pi/2, pi/2)); a draw is
//!   kept only when the cube's whole footprint lies in the picking area, its
//!   centre is at least [`CellSpec::min_cube_spacing_m`] (5 cm) from every cube
//!   already placed, and its footprint overlaps no cube and no obstacle.
//!
//! [`SceneMode::RandomObstacles`] first draws as many obstacles as the paper
//! has (2) anywhere sensible: centre and yaw uniform, footprint wholly inside
//! the picking area grown by [`OBSTACLE_BORDER_M`] on every side (and on the
//! table), not overlapping each other; then the cubes as above.
//!
//! [`SceneMode::Cluttered`] is a harder set ([`cluttered`]): 3 to 6
//! obstacles of varied sizes and heights, cubes beside obstacles as well as
//! in the open, and the place area partly obstructed.
//!
//! In every mode obstacle k is the cell's block k: of the size the cell's
//! obstacle-block table gives it ([`CellSpec::obstacle_block_size_m`]; the
//! paper's cell lists only obstacles 2 to 5, so its two obstacles are the
//! cell's 6 cm x 6 cm x 9 cm blocks), the size the marker map and perception
//! know it by.
//!
//! Rejection sampling is bounded: each item gets [`DRAWS_PER_ITEM`] draws; if
//! one runs out, the whole layout is drawn again, up to [`LAYOUT_ATTEMPTS`]
//! times, then generation fails with [`GenerateError::Crowded`].
//!
//! Generation is deterministic: a [`SplitMix64`] seeded with `seed` (in the
//! random-obstacles mode, `seed` with a fixed constant mixed in) makes every
//! draw, so equal seeds give identical scenes, bit for bit. Group `g` of
//! the standard experiment (groups 1 to [`STANDARD_GROUP_COUNT`]) is the paper
//! mode with seed `g` ([`standard_group`]).

use core::f64::consts::{FRAC_PI_2, FRAC_PI_4};
use core::fmt;

use twinarm_shared::{CellError, CellSpec, Cube, Footprint, MAX_CUBES, Obstacle, Rect, Scene, SceneError};

use crate::sampling::SplitMix64;

pub mod cluttered;

/// Mixed into the seed in [`SceneMode::RandomObstacles`], so its draws are not
/// the paper mode's draws of the same seed shifted ("obstacle" in ASCII).
const RANDOM_OBSTACLES_SALT: u64 = 0x6F62_7374_6163_6C65;

/// Groups in the standard experiment (paper 3.2.2: ten groups of seven cubes),
/// numbered 1 to 10; group `g` is seed `g`.
pub const STANDARD_GROUP_COUNT: u64 = 10;
/// In [`SceneMode::RandomObstacles`], obstacle footprints may reach this far
/// beyond the picking area on each side, metres.
pub const OBSTACLE_BORDER_M: f32 = 0.05;
/// Draws each cube or obstacle gets before the layout is drawn again.
pub const DRAWS_PER_ITEM: u32 = 1000;
/// Layouts drawn before generation gives up.
pub const LAYOUT_ATTEMPTS: u32 = 100;

/// How the obstacles are laid out.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, clap::ValueEnum, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum SceneMode {
    /// The paper's layout: obstacles fixed at the cell's positions, yaw 0.
    #[default]
    Paper,
    /// Obstacles at random in and around the picking area, random yaw (for
    /// generalisation tests).
    RandomObstacles,
    /// 3 to 6 obstacles of varied sizes and heights, cubes beside them as
    /// well as in the open, the place area partly obstructed (see `scene_gen::cluttered`).
    Cluttered,
}

/// What could not be placed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Item {
    /// A cube, by id.
    Cube(u8),
    /// An obstacle, by index.
    Obstacle(u8),
}

impl fmt::Display for Item {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Self::Cube(id) => write!(f, "cube {id}"),
            Self::Obstacle(i) => write!(f, "obstacle {i}"),
        }
    }
}

/// Why no scene was generated.
#[derive(Clone, Copy, Debug, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum GenerateError {
    /// The cell itself is refused.
    #[error("cell: {0}")]
    Cell(CellError),
    /// The cell asks for more cubes than a scene holds.
    #[error("cubes_per_group = {requested}: a scene holds at most {MAX_CUBES} cubes")]
    TooManyCubes {
        /// `cubes_per_group`.
        requested: u8,
    },
    /// The cell's fixed obstacles are not a valid scene (off the table or
    /// overlapping each other).
    #[error("the cell's paper_obstacles_xy_m: {0}")]
    FixedObstacles(SceneError),
    /// Every layout ran out of draws for some item: the area is too small or
    /// too crowded for the items and spacing asked for.
    #[error(
        "cannot place {item} after {LAYOUT_ATTEMPTS} layouts of {DRAWS_PER_ITEM} draws per item: \
         the area is too small or too crowded for {cubes} cubes {spacing_m} m apart"
    )]
    Crowded {
        /// The item that ran out of draws in the last layout.
        item: Item,
        /// Cubes asked for.
        cubes: u8,
        /// Spacing asked for, metres.
        spacing_m: f32,
    },
    /// The generated scene failed [`Scene::validate`] (a bug in the generator).
    #[error("generated scene is invalid: {0}")]
    Invalid(SceneError),
}

/// Group `group` of the standard experiment: the paper mode with seed `group`
/// (groups are numbered 1 to [`STANDARD_GROUP_COUNT`]; other numbers work too).
pub fn standard_group(cell: &CellSpec, group: u64) -> Result<Scene, GenerateError> {
    generate(cell, group, SceneMode::Paper)
}

/// Generates the scene of `seed` in `mode` for `cell` (see the module docs for
/// the rules). The result passes [`Scene::validate`] for `cell`.
pub fn generate(cell: &CellSpec, seed: u64, mode: SceneMode) -> Result<Scene, GenerateError> {
    cell.validate().map_err(GenerateError::Cell)?;
    if usize::from(cell.cubes_per_group) > MAX_CUBES {
        return Err(GenerateError::TooManyCubes {
            requested: cell.cubes_per_group,
        });
    }
    if mode == SceneMode::Paper {
        fixed_obstacles(cell)
            .validate(cell)
            .map_err(GenerateError::FixedObstacles)?;
    }
    let mut rng = SplitMix64::new(match mode {
        SceneMode::Paper => seed,
        SceneMode::RandomObstacles => seed ^ RANDOM_OBSTACLES_SALT,
        SceneMode::Cluttered => seed ^ cluttered::SALT,
    });
    let mut stuck = Item::Cube(0);
    for _ in 0..LAYOUT_ATTEMPTS {
        match layout(cell, mode, &mut rng) {
            Ok(scene) => {
                scene.validate(cell).map_err(GenerateError::Invalid)?;
                return Ok(scene);
            }
            Err(item) => stuck = item,
        }
    }
    Err(GenerateError::Crowded {
        item: stuck,
        cubes: cell.cubes_per_group,
        spacing_m: cell.min_cube_spacing_m,
    })
}

/// Obstacle `k` of the cell at `xy_m`, turned by `yaw_rad`: the block of the
/// size the cell's obstacle-block table gives `k` (the cell's obstacle size
/// when it does not list `k`), as the marker map and perception know it.
pub(super) fn block(cell: &CellSpec, k: usize, xy_m: [f32; 2], yaw_rad: f32) -> Obstacle {
    Obstacle {
        xy_m,
        yaw_rad,
        size_m: cell.listed_obstacle_size_m(k),
    }
}

/// The cell's fixed obstacles, yaw 0, and no cubes.
fn fixed_obstacles(cell: &CellSpec) -> Scene {
    let mut scene = Scene::default();
    for (k, xy) in cell.paper_obstacles_xy_m.iter().enumerate() {
        // at most 2 obstacles, below MAX_OBSTACLES
        let _ = scene.obstacles.push(block(cell, k, *xy, 0.0));
    }
    scene
}

/// One layout attempt; `Err` names the item that ran out of draws.
fn layout(cell: &CellSpec, mode: SceneMode, rng: &mut SplitMix64) -> Result<Scene, Item> {
    let mut scene = match mode {
        SceneMode::Paper => fixed_obstacles(cell),
        SceneMode::RandomObstacles => random_obstacles(cell, rng)?,
        SceneMode::Cluttered => return cluttered::layout(cell, rng),
    };
    let cube_half = [cell.cube_size_m[0] / 2.0, cell.cube_size_m[1] / 2.0];
    for id in 0..cell.cubes_per_group {
        let fits = |c: &Cube| cube_fits(cell, &scene, c);
        let cube = (0..DRAWS_PER_ITEM)
            .map(|_| {
                let (xy_m, yaw_rad) = draw(rng, &cell.picking_area, cube_half);
                Cube { id, xy_m, yaw_rad }
            })
            .find(fits)
            .ok_or(Item::Cube(id))?;
        // cubes_per_group <= MAX_CUBES was checked
        let _ = scene.cubes.push(cube);
    }
    Ok(scene)
}

/// Whether `c` may join `scene`: its footprint wholly in the picking area,
/// its centre at least the cube spacing from every cube's, overlapping no
/// cube and no obstacle.
fn cube_fits(cell: &CellSpec, scene: &Scene, c: &Cube) -> bool {
    let spacing = f64::from(cell.min_cube_spacing_m);
    let fp = Scene::cube_footprint(cell, c);
    inside(&fp, &cell.picking_area)
        && scene
            .cubes
            .iter()
            .all(|o| centre_distance_m(o.xy_m, c.xy_m) >= spacing && !fp.overlaps(&Scene::cube_footprint(cell, o)))
        && scene
            .obstacles
            .iter()
            .all(|o| !fp.overlaps(&Scene::obstacle_footprint(cell, o)))
}

/// The picking area grown by [`OBSTACLE_BORDER_M`] on every side, within the table.
fn obstacle_region(cell: &CellSpec) -> Rect {
    let a = &cell.picking_area;
    let t = &cell.table;
    Rect {
        min_xy_m: [
            (a.min_xy_m[0] - OBSTACLE_BORDER_M).max(t.min_xy_m[0]),
            (a.min_xy_m[1] - OBSTACLE_BORDER_M).max(t.min_xy_m[1]),
        ],
        max_xy_m: [
            (a.max_xy_m[0] + OBSTACLE_BORDER_M).min(t.max_xy_m[0]),
            (a.max_xy_m[1] + OBSTACLE_BORDER_M).min(t.max_xy_m[1]),
        ],
    }
}

/// The paper's number of obstacles, each anywhere in the picking area grown by
/// [`OBSTACLE_BORDER_M`] (and on the table), not overlapping each other.
fn random_obstacles(cell: &CellSpec, rng: &mut SplitMix64) -> Result<Scene, Item> {
    let region = obstacle_region(cell);
    let mut scene = Scene::default();
    for k in 0..cell.paper_obstacles_xy_m.len() {
        let size = cell.obstacle_block_size_m(k);
        let half = [size[0] / 2.0, size[1] / 2.0];
        let fits = |o: &Obstacle| {
            let fp = Scene::obstacle_footprint(cell, o);
            inside(&fp, &region)
                && scene
                    .obstacles
                    .iter()
                    .all(|p| !fp.overlaps(&Scene::obstacle_footprint(cell, p)))
        };
        let obstacle = (0..DRAWS_PER_ITEM)
            .map(|_| {
                let (xy_m, yaw_rad) = draw(rng, &region, half);
                block(cell, k, xy_m, yaw_rad)
            })
            .find(fits)
            .ok_or(Item::Obstacle(k as u8))?;
        // 2 obstacles, below MAX_OBSTACLES
        let _ = scene.obstacles.push(obstacle);
    }
    Ok(scene)
}

/// A centre uniform in `area` and a yaw uniform over one symmetry period of a
/// footprint with half sizes `half_m` (a quarter turn when square, else half).
/// Draws x, then y, then yaw, in f64, rounded to f32.
fn draw(rng: &mut SplitMix64, area: &Rect, half_m: [f32; 2]) -> ([f32; 2], f32) {
    let x = rng.uniform(f64::from(area.min_xy_m[0]), f64::from(area.max_xy_m[0]));
    let y = rng.uniform(f64::from(area.min_xy_m[1]), f64::from(area.max_xy_m[1]));
    let period_half = if half_m[0] == half_m[1] { FRAC_PI_4 } else { FRAC_PI_2 };
    let yaw = rng.uniform(-period_half, period_half);
    ([x as f32, y as f32], yaw as f32)
}

/// True when every corner of `fp` lies in `area`.
fn inside(fp: &Footprint, area: &Rect) -> bool {
    fp.corners().iter().all(|c| area.contains(*c))
}

/// Distance between two centres, metres, computed in f64 from the stored f32s.
pub fn centre_distance_m(a: [f32; 2], b: [f32; 2]) -> f64 {
    let dx = f64::from(a[0]) - f64::from(b[0]);
    let dy = f64::from(a[1]) - f64::from(b[1]);
    (dx * dx + dy * dy).sqrt()
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

    use super::*;
    use twinarm_shared::PAPER_CELL;

    #[test]
    fn a_cell_too_small_for_its_cubes_fails_clearly() {
        let mut cell = PAPER_CELL;
        cell.picking_area = Rect {
            min_xy_m: [-0.05, 0.35],
            max_xy_m: [0.05, 0.40],
        };
        cell.paper_obstacles_xy_m = [[-0.3, 0.45], [0.3, 0.45]];
        let e = generate(&cell, 1, SceneMode::Paper).unwrap_err();
        assert!(
            matches!(
                e,
                GenerateError::Crowded {
                    item: Item::Cube(_),
                    cubes: 7,
                    ..
                }
            ),
            "{e:?}"
        );
        let s = e.to_string();
        assert!(
            s.contains("cannot place cube") && s.contains("too crowded for 7 cubes 0.05 m apart"),
            "{s}"
        );
    }

    #[test]
    fn too_many_cubes_and_overlapping_fixed_obstacles_are_refused() {
        let mut cell = PAPER_CELL;
        cell.cubes_per_group = 17;
        assert_eq!(
            generate(&cell, 1, SceneMode::Paper),
            Err(GenerateError::TooManyCubes { requested: 17 })
        );
        let mut cell = PAPER_CELL;
        cell.paper_obstacles_xy_m = [[0.0, 0.45], [0.02, 0.45]];
        let e = generate(&cell, 1, SceneMode::Paper).unwrap_err();
        assert!(
            matches!(e, GenerateError::FixedObstacles(SceneError::Overlap(..))),
            "{e:?}"
        );
        assert!(e.to_string().contains("obstacles[0] and obstacles[1] overlap"), "{e}");
        // the random mode does not use the fixed positions
        assert!(generate(&cell, 1, SceneMode::RandomObstacles).is_ok());
    }

    #[test]
    fn an_invalid_cell_is_refused() {
        let mut cell = PAPER_CELL;
        cell.min_cube_spacing_m = f32::NAN;
        assert_eq!(
            generate(&cell, 1, SceneMode::Paper),
            Err(GenerateError::Cell(CellError::NotFinite("min_cube_spacing_m")))
        );
    }

    #[test]
    fn rectangular_footprints_draw_yaw_over_a_half_turn() {
        let mut rng = SplitMix64::new(5);
        let yaws: Vec<f32> = (0..2000)
            .map(|_| draw(&mut rng, &PAPER_CELL.table, [0.01, 0.02]).1)
            .collect();
        assert!(yaws.iter().all(|y| y.abs() <= FRAC_PI_2 as f32));
        assert!(yaws.iter().any(|y| y.abs() > 1.4));
    }
}
