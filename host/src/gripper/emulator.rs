//! The gripper emulator: serves [`SimGripperModel`] over Modbus RTU on the
//! master side of a pseudo-terminal pair; clients open the other side's path
//! ([`SimGripper::client_path`]) as a serial port. Frames with a bad CRC or
//! for another slave get no answer (as on a real bus); a request the map
//! refuses gets its exception response. Fault injection for tests: silence
//! or corrupt the next replies, put a cube between the fingers.
//!
//! The serving thread (real-time where its starter asks) owns the model and
//! shares no lock with the handle's threads: what the handle changes (the
//! cube between the fingers, the contact rule) comes in through a wait-free
//! ring ([`spsc`](crate::jaka::spsc)), applied before the next request is
//! answered (the handle's senders take turns behind a mutex the serving
//! thread never touches); what the handle reads (the gap, the grip state)
//! the thread publishes in atomics after every request and every read
//! timeout (5 ms); the fault-injection counts are atomics.
//!
//! With a contact rule ([`SimGripper::set_contact`]: the cell's world,
//! which normal threads lock too) the serving thread never calls the rule:
//! it passes the model's [`ContactQuery`]s on a second wait-free ring to a
//! normal-priority thread that asks the rule and sends each close's answer
//! back on a third; the fingers hold still until it comes (about a
//! millisecond, one read timeout at most).

use core::sync::atomic::{AtomicBool, AtomicU8, AtomicU32, Ordering};
use core::time::Duration;
use std::io::{self, Read, Write};
use std::sync::{Arc, Mutex, PoisonError};
use std::thread::{self, JoinHandle, Thread};
use std::time::Instant;

use serialport::{SerialPort, TTYPort};

use super::contact::FingerContact;
use super::frame::{self, ExceptionCode, FrameBytes, Request, Response};
use super::model::{ContactQuery, SimGripperModel};
use super::registers::{GripState, RegisterMap};
use super::request_buffer::{Incoming, RequestBuffer};
use crate::jaka::spsc::{self, Consumer, Producer};

/// A read this long with no byte ends a frame in progress (Modbus asks for
/// 3.5 character times; a pty delivers in bursts, so this is generous).
const SILENCE: Duration = Duration::from_millis(20);

/// What the handle asks of the serving thread.
enum Control {
    CubeWidth(Option<f32>),
    Contact(ContactLink),
}

/// Controls that may wait in the ring.
const CONTROLS: usize = 8;

/// Contact queries (and answers) that may wait in their rings.
const CONTACTS: usize = 8;

/// A close's number and the width the fingers stop on.
type ContactAnswer = (u32, Option<f32>);

/// The serving thread's end of the rings to the thread that asks the contact rule.
struct ContactLink {
    queries: Producer<ContactQuery, CONTACTS>,
    answers: Consumer<ContactAnswer, CONTACTS>,
    /// Woken after queries are sent.
    asker: Thread,
    /// A query taken from the model that its ring had no room for.
    unsent: Option<ContactQuery>,
}

/// What the serving thread publishes and the fault injection, all atomics.
#[derive(Debug)]
struct Shared {
    /// The gap between the fingers, metres (`f32` bits).
    opening_m: AtomicU32,
    /// The grip state's register value.
    state: AtomicU8,
    silent_replies: AtomicU32,
    corrupt_replies: AtomicU32,
    stop: AtomicBool,
    slave: u8,
}

impl Shared {
    fn publish(&self, model: &SimGripperModel) {
        self.opening_m.store(model.opening_m().to_bits(), Ordering::Release);
        self.state.store(
            u8::try_from(model.state().to_register()).unwrap_or(0),
            Ordering::Release,
        );
    }

    /// Takes one from `counter` if it is above zero.
    fn take_one(counter: &AtomicU32) -> bool {
        counter
            .fetch_update(Ordering::AcqRel, Ordering::Acquire, |n| n.checked_sub(1))
            .is_ok()
    }
}

/// `model`, last advanced to `at`, advanced to now.
fn advance_to_now<'a>(model: &'a mut SimGripperModel, at: &mut Instant) -> &'a mut SimGripperModel {
    let now = Instant::now();
    model.advance(now.duration_since(*at).as_secs_f32());
    *at = now;
    model
}

/// The serving thread's own state: the model and the time it was last advanced to.
struct Server {
    model: SimGripperModel,
    at: Instant,
    controls: Consumer<Control, CONTROLS>,
    contact: Option<ContactLink>,
}

impl Server {
    fn now(&mut self) -> &mut SimGripperModel {
        advance_to_now(&mut self.model, &mut self.at)
    }

    fn take_controls(&mut self) {
        while let Some(c) = self.controls.pop() {
            match c {
                Control::CubeWidth(w) => self.now().set_cube_width_m(w),
                Control::Contact(link) => {
                    self.now().use_contact();
                    self.contact = Some(link);
                }
            }
        }
    }

    /// Sends the model's contact queries to the asking thread and applies
    /// the answers that have come back; never waits.
    fn exchange_contact(&mut self) {
        let Some(link) = &mut self.contact else {
            return;
        };
        let mut sent = false;
        while let Some(q) = link.unsent.take().or_else(|| self.model.take_contact_query()) {
            if let Err(back) = link.queries.push(q) {
                link.unsent = Some(back);
                break;
            }
            sent = true;
        }
        if sent {
            link.asker.unpark();
        }
        while let Some((close, width_m)) = link.answers.pop() {
            // the fingers held still while the model waited: time moves on from here
            advance_to_now(&mut self.model, &mut self.at).answer_closing(close, width_m);
        }
    }
}

/// The asking thread (normal priority): answers each query from `contact`
/// until the serving thread's end is dropped or the emulator stops.
fn ask_contact(
    contact: &dyn FingerContact,
    mut queries: Consumer<ContactQuery, CONTACTS>,
    mut answers: Producer<ContactAnswer, CONTACTS>,
    shared: &Shared,
) {
    loop {
        while let Some(q) = queries.pop() {
            let Some(mut answer) = q.ask(contact) else {
                continue;
            };
            while let Err(back) = answers.push(answer) {
                if shared.stop.load(Ordering::SeqCst) {
                    return;
                }
                answer = back;
                thread::sleep(Duration::from_millis(1));
            }
        }
        if shared.stop.load(Ordering::SeqCst) || queries.producer_dropped() {
            return;
        }
        thread::park_timeout(Duration::from_millis(20));
    }
}

/// A running gripper emulator; dropping it stops it and closes the pty.
#[derive(Debug)]
pub struct SimGripper {
    client_path: String,
    shared: Arc<Shared>,
    controls: Mutex<Producer<Control, CONTROLS>>,
    thread: Option<JoinHandle<()>>,
    /// The threads that ask contact rules.
    askers: Mutex<Vec<JoinHandle<()>>>,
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
        let model = SimGripperModel::new(map, max_opening_m);
        let shared = Arc::new(Shared {
            opening_m: AtomicU32::new(0),
            state: AtomicU8::new(0),
            silent_replies: AtomicU32::new(0),
            corrupt_replies: AtomicU32::new(0),
            stop: AtomicBool::new(false),
            slave: map.slave,
        });
        shared.publish(&model);
        let (producer, controls) = spsc::channel();
        let server = Server {
            model,
            at: Instant::now(),
            controls,
            contact: None,
        };
        let s = Arc::clone(&shared);
        let thread = thread::Builder::new()
            .name("sim-gripper".into())
            .spawn(move || serve(&mut master, &s, server))?;
        Ok(Self {
            client_path,
            shared,
            controls: Mutex::new(producer),
            thread: Some(thread),
            askers: Mutex::new(Vec::new()),
            _client_side: client_side,
        })
    }

    /// Path of the serial device a client opens.
    pub fn client_path(&self) -> &str {
        &self.client_path
    }

    /// Hands `c` to the serving thread, applied before it answers the next
    /// request (waits while the ring is full: at most a few milliseconds).
    fn control(&self, c: Control) {
        let mut p = self.controls.lock().unwrap_or_else(PoisonError::into_inner);
        let mut c = c;
        for _ in 0..1_000 {
            match p.push(c) {
                Ok(()) => return,
                Err(back) => c = back,
            }
            if self.thread.as_ref().is_none_or(JoinHandle::is_finished) {
                return;
            }
            thread::sleep(Duration::from_millis(1));
        }
    }

    /// Puts a cube of `width_m` between the fingers (`None`: removes it).
    pub fn set_cube_width_m(&self, width_m: Option<f32>) {
        self.control(Control::CubeWidth(width_m));
    }

    /// From now on `contact` decides what lies between the fingers at every
    /// close, asked on a thread of this one's scheduling (call it from a
    /// normal thread: the serving thread never touches `contact`).
    pub fn set_contact(&self, contact: Arc<dyn FingerContact>) -> io::Result<()> {
        let (queries, their_queries) = spsc::channel();
        let (their_answers, answers) = spsc::channel();
        let shared = Arc::clone(&self.shared);
        let asker = thread::Builder::new()
            .name("sim-gripper-contact".into())
            .spawn(move || ask_contact(contact.as_ref(), their_queries, their_answers, &shared))?;
        self.control(Control::Contact(ContactLink {
            queries,
            answers,
            asker: asker.thread().clone(),
            unsent: None,
        }));
        self.askers.lock().unwrap_or_else(PoisonError::into_inner).push(asker);
        Ok(())
    }

    /// The gap between the fingers as the serving thread last published it
    /// (at most one read timeout, 5 ms, old), metres.
    pub fn opening_m(&self) -> f32 {
        f32::from_bits(self.shared.opening_m.load(Ordering::Acquire))
    }

    /// The grip state as the serving thread last published it.
    pub fn state(&self) -> GripState {
        GripState::from_register(u16::from(self.shared.state.load(Ordering::Acquire))).unwrap_or(GripState::Moving)
    }

    /// Fault injection: the next `n` requests get no reply.
    pub fn silence_next_replies(&self, n: u32) {
        self.shared.silent_replies.store(n, Ordering::Release);
    }

    /// Fault injection: the next `n` replies go out with a wrong CRC.
    pub fn corrupt_next_replies(&self, n: u32) {
        self.shared.corrupt_replies.store(n, Ordering::Release);
    }
}

impl Drop for SimGripper {
    fn drop(&mut self) {
        self.shared.stop.store(true, Ordering::SeqCst);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
        for t in self.askers.get_mut().unwrap_or_else(PoisonError::into_inner).drain(..) {
            t.thread().unpark();
            let _ = t.join();
        }
    }
}

fn serve(port: &mut TTYPort, shared: &Shared, mut server: Server) {
    let mut requests = RequestBuffer::default();
    // a read of 256 bytes completes at most 32 requests (8 bytes the shortest):
    // the list never grows past its first capacity
    let mut incoming = Vec::with_capacity(64);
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
        server.take_controls();
        server.exchange_contact();
        for item in incoming.drain(..) {
            match item {
                Incoming::Request(f) => {
                    respond(port, shared, &mut server, &f);
                    server.exchange_contact();
                }
                Incoming::Unsupported { slave, function } if slave == shared.slave => send(
                    port,
                    shared,
                    frame::encode_exception(shared.slave, function, ExceptionCode::IllegalFunction),
                ),
                Incoming::Unsupported { .. } => {}
            }
        }
        shared.publish(server.now());
    }
}

fn respond(port: &mut TTYPort, shared: &Shared, server: &mut Server, f: &[u8]) {
    let Ok((slave, request)) = frame::decode_request(f) else {
        // bad CRC or malformed: a slave stays silent
        return;
    };
    if slave != shared.slave {
        return;
    }
    let result = {
        let model = server.now();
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

fn send(port: &mut TTYPort, shared: &Shared, mut bytes: FrameBytes) {
    if Shared::take_one(&shared.silent_replies) {
        return;
    }
    if Shared::take_one(&shared.corrupt_replies)
        && let Some(last) = bytes.last_mut()
    {
        *last ^= 0xFF;
    }
    let _ = port.write_all(&bytes).and_then(|()| port.flush());
}
