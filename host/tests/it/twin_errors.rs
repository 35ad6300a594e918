//! Bad inputs to the twin give typed errors that say what is wrong; nothing panics.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, missing_docs)]

use crate::twin_common::{HOME, OPEN, held_at_tcp, paper_scene, scene, twin};
use twinarm_host::twin::{CertifyError, Grasp, HeldCube, Twin, TwinConfig, TwinError, TwinState};
use twinarm_rt_core::Iso;
use twinarm_shared::{CellError, Cube, JAKA_ZU3, PAPER_CELL, SceneError, SceneItem};

#[test]
fn nan_and_out_of_limit_joints_are_refused_naming_the_joint() {
    let t = twin(&paper_scene());
    let mut q = HOME;
    q.rad[2] = f32::NAN;
    let e = t.check(&TwinState::new(q, OPEN)).unwrap_err();
    assert_eq!(e, TwinError::JointNotFinite { joint: 2 });
    assert_eq!(e.to_string(), "joint_3 is not a finite number");
    let mut q = HOME;
    q.rad[1] = 5.0;
    let e = t.collides(&TwinState::new(q, OPEN)).unwrap_err();
    assert!(matches!(e, TwinError::JointOutOfLimits { joint: 1, .. }), "{e}");
    assert!(e.to_string().starts_with("joint_2: 5 rad is outside its limits"), "{e}");
    // and the certifier refuses them too, at either end
    let e = t
        .certify_motion(&TwinState::new(HOME, OPEN), &TwinState::new(q, OPEN))
        .unwrap_err();
    assert_eq!(
        e,
        CertifyError::Input(TwinError::JointOutOfLimits {
            joint: 1,
            value_rad: 5.0,
            lower_rad: -1.48,
            upper_rad: 4.62
        })
    );
}

#[test]
fn an_opening_beyond_the_gripper_or_negative_or_nan_is_refused() {
    let t = twin(&paper_scene());
    for o in [0.051, -0.001, f32::NAN, f32::INFINITY] {
        let e = t.check(&TwinState::new(HOME, o)).unwrap_err();
        assert!(
            matches!(e, TwinError::OpeningOutOfRange { max_m, .. } if max_m == PAPER_CELL.gripper.max_opening_m),
            "{o}: {e}"
        );
    }
    assert!(t.check(&TwinState::new(HOME, 0.0)).is_ok());
    assert!(t.check(&TwinState::new(HOME, PAPER_CELL.gripper.max_opening_m)).is_ok());
}

#[test]
fn a_grasp_naming_a_cube_not_in_the_scene_is_refused() {
    let t = twin(&paper_scene());
    let e = t
        .check(&TwinState::new(HOME, OPEN).with_grasp(Grasp::AtCube(42)))
        .unwrap_err();
    assert_eq!(e, TwinError::UnknownCube(42));
    assert_eq!(e.to_string(), "cube 42 is not in the scene");
    let e = t
        .check(&TwinState::new(HOME, OPEN).with_grasp(held_at_tcp(9)))
        .unwrap_err();
    assert_eq!(e, TwinError::UnknownCube(9));
    assert_eq!(t.attach_cube(&HOME, 42), Err(TwinError::UnknownCube(42)));
}

#[test]
fn a_held_cube_with_a_broken_attachment_is_refused() {
    let t = twin(&paper_scene());
    let mut nan = Iso::identity();
    nan.t.x = f32::NAN;
    let mut sheared = Iso::identity();
    sheared.r[(0, 1)] = 0.5;
    let mut far = Iso::identity();
    far.t.z = 2.0;
    for tcp_to_cube in [nan, sheared, far] {
        let h = HeldCube {
            id: 0,
            tcp_to_cube,
            resting: false,
        };
        let e = t
            .check(&TwinState::new(HOME, OPEN).with_grasp(Grasp::Holding(h)))
            .unwrap_err();
        assert_eq!(e, TwinError::BadAttachment(0));
    }
}

#[test]
fn a_nan_cutoff_is_refused() {
    let t = twin(&paper_scene());
    assert_eq!(
        t.check_within(&TwinState::new(HOME, OPEN), f32::NAN),
        Err(TwinError::CutoffNotANumber)
    );
}

#[test]
fn bad_scenes_cells_and_configs_are_refused_when_the_twin_is_built() {
    let mut s = scene(&[(0, [0.1, 0.4], 0.0)], &[]);
    s.cubes
        .push(Cube {
            id: 1,
            xy_m: [0.105, 0.4],
            yaw_rad: 0.0,
        })
        .unwrap();
    let e = Twin::new(&JAKA_ZU3, &PAPER_CELL, &s, TwinConfig::default()).unwrap_err();
    assert_eq!(
        e,
        TwinError::Scene(SceneError::Overlap(SceneItem::Cube(0), SceneItem::Cube(1)))
    );
    assert!(e.to_string().starts_with("scene: "), "{e}");
    let t = twin(&paper_scene());
    assert!(matches!(t.with_scene(&s), Err(TwinError::Scene(_))));

    let mut cell = PAPER_CELL;
    cell.cube_size_m[0] = -0.03;
    let e = Twin::new(&JAKA_ZU3, &cell, &paper_scene(), TwinConfig::default()).unwrap_err();
    assert_eq!(e, TwinError::Cell(CellError::NotPositive("cube_size_m")));

    let mut model = JAKA_ZU3;
    model.joints[0].origin.xyz_m[2] = f32::NAN;
    let e = Twin::new(&model, &PAPER_CELL, &paper_scene(), TwinConfig::default()).unwrap_err();
    assert!(matches!(e, TwinError::Model(_)), "{e}");

    for bad in [
        TwinConfig {
            gripper_margin_m: -0.001,
            ..TwinConfig::default()
        },
        TwinConfig {
            held_cube_margin_m: 0.5,
            ..TwinConfig::default()
        },
        TwinConfig {
            table_thickness_m: 0.0,
            ..TwinConfig::default()
        },
        TwinConfig {
            certify_epsilon_m: f32::NAN,
            ..TwinConfig::default()
        },
    ] {
        let e = Twin::new(&JAKA_ZU3, &PAPER_CELL, &paper_scene(), bad).unwrap_err();
        assert!(matches!(e, TwinError::Config { .. }), "{e}");
        assert!(e.to_string().starts_with("twin config: "), "{e}");
    }
}
