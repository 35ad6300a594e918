//! The moving bodies: link boxes, the gripper's palm and fingers, the held
//! cube; each in the frame of the link that carries it, posed into the world
//! from the forward kinematics.

use nalgebra::{Matrix3, Vector3};
use twinarm_rt_core::Iso;
use twinarm_shared::{GripperSpec, JOINT_COUNT, LINK_COUNT, LinkBox};

use super::body::Body;

/// Most moving bodies at once: the model's link boxes, palm, two fingers, held cube.
pub(crate) const MAX_BODIES: usize = LINK_COUNT + 4;

/// The link that carries the gripper and the held cube (the flange).
pub(crate) const FLANGE_LINK: u8 = 6;

/// A convex shape in some frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) enum Shape {
    /// The segment `a`..`b` swept by a sphere of `radius`.
    Capsule {
        /// First end.
        a: Vector3<f32>,
        /// Second end.
        b: Vector3<f32>,
        /// Radius, metres.
        radius: f32,
    },
    /// A box: centre, rotation (its columns are the box axes) and half sizes.
    Cuboid {
        /// Rotation.
        rot: Matrix3<f32>,
        /// Centre.
        center: Vector3<f32>,
        /// Half sizes along the box axes, metres.
        half: Vector3<f32>,
    },
}

impl Shape {
    /// The shape moved by `frame`.
    pub(crate) fn transformed(&self, frame: &Iso) -> Shape {
        match *self {
            Shape::Capsule { a, b, radius } => Shape::Capsule {
                a: frame.r * a + frame.t,
                b: frame.r * b + frame.t,
                radius,
            },
            Shape::Cuboid { rot, center, half } => Shape::Cuboid {
                rot: frame.r * rot,
                center: frame.r * center + frame.t,
                half,
            },
        }
    }

    /// The largest distance from the frame origin to a point of the shape.
    pub(crate) fn reach_m(&self) -> f32 {
        match *self {
            Shape::Capsule { a, b, radius } => a.norm().max(b.norm()) + radius,
            Shape::Cuboid { rot, center, half } => {
                let mut m = 0.0_f32;
                for sx in [-1.0, 1.0] {
                    for sy in [-1.0, 1.0] {
                        for sz in [-1.0, 1.0] {
                            let corner = center + rot * Vector3::new(sx * half.x, sy * half.y, sz * half.z);
                            m = m.max(corner.norm());
                        }
                    }
                }
                m
            }
        }
    }
}

/// A moving body in its link frame, with the margins its pairs get.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct MovingBody {
    /// Its name.
    pub body: Body,
    /// The link whose frame `local` is in (0 = `Link_0` .. 6 = flange).
    pub link: u8,
    /// The shape in the link frame.
    pub local: Shape,
    /// Margin against cubes and obstacles, metres.
    pub margin_m: f32,
    /// Margin against the table, metres; `None` when the pair is not checked
    /// (`Link_0` and `Link_1` are bolted to it; a resting held cube).
    pub table_margin_m: Option<f32>,
    /// A cube this body is not checked against: the cube between the fingers
    /// (fingers only), or the held cube's empty place in the scene (all bodies).
    pub ignores_cube: Option<u8>,
    /// True when `local` is a box whose axes are the link frame's (rotation
    /// the identity): posing it takes the frame's rotation as it is.
    pub axis_aligned: bool,
    /// A box's bounding-sphere radius, the norm of its half sizes (they do
    /// not change with the pose or the opening), computed once; 0 for a
    /// capsule, whose sphere depends on the pose.
    pub sphere_radius_m: f32,
}

impl MovingBody {
    /// A placeholder for unused slots of a [`BodySet`].
    const NONE: Self = Self {
        body: Body::Link(0),
        link: 0,
        local: Shape::Capsule {
            a: Vector3::new(0.0, 0.0, 0.0),
            b: Vector3::new(0.0, 0.0, 0.0),
            radius: 0.0,
        },
        margin_m: 0.0,
        table_margin_m: None,
        ignores_cube: None,
        axis_aligned: false,
        sphere_radius_m: 0.0,
    };

    /// Link `link`'s body from the model's box, with `margin_m`.
    pub(crate) fn link_box(link: u8, b: &LinkBox, margin_m: f32) -> Self {
        let half = Vector3::from(b.half_extents_m());
        Self {
            body: Body::Link(link),
            link,
            local: Shape::Cuboid {
                rot: Matrix3::identity(),
                center: Vector3::from(b.center_m()),
                half,
            },
            margin_m,
            table_margin_m: if link <= 1 { None } else { Some(margin_m) },
            ignores_cube: None,
            axis_aligned: true,
            sphere_radius_m: half.norm(),
        }
    }

    /// The palm, in the flange frame: a box from the flange face (z = 0) to
    /// `palm_size_m[2]`.
    pub(crate) fn palm(g: &GripperSpec, margin_m: f32) -> Self {
        let [px, py, pz] = g.palm_size_m;
        let half = Vector3::new(px / 2.0, py / 2.0, pz / 2.0);
        Self {
            body: Body::Palm,
            link: FLANGE_LINK,
            local: Shape::Cuboid {
                rot: Matrix3::identity(),
                center: Vector3::new(0.0, 0.0, pz / 2.0),
                half,
            },
            margin_m,
            table_margin_m: Some(margin_m),
            ignores_cube: None,
            axis_aligned: true,
            sphere_radius_m: half.norm(),
        }
    }

    /// A finger, in the flange frame: hanging from the palm's bottom face, its
    /// inner face at x = -opening/2 (left) or +opening/2 (right).
    pub(crate) fn finger(g: &GripperSpec, body: Body, opening_m: f32, margin_m: f32) -> Self {
        let [fx, fy, fz] = g.finger_size_m;
        Self {
            body,
            link: FLANGE_LINK,
            local: finger_shape(g, body == Body::FingerRight, opening_m),
            margin_m,
            table_margin_m: Some(margin_m),
            ignores_cube: None,
            axis_aligned: true,
            sphere_radius_m: Vector3::new(fx / 2.0, fy / 2.0, fz / 2.0).norm(),
        }
    }

    /// The held cube, in the flange frame at `in_flange`, with half sizes
    /// `half`; `table_margin_m` as [`MovingBody::table_margin_m`].
    pub(crate) fn held_cube(
        id: u8,
        in_flange: &Iso,
        half: Vector3<f32>,
        margin_m: f32,
        table_margin_m: Option<f32>,
    ) -> Self {
        Self {
            body: Body::HeldCube(id),
            link: FLANGE_LINK,
            local: Shape::Cuboid {
                rot: in_flange.r,
                center: in_flange.t,
                half,
            },
            margin_m,
            table_margin_m,
            ignores_cube: None,
            axis_aligned: false,
            sphere_radius_m: half.norm(),
        }
    }
}

/// A finger's box in the flange frame at `opening_m`.
pub(crate) fn finger_shape(g: &GripperSpec, right: bool, opening_m: f32) -> Shape {
    let [fx, fy, fz] = g.finger_size_m;
    let x = opening_m / 2.0 + fx / 2.0;
    Shape::Cuboid {
        rot: Matrix3::identity(),
        center: Vector3::new(if right { x } else { -x }, 0.0, g.palm_size_m[2] + fz / 2.0),
        half: Vector3::new(fx / 2.0, fy / 2.0, fz / 2.0),
    }
}

/// The moving bodies of one state, distal first (fingers, palm, held cube,
/// then the links from the flange down), so the closest pair is usually met
/// early.
#[derive(Clone, Copy, Debug)]
pub(crate) struct BodySet {
    items: [MovingBody; MAX_BODIES],
    len: usize,
}

impl BodySet {
    /// An empty set.
    pub(crate) fn new() -> Self {
        Self {
            items: [MovingBody::NONE; MAX_BODIES],
            len: 0,
        }
    }

    /// Adds `b`; a set is sized for every body a state can have, so a push
    /// beyond it is a programming error, caught in debug builds.
    pub(crate) fn push(&mut self, b: MovingBody) {
        debug_assert!(self.len < MAX_BODIES, "body set overflow");
        if let Some(slot) = self.items.get_mut(self.len) {
            *slot = b;
            self.len += 1;
        }
    }

    /// The bodies.
    pub(crate) fn as_slice(&self) -> &[MovingBody] {
        &self.items[..self.len]
    }

    /// The bodies, mutably.
    pub(crate) fn as_mut_slice(&mut self) -> &mut [MovingBody] {
        &mut self.items[..self.len]
    }
}

/// A body posed in the world, with its bounding volumes.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Posed {
    /// The shape in world coordinates.
    pub shape: Shape,
    /// Smallest corner of its axis-aligned bounding box.
    pub aabb_min: Vector3<f32>,
    /// Largest corner of its axis-aligned bounding box.
    pub aabb_max: Vector3<f32>,
    /// Centre of its bounding sphere: a box's centre, a capsule's bounding
    /// box's centre.
    pub sphere_center: Vector3<f32>,
    /// Radius of that sphere: the norm of the box's (or the capsule's
    /// bounding box's) half sizes, computed once per pose.
    pub sphere_radius: f32,
}

impl Posed {
    /// A placeholder for unused slots.
    pub(crate) const NONE: Self = Self {
        shape: MovingBody::NONE.local,
        aabb_min: Vector3::new(0.0, 0.0, 0.0),
        aabb_max: Vector3::new(0.0, 0.0, 0.0),
        sphere_center: Vector3::new(0.0, 0.0, 0.0),
        sphere_radius: 0.0,
    };

    /// `shape` (in world coordinates) with its bounding box and sphere.
    #[inline]
    pub(crate) fn new(shape: Shape) -> Self {
        match shape {
            Shape::Capsule { a, b, radius } => {
                let r = Vector3::repeat(radius);
                let (aabb_min, aabb_max) = (a.inf(&b) - r, a.sup(&b) + r);
                Self {
                    shape,
                    aabb_min,
                    aabb_max,
                    sphere_center: (aabb_min + aabb_max) * 0.5,
                    sphere_radius: ((aabb_max - aabb_min) * 0.5).norm(),
                }
            }
            Shape::Cuboid { rot, center, half } => Self::cuboid(rot, center, half, half.norm()),
        }
    }

    /// The box `rot`, `center`, `half` (in world coordinates) whose
    /// bounding-sphere radius, `half.norm()`, is `sphere_radius`.
    #[inline]
    pub(crate) fn cuboid(rot: Matrix3<f32>, center: Vector3<f32>, half: Vector3<f32>, sphere_radius: f32) -> Self {
        let ext = rot.abs() * half;
        Self {
            shape: Shape::Cuboid { rot, center, half },
            aabb_min: center - ext,
            aabb_max: center + ext,
            sphere_center: center,
            sphere_radius,
        }
    }
}

/// The world frame of link `link` (0 = `Link_0`, whose frame is `base`;
/// `k` >= 1, the frame `links[k - 1]`, as [`twinarm_rt_core::Frames::joints`] has them).
pub(crate) fn link_frame<'a>(links: &'a [Iso; JOINT_COUNT], base: &'a Iso, link: u8) -> &'a Iso {
    match link {
        0 => base,
        k => links.get(usize::from(k) - 1).unwrap_or(&links[JOINT_COUNT - 1]),
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used)]

    use twinarm_shared::PAPER_CELL;

    use super::*;

    #[test]
    fn fingers_inner_faces_sit_at_half_the_opening() {
        let g = PAPER_CELL.gripper;
        for (right, sign) in [(false, -1.0_f32), (true, 1.0)] {
            let Shape::Cuboid { center, half, .. } = finger_shape(&g, right, 0.03) else {
                panic!("a finger is a box");
            };
            let inner = center.x - sign * half.x;
            assert!((inner - sign * 0.015).abs() < 1e-6);
            assert!((center.z + half.z - g.fingertip_length_m()).abs() < 1e-6);
        }
    }

    #[test]
    fn palm_spans_the_flange_face_to_its_depth() {
        let g = PAPER_CELL.gripper;
        let p = Posed::new(MovingBody::palm(&g, 0.0).local);
        assert!(p.aabb_min.z.abs() < 1e-6);
        assert!((p.aabb_max.z - g.palm_size_m[2]).abs() < 1e-6);
        assert!((p.aabb_max.x - g.palm_size_m[0] / 2.0).abs() < 1e-6);
    }

    #[test]
    fn reach_is_the_farthest_corner() {
        let s = Shape::Cuboid {
            rot: Matrix3::identity(),
            center: Vector3::new(0.0, 0.0, 1.0),
            half: Vector3::new(1.0, 2.0, 2.0),
        };
        assert!((s.reach_m() - (1.0_f32 + 4.0 + 9.0).sqrt()).abs() < 1e-6);
        let c = Shape::Capsule {
            a: Vector3::new(0.0, 0.0, 0.0),
            b: Vector3::new(0.3, 0.0, 0.4),
            radius: 0.1,
        };
        assert!((c.reach_m() - 0.6).abs() < 1e-6);
    }

    #[test]
    fn a_turned_box_has_a_wider_bounding_box() {
        let r = nalgebra::Rotation3::from_axis_angle(&Vector3::z_axis(), core::f32::consts::FRAC_PI_4).into_inner();
        let p = Posed::new(Shape::Cuboid {
            rot: r,
            center: Vector3::zeros(),
            half: Vector3::new(1.0, 1.0, 1.0),
        });
        assert!((p.aabb_max.x - 2.0_f32.sqrt()).abs() < 1e-5);
        assert!((p.aabb_max.z - 1.0).abs() < 1e-6);
    }
}
