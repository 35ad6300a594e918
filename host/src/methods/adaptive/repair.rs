//! One try of the adaptive method's repair: the approach policy rolled out
//! from a hand-over point through the core's own path generator, each point
//! screened as it comes, rejoining the IK path (P4) when it can.

use super::*;

/// Every this many policy steps the rollout tries to rejoin the IK path
/// (P4): a certified straight joint move from where the policy is to an IK
/// point past the collision ends the try.
pub(super) const INTERCEPT_EVERY: usize = 4;

/// The policy's repair of one grasp's IK plan, between its tries.
pub(super) struct GraspRepair {
    /// The grasp.
    pub(super) grasp: GraspChoice,
    /// Its IK plan.
    pub(super) ik: PlannedTask,
    /// The trajectory indices where a rollout may rejoin the IK plan (P4).
    pub(super) rejoins: [usize; 2],
    /// The index of the IK plan's close.
    pub(super) close: usize,
    /// The scene as the core sees it, its goal the grasp point.
    pub(super) snapshot: SceneSnapshot,
    /// The hand-over points (P1) whose move from the start is collision-free, in the order tried.
    pub(super) handovers: Vec<Handover>,
    /// Tries made.
    pub(super) tries: u32,
    /// How the failed tries ended.
    pub(super) endings: Vec<String>,
    /// The least distance of the TCP from the grasp point over the tries, metres.
    pub(super) closest_goal_m: f32,
}

/// How a successful rollout ended.
pub(super) struct Rollout {
    /// The joints of every policy step.
    pub(super) path: Vec<JointVector>,
    /// The IK trajectory index the policy rejoins (P4).
    pub(super) rejoin: usize,
}

impl AdaptiveMethod {
    /// One more try of repair `r`: a rollout from its next hand-over point,
    /// fused and screened; `None` when the try failed (its ending recorded).
    pub(super) fn try_repair(
        &self,
        r: &mut GraspRepair,
        twin: &Twin,
        start: &JointVector,
    ) -> Result<Option<(PlannedTask, Screening, RepairReport)>, AdaptiveError> {
        let open = self.ik.geometry().approach_opening_m;
        let free = |q: JointVector| TwinState::new(q, open).with_grasp(Grasp::Free);
        let (ik, rejoins, close) = (&r.ik, r.rejoins, r.close);
        let rejoin_at = |q: &JointVector| -> Option<usize> {
            rejoins.iter().copied().find(|&j| {
                let to = ik.trajectory[j].joints;
                j < close
                    && move_looks_clear(twin, q, &to, open, Grasp::Free)
                    && twin.certify_path(&[free(*q), free(to)]).is_ok()
            })
        };
        let k = r.tries;
        r.tries += 1;
        // the tries cycle over the collision-free hand-over points, latest first
        let h = r.handovers[k as usize % r.handovers.len()];
        let (u, p1) = (h.fraction, h.joints);
        let Some(Rollout { path, rejoin }) = self.rollout(
            twin,
            &r.snapshot,
            ik.plan.cube_id,
            p1,
            k / r.handovers.len() as u32,
            close - 1,
            &rejoin_at,
            &mut r.endings,
            &mut r.closest_goal_m,
        )?
        else {
            return Ok(None);
        };
        let (planned, waypoints) = self.fuse(ik, start, p1, &path, rejoin, twin, open)?;
        let screened = screen(twin, &planned)?;
        if let Screening::Collision { collision, phase } = screened {
            r.endings.push(format!(
                "fused path hit {} / {} in {phase:?}",
                collision.pair.0, collision.pair.1
            ));
            return Ok(None);
        }
        Ok(Some((
            planned,
            screened,
            RepairReport {
                needed: true,
                tries: k + 1,
                handover_fraction: Some(u),
                handover_from_home: h.from_home,
                policy_steps: path.len() as u32,
                policy_waypoints: waypoints,
                grasp_turns: r.grasp.quarter_turns,
                grasp_high: r.grasp.high,
                grasp_offset_mm: r.grasp.offset_mm,
            },
        )))
    }

    /// One rollout of the approach policy from `p1` through the core's path
    /// generator ([`run_core_rollout`]; try `k`: the first greedy, the rest
    /// sampled with their own seeds), ended by reaching the cube (rejoining
    /// the IK path at its grasp, `grasp_at`) or by `rejoin_at` finding a
    /// certified move back onto the IK path; `None` (with the ending
    /// recorded) when it failed.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn rollout(
        &self,
        twin: &Twin,
        snapshot: &SceneSnapshot,
        cube: u8,
        p1: JointVector,
        k: u32,
        grasp_at: usize,
        rejoin_at: &dyn Fn(&JointVector) -> Option<usize>,
        endings: &mut Vec<String>,
        closest_goal_m: &mut f32,
    ) -> Result<Option<Rollout>, AdaptiveError> {
        let spec = CoreRollout {
            start: p1,
            snapshot: *snapshot,
            cube,
            opening_m: self.ik.geometry().approach_opening_m,
            goal_m: snapshot.goal_m,
            goal_joints_rad: snapshot.goal_joints_rad,
            tolerance_m: self.env.grab.distance_m,
            max_steps: self.env.approach.max_steps,
            seed: self.seed ^ u64::from(k).wrapping_mul(0x9E37_79B9_7F4A_7C15),
            stochastic: k != 0,
        };
        let RolloutOutcome {
            points: path,
            end,
            closest_goal_m: closest,
        } = run_core_rollout(self.ik.solver(), &self.policy, twin, &spec, INTERCEPT_EVERY, rejoin_at)
            .map_err(ScreenError::from)?;
        *closest_goal_m = closest_goal_m.min(closest);
        let rejoin = match end {
            RolloutEnd::Reached => grasp_at,
            RolloutEnd::Rejoined(j) => j,
            other => {
                endings.push(format!("{other:?}"));
                return Ok(None);
            }
        };
        if path.is_empty() {
            endings.push("no policy step".into());
            return Ok(None);
        }
        Ok(Some(Rollout { path, rejoin }))
    }
}
