//! The paper's IK method (its baseline): CCD IK from the current pose through
//! the task's Cartesian waypoints, straight joint-space moves between them,
//! vertical moves as dense IK waypoints, the gripper opened and closed
//! standing still. It ignores obstacles: whatever it hits, the twin measures.

use twinarm_rt_core::{Chain, IkConfig, IkSolver, PoseTarget, cube_yaw_nearest_rad, tool_yaw_and_tilt_rad, wrap_pi};
use twinarm_shared::{
    CellSpec, GripperCommand, JointVector, MAX_WAYPOINTS, Method, ModelError, Phase, RobotModel, Scene,
};

use super::builder::Builder;
use super::grasp::GraspChoice;
use super::task::{TaskGeometry, TaskWaypoints};
use super::trajectory::PlannedTask;

/// Why a task could not be planned.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PlanError {
    /// The scene has no cube with this id.
    #[error("the scene has no cube {0}")]
    NoSuchCube(u8),
    /// A waypoint is out of reach (even with the bounded tool tilt).
    #[error("{waypoint} at ({x:.3}, {y:.3}, {z:.3}) m is out of reach: IK stopped {error_mm:.1} mm away", x = position_m[0], y = position_m[1], z = position_m[2])]
    Unreachable {
        /// Which waypoint.
        waypoint: &'static str,
        /// Where it is, metres.
        position_m: [f32; 3],
        /// How far the best IK solution stayed from it, millimetres.
        error_mm: f32,
    },
    /// The start joint vector is outside the limits or not finite.
    #[error("start joints are not within the robot's limits")]
    BadStart,
    /// A segment needs more waypoints than a plan segment holds.
    #[error("a vertical move needs more than {MAX_WAYPOINTS} waypoints")]
    TooManyWaypoints,
    /// The plan needs more segments than it holds.
    #[error("the plan needs more segments than a plan holds")]
    TooManySegments,
    /// A high grasp was asked for where the standard grasp is as high already.
    #[error("the cell has no high grasp: its obstacles are not taller than the standard grasp's palm")]
    NoHighGrasp,
}

/// The IK planner for one robot and cell.
#[derive(Clone, Copy, Debug)]
pub struct IkMethod {
    solver: IkSolver,
    cell: CellSpec,
    geometry: TaskGeometry,
    high: Option<TaskGeometry>,
}

impl IkMethod {
    /// A planner for `model` in `cell` with the default task geometry.
    pub fn new(model: &RobotModel, cell: &CellSpec) -> Result<Self, ModelError> {
        let solver = IkSolver::new(Chain::new(model)?, IkConfig::default());
        let geometry = TaskGeometry::for_cell(cell);
        let tcp_to_fingertip_m = model.tool.fingertip_length_m - model.tool.tcp.xyz_m[2];
        Ok(Self {
            solver,
            cell: *cell,
            geometry,
            high: geometry.high_grasp(cell, tcp_to_fingertip_m),
        })
    }

    /// The task geometry (of the standard grasp).
    pub fn geometry(&self) -> &TaskGeometry {
        &self.geometry
    }

    /// The task geometry of the high grasp, when the cell has one
    /// ([`TaskGeometry::high_grasp`]).
    pub fn high_geometry(&self) -> Option<&TaskGeometry> {
        self.high.as_ref()
    }

    /// The task geometry `grasp` is planned with: the standard one, or the
    /// high grasp's ([`PlanError::NoHighGrasp`] when the cell has none).
    pub fn geometry_of(&self, grasp: GraspChoice) -> Result<&TaskGeometry, PlanError> {
        if grasp.high {
            self.high.as_ref().ok_or(PlanError::NoHighGrasp)
        } else {
            Ok(&self.geometry)
        }
    }

    /// The IK solver (and through it the chain).
    pub fn solver(&self) -> &IkSolver {
        &self.solver
    }

    /// Joints putting the TCP at `p` with the tool down, yaw `yaw_rad` (any
    /// quarter turn), warm-started from `seed`.
    fn reach(
        &self,
        waypoint: &'static str,
        p: [f32; 3],
        yaw_rad: f32,
        seed: &JointVector,
    ) -> Result<(JointVector, bool), PlanError> {
        self.reach_target(waypoint, &PoseTarget::tool_down(p, yaw_rad), seed)
    }

    /// The pre-grasp of `grasp` over a cube of yaw `cube_yaw_rad`, from
    /// `start`: the cube's own grasp takes the quarter turn of its yaw nearest
    /// the start's tool yaw (as [`PoseTarget::tool_down`] does); a turned grasp
    /// takes that yaw plus its quarter turns, exactly (a quarter-turn-symmetric
    /// target would fall back to the nearest one, and every turn would be the same grasp).
    fn reach_pre_grasp(
        &self,
        p: [f32; 3],
        cube_yaw_rad: f32,
        grasp: GraspChoice,
        start: &JointVector,
    ) -> Result<(JointVector, bool), PlanError> {
        if grasp.quarter_turns == 0 {
            return self.reach("pre-grasp", p, cube_yaw_rad, start);
        }
        let (start_yaw, _) = tool_yaw_and_tilt_rad(&self.solver.chain().tcp(start).r);
        let own = cube_yaw_nearest_rad(cube_yaw_rad, start_yaw);
        let target = PoseTarget {
            position_m: p,
            yaw_rad: wrap_pi(own + f32::from(grasp.quarter_turns) * core::f32::consts::FRAC_PI_2),
            quarter_turn_symmetric: false,
        };
        self.reach_target("pre-grasp", &target, start)
    }

    fn reach_target(
        &self,
        waypoint: &'static str,
        target: &PoseTarget,
        seed: &JointVector,
    ) -> Result<(JointVector, bool), PlanError> {
        let p = target.position_m;
        let r = self
            .solver
            .solve_pose(target, seed)
            .map_err(|_| PlanError::Unreachable {
                waypoint,
                position_m: p,
                error_mm: f32::INFINITY,
            })?;
        if !r.converged {
            return Err(PlanError::Unreachable {
                waypoint,
                position_m: p,
                error_mm: r.position_error_m * 1e3,
            });
        }
        Ok((r.joints, r.tilted))
    }

    /// Dense IK waypoints along the vertical from `from` (where the arm is,
    /// joints `seed`) to `to`, one per `vertical_step_m`.
    fn vertical(
        &self,
        waypoint: &'static str,
        from: [f32; 3],
        to: [f32; 3],
        yaw_rad: f32,
        seed: &JointVector,
    ) -> Result<(Vec<JointVector>, bool), PlanError> {
        let dz = to[2] - from[2];
        let n = ((dz.abs() / self.geometry.vertical_step_m).ceil() as usize).max(1);
        let mut q = *seed;
        let mut out = Vec::with_capacity(n);
        let mut tilted = false;
        let mut last_tilted = false;
        for k in 1..=n {
            let z = from[2] + dz * (k as f32 / n as f32);
            let p = [to[0], to[1], z];
            // a dense line stays on the seed's branch: from the seed alone
            // (tilted first past a point that needed a tilt), the branch
            // restarts only if that fails
            let fast = self
                .solver
                .solve_pose_warm(&PoseTarget::tool_down(p, yaw_rad), &q, last_tilted)
                .ok()
                .filter(|r| r.converged)
                .map(|r| (r.joints, r.tilted));
            let (next, t) = match fast {
                Some(r) => r,
                None => self.reach(waypoint, p, yaw_rad, &q)?,
            };
            tilted |= t;
            last_tilted = t;
            q = next;
            out.push(q);
        }
        Ok((out, tilted))
    }

    /// The joints at grasp `grasp` of cube `cube_id` (the fingers open
    /// around it), reached as the plan reaches it: the pre-grasp from
    /// `start`, then the grasp from there (in one solve, not the plan's
    /// dense descent). A cheap look at a grasp before the whole plan is made.
    pub fn grasp_joints(
        &self,
        scene: &Scene,
        cube_id: u8,
        start: &JointVector,
        grasp: GraspChoice,
    ) -> Result<JointVector, PlanError> {
        let cube = scene.cube(cube_id).ok_or(PlanError::NoSuchCube(cube_id))?;
        let geometry = self.geometry_of(grasp)?;
        let w = TaskWaypoints::new(&self.cell, geometry, cube);
        let (q_pre, _) = self.reach_pre_grasp(w.pre_grasp, w.yaw_rad, grasp, start)?;
        let yaw = if grasp.quarter_turns == 0 {
            w.yaw_rad
        } else {
            tool_yaw_and_tilt_rad(&self.solver.chain().tcp(&q_pre).r).0
        };
        Ok(self.reach("grasp", w.grasp, yaw, &q_pre)?.0)
    }

    /// Plans picking cube `cube_id` of `scene` and placing it at the target,
    /// starting at joints `start`.
    pub fn plan(&self, scene: &Scene, cube_id: u8, start: &JointVector) -> Result<PlannedTask, PlanError> {
        self.plan_grasp(scene, cube_id, start, GraspChoice::STANDARD)
    }

    /// As [`IkMethod::plan`], gripping the cube as `grasp` says: some
    /// quarter turns of yaw away from its own yaw (a square cube grips the
    /// same at every quarter turn; the gripper's palm and fingers do not sit
    /// the same beside its neighbours), at the standard or the high grasp.
    pub fn plan_grasp(
        &self,
        scene: &Scene,
        cube_id: u8,
        start: &JointVector,
        grasp: GraspChoice,
    ) -> Result<PlannedTask, PlanError> {
        let cube = scene.cube(cube_id).ok_or(PlanError::NoSuchCube(cube_id))?;
        if !self.solver.chain().within_limits(start) {
            return Err(PlanError::BadStart);
        }
        let geometry = self.geometry_of(grasp)?;
        let mut w = TaskWaypoints::new(&self.cell, geometry, cube);
        let open = geometry.approach_opening_m;
        let mut b = Builder::new(cube_id, *start, open, Method::Ik);
        // approach: open, then one joint-space move to above the cube
        b.gripper(GripperCommand::Open, open, None, Phase::Approach)?;
        let (q_pre, t) = self.reach_pre_grasp(w.pre_grasp, w.yaw_rad, grasp, start)?;
        if grasp.quarter_turns != 0 {
            // the descent keeps the pre-grasp's yaw (the nearest quarter turn to it)
            w.yaw_rad = tool_yaw_and_tilt_rad(&self.solver.chain().tcp(&q_pre).r).0;
        }
        b.tilted |= t;
        b.joints(&[q_pre], Phase::Approach)?;
        // grasp: straight down, close on the cube
        let (down, t) = self.vertical("grasp", w.pre_grasp, w.grasp, w.yaw_rad, &q_pre)?;
        b.tilted |= t;
        b.joints(&down, Phase::Grasp)?;
        b.gripper(
            GripperCommand::Close,
            self.cell.cube_size_m[0],
            Some(cube_id),
            Phase::Grasp,
        )?;
        // transfer: straight up, across in one joint-space move, down to pre-place;
        // the yaw stays as gripped (a held cube may be placed at any yaw)
        let q_grasp = b.last();
        let (yaw_held, _) = tool_yaw_and_tilt_rad(&self.solver.chain().tcp(&q_grasp).r);
        let (up, t) = self.vertical("lift", w.grasp, w.lift, yaw_held, &q_grasp)?;
        b.tilted |= t;
        b.joints(&up, Phase::Transfer)?;
        let (q_transfer, t) = self.reach("transfer", w.transfer, yaw_held, &b.last())?;
        b.tilted |= t;
        b.joints(&[q_transfer], Phase::Transfer)?;
        let (down, t) = self.vertical("pre-place", w.transfer, w.pre_place, yaw_held, &q_transfer)?;
        b.tilted |= t;
        b.joints(&down, Phase::Transfer)?;
        // place: down, release
        let q = b.last();
        let (down, t) = self.vertical("place", w.pre_place, w.place, yaw_held, &q)?;
        b.tilted |= t;
        b.joints(&down, Phase::Place)?;
        b.gripper(GripperCommand::Open, open, None, Phase::Place)?;
        // retreat: straight up
        let q = b.last();
        let (up, t) = self.vertical("retreat", w.place, w.retreat, yaw_held, &q)?;
        b.tilted |= t;
        b.joints(&up, Phase::Retreat)?;
        Ok(b.finish())
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

    use super::*;
    use crate::planner::HOME;
    use twinarm_shared::{Cube, JAKA_ZU3, PAPER_CELL, trajectory_digest};

    fn scene() -> Scene {
        let mut s = Scene::default();
        s.cubes
            .push(Cube {
                id: 3,
                xy_m: [0.05, 0.40],
                yaw_rad: 0.3,
            })
            .unwrap();
        s
    }

    #[test]
    fn an_ik_plan_reaches_the_cube_and_the_place_target() {
        let m = IkMethod::new(&JAKA_ZU3, &PAPER_CELL).unwrap();
        let p = m.plan(&scene(), 3, &HOME).unwrap();
        let chain = m.solver().chain();
        let grasp = p.trajectory.iter().find(|t| t.held_cube == Some(3)).unwrap();
        let tcp = chain.tcp(&grasp.joints).t;
        assert!((tcp.x - 0.05).abs() < 1e-4 && (tcp.y - 0.40).abs() < 1e-4);
        assert!((tcp.z - m.geometry().grasp_z_m).abs() < 1e-4);
        let release = p.trajectory.iter().rposition(|t| t.held_cube == Some(3)).unwrap();
        let tcp = chain.tcp(&p.trajectory[release].joints).t;
        assert!((tcp.x - PAPER_CELL.place_xy_m[0]).abs() < 1e-4 && (tcp.y - PAPER_CELL.place_xy_m[1]).abs() < 1e-4);
        assert!(p.plan.segments.iter().all(|s| s.made_by == Method::Ik));
        assert_eq!(
            p.plan.trajectory_digest,
            trajectory_digest(p.trajectory.iter().map(|t| t.joints))
        );
        assert!(p.trajectory.iter().all(|t| chain.within_limits(&t.joints)));
    }

    #[test]
    fn each_quarter_turn_of_the_grasp_grips_at_its_own_yaw() {
        let m = IkMethod::new(&JAKA_ZU3, &PAPER_CELL).unwrap();
        let chain = m.solver().chain();
        let mut yaws = Vec::new();
        for turns in [0_i8, 1, -1, 2] {
            let grasp = GraspChoice::turned(turns);
            let p = m.plan_grasp(&scene(), 3, &HOME, grasp).unwrap();
            let at = p.trajectory.iter().find(|t| t.held_cube == Some(3)).unwrap();
            let (yaw, tilt) = tool_yaw_and_tilt_rad(&chain.tcp(&at.joints).r);
            assert!(tilt.abs() < 1e-3);
            // the cheap look reaches the same grasp
            let q = m.grasp_joints(&scene(), 3, &HOME, grasp).unwrap();
            let (look_yaw, _) = tool_yaw_and_tilt_rad(&chain.tcp(&q).r);
            assert!(
                wrap_pi(look_yaw - yaw).abs() < 1e-3,
                "turn {turns}: {look_yaw} vs {yaw}"
            );
            yaws.push(yaw);
        }
        // turn k grips k quarter turns from the cube's own grasp
        for (k, turns) in [0.0_f32, 1.0, -1.0, 2.0].into_iter().enumerate() {
            let d = wrap_pi(yaws[k] - yaws[0] - turns * core::f32::consts::FRAC_PI_2);
            assert!(d.abs() < 1e-3, "turn {turns}: yaw {} against {}", yaws[k], yaws[0]);
        }
    }

    #[test]
    fn a_missing_cube_and_an_unreachable_cube_are_plan_errors() {
        let m = IkMethod::new(&JAKA_ZU3, &PAPER_CELL).unwrap();
        assert_eq!(m.plan(&scene(), 9, &HOME).unwrap_err(), PlanError::NoSuchCube(9));
        let mut far = Scene::default();
        far.cubes
            .push(Cube {
                id: 0,
                xy_m: [0.58, 0.58],
                yaw_rad: 0.0,
            })
            .unwrap();
        assert!(matches!(
            m.plan(&far, 0, &HOME),
            Err(PlanError::Unreachable {
                waypoint: "pre-grasp",
                ..
            })
        ));
    }
}
