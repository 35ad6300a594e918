//! The JAKA controller emulator: the command protocol on one TCP port and the
//! status stream on another, backed by [`SimRobot`] on the controller's own
//! clock ([`CycledRobot`]).
//!
//! Time: the controller runs its 8 ms cycle on a thread of its own, whether
//! or not commands come. Out of servo mode a cycle advances the robot by one
//! period (a `joint_move`, a hold). In servo mode a cycle takes the newest
//! `servo_j` target received since the last cycle ([`ServoCycle`]); a cycle
//! with none holds the last target and is a late cycle, counted in the
//! status (`servo_late_cycles`, `servo_max_consecutive_late`). More than
//! [`SimControllerConfig::late_limit_cycles`] consecutive late cycles is a
//! stream fault: the robot holds, leaves servo mode, and the status reports
//! the error ([`STREAM_FAULT_ERRCODE`](super::sim_robot::STREAM_FAULT_ERRCODE))
//! naming the late cycles until `clear_error`. So a host that streams late is
//! seen as a real controller sees it. The stream ends there (`servo_j`
//! refused until servo mode is entered again); servo mode itself lasts until
//! `servo_move` 0: as on the real controller, a motion command other than
//! `servo_j` (`joint_move`) is refused with an error reply there, after a
//! stream fault too.
//!
//! One command client at a
//! time: a new connection replaces the old one (closing it); a command client
//! that goes away while the robot is in servo mode makes the robot hold
//! (servo mode left). Usable in-process: [`SimController::spawn`] on port 0
//! gives free ports, [`SimController::command_addr`] tells them.

use core::net::SocketAddr;
use core::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use core::time::Duration;
use std::io::{self, Write};
use std::net::{Shutdown, TcpListener, TcpStream};
use std::sync::{Arc, Mutex, MutexGuard, PoisonError};
use std::thread::{self, JoinHandle};
use std::time::Instant;

use serde_json::Value;
use twinarm_shared::{JAKA_ZU3, JointVector, RobotModel};

use super::cycle_thread::CycledRobot;
use super::joints_tap::JointsTap;
use super::protocol::{Command, ErrorKind, Refusal, reply_json};
#[cfg(doc)]
use super::servo_cycle::ServoCycle;
use super::servo_cycle::{DEFAULT_LATE_LIMIT_CYCLES, LateCycles};
use super::sim_robot::SimRobot;
use super::splitter::{ObjectReader, ReadError};
use super::status::RobotStatus;

/// How often the acceptors and handlers look at the stop flag.
const POLL: Duration = Duration::from_millis(5);
/// How long a handler blocks in one read.
const READ_SLICE: Duration = Duration::from_millis(50);

/// Where and what the emulator serves.
#[derive(Clone, Debug)]
pub struct SimControllerConfig {
    /// Command port address (port 0: any free port).
    pub command_addr: SocketAddr,
    /// Status stream address (port 0: any free port).
    pub status_addr: SocketAddr,
    /// The robot's joint and velocity limits.
    pub model: RobotModel,
    /// Joints at start.
    pub start: JointVector,
    /// Status message period.
    pub status_period: Duration,
    /// In servo mode, more consecutive controller cycles than this with no
    /// new `servo_j` is a stream fault (default
    /// [`DEFAULT_LATE_LIMIT_CYCLES`]: 12 cycles, 96 ms).
    pub late_limit_cycles: u32,
    /// Where the robot's measured joints are published after every cycle
    /// (none: nowhere), for the emulated cell's world.
    pub joints_tap: Option<Arc<JointsTap>>,
}

impl SimControllerConfig {
    /// Loopback on `command_port` and `status_port` with the built-in JAKA Zu3,
    /// at zero joints, status every 8 ms, a stream fault after
    /// [`DEFAULT_LATE_LIMIT_CYCLES`] consecutive late cycles.
    pub fn loopback(command_port: u16, status_port: u16) -> Self {
        Self {
            command_addr: SocketAddr::from(([127, 0, 0, 1], command_port)),
            status_addr: SocketAddr::from(([127, 0, 0, 1], status_port)),
            model: JAKA_ZU3,
            start: JointVector::ZERO,
            status_period: Duration::from_millis(8),
            late_limit_cycles: DEFAULT_LATE_LIMIT_CYCLES,
            joints_tap: None,
        }
    }
}

#[derive(Debug)]
struct Shared {
    robot: CycledRobot,
    /// The status stream's clients (the status thread writes to them).
    status_clients: Mutex<Vec<TcpStream>>,
    stop: AtomicBool,
    /// Number of the current command client (0: none yet).
    generation: AtomicU64,
    /// The current command client, to close it when replaced.
    current: Mutex<Option<TcpStream>>,
    commands: AtomicU64,
    handlers: Mutex<Vec<JoinHandle<()>>>,
    /// Fault injection: refuse the next commands with this refusal.
    refuse: Mutex<Option<(Refusal, u32)>>,
}

fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    // a handler that panicked leaves consistent data behind (every update is one assignment)
    m.lock().unwrap_or_else(PoisonError::into_inner)
}

/// A running emulator; dropping it stops its threads and closes its ports.
#[derive(Debug)]
pub struct SimController {
    command_addr: SocketAddr,
    status_addr: SocketAddr,
    shared: Arc<Shared>,
    threads: Vec<JoinHandle<()>>,
}

impl SimController {
    /// Binds both ports and starts serving.
    pub fn spawn(config: SimControllerConfig) -> io::Result<Self> {
        let commands = TcpListener::bind(config.command_addr)?;
        let status = TcpListener::bind(config.status_addr)?;
        commands.set_nonblocking(true)?;
        status.set_nonblocking(true)?;
        let command_addr = commands.local_addr()?;
        let status_addr = status.local_addr()?;
        let shared = Arc::new(Shared {
            robot: CycledRobot::spawn(
                SimRobot::new(config.model, config.start),
                config.late_limit_cycles,
                config.joints_tap.clone(),
            )?,
            status_clients: Mutex::new(Vec::new()),
            stop: AtomicBool::new(false),
            generation: AtomicU64::new(0),
            current: Mutex::new(None),
            commands: AtomicU64::new(0),
            handlers: Mutex::new(Vec::new()),
            refuse: Mutex::new(None),
        });
        let s1 = Arc::clone(&shared);
        let s2 = Arc::clone(&shared);
        let period = config.status_period;
        let threads = vec![
            thread::Builder::new()
                .name("sim-jaka-accept".into())
                .spawn(move || accept_commands(&commands, &s1))?,
            thread::Builder::new()
                .name("sim-jaka-status".into())
                .spawn(move || serve_status(&status, &s2, period))?,
        ];
        Ok(Self {
            command_addr,
            status_addr,
            shared,
            threads,
        })
    }

    /// The command port's address.
    pub fn command_addr(&self) -> SocketAddr {
        self.command_addr
    }

    /// The command port's address (as [`command_addr`](Self::command_addr)).
    pub fn local_addr(&self) -> SocketAddr {
        self.command_addr
    }

    /// The status stream's address.
    pub fn status_addr(&self) -> SocketAddr {
        self.status_addr
    }

    /// The measured joints after the last cycle.
    pub fn joints(&self) -> JointVector {
        JointVector::from_rad(self.shared.robot.snapshot().joint_actual)
    }

    /// The status after the last cycle, as the stream sends it.
    pub fn status(&self) -> RobotStatus {
        self.shared.robot.status()
    }

    /// True in servo mode.
    pub fn in_servo_mode(&self) -> bool {
        self.shared.robot.snapshot().servo
    }

    /// The servo stream's late cycles since servo mode was last entered.
    pub fn late_cycles(&self) -> LateCycles {
        self.shared.robot.snapshot().late
    }

    /// Commands answered so far (refused ones included).
    pub fn commands_answered(&self) -> u64 {
        self.shared.commands.load(Ordering::Relaxed)
    }

    /// Fault injection: the next `n` commands are refused with `kind` and
    /// `message` (and not carried out), as a controller in error would.
    pub fn refuse_next(&self, n: u32, kind: ErrorKind, message: &str) {
        *lock(&self.shared.refuse) = (n > 0).then(|| (Refusal::new(kind, message), n));
    }

    /// Fault injection: closes the command client's connection as a
    /// controller that drops it would (the robot holds if in servo mode).
    pub fn drop_command_client(&self) {
        let mut current = lock(&self.shared.current);
        if let Some(old) = current.take() {
            let _ = old.shutdown(Shutdown::Both);
        }
        // the handler that sees the close holds the robot only if still current
        self.shared.generation.fetch_add(1, Ordering::SeqCst);
        hold_if_servo(&self.shared, "command connection dropped");
    }
}

impl Drop for SimController {
    fn drop(&mut self) {
        self.shared.stop.store(true, Ordering::SeqCst);
        for t in self.threads.drain(..) {
            let _ = t.join();
        }
        let handlers: Vec<_> = lock(&self.shared.handlers).drain(..).collect();
        for h in handlers {
            let _ = h.join();
        }
    }
}

fn hold_if_servo(shared: &Shared, why: &str) {
    if shared.robot.snapshot().servo && shared.robot.apply(&Command::ServoMove(false)).is_ok() {
        eprintln!("sim-controller: {why} in servo mode: robot holds");
    }
}

fn accept_commands(listener: &TcpListener, shared: &Arc<Shared>) {
    while !shared.stop.load(Ordering::SeqCst) {
        match listener.accept() {
            Ok((stream, peer)) => {
                if let Err(e) = start_client(stream, shared) {
                    eprintln!("sim-controller: command client {peer} refused: {e}");
                }
            }
            Err(e) if e.kind() == io::ErrorKind::WouldBlock => thread::sleep(POLL),
            Err(e) => {
                eprintln!("sim-controller: accept failed: {e}");
                thread::sleep(POLL);
            }
        }
    }
}

fn start_client(stream: TcpStream, shared: &Arc<Shared>) -> io::Result<()> {
    stream.set_nonblocking(false)?;
    stream.set_nodelay(true)?;
    stream.set_read_timeout(Some(READ_SLICE))?;
    let keep = stream.try_clone()?;
    let generation = {
        let mut current = lock(&shared.current);
        if let Some(old) = current.replace(keep) {
            // only one client: the new one replaces the old
            let _ = old.shutdown(Shutdown::Both);
            hold_if_servo(shared, "command client replaced");
        }
        shared.generation.fetch_add(1, Ordering::SeqCst) + 1
    };
    let s = Arc::clone(shared);
    let h = thread::Builder::new()
        .name("sim-jaka-client".into())
        .spawn(move || serve_client(stream, generation, &s))?;
    let mut handlers = lock(&shared.handlers);
    handlers.retain(|h| !h.is_finished());
    handlers.push(h);
    Ok(())
}

fn serve_client(mut stream: TcpStream, generation: u64, shared: &Shared) {
    let mut reader = ObjectReader::default();
    let why = loop {
        if shared.stop.load(Ordering::SeqCst) {
            break "emulator stopping";
        }
        let reply = match reader.next_object(&mut stream, Instant::now() + READ_SLICE) {
            Ok(bytes) => answer(&bytes, shared),
            Err(ReadError::TimedOut) => continue,
            Err(ReadError::Split(e)) => {
                reply_json("", Err(&Refusal::new(ErrorKind::CallFailed, format!("Exception: {e}"))))
            }
            Err(ReadError::Closed { .. }) => break "command client disconnected",
            Err(ReadError::Io(_)) => break "command connection failed",
        };
        shared.commands.fetch_add(1, Ordering::Relaxed);
        let Ok(bytes) = serde_json::to_vec(&reply) else {
            continue;
        };
        if stream.write_all(&bytes).is_err() {
            break "command connection failed";
        }
    };
    if shared.generation.load(Ordering::SeqCst) == generation {
        hold_if_servo(shared, why);
    }
}

fn answer(bytes: &[u8], shared: &Shared) -> Value {
    match Command::from_json(bytes) {
        Ok(cmd) => {
            {
                let mut refuse = lock(&shared.refuse);
                if let Some((refusal, n)) = refuse.as_mut() {
                    let reply = reply_json(cmd.name(), Err(refusal));
                    *n -= 1;
                    if *n == 0 {
                        *refuse = None;
                    }
                    return reply;
                }
            }
            match shared.robot.apply(&cmd) {
                Ok(fields) => reply_json(cmd.name(), Ok(fields)),
                Err(r) => reply_json(cmd.name(), Err(&r)),
            }
        }
        Err(e) => {
            let name = serde_json::from_slice::<Value>(bytes)
                .ok()
                .and_then(|v| v.get("cmdName").and_then(Value::as_str).map(str::to_string))
                .unwrap_or_default();
            reply_json(
                &name,
                Err(&Refusal::new(ErrorKind::CallFailed, format!("Exception: {e}"))),
            )
        }
    }
}

/// Writes the status of the last cycle to every status client (a client
/// whose write fails is dropped).
fn send_status(shared: &Shared) {
    let mut clients = lock(&shared.status_clients);
    if clients.is_empty() {
        return;
    }
    let status = shared.robot.status();
    if let Ok(bytes) = serde_json::to_vec(&status.to_json()) {
        clients.retain_mut(|c| c.write_all(&bytes).is_ok());
    }
}

fn serve_status(listener: &TcpListener, shared: &Shared, period: Duration) {
    let mut next = Instant::now();
    while !shared.stop.load(Ordering::SeqCst) {
        while let Ok((s, _)) = listener.accept() {
            let ok = s.set_nonblocking(false).is_ok()
                && s.set_nodelay(true).is_ok()
                && s.set_write_timeout(Some(Duration::from_millis(100))).is_ok();
            if ok {
                lock(&shared.status_clients).push(s);
            }
        }
        send_status(shared);
        next += period;
        let now = Instant::now();
        if next > now {
            thread::sleep((next - now).min(POLL.max(period)));
        } else {
            next = now;
        }
    }
}
