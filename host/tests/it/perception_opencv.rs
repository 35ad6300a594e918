//! An independent check of the dictionaries against OpenCV itself: Python's
//! `cv2` (opencv-python-headless) draws ids 0..50 of every supported
//! dictionary, and the detector must read each with its id. Skipped, with a
//! note, where `python3` or `cv2` is absent (CI installs
//! opencv-python-headless to run it).
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::process::Command;

use image::{GrayImage, Luma, imageops};
use twinarm_host::perception::detect::{DetectorParams, detect};
use twinarm_host::perception::dictionary::{Dictionary, DictionaryName};

const SCRIPT: &str = r#"
import sys, cv2
out = sys.argv[1]
a = cv2.aruco
names = {"DICT_4X4_50": a.DICT_4X4_50, "DICT_5X5_50": a.DICT_5X5_50,
         "DICT_6X6_50": a.DICT_6X6_50, "DICT_ARUCO_ORIGINAL": a.DICT_ARUCO_ORIGINAL}
for name, code in names.items():
    d = a.getPredefinedDictionary(code)
    for i in range(50):
        if hasattr(a, "generateImageMarker"):
            img = a.generateImageMarker(d, i, 96)
        else:
            img = a.drawMarker(d, i, 96)
        cv2.imwrite(f"{out}/{name}_{i}.png", img)
print("ok")
"#;

#[test]
fn markers_drawn_by_opencv_decode_with_their_ids() {
    let dir = std::env::temp_dir().join(format!("twinarm-opencv-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let run = Command::new("python3").arg("-c").arg(SCRIPT).arg(&dir).output();
    let ok = run.as_ref().is_ok_and(|o| o.status.success());
    if !ok {
        eprintln!("skipped: python3 with cv2 (opencv-python-headless) is not available");
        let _ = std::fs::remove_dir_all(&dir);
        return;
    }
    for (name, dict) in [
        ("DICT_4X4_50", DictionaryName::Dict4x4_50),
        ("DICT_5X5_50", DictionaryName::Dict5x5_50),
        ("DICT_6X6_50", DictionaryName::Dict6x6_50),
        ("DICT_ARUCO_ORIGINAL", DictionaryName::ArucoOriginal),
    ] {
        let d = Dictionary::predefined(dict);
        for id in 0u16..50 {
            let marker = image::open(dir.join(format!("{name}_{id}.png"))).unwrap().to_luma8();
            let mut page = GrayImage::from_pixel(marker.width() + 48, marker.height() + 48, Luma([255]));
            imageops::overlay(&mut page, &marker, 24, 24);
            let found = detect(&page, &d, &DetectorParams::default(), None);
            assert_eq!(
                found.iter().map(|m| m.id).collect::<Vec<_>>(),
                vec![id],
                "{name} id {id}"
            );
            assert_eq!(
                found[0].corrected_bits, 0,
                "{name} id {id}: OpenCV's bits differ from ours"
            );
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
}
