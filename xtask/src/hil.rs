//! `cargo xtask hil`: hardware-in-the-loop simulation with every part in
//! its own process. Builds `twinarm` and `twinarm-rt` (release), starts
//! `twinarm sim-cell` (the controller emulator at the home pose and the
//! gripper emulator on a pty, sharing one world), then `twinarm run --robot
//! tcp://... --gripper /dev/pts/N --world tcp://...`, which spawns
//! `twinarm-rt`; runs the standard groups end to end and prints tasks done,
//! the placing accuracy the rear camera measured in the world, missed
//! grasps, the executed-vs-planned deviation, loop jitter, the IPC round
//! trip (`twinarm bench ipc`) and faults. Fails on any fault or a deviation
//! beyond the emulator's tracking bound.

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};

use anyhow::{Context, Result, bail};
use serde_json::Value;

use crate::cargo;
use crate::step::Timings;

/// An emulator process, killed when dropped.
struct Emulator {
    name: &'static str,
    child: Child,
    ready: Value,
}

impl Emulator {
    /// Starts `bin args` and reads the JSON line it prints when it serves.
    fn start(name: &'static str, bin: &Path, args: &[&str]) -> Result<Self> {
        let mut child = Command::new(bin)
            .args(args)
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit())
            .spawn()
            .with_context(|| format!("cannot start {name}: {}", bin.display()))?;
        let mut line = String::new();
        let stdout = child.stdout.take().context("no stdout")?;
        BufReader::new(stdout)
            .read_line(&mut line)
            .with_context(|| format!("{name}: reading its ready line"))?;
        let ready: Value = match serde_json::from_str(line.trim()) {
            Ok(v) => v,
            Err(e) => {
                let _ = child.kill();
                let _ = child.wait();
                bail!("{name} did not say where it serves (got {line:?}): {e}");
            }
        };
        Ok(Self { name, child, ready })
    }

    fn field(&self, key: &str) -> Result<String> {
        self.ready
            .get(key)
            .and_then(Value::as_str)
            .map(str::to_owned)
            .with_context(|| format!("{}: no `{key}` in {}", self.name, self.ready))
    }
}

impl Drop for Emulator {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

fn num(v: &Value, key: &str) -> Option<f64> {
    v.get(key).and_then(Value::as_f64)
}

fn show(v: Option<f64>) -> String {
    v.map_or_else(|| "-".into(), |x| format!("{x:.0}"))
}

/// Runs the whole hil sequence.
pub(crate) fn run(root: &Path, groups: u32, method: &str) -> Result<()> {
    let mut t = Timings::default();
    let mut build = Command::new(cargo());
    build.current_dir(root).args([
        "build",
        "--release",
        "-p",
        "twinarm-host",
        "--bin",
        "twinarm",
        "-p",
        "twinarm-rt-core",
        "--features",
        "twinarm-rt-core/runtime",
        "--bin",
        "twinarm-rt",
    ]);
    t.run("build twinarm + twinarm-rt (release)", &mut build)?;
    let dir: PathBuf = root.join("target").join("release");
    let twinarm = dir.join("twinarm");
    let rt = dir.join("twinarm-rt");
    // the cell starts at the home pose (`planner::HOME`)
    let cell = Emulator::start(
        "twinarm sim-cell",
        &twinarm,
        &["sim-cell", "--port", "0", "--status-port", "0", "--world-port", "0"],
    )?;
    let command_addr = cell.field("command_addr")?;
    let status_addr = cell.field("status_addr")?;
    let status_port = status_addr
        .rsplit(':')
        .next()
        .context("status_addr has no port")?
        .to_owned();
    let pty = cell.field("gripper_port")?;
    let world = format!("tcp://{}", cell.field("world_addr")?);
    println!(
        "xtask: emulated cell pid {}: controller on {command_addr} (status {status_addr}), gripper on {pty}, world on {world}",
        cell.child.id(),
    );
    let out = root.join("target").join("hil");
    std::fs::create_dir_all(&out).with_context(|| format!("cannot create {}", out.display()))?;
    let json = out.join("run.json");
    let groups_s = groups.to_string();
    let robot = format!("tcp://{command_addr}");
    let mut run = Command::new(&twinarm);
    run.current_dir(root).args([
        "run",
        "--robot",
        &robot,
        "--status-port",
        &status_port,
        "--gripper",
        &pty,
        "--world",
        &world,
        "--method",
        method,
        "--groups",
        &groups_s,
        "--rt-bin",
    ]);
    run.arg(&rt).arg("--json").arg(&json);
    let run_result = t.run("twinarm run (spawns twinarm-rt)", &mut run);
    drop(cell);
    let mut ipc = Command::new(&twinarm);
    ipc.current_dir(root).args(["bench", "ipc", "--rt-bin"]).arg(&rt);
    ipc.stdout(Stdio::piped());
    println!("xtask: ==> twinarm bench ipc");
    let ipc_out = ipc.output().context("cannot run twinarm bench ipc")?;
    let ipc_json: Option<Value> = std::str::from_utf8(&ipc_out.stdout)
        .ok()
        .and_then(|s| s.lines().last().and_then(|l| serde_json::from_str(l).ok()));
    let report: Option<Value> = std::fs::read_to_string(&json)
        .ok()
        .and_then(|s| serde_json::from_str(&s).ok());
    let f = report
        .as_ref()
        .and_then(|r| r.get("figures"))
        .cloned()
        .unwrap_or(Value::Null);
    println!("xtask: hil summary ({method}, {groups} groups):");
    println!(
        "  tasks done: {} of {} certified ({} tasks)",
        show(num(&f, "executed")),
        show(num(&f, "certified")),
        show(num(&f, "tasks"))
    );
    let summary = report
        .as_ref()
        .and_then(|r| r.get("summary"))
        .cloned()
        .unwrap_or(Value::Null);
    println!(
        "  placing accuracy (rear camera, in the world) mean / max: {} / {} mm; first-attempt success {} %; grasps that closed on nothing: {}",
        num(&summary, "placing_mean_mm").map_or_else(|| "-".into(), |v| format!("{v:.2}")),
        num(&summary, "placing_max_mm").map_or_else(|| "-".into(), |v| format!("{v:.2}")),
        show(num(&summary, "first_attempt_success_pct")),
        show(num(&f, "missed_grasps"))
    );
    let dev = num(&f, "max_deviation_rad");
    let bound = num(&f, "tracking_bound_rad");
    println!(
        "  max executed-vs-planned joint deviation: {} rad (tracking bound {} rad)",
        dev.map_or_else(|| "-".into(), |d| format!("{d:.4}")),
        bound.map_or_else(|| "-".into(), |d| format!("{d:.4}"))
    );
    println!(
        "  loop jitter p50 / p99 / max at {} ms: {} / {} / {} us, overruns {}",
        show(num(&f, "period_ms")),
        show(num(&f, "jitter_p50_us")),
        show(num(&f, "jitter_p99_us")),
        show(num(&f, "jitter_max_us")),
        show(num(&f, "overruns"))
    );
    match &ipc_json {
        Some(j) => println!(
            "  IPC round trip p50 / p99: {:.1} / {:.1} us; controller step p50 / p99: {:.2} / {:.2} us; \
             jitter at 1 kHz p50 / p99 / max: {} / {} / {} us",
            num(j, "rtt_p50_us").unwrap_or(f64::NAN),
            num(j, "rtt_p99_us").unwrap_or(f64::NAN),
            num(j, "controller_step_p50_us").unwrap_or(f64::NAN),
            num(j, "controller_step_p99_us").unwrap_or(f64::NAN),
            show(j.get("jitter_1khz").and_then(|v| num(v, "jitter_p50_us"))),
            show(j.get("jitter_1khz").and_then(|v| num(v, "jitter_p99_us"))),
            show(j.get("jitter_1khz").and_then(|v| num(v, "jitter_max_us"))),
        ),
        None => println!("  IPC round trip: twinarm bench ipc failed ({})", ipc_out.status),
    }
    let faults = num(&f, "faults");
    println!(
        "  faults: {}{}",
        show(faults),
        f.get("fault")
            .and_then(Value::as_str)
            .map(|e| format!(" ({e})"))
            .unwrap_or_default()
    );
    println!("xtask: step timings:\n{}", t.summary());
    run_result?;
    if faults != Some(0.0) {
        bail!("hil: the run had a fault (or no report at {})", json.display());
    }
    match (dev, bound) {
        (Some(d), Some(b)) if d <= b => {}
        _ => bail!("hil: executed-vs-planned deviation {dev:?} rad beyond the tracking bound {bound:?} rad"),
    }
    if ipc_json.is_none() {
        bail!("hil: twinarm bench ipc failed");
    }
    Ok(())
}
