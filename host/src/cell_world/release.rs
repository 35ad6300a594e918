//! Letting a cube go: it drops straight down, upright, at the yaw it was
//! held with, onto the highest of the table, the obstacles' tops and the
//! other cubes' tops whose footprint its own overlaps and that lie below it.
//! A cube lowered into another that stands where it is placed (the
//! planner's scene does not hold it: the page keeps its placed cubes) was
//! stopped by its top: it comes to rest on it.

use nalgebra::Vector2;
use twinarm_rt_core::Iso;
use twinarm_shared::{CellSpec, Obstacle};

use super::body::CubeBody;

/// A support's top is below the falling cube's bottom when it is no more
/// than this above it, metres (a cube released resting on another).
const BELOW_TOLERANCE_M: f32 = 0.002;

/// A cube lowered into another overlaps its footprint by more than this
/// on every side to press on its top, metres (less: it touches its edge).
const PRESS_MARGIN_M: f32 = 0.002;

/// A footprint: centre, yaw and half sizes, metres.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Footprint {
    center: Vector2<f32>,
    yaw_rad: f32,
    half: Vector2<f32>,
}

impl Footprint {
    fn axes(&self) -> [Vector2<f32>; 2] {
        let (s, c) = self.yaw_rad.sin_cos();
        [Vector2::new(c, s), Vector2::new(-s, c)]
    }

    /// Half the footprint's width along the unit vector `axis`.
    fn radius_along(&self, axis: &Vector2<f32>) -> f32 {
        let [a, b] = self.axes();
        self.half.x * a.dot(axis).abs() + self.half.y * b.dot(axis).abs()
    }
}

/// True when the two footprints overlap (with some area: the separating-axis test).
fn overlap(a: &Footprint, b: &Footprint) -> bool {
    let d = b.center - a.center;
    a.axes()
        .iter()
        .chain(b.axes().iter())
        .all(|axis| d.dot(axis).abs() < a.radius_along(axis) + b.radius_along(axis) - 1e-6)
}

/// Where a cube held at world pose `held` comes to rest when let go:
/// `others` the cubes that stand in the cell, `obstacles` the scene's.
pub fn drop_vertically(id: u8, held: &Iso, cell: &CellSpec, others: &[CubeBody], obstacles: &[Obstacle]) -> CubeBody {
    let size = cell.cube_size_m;
    // upright at the yaw of its edge that lies most level
    let x = held.r.column(0);
    let y = held.r.column(1);
    let edge = if x.z.abs() <= y.z.abs() { x } else { y };
    let yaw_rad = edge.y.atan2(edge.x);
    let bottom_z = held.t.z - size[2] / 2.0;
    let me = Footprint {
        center: Vector2::new(held.t.x, held.t.y),
        yaw_rad,
        half: Vector2::new(size[0], size[1]) / 2.0,
    };
    // the footprint that presses on another cube's top (not a touch at its edge)
    let pressing = Footprint {
        half: me.half - Vector2::repeat(PRESS_MARGIN_M),
        ..me
    };
    let mut rest_z = 0.0_f32;
    // `cube`: a cube's top, which stops a cube lowered into it
    let mut support = |fp: Footprint, top_z: f32, cube: bool| {
        let below = top_z <= bottom_z + BELOW_TOLERANCE_M && overlap(&me, &fp);
        let pressed = cube && top_z < bottom_z + size[2] && overlap(&pressing, &fp);
        if below || pressed {
            rest_z = rest_z.max(top_z);
        }
    };
    for o in obstacles {
        let s = o.size_in(cell);
        support(
            Footprint {
                center: Vector2::from(o.xy_m),
                yaw_rad: o.yaw_rad,
                half: Vector2::new(s[0], s[1]) / 2.0,
            },
            s[2],
            false,
        );
    }
    for c in others.iter().filter(|c| c.id != id) {
        let fp = Footprint {
            center: Vector2::from(c.xy_m),
            yaw_rad: c.yaw_rad,
            half: Vector2::new(size[0], size[1]) / 2.0,
        };
        support(fp, c.bottom_z_m + size[2], true);
    }
    CubeBody {
        id,
        xy_m: [held.t.x, held.t.y],
        bottom_z_m: rest_z,
        yaw_rad,
    }
}

#[cfg(test)]
mod tests {
    use nalgebra::Vector3;
    use twinarm_shared::PAPER_CELL;

    use super::*;
    use crate::cell_world::body::yaw_rotation;

    /// The cube held upright at `xy`, its bottom `gap` above `z`, turned by `yaw`.
    fn held(xy: [f32; 2], z: f32, gap: f32, yaw: f32) -> Iso {
        Iso {
            r: yaw_rotation(yaw),
            t: Vector3::new(xy[0], xy[1], z + gap + PAPER_CELL.cube_size_m[2] / 2.0),
        }
    }

    #[test]
    fn a_cube_let_go_over_the_table_lands_on_it_where_it_was_held() {
        let c = drop_vertically(3, &held([0.01, -0.49], 0.0, 0.002, 0.2), &PAPER_CELL, &[], &[]);
        assert_eq!(c.id, 3);
        assert_eq!(c.xy_m, [0.01, -0.49]);
        assert_eq!(c.bottom_z_m, 0.0);
        assert!((c.yaw_rad - 0.2).abs() < 1e-6);
    }

    #[test]
    fn a_cube_let_go_over_another_lands_on_its_top() {
        let below = CubeBody {
            id: 1,
            xy_m: [0.0, -0.5],
            bottom_z_m: 0.0,
            yaw_rad: 0.3,
        };
        let top = PAPER_CELL.cube_size_m[2];
        // half over it: on it
        let c = drop_vertically(2, &held([0.015, -0.5], top, 0.01, 0.0), &PAPER_CELL, &[below], &[]);
        assert!((c.bottom_z_m - top).abs() < 1e-6, "{c:?}");
        // beside it: on the table
        let c = drop_vertically(2, &held([0.05, -0.5], top, 0.01, 0.0), &PAPER_CELL, &[below], &[]);
        assert_eq!(c.bottom_z_m, 0.0);
        // held lower than its top (beside it, touching): not on it
        let c = drop_vertically(2, &held([0.031, -0.5], 0.0, 0.001, 0.3), &PAPER_CELL, &[below], &[]);
        assert_eq!(c.bottom_z_m, 0.0);
    }

    #[test]
    fn a_cube_lowered_into_another_rests_on_its_top() {
        let below = CubeBody {
            id: 1,
            xy_m: [0.0, -0.5],
            bottom_z_m: 0.0,
            yaw_rad: 0.0,
        };
        let top = PAPER_CELL.cube_size_m[2];
        // let go at table height where the other stands (the planner did not know of it)
        let c = drop_vertically(2, &held([0.004, -0.5], 0.0, 0.001, 0.1), &PAPER_CELL, &[below], &[]);
        assert!((c.bottom_z_m - top).abs() < 1e-6, "{c:?}");
        assert_eq!(c.xy_m, [0.004, -0.5]);
        // on a stack of two: on the upper one
        let upper = CubeBody {
            id: 3,
            bottom_z_m: top,
            ..below
        };
        let c = drop_vertically(
            2,
            &held([0.0, -0.5], top, 0.001, 0.0),
            &PAPER_CELL,
            &[below, upper],
            &[],
        );
        assert!((c.bottom_z_m - 2.0 * top).abs() < 1e-6, "{c:?}");
    }

    #[test]
    fn a_cube_let_go_over_an_obstacle_lands_on_its_top() {
        let o = Obstacle::at([0.1, 0.4], 0.5);
        let h = PAPER_CELL.obstacle_size_m[2];
        let c = drop_vertically(0, &held([0.1, 0.41], h, 0.02, 0.0), &PAPER_CELL, &[], &[o]);
        assert!((c.bottom_z_m - h).abs() < 1e-6);
    }
}
