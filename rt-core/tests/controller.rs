//! The fixed-step controller against an ideal robot (and a misbehaving one):
//! limits at every step, gripper commands, faults and their stops, the
//! watchdog, following error, digest checks, policy and Cartesian segments.
#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::panic,
    clippy::needless_range_loop,
    missing_docs
)]

use proptest::prelude::*;
use twinarm_rt_core::controller::{Policies, stop_bound_steps};
use twinarm_rt_core::{Command, Controller, ControllerConfig, Fault, LoadError, State, StepInput, StepOutput};
use twinarm_shared::{
    GripperCommand, JAKA_ZU3, JOINT_COUNT, JOINT_STEP_RAD, JointVector, MotionLimits, PolicyCurriculum, PolicySegment,
    Segment,
};

#[path = "common/plans.rs"]
mod plans;
#[path = "common/strategies.rs"]
mod strategies;

use plans::{HOME, fixed_policy, gripper, joint, plan_of, points, snapshot};

const NO_POLICIES: Policies<'static> = [None, None, None];
const DT: f32 = 0.008;

fn controller(policies: Policies<'_>, at: JointVector) -> Controller<'_> {
    Controller::new(&JAKA_ZU3, ControllerConfig::default(), policies, at).unwrap()
}

/// The limits the guard holds the controller to.
fn limits() -> MotionLimits {
    let c = ControllerConfig::default();
    c.limits.scaled(c.velocity_scale, c.acceleration_scale)
}

/// Checks velocity and acceleration of consecutive setpoints (with `prev`
/// the two before), within float slack.
fn assert_within_limits(outs: &[StepOutput], start: JointVector) {
    assert_within_limits_from(outs, start, start);
}

/// As [`assert_within_limits`] for a motion whose two setpoints before `outs` were `before`, `start`.
fn assert_within_limits_from(outs: &[StepOutput], before: JointVector, start: JointVector) {
    let l = limits();
    let mut p1 = start;
    let mut v1 = [0.0_f32; JOINT_COUNT];
    for j in 0..JOINT_COUNT {
        v1[j] = start.rad[j] - before.rad[j];
    }
    for (k, o) in outs.iter().enumerate() {
        assert!(
            JAKA_ZU3.within_limits(&o.setpoint),
            "step {k}: outside the joint limits"
        );
        for j in 0..JOINT_COUNT {
            let v = o.setpoint.rad[j] - p1.rad[j];
            assert!(
                v.abs() <= l.velocity_rad_s[j] * DT * 1.0001 + 1e-6,
                "step {k} joint {j}: speed {} rad/s",
                v / DT
            );
            let a = v - v1[j];
            assert!(
                a.abs() <= l.acceleration_rad_s2[j] * DT * DT * 1.001 + 2e-6,
                "step {k} joint {j}: acceleration {} rad/s^2",
                a / (DT * DT)
            );
            v1[j] = v;
        }
        p1 = o.setpoint;
    }
}

fn run(c: &mut Controller<'_>) -> (Result<u64, Fault>, Vec<StepOutput>) {
    let mut outs = Vec::new();
    let r = c.run_to_end(200_000, |o| outs.push(*o));
    (r, outs)
}

fn input(measured: JointVector, heartbeat: u32, gripper_done_seq: u16) -> StepInput {
    StepInput {
        measured: Some(measured),
        heartbeat,
        period_s: DT,
        gripper_done_seq,
        command: Command::None,
    }
}

fn waypoint_strategy() -> impl Strategy<Value = Vec<[f32; 6]>> {
    prop::collection::vec(strategies::joints_within_limits(), 1..5)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(24))]

    #[test]
    fn a_joint_segment_stays_within_the_limits_every_step_and_passes_every_waypoint(
        start in strategies::joints_within_limits(),
        wps in waypoint_strategy(),
    ) {
        let start = JointVector::from_rad(start);
        let wps: Vec<JointVector> = wps.into_iter().map(JointVector::from_rad).collect();
        let plan = plan_of(start, vec![joint(&wps)], &NO_POLICIES);
        let mut c = controller(NO_POLICIES, start);
        c.load(&plan, &snapshot()).unwrap();
        let (r, outs) = run(&mut c);
        prop_assert!(r.is_ok(), "{r:?}");
        assert_within_limits(&outs, start);
        // every waypoint is a setpoint, exactly, in order
        let mut at = 0;
        for w in &wps {
            let k = outs[at..].iter().position(|o| o.setpoint == *w);
            prop_assert!(k.is_some(), "waypoint {w:?} never commanded");
            at += k.unwrap();
        }
        let last = outs.last().unwrap();
        prop_assert_eq!(last.status.state, State::Done);
        prop_assert_eq!(last.digest, plan.trajectory_digest);
        prop_assert_eq!(last.setpoint, *wps.last().unwrap());
    }
}

#[test]
fn a_gripper_segment_waits_for_the_gripper_then_goes_on() {
    let a = HOME;
    let mut b = HOME;
    b.rad[0] += 0.2;
    let plan = plan_of(a, vec![gripper(GripperCommand::Close), joint(&[b])], &NO_POLICIES);
    let mut c = controller(NO_POLICIES, a);
    c.load(&plan, &snapshot()).unwrap();
    let mut hb = 0;
    let mut o = c.step(&input(a, hb, 0));
    // verify, then the close is commanded standing still
    while o.gripper_seq == 0 {
        hb += 1;
        o = c.step(&input(a, hb, 0));
        assert!(hb < 100);
    }
    assert_eq!(o.gripper, GripperCommand::Close);
    for _ in 0..50 {
        hb += 1;
        o = c.step(&input(a, hb, 0));
        assert_eq!(o.setpoint, a, "the arm stands while the gripper works");
        assert_eq!(o.status.state, State::Running);
    }
    // the gripper reports done: the motion goes on
    let mut q = a;
    for _ in 0..10_000 {
        hb += 1;
        o = c.step(&input(q, hb, 1));
        q = o.setpoint;
        if o.status.state == State::Done {
            break;
        }
    }
    assert_eq!(o.status.state, State::Done);
    assert_eq!(o.setpoint, b);
}

#[test]
fn a_gripper_that_never_reports_done_is_a_timeout_fault() {
    let plan = plan_of(HOME, vec![gripper(GripperCommand::Open)], &NO_POLICIES);
    let mut c = controller(NO_POLICIES, HOME);
    c.load(&plan, &snapshot()).unwrap();
    let limit = c.config().gripper_timeout_steps;
    let mut o = c.step(&input(HOME, 0, 0));
    for hb in 1..limit + 20 {
        o = c.step(&input(HOME, hb, 0));
    }
    assert_eq!(o.status.state, State::Faulted);
    assert_eq!(o.status.fault, Some(Fault::GripperTimeout { segment: 0 }));
}

/// Runs a long joint move for `n` steps with an ideal robot; returns the controller and the last output.
fn mid_motion<'p>(policies: Policies<'p>, n: u32) -> (Controller<'p>, StepOutput, u32, JointVector) {
    let mut far = HOME;
    far.rad[0] += 2.5;
    far.rad[3] -= 1.0;
    let plan = plan_of(HOME, vec![joint(&[far])], &policies);
    let mut c = controller(policies, HOME);
    c.load(&plan, &snapshot()).unwrap();
    let mut q = HOME;
    let mut o = c.step(&input(q, 0, 0));
    let mut hb = 0;
    let mut prev = q;
    for _ in 0..n {
        hb += 1;
        prev = o.setpoint;
        o = c.step(&input(q, hb, 0));
        q = o.setpoint;
    }
    assert_eq!(o.status.state, State::Running);
    (c, o, hb, prev)
}

fn speed(a: &JointVector, b: &JointVector) -> f32 {
    a.max_abs_diff_rad(b) / DT
}

#[test]
fn a_stop_decelerates_within_the_bound_and_latches_until_cleared() {
    let (mut c, before, mut hb, prev) = mid_motion(NO_POLICIES, 60);
    let bound = c.stop_bound_steps(DT);
    assert_eq!(bound, stop_bound_steps(c.planning_limits(), DT));
    let mut q = before.setpoint;
    let mut outs = vec![];
    let mut cmd = Command::Stop;
    for _ in 0..bound + 50 {
        hb += 1;
        let o = c.step(&StepInput {
            command: cmd,
            ..input(q, hb, 0)
        });
        cmd = Command::None;
        q = o.setpoint;
        outs.push(o);
    }
    let stopped = outs.iter().position(|o| o.status.state == State::Faulted).unwrap();
    assert!(stopped as u32 <= bound, "{stopped} steps to stop, bound {bound}");
    assert!(speed(&before.setpoint, &outs[0].setpoint) > 0.1, "it was moving");
    for w in outs[stopped..].windows(2) {
        assert_eq!(w[0].setpoint, w[1].setpoint, "stands after the stop");
        assert_eq!(w[1].status.fault, Some(Fault::StopRequested));
    }
    assert_within_limits_from(&outs, prev, before.setpoint);
    // latched: a new plan is refused until cleared
    let plan = plan_of(q, vec![joint(&[HOME])], &NO_POLICIES);
    assert_eq!(c.load(&plan, &snapshot()), Err(LoadError::Busy));
    hb += 1;
    let o = c.step(&StepInput {
        command: Command::Clear,
        ..input(q, hb, 0)
    });
    assert_eq!(o.status.state, State::Idle);
    assert_eq!(o.status.fault, None);
    c.load(&plan, &snapshot()).unwrap();
}

#[test]
fn a_lost_heartbeat_stops_the_arm_within_the_watchdog_and_stop_bounds() {
    let (mut c, _, hb, _) = mid_motion(NO_POLICIES, 40);
    let watchdog = c.config().watchdog_steps;
    let bound = c.stop_bound_steps(DT);
    let mut q = *c.setpoint();
    let mut n = 0;
    while c.state() != State::Faulted {
        let o = c.step(&input(q, hb, 0)); // the host's counter no longer moves
        q = o.setpoint;
        n += 1;
        assert!(n <= watchdog + bound, "still moving after {n} steps");
    }
    assert!(n >= watchdog);
    assert!(matches!(c.fault(), Some(Fault::HeartbeatLost { .. })));
}

#[test]
fn a_following_error_above_the_bound_is_a_fault() {
    let (mut c, o, hb, _) = mid_motion(NO_POLICIES, 30);
    let mut off = o.setpoint;
    off.rad[2] += 0.2;
    let o = c.step(&input(off, hb + 1, 0));
    assert!(matches!(o.status.fault, Some(Fault::FollowingError { joint: 2, .. })));
    assert!(matches!(o.status.state, State::Stopping | State::Faulted));
    // a NaN measurement is one too
    let (mut c, o, hb, _) = mid_motion(NO_POLICIES, 30);
    let mut bad = o.setpoint;
    bad.rad[4] = f32::NAN;
    let o = c.step(&input(bad, hb + 1, 0));
    assert_eq!(o.status.fault, Some(Fault::MeasurementInvalid { joint: 4 }));
}

#[test]
fn a_plan_whose_digest_differs_is_refused_before_any_motion() {
    let mut b = HOME;
    b.rad[1] += 0.3;
    let mut plan = plan_of(HOME, vec![joint(&[b])], &NO_POLICIES);
    plan.trajectory_digest ^= 1;
    let mut c = controller(NO_POLICIES, HOME);
    c.load(&plan, &snapshot()).unwrap();
    let (r, outs) = run(&mut c);
    assert_eq!(r, Err(Fault::DigestMismatch { segment: 1 }));
    assert!(outs.iter().all(|o| o.setpoint == HOME), "nothing moved");
}

#[test]
fn bad_plans_are_refused_with_the_reason() {
    let mut c = controller(NO_POLICIES, HOME);
    let mut off = HOME;
    off.rad[3] += 0.1;
    let plan = plan_of(off, vec![joint(&[HOME])], &NO_POLICIES);
    assert_eq!(c.load(&plan, &snapshot()), Err(LoadError::StartMismatch(3)));
    let mut beyond = HOME;
    beyond.rad[2] = 3.5;
    let mut plan = plan_of(HOME, vec![joint(&[HOME])], &NO_POLICIES);
    if let Segment::Joint { waypoints } = &mut plan.segments[0].segment {
        waypoints[0] = beyond;
    }
    assert_eq!(
        c.load(&plan, &snapshot()),
        Err(LoadError::WaypointOutsideLimits {
            segment: 0,
            waypoint: 0
        })
    );
    let p = PolicySegment {
        goal_m: [0.0, 0.4, 0.1],
        goal_joints_rad: [0.0; 6],
        tolerance_m: 0.01,
        curriculum: PolicyCurriculum::Approach,
        seed: 1,
        max_steps: 10,
        stochastic: false,
    };
    let mut plan = plan_of(HOME, vec![joint(&[HOME])], &NO_POLICIES);
    plan.segments[0].segment = Segment::Policy(p);
    assert_eq!(c.load(&plan, &snapshot()), Err(LoadError::PolicyMissing(0)));
    // a goal the observation cannot be built from (NaN goal joints) is refused first
    let mut bad = p;
    bad.goal_joints_rad[4] = f32::NAN;
    plan.segments[0].segment = Segment::Policy(bad);
    assert_eq!(c.load(&plan, &snapshot()), Err(LoadError::BadPolicySegment(0)));
}

/// The TCP after `n` degrees of joint 1 from HOME, as the goal of an approach segment.
fn goal_after(c: &Controller<'_>, n: u32) -> [f32; 3] {
    let mut q = HOME;
    for _ in 0..n {
        q.rad[0] += JOINT_STEP_RAD;
    }
    let t = c.solver().chain().tcp(&q).t;
    [t.x, t.y, t.z]
}

fn approach(goal_m: [f32; 3], max_steps: u32, stochastic: bool) -> Segment {
    Segment::Policy(PolicySegment {
        goal_m,
        goal_joints_rad: [0.0; 6],
        tolerance_m: 1e-4,
        curriculum: PolicyCurriculum::Approach,
        seed: 7,
        max_steps,
        stochastic,
    })
}

#[test]
fn a_greedy_policy_segment_steps_one_degree_per_decision_to_its_goal() {
    let net = fixed_policy([2, 1, 1, 1, 1, 1], false, 4.0);
    let policies: Policies<'_> = [Some(&net), None, None];
    let probe = controller(policies, HOME);
    let goal = goal_after(&probe, 30);
    let plan = plan_of(HOME, vec![approach(goal, 100, false)], &policies);
    let pts = points(&plan, &policies);
    assert_eq!(pts.len(), 31, "the start and 30 decisions");
    for w in pts.windows(2) {
        assert!((w[1].rad[0] - w[0].rad[0] - JOINT_STEP_RAD).abs() < 1e-6);
        assert_eq!(w[1].rad[1..], w[0].rad[1..]);
    }
    let mut c = controller(policies, HOME);
    c.load(&plan, &snapshot()).unwrap();
    let (r, outs) = run(&mut c);
    assert!(r.is_ok(), "{r:?}");
    assert_within_limits(&outs, HOME);
    let last = outs.last().unwrap();
    assert_eq!(last.setpoint, pts[30]);
    assert_eq!(last.digest, plan.trajectory_digest);
    // the 30 equal steps run as one line: far fewer servo steps than 30 stops
    assert!(outs.len() < 200, "{} steps", outs.len());
}

#[test]
fn a_policy_that_runs_out_of_budget_or_into_a_limit_is_a_fault() {
    let net = fixed_policy([2, 1, 1, 1, 1, 1], false, 4.0);
    let policies: Policies<'_> = [Some(&net), None, None];
    let probe = controller(policies, HOME);
    let goal = goal_after(&probe, 30);
    // a budget of 10 decisions cannot reach a goal 30 away
    let mut plan = plan_of(HOME, vec![approach(goal, 100, false)], &policies);
    plan.segments[0].segment = approach(goal, 10, false);
    let mut c = controller(policies, HOME);
    c.load(&plan, &snapshot()).unwrap();
    assert_eq!(run(&mut c).0, Err(Fault::PolicyGoalNotReached { segment: 0 }));
    // joint 3 pushed to its upper limit
    let net = fixed_policy([1, 1, 2, 1, 1, 1], false, 4.0);
    let policies: Policies<'_> = [Some(&net), None, None];
    let mut start = HOME;
    start.rad[2] = JAKA_ZU3.joints[2].upper_rad - 0.5 * JOINT_STEP_RAD;
    let mut plan = plan_of(start, vec![joint(&[start])], &policies);
    plan.segments[0].segment = approach(goal, 10, false);
    let mut c = controller(policies, start);
    c.load(&plan, &snapshot()).unwrap();
    assert_eq!(run(&mut c).0, Err(Fault::PolicyJointLimit { segment: 0, joint: 2 }));
    assert!(c.setpoint().max_abs_diff_rad(&start) < 1e-6, "refused before moving");
}

#[test]
fn a_grab_policy_ends_by_closing_the_gripper() {
    let net = fixed_policy([1, 1, 1, 1, 1, 1], true, 4.0);
    let policies: Policies<'_> = [None, Some(&net), None];
    let seg = Segment::Policy(PolicySegment {
        goal_m: [0.0, 0.45, 0.03],
        goal_joints_rad: [0.0; 6],
        tolerance_m: 0.0,
        curriculum: PolicyCurriculum::Grab,
        seed: 1,
        max_steps: 5,
        stochastic: false,
    });
    let plan = plan_of(HOME, vec![seg], &policies);
    let mut c = controller(policies, HOME);
    c.load(&plan, &snapshot()).unwrap();
    let (r, outs) = run(&mut c);
    assert!(r.is_ok(), "{r:?}");
    let last = outs.last().unwrap();
    assert_eq!(last.gripper, GripperCommand::Close);
    assert_eq!(last.gripper_seq, 1);
    assert_eq!(
        last.status.points_total, 3,
        "start, the decision, the hold at the close"
    );
}

#[test]
fn a_cartesian_segment_converges_onto_the_pose() {
    let target = [0.05, 0.42, 0.12];
    let seg = Segment::Cartesian {
        position_m: target,
        yaw_rad: 0.4,
        max_steps: 400,
    };
    let plan = plan_of(HOME, vec![seg], &NO_POLICIES);
    let mut c = controller(NO_POLICIES, HOME);
    c.load(&plan, &snapshot()).unwrap();
    let (r, outs) = run(&mut c);
    assert!(r.is_ok(), "{r:?}");
    assert_within_limits(&outs, HOME);
    let t = c.solver().chain().tcp(&outs.last().unwrap().setpoint).t;
    let e = ((t.x - target[0]).powi(2) + (t.y - target[1]).powi(2) + (t.z - target[2]).powi(2)).sqrt();
    assert!(e < 1e-4, "TCP {e} m from the target");
}

#[test]
fn two_runs_of_a_stochastic_plan_give_the_same_bits() {
    let net = fixed_policy([2, 0, 1, 2, 0, 1], false, 0.3);
    let policies: Policies<'_> = [Some(&net), None, None];
    let mut b = HOME;
    b.rad[4] -= 0.3;
    let segs = || {
        vec![
            gripper(GripperCommand::Open),
            joint(&[b]),
            approach([0.0, 0.0, 5.0], 60, true),
        ]
    };
    // the goal is unreachable: the budget ends it, a fault, at the same point both times
    let plan = {
        let mut p = plan_of(HOME, vec![joint(&[b])], &policies);
        p.segments.clear();
        for s in segs() {
            p.segments
                .push(twinarm_shared::PlanSegment {
                    segment: s,
                    made_by: twinarm_shared::Method::Policy,
                    phase: twinarm_shared::Phase::Approach,
                })
                .unwrap();
        }
        p
    };
    let go = || {
        let mut c = controller(policies, HOME);
        c.load(&plan, &snapshot()).unwrap();
        run(&mut c)
    };
    let (ra, a) = go();
    let (rb, b) = go();
    assert_eq!(ra, Err(Fault::PolicyGoalNotReached { segment: 2 }));
    assert_eq!(ra, rb);
    assert_eq!(a.len(), b.len());
    for (x, y) in a.iter().zip(b.iter()) {
        assert_eq!(x.setpoint.rad.map(f32::to_bits), y.setpoint.rad.map(f32::to_bits));
        assert_eq!(x.digest, y.digest);
        assert_eq!(x.status, y.status);
    }
}

#[test]
fn a_servo_period_out_of_range_or_changed_mid_plan_is_a_fault() {
    let (mut c, o, hb, _) = mid_motion(NO_POLICIES, 20);
    let o = c.step(&StepInput {
        period_s: 0.004,
        ..input(o.setpoint, hb + 1, 0)
    });
    assert_eq!(o.status.fault, Some(Fault::PeriodInvalid));
    let mut c = controller(NO_POLICIES, HOME);
    let o = c.step(&StepInput {
        period_s: f32::NAN,
        ..input(HOME, 1, 0)
    });
    assert_eq!(o.status.fault, Some(Fault::PeriodInvalid));
    assert_eq!(o.setpoint, HOME);
}

#[test]
fn a_waypoint_after_a_long_line_is_commanded_bit_for_bit() {
    // found by the property test above: the guard's `prev + (next - prev)` moved the last setpoint by an ulp
    let start = JointVector::from_rad([0.0; JOINT_COUNT]);
    let wps = vec![
        JointVector::from_rad([-5.004_300_6, 0.0, 0.0, 0.0, 0.0, 0.0]),
        JointVector::from_rad([-8.303_027e-5, 0.0, 0.0, 0.0, 0.0, 0.0]),
    ];
    let plan = plan_of(start, vec![joint(&wps)], &NO_POLICIES);
    let mut c = controller(NO_POLICIES, start);
    c.load(&plan, &snapshot()).unwrap();
    let (r, outs) = run(&mut c);
    assert!(r.is_ok(), "{r:?}");
    assert!(outs.iter().any(|o| o.setpoint == wps[0]));
    assert_eq!(outs.last().unwrap().setpoint, wps[1]);
}

#[test]
fn steps_without_a_fresh_measurement_are_counted_and_too_many_in_a_row_are_a_fault() {
    let (mut c, o, mut hb, _) = mid_motion(NO_POLICIES, 20);
    let bound = c.config().stale_measurement_steps;
    assert_eq!(bound, 12);
    assert_eq!(c.stale_measurements().steps, 0);
    let mut q = o.setpoint;
    // a late host: `bound` steps blind, then a fresh measurement; still running
    for _ in 0..bound {
        hb += 1;
        let o = c.step(&StepInput {
            measured: None,
            ..input(q, hb, 0)
        });
        assert_eq!(o.status.state, State::Running);
        q = o.setpoint;
    }
    hb += 1;
    let o = c.step(&input(q, hb, 0));
    assert_eq!(o.status.state, State::Running);
    let s = c.stale_measurements();
    assert_eq!(
        (s.steps, s.max_consecutive, s.consecutive),
        (u64::from(bound), bound, 0)
    );
    // one blind step beyond the bound is a fault, named
    q = o.setpoint;
    let mut last = o;
    for _ in 0..=bound {
        hb += 1;
        last = c.step(&StepInput {
            measured: None,
            ..input(q, hb, 0)
        });
        q = last.setpoint;
    }
    assert_eq!(last.status.fault, Some(Fault::MeasurementStale { steps: bound + 1 }));
    assert!(
        Fault::MeasurementStale { steps: 13 }
            .to_string()
            .contains("13 consecutive steps"),
    );
}

#[test]
fn a_stale_measurement_is_never_checked_as_if_the_arm_were_at_the_setpoint() {
    // far from the setpoint, then blind: no following-error fault on the blind
    // steps, and the next fresh measurement is checked
    let (mut c, o, mut hb, _) = mid_motion(NO_POLICIES, 20);
    let mut q = o.setpoint;
    for _ in 0..3 {
        hb += 1;
        let o = c.step(&StepInput {
            measured: None,
            ..input(q, hb, 0)
        });
        assert_eq!(o.status.fault, None);
        q = o.setpoint;
    }
    let mut far = q;
    far.rad[0] += 0.5;
    hb += 1;
    let o = c.step(&input(far, hb, 0));
    assert!(
        matches!(o.status.fault, Some(Fault::FollowingError { joint: 0, .. })),
        "{o:?}"
    );
}

#[test]
fn after_steps_without_a_measurement_the_robot_may_be_behind_by_those_steps_and_no_more() {
    // a late host: the robot held at the setpoint of the last answered step
    // while the setpoints went on; its next measurement is within the span
    // of the late steps' setpoints, not a following error
    let (mut c, o, mut hb, _) = mid_motion(NO_POLICIES, 40);
    let held = o.setpoint;
    let mut q = held;
    for _ in 0..8 {
        hb += 1;
        let o = c.step(&StepInput {
            measured: None,
            ..input(q, hb, 0)
        });
        q = o.setpoint;
    }
    let moved = held.max_abs_diff_rad(&q);
    assert!(
        moved > c.config().following_error_rad,
        "the late steps moved {moved} rad"
    );
    hb += 1;
    let o = c.step(&input(held, hb, 0));
    assert_eq!(o.status.fault, None, "{o:?}");
    // still behind by as much a step later: the span has shrunk by one step, then a fault
    let mut faulted = false;
    for _ in 0..8 {
        hb += 1;
        let o = c.step(&input(held, hb, 0));
        if matches!(o.status.fault, Some(Fault::FollowingError { .. })) {
            faulted = true;
            break;
        }
    }
    assert!(faulted, "a robot that stays behind is a following error");
}
