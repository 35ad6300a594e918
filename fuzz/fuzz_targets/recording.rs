//! Recordings (`replay`'s input, one JSON object or lines): a file that loads passes its own check.
#![no_main]

use std::path::Path;

use libfuzzer_sys::fuzz_target;
use twinarm_host::record::Recording;

fuzz_target!(|data: &[u8]| {
    if let Ok(r) = Recording::from_json(data, Path::new("fuzz.json")) {
        assert!(r.check().is_ok());
    }
});
