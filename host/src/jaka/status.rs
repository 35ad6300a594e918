//! The status stream on port 10000: the controller pushes one JSON object per
//! period (field names as in docs/cell-facts.md; joints in degrees on the wire, radians
//! here). [`StatusReader`] reads it.

use core::net::SocketAddr;
use core::time::Duration;
use std::net::TcpStream;
use std::time::Instant;

use serde_json::{Value, json};
use twinarm_shared::JointVector;

use super::error::JakaError;
use super::loose_json::{Loose, for_each_field};
use super::protocol::{deg_to_rad, rad_to_deg};
use super::splitter::ObjectReader;

/// One status message.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct RobotStatus {
    /// `errcode` (0 = no error).
    pub errcode: i64,
    /// `errmsg`.
    pub errmsg: String,
    /// `joint_actual_position`: measured joints.
    pub joint_actual: JointVector,
    /// `joint_position`: commanded joints.
    pub joint_command: JointVector,
    /// `powered_on`.
    pub powered_on: bool,
    /// `enabled`.
    pub enabled: bool,
    /// `inpos`: the commanded motion is finished.
    pub inpos: bool,
    /// `emergency_stop`.
    pub emergency_stop: bool,
    /// `protective_stop`.
    pub protective_stop: bool,
    /// `on_soft_limit`.
    pub on_soft_limit: bool,
    /// The servo stream's timing (`servo_late_cycles` and the fields beside
    /// it): this project's emulator reports it; a real controller does not.
    pub servo_timing: Option<ServoTiming>,
}

/// The servo stream's timing as the controller counted it since servo mode
/// was last entered (the emulator's status fields `servo_late_cycles`,
/// `servo_max_consecutive_late`, `servo_late_limit`,
/// `servo_replaced_targets`, `controller_overruns`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize)]
pub struct ServoTiming {
    /// Controller cycles with no new `servo_j` target (the last one held).
    pub late_cycles: u64,
    /// The longest run of consecutive late cycles.
    pub max_consecutive_late: u32,
    /// Consecutive late cycles beyond this are a stream fault.
    pub late_limit: u32,
    /// Targets a newer one replaced before a cycle took them.
    pub replaced_targets: u64,
    /// Cycles the controller itself started a period or more late.
    pub controller_overruns: u64,
}

fn malformed(problem: String) -> JakaError {
    JakaError::Malformed {
        addr: None,
        what: "status message",
        problem,
    }
}

fn count(v: Option<&Loose<'_>>, name: &'static str) -> Result<u64, JakaError> {
    match v {
        None => Ok(0),
        Some(v) => v
            .as_u64()
            .ok_or_else(|| malformed(format!("`{name}` is not a non-negative integer"))),
    }
}

/// The status message's fields this reader looks at, borrowed from its bytes.
#[derive(Default)]
struct Fields<'a> {
    errcode: Option<Loose<'a>>,
    errmsg: Option<Loose<'a>>,
    joint_actual: Option<Loose<'a>>,
    joint_command: Option<Loose<'a>>,
    powered_on: Option<Loose<'a>>,
    enabled: Option<Loose<'a>>,
    inpos: Option<Loose<'a>>,
    emergency_stop: Option<Loose<'a>>,
    protective_stop: Option<Loose<'a>>,
    on_soft_limit: Option<Loose<'a>>,
    late_cycles: Option<Loose<'a>>,
    max_consecutive_late: Option<Loose<'a>>,
    late_limit: Option<Loose<'a>>,
    replaced_targets: Option<Loose<'a>>,
    controller_overruns: Option<Loose<'a>>,
}

impl Fields<'_> {
    fn servo_timing(&self) -> Result<Option<ServoTiming>, JakaError> {
        if self.late_cycles.is_none() {
            return Ok(None);
        }
        let small = |v: Option<&Loose<'_>>, name: &'static str| -> Result<u32, JakaError> {
            u32::try_from(count(v, name)?).map_err(|_| malformed(format!("`{name}` is beyond 32 bits")))
        };
        Ok(Some(ServoTiming {
            late_cycles: count(self.late_cycles.as_ref(), "servo_late_cycles")?,
            max_consecutive_late: small(self.max_consecutive_late.as_ref(), "servo_max_consecutive_late")?,
            late_limit: small(self.late_limit.as_ref(), "servo_late_limit")?,
            replaced_targets: count(self.replaced_targets.as_ref(), "servo_replaced_targets")?,
            controller_overruns: count(self.controller_overruns.as_ref(), "controller_overruns")?,
        }))
    }
}

/// Flags read as 0/1 numbers or booleans.
fn flag(v: Option<&Loose<'_>>, name: &'static str) -> Result<bool, JakaError> {
    match v {
        Some(Loose::Bool(b)) => Ok(*b),
        Some(n @ (Loose::U64(_) | Loose::I64(_) | Loose::F64(_))) => Ok(n.as_f64().is_some_and(|f| f != 0.0)),
        None => Ok(false),
        Some(_) => Err(malformed(format!("`{name}` is not a flag"))),
    }
}

fn joints(v: Option<&Loose<'_>>, name: &'static str) -> Result<JointVector, JakaError> {
    v.and_then(Loose::six)
        .map(|d| deg_to_rad(&d))
        .ok_or_else(|| malformed(format!("`{name}` is missing or not 6 finite numbers")))
}

impl RobotStatus {
    /// The message as the controller sends it.
    pub fn to_json(&self) -> Value {
        let b = |x: bool| i32::from(x);
        let mut v = json!({
            "len": 0,
            "errcode": self.errcode,
            "errmsg": self.errmsg,
            "joint_actual_position": rad_to_deg(&self.joint_actual),
            "joint_position": rad_to_deg(&self.joint_command),
            "powered_on": b(self.powered_on),
            "enabled": self.enabled,
            "inpos": self.inpos,
            "emergency_stop": b(self.emergency_stop),
            "protective_stop": b(self.protective_stop),
            "on_soft_limit": b(self.on_soft_limit),
        });
        if let (Some(t), Value::Object(o)) = (self.servo_timing, &mut v) {
            o.insert("servo_late_cycles".into(), t.late_cycles.into());
            o.insert("servo_max_consecutive_late".into(), t.max_consecutive_late.into());
            o.insert("servo_late_limit".into(), t.late_limit.into());
            o.insert("servo_replaced_targets".into(), t.replaced_targets.into());
            o.insert("controller_overruns".into(), t.controller_overruns.into());
        }
        v
    }

    /// Reads a status message (allocating nothing unless its `errmsg` is not empty).
    pub fn from_json(bytes: &[u8]) -> Result<Self, JakaError> {
        let mut f = Fields::default();
        for_each_field(bytes, |name, v| {
            let slot = match name {
                "errcode" => &mut f.errcode,
                "errmsg" => &mut f.errmsg,
                "joint_actual_position" => &mut f.joint_actual,
                "joint_position" => &mut f.joint_command,
                "powered_on" => &mut f.powered_on,
                "enabled" => &mut f.enabled,
                "inpos" => &mut f.inpos,
                "emergency_stop" => &mut f.emergency_stop,
                "protective_stop" => &mut f.protective_stop,
                "on_soft_limit" => &mut f.on_soft_limit,
                "servo_late_cycles" => &mut f.late_cycles,
                "servo_max_consecutive_late" => &mut f.max_consecutive_late,
                "servo_late_limit" => &mut f.late_limit,
                "servo_replaced_targets" => &mut f.replaced_targets,
                "controller_overruns" => &mut f.controller_overruns,
                _ => return,
            };
            *slot = Some(v);
        })
        .map_err(|e| malformed(e.to_string()))?;
        Ok(Self {
            errcode: f.errcode.as_ref().and_then(Loose::as_i64).unwrap_or(0),
            errmsg: f.errmsg.as_ref().and_then(Loose::as_str).unwrap_or("").to_string(),
            joint_actual: joints(f.joint_actual.as_ref(), "joint_actual_position")?,
            joint_command: joints(f.joint_command.as_ref(), "joint_position")?,
            powered_on: flag(f.powered_on.as_ref(), "powered_on")?,
            enabled: flag(f.enabled.as_ref(), "enabled")?,
            inpos: flag(f.inpos.as_ref(), "inpos")?,
            emergency_stop: flag(f.emergency_stop.as_ref(), "emergency_stop")?,
            protective_stop: flag(f.protective_stop.as_ref(), "protective_stop")?,
            on_soft_limit: flag(f.on_soft_limit.as_ref(), "on_soft_limit")?,
            servo_timing: f.servo_timing()?,
        })
    }
}

/// Reads the status stream, one message per call.
#[derive(Debug)]
pub struct StatusReader {
    addr: SocketAddr,
    stream: TcpStream,
    reader: ObjectReader,
    timeout: Duration,
}

impl StatusReader {
    /// Connects to the status port at `addr`; each [`next_status`](Self::next_status) waits
    /// at most `timeout`.
    pub fn connect(addr: SocketAddr, timeout: Duration) -> Result<Self, JakaError> {
        let stream =
            TcpStream::connect_timeout(&addr, timeout).map_err(|source| JakaError::Connect { addr, source })?;
        stream
            .set_read_timeout(Some(timeout))
            .map_err(|source| JakaError::Io { addr, source })?;
        Ok(Self {
            addr,
            stream,
            reader: ObjectReader::default(),
            timeout,
        })
    }

    /// The next status message, within the timeout however its bytes come.
    pub fn next_status(&mut self) -> Result<RobotStatus, JakaError> {
        match self.reader.next_object(&mut self.stream, Instant::now() + self.timeout) {
            Ok(bytes) => RobotStatus::from_json(&bytes).map_err(|e| e.at(self.addr)),
            Err(e) => Err(JakaError::from_read(self.addr, "status message", self.timeout, e)),
        }
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]

    use super::*;

    #[test]
    fn status_round_trips_through_degrees() {
        let s = RobotStatus {
            errcode: 0,
            errmsg: String::new(),
            joint_actual: JointVector::from_rad([0.1, 1.2, -0.3, 0.0, 2.0, -3.0]),
            joint_command: JointVector::from_rad([0.1, 1.2, -0.3, 0.0, 2.0, -3.1]),
            powered_on: true,
            enabled: true,
            inpos: false,
            emergency_stop: false,
            protective_stop: false,
            on_soft_limit: false,
            servo_timing: Some(ServoTiming {
                late_cycles: 7,
                max_consecutive_late: 3,
                late_limit: 12,
                replaced_targets: 1,
                controller_overruns: 0,
            }),
        };
        let v = s.to_json();
        assert_eq!(v["servo_late_cycles"].as_u64(), Some(7));
        assert!((v["joint_actual_position"][1].as_f64().unwrap() - 1.2f64.to_degrees()).abs() < 1e-3);
        let back = RobotStatus::from_json(&serde_json::to_vec(&v).unwrap()).unwrap();
        assert!(back.joint_actual.max_abs_diff_rad(&s.joint_actual) < 1e-6);
        assert_eq!((back.powered_on, back.enabled, back.inpos), (true, true, false));
        assert_eq!(back.servo_timing, s.servo_timing);
    }

    #[test]
    fn a_status_without_servo_timing_has_none_and_a_bad_count_is_refused_by_name() {
        let base = r#""errcode":0,"joint_actual_position":[0,0,0,0,0,0],"joint_position":[0,0,0,0,0,0]"#;
        let s = RobotStatus::from_json(format!("{{{base}}}").as_bytes()).unwrap();
        assert_eq!(s.servo_timing, None);
        let e = RobotStatus::from_json(format!("{{{base},\"servo_late_cycles\":-3}}").as_bytes())
            .unwrap_err()
            .to_string();
        assert!(e.contains("servo_late_cycles"), "{e}");
    }

    #[test]
    fn a_status_with_joints_infinite_as_f32_is_refused_by_name() {
        let e = RobotStatus::from_json(
            br#"{"errcode":0,"joint_actual_position":[0,0,0,0,0,0],"joint_position":[0,1e300,0,0,0,0]}"#,
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("joint_position") && e.contains("finite"), "{e}");
    }

    #[test]
    fn a_status_without_joints_is_refused_by_name() {
        let e = RobotStatus::from_json(br#"{"errcode":0,"joint_position":[0,0,0,0,0,0]}"#)
            .unwrap_err()
            .to_string();
        assert!(e.contains("joint_actual_position"), "{e}");
    }
}
