//! Scene files (JSON) against the paper cell.
#![no_main]

use std::path::Path;

use libfuzzer_sys::fuzz_target;
use twinarm_shared::PAPER_CELL;

fuzz_target!(|data: &[u8]| {
    if let Ok(text) = core::str::from_utf8(data) {
        let _ = twinarm_host::scene_file::parse(text, Path::new("fuzz.json"), &PAPER_CELL);
    }
});
