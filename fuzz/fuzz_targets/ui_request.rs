//! The UI's WebSocket request decoding (one text message).
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(text) = core::str::from_utf8(data) {
        let p = twinarm_host::ui::api::parse(text);
        if let Ok(r) = &p.request {
            let _ = r.name();
        }
    }
});
