//! The gripper emulator's serving thread (real-time where its starter asks)
//! allocates nothing per request: a client on this thread sends requests
//! encoded beforehand and reads the replies into a fixed buffer, so every
//! allocation counted while they run is the serving thread's (a counting
//! global allocator; a test binary of its own, so no other test runs beside it).
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, missing_docs)]

mod alloc_common;

use core::sync::atomic::Ordering;
use core::time::Duration;
use std::io::{Read, Write};

use alloc_common::{ALLOCATIONS, COUNTING};
use twinarm_host::gripper::frame::{FrameBytes, Request, Words};
use twinarm_host::gripper::{CTEK_MAP, SimGripper};
use twinarm_shared::PAPER_CELL;

/// A request frame for the CTEK map's slave and the length of its reply.
fn frame(r: &Request) -> (FrameBytes, usize) {
    let reply_len = match r {
        Request::ReadHolding { count, .. } => 5 + 2 * usize::from(*count),
        Request::WriteSingle { .. } | Request::WriteMultiple { .. } => 8,
    };
    (r.encode(CTEK_MAP.slave).unwrap(), reply_len)
}

/// Sends `f` and reads its reply of `len` bytes into `buf`.
fn ask(port: &mut serialport::TTYPort, f: &[u8], len: usize, buf: &mut [u8; 256]) {
    port.write_all(f).unwrap();
    let mut got = 0;
    while got < len {
        match port.read(&mut buf[got..len]) {
            Ok(n) => got += n,
            Err(e) => panic!("no reply ({got} of {len} bytes): {e}"),
        }
    }
    // no exception: the function code has no 0x80 bit
    assert_eq!(buf[1] & 0x80, 0, "{:?}", &buf[..len]);
}

#[test]
fn the_serving_thread_allocates_nothing_per_request() {
    let sim = SimGripper::spawn(CTEK_MAP, PAPER_CELL.gripper.max_opening_m).unwrap();
    sim.set_cube_width_m(Some(PAPER_CELL.cube_size_m[0]));
    let mut port = serialport::new(sim.client_path(), 115_200)
        .timeout(Duration::from_secs(2))
        .open_native()
        .unwrap();
    let m = CTEK_MAP;
    let init = frame(&Request::WriteSingle {
        address: m.init.address,
        value: 1,
    });
    let status = frame(&Request::ReadHolding {
        address: m.position_feedback.address,
        count: 1,
    });
    let state = frame(&Request::ReadHolding {
        address: m.grip_state.address,
        count: 1,
    });
    let target = |units: u32| {
        let mut values = Words::new();
        values.push((units >> 16) as u16).unwrap();
        values.push((units & 0xFFFF) as u16).unwrap();
        frame(&Request::WriteMultiple {
            address: m.target_position.address,
            values,
        })
    };
    let (close, open) = (target(m.closed_units), target(0));
    let trigger = frame(&Request::WriteSingle {
        address: m.trigger.address,
        value: 1,
    });
    let mut buf = [0u8; 256];
    // warm up: the first requests of each kind, outside the count
    ask(&mut port, &init.0, init.1, &mut buf);
    std::thread::sleep(Duration::from_millis(600));
    for f in [&status, &state, &close, &trigger, &status, &open, &trigger, &state] {
        ask(&mut port, &f.0, f.1, &mut buf);
    }
    COUNTING.store(true, Ordering::SeqCst);
    for k in 0..100 {
        let motion = if k % 2 == 0 { &close } else { &open };
        for f in [motion, &trigger, &status, &state, &status] {
            ask(&mut port, &f.0, f.1, &mut buf);
        }
    }
    COUNTING.store(false, Ordering::SeqCst);
    assert_eq!(ALLOCATIONS.load(Ordering::SeqCst), 0, "allocations over 500 requests");
}
