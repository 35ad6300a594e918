//! The emulator's side of the bus: bytes in, request frames out, in bounded
//! memory. A frame with a function the map does not serve has no known
//! length, so it ends at the next silence; bytes past the longest frame
//! Modbus allows are dropped until then (no frame is that long).

use super::crc::crc16_modbus;
use super::frame::{FrameError, MAX_FRAME_LEN, request_len};

/// The most bytes the buffer ever holds: the longest 0x10 request (9 + 255).
pub const MAX_BUFFERED_LEN: usize = 9 + 255;

/// A request frame as the buffer holds it (in place: nothing allocates).
pub type RequestBytes = heapless::Vec<u8, MAX_BUFFERED_LEN>;

/// What the bus delivered.
#[derive(Clone, Debug, PartialEq, Eq)]
#[allow(clippy::large_enum_variant, reason = "held in place: a frame never allocates")]
pub enum Incoming {
    /// A whole request frame of a served function (CRC not yet checked).
    Request(RequestBytes),
    /// A frame with a good CRC and a function not served, ended by silence.
    Unsupported {
        /// Its slave address.
        slave: u8,
        /// Its function code.
        function: u8,
    },
}

/// Collects request frames from a byte stream.
#[derive(Debug, Default)]
pub struct RequestBuffer {
    buf: RequestBytes,
    /// The frame in progress outgrew every frame: drop bytes until silence.
    discarding: bool,
}

impl RequestBuffer {
    /// Bytes held now (at most [`MAX_BUFFERED_LEN`]).
    #[allow(clippy::len_without_is_empty)]
    pub fn len(&self) -> usize {
        self.buf.len()
    }

    /// True when no frame is in progress (nothing held, nothing being dropped).
    pub fn is_idle(&self) -> bool {
        self.buf.is_empty() && !self.discarding
    }

    /// Takes `bytes`; every request frame they complete goes to `out`.
    pub fn push(&mut self, bytes: &[u8], out: &mut Vec<Incoming>) {
        for &b in bytes {
            if self.discarding {
                continue;
            }
            if self.buf.push(b).is_err() {
                // longer than any request: never with the lengths below
                self.buf.clear();
                self.discarding = true;
                continue;
            }
            match request_len(&self.buf) {
                Ok(Some(len)) if self.buf.len() >= len => {
                    out.push(Incoming::Request(core::mem::take(&mut self.buf)));
                }
                Ok(_) => {}
                Err(FrameError::UnsupportedFunction { .. }) => {
                    if self.buf.len() > MAX_FRAME_LEN {
                        self.buf.clear();
                        self.discarding = true;
                    }
                }
                Err(_) => self.buf.clear(),
            }
        }
    }

    /// The line went quiet (Modbus's 3.5 character times): a frame in progress
    /// ends here; an unsupported function's frame with a good CRC goes to `out`.
    pub fn silence(&mut self, out: &mut Vec<Incoming>) {
        if let Err(FrameError::UnsupportedFunction { function }) = request_len(&self.buf)
            && self.buf.len() >= 4
            && crc16_modbus(&self.buf) == 0
        {
            out.push(Incoming::Unsupported {
                slave: self.buf[0],
                function,
            });
        }
        self.buf.clear();
        self.discarding = false;
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]

    use super::*;
    use crate::gripper::frame::Request;

    #[test]
    fn a_continuous_stream_after_an_unsupported_function_stays_bounded() {
        let mut b = RequestBuffer::default();
        let mut out = Vec::new();
        b.push(&[0x09, 0x2B], &mut out);
        for _ in 0..10_000 {
            b.push(&[0x55; 64], &mut out);
            assert!(b.len() <= MAX_BUFFERED_LEN, "{}", b.len());
        }
        assert!(out.is_empty());
        b.silence(&mut out);
        assert!(b.is_idle() && out.is_empty());
        // after the silence a good frame is served again
        let f = Request::ReadHolding {
            address: 0x100,
            count: 1,
        }
        .encode(0x09)
        .unwrap();
        b.push(&f, &mut out);
        assert_eq!(out, vec![Incoming::Request(RequestBytes::from_slice(&f).unwrap())]);
    }

    #[test]
    fn back_to_back_frames_split_and_an_unsupported_one_is_answered_at_silence() {
        let mut b = RequestBuffer::default();
        let mut out = Vec::new();
        let f = Request::WriteSingle {
            address: 0x103,
            value: 1,
        }
        .encode(0x09)
        .unwrap();
        let mut bytes = f.to_vec();
        bytes.extend_from_slice(&f);
        b.push(&bytes, &mut out);
        let f = RequestBytes::from_slice(&f).unwrap();
        assert_eq!(out, vec![Incoming::Request(f.clone()), Incoming::Request(f)]);
        out.clear();
        let mut odd = vec![0x09, 0x2B, 0x0E, 0x01];
        let crc = crc16_modbus(&odd);
        odd.extend_from_slice(&crc.to_le_bytes());
        b.push(&odd, &mut out);
        assert!(out.is_empty());
        b.silence(&mut out);
        assert_eq!(
            out,
            vec![Incoming::Unsupported {
                slave: 0x09,
                function: 0x2B
            }]
        );
    }
}
