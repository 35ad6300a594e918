//! The gripper client: Modbus RTU transactions over a serial port with a
//! response timeout and a bounded number of retries, and the gripper's
//! operations in SI units (opening in metres) on top of the register map.
//!
//! A timeout or a corrupt reply (bad CRC, cut short, wrong slave, wrong echo)
//! is retried up to [`GripperConfig::retries`] times; an exception response is
//! the device's answer and is not retried.

use core::time::Duration;
use std::io::{self, Read, Write};
use std::time::Instant;

use serialport::{ClearBuffer, DataBits, Parity, SerialPort, StopBits};
use twinarm_shared::PAPER_CELL;

use super::frame::{self, ExceptionCode, FrameError, Request, Response, Words};
use super::registers::{CTEK_MAP, GripState, OpeningError, OpeningScale, Register, RegisterMap};
use super::reply_reader;

/// How the client talks to the gripper.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GripperConfig {
    /// The register map (and slave, baud).
    pub map: RegisterMap,
    /// Largest gap between the fingers, metres.
    pub max_opening_m: f32,
    /// Wait for each response at most this long.
    pub response_timeout: Duration,
    /// Tries after the first one, for timeouts and corrupt replies.
    pub retries: u32,
}

impl Default for GripperConfig {
    /// The CTEK map, the paper cell's 0.05 m opening, 100 ms per response, 2 retries.
    fn default() -> Self {
        Self {
            map: CTEK_MAP,
            max_opening_m: PAPER_CELL.gripper.max_opening_m,
            response_timeout: Duration::from_millis(100),
            retries: 2,
        }
    }
}

/// A failed gripper call.
#[derive(Debug, thiserror::Error)]
pub enum GripperError {
    /// The serial port could not be opened.
    #[error("cannot open the gripper's serial port {port}: {source}")]
    Open {
        /// The port.
        port: String,
        /// Why.
        source: serialport::Error,
    },
    /// The serial port failed.
    #[error("gripper on {port}: serial I/O error: {source}")]
    Io {
        /// The port.
        port: String,
        /// Why.
        source: io::Error,
    },
    /// No (complete) response within the timeout, on every try.
    #[error(
        "gripper on {port}: no response to function 0x{function:02X} at register 0x{address:04X} within {timeout:?} ({attempts} tries)"
    )]
    NoResponse {
        /// The port.
        port: String,
        /// The request's function.
        function: u8,
        /// The request's register.
        address: u16,
        /// Tries made.
        attempts: u32,
        /// Timeout of each.
        timeout: Duration,
    },
    /// Every try got a corrupt response.
    #[error(
        "gripper on {port}: corrupt response to function 0x{function:02X} at register 0x{address:04X} ({attempts} tries), last: {last}"
    )]
    BadResponse {
        /// The port.
        port: String,
        /// The request's function.
        function: u8,
        /// The request's register.
        address: u16,
        /// Tries made.
        attempts: u32,
        /// The last try's error.
        last: FrameError,
    },
    /// The gripper refused the request.
    #[error("gripper on {port} refused {register}: {code}")]
    Exception {
        /// The port.
        port: String,
        /// The register's name.
        register: &'static str,
        /// The exception.
        code: ExceptionCode,
    },
    /// An opening outside the stroke, not sent.
    #[error("not sent: {0}")]
    Opening(#[from] OpeningError),
    /// A register read back a value the map does not allow.
    #[error("gripper on {port}: {register} reads {value}, not a valid value")]
    BadValue {
        /// The port.
        port: String,
        /// The register's name.
        register: &'static str,
        /// The value.
        value: u32,
    },
    /// A motion did not end within its timeout.
    #[error("gripper on {port}: still moving after {timeout:?}")]
    MotionTimeout {
        /// The port.
        port: String,
        /// The timeout.
        timeout: Duration,
    },
}

/// What the gripper reports.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct GripperStatus {
    /// The init register reads 1.
    pub initialized: bool,
    /// Position feedback, units (0 open).
    pub position_units: u32,
    /// Gap between the fingers, metres.
    pub opening_m: f32,
    /// Grip state.
    pub state: GripState,
    /// An object is held (state caught).
    pub object_held: bool,
}

/// A gripper on a serial port.
pub struct Gripper {
    port: Box<dyn SerialPort>,
    name: String,
    config: GripperConfig,
    scale: OpeningScale,
}

impl core::fmt::Debug for Gripper {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("Gripper")
            .field("port", &self.name)
            .finish_non_exhaustive()
    }
}

impl Gripper {
    /// Opens `path` at the map's baud rate, 8N1.
    pub fn open(path: &str, config: GripperConfig) -> Result<Self, GripperError> {
        let port = serialport::new(path, config.map.baud)
            .data_bits(DataBits::Eight)
            .parity(Parity::None)
            .stop_bits(StopBits::One)
            .timeout(config.response_timeout)
            .open()
            .map_err(|source| GripperError::Open {
                port: path.to_string(),
                source,
            })?;
        Ok(Self::from_port(port, path, config))
    }

    /// A gripper on an open `port` named `name` (for messages).
    pub fn from_port(port: Box<dyn SerialPort>, name: &str, config: GripperConfig) -> Self {
        Self {
            port,
            name: name.to_string(),
            scale: OpeningScale::new(&config.map, config.max_opening_m),
            config,
        }
    }

    fn io(&self, source: io::Error) -> GripperError {
        GripperError::Io {
            port: self.name.clone(),
            source,
        }
    }

    /// Reads one response frame within the timeout: `Ok(None)` on timeout.
    fn read_frame(&mut self) -> Result<Option<Vec<u8>>, GripperError> {
        let port = &mut self.port;
        reply_reader::read_response(self.config.response_timeout, |buf, left| {
            port.set_timeout(left).map_err(io::Error::from)?;
            port.read(buf)
        })
        .map_err(|e| self.io(e))
    }

    /// One request and its response, with retries.
    pub fn transact(&mut self, request: &Request, register: &'static str) -> Result<Response, GripperError> {
        let bytes = request
            .encode(self.config.map.slave)
            .map_err(|last| GripperError::BadResponse {
                port: self.name.clone(),
                function: request.function(),
                address: request.address(),
                attempts: 0,
                last,
            })?;
        let attempts = 1 + self.config.retries;
        let mut last: Option<FrameError> = None;
        for _ in 0..attempts {
            // a late reply to an earlier try must not be taken for this one's
            self.port.clear(ClearBuffer::Input).map_err(|e| self.io(e.into()))?;
            self.port.write_all(&bytes).map_err(|e| self.io(e))?;
            self.port.flush().map_err(|e| self.io(e))?;
            let Some(reply) = self.read_frame()? else {
                continue;
            };
            match frame::decode_response(&reply, self.config.map.slave, request) {
                Ok(r) => return Ok(r),
                Err(FrameError::Exception { code, .. }) => {
                    return Err(GripperError::Exception {
                        port: self.name.clone(),
                        register,
                        code,
                    });
                }
                Err(e) => last = Some(e),
            }
        }
        Err(match last {
            Some(last) => GripperError::BadResponse {
                port: self.name.clone(),
                function: request.function(),
                address: request.address(),
                attempts,
                last,
            },
            None => GripperError::NoResponse {
                port: self.name.clone(),
                function: request.function(),
                address: request.address(),
                attempts,
                timeout: self.config.response_timeout,
            },
        })
    }

    /// Reads `reg` (one or two words, high word first).
    pub fn read_register(&mut self, reg: &Register) -> Result<u32, GripperError> {
        let request = Request::ReadHolding {
            address: reg.address,
            count: u16::from(reg.words),
        };
        match self.transact(&request, reg.name)? {
            Response::ReadHolding { values } => Ok(values.iter().fold(0u32, |acc, &w| (acc << 16) | u32::from(w))),
            _ => Err(GripperError::BadResponse {
                port: self.name.clone(),
                function: request.function(),
                address: reg.address,
                attempts: 1,
                last: FrameError::UnexpectedFunction {
                    expected: frame::READ_HOLDING,
                    got: 0,
                },
            }),
        }
    }

    /// Writes `value` to `reg` (0x06 for one word, 0x10 for two).
    pub fn write_register(&mut self, reg: &Register, value: u32) -> Result<(), GripperError> {
        let request = if reg.words == 2 {
            Request::WriteMultiple {
                address: reg.address,
                values: two_words(value),
            }
        } else {
            Request::WriteSingle {
                address: reg.address,
                value: u16::try_from(value).unwrap_or(u16::MAX),
            }
        };
        self.transact(&request, reg.name).map(drop)
    }

    /// Starts initialisation (the fingers home to open); see [`wait_idle`](Self::wait_idle).
    pub fn init(&mut self) -> Result<(), GripperError> {
        let reg = self.config.map.init;
        self.write_register(&reg, 1)
    }

    /// Starts a motion to a gap of `opening_m` metres (refused outside the stroke).
    pub fn command_opening_m(&mut self, opening_m: f32) -> Result<(), GripperError> {
        let units = self.scale.units(opening_m)?;
        let map = self.config.map;
        self.write_register(&map.target_position, units)?;
        self.write_register(&map.trigger, 1)
    }

    /// Starts opening the fingers fully.
    pub fn open_fingers(&mut self) -> Result<(), GripperError> {
        self.command_opening_m(self.scale.max_opening_m)
    }

    /// Starts closing the fingers fully (they stop on an object: caught).
    pub fn close_fingers(&mut self) -> Result<(), GripperError> {
        self.command_opening_m(0.0)
    }

    /// Init state, position and grip state.
    pub fn status(&mut self) -> Result<GripperStatus, GripperError> {
        let map = self.config.map;
        let initialized = self.read_register(&map.init)? == 1;
        let position_units = self.read_register(&map.position_feedback)?;
        if position_units > map.closed_units {
            return Err(GripperError::BadValue {
                port: self.name.clone(),
                register: map.position_feedback.name,
                value: position_units,
            });
        }
        let raw = self.read_register(&map.grip_state)?;
        let state = u16::try_from(raw)
            .ok()
            .and_then(GripState::from_register)
            .ok_or_else(|| GripperError::BadValue {
                port: self.name.clone(),
                register: map.grip_state.name,
                value: raw,
            })?;
        Ok(GripperStatus {
            initialized,
            position_units,
            opening_m: self.scale.opening_m(position_units),
            state,
            object_held: state == GripState::Caught,
        })
    }

    /// Polls the status until the fingers stop, at most `timeout`.
    pub fn wait_idle(&mut self, timeout: Duration) -> Result<GripperStatus, GripperError> {
        let name = self.name.clone();
        wait_until_stopped(|| self.status(), &name, timeout)
    }
}

/// Reads `status` every 10 ms until the fingers stop (the state is not
/// moving), at most `timeout`; the timeout's error names `port`.
pub fn wait_until_stopped(
    mut status: impl FnMut() -> Result<GripperStatus, GripperError>,
    port: &str,
    timeout: Duration,
) -> Result<GripperStatus, GripperError> {
    let deadline = Instant::now() + timeout;
    loop {
        let s = status()?;
        if s.state != GripState::Moving {
            return Ok(s);
        }
        if Instant::now() >= deadline {
            return Err(GripperError::MotionTimeout {
                port: port.to_string(),
                timeout,
            });
        }
        std::thread::sleep(Duration::from_millis(10));
    }
}

/// `value` as its two words, high first.
fn two_words(value: u32) -> Words {
    let mut w = Words::new();
    // two words always fit
    let _ = w.push((value >> 16) as u16);
    let _ = w.push((value & 0xFFFF) as u16);
    w
}
