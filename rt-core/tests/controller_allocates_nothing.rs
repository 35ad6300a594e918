//! `Controller::step` allocates nothing: joint, gripper, Cartesian and policy
//! segments, verification, a fault stop and a clear, under the counting
//! global allocator of `step_allocates_nothing.rs`.
#![allow(clippy::unwrap_used, clippy::expect_used, missing_docs)]
// A test of std's allocator hooks: std is the point here.
#![allow(clippy::std_instead_of_core, clippy::alloc_instead_of_core)]

use std::hint::black_box;
use std::sync::PoisonError;
use std::sync::atomic::Ordering;

use twinarm_rt_core::controller::Policies;
use twinarm_rt_core::{Command, Controller, ControllerConfig, State, StepInput};
use twinarm_shared::{GripperCommand, JAKA_ZU3, PolicyCurriculum, PolicySegment, Segment};

#[path = "common/counting_alloc.rs"]
mod counting_alloc;
#[path = "common/plans.rs"]
mod plans;

use counting_alloc::{ALLOCATIONS, COUNTING, MEASURING};
use plans::{HOME, fixed_policy, gripper, joint, plan_of, plan_unchecked, snapshot};

fn allocations_during<R>(f: impl FnOnce() -> R) -> usize {
    let _one_at_a_time = MEASURING.lock().unwrap_or_else(PoisonError::into_inner);
    let before = ALLOCATIONS.load(Ordering::SeqCst);
    COUNTING.with(|c| c.set(true));
    black_box(f());
    COUNTING.with(|c| c.set(false));
    ALLOCATIONS.load(Ordering::SeqCst) - before
}

#[test]
fn stepping_a_plan_of_every_segment_kind_allocates_nothing() {
    let net = fixed_policy([2, 0, 1, 2, 1, 0], false, 0.5);
    let policies: Policies<'_> = [Some(&net), None, None];
    let mut b = HOME;
    b.rad[0] += 0.3;
    let segments = [
        gripper(GripperCommand::Open),
        joint(&[b, HOME]),
        Segment::Cartesian {
            position_m: [0.05, 0.42, 0.12],
            yaw_rad: 0.4,
            max_steps: 400,
        },
        Segment::Policy(PolicySegment {
            goal_m: [0.0, 0.0, 5.0],
            goal_joints_rad: [0.0; 6],
            tolerance_m: 1e-3,
            curriculum: PolicyCurriculum::Approach,
            seed: 3,
            max_steps: 40,
            stochastic: true,
        }),
    ];
    let plan = plan_of(HOME, segments[..3].to_vec(), &policies);
    let mut c = Controller::new(&JAKA_ZU3, ControllerConfig::default(), policies, HOME).unwrap();
    c.load(&plan, &snapshot()).unwrap();
    let mut input = StepInput {
        measured: Some(HOME),
        heartbeat: 0,
        period_s: 0.008,
        gripper_done_seq: 0,
        command: Command::None,
    };
    let mut states = Vec::with_capacity(8);
    let n = allocations_during(|| {
        for k in 0..20_000_u32 {
            input.heartbeat = k;
            // stop mid-way once, clear, and go on idling
            input.command = if k == 5_000 { Command::Stop } else { Command::None };
            let o = c.step(&input);
            input.measured = Some(o.setpoint);
            input.gripper_done_seq = o.gripper_seq;
            if states.last() != Some(&o.status.state) && states.len() < states.capacity() {
                states.push(o.status.state);
            }
            if o.status.state == State::Faulted {
                input.command = Command::Clear;
                let _ = c.step(&input);
            }
        }
    });
    assert_eq!(n, 0, "{n} allocations");
    assert!(states.contains(&State::Running), "{states:?}");
    // and a plan with the stochastic policy: its verification runs every
    // decision (then faults: the goal is out of reach)
    let plan = plan_unchecked(*c.setpoint(), vec![segments[3].clone()]);
    c.load(&plan, &snapshot()).unwrap();
    let n = allocations_during(|| {
        for k in 0..2_000_u32 {
            input.heartbeat = 30_000 + k;
            input.command = Command::None;
            let o = c.step(&input);
            input.measured = Some(o.setpoint);
        }
    });
    assert_eq!(n, 0, "{n} allocations");
    assert_eq!(
        c.fault(),
        Some(twinarm_rt_core::Fault::PolicyGoalNotReached { segment: 0 })
    );
}
