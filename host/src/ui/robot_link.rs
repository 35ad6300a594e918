//! The robot `twinarm ui` drives: the JAKA emulator started in-process on
//! loopback (`sim`), or a controller at `tcp://HOST:PORT`; both through the
//! real JAKA client.

use core::net::SocketAddr;
use std::net::ToSocketAddrs;

use twinarm_shared::{JointVector, RobotModel};

use crate::jaka::{JakaClient, JakaError, SimController, SimControllerConfig, Timeouts};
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

/// A connected robot.
#[derive(Debug)]
pub struct RobotLink {
    client: JakaClient,
    // dropped after the client: the client's controlled stop still reaches it
    sim: Option<SimController>,
    name: String,
}

impl RobotLink {
    /// Connects (starting the emulator at the home pose for `sim`).
    pub fn connect(arg: &RobotArg, model: &RobotModel) -> Result<Self, String> {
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
                    client,
                    sim: Some(sim),
                })
            }
            RobotArg::Tcp(addr) => {
                let client = JakaClient::connect(*addr, Timeouts::default(), *model).map_err(|e| e.to_string())?;
                Ok(Self {
                    name: format!("tcp://{addr}"),
                    client,
                    sim: None,
                })
            }
        }
    }

    /// The JAKA client.
    pub fn client(&self) -> &JakaClient {
        &self.client
    }

    /// What the link is, for the page.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// Whether this is the in-process emulator.
    pub fn is_sim(&self) -> bool {
        self.sim.is_some()
    }

    /// The measured joints, through the client.
    pub fn measured(&self) -> Result<JointVector, JakaError> {
        self.client.joints()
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
        let link = RobotLink::connect(&RobotArg::Sim, &twinarm_shared::JAKA_ZU3).unwrap();
        assert!(link.is_sim());
        let q = link.measured().unwrap();
        for j in 0..6 {
            assert!((q.rad[j] - HOME.rad[j]).abs() < 1e-4);
        }
    }
}
