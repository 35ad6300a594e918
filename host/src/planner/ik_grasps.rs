//! The IK method with the cube's other grasps, and no policy: the
//! ablation between the IK method and the adaptive method
//! (`experiment --method ik-grasps`). The IK path of the cube's own grasp
//! when the twin certifies it; else the first grasp, in the adaptive
//! method's order ([`GRASPS`], then [`OFF_CENTRE_GRASPS`]), whose whole IK
//! path the twin certifies; else nothing (the task is not executed, as a
//! failed repair of the adaptive method is not). The search over grasps is
//! [`first_certified_grasp`], which the adaptive method runs before its
//! policy, so the two differ by the policy alone.

use twinarm_shared::{JointVector, Scene};

use super::grasp::{GRASPS, GraspChoice, OFF_CENTRE_GRASPS, grasp_looks_clear};
use super::ik_method::IkMethod;
use super::method::{FailureKind, MethodError, MethodName, MethodPlan, PlanMethod, RepairReport, TaskContext};
use super::screen::{ScreenError, Screening, screen};
use super::trajectory::PlannedTask;
use crate::twin::Twin;

/// A grasp's IK plan with the twin's verdict on it.
pub type GraspPlan = (GraspChoice, PlannedTask, Screening);

/// The IK plan of `grasp` of cube `cube` from `start`, screened in `twin`;
/// `None` when the grasp is out of reach or blocked at the cube itself (a
/// cheap look first: [`grasp_looks_clear`]). `counted` counts the grasps
/// tried (those in reach).
pub fn ik_grasp_plan(
    ik: &IkMethod,
    twin: &Twin,
    scene: &Scene,
    cube: u8,
    start: &JointVector,
    grasp: GraspChoice,
    counted: &mut u32,
) -> Result<Option<(PlannedTask, Screening)>, ScreenError> {
    match grasp_looks_clear(ik, twin, scene, cube, start, grasp)? {
        None => return Ok(None), // out of reach, or the cell has no high grasp
        Some(looks_clear) => {
            *counted += 1;
            if !looks_clear {
                return Ok(None);
            }
        }
    }
    let Ok(planned) = ik.plan_grasp(scene, cube, start, grasp) else {
        return Ok(None);
    };
    let screened = screen(twin, &planned)?;
    Ok(Some((planned, screened)))
}

/// The first of `grasps` whose whole IK path `twin` certifies
/// ([`ik_grasp_plan`] each in turn); the others that were planned, and
/// collide, are pushed onto `colliding` (the adaptive method's policy
/// repairs some of them).
#[allow(clippy::too_many_arguments)]
pub fn first_certified_grasp(
    ik: &IkMethod,
    twin: &Twin,
    scene: &Scene,
    cube: u8,
    start: &JointVector,
    grasps: &[GraspChoice],
    counted: &mut u32,
    colliding: &mut Vec<GraspPlan>,
) -> Result<Option<GraspPlan>, ScreenError> {
    for &grasp in grasps {
        let Some((planned, screened)) = ik_grasp_plan(ik, twin, scene, cube, start, grasp, counted)? else {
            continue;
        };
        if let Screening::Clear { .. } = screened {
            return Ok(Some((grasp, planned, screened)));
        }
        colliding.push((grasp, planned, screened));
    }
    Ok(None)
}

/// The IK method trying the cube's other grasps, without a policy.
#[derive(Clone, Copy, Debug)]
pub struct IkGraspsMethod {
    ik: IkMethod,
}

impl IkGraspsMethod {
    /// The method over the IK method `ik`.
    pub fn new(ik: IkMethod) -> Self {
        Self { ik }
    }
}

impl PlanMethod for IkGraspsMethod {
    fn name(&self) -> MethodName {
        MethodName::IkGrasps
    }

    fn plan_task(&self, task: &TaskContext<'_>) -> Result<MethodPlan, MethodError> {
        let planned = self
            .ik
            .plan(task.scene, task.cube, task.start)
            .map_err(|e| MethodError::failed(FailureKind::Unreachable, &e))?;
        let screening = screen(task.twin, &planned)?;
        let Screening::Collision { collision, phase } = screening else {
            return Ok(MethodPlan {
                planned,
                screening,
                repair: Some(RepairReport::default()),
            });
        };
        let mut counted = 1;
        let mut colliding = Vec::new();
        for grasps in [&GRASPS[1..], &OFF_CENTRE_GRASPS[..]] {
            let found = first_certified_grasp(
                &self.ik,
                task.twin,
                task.scene,
                task.cube,
                task.start,
                grasps,
                &mut counted,
                &mut colliding,
            )?;
            if let Some((grasp, planned, screening)) = found {
                return Ok(MethodPlan {
                    planned,
                    screening,
                    repair: Some(RepairReport::by_ik(grasp)),
                });
            }
        }
        Err(MethodError::Failed {
            kind: FailureKind::NoClearIkPath,
            message: format!(
                "no grasp's IK path is collision-free: the cube's own hits {} / {} in the {phase:?} phase, and none of the {} other grasps in reach and clear at the cube is certified",
                collision.pair.0,
                collision.pair.1,
                counted - 1
            ),
        })
    }

    fn ik(&self) -> &IkMethod {
        &self.ik
    }

    fn repairs_ik_path(&self) -> bool {
        true
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

    use super::*;
    use crate::plan_stack::on_plan_stack;
    use crate::planner::HOME;
    use crate::scene_gen::standard_group;
    use crate::twin::{TwinConfig, TwinError};
    use twinarm_shared::{JAKA_ZU3, PAPER_CELL};

    fn plan(m: &dyn PlanMethod, scene: &Scene, cube: u8) -> Result<Result<MethodPlan, MethodError>, TwinError> {
        let twin = Twin::new(&JAKA_ZU3, &PAPER_CELL, scene, TwinConfig::default())?;
        Ok(m.plan_task(&TaskContext {
            scene,
            twin: &twin,
            cube,
            start: &HOME,
        }))
    }

    #[test]
    fn it_keeps_a_clear_ik_path_and_replaces_a_colliding_one_by_another_grasps_or_refuses() {
        on_plan_stack(keeps_or_replaces).unwrap();
    }

    fn keeps_or_replaces() {
        let ik = IkMethod::new(&JAKA_ZU3, &PAPER_CELL).unwrap();
        let m = IkGraspsMethod::new(ik);
        assert_eq!(m.name(), MethodName::IkGrasps);
        let (mut same, mut regrasped, mut refused) = (0, 0, 0);
        for group in 1..=3 {
            let scene = standard_group(&PAPER_CELL, group).unwrap();
            for c in &scene.cubes {
                let by_ik = plan(&ik, &scene, c.id).unwrap();
                let ours = plan(&m, &scene, c.id).unwrap();
                match (by_ik, ours) {
                    (Ok(i), Ok(o)) if matches!(i.screening, Screening::Clear { .. }) => {
                        // the IK method's own path, unchanged
                        assert_eq!(i.planned.plan.trajectory_digest, o.planned.plan.trajectory_digest);
                        assert!(!o.repair.unwrap().needed);
                        same += 1;
                    }
                    (Ok(_), Ok(o)) => {
                        // the IK path collides: another grasp's, certified
                        assert!(matches!(o.screening, Screening::Clear { .. }));
                        let r = o.repair.unwrap();
                        assert!(r.needed && r.tries == 0 && r.policy_steps == 0);
                        assert_ne!(
                            GraspChoice {
                                quarter_turns: r.grasp_turns,
                                high: r.grasp_high,
                                offset_mm: r.grasp_offset_mm
                            },
                            GraspChoice::STANDARD
                        );
                        regrasped += 1;
                    }
                    (Ok(i), Err(MethodError::Failed { kind, message })) => {
                        assert!(matches!(i.screening, Screening::Collision { .. }));
                        assert_eq!(kind, FailureKind::NoClearIkPath, "{message}");
                        refused += 1;
                    }
                    (Err(_), Err(MethodError::Failed { kind, .. })) => assert_eq!(kind, FailureKind::Unreachable),
                    (i, o) => panic!("IK {:?} against ik-grasps {:?}", i.map(|p| p.screening), o.err()),
                }
            }
        }
        assert!(
            same > 0 && regrasped > 0,
            "{same} as IK, {regrasped} regrasped, {refused} refused"
        );
    }
}
