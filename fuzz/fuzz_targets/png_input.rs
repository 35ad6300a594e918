//! Camera images (PNG bytes) for a 1280x720 camera: the size comes from the
//! header before decoding, so no input decodes to more than the camera's pixels.
#![no_main]

use std::path::Path;

use libfuzzer_sys::fuzz_target;
use twinarm_host::perception::image_input::decode_gray_sized;

fuzz_target!(|data: &[u8]| {
    if let Ok(g) = decode_gray_sized(data, Path::new("fuzz.png"), (1280, 720), "fuzz") {
        assert_eq!(g.dimensions(), (1280, 720));
    }
});
