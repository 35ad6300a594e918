//! Why a JAKA link call failed.

use core::net::SocketAddr;
use core::time::Duration;
use std::io;

use super::protocol::ErrorKind;
use super::splitter::ReadError;

/// A failed call to the controller.
#[derive(Debug, thiserror::Error)]
pub enum JakaError {
    /// The TCP connection could not be made.
    #[error("cannot connect to the JAKA controller at {addr}: {source}")]
    Connect {
        /// The address.
        addr: SocketAddr,
        /// The socket error.
        source: io::Error,
    },
    /// The socket failed after connecting.
    #[error("JAKA controller at {addr}: socket error: {source}")]
    Io {
        /// The address.
        addr: SocketAddr,
        /// The socket error.
        source: io::Error,
    },
    /// No reply within the timeout; the connection is then unusable (a late
    /// reply would be taken for the next one's), so reconnect.
    #[error("JAKA controller at {addr}: no {what} within {timeout:?}")]
    Timeout {
        /// The address.
        addr: SocketAddr,
        /// What was awaited, e.g. `reply to servo_j`.
        what: String,
        /// The timeout.
        timeout: Duration,
    },
    /// The controller closed the connection.
    #[error("JAKA controller at {addr} closed the connection ({pending} bytes of a message cut off)")]
    Disconnected {
        /// The address.
        addr: SocketAddr,
        /// Bytes of an unfinished message.
        pending: usize,
    },
    /// The connection was given up after an earlier timeout or stream error.
    #[error("JAKA controller at {addr}: connection unusable after an earlier error; reconnect")]
    Broken {
        /// The address.
        addr: SocketAddr,
    },
    /// A message that is not what the protocol says.
    #[error("malformed {what} from the JAKA controller{}: {problem}", at_addr(.addr))]
    Malformed {
        /// The controller's address, when known where the message was read.
        addr: Option<SocketAddr>,
        /// What message, e.g. `reply to get_joint_pos`.
        what: &'static str,
        /// What is wrong.
        problem: String,
    },
    /// The controller refused the command.
    #[error("JAKA controller refused {cmd}: errorCode {code} ({kind:?}): {message}")]
    Refused {
        /// The command's `cmdName`.
        cmd: &'static str,
        /// `errorCode` as sent.
        code: String,
        /// What the code means.
        kind: ErrorKind,
        /// `errorMsg`.
        message: String,
    },
    /// A `servo_j` not sent: the servo watchdog holds the connection, leaving
    /// servo mode after the stream went silent.
    #[error("JAKA controller at {addr}: servo_j not sent, the servo watchdog is stopping the stream")]
    WatchdogStopping {
        /// The address.
        addr: SocketAddr,
    },
    /// The command was not sent: it would take the robot beyond its limits.
    #[error("not sent: {0}")]
    BeyondLimits(String),
}

fn at_addr(addr: &Option<SocketAddr>) -> String {
    addr.map_or_else(String::new, |a| format!(" at {a}"))
}

impl JakaError {
    /// `self` with the controller's address, if it is a malformed message without one.
    pub(crate) fn at(self, at: SocketAddr) -> Self {
        match self {
            Self::Malformed {
                addr: None,
                what,
                problem,
            } => Self::Malformed {
                addr: Some(at),
                what,
                problem,
            },
            other => other,
        }
    }

    /// True when the controller said the robot is not in servo mode (errorCode -8).
    pub fn is_not_in_servo_mode(&self) -> bool {
        matches!(
            self,
            Self::Refused {
                kind: ErrorKind::NotInServoMode,
                ..
            }
        )
    }

    /// The error for a failed read of `what` from `addr`.
    pub(crate) fn from_read(addr: SocketAddr, what: &'static str, timeout: Duration, e: ReadError) -> Self {
        match e {
            ReadError::TimedOut => Self::Timeout {
                addr,
                what: what.to_string(),
                timeout,
            },
            ReadError::Closed { pending } => Self::Disconnected { addr, pending },
            ReadError::Split(s) => Self::Malformed {
                addr: Some(addr),
                what,
                problem: s.to_string(),
            },
            ReadError::Io(source) => Self::Io { addr, source },
        }
    }
}
