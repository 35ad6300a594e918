//! The hand-over points P1 of the adaptive method: where along the IK
//! approach move (or the policy's training line from HOME) the policy may
//! take over, roomy ones first, and the repairs readied from them.

use super::*;

/// Where along the IK approach move (fraction from the start) the policy
/// may take over (P1); the tries cycle over those whose IK prefix is
/// collision-free, in this order (the policy was trained from 0.6 .. 1),
/// those with `adaptive.approach_min_clearance_m` of clearance (where the
/// policy's training starts are) before the others.
pub(super) const HANDOVER_FRACTIONS: [f32; 5] = [0.6, 0.45, 0.3, 0.15, 0.0];
/// Where along the straight joint line from HOME to the pre-grasp P1 may
/// also lie, when the task does not start at HOME: the approach policy's
/// training starts (`adaptive.approach_from` .. 1 of that line), reached
/// from the start by a certified joint move. Tried first.
pub(super) const HOME_HANDOVER_FRACTIONS: [f32; 3] = [0.6, 0.75, 0.9];

/// `items` with those whose clearance (`clearance_of`, metres) is at least
/// `need_m` first, each group kept in its order.
pub(super) fn roomy_first<T, E>(
    items: Vec<T>,
    need_m: f32,
    mut clearance_of: impl FnMut(&T) -> Result<f32, E>,
) -> Result<Vec<T>, E> {
    let mut roomy = Vec::with_capacity(items.len());
    let mut tight = Vec::new();
    for item in items {
        if clearance_of(&item)? >= need_m {
            roomy.push(item);
        } else {
            tight.push(item);
        }
    }
    roomy.extend(tight);
    Ok(roomy)
}

/// A hand-over point P1.
#[derive(Clone, Copy, Debug)]
pub(super) struct Handover {
    /// Its fraction of the line it lies on.
    pub(super) fraction: f32,
    /// The line runs from HOME to the pre-grasp (else: the IK approach move, from the start).
    pub(super) from_home: bool,
    /// Its joints.
    pub(super) joints: JointVector,
}

impl AdaptiveMethod {
    /// The repairs of `candidates` (grasps whose IK path collides) that can
    /// be tried; why the others cannot goes to `first_error` (the most
    /// specific reason kept). Screening and environment faults end the plan.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn prepare_repairs(
        &self,
        scene: &Scene,
        twin: &Twin,
        cube: u8,
        start: &JointVector,
        candidates: Vec<(GraspChoice, PlannedTask, Screening)>,
        pair: &str,
        first_error: &mut Option<AdaptiveError>,
    ) -> Result<Vec<GraspRepair>, AdaptiveError> {
        let mut repairs = Vec::new();
        for (grasp, candidate, _) in candidates {
            match self.prepare_repair(scene, twin, cube, start, candidate, grasp, pair) {
                Ok(r) => repairs.push(r),
                Err(e @ (AdaptiveError::Screen(_) | AdaptiveError::Env(_))) => return Err(e),
                Err(e) => {
                    // a missing hand-over point says more than a blocked grasp
                    let better = !matches!(e, AdaptiveError::NoClearGrasp { .. })
                        && matches!(first_error, Some(AdaptiveError::NoClearGrasp { .. }));
                    if first_error.is_none() || better {
                        *first_error = Some(e);
                    }
                }
            }
        }
        Ok(repairs)
    }

    /// Readies the policy's repair of the IK plan `ik` (colliding in its
    /// approach span) that grips the cube as `grasp` says: its part from the
    /// pre-grasp on must be clear ([`AdaptiveError::NoClearGrasp`]) and its
    /// approach move must have a collision-free hand-over point.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn prepare_repair(
        &self,
        scene: &Scene,
        twin: &Twin,
        cube: u8,
        start: &JointVector,
        ik: PlannedTask,
        grasp: GraspChoice,
        ik_pair: &str,
    ) -> Result<GraspRepair, AdaptiveError> {
        if let Screening::Collision { collision, phase } = screen_from_pre_grasp(twin, &ik)? {
            return Err(AdaptiveError::NoClearGrasp {
                grasps: 1,
                phase,
                pair: format!("{} / {}", collision.pair.0, collision.pair.1),
            });
        }
        // the IK approach: start -> (open) -> q_pre; the descent starts at the first Grasp point
        let q_pre = ik
            .trajectory
            .iter()
            .rfind(|p| p.phase == Phase::Approach)
            .map_or(*start, |p| p.joints);
        let open = self.ik.geometry().approach_opening_m;
        let lerp = |from: &JointVector, u: f32| {
            let mut q = *from;
            for (v, (a, b)) in q.rad.iter_mut().zip(from.rad.iter().zip(q_pre.rad.iter())) {
                *v = a + (b - a) * u;
            }
            q
        };
        let free = |q: JointVector| TwinState::new(q, open).with_grasp(Grasp::Free);
        let home_line: &[f32] = if *start != HOME { &HOME_HANDOVER_FRACTIONS } else { &[] };
        let candidates = home_line
            .iter()
            .map(|&u| Handover {
                fraction: u,
                from_home: true,
                joints: lerp(&HOME, u),
            })
            .chain(HANDOVER_FRACTIONS.iter().map(|&u| Handover {
                fraction: u,
                from_home: false,
                joints: lerp(start, u),
            }));
        let mut handovers = Vec::new();
        for h in candidates {
            match twin.certify_path(&[free(*start), free(h.joints)]) {
                Ok(_) => handovers.push(h),
                Err(CertifyError::Collision(_)) => {}
                Err(CertifyError::Input(e)) => return Err(ScreenError::from(e).into()),
            }
        }
        if handovers.is_empty() {
            return Err(AdaptiveError::NoHandover(ik_pair.to_string()));
        }
        // those with room to move first (the policy's training starts have it), in order
        let need = self.env.adaptive.approach_min_clearance_m;
        let handovers = roomy_first(handovers, need, |h| {
            twin.check_within(&free(h.joints), need)
                .map(|c| c.clearance_m)
                .map_err(ScreenError::from)
        })?;
        let pool = TaskPool::for_plan(&self.model, &self.cell, scene, cube, &ik)?;
        // P4 candidates: the IK pre-grasp and its descent, up to the grasp
        let q_pre_at = pre_grasp_index(&ik);
        let close = ik
            .trajectory
            .iter()
            .position(|p| p.held_cube == Some(cube))
            .ok_or(ScreenError::NoGrasp(cube))?;
        Ok(GraspRepair {
            grasp,
            rejoins: [q_pre_at, (q_pre_at + close) / 2],
            close,
            ik,
            snapshot: pool.tasks()[0].snapshot,
            handovers,
            tries: 0,
            endings: Vec::new(),
            closest_goal_m: f32::INFINITY,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hand_over_points_with_room_come_first_each_group_in_order() {
        // (name, clearance m): the planner's order is the fractions', then roomy before tight
        let items = vec![
            ("0.6", 0.004),
            ("0.45", 0.02),
            ("0.3", 0.01),
            ("0.15", 0.0),
            ("0.0", 0.05),
        ];
        let got = roomy_first(items, 0.01, |h| Ok::<f32, ()>(h.1)).unwrap();
        let names: Vec<&str> = got.iter().map(|h| h.0).collect();
        assert_eq!(names, ["0.45", "0.3", "0.0", "0.6", "0.15"]);
    }

    #[test]
    fn a_failed_clearance_query_is_passed_on() {
        let items = vec![1, 2, 3];
        let got = roomy_first(items, 0.01, |&i| if i == 2 { Err("twin refused") } else { Ok(1.0) });
        assert_eq!(got, Err("twin refused"));
    }
}
