//! `Controller::step` per servo step: a joint segment (a long move there and
//! back, 1 ms period) and a policy segment (one int8 pass per decision,
//! sampled, up to four passes per step of lookahead), averaged over whole
//! runs of the plan including its verification steps. Each step is timed on
//! its own (`Instant` around the call, ~25 ns of it), plan loading is not.
#![allow(clippy::unwrap_used, clippy::expect_used, missing_docs)]

use core::f32::consts::FRAC_PI_2;
use core::hint::black_box;
use core::time::Duration;
use std::time::Instant;

use criterion::{Criterion, criterion_group, criterion_main};
use twinarm_rt_core::controller::{Policies, certify};
use twinarm_rt_core::policy::{Int8Policy, Pcg32};
use twinarm_rt_core::{Command, Controller, ControllerConfig, State, StepInput};
use twinarm_shared::{
    JAKA_ZU3, JOINT_CHOICES, JOINT_STEP_RAD, JointVector, Method, Phase, Plan, PlanSegment, PolicyCurriculum,
    PolicySegment, SceneSnapshot, Segment,
};

const HOME: JointVector = JointVector::from_rad([FRAC_PI_2, FRAC_PI_2, -FRAC_PI_2, FRAC_PI_2, FRAC_PI_2, 0.0]);
const PERIOD_S: f32 = 0.001;

fn scene() -> SceneSnapshot {
    SceneSnapshot {
        target_m: [0.1, 0.45, 0.03],
        target_yaw_rad: 0.3,
        place_m: [0.0, -0.5, 0.03],
        goal_m: [0.1, 0.45, 0.1],
        goal_joints_rad: [0.0; 6],
        ..SceneSnapshot::EMPTY
    }
    .with_obstacle([-0.1, 0.45, 0.045], 0.0, [0.06, 0.06, 0.09])
    .with_obstacle([0.1, 0.45, 0.045], 0.0, [0.06, 0.06, 0.09])
}

/// Pseudo-random int8 weights (full-cost passes) with a last-layer bias that
/// makes joint 1 step +1 degree nearly always.
fn network() -> Box<Int8Policy> {
    let mut rng = Pcg32::new(11, 0);
    let mut p = Box::new(Int8Policy::ZERO);
    let mut next = || rng.next_u32() as i8;
    p.l1.set_weights(|_, _| next());
    p.l2.set_weights(|_, _| next());
    p.l3.set_weights(|_, _| next());
    p.l1.input_scale = 1.6 / 127.0;
    p.l2.input_scale = 0.05;
    p.l3.input_scale = 0.05;
    p.l1.out_scale = [1e-6; _];
    p.l2.out_scale = [1e-6; _];
    p.l3.out_scale = [1e-6; _];
    for j in 0..6 {
        p.l3.bias[j * JOINT_CHOICES + if j == 0 { 2 } else { 1 }] = 30.0;
    }
    p
}

fn plan(segments: Vec<Segment>, policies: &Policies<'_>) -> Plan {
    let mut p = Plan {
        cube_id: 0,
        start: HOME,
        segments: heapless::Vec::new(),
        trajectory_digest: 0,
    };
    for segment in segments {
        p.segments
            .push(PlanSegment {
                segment,
                made_by: Method::Policy,
                phase: Phase::Transfer,
            })
            .unwrap();
    }
    let c = Controller::new(&JAKA_ZU3, ControllerConfig::default(), *policies, HOME).unwrap();
    p.trajectory_digest = certify(&p, &scene(), c.solver(), policies, false, |_| true)
        .unwrap()
        .unwrap()
        .digest;
    p
}

/// Times `iters` steps of `plan`, starting it again (untimed) whenever it is done.
fn time_steps(plan: &Plan, policies: Policies<'_>, iters: u64) -> Duration {
    let config = ControllerConfig {
        period_s: PERIOD_S,
        ..ControllerConfig::default()
    };
    let fresh = || {
        let mut c = Controller::new(&JAKA_ZU3, config, policies, HOME).unwrap();
        c.load(plan, &scene()).unwrap();
        c
    };
    let mut c = fresh();
    let mut input = StepInput {
        measured: Some(HOME),
        heartbeat: 0,
        period_s: PERIOD_S,
        gripper_done_seq: 0,
        command: Command::None,
    };
    let mut total = Duration::ZERO;
    for _ in 0..iters {
        input.heartbeat = input.heartbeat.wrapping_add(1);
        let t = Instant::now();
        let o = c.step(black_box(&input));
        total += t.elapsed();
        input.measured = Some(o.setpoint);
        input.gripper_done_seq = o.gripper_seq;
        if matches!(o.status.state, State::Done | State::Faulted) {
            assert_eq!(o.status.state, State::Done, "{:?}", o.status.fault);
            c = fresh();
            input.measured = Some(HOME);
        }
    }
    total
}

fn bench_controller(c: &mut Criterion) {
    let mut far = HOME;
    far.rad[0] += 2.0;
    far.rad[1] -= 0.5;
    far.rad[4] += 1.0;
    let joint = plan(
        vec![Segment::Joint {
            waypoints: heapless::Vec::from_slice(&[far, HOME]).unwrap(),
        }],
        &[None; 3],
    );
    c.bench_function("controller/step_joint_segment", |b| {
        b.iter_custom(|iters| time_steps(&joint, [None; 3], iters))
    });
    let net = network();
    let policies: Policies<'_> = [Some(&net), None, None];
    let chain = twinarm_rt_core::Chain::new(&JAKA_ZU3).unwrap();
    let mut q = HOME;
    for _ in 0..200 {
        q.rad[0] += JOINT_STEP_RAD;
    }
    let t = chain.tcp(&q).t;
    let policy = plan(
        vec![Segment::Policy(PolicySegment {
            goal_m: [t.x, t.y, t.z],
            goal_joints_rad: q.rad,
            tolerance_m: 1e-4,
            curriculum: PolicyCurriculum::Approach,
            seed: 5,
            max_steps: 400,
            stochastic: true,
        })],
        &policies,
    );
    c.bench_function("controller/step_policy_segment", |b| {
        b.iter_custom(|iters| time_steps(&policy, policies, iters))
    });
}

criterion_group!(benches, bench_controller);
criterion_main!(benches);
