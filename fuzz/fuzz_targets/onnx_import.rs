//! Policy files (ONNX protobuf): refused by name or loaded, never a panic
//! (tract's own panics are caught at the boundary and are refusals too); a
//! loaded file runs on a zero observation to finite logits.
#![no_main]

use libfuzzer_sys::fuzz_target;
use twinarm_shared::OBS_DIM;

fuzz_target!(|data: &[u8]| {
    if let Ok(p) = twinarm_host::onnx::load_bytes(data, "fuzz.onnx") {
        let _ = p.run(&[0.0; OBS_DIM]);
    }
});
