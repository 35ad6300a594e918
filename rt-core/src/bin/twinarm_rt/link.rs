//! The iceoryx2 side of the core: the node (cleaning up after dead ones),
//! the host-to-core subscriber and the core-to-host publisher, and the
//! translation between messages and the controller.

use anyhow::anyhow;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use twinarm_rt_core::{Controller, State, StepOutput};
use twinarm_shared::ipc::{
    CORE_TO_HOST_BUFFER, CORE_TO_HOST_SERVICE, CoreToHost, CoreToHostKind, HOST_TO_CORE_BUFFER, HOST_TO_CORE_SERVICE,
    HostCommand, HostToCore, HostToCoreKind, PlanAssembler, check_version,
};
use twinarm_shared::{GripperCommand, JointVector};

/// What this step's messages from the host say.
pub(crate) struct Inbox {
    /// The latest measured joints, once the host has sent one.
    pub(crate) measured: Option<JointVector>,
    /// The host's latest heartbeat counter.
    pub(crate) heartbeat: u32,
    /// The latest gripper done sequence number.
    pub(crate) gripper_done_seq: u16,
    /// The last command other than `None` in this step's messages.
    pub(crate) command: HostCommand,
    /// Messages taken this step.
    pub(crate) messages: u32,
    /// A message of this step carried a measurement (`measured` is new, not
    /// the one an earlier step already checked).
    pub(crate) fresh: bool,
}

/// The node and its ports.
pub(crate) struct Link {
    _node: Node<ipc::Service>,
    inbox: Subscriber<ipc::Service, HostToCore, ()>,
    outbox: Publisher<ipc::Service, CoreToHost, ()>,
    assembler: Box<PlanAssembler>,
    measured: Option<JointVector>,
    heartbeat: u32,
    gripper_done_seq: u16,
    host_seq: u32,
    plan_id: u32,
    beat: u32,
    /// What the set-up did (stale resources cleaned).
    pub(crate) notes: Vec<String>,
}

fn state_code(s: State) -> u8 {
    s as u8
}

impl Link {
    /// Creates the node (removing what dead nodes left behind) and the ports.
    pub(crate) fn open(prefix: &str) -> anyhow::Result<Self> {
        // clean up after dead nodes here rather than inside node creation, to say what was removed
        let mut config = Config::global_config().clone();
        config.global.node.cleanup_dead_nodes_on_creation = false;
        let node = NodeBuilder::new()
            .config(&config)
            .create::<ipc::Service>()
            .map_err(|e| anyhow!("iceoryx2 node: {e:?}"))?;
        let report = node.try_cleanup_dead_nodes();
        let (cleaned, failed) = (report.cleanups, report.failed_cleanups);
        let mut notes = Vec::new();
        if cleaned + failed > 0 {
            notes.push(format!(
                "removed the shared memory of {cleaned} dead node(s) (a crashed process){}",
                if failed > 0 {
                    format!(", {failed} could not be removed")
                } else {
                    String::new()
                }
            ));
        }
        let h2c_name = format!("{prefix}/{}", HOST_TO_CORE_SERVICE.trim_start_matches("twinarm/"));
        let c2h_name = format!("{prefix}/{}", CORE_TO_HOST_SERVICE.trim_start_matches("twinarm/"));
        let h2c = node
            .service_builder(
                &h2c_name
                    .as_str()
                    .try_into()
                    .map_err(|e| anyhow!("service name {h2c_name}: {e:?}"))?,
            )
            .publish_subscribe::<HostToCore>()
            .subscriber_max_buffer_size(HOST_TO_CORE_BUFFER)
            .open_or_create()
            .map_err(|e| anyhow!("service {h2c_name}: {e:?}"))?;
        let c2h = node
            .service_builder(
                &c2h_name
                    .as_str()
                    .try_into()
                    .map_err(|e| anyhow!("service name {c2h_name}: {e:?}"))?,
            )
            .publish_subscribe::<CoreToHost>()
            .subscriber_max_buffer_size(CORE_TO_HOST_BUFFER)
            .open_or_create()
            .map_err(|e| anyhow!("service {c2h_name}: {e:?}"))?;
        let inbox = h2c
            .subscriber_builder()
            .buffer_size(HOST_TO_CORE_BUFFER)
            .create()
            .map_err(|e| anyhow!("subscriber {h2c_name}: {e:?}"))?;
        let outbox = c2h
            .publisher_builder()
            .create()
            .map_err(|e| anyhow!("publisher {c2h_name}: {e:?}"))?;
        Ok(Self {
            _node: node,
            inbox,
            outbox,
            assembler: Box::new(PlanAssembler::new()),
            measured: None,
            heartbeat: 0,
            gripper_done_seq: 0,
            host_seq: 0,
            plan_id: 0,
            beat: 0,
            notes,
        })
    }

    fn send(&self, msg: CoreToHost) {
        if let Err(e) = self.outbox.send_copy(msg) {
            crate::diag::failure(
                &crate::diag::SEND_FAILURES,
                format_args!("sending to the host failed: {e:?}"),
            );
        }
    }

    fn reply(&self, kind: CoreToHostKind, plan_id: u32, code: u16, text: &str) {
        let mut m = CoreToHost::new(kind);
        m.plan_id = plan_id;
        m.code = code;
        m.host_seq_echo = self.host_seq;
        m.set_message(text);
        self.send(m);
    }

    /// Takes every waiting host message; plans that complete are loaded into `controller`.
    pub(crate) fn receive(&mut self, mut controller: Option<&mut Controller<'_>>) -> Inbox {
        let mut command = HostCommand::None;
        let mut messages = 0;
        let mut fresh = false;
        loop {
            let sample = match self.inbox.receive() {
                Ok(Some(s)) => s,
                Ok(None) => break,
                Err(e) => {
                    crate::diag::failure(
                        &crate::diag::RECEIVE_FAILURES,
                        format_args!("receiving from the host failed: {e:?}"),
                    );
                    break;
                }
            };
            let m: &HostToCore = sample.payload();
            messages += 1;
            if let Err(e) = check_version(m.version) {
                self.reply(CoreToHostKind::VersionRefused, 0, m.version, &e.to_string());
                continue;
            }
            self.host_seq = m.seq;
            self.heartbeat = m.heartbeat;
            if m.robot.valid == 1 {
                fresh = true;
                self.measured = Some(JointVector::from_rad(m.robot.joints_rad));
                self.gripper_done_seq = m.robot.gripper_done_seq;
            }
            match HostCommand::from_wire(m.command) {
                Some(HostCommand::None) => {}
                Some(c) => command = c,
                None => self.reply(
                    CoreToHostKind::PlanRefused,
                    0,
                    0,
                    &format!("host message {}: unknown command {}", m.seq, m.command),
                ),
            }
            match HostToCoreKind::from_wire(m.kind) {
                Some(HostToCoreKind::Tick) => {}
                Some(HostToCoreKind::PlanChunk) => {
                    let chunk = m.chunk;
                    self.take_chunk(&chunk, controller.as_deref_mut());
                }
                None => self.reply(
                    CoreToHostKind::PlanRefused,
                    0,
                    0,
                    &format!("host message {}: unknown kind {}", m.seq, m.kind),
                ),
            }
        }
        Inbox {
            measured: self.measured,
            heartbeat: self.heartbeat,
            gripper_done_seq: self.gripper_done_seq,
            command,
            messages,
            fresh,
        }
    }

    fn take_chunk(&mut self, chunk: &twinarm_shared::ipc::PlanChunk, controller: Option<&mut Controller<'_>>) {
        match self.assembler.push(chunk) {
            Ok(None) => {}
            Err(e) => self.reply(CoreToHostKind::PlanRefused, chunk.plan_id, 1, &e.to_string()),
            Ok(Some((id, plan, scene))) => match controller {
                None => self.reply(
                    CoreToHostKind::PlanRefused,
                    id,
                    2,
                    "plan refused: no robot state received yet",
                ),
                Some(c) => match c.load(&plan, &scene) {
                    Ok(()) => {
                        self.plan_id = id;
                        self.reply(CoreToHostKind::PlanAccepted, id, 0, "");
                    }
                    Err(e) => self.reply(CoreToHostKind::PlanRefused, id, 3, &e.to_string()),
                },
            },
        }
    }

    /// Publishes one step's output.
    pub(crate) fn publish_step(&mut self, out: &StepOutput, overruns: u64) {
        self.beat = self.beat.wrapping_add(1);
        let mut m = CoreToHost::new(CoreToHostKind::Step);
        m.heartbeat = self.beat;
        m.host_seq_echo = self.host_seq;
        m.plan_id = self.plan_id;
        m.setpoint_rad = out.setpoint.rad;
        m.gripper = u8::from(out.gripper == GripperCommand::Close);
        m.gripper_seq = out.gripper_seq;
        m.state = state_code(out.status.state);
        m.segment = out.status.segment;
        m.points_done = out.status.points_done;
        m.points_total = out.status.points_total;
        m.digest = out.digest;
        m.overruns = overruns.min(u64::from(u32::MAX)) as u32;
        if let Some(f) = out.status.fault {
            m.code = f.code();
            m.set_message(&f.to_string());
        }
        self.send(m);
    }

    /// Publishes a step before the first robot state: no setpoint yet.
    pub(crate) fn publish_waiting(&mut self, overruns: u64) {
        self.beat = self.beat.wrapping_add(1);
        let mut m = CoreToHost::new(CoreToHostKind::Step);
        m.heartbeat = self.beat;
        m.host_seq_echo = self.host_seq;
        m.overruns = overruns.min(u64::from(u32::MAX)) as u32;
        m.set_message("waiting for the first robot state");
        self.send(m);
    }

    /// Says the core is ending.
    pub(crate) fn publish_goodbye(&self) {
        self.reply(CoreToHostKind::Goodbye, self.plan_id, 0, "twinarm-rt ends");
    }
}
