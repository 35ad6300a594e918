//! A `ui --record` session of 250 plans written two ways: the whole
//! recording saved after every plan (what the page did before it appended)
//! and one line appended per plan ([`Journal`]). Prints, per 50 plans, the
//! time spent writing and the bytes written, for each.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, missing_docs)]

use std::time::Instant;

use twinarm_host::experiment::MethodName;
use twinarm_host::planner::{HOME, IkMethod, screen};
use twinarm_host::record::{Journal, Recorder, TaskMetrics};
use twinarm_host::scene_gen::{self, SceneMode};
use twinarm_host::twin::{Twin, TwinConfig};
use twinarm_shared::{JAKA_ZU3, PAPER_CELL};

const PLANS: usize = 250;
const BLOCK: usize = 50;

fn main() {
    let scene = scene_gen::generate(&PAPER_CELL, 1, SceneMode::Paper).unwrap();
    let ik = IkMethod::new(&JAKA_ZU3, &PAPER_CELL).unwrap();
    let cube = scene.cubes[0].id;
    let planned = ik.plan(&scene, cube, &HOME).unwrap();
    let twin = Twin::new(&JAKA_ZU3, &PAPER_CELL, &scene, TwinConfig::default()).unwrap();
    let screened = screen(&twin, &planned).unwrap();
    let dir = std::env::temp_dir().join(format!("twinarm-bench-recording-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    for way in ["whole_save", "append_line"] {
        let path = dir.join(format!("{way}.recording.json"));
        let mut rec = Recorder::new("ui", &JAKA_ZU3, &PAPER_CELL).unwrap();
        let mut journal = Journal::new(&path);
        let (mut spent_s, mut bytes) = (0.0_f64, 0_u64);
        for k in 1..=PLANS {
            let s = rec.add_scene(None, &scene);
            let screening = rec.screening(&screened);
            rec.add_task(
                s,
                None,
                MethodName::Ik,
                cube,
                Some(&planned),
                screening,
                TaskMetrics::default(),
            );
            let t0 = Instant::now();
            if way == "whole_save" {
                rec.save(&path).unwrap();
                bytes += std::fs::metadata(&path).unwrap().len();
            } else {
                let before = journal.bytes_written();
                journal.append_new(rec.recording()).unwrap();
                bytes += journal.bytes_written() - before;
            }
            spent_s += t0.elapsed().as_secs_f64();
            if k % BLOCK == 0 {
                println!(
                    "{{\"way\": \"{way}\", \"plans\": \"{}-{k}\", \"write_s\": {spent_s:.3}, \"bytes_written\": {bytes}, \"file_bytes\": {}}}",
                    k - BLOCK + 1,
                    std::fs::metadata(&path).unwrap().len()
                );
                (spent_s, bytes) = (0.0, 0);
            }
        }
    }
    std::fs::remove_dir_all(&dir).unwrap();
}
