//! Modbus RTU frames both ways: the client's reply reader over an arbitrary
//! byte source (never more than a frame) and its decoder against each kind
//! of request; the emulator's request buffer fed arbitrary bytes with
//! silences between pieces (never more than its bound) and its decoder.
#![no_main]

use core::time::Duration;
use std::io;

use libfuzzer_sys::fuzz_target;
use twinarm_host::gripper::frame::{self, MAX_FRAME_LEN, Request};
use twinarm_host::gripper::reply_reader::read_response;
use twinarm_host::gripper::request_buffer::{Incoming, MAX_BUFFERED_LEN, RequestBuffer};

fuzz_target!(|data: &[u8]| {
    let Some((&cut, bytes)) = data.split_first() else {
        return;
    };
    let mut at = 0;
    let mut timed_out = false;
    let got = read_response(Duration::from_millis(20), |buf, _| {
        // a read that times out once in a while (cut's bit 6), then the
        // bytes; an exhausted source is a closed port (a timeout there would
        // spin until the deadline: the unit tests cover that path)
        if cut & 0x40 != 0 && !timed_out {
            timed_out = true;
            return Err(io::ErrorKind::TimedOut.into());
        }
        timed_out = false;
        if at == bytes.len() {
            return Err(io::ErrorKind::BrokenPipe.into());
        }
        let n = buf.len().min(bytes.len() - at).min(usize::from(cut % 8) + 1);
        buf[..n].copy_from_slice(&bytes[at..at + n]);
        at += n;
        Ok(n)
    });
    if let Ok(Some(frame)) = got {
        assert!(frame.len() <= MAX_FRAME_LEN);
        for request in [
            Request::ReadHolding {
                address: 0x100,
                count: 2,
            },
            Request::WriteSingle {
                address: 0x103,
                value: 1,
            },
            Request::WriteMultiple {
                address: 0x102,
                values: frame::Words::from_slice(&[0, 9000]).unwrap_or_default(),
            },
        ] {
            let _ = frame::decode_response(&frame, bytes.first().copied().unwrap_or(9), &request);
        }
    }

    let mut buffer = RequestBuffer::default();
    let mut out = Vec::new();
    for (i, piece) in bytes.chunks(usize::from(cut).max(1)).enumerate() {
        buffer.push(piece, &mut out);
        assert!(buffer.len() <= MAX_BUFFERED_LEN);
        if cut & 0x80 != 0 && i % 3 == 2 {
            buffer.silence(&mut out);
        }
        for item in out.drain(..) {
            if let Incoming::Request(f) = item {
                assert!(f.len() <= MAX_BUFFERED_LEN);
                let _ = frame::decode_request(&f);
            }
        }
    }
    let _ = frame::decode_request(bytes);
});
