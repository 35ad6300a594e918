//! The scene generator against the paper's rules, checked independently of
//! how it draws: for many seeds, in both modes.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use core::f32::consts::FRAC_PI_4;

use proptest::prelude::*;
use twinarm_host::scene_file;
use twinarm_host::scene_gen::{
    self, GenerateError, OBSTACLE_BORDER_M, STANDARD_GROUP_COUNT, SceneMode, centre_distance_m, standard_group,
};
use twinarm_shared::{CellSpec, PAPER_CELL, Rect, Scene};

/// Every rule a generated cube layout must keep, whatever the mode.
fn assert_cubes_follow_the_paper(cell: &CellSpec, s: &Scene) {
    assert_eq!(s.validate(cell), Ok(()), "{s:?}");
    assert_eq!(s.cubes.len(), usize::from(cell.cubes_per_group));
    for (k, c) in s.cubes.iter().enumerate() {
        assert_eq!(usize::from(c.id), k, "ids are 0.. in order");
        let fp = Scene::cube_footprint(cell, c);
        for corner in fp.corners() {
            assert!(
                cell.picking_area.contains(corner),
                "cube {k} corner {corner:?} outside the area"
            );
        }
        assert!(
            (-FRAC_PI_4..=FRAC_PI_4).contains(&c.yaw_rad),
            "cube {k} yaw {}",
            c.yaw_rad
        );
        for o in &s.cubes[..k] {
            let d = centre_distance_m(c.xy_m, o.xy_m);
            assert!(
                d >= f64::from(cell.min_cube_spacing_m),
                "cubes {} and {k} {d} m apart",
                o.id
            );
        }
        for (j, o) in s.obstacles.iter().enumerate() {
            assert!(
                !fp.overlaps(&Scene::obstacle_footprint(cell, o)),
                "cube {k} overlaps obstacle {j}"
            );
        }
    }
}

fn grown(area: &Rect, by: f32) -> Rect {
    Rect {
        min_xy_m: [area.min_xy_m[0] - by, area.min_xy_m[1] - by],
        max_xy_m: [area.max_xy_m[0] + by, area.max_xy_m[1] + by],
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(512))]

    #[test]
    fn paper_scenes_keep_the_papers_rules(seed in any::<u64>()) {
        let s = scene_gen::generate(&PAPER_CELL, seed, SceneMode::Paper).unwrap();
        assert_cubes_follow_the_paper(&PAPER_CELL, &s);
        prop_assert_eq!(s.obstacles.len(), 2);
        for (o, xy) in s.obstacles.iter().zip(PAPER_CELL.paper_obstacles_xy_m) {
            prop_assert_eq!(o.xy_m, xy);
            prop_assert_eq!(o.yaw_rad, 0.0);
        }
    }

    #[test]
    fn random_obstacle_scenes_keep_the_obstacles_in_and_around_the_area(seed in any::<u64>()) {
        let s = scene_gen::generate(&PAPER_CELL, seed, SceneMode::RandomObstacles).unwrap();
        assert_cubes_follow_the_paper(&PAPER_CELL, &s);
        prop_assert_eq!(s.obstacles.len(), 2);
        let region = grown(&PAPER_CELL.picking_area, OBSTACLE_BORDER_M + 1e-6);
        for o in &s.obstacles {
            let fp = Scene::obstacle_footprint(&PAPER_CELL, o);
            prop_assert!(fp.corners().iter().all(|c| region.contains(*c)), "{:?}", o);
            prop_assert!((-FRAC_PI_4..=FRAC_PI_4).contains(&o.yaw_rad));
        }
        let [a, b] = [&s.obstacles[0], &s.obstacles[1]]
            .map(|o| Scene::obstacle_footprint(&PAPER_CELL, o));
        prop_assert!(!a.overlaps(&b));
    }

    #[test]
    fn cluttered_scenes_keep_the_cube_rules_and_are_valid(seed in any::<u64>()) {
        let s = scene_gen::generate(&PAPER_CELL, seed, SceneMode::Cluttered).unwrap();
        assert_cubes_follow_the_paper(&PAPER_CELL, &s);
        prop_assert!((3..=6).contains(&s.obstacles.len()));
    }

    #[test]
    fn equal_seeds_give_identical_scenes_and_files(seed in any::<u64>()) {
        for mode in [SceneMode::Paper, SceneMode::RandomObstacles, SceneMode::Cluttered] {
            let a = scene_gen::generate(&PAPER_CELL, seed, mode).unwrap();
            let b = scene_gen::generate(&PAPER_CELL, seed, mode).unwrap();
            prop_assert_eq!(&a, &b);
            let json = scene_file::to_json(&a).unwrap();
            prop_assert_eq!(&json, &scene_file::to_json(&b).unwrap());
            // and the file reads back bit for bit
            let back = scene_file::parse(&json, "s.json".as_ref(), &PAPER_CELL).unwrap();
            prop_assert_eq!(&back, &a);
        }
    }
}

#[test]
fn the_ten_standard_groups_generate_and_differ() {
    let groups: Vec<Scene> = (1..=STANDARD_GROUP_COUNT)
        .map(|g| standard_group(&PAPER_CELL, g).unwrap())
        .collect();
    for (g, s) in groups.iter().enumerate() {
        assert_cubes_follow_the_paper(&PAPER_CELL, s);
        assert_eq!(
            *s,
            scene_gen::generate(&PAPER_CELL, g as u64 + 1, SceneMode::Paper).unwrap()
        );
    }
    for (i, a) in groups.iter().enumerate() {
        for b in &groups[..i] {
            assert_ne!(a, b);
        }
    }
}

/// FNV-1a, 64 bits.
fn fnv1a(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xCBF2_9CE4_8422_2325, |h, b| {
        (h ^ u64::from(*b)).wrapping_mul(0x0000_0100_0000_01B3)
    })
}

#[test]
fn the_standard_groups_are_pinned() {
    // The standard experiment's scenes are part of its results: a change to
    // the generator that moves them must be deliberate (update these numbers
    // and say so in the commit).
    let s = standard_group(&PAPER_CELL, 1).unwrap();
    let c = &s.cubes[0];
    assert_eq!((c.xy_m, c.yaw_rad), ([0.033280786, 0.49915636], 0.7398494));
    let all: String = (1..=STANDARD_GROUP_COUNT)
        .map(|g| scene_file::to_json(&standard_group(&PAPER_CELL, g).unwrap()).unwrap())
        .collect();
    assert_eq!(
        fnv1a(all.as_bytes()),
        0x17B9_876C_3E7F_0F99,
        "digest of the 10 standard groups' JSON"
    );
}

#[test]
fn the_modes_draw_differently_from_the_same_seed() {
    let p = scene_gen::generate(&PAPER_CELL, 3, SceneMode::Paper).unwrap();
    let r = scene_gen::generate(&PAPER_CELL, 3, SceneMode::RandomObstacles).unwrap();
    assert!(p.cubes.iter().all(|c| r.cubes.iter().all(|d| c.xy_m != d.xy_m)));
    assert!(
        r.obstacles
            .iter()
            .all(|o| p.cubes.iter().all(|c| c.yaw_rad != o.yaw_rad))
    );
}

#[test]
fn a_smaller_calibrated_cell_still_generates_or_says_why() {
    // a cell read from a file may be tighter than the paper's
    let mut cell = PAPER_CELL;
    cell.picking_area = Rect {
        min_xy_m: [-0.12, 0.35],
        max_xy_m: [0.12, 0.50],
    };
    cell.paper_obstacles_xy_m = [[-0.05, 0.425], [0.05, 0.425]];
    let mut generated = 0;
    for seed in 0..20 {
        match scene_gen::generate(&cell, seed, SceneMode::Paper) {
            Ok(s) => {
                assert_cubes_follow_the_paper(&cell, &s);
                generated += 1;
            }
            Err(e) => assert!(matches!(e, GenerateError::Crowded { .. }), "{e}"),
        }
    }
    assert!(generated > 0, "no seed generated in the smaller cell");
    cell.cubes_per_group = 16;
    let e = scene_gen::generate(&cell, 1, SceneMode::Paper).unwrap_err();
    assert!(e.to_string().contains("too crowded for 16 cubes"), "{e}");
}

/// The place-area obstacles of a cluttered scene leave the place target
/// reachable: alone with them, every cube the IK method can plan is placed
/// on the target by a certified path.
#[test]
fn the_place_target_stays_reachable_past_the_place_area_obstacles() {
    twinarm_host::plan_stack::on_plan_stack(place_target_reachable).unwrap();
}

fn place_target_reachable() {
    use twinarm_host::planner::{HOME, IkMethod, Screening, screen};
    use twinarm_host::scene_gen::cluttered::in_place_area;
    use twinarm_host::twin::{Twin, TwinConfig};
    use twinarm_shared::JAKA_ZU3;

    let ik = IkMethod::new(&JAKA_ZU3, &PAPER_CELL).unwrap();
    let mut placed = 0;
    for seed in 1..=6 {
        let s = scene_gen::generate(&PAPER_CELL, seed, SceneMode::Cluttered).unwrap();
        for c in &s.cubes {
            let mut alone = Scene::default();
            alone.cubes.push(*c).unwrap();
            for o in s.obstacles.iter().filter(|o| in_place_area(&PAPER_CELL, o)) {
                alone.obstacles.push(*o).unwrap();
            }
            let Ok(planned) = ik.plan(&alone, c.id, &HOME) else {
                continue; // out of reach, as in any scene
            };
            let twin = Twin::new(&JAKA_ZU3, &PAPER_CELL, &alone, TwinConfig::default()).unwrap();
            match screen(&twin, &planned).unwrap() {
                Screening::Clear { placed: at, .. } => {
                    let [tx, ty] = PAPER_CELL.place_xy_m;
                    assert!(
                        (at.xy_m[0] - tx).hypot(at.xy_m[1] - ty) < 0.005,
                        "seed {seed} cube {}",
                        c.id
                    );
                    placed += 1;
                }
                hit => panic!("seed {seed} cube {}: {hit:?}", c.id),
            }
        }
    }
    assert!(placed >= 30, "{placed} placed");
}
