//! The host's side of the iceoryx2 link to `twinarm-rt`: a node, the
//! host-to-core publisher and the core-to-host subscriber on `PREFIX/*`,
//! ticks (heartbeat, robot state, command) and plans as chunks. The ports are
//! not `Send`: a link lives on the thread that opened it.

use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use twinarm_shared::ipc::{
    CORE_TO_HOST_BUFFER, CoreToHost, HOST_TO_CORE_BUFFER, HostCommand, HostToCore, MAX_PLAN_BYTES, RobotState,
    plan_chunks,
};
use twinarm_shared::{Plan, SceneSnapshot};

use super::error::RunError;

fn ipc_error(what: impl Into<String>, e: impl core::fmt::Debug) -> RunError {
    RunError::Ipc {
        what: what.into(),
        problem: format!("{e:?}"),
    }
}

/// The node and the two ports.
pub struct CoreLink {
    _node: Node<ipc::Service>,
    tx: Publisher<ipc::Service, HostToCore, ()>,
    rx: Subscriber<ipc::Service, CoreToHost, ()>,
    seq: u32,
    heartbeat: u32,
}

impl core::fmt::Debug for CoreLink {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("CoreLink")
            .field("seq", &self.seq)
            .finish_non_exhaustive()
    }
}

impl CoreLink {
    /// Opens (or creates) the services `prefix/host_to_core` and
    /// `prefix/core_to_host`; creating the node removes dead nodes' resources.
    pub fn open(prefix: &str) -> Result<Self, RunError> {
        let node = NodeBuilder::new()
            .create::<ipc::Service>()
            .map_err(|e| ipc_error("node", e))?;
        let name = |s: &str| -> Result<ServiceName, RunError> {
            let full = format!("{prefix}/{s}");
            full.as_str()
                .try_into()
                .map_err(|e| ipc_error(format!("service name {full}"), e))
        };
        let h2c = node
            .service_builder(&name("host_to_core")?)
            .publish_subscribe::<HostToCore>()
            .subscriber_max_buffer_size(HOST_TO_CORE_BUFFER)
            .open_or_create()
            .map_err(|e| ipc_error(format!("service {prefix}/host_to_core"), e))?;
        let c2h = node
            .service_builder(&name("core_to_host")?)
            .publish_subscribe::<CoreToHost>()
            .subscriber_max_buffer_size(CORE_TO_HOST_BUFFER)
            .open_or_create()
            .map_err(|e| ipc_error(format!("service {prefix}/core_to_host"), e))?;
        let tx = h2c
            .publisher_builder()
            .create()
            .map_err(|e| ipc_error("publisher", e))?;
        let rx = c2h
            .subscriber_builder()
            .buffer_size(CORE_TO_HOST_BUFFER)
            .create()
            .map_err(|e| ipc_error("subscriber", e))?;
        Ok(Self {
            _node: node,
            tx,
            rx,
            seq: 0,
            heartbeat: 0,
        })
    }

    /// The sequence number of the last message sent.
    pub fn seq(&self) -> u32 {
        self.seq
    }

    fn next(&mut self, robot: RobotState, command: HostCommand) -> HostToCore {
        self.seq = self.seq.wrapping_add(1);
        self.heartbeat = self.heartbeat.wrapping_add(1);
        HostToCore::tick(self.seq, self.heartbeat, robot, command)
    }

    /// Sends one tick: a new heartbeat, the robot state and `command`; returns its `seq`.
    pub fn tick(&mut self, robot: RobotState, command: HostCommand) -> Result<u32, RunError> {
        let m = self.next(robot, command);
        self.send(m)?;
        Ok(self.seq)
    }

    /// Sends a raw message (tests use it for messages of another version).
    pub fn send(&mut self, m: HostToCore) -> Result<(), RunError> {
        self.tx.send_copy(m).map(drop).map_err(|e| ipc_error("send", e))
    }

    /// Sends `plan` over `snapshot` as plan `id`, one chunk per message.
    pub fn send_plan(
        &mut self,
        id: u32,
        plan: &Plan,
        snapshot: &SceneSnapshot,
        robot: RobotState,
    ) -> Result<(), RunError> {
        let mut buf = [0_u8; MAX_PLAN_BYTES];
        let chunks = plan_chunks(id, plan, snapshot, &mut buf).map_err(|e| RunError::NotExecutable {
            cube: plan.cube_id,
            problem: e.to_string(),
        })?;
        for chunk in chunks {
            let m = self.next(robot, HostCommand::None).with_chunk(chunk);
            self.send(m)?;
        }
        Ok(())
    }

    /// The next waiting message from the core, if any.
    pub fn receive(&mut self) -> Result<Option<CoreToHost>, RunError> {
        match self.rx.receive() {
            Ok(Some(s)) => Ok(Some(*s.payload())),
            Ok(None) => Ok(None),
            Err(e) => Err(ipc_error("receive", e)),
        }
    }
}
