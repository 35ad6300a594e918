//! The JAKA controller's command protocol (docs/cell-facts.md, "The JAKA
//! controller's TCP protocol"): JSON commands on
//! port 10001 with `cmdName`, replies with `errorCode` as a string ("0" is
//! success) and `errorMsg`. Degrees and millimetres exist only here: a
//! [`Command`] is built from radians and encodes degrees, a reply's degrees
//! are decoded to radians.

use std::borrow::Cow;

use serde_json::{Map, Value, json};

use super::loose_json::{Loose, for_each_field};
use twinarm_shared::{JOINT_COUNT, JointVector};

/// Port of the command connection.
pub const COMMAND_PORT: u16 = 10001;
/// Port of the status stream.
pub const STATUS_PORT: u16 = 10000;
/// One servo tick of the controller, seconds (servo period = `stepNum` ticks).
pub const SERVO_TICK_S: f32 = 0.008;

/// Radians to the protocol's degrees.
pub fn rad_to_deg(q: &JointVector) -> [f64; JOINT_COUNT] {
    q.rad.map(|r| f64::from(r).to_degrees())
}

/// The protocol's degrees to radians.
pub fn deg_to_rad(deg: &[f64; JOINT_COUNT]) -> JointVector {
    JointVector::from_rad(deg.map(|d| d.to_radians() as f32))
}

/// A command to the controller.
#[derive(Clone, Debug, PartialEq)]
pub enum Command {
    /// `power_on`.
    PowerOn,
    /// `power_off`.
    PowerOff,
    /// `enable_robot`.
    EnableRobot,
    /// `disable_robot`.
    DisableRobot,
    /// `clear_error`.
    ClearError,
    /// `get_robot_state`: reply has `power` and `enable`.
    GetRobotState,
    /// `get_joint_pos`: reply has `joint_pos`, degrees.
    GetJointPos,
    /// `stop_program`: stops the motion in progress.
    StopProgram,
    /// `servo_move`: enter (`true`, relFlag 1) or leave (relFlag 0) servo mode.
    ServoMove(bool),
    /// `servo_j` absolute (relFlag 0): reach `joints` in `step_num` servo ticks.
    ServoJ {
        /// Target joints.
        joints: JointVector,
        /// Servo period in ticks of [`SERVO_TICK_S`], at least 1.
        step_num: u32,
    },
    /// `joint_move` absolute (relFlag 0).
    JointMove {
        /// Target joints.
        joints: JointVector,
        /// Joint speed, rad/s.
        speed_rad_s: f32,
        /// Joint acceleration, rad/s^2.
        accel_rad_s2: f32,
    },
}

/// A command the controller cannot read.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum CommandError {
    /// Not JSON, or not an object.
    #[error("not a JSON object: {0}")]
    NotJson(String),
    /// No string `cmdName`.
    #[error("no cmdName string")]
    NoCmdName,
    /// A `cmdName` the controller does not know.
    #[error("unknown cmdName `{0}`")]
    Unknown(String),
    /// A field missing or of the wrong type.
    #[error("{cmd}: field `{field}` {problem}")]
    BadField {
        /// The command.
        cmd: &'static str,
        /// The field.
        field: &'static str,
        /// What is wrong.
        problem: &'static str,
    },
}

fn field<'a>(o: &'a Map<String, Value>, cmd: &'static str, name: &'static str) -> Result<&'a Value, CommandError> {
    o.get(name).ok_or(CommandError::BadField {
        cmd,
        field: name,
        problem: "is missing",
    })
}

fn number(o: &Map<String, Value>, cmd: &'static str, name: &'static str) -> Result<f64, CommandError> {
    let v = field(o, cmd, name)?.as_f64().ok_or(CommandError::BadField {
        cmd,
        field: name,
        problem: "is not a number",
    })?;
    if !v.is_finite() {
        return Err(CommandError::BadField {
            cmd,
            field: name,
            problem: "is not finite",
        });
    }
    Ok(v)
}

/// Six joint angles in degrees from an array field, each finite also as the
/// `f32` radians it becomes (1e300 degrees is a finite `f64`, not a joint).
pub(crate) fn six(v: &Value) -> Option<[f64; JOINT_COUNT]> {
    let a = v.as_array()?;
    if a.len() != JOINT_COUNT {
        return None;
    }
    let mut out = [0.0; JOINT_COUNT];
    for (o, x) in out.iter_mut().zip(a) {
        *o = x
            .as_f64()
            .filter(|f| f.is_finite() && (f.to_radians() as f32).is_finite())?;
    }
    Some(out)
}

fn joints_field(o: &Map<String, Value>, cmd: &'static str) -> Result<JointVector, CommandError> {
    six(field(o, cmd, "jointPosition")?)
        .map(|d| deg_to_rad(&d))
        .ok_or(CommandError::BadField {
            cmd,
            field: "jointPosition",
            problem: "is not 6 finite numbers",
        })
}

fn rel_flag(o: &Map<String, Value>, cmd: &'static str) -> Result<i64, CommandError> {
    field(o, cmd, "relFlag")?.as_i64().ok_or(CommandError::BadField {
        cmd,
        field: "relFlag",
        problem: "is not an integer",
    })
}

impl Command {
    /// The command's `cmdName`.
    pub fn name(&self) -> &'static str {
        match self {
            Self::PowerOn => "power_on",
            Self::PowerOff => "power_off",
            Self::EnableRobot => "enable_robot",
            Self::DisableRobot => "disable_robot",
            Self::ClearError => "clear_error",
            Self::GetRobotState => "get_robot_state",
            Self::GetJointPos => "get_joint_pos",
            Self::StopProgram => "stop_program",
            Self::ServoMove(_) => "servo_move",
            Self::ServoJ { .. } => "servo_j",
            Self::JointMove { .. } => "joint_move",
        }
    }

    /// The command as the controller reads it (degrees).
    pub fn to_json(&self) -> Value {
        match self {
            Self::ServoMove(on) => json!({"cmdName": "servo_move", "relFlag": i32::from(*on)}),
            Self::ServoJ { joints, step_num } => json!({
                "cmdName": "servo_j", "relFlag": 0, "jointPosition": rad_to_deg(joints), "stepNum": step_num
            }),
            Self::JointMove {
                joints,
                speed_rad_s,
                accel_rad_s2,
            } => json!({
                "cmdName": "joint_move", "relFlag": 0, "jointPosition": rad_to_deg(joints),
                "speed": f64::from(*speed_rad_s).to_degrees(), "accel": f64::from(*accel_rad_s2).to_degrees()
            }),
            other => json!({ "cmdName": other.name() }),
        }
    }

    /// Reads a command (the controller's side).
    pub fn from_json(bytes: &[u8]) -> Result<Self, CommandError> {
        let v: Value = serde_json::from_slice(bytes).map_err(|e| CommandError::NotJson(e.to_string()))?;
        let Value::Object(o) = v else {
            return Err(CommandError::NotJson("not an object".into()));
        };
        let name = o
            .get("cmdName")
            .and_then(Value::as_str)
            .ok_or(CommandError::NoCmdName)?;
        Ok(match name {
            "power_on" => Self::PowerOn,
            "power_off" => Self::PowerOff,
            "enable_robot" => Self::EnableRobot,
            "disable_robot" => Self::DisableRobot,
            "clear_error" => Self::ClearError,
            "get_robot_state" => Self::GetRobotState,
            "get_joint_pos" => Self::GetJointPos,
            "stop_program" => Self::StopProgram,
            "servo_move" => match rel_flag(&o, "servo_move")? {
                0 => Self::ServoMove(false),
                1 => Self::ServoMove(true),
                _ => {
                    return Err(CommandError::BadField {
                        cmd: "servo_move",
                        field: "relFlag",
                        problem: "is not 0 or 1",
                    });
                }
            },
            "servo_j" => {
                if rel_flag(&o, "servo_j")? != 0 {
                    return Err(CommandError::BadField {
                        cmd: "servo_j",
                        field: "relFlag",
                        problem: "is not 0 (only absolute servo_j is supported)",
                    });
                }
                let step_num = match o.get("stepNum") {
                    None => 1,
                    Some(v) => v
                        .as_u64()
                        .and_then(|n| u32::try_from(n).ok())
                        .filter(|&n| n >= 1)
                        .ok_or(CommandError::BadField {
                            cmd: "servo_j",
                            field: "stepNum",
                            problem: "is not a positive integer",
                        })?,
                };
                Self::ServoJ {
                    joints: joints_field(&o, "servo_j")?,
                    step_num,
                }
            }
            "joint_move" => {
                if rel_flag(&o, "joint_move")? != 0 {
                    return Err(CommandError::BadField {
                        cmd: "joint_move",
                        field: "relFlag",
                        problem: "is not 0 (only absolute joint_move is supported)",
                    });
                }
                Self::JointMove {
                    joints: joints_field(&o, "joint_move")?,
                    speed_rad_s: number(&o, "joint_move", "speed")?.to_radians() as f32,
                    accel_rad_s2: number(&o, "joint_move", "accel")?.to_radians() as f32,
                }
            }
            other => return Err(CommandError::Unknown(other.to_string())),
        })
    }
}

/// What an error code means (the SDK's `jkerr.h` names; "1" is the TCP
/// guide's generic exception).
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum ErrorKind {
    /// "1" or "2": the call failed (or is not allowed now).
    CallFailed,
    /// "-2": a parameter is invalid (e.g. beyond a joint or speed limit).
    InvalidParameter,
    /// "-5": the emergency stop is pressed.
    EmergencyStop,
    /// "-6": the robot is not powered on.
    NotPowered,
    /// "-7": the robot is not enabled.
    NotEnabled,
    /// "-8": the robot is not in servo mode.
    NotInServoMode,
    /// "-12": the motion went wrong.
    MotionAbnormal,
    /// Any other code.
    Other,
}

impl ErrorKind {
    /// The kind of an `errorCode` string.
    pub fn from_code(code: &str) -> Self {
        match code {
            "1" | "2" => Self::CallFailed,
            "-2" => Self::InvalidParameter,
            "-5" => Self::EmergencyStop,
            "-6" => Self::NotPowered,
            "-7" => Self::NotEnabled,
            "-8" => Self::NotInServoMode,
            "-12" => Self::MotionAbnormal,
            _ => Self::Other,
        }
    }

    /// The `errorCode` string the emulator sends for this kind.
    pub fn code(self) -> &'static str {
        match self {
            Self::CallFailed => "1",
            Self::InvalidParameter => "-2",
            Self::EmergencyStop => "-5",
            Self::NotPowered => "-6",
            Self::NotEnabled => "-7",
            Self::NotInServoMode => "-8",
            Self::MotionAbnormal => "-12",
            Self::Other => "2",
        }
    }
}

/// A refusal: the reply's error code and message.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Refusal {
    /// What the code means.
    pub kind: ErrorKind,
    /// The message for the reply.
    pub message: String,
}

impl Refusal {
    /// A refusal of `kind` saying `message`.
    pub fn new(kind: ErrorKind, message: impl Into<String>) -> Self {
        Self {
            kind,
            message: message.into(),
        }
    }
}

/// A reply as the controller sends it: `cmdName`, `errorCode`, `errorMsg` and
/// the command's own fields.
pub fn reply_json(cmd_name: &str, result: Result<Map<String, Value>, &Refusal>) -> Value {
    let mut o = Map::new();
    o.insert("cmdName".into(), Value::from(cmd_name));
    match result {
        Ok(fields) => {
            o.insert("errorCode".into(), Value::from("0"));
            o.insert("errorMsg".into(), Value::from(""));
            o.extend(fields);
        }
        Err(r) => {
            o.insert("errorCode".into(), Value::from(r.kind.code()));
            o.insert("errorMsg".into(), Value::from(r.message.as_str()));
        }
    }
    Value::Object(o)
}

/// A reply read by the client.
#[derive(Clone, Debug, PartialEq)]
pub struct Reply {
    /// `cmdName`.
    pub cmd_name: String,
    /// `errorCode` ("0" success).
    pub error_code: String,
    /// `errorMsg`.
    pub error_msg: String,
    /// The whole reply.
    pub fields: Map<String, Value>,
}

/// A reply the client cannot read.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum ReplyError {
    /// Not a JSON object.
    #[error("reply is not a JSON object: {0}")]
    NotJson(String),
    /// A field missing or of the wrong type.
    #[error("reply field `{0}` is missing or not a string")]
    BadField(&'static str),
}

impl Reply {
    /// Reads a reply; `errorCode` may be a string (the protocol) or a number.
    pub fn from_json(bytes: &[u8]) -> Result<Self, ReplyError> {
        let v: Value = serde_json::from_slice(bytes).map_err(|e| ReplyError::NotJson(e.to_string()))?;
        let Value::Object(fields) = v else {
            return Err(ReplyError::NotJson("not an object".into()));
        };
        let cmd_name = fields
            .get("cmdName")
            .and_then(Value::as_str)
            .ok_or(ReplyError::BadField("cmdName"))?
            .to_string();
        let error_code = match fields.get("errorCode") {
            Some(Value::String(s)) => s.clone(),
            Some(Value::Number(n)) => n.to_string(),
            _ => return Err(ReplyError::BadField("errorCode")),
        };
        let error_msg = fields.get("errorMsg").and_then(Value::as_str).unwrap_or("").to_string();
        Ok(Self {
            cmd_name,
            error_code,
            error_msg,
            fields,
        })
    }

    /// True for errorCode "0".
    pub fn is_ok(&self) -> bool {
        self.error_code == "0"
    }
}

/// The head of a reply (`cmdName`, `errorCode`, `errorMsg`), borrowed from
/// its bytes: the `servo_j` reply read on every servo step without allocating.
/// The same rules as [`Reply::from_json`].
#[derive(Clone, Debug, PartialEq)]
pub struct ReplyHead<'a> {
    /// `cmdName` (empty: the reply does not say).
    pub cmd_name: Cow<'a, str>,
    /// `errorCode`, a string or a number.
    pub error_code: Loose<'a>,
    /// `errorMsg` (empty if absent).
    pub error_msg: Cow<'a, str>,
}

impl<'a> ReplyHead<'a> {
    /// Reads a reply's head.
    pub fn from_json(bytes: &'a [u8]) -> Result<Self, ReplyError> {
        let (mut cmd_name, mut error_code, mut error_msg) = (None, None, None);
        for_each_field(bytes, |name, v| match name {
            "cmdName" => cmd_name = Some(v),
            "errorCode" => error_code = Some(v),
            "errorMsg" => error_msg = Some(v),
            _ => {}
        })
        .map_err(|e| ReplyError::NotJson(e.to_string()))?;
        let Some(Loose::Str(cmd_name)) = cmd_name else {
            return Err(ReplyError::BadField("cmdName"));
        };
        let error_code = match error_code {
            Some(c @ (Loose::Str(_) | Loose::U64(_) | Loose::I64(_) | Loose::F64(_))) => c,
            _ => return Err(ReplyError::BadField("errorCode")),
        };
        let error_msg = match error_msg {
            Some(Loose::Str(m)) => m,
            _ => Cow::Borrowed(""),
        };
        Ok(Self {
            cmd_name,
            error_code,
            error_msg,
        })
    }

    /// `errorCode` is "0".
    pub fn is_ok(&self) -> bool {
        self.error_code.as_str() == Some("0") || self.error_code.as_u64() == Some(0)
    }

    /// `errorCode` as text (as [`Reply::error_code`]).
    pub fn error_code_string(&self) -> String {
        match &self.error_code {
            Loose::Str(s) => s.to_string(),
            Loose::U64(v) => v.to_string(),
            Loose::I64(v) => v.to_string(),
            Loose::F64(v) => serde_json::Number::from_f64(*v).map_or_else(|| v.to_string(), |n| n.to_string()),
            _ => String::new(),
        }
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]

    use super::*;

    #[test]
    fn servo_j_is_sent_in_degrees_and_read_back_in_radians() {
        let q = JointVector::from_rad([0.0, core::f32::consts::FRAC_PI_2, -1.0, 0.5, 0.0, 3.0]);
        let cmd = Command::ServoJ { joints: q, step_num: 1 };
        let v = cmd.to_json();
        assert_eq!(v["cmdName"], "servo_j");
        assert!((v["jointPosition"][1].as_f64().unwrap() - 90.0).abs() < 1e-4);
        let back = Command::from_json(&serde_json::to_vec(&v).unwrap()).unwrap();
        let Command::ServoJ { joints, step_num } = back else {
            unreachable!("not servo_j")
        };
        assert_eq!(step_num, 1);
        assert!(joints.max_abs_diff_rad(&q) < 1e-6);
    }

    #[test]
    fn every_command_reads_back_as_itself() {
        let q = JointVector::from_rad([0.1, 0.2, 0.3, 0.4, 0.5, 0.6]);
        for c in [
            Command::PowerOn,
            Command::PowerOff,
            Command::EnableRobot,
            Command::DisableRobot,
            Command::ClearError,
            Command::GetRobotState,
            Command::GetJointPos,
            Command::StopProgram,
            Command::ServoMove(true),
            Command::ServoMove(false),
        ] {
            let back = Command::from_json(&serde_json::to_vec(&c.to_json()).unwrap()).unwrap();
            assert_eq!(back, c);
        }
        let m = Command::JointMove {
            joints: q,
            speed_rad_s: 1.0,
            accel_rad_s2: 2.0,
        };
        let Command::JointMove { speed_rad_s, .. } =
            Command::from_json(&serde_json::to_vec(&m.to_json()).unwrap()).unwrap()
        else {
            unreachable!("not joint_move")
        };
        assert!((speed_rad_s - 1.0).abs() < 1e-6);
    }

    #[test]
    fn bad_commands_name_the_problem() {
        assert!(matches!(Command::from_json(b"[1]"), Err(CommandError::NotJson(_))));
        assert_eq!(Command::from_json(b"{\"x\":1}"), Err(CommandError::NoCmdName));
        assert_eq!(
            Command::from_json(b"{\"cmdName\":\"fly\"}"),
            Err(CommandError::Unknown("fly".into()))
        );
        let e = Command::from_json(br#"{"cmdName":"servo_j","relFlag":0,"jointPosition":[1,2,3]}"#)
            .unwrap_err()
            .to_string();
        assert!(e.contains("jointPosition") && e.contains("6 finite numbers"), "{e}");
    }

    #[test]
    fn joints_infinite_as_f32_radians_are_refused() {
        let v: Value = serde_json::from_str("[0, 0, 1e300, 0, 0, 0]").unwrap();
        assert_eq!(six(&v), None);
        let cmd = br#"{"cmdName":"joint_move","relFlag":0,"jointPosition":[1e300,0,0,0,0,0],"speed":1,"accel":1}"#;
        assert!(Command::from_json(cmd).is_err());
        let v: Value = serde_json::from_str("[0, 0, 90, 0, 0, 0]").unwrap();
        assert!(six(&v).is_some());
    }

    #[test]
    fn replies_carry_the_string_error_code() {
        let ok = reply_json("power_on", Ok(Map::new()));
        assert_eq!(ok["errorCode"], "0");
        let r = Refusal::new(ErrorKind::NotInServoMode, "not in servo mode");
        let bad = Reply::from_json(&serde_json::to_vec(&reply_json("servo_j", Err(&r))).unwrap()).unwrap();
        assert_eq!(bad.error_code, "-8");
        assert_eq!(ErrorKind::from_code(&bad.error_code), ErrorKind::NotInServoMode);
        assert!(!bad.is_ok());
        let num = Reply::from_json(br#"{"cmdName":"x","errorCode":1,"errorMsg":"m"}"#).unwrap();
        assert_eq!(num.error_code, "1");
        assert_eq!(
            Reply::from_json(br#"{"cmdName":"x"}"#),
            Err(ReplyError::BadField("errorCode"))
        );
    }
}
