//! `twinarm render` and `twinarm perceive` end to end: a scene rendered by a
//! half-resolution copy of the front camera and perceived back; bad images,
//! bad camera files and bad options refused with exit code 2.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::path::{Path, PathBuf};
use std::process::Command;

use crate::cli_common::twinarm;

fn dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("twinarm-perception-cli-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// The front camera at 640x360 (intrinsics halved).
fn half_camera(d: &Path) -> PathBuf {
    let text =
        std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("../assets/cameras/front.toml")).unwrap();
    let text = text
        .replace("width_px = 1280", "width_px = 640")
        .replace("height_px = 720", "height_px = 360")
        .replace("fx_px = 920.7", "fx_px = 460.35")
        .replace("fy_px = 920.8", "fy_px = 460.4")
        .replace("cx_px = 635.6", "cx_px = 317.8")
        .replace("cy_px = 373.1", "cy_px = 186.55");
    let p = d.join("half.toml");
    std::fs::write(&p, text).unwrap();
    p
}

const SCENE: &str = r#"{
  "cubes": [
    {"id": 0, "xy_m": [-0.2, 0.53], "yaw_rad": 0.3},
    {"id": 1, "xy_m": [-0.12, 0.54], "yaw_rad": -0.4}
  ],
  "obstacles": [
    {"xy_m": [-0.1, 0.45], "yaw_rad": 0.0},
    {"xy_m": [0.1, 0.45], "yaw_rad": 0.1}
  ]
}"#;

/// Runs `twinarm render` and returns (exit code, stdout bytes, stderr).
fn render(args: &[&str]) -> (i32, Vec<u8>, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_twinarm"))
        .arg("render")
        .args(args)
        .output()
        .unwrap();
    (
        out.status.code().unwrap(),
        out.stdout,
        String::from_utf8(out.stderr).unwrap(),
    )
}

#[test]
fn a_rendered_scene_is_perceived_back_within_two_millimetres() {
    let d = dir("roundtrip");
    let cam = half_camera(&d);
    let scene = d.join("s.json");
    std::fs::write(&scene, SCENE).unwrap();
    let (code, png, err) = render(&["--scene", scene.to_str().unwrap(), "--camera", cam.to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
    assert!(png.starts_with(b"\x89PNG\r\n\x1a\n"));
    let image = d.join("f.png");
    std::fs::write(&image, &png).unwrap();
    let run = twinarm(&[
        "perceive",
        "--image",
        image.to_str().unwrap(),
        "--camera",
        cam.to_str().unwrap(),
    ]);
    assert_eq!(run.code, 0, "{}", run.stderr);
    let got = run.json();
    let cubes = got["cubes"].as_array().unwrap();
    assert_eq!(cubes.len(), 2, "{}", run.stdout);
    for (c, want) in cubes.iter().zip([[-0.2, 0.53], [-0.12, 0.54]]) {
        let xy = c["xy_m"].as_array().unwrap();
        let e = ((xy[0].as_f64().unwrap() - want[0]).powi(2) + (xy[1].as_f64().unwrap() - want[1]).powi(2)).sqrt();
        assert!(e < 2e-3, "{c} vs {want:?}");
    }
    assert_eq!(got["obstacles"].as_array().unwrap().len(), 2);
    // the map's other cubes are reported missing, not guessed
    assert!(
        run.stderr.contains("missing: cube 2 (marker 2) not seen"),
        "{}",
        run.stderr
    );
    // the perceived scene is a scene file the other commands take
    let perceived = d.join("p.json");
    std::fs::write(&perceived, &run.stdout).unwrap();
    let check = twinarm(&["scene", "check", perceived.to_str().unwrap()]);
    assert_eq!(check.code, 0, "{}", check.stderr);
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn bad_images_are_refused_with_exit_code_2() {
    let d = dir("bad-images");
    let empty = d.join("empty.png");
    std::fs::write(&empty, b"").unwrap();
    twinarm(&["perceive", "--image", empty.to_str().unwrap()]).assert_bad_input(&["empty.png", "the file is empty"]);
    let text = d.join("notes.png");
    std::fs::write(&text, "not a picture").unwrap();
    twinarm(&["perceive", "--image", text.to_str().unwrap()]).assert_bad_input(&["notes.png", "not a PNG image"]);
    twinarm(&["perceive", "--image", d.join("none.png").to_str().unwrap()])
        .assert_bad_input(&["none.png", "cannot read it"]);
    // a 640x360 image given to the 1280x720 front camera
    let cam = half_camera(&d);
    let scene = d.join("s.json");
    std::fs::write(&scene, SCENE).unwrap();
    let (code, png, err) = render(&[
        "--scene",
        scene.to_str().unwrap(),
        "--camera",
        cam.to_str().unwrap(),
        "--gray",
        "--noise",
        "0",
    ]);
    assert_eq!(code, 0, "{err}");
    let small = d.join("small.png");
    std::fs::write(&small, png).unwrap();
    twinarm(&["perceive", "--image", small.to_str().unwrap(), "--camera", "front"])
        .assert_bad_input(&["small.png", "640x360 pixels, but camera front is 1280x720"]);
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn bad_render_options_camera_files_and_scenes_are_refused() {
    let d = dir("bad-render");
    let scene = d.join("s.json");
    std::fs::write(&scene, SCENE).unwrap();
    let s = scene.to_str().unwrap();
    let (code, out, err) = render(&["--scene", s, "--noise=-1"]);
    assert_eq!((code, out.len()), (2, 0));
    assert!(err.contains("--noise: -1 is not in 0..=100"), "{err}");
    let (code, _, err) = render(&["--scene", d.join("none.json").to_str().unwrap()]);
    assert_eq!(code, 2);
    assert!(err.contains("none.json: cannot read it"), "{err}");
    let bad_cam = d.join("bad.toml");
    std::fs::write(&bad_cam, "name = \"x\"\n").unwrap();
    let (code, _, err) = render(&["--scene", s, "--camera", bad_cam.to_str().unwrap()]);
    assert_eq!(code, 2);
    assert!(
        err.contains("camera file") && err.contains("bad.toml") && err.contains("missing field"),
        "{err}"
    );
    twinarm(&[
        "perceive",
        "--image",
        s,
        "--markers",
        d.join("m.toml").to_str().unwrap(),
    ])
    .assert_bad_input(&["marker map", "m.toml", "cannot read it"]);
    let _ = std::fs::remove_dir_all(&d);
}
