//! The path of a plan generated offline, as the host's planner needs it:
//! every trajectory point (to screen in the twin) and the digest the core
//! will check.

use twinarm_shared::{Plan, SceneSnapshot, TrajectoryDigest};

use super::fault::Fault;
use super::path::{PathGenerator, PathItem, Policies};
use crate::ik::IkSolver;

/// What a plan's path comes to.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct PathSummary {
    /// [`twinarm_shared::trajectory_digest`] of the points: what the plan must carry.
    pub digest: u64,
    /// Number of trajectory points.
    pub points: u32,
}

/// Generates `plan`'s whole path (as the controller will), calling `on_item`
/// with every item in order (`Point`s to screen, `Gripper` commands,
/// `SegmentEnd`s), and returns its digest. `on_item` returns false to stop
/// early (a collision found): the result is then `Ok(None)`. A fault of the
/// path itself (a policy leaving the limits or spending its budget, a CCD
/// budget spent) is the error. Each call of the generator is bounded; the
/// whole run is bounded by the plan (its waypoints and step budgets).
pub fn certify(
    plan: &Plan,
    snapshot: &SceneSnapshot,
    solver: &IkSolver,
    policies: &Policies<'_>,
    gripper_closed: bool,
    mut on_item: impl FnMut(&PathItem) -> bool,
) -> Result<Option<PathSummary>, Fault> {
    let mut g = PathGenerator::new(plan, gripper_closed);
    let mut d = TrajectoryDigest::new();
    loop {
        let (item, _) = g.next_item(plan, snapshot, solver, policies)?;
        if let PathItem::Point(q) = &item {
            d.push(q);
        }
        if !on_item(&item) {
            return Ok(None);
        }
        if item == PathItem::End {
            return Ok(Some(PathSummary {
                digest: d.value(),
                points: d.points(),
            }));
        }
    }
}
