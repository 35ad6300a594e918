//! Reading one Modbus response frame off a byte source within a total
//! deadline, never more than a frame's bound: a length byte that announces a
//! frame longer than [`MAX_FRAME_LEN`] ends the read, and the decoder names it.

use core::time::Duration;
use std::io;
use std::time::Instant;

use super::frame::{MAX_FRAME_LEN, response_len};

/// Reads one response frame: `read(buf, left)` reads into `buf` waiting at
/// most `left` (a timeout is `TimedOut` or `WouldBlock`). The whole call ends
/// within `timeout`: `Ok(None)` when nothing came, else the bytes read (a
/// whole frame, or what came of one; [`decode_response`](super::frame::decode_response)
/// refuses a partial one by name).
pub fn read_response(
    timeout: Duration,
    mut read: impl FnMut(&mut [u8], Duration) -> io::Result<usize>,
) -> io::Result<Option<Vec<u8>>> {
    let deadline = Instant::now() + timeout;
    let mut buf = Vec::with_capacity(MAX_FRAME_LEN);
    let mut chunk = [0u8; MAX_FRAME_LEN];
    loop {
        let need = match response_len(&buf) {
            // a byte count announcing more than a frame holds: no such frame
            Ok(Some(n)) if n > MAX_FRAME_LEN => return Ok(Some(buf)),
            Ok(Some(n)) => n,
            Ok(None) => 3,
            // an unknown function byte: return what we have, the decoder names it
            Err(_) => return Ok(Some(buf)),
        };
        if buf.len() >= need {
            buf.truncate(need);
            return Ok(Some(buf));
        }
        let left = deadline.saturating_duration_since(Instant::now());
        if left.is_zero() {
            return Ok(if buf.is_empty() { None } else { Some(buf) });
        }
        match read(&mut chunk[..need - buf.len()], left) {
            Ok(n) => buf.extend_from_slice(&chunk[..n.min(need - buf.len())]),
            Err(e) if matches!(e.kind(), io::ErrorKind::TimedOut | io::ErrorKind::WouldBlock) => {}
            Err(e) if e.kind() == io::ErrorKind::Interrupted => {}
            Err(e) => return Err(e),
        }
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]

    use super::*;
    use crate::gripper::frame::{FrameError, Request, decode_response};

    fn from_bytes(bytes: &[u8]) -> impl FnMut(&mut [u8], Duration) -> io::Result<usize> + '_ {
        let mut at = 0;
        move |buf, _| {
            if at == bytes.len() {
                return Err(io::ErrorKind::TimedOut.into());
            }
            let n = buf.len().min(bytes.len() - at);
            buf[..n].copy_from_slice(&bytes[at..at + n]);
            at += n;
            Ok(n)
        }
    }

    #[test]
    fn a_byte_count_of_0xff_is_refused_not_sliced_past_the_buffer() {
        let mut noise = vec![0x09, 0x03, 0xFF];
        noise.extend(core::iter::repeat_n(0xAA, 300));
        let got = read_response(Duration::from_millis(50), from_bytes(&noise))
            .unwrap()
            .unwrap();
        assert!(got.len() <= MAX_FRAME_LEN, "{}", got.len());
        let request = Request::ReadHolding { address: 0, count: 1 };
        let e = decode_response(&got, 0x09, &request).unwrap_err();
        assert!(
            matches!(e, FrameError::Truncated { .. } | FrameError::BadCrc { .. }),
            "{e:?}"
        );
    }

    #[test]
    fn a_trickle_ends_at_the_deadline() {
        let start = Instant::now();
        let got = read_response(Duration::from_millis(100), |buf, _| {
            std::thread::sleep(Duration::from_millis(10));
            buf[0] = 0x09;
            Ok(1)
        })
        .unwrap();
        assert!(start.elapsed() < Duration::from_millis(400), "{:?}", start.elapsed());
        assert!(got.is_some());
    }

    #[test]
    fn silence_is_none() {
        assert_eq!(read_response(Duration::from_millis(20), from_bytes(&[])).unwrap(), None);
    }
}
