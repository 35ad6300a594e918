//! Cross-process: `twinarm-rt` started as its own process, driven over
//! iceoryx2 from this test process acting as the host (an ideal robot and
//! gripper: the measured joints are the last setpoint, every gripper command
//! is done at once). Each test is bounded in time.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, missing_docs)]

use core::f32::consts::FRAC_PI_2;
use core::time::Duration;
use std::process::{Child, Command, Stdio};
use std::time::Instant;

use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use twinarm_rt_core::controller::certify;
use twinarm_rt_core::{Controller, ControllerConfig};
use twinarm_shared::ipc::{
    CORE_TO_HOST_BUFFER, CoreState, CoreToHost, CoreToHostKind, HOST_TO_CORE_BUFFER, HostCommand, HostToCore,
    MAX_PLAN_BYTES, PROTOCOL_VERSION, RobotState, message_text, plan_chunks,
};
use twinarm_shared::{GripperCommand, JAKA_ZU3, JointVector, Method, Phase, Plan, PlanSegment, SceneSnapshot, Segment};
use twinarm_tests::twinarm_rt_binary;

const HOME: JointVector = JointVector::from_rad([FRAC_PI_2, FRAC_PI_2, -FRAC_PI_2, FRAC_PI_2, FRAC_PI_2, 0.0]);
/// Every test gives up after this.
const TEST_TIMEOUT: Duration = Duration::from_secs(60);

fn scene() -> SceneSnapshot {
    SceneSnapshot {
        target_m: [0.1, 0.45, 0.03],
        target_yaw_rad: 0.3,
        place_m: [0.0, -0.5, 0.03],
        goal_m: [0.1, 0.45, 0.1],
        goal_joints_rad: [0.0; 6],
        ..SceneSnapshot::EMPTY
    }
    .with_obstacle([-0.1, 0.45, 0.045], 0.0, [0.06, 0.06, 0.09])
    .with_obstacle([0.1, 0.45, 0.045], 0.0, [0.06, 0.06, 0.09])
}

/// HOME, a move, a gripper close, a move back; with its certified digest.
fn small_plan() -> Plan {
    let mut a = HOME;
    a.rad[0] += 0.3;
    a.rad[2] -= 0.2;
    let mut plan = Plan {
        cube_id: 1,
        start: HOME,
        segments: heapless::Vec::new(),
        trajectory_digest: 0,
    };
    for segment in [
        Segment::Joint {
            waypoints: heapless::Vec::from_slice(&[a]).unwrap(),
        },
        Segment::Gripper {
            command: GripperCommand::Close,
        },
        Segment::Joint {
            waypoints: heapless::Vec::from_slice(&[HOME]).unwrap(),
        },
    ] {
        plan.segments
            .push(PlanSegment {
                segment,
                made_by: Method::Ik,
                phase: Phase::Transfer,
            })
            .unwrap();
    }
    let c = Controller::new(&JAKA_ZU3, ControllerConfig::default(), [None; 3], HOME).unwrap();
    plan.trajectory_digest = certify(&plan, &scene(), c.solver(), &[None; 3], false, |_| true)
        .unwrap()
        .unwrap()
        .digest;
    plan
}

/// The core process, killed if the test ends without stopping it.
struct Core {
    child: Child,
}

impl Drop for Core {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

impl Core {
    fn start(prefix: &str) -> Self {
        let bin = twinarm_rt_binary().unwrap();
        let child = Command::new(bin)
            .args(["--period-ms", "2", "--service-prefix", prefix, "--max-steps", "30000"])
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        Self { child }
    }

    /// Waits for the process to end (bounded); returns its exit code and stdout.
    fn wait(mut self, within: Duration) -> (Option<i32>, String, String) {
        let t0 = Instant::now();
        loop {
            if let Some(status) = self.child.try_wait().unwrap() {
                let mut out = String::new();
                let mut err = String::new();
                use std::io::Read;
                if let Some(mut s) = self.child.stdout.take() {
                    let _ = s.read_to_string(&mut out);
                }
                if let Some(mut s) = self.child.stderr.take() {
                    let _ = s.read_to_string(&mut err);
                }
                return (status.code(), out, err);
            }
            assert!(t0.elapsed() < within, "twinarm-rt did not end within {within:?}");
            std::thread::sleep(Duration::from_millis(5));
        }
    }
}

/// This process as the host: a node and the two ports.
struct Host {
    _node: Node<ipc::Service>,
    tx: Publisher<ipc::Service, HostToCore, ()>,
    rx: Subscriber<ipc::Service, CoreToHost, ()>,
    seq: u32,
    heartbeat: u32,
    robot: RobotState,
}

impl Host {
    fn open(prefix: &str) -> Self {
        let node = NodeBuilder::new().create::<ipc::Service>().unwrap();
        let h2c = node
            .service_builder(&format!("{prefix}/host_to_core").as_str().try_into().unwrap())
            .publish_subscribe::<HostToCore>()
            .subscriber_max_buffer_size(HOST_TO_CORE_BUFFER)
            .open_or_create()
            .unwrap();
        let c2h = node
            .service_builder(&format!("{prefix}/core_to_host").as_str().try_into().unwrap())
            .publish_subscribe::<CoreToHost>()
            .subscriber_max_buffer_size(CORE_TO_HOST_BUFFER)
            .open_or_create()
            .unwrap();
        let tx = h2c.publisher_builder().create().unwrap();
        let rx = c2h
            .subscriber_builder()
            .buffer_size(CORE_TO_HOST_BUFFER)
            .create()
            .unwrap();
        Self {
            _node: node,
            tx,
            rx,
            seq: 0,
            heartbeat: 0,
            robot: RobotState {
                joints_rad: HOME.rad,
                gripper_done_seq: 0,
                valid: 1,
                reserved: 0,
            },
        }
    }

    fn send(&mut self, m: HostToCore) {
        self.tx.send_copy(m).unwrap();
    }

    fn tick(&mut self, command: HostCommand) -> HostToCore {
        self.seq += 1;
        self.heartbeat += 1;
        HostToCore::tick(self.seq, self.heartbeat, self.robot, command)
    }

    fn drain(&mut self) -> Vec<CoreToHost> {
        let mut out = Vec::new();
        while let Some(s) = self.rx.receive().unwrap() {
            out.push(*s.payload());
        }
        out
    }

    /// Ticks every millisecond (the ideal robot follows the setpoints) until
    /// `until` holds for a message; returns every message seen.
    fn run_until(&mut self, mut until: impl FnMut(&CoreToHost) -> bool) -> Vec<CoreToHost> {
        let t0 = Instant::now();
        let mut seen = Vec::new();
        loop {
            let t = self.tick(HostCommand::None);
            self.send(t);
            std::thread::sleep(Duration::from_millis(1));
            for m in self.drain() {
                if m.kind == CoreToHostKind::Step as u16 && m.state != 0 || m.points_total > 0 {
                    self.robot.joints_rad = m.setpoint_rad;
                    self.robot.gripper_done_seq = m.gripper_seq;
                }
                let stop = until(&m);
                seen.push(m);
                if stop {
                    return seen;
                }
            }
            assert!(
                t0.elapsed() < TEST_TIMEOUT,
                "no such message from twinarm-rt within {TEST_TIMEOUT:?}"
            );
        }
    }
}

fn prefix(name: &str) -> String {
    format!("twinarm_test_{}_{name}", std::process::id())
}

/// One test at a time: a node created by one test cleans up the dead nodes
/// another test is looking at, and the core processes share two cores.
static ONE_AT_A_TIME: std::sync::Mutex<()> = std::sync::Mutex::new(());

fn serial() -> std::sync::MutexGuard<'static, ()> {
    ONE_AT_A_TIME.lock().unwrap_or_else(std::sync::PoisonError::into_inner)
}

#[test]
fn the_core_process_runs_a_plan_sent_over_iceoryx2_to_done() {
    let _serial = serial();
    let p = prefix("plan");
    let core = Core::start(&p);
    let mut host = Host::open(&p);
    // the core answers once it has a robot state: it takes the arm where it is
    let first = host
        .run_until(|m| m.kind == CoreToHostKind::Step as u16 && m.state == CoreState::Idle as u8 && m.message[0] == 0);
    assert!(!first.is_empty());
    let plan = small_plan();
    let mut buf = [0_u8; MAX_PLAN_BYTES];
    for chunk in plan_chunks(7, &plan, &scene(), &mut buf).unwrap() {
        let t = host.tick(HostCommand::None).with_chunk(chunk);
        host.send(t);
    }
    let seen = host.run_until(|m| {
        m.kind == CoreToHostKind::PlanRefused as u16
            || m.kind == CoreToHostKind::Step as u16 && m.plan_id == 7 && (m.state == 3 || m.state == 5)
    });
    assert!(
        seen.iter()
            .any(|m| m.kind == CoreToHostKind::PlanAccepted as u16 && m.plan_id == 7),
        "no acceptance: {:?}",
        seen.iter().map(|m| message_text(&m.message)).collect::<Vec<_>>()
    );
    let last = seen.last().unwrap();
    assert_eq!(last.state, CoreState::Done as u8, "{}", message_text(&last.message));
    assert_eq!(
        last.digest, plan.trajectory_digest,
        "the core regenerated the certified trajectory"
    );
    assert_eq!(last.setpoint_rad, HOME.rad);
    assert_eq!(last.gripper, 1, "closed");
    let steps: Vec<&CoreToHost> = seen.iter().filter(|m| m.kind == CoreToHostKind::Step as u16).collect();
    let mut a = HOME;
    a.rad[0] += 0.3;
    a.rad[2] -= 0.2;
    assert!(
        steps.iter().any(|m| m.setpoint_rad == a.rad),
        "the waypoint was commanded"
    );
    // no setpoint jumps beyond the velocity limit (2 ms period)
    for w in steps.windows(2) {
        for j in 0..6 {
            let v = (w[1].setpoint_rad[j] - w[0].setpoint_rad[j]).abs() / 0.002;
            assert!(v <= JAKA_ZU3.joints[j].velocity_rad_s * 1.001, "joint {j} at {v} rad/s");
        }
    }
    let t = host.tick(HostCommand::Shutdown);
    host.send(t);
    let (code, out, err) = core.wait(Duration::from_secs(10));
    assert_eq!(code, Some(0), "{err}");
    assert!(out.contains("\"jitter_p99_us\""), "{out}");
}

#[test]
fn a_message_in_another_protocol_version_is_refused_with_a_clear_message() {
    let _serial = serial();
    let p = prefix("version");
    let core = Core::start(&p);
    let mut host = Host::open(&p);
    let mut m = host.tick(HostCommand::Shutdown);
    m.version = PROTOCOL_VERSION + 1;
    let t0 = Instant::now();
    let refusal = loop {
        host.send(m);
        std::thread::sleep(Duration::from_millis(2));
        if let Some(r) = host
            .drain()
            .into_iter()
            .find(|r| r.kind == CoreToHostKind::VersionRefused as u16)
        {
            break r;
        }
        assert!(t0.elapsed() < TEST_TIMEOUT, "no refusal");
    };
    assert_eq!(refusal.code, PROTOCOL_VERSION + 1);
    let text = message_text(&refusal.message);
    assert!(text.contains("protocol version mismatch"), "{text}");
    assert!(text.contains(&format!("version {}", PROTOCOL_VERSION + 1)), "{text}");
    // the refused message's shutdown was not obeyed: the core still runs
    std::thread::sleep(Duration::from_millis(50));
    let steps = host.drain();
    assert!(
        steps.iter().any(|s| s.kind == CoreToHostKind::Step as u16),
        "the core went quiet"
    );
    let t = host.tick(HostCommand::Shutdown);
    host.send(t);
    let (code, _, err) = core.wait(Duration::from_secs(10));
    assert_eq!(code, Some(0), "{err}");
}

/// Sends `plan` as chunks.
fn send_plan(host: &mut Host, id: u32, plan: &Plan) {
    let mut buf = [0_u8; MAX_PLAN_BYTES];
    for chunk in plan_chunks(id, plan, &scene(), &mut buf).unwrap() {
        let t = host.tick(HostCommand::None).with_chunk(chunk);
        host.send(t);
    }
}

#[test]
fn a_host_that_goes_silent_mid_motion_is_stopped_by_the_watchdog() {
    let _serial = serial();
    let p = prefix("silent");
    let core = Core::start(&p);
    let mut host = Host::open(&p);
    host.run_until(|m| m.kind == CoreToHostKind::Step as u16 && m.message[0] == 0);
    send_plan(&mut host, 3, &small_plan());
    let seen = host.run_until(|m| m.state == CoreState::Running as u8 && m.points_done >= 2);
    let beat_at_silence = seen.last().unwrap().heartbeat;
    // no more ticks: no fresh measurement either, so the first to trip is the
    // stale-measurement bound (12 steps, code 13) or, failing that, the
    // heartbeat watchdog (25 steps, code 1); either way it stops within its stop bound
    let t0 = Instant::now();
    let fault = loop {
        std::thread::sleep(Duration::from_millis(2));
        if let Some(m) = host.drain().into_iter().find(|m| m.state == CoreState::Faulted as u8) {
            break m;
        }
        assert!(t0.elapsed() < TEST_TIMEOUT, "the core never stopped");
    };
    let text = message_text(&fault.message);
    assert!(
        (fault.code == 13 && text.contains("stale")) || (fault.code == 1 && text.contains("heartbeat")),
        "code {}: {text}",
        fault.code
    );
    let c = Controller::new(&JAKA_ZU3, ControllerConfig::default(), [None; 3], HOME).unwrap();
    let bound = c.config().watchdog_steps + c.stop_bound_steps(0.002) + 2;
    let took = fault.heartbeat - beat_at_silence;
    assert!(
        took <= bound,
        "stopped {took} steps after the last heartbeat, bound {bound}"
    );
    // it stands: a few more steps, the same setpoint
    std::thread::sleep(Duration::from_millis(20));
    let later = host.drain();
    assert!(later.iter().all(|m| m.setpoint_rad == fault.setpoint_rad));
    let t = host.tick(HostCommand::Shutdown);
    host.send(t);
    let (code, _, err) = core.wait(Duration::from_secs(10));
    assert_eq!(code, Some(0), "{err}");
}

fn dead_nodes() -> usize {
    let mut n = 0;
    Node::<ipc::Service>::list(Config::global_config(), |s| {
        if matches!(s, NodeState::Dead(_)) {
            n += 1;
        }
        CallbackProgression::Continue
    })
    .unwrap();
    n
}

#[test]
fn a_core_killed_hard_leaves_shared_memory_that_the_next_core_removes() {
    let _serial = serial();
    let p = prefix("killed");
    let mut first = Core::start(&p);
    let mut host = Host::open(&p);
    host.run_until(|m| m.kind == CoreToHostKind::Step as u16);
    first.child.kill().unwrap(); // SIGKILL: no clean-up of its own
    first.child.wait().unwrap();
    drop(first);
    assert!(dead_nodes() >= 1, "the killed core left no dead node behind");
    // the next core removes it at start (this process creates no node meanwhile)
    let second = Core::start(&p);
    host.run_until(|m| m.kind == CoreToHostKind::Step as u16 && m.heartbeat > 3);
    let t = host.tick(HostCommand::Shutdown);
    host.send(t);
    let (code, _, err) = second.wait(Duration::from_secs(10));
    assert_eq!(code, Some(0), "{err}");
    assert!(err.contains("removed the shared memory of"), "{err}");
}

#[test]
fn a_shutdown_mid_motion_stops_the_arm_before_the_core_ends() {
    let _serial = serial();
    let p = prefix("shutdown");
    let core = Core::start(&p);
    let mut host = Host::open(&p);
    host.run_until(|m| m.kind == CoreToHostKind::Step as u16 && m.message[0] == 0);
    send_plan(&mut host, 4, &small_plan());
    let mut seen = host.run_until(|m| m.state == CoreState::Running as u8 && m.points_done >= 2);
    let t = host.tick(HostCommand::Shutdown);
    host.send(t);
    // keep the heartbeat going while the core stops
    seen.extend(host.run_until(|m| m.kind == CoreToHostKind::Goodbye as u16));
    let steps: Vec<&CoreToHost> = seen.iter().filter(|m| m.kind == CoreToHostKind::Step as u16).collect();
    let last = steps.last().unwrap();
    assert_eq!(last.state, CoreState::Faulted as u8);
    assert_eq!(last.code, 12, "{}", message_text(&last.message));
    let n = steps.len();
    assert!(
        n >= 2 && steps[n - 2].setpoint_rad == last.setpoint_rad,
        "it ended standing"
    );
    let (code, _, err) = core.wait(Duration::from_secs(10));
    assert_eq!(code, Some(0), "{err}");
}

#[test]
fn a_plan_with_a_wrong_digest_or_a_garbled_chunk_never_moves_the_arm() {
    let _serial = serial();
    let p = prefix("refused");
    let core = Core::start(&p);
    let mut host = Host::open(&p);
    host.run_until(|m| m.kind == CoreToHostKind::Step as u16 && m.message[0] == 0);
    // a garbled chunk: refused with the reason, nothing loaded
    let plan = small_plan();
    let mut buf = [0_u8; MAX_PLAN_BYTES];
    let mut chunk = plan_chunks(5, &plan, &scene(), &mut buf).unwrap().next().unwrap();
    chunk.bytes[3] ^= 0x10;
    let t = host.tick(HostCommand::None).with_chunk(chunk);
    host.send(t);
    let seen = host.run_until(|m| m.kind == CoreToHostKind::PlanRefused as u16);
    let text = message_text(&seen.last().unwrap().message);
    assert!(text.contains("CRC"), "{text}");
    // a digest that is not the plan's trajectory: accepted, verified, refused standing still
    let mut lied = plan.clone();
    lied.trajectory_digest ^= 1;
    send_plan(&mut host, 6, &lied);
    let seen = host.run_until(|m| m.kind == CoreToHostKind::Step as u16 && m.state == CoreState::Faulted as u8);
    let fault = seen.last().unwrap();
    assert_eq!(fault.code, 5, "{}", message_text(&fault.message));
    assert!(message_text(&fault.message).contains("digest"));
    assert!(
        seen.iter()
            .filter(|m| m.kind == CoreToHostKind::Step as u16)
            .all(|m| m.setpoint_rad == HOME.rad),
        "the arm moved"
    );
    let t = host.tick(HostCommand::Shutdown);
    host.send(t);
    let (code, _, err) = core.wait(Duration::from_secs(10));
    assert_eq!(code, Some(0), "{err}");
}
