//! The JAKA client's read loop on an arbitrary byte stream: the splitter fed
//! in arbitrary chunks keeps its bound, and the object reader over the whole
//! stream ends (a byte slice closes at its end) with each object decoded as a
//! reply and a status.
#![no_main]

use core::time::Duration;
use std::time::Instant;

use libfuzzer_sys::fuzz_target;
use twinarm_host::jaka::RobotStatus;
use twinarm_host::jaka::protocol::Reply;
use twinarm_host::jaka::splitter::{JsonSplitter, ObjectReader};

const MAX: usize = 512;

fuzz_target!(|data: &[u8]| {
    let Some((&cut, stream)) = data.split_first() else {
        return;
    };
    let mut s = JsonSplitter::new(MAX);
    for piece in stream.chunks(usize::from(cut).max(1)) {
        s.push(piece, |r| {
            if let Ok(obj) = r {
                assert!(obj.len() <= MAX);
            }
        });
        assert!(s.pending_len() <= MAX);
    }
    let mut r = ObjectReader::new(MAX);
    let mut src = stream;
    let deadline = Instant::now() + Duration::from_secs(5);
    for _ in 0..=stream.len() {
        match r.next_object(&mut src, deadline) {
            Ok(obj) => {
                let _ = Reply::from_json(&obj);
                let _ = RobotStatus::from_json(&obj);
            }
            Err(twinarm_host::jaka::splitter::ReadError::Split(_)) => {}
            Err(_) => break,
        }
    }
});
