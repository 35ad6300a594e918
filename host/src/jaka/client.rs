//! The JAKA controller client: blocking calls on the command port, one reply
//! per command, each within the reply timeout. Joint targets are checked
//! against the robot model before they are sent (limits, and for `servo_j`
//! the joint speed over one servo period), so the robot is never commanded
//! beyond them even by a controller that would accept it.
//!
//! Controlled stop: a watchdog thread leaves servo mode and stops the program
//! when a servo stream stops (no `servo_j` for [`Timeouts::servo_watchdog`]),
//! and dropping the client in servo mode does the same.

use core::net::SocketAddr;
use core::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use core::time::Duration;
use std::io::Write;
use std::net::TcpStream;
use std::sync::{Arc, Mutex, MutexGuard, PoisonError, TryLockError};
use std::thread::{self, JoinHandle};
use std::time::Instant;

use serde_json::Value;
use twinarm_shared::{JointVector, RobotModel};

use super::error::JakaError;
use super::protocol::{Command, ErrorKind, Reply, ReplyHead, SERVO_TICK_S, deg_to_rad, rad_to_deg, six};
use super::splitter::ObjectReader;

/// Timeouts of a client.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Timeouts {
    /// To make the TCP connection.
    pub connect: Duration,
    /// For each reply.
    pub reply: Duration,
    /// A servo stream with no `servo_j` for this long is stopped.
    pub servo_watchdog: Duration,
}

impl Default for Timeouts {
    /// 2 s to connect, 500 ms per reply, 100 ms (12 servo periods) of servo silence.
    fn default() -> Self {
        Self {
            connect: Duration::from_secs(2),
            reply: Duration::from_millis(500),
            servo_watchdog: Duration::from_millis(100),
        }
    }
}

/// Power and enable state (`get_robot_state`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
pub struct RobotState {
    /// `"power":"powered_on"`.
    pub powered_on: bool,
    /// `"enable":"robot_enabled"`.
    pub enabled: bool,
}

#[derive(Debug)]
struct Conn {
    addr: SocketAddr,
    stream: TcpStream,
    reader: ObjectReader,
    /// The last reply's bytes (its buffer kept from one reply to the next).
    reply: Vec<u8>,
    reply_timeout: Duration,
    broken: bool,
    /// The last servo target sent (the start of the next one's speed check).
    servo_target: JointVector,
}

/// The servo stream's state the watchdog reads without the connection's lock.
#[derive(Debug)]
struct Stream {
    /// In servo mode (set by the streaming thread, cleared by a stop or the watchdog).
    servo: AtomicBool,
    /// When the last `servo_j` (or the entry to servo mode) was sent, nanoseconds since `epoch`.
    last_servo_ns: AtomicU64,
    epoch: Instant,
}

impl Stream {
    fn mark(&self) {
        let ns = u64::try_from(self.epoch.elapsed().as_nanos()).unwrap_or(u64::MAX);
        self.last_servo_ns.store(ns, Ordering::Release);
    }

    fn silent_for(&self) -> Duration {
        let since = Duration::from_nanos(self.last_servo_ns.load(Ordering::Acquire));
        self.epoch.elapsed().saturating_sub(since)
    }
}

/// Longest `servo_j` line: the fixed text, six joints of at most 24
/// characters each with their commas, the step count.
const SERVO_J_MAX: usize = 256;

/// Writes `servo_j` to `q` (absolute, `step_num` ticks) into `buf`, the
/// same JSON object [`Command::to_json`] gives; its length.
fn write_servo_j(buf: &mut [u8; SERVO_J_MAX], q: &JointVector, step_num: u32) -> Result<usize, JakaError> {
    let mut w = std::io::Cursor::new(&mut buf[..]);
    let deg = rad_to_deg(q);
    let written = (|| -> std::io::Result<()> {
        w.write_all(br#"{"cmdName":"servo_j","jointPosition":["#)?;
        for (i, d) in deg.iter().enumerate() {
            if i > 0 {
                w.write_all(b",")?;
            }
            write!(w, "{d:?}")?;
        }
        write!(w, r#"],"relFlag":0,"stepNum":{step_num}}}"#)
    })();
    written.map_err(|e| JakaError::Malformed {
        addr: None,
        what: "command",
        problem: format!("servo_j does not fit {SERVO_J_MAX} bytes: {e}"),
    })?;
    Ok(w.position() as usize)
}

impl Conn {
    /// Sends `bytes` (one command named `name`) and reads its reply into `self.reply`.
    fn exchange(&mut self, bytes: &[u8], name: &'static str) -> Result<(), JakaError> {
        if self.broken {
            return Err(JakaError::Broken { addr: self.addr });
        }
        if let Err(source) = self.stream.write_all(bytes) {
            self.broken = true;
            return Err(JakaError::Io {
                addr: self.addr,
                source,
            });
        }
        let deadline = Instant::now() + self.reply_timeout;
        match self
            .reader
            .next_object_into(&mut self.stream, deadline, &mut self.reply)
        {
            Ok(()) => Ok(()),
            Err(super::splitter::ReadError::TimedOut) => {
                self.broken = true;
                Err(JakaError::Timeout {
                    addr: self.addr,
                    what: format!("reply to {name}"),
                    timeout: self.reply_timeout,
                })
            }
            Err(e) => {
                self.broken = true;
                Err(JakaError::from_read(self.addr, "reply", self.reply_timeout, e))
            }
        }
    }

    fn request(&mut self, cmd: &Command) -> Result<Reply, JakaError> {
        let bytes = serde_json::to_vec(&cmd.to_json()).map_err(|e| JakaError::Malformed {
            addr: None,
            what: "command",
            problem: e.to_string(),
        })?;
        self.exchange(&bytes, cmd.name())?;
        let reply = Reply::from_json(&self.reply).map_err(|e| {
            self.broken = true;
            JakaError::Malformed {
                addr: Some(self.addr),
                what: "reply",
                problem: e.to_string(),
            }
        })?;
        if reply.cmd_name != cmd.name() && !reply.cmd_name.is_empty() {
            self.broken = true;
            return Err(JakaError::Malformed {
                addr: Some(self.addr),
                what: "reply",
                problem: format!("answers `{}`, the command was `{}`", reply.cmd_name, cmd.name()),
            });
        }
        if !reply.is_ok() {
            return Err(JakaError::Refused {
                cmd: cmd.name(),
                kind: ErrorKind::from_code(&reply.error_code),
                code: reply.error_code,
                message: reply.error_msg,
            });
        }
        Ok(reply)
    }

    /// One `servo_j`, written into a fixed buffer and its reply read in
    /// place: no allocation unless the controller refuses it.
    fn servo_j(&mut self, q: &JointVector) -> Result<(), JakaError> {
        let mut line = [0_u8; SERVO_J_MAX];
        let n = write_servo_j(&mut line, q, 1)?;
        self.exchange(&line[..n], "servo_j")?;
        let head = ReplyHead::from_json(&self.reply);
        let head = match head {
            Ok(h) if h.cmd_name.is_empty() || h.cmd_name == "servo_j" => h,
            Ok(h) => {
                let problem = format!("answers `{}`, the command was `servo_j`", h.cmd_name);
                self.broken = true;
                return Err(JakaError::Malformed {
                    addr: Some(self.addr),
                    what: "reply",
                    problem,
                });
            }
            Err(e) => {
                self.broken = true;
                return Err(JakaError::Malformed {
                    addr: Some(self.addr),
                    what: "reply",
                    problem: e.to_string(),
                });
            }
        };
        if !head.is_ok() {
            let code = head.error_code_string();
            return Err(JakaError::Refused {
                cmd: "servo_j",
                kind: ErrorKind::from_code(&code),
                code,
                message: head.error_msg.to_string(),
            });
        }
        Ok(())
    }

    /// Leaves servo mode (if `servo` says it is in it) and stops the program; both are tried.
    fn controlled_stop(&mut self, servo: &AtomicBool) -> Result<(), JakaError> {
        let leave = if servo.swap(false, Ordering::AcqRel) {
            self.request(&Command::ServoMove(false)).map(drop)
        } else {
            Ok(())
        };
        let stop = self.request(&Command::StopProgram).map(drop);
        leave.and(stop)
    }
}

fn lock(m: &Mutex<Conn>) -> MutexGuard<'_, Conn> {
    m.lock().unwrap_or_else(PoisonError::into_inner)
}

/// A connection to the controller's command port.
///
/// One thread streams `servo_j` ([`servo_j`](Self::servo_j)); the servo
/// watchdog reads the stream's state from atomics and takes the
/// connection only with a `try_lock`, when the stream has been silent past
/// its limit; `servo_j` itself takes it with a `try_lock` too, and finding
/// it held (the watchdog leaving servo mode) is
/// [`JakaError::WatchdogStopping`], not a wait. So the streaming thread never
/// waits on the watchdog, nor the watchdog on a request under way.
#[derive(Debug)]
pub struct JakaClient {
    addr: SocketAddr,
    conn: Arc<Mutex<Conn>>,
    stream: Arc<Stream>,
    model: RobotModel,
    stop: Arc<AtomicBool>,
    watchdog: Option<JoinHandle<()>>,
}

impl JakaClient {
    /// Connects to the command port at `addr`; joint targets are checked
    /// against `model`.
    pub fn connect(addr: SocketAddr, timeouts: Timeouts, model: RobotModel) -> Result<Self, JakaError> {
        let tcp = TcpStream::connect_timeout(&addr, timeouts.connect)
            .map_err(|source| JakaError::Connect { addr, source })?;
        tcp.set_nodelay(true).map_err(|source| JakaError::Io { addr, source })?;
        let conn = Arc::new(Mutex::new(Conn {
            addr,
            stream: tcp,
            reader: ObjectReader::default(),
            reply: Vec::with_capacity(4096),
            reply_timeout: timeouts.reply,
            broken: false,
            servo_target: JointVector::ZERO,
        }));
        let stream = Arc::new(Stream {
            servo: AtomicBool::new(false),
            last_servo_ns: AtomicU64::new(0),
            epoch: Instant::now(),
        });
        let stop = Arc::new(AtomicBool::new(false));
        let (c, st, s) = (Arc::clone(&conn), Arc::clone(&stream), Arc::clone(&stop));
        let limit = timeouts.servo_watchdog;
        let watchdog = thread::Builder::new()
            .name("jaka-servo-watchdog".into())
            .spawn(move || watch_servo(&c, &st, &s, limit))
            .map_err(|source| JakaError::Io { addr, source })?;
        Ok(Self {
            addr,
            conn,
            stream,
            model,
            stop,
            watchdog: Some(watchdog),
        })
    }

    /// The controller's address.
    pub fn addr(&self) -> SocketAddr {
        self.addr
    }

    /// Sends `cmd` as it is, with no limit check (diagnostics and tests); the
    /// reply, or the refusal as [`JakaError::Refused`].
    pub fn send_unchecked(&self, cmd: &Command) -> Result<Reply, JakaError> {
        lock(&self.conn).request(cmd)
    }

    fn simple(&self, cmd: Command) -> Result<(), JakaError> {
        lock(&self.conn).request(&cmd).map(drop)
    }

    /// `power_on`.
    pub fn power_on(&self) -> Result<(), JakaError> {
        self.simple(Command::PowerOn)
    }

    /// `power_off`.
    pub fn power_off(&self) -> Result<(), JakaError> {
        self.simple(Command::PowerOff)
    }

    /// `enable_robot`.
    pub fn enable(&self) -> Result<(), JakaError> {
        self.simple(Command::EnableRobot)
    }

    /// `disable_robot`.
    pub fn disable(&self) -> Result<(), JakaError> {
        self.simple(Command::DisableRobot)
    }

    /// `clear_error`.
    pub fn clear_error(&self) -> Result<(), JakaError> {
        self.simple(Command::ClearError)
    }

    /// Measured joints (`get_joint_pos`).
    pub fn joints(&self) -> Result<JointVector, JakaError> {
        let addr = self.addr();
        let reply = lock(&self.conn)
            .request(&Command::GetJointPos)
            .map_err(|e| e.at(addr))?;
        reply
            .fields
            .get("joint_pos")
            .and_then(six)
            .map(|d| deg_to_rad(&d))
            .ok_or_else(|| JakaError::Malformed {
                addr: None,
                what: "reply to get_joint_pos",
                problem: "`joint_pos` is missing or not 6 finite numbers".into(),
            })
            .map_err(|e| e.at(addr))
    }

    /// Power and enable state (`get_robot_state`).
    pub fn state(&self) -> Result<RobotState, JakaError> {
        let reply = lock(&self.conn).request(&Command::GetRobotState)?;
        let field = |name: &'static str, on: &str, off: &str| match reply.fields.get(name).and_then(Value::as_str) {
            Some(v) if v == on => Ok(true),
            Some(v) if v == off => Ok(false),
            _ => Err(JakaError::Malformed {
                addr: None,
                what: "reply to get_robot_state",
                problem: format!("`{name}` is not \"{on}\" or \"{off}\""),
            }),
        };
        let addr = self.addr();
        Ok(RobotState {
            powered_on: field("power", "powered_on", "powered_off").map_err(|e| e.at(addr))?,
            enabled: field("enable", "robot_enabled", "robot_disabled").map_err(|e| e.at(addr))?,
        })
    }

    /// Enters servo mode; the next `servo_j`'s speed is checked from the joints now.
    pub fn enter_servo(&self) -> Result<(), JakaError> {
        let q = self.joints()?;
        let mut c = lock(&self.conn);
        c.request(&Command::ServoMove(true))?;
        c.servo_target = q;
        self.stream.mark();
        self.stream.servo.store(true, Ordering::Release);
        Ok(())
    }

    /// True while the client holds the controller in servo mode (false once
    /// the servo watchdog or a stop left it); never waits.
    pub fn in_servo_mode(&self) -> bool {
        self.stream.servo.load(Ordering::Acquire)
    }

    /// Leaves servo mode.
    pub fn leave_servo(&self) -> Result<(), JakaError> {
        let mut c = lock(&self.conn);
        self.stream.servo.store(false, Ordering::Release);
        c.request(&Command::ServoMove(false)).map(drop)
    }

    fn check(&self, q: &JointVector) -> Result<(), JakaError> {
        if !q.is_finite() {
            return Err(JakaError::BeyondLimits(format!(
                "joint target {:?} is not finite",
                q.rad
            )));
        }
        for (i, (v, j)) in q.rad.iter().zip(self.model.joints.iter()).enumerate() {
            if !(j.lower_rad..=j.upper_rad).contains(v) {
                return Err(JakaError::BeyondLimits(format!(
                    "joint {} target {v} rad is beyond its limits [{}, {}] rad",
                    i + 1,
                    j.lower_rad,
                    j.upper_rad
                )));
            }
        }
        Ok(())
    }

    /// One `servo_j` (absolute, one servo tick of 8 ms): refused before
    /// sending if beyond a limit or faster than a joint's velocity limit from
    /// the previous target. Never waits for the connection: while the servo
    /// watchdog holds it (leaving servo mode) it is
    /// [`JakaError::WatchdogStopping`]. Allocates nothing unless it fails.
    pub fn servo_j(&self, q: &JointVector) -> Result<(), JakaError> {
        self.check(q)?;
        let mut c = match self.conn.try_lock() {
            Ok(c) => c,
            Err(TryLockError::Poisoned(p)) => p.into_inner(),
            Err(TryLockError::WouldBlock) => return Err(JakaError::WatchdogStopping { addr: self.addr }),
        };
        let servo = self.stream.servo.load(Ordering::Acquire);
        for (i, j) in self.model.joints.iter().enumerate() {
            let need = (q.rad[i] - c.servo_target.rad[i]).abs() / SERVO_TICK_S;
            if servo && need > j.velocity_rad_s {
                return Err(JakaError::BeyondLimits(format!(
                    "joint {} would need {need} rad/s over one servo period, its limit is {} rad/s",
                    i + 1,
                    j.velocity_rad_s
                )));
            }
        }
        c.servo_j(q)?;
        c.servo_target = *q;
        self.stream.mark();
        Ok(())
    }

    /// `joint_move` to `q` at `speed_rad_s` (capped per joint by the
    /// controller), refused before sending if beyond a limit.
    pub fn joint_move(&self, q: &JointVector, speed_rad_s: f32, accel_rad_s2: f32) -> Result<(), JakaError> {
        self.check(q)?;
        self.simple(Command::JointMove {
            joints: *q,
            speed_rad_s,
            accel_rad_s2,
        })
    }

    /// Controlled stop: leaves servo mode if in it, then `stop_program`.
    pub fn stop(&self) -> Result<(), JakaError> {
        lock(&self.conn).controlled_stop(&self.stream.servo)
    }
}

impl Drop for JakaClient {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::SeqCst);
        if let Some(w) = self.watchdog.take() {
            w.thread().unpark();
            let _ = w.join();
        }
        let mut c = lock(&self.conn);
        if self.stream.servo.load(Ordering::Acquire) && !c.broken {
            let _ = c.controlled_stop(&self.stream.servo);
        }
    }
}

/// The servo watchdog: reads the stream's state from atomics; takes the
/// connection (never waiting for it) only to stop a stream silent past `limit`.
fn watch_servo(conn: &Mutex<Conn>, stream: &Stream, stop: &AtomicBool, limit: Duration) {
    let poll = (limit / 4).max(Duration::from_millis(1));
    while !stop.load(Ordering::SeqCst) {
        thread::park_timeout(poll);
        if !stream.servo.load(Ordering::Acquire) || stream.silent_for() <= limit {
            continue;
        }
        // held: a request is under way (a servo_j waiting for its reply is not a silent stream)
        let mut c = match conn.try_lock() {
            Ok(c) => c,
            Err(TryLockError::Poisoned(p)) => p.into_inner(),
            Err(TryLockError::WouldBlock) => continue,
        };
        let silent = stream.silent_for();
        if c.broken || !stream.servo.load(Ordering::Acquire) || silent <= limit {
            continue;
        }
        let result = c.controlled_stop(&stream.servo);
        drop(c);
        eprintln!(
            "jaka link: no servo_j for {} ms (watchdog {} ms): controlled stop {}",
            silent.as_millis(),
            limit.as_millis(),
            match result {
                Ok(()) => "sent".to_string(),
                Err(e) => format!("failed: {e}"),
            }
        );
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]

    use super::*;
    use proptest::prelude::*;

    proptest! {
        #[test]
        fn the_fixed_buffer_servo_j_is_the_command_the_controller_reads(
            rad in proptest::array::uniform6(-7.0f32..7.0),
            tiny in proptest::array::uniform6(-1e-30f32..1e-30),
            step_num in 1u32..,
        ) {
            for q in [JointVector::from_rad(rad), JointVector::from_rad(tiny)] {
                let mut buf = [0_u8; SERVO_J_MAX];
                let n = write_servo_j(&mut buf, &q, step_num).unwrap();
                let reference = serde_json::to_vec(&Command::ServoJ { joints: q, step_num }.to_json()).unwrap();
                // the same object as serde_json's text of the command, number for number as read
                let line: serde_json::Value = serde_json::from_slice(&buf[..n]).unwrap();
                prop_assert_eq!(line, serde_json::from_slice::<serde_json::Value>(&reference).unwrap());
                prop_assert_eq!(Command::from_json(&buf[..n]).unwrap(), Command::from_json(&reference).unwrap());
            }
        }
    }

    #[test]
    fn the_longest_servo_j_fits_its_buffer() {
        let q = JointVector::from_rad([-1.234_567_9e-20_f32; 6]);
        let mut buf = [0_u8; SERVO_J_MAX];
        let n = write_servo_j(&mut buf, &q, u32::MAX).unwrap();
        assert!(n < SERVO_J_MAX, "{n}");
    }
}
