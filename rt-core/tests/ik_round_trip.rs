//! IK round trips, 10 000 cases each: joint limits are never violated (every
//! case) and the solve converges in at least 99.5 % of cases.
//!
//! Position-only CCD (Algorithm 1): random joint vectors within limits whose
//! TCP is above the table; FK -> IK -> FK gives the TCP back within 0.1 mm.
//! Full-pose CCD: random tool-down targets in the cell workspace (picking
//! area and place area, TCP 2 cm to 30 cm above the table, random yaw); the
//! TCP within 0.1 mm and the yaw within 0.1 degree (modulo a quarter turn: the
//! cube is square).
#![allow(clippy::unwrap_used, clippy::expect_used, missing_docs)]

use core::cell::Cell;
use core::f32::consts::{FRAC_PI_2, PI, TAU};

use proptest::prelude::*;
use proptest::test_runner::{Config, TestCaseError, TestRunner};
use twinarm_rt_core::{Chain, IkConfig, IkSolver, PoseTarget, tool_yaw_and_tilt_rad, wrap_pi};
use twinarm_shared::{JAKA_ZU3, JointVector};

const CASES: u32 = 10_000;
const TOLERANCE_M: f32 = 1e-4;
const YAW_TOLERANCE_RAD: f32 = 0.1 * PI / 180.0;

/// MoveIt's pose_1 turned to face the picking area (+y).
const HOME: JointVector = JointVector::from_rad([FRAC_PI_2, FRAC_PI_2, -FRAC_PI_2, FRAC_PI_2, FRAC_PI_2, 0.0]);

fn solver() -> IkSolver {
    IkSolver::new(Chain::new(&JAKA_ZU3).unwrap(), IkConfig::default())
}

fn runner() -> TestRunner {
    TestRunner::new(Config {
        cases: CASES,
        failure_persistence: None,
        ..Config::default()
    })
}

#[path = "common/strategies.rs"]
mod strategies;

use strategies::joints_within_limits;

#[test]
fn position_ccd_round_trip_holds_in_99_5_percent_and_never_leaves_the_limits() {
    let s = solver();
    let chain = *s.chain();
    let (cases, ok) = (Cell::new(0u32), Cell::new(0u32));
    let strategy = joints_within_limits().prop_filter("TCP above the table", move |q| {
        chain.tcp(&JointVector::from_rad(*q)).t.z > 0.0
    });
    runner()
        .run(&strategy, |q| {
            let t = chain.tcp(&JointVector::from_rad(q)).t;
            let r = s.solve_position(&[t.x, t.y, t.z], None, &HOME).unwrap();
            prop_assert!(chain.within_limits(&r.joints), "limits violated: {:?}", r.joints);
            let back = chain.tcp(&r.joints).t;
            cases.set(cases.get() + 1);
            if (back - t).norm() <= TOLERANCE_M {
                ok.set(ok.get() + 1);
            }
            Ok(())
        })
        .unwrap();
    let (ok, cases) = (ok.get(), cases.get());
    let rate = f64::from(ok) / f64::from(cases);
    println!("position-only CCD: {ok}/{cases} within 0.1 mm");
    assert!(rate >= 0.995, "success {rate}");
}

fn cell_target() -> impl Strategy<Value = PoseTarget> {
    let pick = (-0.25f32..0.25, 0.35f32..0.55).boxed();
    let place =
        (0f32..1.0, 0f32..TAU).prop_map(|(u, a)| (0.05 * u.sqrt() * a.cos(), -0.50 + 0.05 * u.sqrt() * a.sin()));
    let xy = prop_oneof![3 => pick, 1 => place];
    (xy, 0.02f32..0.30, -PI..PI).prop_map(|((x, y), z, yaw)| PoseTarget::tool_down([x, y, z], yaw))
}

#[test]
fn full_pose_ccd_round_trip_holds_in_99_5_percent_and_never_leaves_the_limits() {
    let s = solver();
    let chain = *s.chain();
    let (cases, ok, tilted) = (Cell::new(0u32), Cell::new(0u32), Cell::new(0u32));
    runner()
        .run(&cell_target(), |t| {
            let r = s.solve_pose(&t, &HOME).unwrap();
            prop_assert!(chain.within_limits(&r.joints), "limits violated: {:?}", r.joints);
            let tcp = chain.tcp(&r.joints);
            let p = tcp.t;
            let e =
                ((p.x - t.position_m[0]).powi(2) + (p.y - t.position_m[1]).powi(2) + (p.z - t.position_m[2]).powi(2))
                    .sqrt();
            let (yaw, tilt) = tool_yaw_and_tilt_rad(&tcp.r);
            let d = wrap_pi(yaw - t.yaw_rad);
            let yaw_err = (d - (d / FRAC_PI_2).round() * FRAC_PI_2).abs();
            cases.set(cases.get() + 1);
            if tilt > 1e-3 {
                tilted.set(tilted.get() + 1);
                prop_assert!(
                    r.tilted && tilt <= s.config().max_tilt_rad + 1e-3,
                    "unreported or excessive tilt {tilt}"
                );
            }
            if e <= TOLERANCE_M && yaw_err <= YAW_TOLERANCE_RAD {
                ok.set(ok.get() + 1);
            } else if r.converged {
                return Err(TestCaseError::fail(format!("converged but off: {e} m, {yaw_err} rad")));
            }
            Ok(())
        })
        .unwrap();
    let (ok, cases) = (ok.get(), cases.get());
    let rate = f64::from(ok) / f64::from(cases);
    println!(
        "full-pose CCD: {ok}/{cases} within 0.1 mm and 0.1 deg; {} needed a tilt",
        tilted.get()
    );
    assert!(rate >= 0.995, "success {rate}");
}
