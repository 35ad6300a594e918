//! The arm a session drives (the page's): the JAKA emulator started
//! in-process on loopback (`sim`), or a controller at `tcp://HOST:PORT`;
//! both through the real JAKA client. Between motions the session reads the
//! joints through its own client; for a motion it hands the controller's one
//! command connection to the executor ([`Arm::release`], [`Arm::addrs`]) and
//! takes it back after ([`Arm::reconnect`]). A link error is kept with its
//! time (the first one and the last one); [`Arm::retry_due`] paces
//! automatic retries with backoff.

use core::net::SocketAddr;
use core::time::Duration;
use std::net::ToSocketAddrs;
use std::sync::{Arc, Mutex, PoisonError};
use std::time::{Instant, SystemTime, UNIX_EPOCH};

use twinarm_shared::{JointVector, RobotModel};

use super::jaka_arm::RobotAddrs;
use crate::jaka::{JakaClient, SimController, SimControllerConfig, Timeouts};
use crate::planner::HOME;

/// Which robot to drive.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum RobotArg {
    /// The emulator, in this process.
    Sim,
    /// A controller's command port.
    Tcp(SocketAddr),
}

impl RobotArg {
    /// Parses `sim` or `tcp://HOST:PORT`.
    pub fn parse(text: &str) -> Result<Self, String> {
        if text == "sim" {
            return Ok(Self::Sim);
        }
        let Some(rest) = text.strip_prefix("tcp://") else {
            return Err(format!("{text:?} is neither `sim` nor `tcp://HOST:PORT`"));
        };
        let addr = rest
            .to_socket_addrs()
            .map_err(|e| format!("{text:?}: cannot resolve {rest:?}: {e}"))?
            .next()
            .ok_or_else(|| format!("{text:?}: {rest:?} names no address"))?;
        Ok(Self::Tcp(addr))
    }
}

/// A link error and when it happened.
#[derive(Clone, Debug, PartialEq)]
pub struct LinkError {
    /// Milliseconds since the Unix epoch.
    pub unix_ms: u64,
    /// What went wrong.
    pub error: String,
}

/// The link's health: errors since the last good reply, and the retry pacing.
#[derive(Debug, Default)]
struct Health {
    first: Option<LinkError>,
    last: Option<LinkError>,
    retry_delay: Duration,
    next_retry: Option<Instant>,
}

/// First automatic retry after this long; doubled after every failed retry.
const RETRY_FIRST: Duration = Duration::from_millis(500);
/// Longest wait between automatic retries.
const RETRY_MAX: Duration = Duration::from_secs(8);

fn unix_ms() -> u64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0, |d| u64::try_from(d.as_millis()).unwrap_or(u64::MAX))
}

/// A connected robot.
#[derive(Debug)]
pub struct Arm {
    /// The session's client; none while an executor holds the connection.
    client: Mutex<Option<Arc<JakaClient>>>,
    // dropped after the client: the client's controlled stop still reaches it
    sim: Option<SimController>,
    name: String,
    addr: SocketAddr,
    status_addr: SocketAddr,
    model: RobotModel,
    health: Mutex<Health>,
}

/// The JAKA controller's status port (the stream of joint states).
pub const JAKA_STATUS_PORT: u16 = 10000;

impl Arm {
    /// Connects (starting the emulator at the home pose for `sim`); a
    /// controller's status stream is at `status_port` of its host.
    pub fn connect(arg: &RobotArg, model: &RobotModel, status_port: u16) -> Result<Self, String> {
        match arg {
            RobotArg::Sim => {
                let mut config = SimControllerConfig::loopback(0, 0);
                config.model = *model;
                config.start = HOME;
                let sim = SimController::spawn(config).map_err(|e| format!("cannot start the JAKA emulator: {e}"))?;
                let client =
                    JakaClient::connect(sim.command_addr(), Timeouts::default(), *model).map_err(|e| e.to_string())?;
                Ok(Self {
                    name: format!("sim (JAKA emulator at {})", sim.command_addr()),
                    addr: sim.command_addr(),
                    status_addr: sim.status_addr(),
                    client: Mutex::new(Some(Arc::new(client))),
                    sim: Some(sim),
                    model: *model,
                    health: Mutex::new(Health::default()),
                })
            }
            RobotArg::Tcp(addr) => {
                let client = JakaClient::connect(*addr, Timeouts::default(), *model).map_err(|e| e.to_string())?;
                let mut status_addr = *addr;
                status_addr.set_port(status_port);
                Ok(Self {
                    name: format!("tcp://{addr}"),
                    addr: *addr,
                    status_addr,
                    client: Mutex::new(Some(Arc::new(client))),
                    sim: None,
                    model: *model,
                    health: Mutex::new(Health::default()),
                })
            }
        }
    }

    /// The session's client, none while an executor holds the connection.
    fn client(&self) -> Option<Arc<JakaClient>> {
        self.client.lock().unwrap_or_else(PoisonError::into_inner).clone()
    }

    /// True when the arm is the emulator this session started (`sim`).
    pub fn is_emulator(&self) -> bool {
        self.sim.is_some()
    }

    /// Where an executor connects: the command port and the status stream.
    pub fn addrs(&self) -> RobotAddrs {
        RobotAddrs {
            command: self.addr,
            status: self.status_addr,
        }
    }

    /// Closes the session's client, so that an executor can take the
    /// controller's one command connection (until [`Self::reconnect`]).
    pub fn release(&self) {
        *self.client.lock().unwrap_or_else(PoisonError::into_inner) = None;
    }

    /// Opens a new connection to the controller and uses it; errors are kept as link errors.
    pub fn reconnect(&self) -> Result<(), String> {
        match JakaClient::connect(self.addr, Timeouts::default(), self.model) {
            Ok(c) => {
                *self.client.lock().unwrap_or_else(PoisonError::into_inner) = Some(Arc::new(c));
                let mut h = self.health.lock().unwrap_or_else(PoisonError::into_inner);
                h.retry_delay = Duration::ZERO;
                h.next_retry = None;
                Ok(())
            }
            Err(e) => {
                let e = format!("reconnect to {}: {e}", self.addr);
                self.note_error(&e);
                let mut h = self.health.lock().unwrap_or_else(PoisonError::into_inner);
                h.retry_delay = (h.retry_delay * 2).clamp(RETRY_FIRST, RETRY_MAX);
                h.next_retry = Some(Instant::now() + h.retry_delay);
                Err(e)
            }
        }
    }

    fn note_error(&self, error: &str) {
        let e = LinkError {
            unix_ms: unix_ms(),
            error: error.to_string(),
        };
        let mut h = self.health.lock().unwrap_or_else(PoisonError::into_inner);
        if h.first.is_none() {
            h.first = Some(e.clone());
            h.retry_delay = RETRY_FIRST;
            h.next_retry = Some(Instant::now() + RETRY_FIRST);
        }
        h.last = Some(e);
    }

    /// Whether an automatic retry is due now (after an error, with backoff).
    pub fn retry_due(&self) -> bool {
        let h = self.health.lock().unwrap_or_else(PoisonError::into_inner);
        h.first.is_some() && h.next_retry.is_some_and(|t| Instant::now() >= t)
    }

    /// The first and the last link error since they were cleared.
    pub fn errors(&self) -> (Option<LinkError>, Option<LinkError>) {
        let h = self.health.lock().unwrap_or_else(PoisonError::into_inner);
        (h.first.clone(), h.last.clone())
    }

    /// Forgets the link errors (the link may still be down: the next read tells).
    pub fn clear_errors(&self) {
        *self.health.lock().unwrap_or_else(PoisonError::into_inner) = Health::default();
    }

    /// Fault injection for the tests, in `sim` only: the emulator drops the client's connection.
    pub fn drop_emulator_connection(&self) -> Result<(), String> {
        let sim = self
            .sim
            .as_ref()
            .ok_or_else(|| "only the in-process emulator (`sim`) can drop its connection".to_string())?;
        sim.drop_command_client();
        Ok(())
    }

    /// What the link is, for the page.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// Whether this is the in-process emulator.
    pub fn is_sim(&self) -> bool {
        self.sim.is_some()
    }

    /// The measured joints, through the session's client (an error while
    /// an executor holds the connection).
    pub fn measured(&self) -> Result<JointVector, String> {
        let client = self
            .client()
            .ok_or_else(|| "the executor holds the controller's command connection".to_string())?;
        let r = client.joints().map_err(|e| e.to_string());
        if let Err(e) = &r {
            self.note_error(e);
        }
        r
    }

    /// The emulator's own joints (not through the client), in `sim`.
    pub fn emulator_joints(&self) -> Option<JointVector> {
        self.sim.as_ref().map(SimController::joints)
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

    use super::*;

    #[test]
    fn robot_arguments_parse_or_say_what_is_wrong() {
        assert_eq!(RobotArg::parse("sim").unwrap(), RobotArg::Sim);
        assert_eq!(
            RobotArg::parse("tcp://127.0.0.1:10001").unwrap(),
            RobotArg::Tcp(SocketAddr::from(([127, 0, 0, 1], 10001)))
        );
        assert!(RobotArg::parse("udp://x").unwrap_err().contains("neither"));
        assert!(RobotArg::parse("tcp://nohost").unwrap_err().contains("cannot resolve"));
    }

    #[test]
    fn the_emulator_link_starts_at_home() {
        let link = Arm::connect(&RobotArg::Sim, &twinarm_shared::JAKA_ZU3, JAKA_STATUS_PORT).unwrap();
        assert!(link.is_sim());
        let q = link.measured().unwrap();
        for j in 0..6 {
            assert!((q.rad[j] - HOME.rad[j]).abs() < 1e-4);
        }
    }

    #[test]
    fn a_dropped_connection_is_kept_as_an_error_and_a_reconnect_restores_the_link() {
        let link = Arm::connect(&RobotArg::Sim, &twinarm_shared::JAKA_ZU3, JAKA_STATUS_PORT).unwrap();
        // a reply first: the emulator has taken the connection as its client
        link.measured().unwrap();
        link.drop_emulator_connection().unwrap();
        assert!(link.measured().is_err());
        let (first, _) = link.errors();
        assert!(first.unwrap().unix_ms > 0);
        link.reconnect().unwrap();
        assert!(link.measured().is_ok());
        link.clear_errors();
        assert_eq!(link.errors(), (None, None));
    }

    #[test]
    fn a_released_link_reads_nothing_and_notes_no_error_until_it_reconnects() {
        let link = Arm::connect(&RobotArg::Sim, &twinarm_shared::JAKA_ZU3, JAKA_STATUS_PORT).unwrap();
        let addrs = link.addrs();
        assert_ne!(addrs.command, addrs.status);
        link.release();
        assert!(link.measured().unwrap_err().contains("executor holds"));
        assert_eq!(link.errors(), (None, None));
        link.reconnect().unwrap();
        assert!(link.measured().is_ok());
    }
}
