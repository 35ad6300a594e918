//! The static environment: the table, the cubes and the obstacles of a scene,
//! as boxes with precomputed bounding volumes and parry shapes.

use nalgebra::Vector3;
use parry3d::math::Vector as GVec;
use parry3d::shape::Cuboid;
use twinarm_shared::{CellSpec, Scene};

use super::body::Body;

/// A box standing still in the world, turned about the vertical only.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Block {
    /// Its name.
    pub body: Body,
    /// Centre, metres.
    pub center: Vector3<f32>,
    /// Cosine of its yaw.
    pub cos_yaw: f32,
    /// Sine of its yaw.
    pub sin_yaw: f32,
    /// Half sizes along its own axes, metres.
    pub half: Vector3<f32>,
    /// Radius of its bounding sphere about `center`, metres.
    pub radius: f32,
    /// Smallest corner of its axis-aligned bounding box.
    pub aabb_min: Vector3<f32>,
    /// Largest corner of its axis-aligned bounding box.
    pub aabb_max: Vector3<f32>,
    /// The parry shape, centred at its own origin.
    pub cuboid: Cuboid,
}

impl Block {
    /// A box of `size` standing on the table top (z = 0) at `xy`, turned by `yaw`.
    pub(crate) fn standing(body: Body, xy: [f32; 2], yaw_rad: f32, size: [f32; 3]) -> Self {
        Self::new(body, Vector3::new(xy[0], xy[1], size[2] / 2.0), yaw_rad, size)
    }

    /// A box of `size` centred at `center`, turned by `yaw_rad` about the vertical.
    pub(crate) fn new(body: Body, center: Vector3<f32>, yaw_rad: f32, size: [f32; 3]) -> Self {
        let half = Vector3::new(size[0] / 2.0, size[1] / 2.0, size[2] / 2.0);
        let (sin_yaw, cos_yaw) = yaw_rad.sin_cos();
        let ext = Vector3::new(
            cos_yaw.abs() * half.x + sin_yaw.abs() * half.y,
            sin_yaw.abs() * half.x + cos_yaw.abs() * half.y,
            half.z,
        );
        Self {
            body,
            center,
            cos_yaw,
            sin_yaw,
            half,
            radius: half.norm(),
            aabb_min: center - ext,
            aabb_max: center + ext,
            cuboid: Cuboid::new(GVec::new(half.x, half.y, half.z)),
        }
    }

    /// A world point in the block's own frame.
    pub(crate) fn local_point(&self, p: &Vector3<f32>) -> Vector3<f32> {
        let d = p - self.center;
        Vector3::new(
            self.cos_yaw * d.x + self.sin_yaw * d.y,
            -self.sin_yaw * d.x + self.cos_yaw * d.y,
            d.z,
        )
    }
}

/// The table and the blocks standing on it.
#[derive(Clone, Debug)]
pub(crate) struct Environment {
    /// The table: a slab of the table's rectangle whose top face is z = 0.
    pub table: Block,
    /// Cubes, then obstacles.
    pub blocks: Vec<Block>,
    /// Smallest corner of the blocks' common bounding box.
    pub blocks_min: Vector3<f32>,
    /// Largest corner of the blocks' common bounding box.
    pub blocks_max: Vector3<f32>,
}

impl Environment {
    /// The environment of `scene` in `cell`, the table `table_thickness_m`
    /// thick. Both are assumed validated.
    pub(crate) fn new(cell: &CellSpec, scene: &Scene, table_thickness_m: f32) -> Self {
        let t = &cell.table;
        let size = [
            t.max_xy_m[0] - t.min_xy_m[0],
            t.max_xy_m[1] - t.min_xy_m[1],
            table_thickness_m,
        ];
        let center = Vector3::new(
            (t.min_xy_m[0] + t.max_xy_m[0]) / 2.0,
            (t.min_xy_m[1] + t.max_xy_m[1]) / 2.0,
            -table_thickness_m / 2.0,
        );
        let table = Block::new(Body::Table, center, 0.0, size);
        let mut blocks = Vec::with_capacity(scene.cubes.len() + scene.obstacles.len());
        for c in &scene.cubes {
            blocks.push(Block::standing(Body::Cube(c.id), c.xy_m, c.yaw_rad, cell.cube_size_m));
        }
        for (i, o) in scene.obstacles.iter().enumerate() {
            let i = u8::try_from(i).unwrap_or(u8::MAX);
            blocks.push(Block::standing(Body::Obstacle(i), o.xy_m, o.yaw_rad, o.size_in(cell)));
        }
        let mut blocks_min = Vector3::repeat(f32::INFINITY);
        let mut blocks_max = Vector3::repeat(f32::NEG_INFINITY);
        for b in &blocks {
            blocks_min = blocks_min.inf(&b.aabb_min);
            blocks_max = blocks_max.sup(&b.aabb_max);
        }
        Self {
            table,
            blocks,
            blocks_min,
            blocks_max,
        }
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used)]

    use twinarm_shared::{Cube, Obstacle, PAPER_CELL};

    use super::*;

    #[test]
    fn the_table_top_is_z_zero_and_blocks_stand_on_it() {
        let mut s = Scene::default();
        s.cubes
            .push(Cube {
                id: 4,
                xy_m: [0.1, 0.4],
                yaw_rad: 0.3,
            })
            .unwrap();
        s.obstacles.push(Obstacle::at([-0.1, 0.45], 0.0)).unwrap();
        let e = Environment::new(&PAPER_CELL, &s, 0.02);
        assert!(e.table.aabb_max.z.abs() < 1e-7);
        assert!((e.table.aabb_max.x - 0.6).abs() < 1e-6 && (e.table.aabb_min.y + 0.6).abs() < 1e-6);
        assert_eq!(e.blocks[0].body, Body::Cube(4));
        assert_eq!(e.blocks[1].body, Body::Obstacle(0));
        assert!(e.blocks[0].aabb_min.z.abs() < 1e-7 && (e.blocks[0].aabb_max.z - 0.06).abs() < 1e-6);
        assert!((e.blocks[1].aabb_max.z - 0.09).abs() < 1e-6);
        assert!((e.blocks_max.z - 0.09).abs() < 1e-6);
    }

    #[test]
    fn local_point_undoes_the_yaw() {
        let b = Block::standing(
            Body::Cube(0),
            [0.1, 0.2],
            core::f32::consts::FRAC_PI_2,
            [0.03, 0.03, 0.06],
        );
        // the block's own x axis points along world +y
        let p = b.local_point(&Vector3::new(0.1, 0.3, 0.03));
        assert!((p - Vector3::new(0.1, 0.0, 0.0)).norm() < 1e-6);
    }
}
