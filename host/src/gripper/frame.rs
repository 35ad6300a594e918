//! Modbus RTU frames for the three function codes the gripper uses: 0x03 read
//! holding registers, 0x06 write single register, 0x10 write multiple
//! registers, and exception responses. A frame is `slave, function, data...,
//! crc_lo, crc_hi` (CRC-16/MODBUS over everything before it); words are big
//! endian. Decoding checks the CRC first, then the slave, the function, the
//! length and, for writes, the echo of the request.

use super::crc::{append_crc, crc16_modbus};

/// Function code: read holding registers.
pub const READ_HOLDING: u8 = 0x03;
/// Function code: write single register.
pub const WRITE_SINGLE: u8 = 0x06;
/// Function code: write multiple registers.
pub const WRITE_MULTIPLE: u8 = 0x10;
/// Bit set in the function code of an exception response.
pub const EXCEPTION_BIT: u8 = 0x80;
/// Largest RTU frame, bytes (Modbus serial line specification).
pub const MAX_FRAME_LEN: usize = 256;
/// Most registers one 0x03 request may read.
pub const MAX_READ_WORDS: u16 = 125;
/// Most registers one 0x10 request may write.
pub const MAX_WRITE_WORDS: u16 = 123;

/// Register values of one request or response (at most [`MAX_READ_WORDS`]):
/// held in place, so no frame allocates.
pub type Words = heapless::Vec<u16, { MAX_READ_WORDS as usize }>;

/// One encoded RTU frame (at most [`MAX_FRAME_LEN`] bytes), held in place.
pub type FrameBytes = heapless::Vec<u8, MAX_FRAME_LEN>;

/// A request from the client (master) to the gripper (slave).
#[derive(Clone, Debug, PartialEq, Eq)]
#[allow(clippy::large_enum_variant, reason = "held in place: a request never allocates")]
pub enum Request {
    /// 0x03: read `count` registers from `address`.
    ReadHolding {
        /// First register.
        address: u16,
        /// Number of registers, 1 to [`MAX_READ_WORDS`].
        count: u16,
    },
    /// 0x06: write `value` to `address`.
    WriteSingle {
        /// The register.
        address: u16,
        /// Its new value.
        value: u16,
    },
    /// 0x10: write `values` to consecutive registers from `address`.
    WriteMultiple {
        /// First register.
        address: u16,
        /// New values, 1 to [`MAX_WRITE_WORDS`] of them.
        values: Words,
    },
}

/// A normal (non-exception) response from the gripper.
#[derive(Clone, Debug, PartialEq, Eq)]
#[allow(clippy::large_enum_variant, reason = "held in place: a response never allocates")]
pub enum Response {
    /// 0x03: the registers read.
    ReadHolding {
        /// Register values, in address order.
        values: Words,
    },
    /// 0x06: echo of the register written and its value.
    WriteSingle {
        /// The register.
        address: u16,
        /// The value written.
        value: u16,
    },
    /// 0x10: echo of the first register and the count written.
    WriteMultiple {
        /// First register.
        address: u16,
        /// Number of registers written.
        count: u16,
    },
}

/// A Modbus exception code, as an exception response carries it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ExceptionCode {
    /// 0x01: the function code is not supported.
    IllegalFunction,
    /// 0x02: the register address (or range) is not in the map.
    IllegalDataAddress,
    /// 0x03: a value is out of range for its register.
    IllegalDataValue,
    /// 0x04: the device failed to perform the action (e.g. motion before init).
    ServerDeviceFailure,
    /// 0x05: accepted, will take long.
    Acknowledge,
    /// 0x06: the device is busy.
    ServerDeviceBusy,
    /// Any other code.
    Other(u8),
}

impl ExceptionCode {
    /// The code from its byte.
    pub fn from_byte(b: u8) -> Self {
        match b {
            0x01 => Self::IllegalFunction,
            0x02 => Self::IllegalDataAddress,
            0x03 => Self::IllegalDataValue,
            0x04 => Self::ServerDeviceFailure,
            0x05 => Self::Acknowledge,
            0x06 => Self::ServerDeviceBusy,
            other => Self::Other(other),
        }
    }

    /// The code's byte.
    pub fn to_byte(self) -> u8 {
        match self {
            Self::IllegalFunction => 0x01,
            Self::IllegalDataAddress => 0x02,
            Self::IllegalDataValue => 0x03,
            Self::ServerDeviceFailure => 0x04,
            Self::Acknowledge => 0x05,
            Self::ServerDeviceBusy => 0x06,
            Self::Other(b) => b,
        }
    }
}

impl core::fmt::Display for ExceptionCode {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        let name = match self {
            Self::IllegalFunction => "illegal function",
            Self::IllegalDataAddress => "illegal data address",
            Self::IllegalDataValue => "illegal data value",
            Self::ServerDeviceFailure => "server device failure",
            Self::Acknowledge => "acknowledge",
            Self::ServerDeviceBusy => "server device busy",
            Self::Other(_) => "unknown exception",
        };
        write!(f, "{name} (0x{:02X})", self.to_byte())
    }
}

/// Why a frame was refused.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum FrameError {
    /// Fewer bytes than the frame needs.
    #[error("truncated frame: {len} bytes, {needed} needed")]
    Truncated {
        /// Bytes present.
        len: usize,
        /// Bytes the frame needs.
        needed: usize,
    },
    /// More bytes than the frame's function and byte count say.
    #[error("frame has {len} bytes, its header says {expected}")]
    WrongLength {
        /// Bytes present.
        len: usize,
        /// Bytes the header implies.
        expected: usize,
    },
    /// An encoded frame would be longer than Modbus allows.
    #[error("a frame of {len} bytes is longer than Modbus RTU's {MAX_FRAME_LEN}")]
    TooLong {
        /// Bytes the frame would have.
        len: usize,
    },
    /// The CRC does not match the frame's bytes.
    #[error("bad CRC: frame says 0x{received:04X}, bytes give 0x{computed:04X}")]
    BadCrc {
        /// CRC computed over the frame.
        computed: u16,
        /// CRC carried by the frame.
        received: u16,
    },
    /// The frame is from (or for) another slave.
    #[error("frame is for slave {got}, expected slave {expected}")]
    WrongSlave {
        /// The slave expected.
        expected: u8,
        /// The slave in the frame.
        got: u8,
    },
    /// The response answers another function than the request's.
    #[error("response has function 0x{got:02X}, the request was 0x{expected:02X}")]
    UnexpectedFunction {
        /// The request's function.
        expected: u8,
        /// The response's function.
        got: u8,
    },
    /// A function code this link does not speak.
    #[error("unsupported function code 0x{function:02X}")]
    UnsupportedFunction {
        /// The function code.
        function: u8,
    },
    /// The gripper answered with an exception.
    #[error("exception response to function 0x{function:02X}: {code}")]
    Exception {
        /// The request's function.
        function: u8,
        /// The exception code.
        code: ExceptionCode,
    },
    /// A register count or byte count outside what the function allows.
    #[error("bad register count {count} (function 0x{function:02X} allows 1 to {max})")]
    BadCount {
        /// The function.
        function: u8,
        /// The count found.
        count: u16,
        /// The largest allowed.
        max: u16,
    },
    /// The byte count does not match the register count.
    #[error("byte count {byte_count} does not match {count} registers")]
    BadByteCount {
        /// The byte count in the frame.
        byte_count: u8,
        /// The register count it should cover.
        count: u16,
    },
    /// A write response does not echo the request.
    #[error(
        "write response echoes register 0x{got_address:04X} = {got_value}, the request was 0x{address:04X} = {value}"
    )]
    EchoMismatch {
        /// The request's register.
        address: u16,
        /// The request's value (or count for 0x10).
        value: u16,
        /// The echoed register.
        got_address: u16,
        /// The echoed value (or count).
        got_value: u16,
    },
}

fn word(b: &[u8], at: usize) -> u16 {
    u16::from_be_bytes([b[at], b[at + 1]])
}

/// Appends `w`, big endian; the callers check their counts first, so a
/// frame never outgrows [`MAX_FRAME_LEN`] (a full one would take nothing).
fn push_word(out: &mut FrameBytes, w: u16) {
    let _ = out.extend_from_slice(&w.to_be_bytes());
}

/// Appends byte `b` (as [`push_word`]).
fn push_byte(out: &mut FrameBytes, b: u8) {
    let _ = out.push(b);
}

/// `count` big-endian words of `b` from byte `at` (the count checked
/// against the frame's length and [`MAX_READ_WORDS`] first).
fn words(b: &[u8], at: usize, count: u16) -> Words {
    let mut values = Words::new();
    for i in 0..usize::from(count) {
        let _ = values.push(word(b, at + 2 * i));
    }
    values
}

/// Ends `out` with its CRC.
fn finish(mut out: FrameBytes) -> Result<FrameBytes, FrameError> {
    if append_crc(&mut out) {
        Ok(out)
    } else {
        Err(FrameError::TooLong { len: out.len() + 2 })
    }
}

impl Request {
    /// The request's function code.
    pub fn function(&self) -> u8 {
        match self {
            Self::ReadHolding { .. } => READ_HOLDING,
            Self::WriteSingle { .. } => WRITE_SINGLE,
            Self::WriteMultiple { .. } => WRITE_MULTIPLE,
        }
    }

    /// The request's first register.
    pub fn address(&self) -> u16 {
        match self {
            Self::ReadHolding { address, .. }
            | Self::WriteSingle { address, .. }
            | Self::WriteMultiple { address, .. } => *address,
        }
    }

    /// The RTU frame for slave `slave`; refuses counts the function does not allow.
    pub fn encode(&self, slave: u8) -> Result<FrameBytes, FrameError> {
        let mut out = FrameBytes::new();
        push_byte(&mut out, slave);
        push_byte(&mut out, self.function());
        match self {
            Self::ReadHolding { address, count } => {
                check_count(READ_HOLDING, *count, MAX_READ_WORDS)?;
                push_word(&mut out, *address);
                push_word(&mut out, *count);
            }
            Self::WriteSingle { address, value } => {
                push_word(&mut out, *address);
                push_word(&mut out, *value);
            }
            Self::WriteMultiple { address, values } => {
                let count = u16::try_from(values.len()).unwrap_or(u16::MAX);
                check_count(WRITE_MULTIPLE, count, MAX_WRITE_WORDS)?;
                push_word(&mut out, *address);
                push_word(&mut out, count);
                // count <= 123, so 2 * count fits a byte
                push_byte(&mut out, (2 * count) as u8);
                for v in values {
                    push_word(&mut out, *v);
                }
            }
        }
        finish(out)
    }
}

fn check_count(function: u8, count: u16, max: u16) -> Result<(), FrameError> {
    if count == 0 || count > max {
        return Err(FrameError::BadCount { function, count, max });
    }
    Ok(())
}

impl Response {
    /// The RTU frame of this response from slave `slave`.
    pub fn encode(&self, slave: u8) -> Result<FrameBytes, FrameError> {
        let mut out = FrameBytes::new();
        push_byte(&mut out, slave);
        match self {
            Self::ReadHolding { values } => {
                let count = u16::try_from(values.len()).unwrap_or(u16::MAX);
                check_count(READ_HOLDING, count, MAX_READ_WORDS)?;
                push_byte(&mut out, READ_HOLDING);
                // count <= 125, so 2 * count fits a byte
                push_byte(&mut out, (2 * count) as u8);
                for v in values {
                    push_word(&mut out, *v);
                }
            }
            Self::WriteSingle { address, value } => {
                push_byte(&mut out, WRITE_SINGLE);
                push_word(&mut out, *address);
                push_word(&mut out, *value);
            }
            Self::WriteMultiple { address, count } => {
                push_byte(&mut out, WRITE_MULTIPLE);
                push_word(&mut out, *address);
                push_word(&mut out, *count);
            }
        }
        finish(out)
    }
}

/// The exception response frame: `slave, function | 0x80, code, crc`.
pub fn encode_exception(slave: u8, function: u8, code: ExceptionCode) -> FrameBytes {
    let mut out = FrameBytes::new();
    for b in [slave, function | EXCEPTION_BIT, code.to_byte()] {
        push_byte(&mut out, b);
    }
    // five bytes: always room
    let _ = append_crc(&mut out);
    out
}

/// Length of the request frame that starts with `prefix`, once enough of it is
/// known (`Ok(None)`: read more bytes first).
pub fn request_len(prefix: &[u8]) -> Result<Option<usize>, FrameError> {
    let Some(&function) = prefix.get(1) else {
        return Ok(None);
    };
    match function {
        READ_HOLDING | WRITE_SINGLE => Ok(Some(8)),
        WRITE_MULTIPLE => Ok(prefix.get(6).map(|&n| 9 + usize::from(n))),
        other => Err(FrameError::UnsupportedFunction { function: other }),
    }
}

/// Length of the response frame that starts with `prefix`, once enough of it
/// is known (`Ok(None)`: read more bytes first).
pub fn response_len(prefix: &[u8]) -> Result<Option<usize>, FrameError> {
    let Some(&function) = prefix.get(1) else {
        return Ok(None);
    };
    if function & EXCEPTION_BIT != 0 {
        return Ok(Some(5));
    }
    match function {
        READ_HOLDING => Ok(prefix.get(2).map(|&n| 5 + usize::from(n))),
        WRITE_SINGLE | WRITE_MULTIPLE => Ok(Some(8)),
        other => Err(FrameError::UnsupportedFunction { function: other }),
    }
}

/// Checks the CRC of a whole frame and returns it without the CRC.
fn body(frame: &[u8]) -> Result<&[u8], FrameError> {
    if frame.len() < 4 {
        return Err(FrameError::Truncated {
            len: frame.len(),
            needed: 4,
        });
    }
    let (body, crc) = frame.split_at(frame.len() - 2);
    let received = u16::from_le_bytes([crc[0], crc[1]]);
    let computed = crc16_modbus(body);
    if computed != received {
        return Err(FrameError::BadCrc { computed, received });
    }
    Ok(body)
}

fn exact_len(frame: &[u8], expected: usize) -> Result<(), FrameError> {
    match frame.len().cmp(&expected) {
        core::cmp::Ordering::Less => Err(FrameError::Truncated {
            len: frame.len(),
            needed: expected,
        }),
        core::cmp::Ordering::Greater => Err(FrameError::WrongLength {
            len: frame.len(),
            expected,
        }),
        core::cmp::Ordering::Equal => Ok(()),
    }
}

/// Decodes a whole request frame (the gripper's side): `(slave, request)`.
pub fn decode_request(frame: &[u8]) -> Result<(u8, Request), FrameError> {
    let b = body(frame)?;
    let expected = request_len(frame)?.unwrap_or(9);
    exact_len(frame, expected)?;
    let slave = b[0];
    let request = match b[1] {
        READ_HOLDING => {
            let count = word(b, 4);
            check_count(READ_HOLDING, count, MAX_READ_WORDS)?;
            Request::ReadHolding {
                address: word(b, 2),
                count,
            }
        }
        WRITE_SINGLE => Request::WriteSingle {
            address: word(b, 2),
            value: word(b, 4),
        },
        _ => {
            let count = word(b, 4);
            check_count(WRITE_MULTIPLE, count, MAX_WRITE_WORDS)?;
            let byte_count = b[6];
            if usize::from(byte_count) != 2 * usize::from(count) {
                return Err(FrameError::BadByteCount { byte_count, count });
            }
            let values = words(b, 7, count);
            Request::WriteMultiple {
                address: word(b, 2),
                values,
            }
        }
    };
    Ok((slave, request))
}

/// Decodes a whole response frame from slave `slave` to `request` (the
/// client's side). An exception response is `Err(FrameError::Exception)`.
pub fn decode_response(frame: &[u8], slave: u8, request: &Request) -> Result<Response, FrameError> {
    let b = body(frame)?;
    if b[0] != slave {
        return Err(FrameError::WrongSlave {
            expected: slave,
            got: b[0],
        });
    }
    let function = b[1];
    let expected_fn = request.function();
    if function == expected_fn | EXCEPTION_BIT {
        exact_len(frame, 5)?;
        return Err(FrameError::Exception {
            function: expected_fn,
            code: ExceptionCode::from_byte(b[2]),
        });
    }
    if function != expected_fn {
        return Err(FrameError::UnexpectedFunction {
            expected: expected_fn,
            got: function,
        });
    }
    let expected = response_len(frame)?.unwrap_or(5);
    exact_len(frame, expected)?;
    match request {
        Request::ReadHolding { count, .. } => {
            let byte_count = b[2];
            if usize::from(byte_count) != 2 * usize::from(*count) {
                return Err(FrameError::BadByteCount {
                    byte_count,
                    count: *count,
                });
            }
            let values = words(b, 3, *count);
            Ok(Response::ReadHolding { values })
        }
        Request::WriteSingle { address, value } => {
            let (ga, gv) = (word(b, 2), word(b, 4));
            if (ga, gv) != (*address, *value) {
                return Err(FrameError::EchoMismatch {
                    address: *address,
                    value: *value,
                    got_address: ga,
                    got_value: gv,
                });
            }
            Ok(Response::WriteSingle { address: ga, value: gv })
        }
        Request::WriteMultiple { address, values } => {
            let (ga, gc) = (word(b, 2), word(b, 4));
            let count = u16::try_from(values.len()).unwrap_or(u16::MAX);
            if (ga, gc) != (*address, count) {
                return Err(FrameError::EchoMismatch {
                    address: *address,
                    value: count,
                    got_address: ga,
                    got_value: gc,
                });
            }
            Ok(Response::WriteMultiple { address: ga, count: gc })
        }
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used)]

    use super::*;
    use proptest::prelude::*;

    const DH_FRAME: [u8; 8] = [0x01, 0x06, 0x01, 0x03, 0x01, 0xF4, 0x78, 0x21];

    #[test]
    fn dh_example_write_encodes_to_the_published_frame() {
        let r = Request::WriteSingle {
            address: 0x0103,
            value: 500,
        };
        assert_eq!(r.encode(1).unwrap(), DH_FRAME);
        assert_eq!(decode_request(&DH_FRAME).unwrap(), (1, r.clone()));
        // the device echoes a single write, so the same bytes are its response
        assert_eq!(
            decode_response(&DH_FRAME, 1, &r).unwrap(),
            Response::WriteSingle {
                address: 0x0103,
                value: 500
            }
        );
    }

    #[test]
    fn read_request_has_the_standard_layout() {
        // 01 03 00 00 00 0A C5 CD is the textbook read of 10 registers from 0
        let r = Request::ReadHolding { address: 0, count: 10 };
        assert_eq!(r.encode(1).unwrap(), [0x01, 0x03, 0x00, 0x00, 0x00, 0x0A, 0xC5, 0xCD]);
    }

    #[test]
    fn bad_crc_is_named_with_both_values() {
        let mut f = DH_FRAME;
        f[7] ^= 0x01;
        let r = Request::WriteSingle {
            address: 0x0103,
            value: 500,
        };
        assert_eq!(
            decode_response(&f, 1, &r),
            Err(FrameError::BadCrc {
                computed: 0x2178,
                received: 0x2078
            })
        );
        let mut g = DH_FRAME;
        g[3] = 0x04; // payload corrupted, CRC left alone
        assert!(matches!(decode_request(&g), Err(FrameError::BadCrc { .. })));
    }

    #[test]
    fn truncated_frames_are_refused() {
        let r = Request::ReadHolding {
            address: 0x060A,
            count: 2,
        };
        let full = Response::ReadHolding {
            values: Words::from_slice(&[1, 2]).unwrap(),
        }
        .encode(1)
        .unwrap();
        for n in 0..full.len() {
            let e = decode_response(&full[..n], 1, &r).unwrap_err();
            // a cut frame fails either on length or (having lost its CRC) on CRC
            assert!(
                matches!(e, FrameError::Truncated { .. } | FrameError::BadCrc { .. }),
                "{n}: {e:?}"
            );
        }
        // a cut frame re-CRC'd still fails on length
        let mut cut = FrameBytes::from_slice(&full[..full.len() - 4]).unwrap();
        assert!(append_crc(&mut cut));
        assert!(matches!(
            decode_response(&cut, 1, &r),
            Err(FrameError::Truncated { .. } | FrameError::BadByteCount { .. })
        ));
    }

    #[test]
    fn wrong_slave_is_refused() {
        let r = Request::WriteSingle {
            address: 0x0103,
            value: 500,
        };
        let f = Response::WriteSingle {
            address: 0x0103,
            value: 500,
        }
        .encode(2)
        .unwrap();
        assert_eq!(
            decode_response(&f, 1, &r),
            Err(FrameError::WrongSlave { expected: 1, got: 2 })
        );
    }

    #[test]
    fn exception_response_gives_its_code() {
        let r = Request::ReadHolding {
            address: 0x7000,
            count: 1,
        };
        let f = encode_exception(1, READ_HOLDING, ExceptionCode::IllegalDataAddress);
        assert_eq!(f.len(), 5);
        assert_eq!(response_len(&f[..2]).unwrap(), Some(5));
        assert_eq!(
            decode_response(&f, 1, &r),
            Err(FrameError::Exception {
                function: READ_HOLDING,
                code: ExceptionCode::IllegalDataAddress
            })
        );
    }

    #[test]
    fn write_echo_that_differs_is_refused() {
        let r = Request::WriteSingle {
            address: 0x0103,
            value: 500,
        };
        let f = Response::WriteSingle {
            address: 0x0103,
            value: 501,
        }
        .encode(1)
        .unwrap();
        assert!(matches!(
            decode_response(&f, 1, &r),
            Err(FrameError::EchoMismatch { .. })
        ));
    }

    #[test]
    fn unsupported_function_and_bad_counts_are_refused() {
        assert_eq!(
            request_len(&[1, 0x05]),
            Err(FrameError::UnsupportedFunction { function: 0x05 })
        );
        assert!(matches!(
            Request::ReadHolding { address: 0, count: 0 }.encode(1),
            Err(FrameError::BadCount { .. })
        ));
        assert!(matches!(
            Request::WriteMultiple {
                address: 0,
                values: Words::from_slice(&[0; 124]).unwrap()
            }
            .encode(1),
            Err(FrameError::BadCount { .. })
        ));
    }

    fn request() -> impl Strategy<Value = Request> {
        prop_oneof![
            (any::<u16>(), 1..=MAX_READ_WORDS).prop_map(|(address, count)| Request::ReadHolding { address, count }),
            (any::<u16>(), any::<u16>()).prop_map(|(address, value)| Request::WriteSingle { address, value }),
            (
                any::<u16>(),
                proptest::collection::vec(any::<u16>(), 1..=usize::from(MAX_WRITE_WORDS))
            )
                .prop_map(|(address, values)| Request::WriteMultiple {
                    address,
                    values: Words::from_slice(&values).unwrap()
                }),
        ]
    }

    proptest! {
        #[test]
        fn requests_round_trip(slave in any::<u8>(), r in request()) {
            let f = r.encode(slave).unwrap();
            prop_assert!(f.len() <= MAX_FRAME_LEN);
            prop_assert_eq!(request_len(&f).unwrap(), Some(f.len()));
            prop_assert_eq!(decode_request(&f).unwrap(), (slave, r));
        }

        #[test]
        fn responses_round_trip(slave in any::<u8>(), r in request(), seed in any::<u16>()) {
            let resp = match &r {
                Request::ReadHolding { count, .. } => Response::ReadHolding {
                    values: (0..*count).map(|i| i.wrapping_mul(seed)).collect(),
                },
                Request::WriteSingle { address, value } => Response::WriteSingle { address: *address, value: *value },
                Request::WriteMultiple { address, values } => Response::WriteMultiple {
                    address: *address,
                    count: values.len() as u16,
                },
            };
            let f = resp.encode(slave).unwrap();
            prop_assert_eq!(response_len(&f).unwrap(), Some(f.len()));
            prop_assert_eq!(decode_response(&f, slave, &r).unwrap(), resp);
        }

        #[test]
        fn any_single_bit_flip_is_caught(r in request(), byte in any::<prop::sample::Index>(), bit in 0u8..8) {
            let mut f = r.encode(1).unwrap();
            let i = byte.index(f.len());
            f[i] ^= 1 << bit;
            // CRC-16 detects every single-bit error
            prop_assert!(decode_request(&f).is_err());
        }
    }
}
