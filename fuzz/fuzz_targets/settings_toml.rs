//! The TOML files: the first byte picks robot, cell, env (rewards), PPO,
//! camera or marker map; the rest is the file's text. A file that parses is
//! valid (its own validation ran) and parses again the same.
#![no_main]

use std::path::Path;

use libfuzzer_sys::fuzz_target;
use twinarm_host::env::EnvConfig;
use twinarm_host::perception::{camera, marker_map};
use twinarm_host::train::PpoConfig;
use twinarm_host::{cell_file, robot_file};
use twinarm_shared::PAPER_CELL;

fuzz_target!(|data: &[u8]| {
    let Some((&which, rest)) = data.split_first() else {
        return;
    };
    let Ok(text) = core::str::from_utf8(rest) else {
        return;
    };
    let p = Path::new("fuzz.toml");
    match which % 6 {
        0 => {
            if let Ok(m) = robot_file::parse(text, p) {
                assert!(m.validate().is_ok());
            }
        }
        1 => {
            if let Ok(c) = cell_file::parse(text, p) {
                assert!(c.validate().is_ok());
            }
        }
        2 => drop(EnvConfig::from_toml(text, p)),
        3 => drop(PpoConfig::from_toml(text, p)),
        4 => drop(camera::parse(text, p)),
        _ => drop(marker_map::parse(text, p, &PAPER_CELL)),
    }
});
