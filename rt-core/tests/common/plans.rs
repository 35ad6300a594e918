//! Plans and policies for the controller tests: a bias-only int8 policy
//! whose choice is fixed, and plans built from waypoints.
#![allow(dead_code, unreachable_pub, clippy::unwrap_used)]

use core::f32::consts::FRAC_PI_2;

use twinarm_rt_core::controller::{PathItem, Policies, certify};
use twinarm_rt_core::policy::Int8Policy;
use twinarm_rt_core::{Controller, ControllerConfig};
use twinarm_shared::{
    GripperCommand, JAKA_ZU3, JOINT_CHOICES, JointVector, Method, Phase, Plan, PlanSegment, SceneSnapshot, Segment,
};

/// MoveIt's pose_1 turned to face the picking area.
pub const HOME: JointVector = JointVector::from_rad([FRAC_PI_2, FRAC_PI_2, -FRAC_PI_2, FRAC_PI_2, FRAC_PI_2, 0.0]);

/// A policy whose logits are its last layer's biases: per joint `choice[j]`
/// (0: -1 degree, 1: stay, 2: +1 degree) wins by `margin`, and the gripper
/// closes when `close`. With a small margin, sampling is nearly uniform.
pub fn fixed_policy(choice: [u8; 6], close: bool, margin: f32) -> Box<Int8Policy> {
    let mut p = Box::new(Int8Policy::ZERO);
    p.l1.out_scale = [1.0; _];
    p.l2.out_scale = [1.0; _];
    p.l3.out_scale = [1.0; _];
    for (j, &c) in choice.iter().enumerate() {
        p.l3.bias[j * JOINT_CHOICES + usize::from(c)] = margin;
    }
    p.l3.bias[18 + usize::from(close)] = margin;
    p
}

/// The paper's scene, as a snapshot.
pub fn snapshot() -> SceneSnapshot {
    SceneSnapshot {
        target_m: [0.1, 0.45, 0.03],
        target_yaw_rad: 0.3,
        place_m: [0.0, -0.5, 0.0315],
        goal_m: [0.1, 0.45, 0.1],
        goal_joints_rad: [0.0; 6],
        ..SceneSnapshot::EMPTY
    }
    .with_obstacle([-0.1, 0.45, 0.045], 0.0, [0.06, 0.06, 0.09])
    .with_obstacle([0.1, 0.45, 0.045], 0.0, [0.06, 0.06, 0.09])
}

/// A plan of `segments` from `start`, with the digest `certify` gives.
pub fn plan_of(start: JointVector, segments: Vec<Segment>, policies: &Policies<'_>) -> Plan {
    let mut plan = plan_unchecked(start, segments);
    let c = Controller::new(&JAKA_ZU3, ControllerConfig::default(), *policies, start).unwrap();
    let s = certify(&plan, &snapshot(), c.solver(), policies, false, |_| true)
        .unwrap()
        .unwrap();
    plan.trajectory_digest = s.digest;
    plan
}

/// A plan of `segments` from `start` with digest 0 (its path need not end well).
pub fn plan_unchecked(start: JointVector, segments: Vec<Segment>) -> Plan {
    let mut plan = Plan {
        cube_id: 0,
        start,
        segments: heapless::Vec::new(),
        trajectory_digest: 0,
    };
    for s in segments {
        plan.segments
            .push(PlanSegment {
                segment: s,
                made_by: Method::Ik,
                phase: Phase::Approach,
            })
            .unwrap();
    }
    plan
}

/// A joint segment through `waypoints`.
pub fn joint(waypoints: &[JointVector]) -> Segment {
    Segment::Joint {
        waypoints: heapless::Vec::from_slice(waypoints).unwrap(),
    }
}

/// A gripper segment.
pub fn gripper(command: GripperCommand) -> Segment {
    Segment::Gripper { command }
}

/// The points of a plan's path.
pub fn points(plan: &Plan, policies: &Policies<'_>) -> Vec<JointVector> {
    let c = Controller::new(&JAKA_ZU3, ControllerConfig::default(), *policies, plan.start).unwrap();
    let mut out = Vec::new();
    certify(plan, &snapshot(), c.solver(), policies, false, |i| {
        if let PathItem::Point(q) = i {
            out.push(*q);
        }
        true
    })
    .unwrap()
    .unwrap();
    out
}
