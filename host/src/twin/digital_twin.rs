//! The twin itself: robot, gripper and scene with their margins, built once
//! and queried many times ([`Twin::check`], [`Twin::certify_motion`]).

use nalgebra::Vector3;
use twinarm_rt_core::{Chain, Iso};
use twinarm_shared::{CellSpec, JOINT_COUNT, JointVector, LINK_COUNT, RobotModel, Scene};

use super::bodies::{BodySet, MovingBody, Posed, Shape, finger_shape, link_frame};
use super::body::Body;
use super::error::TwinError;
use super::self_collision::PairList;
use super::state::{Grasp, HeldCube, TwinState};
use super::world::Environment;

/// Margins and tolerances of the twin.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TwinConfig {
    /// Added around every link box, metres (against the scene and, once per
    /// pair, against the other links and the gripper).
    pub link_margin_m: f32,
    /// Added around the palm and the fingers, metres.
    pub gripper_margin_m: f32,
    /// Added around the held cube against obstacles and other cubes, metres
    /// (against the table it is always 0: the planner sets cubes down 1-2 mm
    /// above it).
    pub held_cube_margin_m: f32,
    /// Thickness of the table slab under z = 0, metres.
    pub table_thickness_m: f32,
    /// Certification stops and reports a collision where a clearance falls
    /// below this, metres; a certified motion keeps at least half of it
    /// everywhere.
    pub certify_epsilon_m: f32,
}

impl Default for TwinConfig {
    /// Links 5 mm, gripper 2 mm, held cube 2 mm, a 2 cm table, epsilon 0.1 mm.
    fn default() -> Self {
        Self {
            link_margin_m: 0.005,
            gripper_margin_m: 0.002,
            held_cube_margin_m: 0.002,
            table_thickness_m: 0.02,
            certify_epsilon_m: 1e-4,
        }
    }
}

impl TwinConfig {
    /// Checks every field.
    pub fn validate(&self) -> Result<(), TwinError> {
        let margin = |v: f32, field| {
            if v.is_finite() && (0.0..=0.1).contains(&v) {
                Ok(())
            } else {
                Err(TwinError::Config {
                    field,
                    requirement: "a finite number of metres in 0 ..= 0.1",
                })
            }
        };
        margin(self.link_margin_m, "link_margin_m")?;
        margin(self.gripper_margin_m, "gripper_margin_m")?;
        margin(self.held_cube_margin_m, "held_cube_margin_m")?;
        if !(self.table_thickness_m.is_finite() && self.table_thickness_m > 0.0 && self.table_thickness_m <= 1.0) {
            return Err(TwinError::Config {
                field: "table_thickness_m",
                requirement: "a finite number of metres in (0, 1]",
            });
        }
        if !(self.certify_epsilon_m.is_finite() && self.certify_epsilon_m > 0.0 && self.certify_epsilon_m <= 0.01) {
            return Err(TwinError::Config {
                field: "certify_epsilon_m",
                requirement: "a finite number of metres in (0, 0.01]",
            });
        }
        Ok(())
    }
}

/// The digital twin of the cell: the arm's link boxes, the gripper, the
/// table, the scene's cubes and obstacles. Immutable once built; every query
/// takes `&self`, so one twin serves many threads.
#[derive(Clone, Debug)]
pub struct Twin {
    pub(crate) model: RobotModel,
    pub(crate) chain: Chain,
    pub(crate) base: Iso,
    pub(crate) cell: CellSpec,
    pub(crate) scene: Scene,
    pub(crate) config: TwinConfig,
    pub(crate) env: Environment,
    /// `offsets_m[j][k]`: the sum of the joint offsets from joint `j + 1`'s
    /// origin to link `k`'s frame origin (0 when `k <= j + 1`), metres; an
    /// upper bound on their distance whatever the joint angles.
    pub(crate) offsets_m: [[f32; LINK_COUNT]; JOINT_COUNT],
    /// The moving bodies without and with a held cube (fingers, palm, the
    /// held cube's slot, the link boxes from the flange down), each with its
    /// margins; [`Twin::bodies`] fills in a state's opening, held cube and
    /// left-out cube.
    body_sets: [BodySet; 2],
    /// The self-collision pairs of the body sets without and with a held
    /// cube, listed once.
    self_pairs: [PairList; 2],
}

impl Twin {
    /// The twin of `scene` in `cell` with the arm `model`. Validates all four.
    pub fn new(model: &RobotModel, cell: &CellSpec, scene: &Scene, config: TwinConfig) -> Result<Self, TwinError> {
        config.validate()?;
        cell.validate()?;
        scene.validate(cell)?;
        let chain = Chain::new(model)?;
        let mut offsets_m = [[0.0; LINK_COUNT]; JOINT_COUNT];
        for (j, row) in offsets_m.iter_mut().enumerate() {
            // link k >= 1 is the frame of joint k; from joint j+1 to joint k add |t_i|, i = j+2 ..= k
            let mut sum = 0.0;
            for (k, cell_k) in row.iter_mut().enumerate().skip(j + 1) {
                if k > j + 1 {
                    sum += Vector3::from(model.joints[k - 1].origin.xyz_m).norm();
                }
                *cell_k = sum;
            }
        }
        let mut twin = Self {
            body_sets: body_sets(model, cell, &config, chain.tool()),
            model: *model,
            chain,
            base: Iso::from_origin(&model.base),
            cell: *cell,
            scene: scene.clone(),
            config,
            env: Environment::new(cell, scene, config.table_thickness_m),
            offsets_m,
            self_pairs: [PairList::of(&BodySet::new()); 2],
        };
        // which bodies a set holds depends only on whether a cube is held
        let free = TwinState::new(JointVector::ZERO, 0.0);
        let held = free.with_grasp(Grasp::Holding(HeldCube {
            id: 0,
            tcp_to_cube: Iso::identity(),
            resting: false,
        }));
        twin.self_pairs = [PairList::of(&twin.bodies(&free)), PairList::of(&twin.bodies(&held))];
        Ok(twin)
    }

    /// The same robot, cell and config with another scene (e.g. after a cube
    /// was placed): cheap, as nothing of the robot is recomputed.
    pub fn with_scene(&self, scene: &Scene) -> Result<Self, TwinError> {
        scene.validate(&self.cell)?;
        Ok(Self {
            scene: scene.clone(),
            env: Environment::new(&self.cell, scene, self.config.table_thickness_m),
            ..self.clone()
        })
    }

    /// The robot model.
    pub fn model(&self) -> &RobotModel {
        &self.model
    }

    /// The kinematic chain (forward kinematics of the model).
    pub fn chain(&self) -> &Chain {
        &self.chain
    }

    /// The cell.
    pub fn cell(&self) -> &CellSpec {
        &self.cell
    }

    /// The scene.
    pub fn scene(&self) -> &Scene {
        &self.scene
    }

    /// The margins and tolerances.
    pub fn config(&self) -> &TwinConfig {
        &self.config
    }

    /// Checks that `state` is one the twin can stand for: finite joints within
    /// the model's limits, an opening within the gripper's range, a grasp
    /// naming a cube of the scene with a rigid attachment.
    pub fn validate_state(&self, state: &TwinState) -> Result<(), TwinError> {
        for (i, (&v, j)) in state.joints.rad.iter().zip(self.model.joints.iter()).enumerate() {
            let joint = u8::try_from(i).unwrap_or(u8::MAX);
            if !v.is_finite() {
                return Err(TwinError::JointNotFinite { joint });
            }
            if v < j.lower_rad || v > j.upper_rad {
                return Err(TwinError::JointOutOfLimits {
                    joint,
                    value_rad: v,
                    lower_rad: j.lower_rad,
                    upper_rad: j.upper_rad,
                });
            }
        }
        let max_m = self.cell.gripper.max_opening_m;
        if !(state.opening_m.is_finite() && (0.0..=max_m).contains(&state.opening_m)) {
            return Err(TwinError::OpeningOutOfRange {
                opening_m: state.opening_m,
                max_m,
            });
        }
        if let Some(id) = state.grasp.cube()
            && self.scene.cube(id).is_none()
        {
            return Err(TwinError::UnknownCube(id));
        }
        if let Grasp::Holding(h) = &state.grasp
            && !is_rigid(&h.tcp_to_cube)
        {
            return Err(TwinError::BadAttachment(h.id));
        }
        Ok(())
    }

    /// Grasps cube `id` with the arm at `joints`: its pose relative to the TCP
    /// from where the scene has it, for [`Grasp::Holding`]. It comes back not
    /// resting: where the cube still stands on the table (the grasp itself),
    /// say so with [`HeldCube::with_resting`], or the held cube touches the
    /// table there.
    pub fn attach_cube(&self, joints: &JointVector, id: u8) -> Result<HeldCube, TwinError> {
        self.validate_state(&TwinState::new(*joints, 0.0))?;
        let cube = self.scene.cube(id).ok_or(TwinError::UnknownCube(id))?;
        let world_cube = Iso {
            r: *nalgebra::Rotation3::from_axis_angle(&Vector3::z_axis(), cube.yaw_rad).matrix(),
            t: Vector3::new(cube.xy_m[0], cube.xy_m[1], self.cell.cube_size_m[2] / 2.0),
        };
        let tcp = self.chain.forward(joints).tcp;
        Ok(HeldCube {
            id,
            tcp_to_cube: inverse(&tcp).compose(&world_cube),
            resting: false,
        })
    }

    /// The world pose of the held cube's centre frame in `state`, when it holds one.
    pub fn held_cube_pose(&self, state: &TwinState) -> Result<Option<Iso>, TwinError> {
        self.validate_state(state)?;
        Ok(state
            .grasp
            .held()
            .map(|h| self.chain.forward(&state.joints).tcp.compose(&h.tcp_to_cube)))
    }

    /// The moving bodies of `state` (assumed validated), distal first: the
    /// set without or with a held cube, built once, with the fingers at the
    /// state's opening, the held cube where it is held and the cube each
    /// body leaves out.
    pub(crate) fn bodies(&self, state: &TwinState) -> BodySet {
        let g = &self.cell.gripper;
        let (mut set, ignored) = match state.grasp {
            Grasp::Free => (self.body_sets[0], None),
            Grasp::AtCube(id) => (self.body_sets[0], Some((id, true))),
            Grasp::Holding(h) => {
                let mut set = self.body_sets[1];
                if let Some(b) = set.as_mut_slice().get_mut(HELD_SLOT) {
                    *b = self.held_body(&h);
                }
                (set, Some((h.id, false)))
            }
        };
        if let [left, right, ..] = set.as_mut_slice() {
            left.local = finger_shape(g, false, state.opening_m);
            right.local = finger_shape(g, true, state.opening_m);
        }
        if let Some((id, fingers_only)) = ignored {
            for b in set.as_mut_slice() {
                if !fingers_only || matches!(b.body, Body::FingerLeft | Body::FingerRight) {
                    b.ignores_cube = Some(id);
                }
            }
        }
        set
    }

    /// The held cube `h` as a moving body on the flange.
    fn held_body(&self, h: &HeldCube) -> MovingBody {
        let [sx, sy, sz] = self.cell.cube_size_m;
        MovingBody::held_cube(
            h.id,
            &self.chain.tool().compose(&h.tcp_to_cube),
            Vector3::new(sx / 2.0, sy / 2.0, sz / 2.0),
            self.config.held_cube_margin_m,
            if h.resting { None } else { Some(0.0) },
        )
    }

    /// The counted self-collision pairs of `set` (a set from [`Twin::bodies`]).
    pub(crate) fn self_pairs(&self, set: &BodySet) -> PairList {
        self.self_pairs
            .iter()
            .find(|l| l.fits(set))
            .copied()
            .unwrap_or_else(|| PairList::of(set))
    }

    /// `body` posed with the links' frames at `links` (as
    /// [`Chain::link_frames`] or [`twinarm_rt_core::Frames::joints`] has them).
    #[inline]
    pub(crate) fn pose(&self, body: &MovingBody, links: &[Iso; JOINT_COUNT]) -> Posed {
        let frame = link_frame(links, &self.base, body.link);
        match body.local {
            Shape::Cuboid { rot, center, half } => {
                // the frame's rotation times the identity is the frame's rotation
                let rot = if body.axis_aligned { frame.r } else { frame.r * rot };
                Posed::cuboid(rot, frame.r * center + frame.t, half, body.sphere_radius_m)
            }
            local => Posed::new(local.transformed(frame)),
        }
    }
}

/// The body sets without and with a held cube (see `Twin::body_sets`).
fn body_sets(model: &RobotModel, cell: &CellSpec, c: &TwinConfig, tool: &Iso) -> [BodySet; 2] {
    let g = &cell.gripper;
    let mut sets = [BodySet::new(); 2];
    for (k, set) in sets.iter_mut().enumerate() {
        set.push(MovingBody::finger(g, Body::FingerLeft, 0.0, c.gripper_margin_m));
        set.push(MovingBody::finger(g, Body::FingerRight, 0.0, c.gripper_margin_m));
        set.push(MovingBody::palm(g, c.gripper_margin_m));
        if k == 1 {
            // a placeholder until `Twin::bodies` puts the held cube in
            let [sx, sy, sz] = cell.cube_size_m;
            let half = Vector3::new(sx / 2.0, sy / 2.0, sz / 2.0);
            set.push(MovingBody::held_cube(0, tool, half, c.held_cube_margin_m, Some(0.0)));
        }
        for (link, b) in model.link_boxes.iter().enumerate().rev() {
            set.push(MovingBody::link_box(link as u8, b, c.link_margin_m));
        }
    }
    sets
}

/// Where the held cube sits in a body set that has one: after the fingers
/// and the palm.
const HELD_SLOT: usize = 3;

/// The inverse of a rigid transform.
pub(crate) fn inverse(a: &Iso) -> Iso {
    let rt = a.r.transpose();
    Iso { r: rt, t: -(rt * a.t) }
}

fn is_rigid(a: &Iso) -> bool {
    a.r.iter().chain(a.t.iter()).all(|v| v.is_finite())
        && (a.r.transpose() * a.r - nalgebra::Matrix3::identity()).abs().max() < 1e-3
        && a.r.determinant() > 0.0
        && a.t.norm() < 1.0
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used)]

    use twinarm_shared::{Cube, JAKA_ZU3, PAPER_CELL};

    use super::*;

    fn twin() -> Twin {
        let mut s = Scene::default();
        s.cubes
            .push(Cube {
                id: 2,
                xy_m: [0.1, 0.4],
                yaw_rad: 0.5,
            })
            .unwrap();
        Twin::new(&JAKA_ZU3, &PAPER_CELL, &s, TwinConfig::default()).unwrap()
    }

    #[test]
    fn offsets_add_the_joint_origins_between_joint_and_link() {
        let t = twin();
        // from joint 2 (index 1) to link 4: joint 3 and joint 4 origins
        let want = 0.248 + (0.228_f32.powi(2) + 0.115_f32.powi(2)).sqrt();
        assert!((t.offsets_m[1][4] - want).abs() < 1e-4);
        assert_eq!(t.offsets_m[3][4], 0.0);
        assert_eq!(t.offsets_m[5][3], 0.0);
    }

    #[test]
    fn bad_config_is_refused_naming_the_field() {
        let c = TwinConfig {
            link_margin_m: f32::NAN,
            ..TwinConfig::default()
        };
        let e = Twin::new(&JAKA_ZU3, &PAPER_CELL, &Scene::default(), c).unwrap_err();
        assert!(matches!(
            e,
            TwinError::Config {
                field: "link_margin_m",
                ..
            }
        ));
        assert!(e.to_string().contains("link_margin_m"));
    }

    #[test]
    fn an_attached_cube_sits_where_the_scene_had_it() {
        let t = twin();
        let q = JointVector::from_rad([1.2, 1.4, -1.5, 1.6, 1.57, 0.2]);
        let h = t.attach_cube(&q, 2).unwrap();
        let s = TwinState::new(q, 0.03).with_grasp(Grasp::Holding(h));
        let p = t.held_cube_pose(&s).unwrap().unwrap();
        assert!((p.t - Vector3::new(0.1, 0.4, 0.03)).norm() < 1e-4);
        assert_eq!(t.attach_cube(&q, 9), Err(TwinError::UnknownCube(9)));
    }

    #[test]
    fn the_held_cube_and_ignored_cubes_follow_the_grasp() {
        let t = twin();
        let q = JointVector::from_rad([1.2, 1.4, -1.5, 1.6, 1.57, 0.2]);
        let free = t.bodies(&TwinState::new(q, 0.04));
        assert_eq!(free.as_slice().len(), 3 + LINK_COUNT);
        assert!(free.as_slice().iter().all(|b| b.ignores_cube.is_none()));
        let at = t.bodies(&TwinState::new(q, 0.04).with_grasp(Grasp::AtCube(2)));
        for b in at.as_slice() {
            let finger = matches!(b.body, Body::FingerLeft | Body::FingerRight);
            assert_eq!(b.ignores_cube.is_some(), finger, "{}", b.body);
        }
        let h = t.attach_cube(&q, 2).unwrap();
        let held = t.bodies(&TwinState::new(q, 0.03).with_grasp(Grasp::Holding(h)));
        assert_eq!(held.as_slice().len(), 4 + LINK_COUNT);
        assert!(held.as_slice().iter().all(|b| b.ignores_cube == Some(2)));
        assert!(
            held.as_slice()
                .iter()
                .any(|b| b.body == Body::HeldCube(2) && b.table_margin_m == Some(0.0))
        );
    }
}
