//! `twinarm-rt`: the real-time core process. An iceoryx2 node that runs the
//! fixed-step [`Controller`] at the servo period on absolute deadlines:
//! plan chunks, robot state, heartbeats and commands in from the host;
//! setpoints, status, faults and its own heartbeat out.
//!
//! ```text
//! twinarm-rt [--period-ms 8] [--service-prefix twinarm] [--policy approach|grab|place=FILE]...
//!            [--priority 80] [--max-steps N] [--following-error-rad R] [--step-on-message]
//! ```
//! `--step-on-message` steps as soon as a host message arrives (or at the
//! deadline when none does), spinning meanwhile: for measuring the IPC round
//! trip host -> core -> host, not for driving a robot on a clock.
//! It prints its set-up (memory lock, scheduling) on stderr and, at exit or
//! on SIGUSR1, one JSON line of loop statistics on stdout. A shutdown (the
//! host's command, SIGINT / SIGTERM, or `--max-steps` reached) stops the arm
//! first (a latched stop fault) and ends the process once it stands.
#![allow(clippy::std_instead_of_core, clippy::alloc_instead_of_core)]

mod args;
mod diag;
mod jitter;
mod link;
mod realtime;

use core::sync::atomic::Ordering;

use anyhow::Context as _;
use twinarm_rt_core::policy::Int8Policy;
use twinarm_rt_core::{Command, Controller, ControllerConfig, State, StepInput};
use twinarm_shared::JAKA_ZU3;
use twinarm_shared::ipc::HostCommand;

use args::Args;
use jitter::Jitter;
use link::Link;

fn main() {
    match run() {
        Ok(()) => {}
        Err(e) => {
            eprintln!("twinarm-rt: {e:#}");
            std::process::exit(2);
        }
    }
}

fn load_policies(args: &Args) -> anyhow::Result<[Option<Box<Int8Policy>>; 3]> {
    let mut out: [Option<Box<Int8Policy>>; 3] = [None, None, None];
    for (curriculum, path) in &args.policies {
        let bytes = std::fs::read(path).with_context(|| format!("policy file {}", path.display()))?;
        let mut p = Box::new(Int8Policy::ZERO);
        p.decode_into(&bytes)
            .map_err(|e| anyhow::anyhow!("policy file {}: {e}", path.display()))?;
        out[curriculum.index()] = Some(p);
    }
    Ok(out)
}

fn run() -> anyhow::Result<()> {
    let args = Args::parse(std::env::args().skip(1))?;
    let owned = load_policies(&args)?;
    let policies = [owned[0].as_deref(), owned[1].as_deref(), owned[2].as_deref()];
    realtime::install_signal_handlers();
    // iceoryx2's own warnings (e.g. "no config file") only on request: IOX2_LOG_LEVEL=warn
    iceoryx2::prelude::set_log_level_from_env_or(iceoryx2::prelude::LogLevel::Error);
    let mut link = Link::open(&args.service_prefix)?;
    for note in &link.notes {
        eprintln!("twinarm-rt: {note}");
    }
    for note in realtime::make_realtime(args.priority) {
        eprintln!("twinarm-rt: {note}");
    }
    let period_ns = args.period_us * 1_000;
    let period_s = args.period_us as f32 * 1e-6;
    let defaults = ControllerConfig::default();
    let config = ControllerConfig {
        period_s,
        following_error_rad: args.following_error_rad.unwrap_or(defaults.following_error_rad),
        velocity_scale: args.velocity_scale.unwrap_or(defaults.velocity_scale),
        ..defaults
    };
    let mut controller: Option<Controller<'_>> = None;
    let mut jitter = Jitter::new();
    eprintln!(
        "twinarm-rt: running at {} us on services {}/*",
        args.period_us, args.service_prefix
    );
    let mut deadline = realtime::now_ns() + period_ns;
    let mut steps: u64 = 0;
    // a shutdown (command or signal) stops the arm first, then ends the process
    let mut ending = false;
    let mut refused_state = None;
    loop {
        let (woke, inbox) = if args.step_on_message {
            // the host's message starts the step; the deadline only when none comes
            loop {
                let inbox = link.receive(controller.as_mut());
                let now = realtime::now_ns();
                if inbox.messages > 0 || now >= deadline || realtime::TERMINATE.load(Ordering::Relaxed) {
                    deadline = deadline.min(now);
                    break (now, inbox);
                }
                core::hint::spin_loop();
            }
        } else {
            realtime::sleep_until(deadline);
            (realtime::now_ns(), link.receive(controller.as_mut()))
        };
        let late = woke.saturating_sub(deadline);
        ending |= inbox.command == HostCommand::Shutdown || realtime::TERMINATE.load(Ordering::Relaxed);
        if controller.is_none()
            && let Some(q) = inbox.measured
            && refused_state != Some(q)
        {
            match Controller::new(&JAKA_ZU3, config, policies, q) {
                Ok(c) => controller = Some(c),
                Err(e) => {
                    // said once per refused state, not once per step, and never waiting on the pipe
                    diag::say(format_args!("robot state {:?} refused: {e}", q.rad));
                    refused_state = Some(q);
                }
            }
        }
        if let Some(c) = controller.as_mut() {
            let input = StepInput {
                // each measurement is checked once, against the setpoint of the
                // step it arrives in; a step whose host answer is late (a busy
                // machine) has none: it is counted, never filled in with this
                // core's own setpoint, and too many in a row are a fault
                // (`MeasurementStale`); re-checking the last one against a newer
                // setpoint would be a following error the robot never had
                measured: inbox.measured.filter(|_| inbox.fresh),
                heartbeat: inbox.heartbeat,
                period_s,
                gripper_done_seq: inbox.gripper_done_seq,
                command: match inbox.command {
                    _ if ending => Command::Stop,
                    HostCommand::Stop | HostCommand::Shutdown => Command::Stop,
                    HostCommand::Clear => Command::Clear,
                    HostCommand::None => Command::None,
                },
            };
            let out = c.step(&input);
            link.publish_step(&out, jitter.overruns());
        } else {
            link.publish_waiting(jitter.overruns());
        }
        steps += 1;
        let done = realtime::now_ns();
        jitter.record(late, done.saturating_sub(woke), done >= deadline + period_ns);
        if let Some(c) = controller.as_ref() {
            jitter.stale(c.stale_measurements());
        }
        if realtime::REPORT.swap(false, Ordering::Relaxed) {
            diag::print(format_args!("{}", jitter.report(args.period_us)));
        }
        let at_rest = controller
            .as_ref()
            .is_none_or(|c| matches!(c.state(), State::Idle | State::Done | State::Faulted));
        ending |= args.max_steps.is_some_and(|m| steps >= m);
        if ending && at_rest {
            break;
        }
        deadline += period_ns;
        // after a long stall, skip the missed deadlines instead of racing through them
        if done > deadline + period_ns {
            deadline = done - (done - deadline) % period_ns + period_ns;
        }
    }
    link.publish_goodbye();
    if let Some(s) = diag::summary() {
        eprintln!("twinarm-rt: {s}");
    }
    println!("{}", jitter.report(args.period_us));
    Ok(())
}
