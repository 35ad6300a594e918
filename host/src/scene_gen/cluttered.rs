//! The cluttered scenes ([`super::SceneMode::Cluttered`]), harder than the
//! paper's layout and meant to need more than another grasp:
//!
//! - [`MIN_OBSTACLES`] to [`MAX_OBSTACLES`] obstacles (3 to 6, the count
//!   uniform); obstacle k is the cell's block k, of the size the cell's
//!   obstacle-block table gives it ([`CellSpec::obstacle_block_size_m`]),
//!   fixed per index as a real cell's blocks are, so that the marker map
//!   knows each block's size and perception measures what the scene holds.
//!   The shipped cell's blocks 2 to 5 have sides [`SIDE_SCALE`] times and
//!   heights [`HEIGHT_SCALE`] times the cell's obstacle (the cell file
//!   refuses a block taller than that, so the transfer height and the high
//!   grasp, made for it, still clear every obstacle; lower obstacles than
//!   that make the set easier than the paper's layout: with heights drawn
//!   from 0.5 times the cell's, IK with the other grasps reached 91 %
//!   first-attempt success on 10 groups, against 83 % on the standard
//!   groups); only the positions and yaws are drawn;
//! - 1 or 2 of them (uniform) partly obstruct the place area: each footprint
//!   lies wholly within [`PLACE_AREA_RADIUS_M`] of the place target and on the
//!   table, reaches within [`PLACE_OBSTRUCTION_M`] of the target, but keeps
//!   out of [`PLACE_KEEP_CLEAR_M`] of it: the held cube and the gripper's
//!   palm (9 cm by 5 cm, half diagonal 5.1 cm), at any yaw, go down onto the
//!   target clear of them, so the target stays reachable;
//! - the others stand in and around the picking area, as in
//!   [`super::SceneMode::RandomObstacles`] (footprint wholly inside the picking
//!   area grown by [`super::OBSTACLE_BORDER_M`]); no two obstacles overlap;
//! - the cubes keep the paper's rules (footprint in the picking area, 5 cm
//!   apart, overlapping nothing); the even ids stand beside an obstacle (the
//!   centre within [`NEAR_OBSTACLE_M`] of its footprint), the odd ids in the
//!   open (farther than that from every obstacle); every cube keeps
//!   [`CUBE_OBSTACLE_GAP_M`] from every obstacle.
//!
//! The obstacles of the picking area come first in the scene, those of the
//! place area last.

use twinarm_shared::{CellSpec, Cube, Footprint, Obstacle, Rect, Scene};

use super::{DRAWS_PER_ITEM, Item, block, cube_fits, draw, inside, obstacle_region};
use crate::sampling::SplitMix64;

/// Mixed into the seed, so the cluttered draws are not another mode's
/// draws of the same seed ("clutter" in ASCII).
pub(super) const SALT: u64 = 0x0063_6C75_7474_6572;
/// Fewest obstacles of a cluttered scene.
pub const MIN_OBSTACLES: usize = 3;
/// Most obstacles of a cluttered scene.
pub const MAX_OBSTACLES: usize = 6;
/// The range of the shipped cell's block sides, as multiples of the cell's
/// obstacle sides (chosen; `assets/cell/paper.toml`).
pub const SIDE_SCALE: [f32; 2] = [0.6, 1.2];
/// The range of the shipped cell's block heights, as multiples of the cell's
/// obstacle height (chosen; see the module docs for why not lower).
pub const HEIGHT_SCALE: [f32; 2] = [0.8, 1.0];
/// The place area: within this distance of the place target, metres.
pub const PLACE_AREA_RADIUS_M: f32 = 0.15;
/// A place-area obstacle reaches this close to the target, metres.
pub const PLACE_OBSTRUCTION_M: f32 = 0.10;
/// No obstacle comes this close to the place target, metres: the palm's half
/// diagonal (5.1 cm) and 1.9 cm to spare.
pub const PLACE_KEEP_CLEAR_M: f32 = 0.07;
/// A cube stands beside an obstacle when its centre is this close to the
/// obstacle's footprint, metres (the cube's half diagonal is 2.1 cm).
pub const NEAR_OBSTACLE_M: f32 = 0.04;

/// Every cube's footprint keeps this far from every obstacle's, metres
/// (chosen: so that the realistic perception error, 1 mm per axis, does not
/// put a perceived cube into an obstacle).
pub const CUBE_OBSTACLE_GAP_M: f32 = 0.005;

/// The gap between two footprints, metres (0 when they overlap): the least
/// distance from a corner of one to the other (two convex polygons are
/// nearest at a corner of one of them).
pub fn footprint_gap_m(a: &Footprint, b: &Footprint) -> f32 {
    if a.overlaps(b) {
        return 0.0;
    }
    let from = |p: &Footprint, q: &Footprint| {
        p.corners()
            .iter()
            .map(|c| distance_to_footprint_m(*c, q))
            .fold(f32::INFINITY, f32::min)
    };
    from(a, b).min(from(b, a))
}

/// The distance from `p` to the footprint `fp` (0 inside it), metres.
pub fn distance_to_footprint_m(p: [f32; 2], fp: &Footprint) -> f32 {
    let (s, c) = fp.yaw_rad.sin_cos();
    let d = [p[0] - fp.xy_m[0], p[1] - fp.xy_m[1]];
    // into the footprint's own frame
    let local = [c * d[0] + s * d[1], -s * d[0] + c * d[1]];
    let out = [
        (local[0].abs() - fp.half_m[0]).max(0.0),
        (local[1].abs() - fp.half_m[1]).max(0.0),
    ];
    (out[0] * out[0] + out[1] * out[1]).sqrt()
}

/// Whether the centre of `cube` stands beside (within [`NEAR_OBSTACLE_M`] of) some obstacle of `scene`.
pub fn beside_an_obstacle(cell: &CellSpec, scene: &Scene, cube: &Cube) -> bool {
    scene
        .obstacles
        .iter()
        .any(|o| distance_to_footprint_m(cube.xy_m, &Scene::obstacle_footprint(cell, o)) <= NEAR_OBSTACLE_M)
}

/// Whether obstacle `o` is one of the place area's: wholly within
/// [`PLACE_AREA_RADIUS_M`] of the target.
pub fn in_place_area(cell: &CellSpec, o: &Obstacle) -> bool {
    let [tx, ty] = cell.place_xy_m;
    Scene::obstacle_footprint(cell, o)
        .corners()
        .iter()
        .all(|c| ((c[0] - tx).powi(2) + (c[1] - ty).powi(2)).sqrt() <= PLACE_AREA_RADIUS_M)
}

/// One cluttered layout; `Err` names the item that ran out of draws.
pub(super) fn layout(cell: &CellSpec, rng: &mut SplitMix64) -> Result<Scene, Item> {
    let count = MIN_OBSTACLES + (rng.next_u64() % (MAX_OBSTACLES - MIN_OBSTACLES + 1) as u64) as usize;
    let at_place = 1 + (rng.next_u64() % 2) as usize;
    let mut scene = Scene::default();
    let region = obstacle_region(cell);
    for k in 0..count {
        let size_m = cell.obstacle_block_size_m(k);
        let half = [size_m[0] / 2.0, size_m[1] / 2.0];
        let placing = k >= count - at_place;
        let fits = |o: &Obstacle| {
            let fp = Scene::obstacle_footprint(cell, o);
            let on_spot = if placing {
                let d = distance_to_footprint_m(cell.place_xy_m, &fp);
                inside(&fp, &cell.table)
                    && in_place_area(cell, o)
                    && (PLACE_KEEP_CLEAR_M..=PLACE_OBSTRUCTION_M).contains(&d)
            } else {
                inside(&fp, &region)
            };
            on_spot
                && scene
                    .obstacles
                    .iter()
                    .all(|p| !fp.overlaps(&Scene::obstacle_footprint(cell, p)))
        };
        let area = if placing { place_square(cell) } else { region };
        let obstacle = (0..DRAWS_PER_ITEM)
            .map(|_| {
                let (xy_m, yaw_rad) = draw(rng, &area, half);
                block(cell, k, xy_m, yaw_rad)
            })
            .find(fits)
            .ok_or(Item::Obstacle(k as u8))?;
        // at most MAX_OBSTACLES (6), below the scene's capacity
        let _ = scene.obstacles.push(obstacle);
    }
    let picking: Vec<Footprint> = scene
        .obstacles
        .iter()
        .filter(|o| !in_place_area(cell, o))
        .map(|o| Scene::obstacle_footprint(cell, o))
        .collect();
    let cube_half = [cell.cube_size_m[0] / 2.0, cell.cube_size_m[1] / 2.0];
    for id in 0..cell.cubes_per_group {
        let beside = id % 2 == 0;
        let cube = (0..DRAWS_PER_ITEM)
            .map(|_| {
                let (xy_m, yaw_rad) = if beside {
                    draw_beside(rng, &picking, cube_half)
                } else {
                    draw(rng, &cell.picking_area, cube_half)
                };
                Cube { id, xy_m, yaw_rad }
            })
            .find(|c| {
                cube_fits(cell, &scene, c)
                    && beside_an_obstacle(cell, &scene, c) == beside
                    && scene.obstacles.iter().all(|o| {
                        footprint_gap_m(&Scene::cube_footprint(cell, c), &Scene::obstacle_footprint(cell, o))
                            >= CUBE_OBSTACLE_GAP_M
                    })
            })
            .ok_or(Item::Cube(id))?;
        // cubes_per_group <= MAX_CUBES was checked
        let _ = scene.cubes.push(cube);
    }
    Ok(scene)
}

/// The square around the place area, where place-area obstacles are drawn.
fn place_square(cell: &CellSpec) -> Rect {
    let [tx, ty] = cell.place_xy_m;
    let r = PLACE_AREA_RADIUS_M;
    Rect {
        min_xy_m: [tx - r, ty - r],
        max_xy_m: [tx + r, ty + r],
    }
}

/// A cube centre and yaw beside one of `obstacles` (drawn uniformly among
/// them): uniform in its footprint's bounding square grown by
/// [`NEAR_OBSTACLE_M`]; the caller keeps only draws that fit and stand
/// beside it. Without obstacles, a draw nowhere (rejected).
fn draw_beside(rng: &mut SplitMix64, obstacles: &[Footprint], cube_half_m: [f32; 2]) -> ([f32; 2], f32) {
    if obstacles.is_empty() {
        return ([f32::NAN; 2], 0.0);
    }
    let k = (rng.next_u64() % obstacles.len() as u64) as usize;
    let fp = &obstacles[k];
    let reach = fp.half_m[0].hypot(fp.half_m[1]) + NEAR_OBSTACLE_M;
    let area = Rect {
        min_xy_m: [fp.xy_m[0] - reach, fp.xy_m[1] - reach],
        max_xy_m: [fp.xy_m[0] + reach, fp.xy_m[1] + reach],
    };
    draw(rng, &area, cube_half_m)
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

    use super::super::{SceneMode, generate};
    use super::*;
    use twinarm_shared::PAPER_CELL;

    fn scene(seed: u64) -> Scene {
        generate(&PAPER_CELL, seed, SceneMode::Cluttered).unwrap()
    }

    #[test]
    fn equal_seeds_give_identical_scenes_and_other_seeds_others() {
        for seed in [1, 2, 77, u64::MAX] {
            assert_eq!(scene(seed), scene(seed));
        }
        assert_ne!(scene(1), scene(2));
        // not the random-obstacles draws
        assert_ne!(
            scene(1).obstacles,
            generate(&PAPER_CELL, 1, SceneMode::RandomObstacles).unwrap().obstacles
        );
    }

    #[test]
    fn every_scene_is_valid_with_3_to_6_obstacles_of_the_cells_block_sizes_and_every_count_occurs() {
        let cell = PAPER_CELL;
        let mut counts = [0_u32; MAX_OBSTACLES + 1];
        let mut heights = Vec::new();
        for seed in 1..=300 {
            let s = scene(seed);
            assert_eq!(s.validate(&cell), Ok(()), "seed {seed}");
            assert_eq!(s.cubes.len(), usize::from(cell.cubes_per_group));
            let n = s.obstacles.len();
            assert!(
                (MIN_OBSTACLES..=MAX_OBSTACLES).contains(&n),
                "seed {seed}: {n} obstacles"
            );
            counts[n] += 1;
            for (k, o) in s.obstacles.iter().enumerate() {
                // obstacle k is block k: the table's size, fixed per index
                assert_eq!(o.size_m, cell.listed_obstacle_size_m(k), "seed {seed}");
                let size = o.size_in(&cell);
                for (a, v) in size.iter().enumerate() {
                    let [lo, hi] = if a < 2 { SIDE_SCALE } else { HEIGHT_SCALE };
                    let nominal = cell.obstacle_size_m[a];
                    assert!(
                        *v >= lo * nominal - 1e-6 && *v <= hi * nominal + 1e-6,
                        "seed {seed}: size {size:?}"
                    );
                }
                heights.push(size[2]);
            }
        }
        assert!(counts[MIN_OBSTACLES..].iter().all(|&c| c > 0), "{counts:?}");
        let lo = heights.iter().copied().fold(f32::INFINITY, f32::min);
        let hi = heights.iter().copied().fold(0.0, f32::max);
        assert!(hi - lo > 0.01, "heights vary: {lo} to {hi}");
    }

    #[test]
    fn another_block_table_gives_other_sizes_at_the_same_indices() {
        let cell = CellSpec {
            obstacle_blocks: twinarm_shared::ObstacleBlocks::new(&[twinarm_shared::ObstacleBlock {
                index: 0,
                size_m: [0.04, 0.05, 0.07],
            }]),
            ..PAPER_CELL
        };
        for seed in 1..=20 {
            let s = generate(&cell, seed, SceneMode::Cluttered).unwrap();
            assert_eq!(s.obstacles[0].size_m, Some([0.04, 0.05, 0.07]));
            assert_eq!(s.obstacles[1].size_m, None);
            assert_eq!(s.obstacles[2].size_m, None, "not listed in this table");
        }
    }

    #[test]
    fn cubes_stand_beside_obstacles_and_in_the_open() {
        let cell = PAPER_CELL;
        let (mut beside, mut open) = (0, 0);
        for seed in 1..=100 {
            let s = scene(seed);
            let near = s.cubes.iter().filter(|c| beside_an_obstacle(&cell, &s, c)).count();
            assert!(near >= 1, "seed {seed}: no cube beside an obstacle");
            beside += near;
            open += s.cubes.len() - near;
        }
        assert!(beside >= 300 && open >= 300, "{beside} beside, {open} in the open");
    }

    #[test]
    fn the_place_area_is_partly_obstructed_and_the_target_kept_clear() {
        let cell = PAPER_CELL;
        for seed in 1..=200 {
            let s = scene(seed);
            let distances: Vec<f32> = s
                .obstacles
                .iter()
                .map(|o| distance_to_footprint_m(cell.place_xy_m, &Scene::obstacle_footprint(&cell, o)))
                .collect();
            let at_place = s.obstacles.iter().filter(|o| in_place_area(&cell, o)).count();
            assert!((1..=2).contains(&at_place), "seed {seed}: {at_place} in the place area");
            assert!(
                distances.iter().any(|&d| d <= PLACE_OBSTRUCTION_M),
                "seed {seed}: {distances:?}"
            );
            assert!(
                distances.iter().all(|&d| d >= PLACE_KEEP_CLEAR_M),
                "seed {seed}: {distances:?}"
            );
        }
    }

    #[test]
    fn every_cube_keeps_its_gap_from_every_obstacle() {
        let cell = PAPER_CELL;
        let mut least = f32::INFINITY;
        for seed in 1..=200 {
            let s = scene(seed);
            for c in &s.cubes {
                for o in &s.obstacles {
                    let gap = footprint_gap_m(&Scene::cube_footprint(&cell, c), &Scene::obstacle_footprint(&cell, o));
                    assert!(
                        gap >= CUBE_OBSTACLE_GAP_M,
                        "seed {seed}: cube {} {gap} m from {o:?}",
                        c.id
                    );
                    least = least.min(gap);
                }
            }
        }
        // cubes do stand close beside obstacles
        assert!(least < 0.007, "{least}");
    }

    #[test]
    fn the_gap_between_footprints_is_zero_when_they_overlap_and_a_corner_distance_otherwise() {
        let square = |xy_m: [f32; 2], yaw_rad: f32| Footprint {
            xy_m,
            half_m: [0.01, 0.01],
            yaw_rad,
        };
        let a = square([0.0, 0.0], 0.0);
        assert_eq!(footprint_gap_m(&a, &square([0.015, 0.0], 0.0)), 0.0);
        assert!((footprint_gap_m(&a, &square([0.05, 0.0], 0.0)) - 0.03).abs() < 1e-6);
        // a diamond's corner points at a's edge: nearest at the diamond's corner
        let d = square([0.05, 0.0], core::f32::consts::FRAC_PI_4);
        let expected = 0.05 - 0.01 * core::f32::consts::SQRT_2 - 0.01;
        assert!((footprint_gap_m(&a, &d) - expected).abs() < 1e-6);
        assert_eq!(footprint_gap_m(&a, &d), footprint_gap_m(&d, &a));
    }

    #[test]
    fn the_distance_to_a_footprint_is_zero_inside_and_euclidean_outside() {
        let fp = Footprint {
            xy_m: [1.0, 2.0],
            half_m: [0.1, 0.2],
            yaw_rad: core::f32::consts::FRAC_PI_2,
        };
        assert_eq!(distance_to_footprint_m([1.0, 2.0], &fp), 0.0);
        // turned a quarter: its x half (0.1) lies along the world's y
        assert!((distance_to_footprint_m([1.5, 2.0], &fp) - 0.3).abs() < 1e-5);
        assert!((distance_to_footprint_m([1.0, 2.4], &fp) - 0.3).abs() < 1e-5);
        assert!((distance_to_footprint_m([1.5, 2.4], &fp) - 0.3_f32.hypot(0.3)).abs() < 1e-5);
    }
}
