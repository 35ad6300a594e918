//! The gripper emulator: serves [`SimGripperModel`] over Modbus RTU on the
//! master side of a pseudo-terminal pair; clients open the other side's path
//! ([`SimGripper::client_path`]) as a serial port. Frames with a bad CRC or
//! for another slave get no answer (as on a real bus); a request the map
//! refuses gets its exception response. Fault injection for tests: silence
//! or corrupt the next replies, put a cube between the fingers.

use core::sync::atomic::{AtomicBool, Ordering};
use core::time::Duration;
use std::io::{self, Read, Write};
use std::sync::{Arc, Mutex, MutexGuard, PoisonError};
use std::thread::{self, JoinHandle};
use std::time::Instant;

use serialport::{SerialPort, TTYPort};

use super::frame::{self, ExceptionCode, Request, Response};
use super::model::SimGripperModel;
use super::registers::{GripState, RegisterMap};
use super::request_buffer::{Incoming, RequestBuffer};

/// A read this long with no byte ends a frame in progress (Modbus asks for
/// 3.5 character times; a pty delivers in bursts, so this is generous).
const SILENCE: Duration = Duration::from_millis(20);

#[derive(Debug, Default)]
struct Faults {
    silent_replies: u32,
    corrupt_replies: u32,
}

#[derive(Debug)]
struct Shared {
    model: Mutex<(SimGripperModel, Instant)>,
    faults: Mutex<Faults>,
    stop: AtomicBool,
    slave: u8,
}

fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    m.lock().unwrap_or_else(PoisonError::into_inner)
}

impl Shared {
    fn model_now(&self) -> MutexGuard<'_, (SimGripperModel, Instant)> {
        let mut g = lock(&self.model);
        let now = Instant::now();
        let dt = now.duration_since(g.1).as_secs_f32();
        g.0.advance(dt);
        g.1 = now;
        g
    }
}

/// A running gripper emulator; dropping it stops it and closes the pty.
#[derive(Debug)]
pub struct SimGripper {
    client_path: String,
    shared: Arc<Shared>,
    thread: Option<JoinHandle<()>>,
    /// The client side kept open, so the master never reads EIO between clients.
    _client_side: TTYPort,
}

impl SimGripper {
    /// Creates a pty pair and serves `map` on it, fingers of largest gap `max_opening_m`.
    pub fn spawn(map: RegisterMap, max_opening_m: f32) -> io::Result<Self> {
        let (mut master, client_side) = TTYPort::pair().map_err(io::Error::other)?;
        let client_path = client_side
            .name()
            .ok_or_else(|| io::Error::other("the pseudo-terminal has no path"))?;
        master.set_timeout(Duration::from_millis(5)).map_err(io::Error::other)?;
        let shared = Arc::new(Shared {
            model: Mutex::new((SimGripperModel::new(map, max_opening_m), Instant::now())),
            faults: Mutex::new(Faults::default()),
            stop: AtomicBool::new(false),
            slave: map.slave,
        });
        let s = Arc::clone(&shared);
        let thread = thread::Builder::new()
            .name("sim-gripper".into())
            .spawn(move || serve(&mut master, &s))?;
        Ok(Self {
            client_path,
            shared,
            thread: Some(thread),
            _client_side: client_side,
        })
    }

    /// Path of the serial device a client opens.
    pub fn client_path(&self) -> &str {
        &self.client_path
    }

    /// Puts a cube of `width_m` between the fingers (`None`: removes it).
    pub fn set_cube_width_m(&self, width_m: Option<f32>) {
        self.shared.model_now().0.set_cube_width_m(width_m);
    }

    /// From now on `contact` decides what lies between the fingers at every close.
    pub fn set_contact(&self, contact: std::sync::Arc<dyn super::contact::FingerContact>) {
        self.shared.model_now().0.set_contact(contact);
    }

    /// The gap between the fingers now, metres.
    pub fn opening_m(&self) -> f32 {
        self.shared.model_now().0.opening_m()
    }

    /// The grip state now.
    pub fn state(&self) -> GripState {
        self.shared.model_now().0.state()
    }

    /// Fault injection: the next `n` requests get no reply.
    pub fn silence_next_replies(&self, n: u32) {
        lock(&self.shared.faults).silent_replies = n;
    }

    /// Fault injection: the next `n` replies go out with a wrong CRC.
    pub fn corrupt_next_replies(&self, n: u32) {
        lock(&self.shared.faults).corrupt_replies = n;
    }
}

impl Drop for SimGripper {
    fn drop(&mut self) {
        self.shared.stop.store(true, Ordering::SeqCst);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

fn serve(port: &mut TTYPort, shared: &Shared) {
    let mut requests = RequestBuffer::default();
    let mut incoming = Vec::new();
    let mut chunk = [0u8; 256];
    let mut last_byte = Instant::now();
    while !shared.stop.load(Ordering::SeqCst) {
        match port.read(&mut chunk) {
            Ok(0) => {}
            Ok(n) => {
                requests.push(&chunk[..n], &mut incoming);
                last_byte = Instant::now();
            }
            Err(e) if matches!(e.kind(), io::ErrorKind::TimedOut | io::ErrorKind::WouldBlock) => {}
            Err(e) if e.kind() == io::ErrorKind::Interrupted => {}
            Err(_) => thread::sleep(Duration::from_millis(5)),
        }
        if !requests.is_idle() && last_byte.elapsed() >= SILENCE {
            requests.silence(&mut incoming);
        }
        for item in incoming.drain(..) {
            match item {
                Incoming::Request(f) => respond(port, shared, &f),
                Incoming::Unsupported { slave, function } if slave == shared.slave => send(
                    port,
                    shared,
                    frame::encode_exception(shared.slave, function, ExceptionCode::IllegalFunction),
                ),
                Incoming::Unsupported { .. } => {}
            }
        }
    }
}

fn respond(port: &mut TTYPort, shared: &Shared, f: &[u8]) {
    let Ok((slave, request)) = frame::decode_request(f) else {
        // bad CRC or malformed: a slave stays silent
        return;
    };
    if slave != shared.slave {
        return;
    }
    let result = {
        let mut g = shared.model_now();
        let model = &mut g.0;
        match &request {
            Request::ReadHolding { address, count } => model
                .read(*address, *count)
                .map(|values| Response::ReadHolding { values }),
            Request::WriteSingle { address, value } => {
                model.write(*address, &[*value]).map(|()| Response::WriteSingle {
                    address: *address,
                    value: *value,
                })
            }
            Request::WriteMultiple { address, values } => {
                model.write(*address, values).map(|()| Response::WriteMultiple {
                    address: *address,
                    count: values.len() as u16,
                })
            }
        }
    };
    let bytes = match result {
        Ok(resp) => resp
            .encode(slave)
            .unwrap_or_else(|_| frame::encode_exception(slave, request.function(), ExceptionCode::ServerDeviceFailure)),
        Err(code) => frame::encode_exception(slave, request.function(), code),
    };
    send(port, shared, bytes);
}

fn send(port: &mut TTYPort, shared: &Shared, mut bytes: Vec<u8>) {
    {
        let mut faults = lock(&shared.faults);
        if faults.silent_replies > 0 {
            faults.silent_replies -= 1;
            return;
        }
        if faults.corrupt_replies > 0 {
            faults.corrupt_replies -= 1;
            if let Some(last) = bytes.last_mut() {
                *last ^= 0xFF;
            }
        }
    }
    let _ = port.write_all(&bytes).and_then(|()| port.flush());
}
