//! `twinarm diag jaka` and `twinarm diag gripper`: connect, read the state,
//! print it as JSON; no motion is commanded.

use core::net::SocketAddr;
use core::time::Duration;
use std::net::ToSocketAddrs;

use serde::Serialize;
use twinarm_shared::{JOINT_COUNT, RobotModel};

use crate::cli::{CmdError, Output};
use crate::gripper::{CTEK_MAP, Gripper, GripperConfig, GripperStatus};
use crate::input::InputError;
use crate::jaka::protocol::rad_to_deg;
use crate::jaka::{JakaClient, RobotStatus, StatusReader, Timeouts};

/// `twinarm diag` subcommands.
#[derive(Debug, clap::Subcommand)]
pub(crate) enum DiagCommand {
    /// Connect to a JAKA controller, read its state and joints (no motion)
    Jaka(DiagJakaArgs),
    /// Read a gripper's registers over Modbus RTU (no motion)
    Gripper(DiagGripperArgs),
}

/// Arguments of `twinarm diag jaka`.
#[derive(Debug, clap::Args)]
pub(crate) struct DiagJakaArgs {
    /// The controller's command port, HOST:PORT (e.g. 192.168.1.100:10001)
    #[arg(long, value_name = "HOST:PORT")]
    addr: String,
    /// Also read one status message from this port on the same host
    #[arg(long, value_name = "PORT")]
    status_port: Option<u16>,
    /// Timeout to connect and for each reply, milliseconds
    #[arg(long, default_value_t = 2000)]
    timeout_ms: u64,
}

/// Arguments of `twinarm diag gripper`.
#[derive(Debug, clap::Args)]
pub(crate) struct DiagGripperArgs {
    /// The gripper's serial port, e.g. /dev/ttyUSB0
    #[arg(long, value_name = "PATH")]
    port: String,
    /// Response timeout per try, milliseconds
    #[arg(long, default_value_t = 200)]
    timeout_ms: u64,
}

#[derive(Debug, Serialize)]
struct JointsJson {
    rad: [f32; JOINT_COUNT],
    deg: [f64; JOINT_COUNT],
}

#[derive(Debug, Serialize)]
struct StatusJson {
    errcode: i64,
    errmsg: String,
    joint_actual: JointsJson,
    joint_command: JointsJson,
    powered_on: bool,
    enabled: bool,
    inpos: bool,
    emergency_stop: bool,
    protective_stop: bool,
    on_soft_limit: bool,
}

impl From<RobotStatus> for StatusJson {
    fn from(s: RobotStatus) -> Self {
        let j = |q: &twinarm_shared::JointVector| JointsJson {
            rad: q.rad,
            deg: rad_to_deg(q),
        };
        Self {
            joint_actual: j(&s.joint_actual),
            joint_command: j(&s.joint_command),
            errcode: s.errcode,
            errmsg: s.errmsg,
            powered_on: s.powered_on,
            enabled: s.enabled,
            inpos: s.inpos,
            emergency_stop: s.emergency_stop,
            protective_stop: s.protective_stop,
            on_soft_limit: s.on_soft_limit,
        }
    }
}

#[derive(Debug, Serialize)]
struct DiagJakaJson {
    addr: String,
    powered_on: bool,
    enabled: bool,
    joints: JointsJson,
    within_limits: bool,
    #[serde(skip_serializing_if = "Option::is_none")]
    status: Option<StatusJson>,
}

#[derive(Debug, Serialize)]
struct RegisterJson {
    name: &'static str,
    address: String,
    value: u32,
}

#[derive(Debug, Serialize)]
struct DiagGripperJson<'a> {
    port: &'a str,
    unit: &'static str,
    status: GripperStatus,
    registers: Vec<RegisterJson>,
}

/// Runs `twinarm diag ...`.
pub(crate) fn run(cmd: &DiagCommand, model: &RobotModel) -> Result<Output, CmdError> {
    match cmd {
        DiagCommand::Jaka(args) => jaka(args, model),
        DiagCommand::Gripper(args) => gripper(args),
    }
}

fn timeout(arg: &'static str, ms: u64) -> Result<Duration, InputError> {
    if ms == 0 || ms > 60_000 {
        return Err(InputError::new(arg, format!("{ms} ms is outside 1 to 60000 ms")));
    }
    Ok(Duration::from_millis(ms))
}

/// `HOST:PORT` to one socket address.
pub(crate) fn socket_addr(arg: &'static str, text: &str) -> Result<SocketAddr, InputError> {
    let mut addrs = text.to_socket_addrs().map_err(|e| {
        InputError::new(
            arg,
            format!("`{text}` is not HOST:PORT with a known host and a port 0-65535 ({e})"),
        )
    })?;
    addrs
        .next()
        .ok_or_else(|| InputError::new(arg, format!("`{text}` resolves to no address")))
}

fn jaka(args: &DiagJakaArgs, model: &RobotModel) -> Result<Output, CmdError> {
    let addr = socket_addr("--addr", &args.addr)?;
    let t = timeout("--timeout-ms", args.timeout_ms)?;
    let timeouts = Timeouts {
        connect: t,
        reply: t,
        ..Timeouts::default()
    };
    let link = |e: crate::jaka::JakaError| CmdError::Link(e.to_string());
    let client = JakaClient::connect(addr, timeouts, *model).map_err(link)?;
    let state = client.state().map_err(link)?;
    let q = client.joints().map_err(link)?;
    let status = match args.status_port {
        Some(port) => {
            let mut reader = StatusReader::connect(SocketAddr::new(addr.ip(), port), t).map_err(link)?;
            Some(StatusJson::from(reader.next_status().map_err(link)?))
        }
        None => None,
    };
    Output::json(
        &DiagJakaJson {
            addr: addr.to_string(),
            powered_on: state.powered_on,
            enabled: state.enabled,
            joints: JointsJson {
                rad: q.rad,
                deg: rad_to_deg(&q),
            },
            within_limits: model.within_limits(&q),
            status,
        },
        0,
    )
}

fn gripper(args: &DiagGripperArgs) -> Result<Output, CmdError> {
    let config = GripperConfig {
        response_timeout: timeout("--timeout-ms", args.timeout_ms)?,
        ..GripperConfig::default()
    };
    let link = |e: crate::gripper::GripperError| CmdError::Link(e.to_string());
    let mut g = Gripper::open(&args.port, config).map_err(link)?;
    let status = g.status().map_err(link)?;
    let mut registers = Vec::new();
    for reg in CTEK_MAP.all() {
        registers.push(RegisterJson {
            name: reg.name,
            address: format!("0x{:04X}", reg.address),
            value: g.read_register(reg).map_err(link)?,
        });
    }
    Output::json(
        &DiagGripperJson {
            port: &args.port,
            unit: CTEK_MAP.unit,
            status,
            registers,
        },
        0,
    )
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]

    use super::*;

    #[test]
    fn addresses_without_a_port_or_with_a_bad_one_are_refused() {
        assert!(socket_addr("--addr", "127.0.0.1:10001").is_ok());
        for bad in ["127.0.0.1", "127.0.0.1:99999", "127.0.0.1:port", ""] {
            let e = socket_addr("--addr", bad).unwrap_err().to_string();
            assert!(e.starts_with("--addr: "), "{e}");
        }
    }
}
