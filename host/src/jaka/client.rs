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
use core::sync::atomic::{AtomicBool, Ordering};
use core::time::Duration;
use std::io::Write;
use std::net::TcpStream;
use std::sync::{Arc, Mutex, MutexGuard, PoisonError};
use std::thread::{self, JoinHandle};
use std::time::Instant;

use serde_json::Value;
use twinarm_shared::{JointVector, RobotModel};

use super::error::JakaError;
use super::protocol::{Command, ErrorKind, Reply, SERVO_TICK_S, deg_to_rad, six};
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
    reply_timeout: Duration,
    broken: bool,
    servo: bool,
    /// The last servo target sent (the start of the next one's speed check).
    servo_target: JointVector,
    last_servo: Instant,
}

impl Conn {
    fn request(&mut self, cmd: &Command) -> Result<Reply, JakaError> {
        if self.broken {
            return Err(JakaError::Broken { addr: self.addr });
        }
        let bytes = serde_json::to_vec(&cmd.to_json()).map_err(|e| JakaError::Malformed {
            addr: None,
            what: "command",
            problem: e.to_string(),
        })?;
        if let Err(source) = self.stream.write_all(&bytes) {
            self.broken = true;
            return Err(JakaError::Io {
                addr: self.addr,
                source,
            });
        }
        let deadline = Instant::now() + self.reply_timeout;
        let raw = match self.reader.next_object(&mut self.stream, deadline) {
            Ok(raw) => raw,
            Err(super::splitter::ReadError::TimedOut) => {
                self.broken = true;
                return Err(JakaError::Timeout {
                    addr: self.addr,
                    what: format!("reply to {}", cmd.name()),
                    timeout: self.reply_timeout,
                });
            }
            Err(e) => {
                self.broken = true;
                return Err(JakaError::from_read(self.addr, "reply", self.reply_timeout, e));
            }
        };
        let reply = Reply::from_json(&raw).map_err(|e| {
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

    /// Leaves servo mode and stops the program; both are tried.
    fn controlled_stop(&mut self) -> Result<(), JakaError> {
        let leave = if self.servo {
            self.request(&Command::ServoMove(false)).map(drop)
        } else {
            Ok(())
        };
        self.servo = false;
        let stop = self.request(&Command::StopProgram).map(drop);
        leave.and(stop)
    }
}

fn lock(m: &Mutex<Conn>) -> MutexGuard<'_, Conn> {
    m.lock().unwrap_or_else(PoisonError::into_inner)
}

/// A connection to the controller's command port.
#[derive(Debug)]
pub struct JakaClient {
    conn: Arc<Mutex<Conn>>,
    model: RobotModel,
    stop: Arc<AtomicBool>,
    watchdog: Option<JoinHandle<()>>,
}

impl JakaClient {
    /// Connects to the command port at `addr`; joint targets are checked
    /// against `model`.
    pub fn connect(addr: SocketAddr, timeouts: Timeouts, model: RobotModel) -> Result<Self, JakaError> {
        let stream = TcpStream::connect_timeout(&addr, timeouts.connect)
            .map_err(|source| JakaError::Connect { addr, source })?;
        stream
            .set_nodelay(true)
            .map_err(|source| JakaError::Io { addr, source })?;
        let conn = Arc::new(Mutex::new(Conn {
            addr,
            stream,
            reader: ObjectReader::default(),
            reply_timeout: timeouts.reply,
            broken: false,
            servo: false,
            servo_target: JointVector::ZERO,
            last_servo: Instant::now(),
        }));
        let stop = Arc::new(AtomicBool::new(false));
        let (c, s) = (Arc::clone(&conn), Arc::clone(&stop));
        let limit = timeouts.servo_watchdog;
        let watchdog = thread::Builder::new()
            .name("jaka-servo-watchdog".into())
            .spawn(move || watch_servo(&c, &s, limit))
            .map_err(|source| JakaError::Io { addr, source })?;
        Ok(Self {
            conn,
            model,
            stop,
            watchdog: Some(watchdog),
        })
    }

    /// The controller's address.
    pub fn addr(&self) -> SocketAddr {
        lock(&self.conn).addr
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
        c.servo = true;
        c.servo_target = q;
        c.last_servo = Instant::now();
        Ok(())
    }

    /// True while the client holds the controller in servo mode (false once
    /// the servo watchdog or a stop left it).
    pub fn in_servo_mode(&self) -> bool {
        lock(&self.conn).servo
    }

    /// Leaves servo mode.
    pub fn leave_servo(&self) -> Result<(), JakaError> {
        let mut c = lock(&self.conn);
        c.servo = false;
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
    /// the previous target.
    pub fn servo_j(&self, q: &JointVector) -> Result<(), JakaError> {
        self.check(q)?;
        let mut c = lock(&self.conn);
        for (i, j) in self.model.joints.iter().enumerate() {
            let need = (q.rad[i] - c.servo_target.rad[i]).abs() / SERVO_TICK_S;
            if c.servo && need > j.velocity_rad_s {
                return Err(JakaError::BeyondLimits(format!(
                    "joint {} would need {need} rad/s over one servo period, its limit is {} rad/s",
                    i + 1,
                    j.velocity_rad_s
                )));
            }
        }
        c.request(&Command::ServoJ {
            joints: *q,
            step_num: 1,
        })?;
        c.servo_target = *q;
        c.last_servo = Instant::now();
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
        lock(&self.conn).controlled_stop()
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
        if c.servo && !c.broken {
            let _ = c.controlled_stop();
        }
    }
}

fn watch_servo(conn: &Mutex<Conn>, stop: &AtomicBool, limit: Duration) {
    let poll = (limit / 4).max(Duration::from_millis(1));
    while !stop.load(Ordering::SeqCst) {
        thread::park_timeout(poll);
        let mut c = lock(conn);
        if c.servo && c.last_servo.elapsed() > limit && !c.broken {
            let silent = c.last_servo.elapsed();
            let result = c.controlled_stop();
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
}
