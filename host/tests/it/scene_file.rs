//! Scene files through the public API: every finite f32 survives the JSON
//! format bit for bit, and damaged files are refused with an error, never a
//! panic.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::path::Path;

use proptest::prelude::*;
use twinarm_host::scene_file::{self, SceneFileError};
use twinarm_host::scene_gen::{self, SceneMode};
use twinarm_shared::{Cube, Obstacle, PAPER_CELL, Scene};

proptest! {
    #![proptest_config(ProptestConfig::with_cases(2000))]

    #[test]
    fn every_finite_f32_survives_the_json_bit_for_bit(bits in any::<u32>()) {
        let x = f32::from_bits(bits);
        prop_assume!(x.is_finite());
        let mut s = Scene::default();
        s.cubes.push(Cube { id: 0, xy_m: [x, -x], yaw_rad: x }).unwrap();
        s.obstacles.push(Obstacle::at([x, x], -x)).unwrap();
        let back: Scene = serde_json::from_str(&scene_file::to_json(&s).unwrap()).unwrap();
        prop_assert_eq!(back.cubes[0].xy_m[0].to_bits(), x.to_bits());
        prop_assert_eq!(back.cubes[0].xy_m[1].to_bits(), (-x).to_bits());
        prop_assert_eq!(back.obstacles[0].yaw_rad.to_bits(), (-x).to_bits());
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(500))]

    #[test]
    fn a_damaged_file_is_refused_with_a_one_line_error_naming_it(
        seed in 0u64..50,
        cut in any::<prop::sample::Index>(),
        byte in any::<u8>(),
        truncate in any::<bool>(),
    ) {
        let scene = scene_gen::generate(&PAPER_CELL, seed, SceneMode::RandomObstacles).unwrap();
        let mut bytes = scene_file::to_json(&scene).unwrap().into_bytes();
        let at = cut.index(bytes.len());
        if truncate {
            bytes.truncate(at);
        } else {
            bytes[at] = byte;
        }
        // not always UTF-8 any more: the file is read as text, so take the valid prefix
        let text = match core::str::from_utf8(&bytes) {
            Ok(t) => t.to_owned(),
            Err(e) => String::from_utf8_lossy(&bytes[..e.valid_up_to()]).into_owned(),
        };
        match scene_file::parse(&text, Path::new("damaged.json"), &PAPER_CELL) {
            Ok(s) => prop_assert_eq!(s.validate(&PAPER_CELL), Ok(())),
            Err(e) => {
                let m = e.to_string();
                prop_assert!(m.starts_with("scene file damaged.json"), "{}", m);
                prop_assert!(!m.contains('\n'), "{}", m);
                prop_assert!(
                    matches!(e, SceneFileError::Parse { .. } | SceneFileError::Invalid { .. }),
                    "{:?}",
                    e
                );
            }
        }
    }
}

#[test]
fn save_then_load_gives_the_scene_back_for_every_standard_group() {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("scene_file_groups");
    std::fs::create_dir_all(&dir).unwrap();
    for g in 1..=scene_gen::STANDARD_GROUP_COUNT {
        let s = scene_gen::standard_group(&PAPER_CELL, g).unwrap();
        let path = dir.join(format!("group-{g}.json"));
        scene_file::save(&path, &s, &PAPER_CELL).unwrap();
        assert_eq!(scene_file::load(&path, &PAPER_CELL).unwrap(), s);
        // saving over an existing file replaces it
        scene_file::save(&path, &s, &PAPER_CELL).unwrap();
    }
    let names: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(names.len(), 10, "no temporaries left: {names:?}");
}
