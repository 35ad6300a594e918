//! The bad-input suite: the `twinarm` binary on a generated corpus of bad
//! inputs of every kind (scene, robot, cell files; recordings; camera
//! images; policy files; a trickling, lying or noisy controller and
//! gripper). Each must end with exit 2 (bad input) or 4 (a link failed) and
//! one clear line naming the input, with no panic, within a wall-clock bound
//! (a hang detector, not a timing) and under `RLIMIT_AS` of 512 MiB.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use core::time::Duration;
use std::ffi::OsString;
use std::io::{Read, Write};
use std::net::TcpListener;
use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::thread;
use std::time::Instant;

use prost::Message;
use twinarm_host::onnx::{self, ExportMeta, MlpWeights};
use twinarm_host::record::Recorder;
use twinarm_shared::{JAKA_ZU3, LINK_COUNT, PAPER_CELL};
use twinarm_tests::twinarm_binary;

/// Address-space limit of the child, bytes.
const MEMORY_LIMIT_BYTES: u64 = 512 << 20;
/// A command still running after this is taken for a hang.
const HANG_AFTER: Duration = Duration::from_secs(60);

struct Outcome {
    code: Option<i32>,
    stdout: String,
    stderr: String,
    took: Duration,
    killed: bool,
}

fn run(args: &[OsString]) -> Outcome {
    let bin = twinarm_binary().unwrap();
    let mut cmd = Command::new(bin);
    cmd.args(args)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped());
    // SAFETY: setrlimit is async-signal-safe; nothing else runs between fork and exec.
    unsafe {
        cmd.pre_exec(|| {
            let limit = libc::rlimit {
                rlim_cur: MEMORY_LIMIT_BYTES,
                rlim_max: MEMORY_LIMIT_BYTES,
            };
            if libc::setrlimit(libc::RLIMIT_AS, &limit) != 0 {
                return Err(std::io::Error::last_os_error());
            }
            Ok(())
        });
    }
    let start = Instant::now();
    let mut child = cmd.spawn().unwrap();
    let mut out = child.stdout.take().unwrap();
    let mut err = child.stderr.take().unwrap();
    let o = thread::spawn(move || {
        let mut s = Vec::new();
        let _ = out.read_to_end(&mut s);
        s
    });
    let e = thread::spawn(move || {
        let mut s = Vec::new();
        let _ = err.read_to_end(&mut s);
        s
    });
    let mut killed = false;
    let status = loop {
        if let Some(s) = child.try_wait().unwrap() {
            break s;
        }
        if start.elapsed() > HANG_AFTER {
            let _ = child.kill();
            killed = true;
            break child.wait().unwrap();
        }
        thread::sleep(Duration::from_millis(10));
    };
    let took = start.elapsed();
    Outcome {
        code: status.code(),
        stdout: String::from_utf8_lossy(&o.join().unwrap()).into_owned(),
        stderr: String::from_utf8_lossy(&e.join().unwrap()).into_owned(),
        took,
        killed,
    }
}

fn os(args: &[&str]) -> Vec<OsString> {
    args.iter().map(OsString::from).collect()
}

/// Runs `args` and checks the refusal; returns a failure description, if any.
fn refused(case: &str, args: &[OsString], code: i32, names: &str, within: Duration) -> Option<String> {
    let r = run(args);
    let line = r.stderr.trim_end();
    let problem = if r.killed {
        format!("hung: killed after {:?}", r.took)
    } else if r.took > within {
        format!("took {:?}, more than {within:?}", r.took)
    } else if line.contains("panicked") || line.contains("RUST_BACKTRACE") {
        "panicked".to_string()
    } else if r.code.is_none() {
        "killed by a signal (out of memory under RLIMIT_AS?)".to_string()
    } else if r.code != Some(code) {
        format!("exit {:?}, expected {code}", r.code)
    } else if line.lines().count() != 1 {
        format!("{} lines on stderr, expected one", line.lines().count())
    } else if !line.contains(names) {
        format!("the error does not name `{names}`")
    } else if !r.stdout.is_empty() {
        "printed a result on stdout".to_string()
    } else {
        println!("ok   {case}: {line}");
        return None;
    };
    Some(format!("{case}: {problem}\n  stderr: {}", r.stderr.trim_end()))
}

fn dir() -> PathBuf {
    let d = std::env::temp_dir().join(format!("twinarm-bad-inputs-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn write(d: &Path, name: &str, bytes: impl AsRef<[u8]>) -> String {
    let p = d.join(name);
    std::fs::write(&p, bytes).unwrap();
    p.display().to_string()
}

fn good_scene() -> String {
    let r = run(&os(&["scene", "generate", "--seed", "1"]));
    assert_eq!(r.code, Some(0), "{}", r.stderr);
    r.stdout
}

fn garbage(n: usize) -> Vec<u8> {
    let mut x: u64 = 0x9E37_79B9_7F4A_7C15;
    (0..n)
        .map(|_| {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            x as u8
        })
        .collect()
}

/// The bad files, each with the command that reads it.
fn file_cases(d: &Path) -> Vec<(String, Vec<OsString>, String)> {
    let mut cases = Vec::new();
    let scene = good_scene();
    let scene_path = write(d, "good_scene.json", &scene);
    let sv: serde_json::Value = serde_json::from_str(&scene).unwrap();
    let edit = |f: &dyn Fn(&mut serde_json::Value)| {
        let mut v = sv.clone();
        f(&mut v);
        v.to_string()
    };
    // scene files
    let mut scenes: Vec<(&str, Vec<u8>)> = vec![
        ("empty", Vec::new()),
        ("garbage", garbage(4096)),
        ("huge", vec![b' '; 2 << 20]),
        ("truncated", scene.as_bytes()[..scene.len() / 2].to_vec()),
        (
            "xy_3_elements",
            edit(&|v| v["cubes"][0]["xy_m"].as_array_mut().unwrap().push(0.into())).into_bytes(),
        ),
        (
            "xy_1e300",
            edit(&|v| v["cubes"][0]["xy_m"][0] = serde_json::json!(1e300)).into_bytes(),
        ),
        ("deep_nesting", "[".repeat(100_000).into_bytes()),
    ];
    scenes.push(("not_utf8", vec![0xFF, 0xFE, b'{', b'}']));
    for (name, bytes) in scenes {
        let p = write(d, &format!("scene_{name}.json"), bytes);
        cases.push((format!("scene {name}"), os(&["scene", "check", &p]), p));
    }
    for p in ["/dev/zero", "/nonexistent/scene.json"] {
        cases.push((format!("scene {p}"), os(&["scene", "check", p]), p.to_string()));
    }
    let dir_path = d.display().to_string();
    cases.push((
        "scene is a directory".into(),
        os(&["scene", "check", &dir_path]),
        dir_path,
    ));

    // robot files
    let robot = include_str!("../../assets/robot/jaka_zu3.toml");
    let block = |header: &str| {
        let start = robot.find(header).unwrap();
        let len = robot[start..].find("\n\n").unwrap();
        robot[start..start + len].to_string()
    };
    let robots: Vec<(String, String)> = vec![
        ("7_joints".into(), format!("{robot}\n{}\n", block("[[joints]]"))),
        (
            format!("{}_link_boxes", LINK_COUNT + 1),
            format!("{robot}\n{}\n", block("[[link_boxes]]")),
        ),
        (
            "xyz_4_elements".into(),
            robot.replacen(
                "xyz_m = [-0.002, 0.0, -0.00001]",
                "xyz_m = [-0.002, 0.0, -0.00001, 0.0]",
                1,
            ),
        ),
        ("garbage".into(), String::from_utf8_lossy(&garbage(2048)).into_owned()),
    ];
    for (name, text) in robots {
        let p = write(d, &format!("robot_{name}.toml"), text);
        cases.push((
            format!("robot {name}"),
            os(&["fk", "--joints", "0,0,0,0,0,0", "--robot", &p]),
            p,
        ));
    }
    cases.push((
        "robot /dev/zero".into(),
        os(&["fk", "--joints", "0,0,0,0,0,0", "--robot", "/dev/zero"]),
        "/dev/zero".into(),
    ));

    // cell files
    let cell = include_str!("../../assets/cell/paper.toml");
    for (name, from, to) in [
        (
            "3_paper_obstacles",
            "paper_obstacles_xy_m = [[-0.10, 0.45], [0.10, 0.45]]",
            "paper_obstacles_xy_m = [[-0.10, 0.45], [0.10, 0.45], [0.0, 0.5]]",
        ),
        (
            "cube_size_4_elements",
            "cube_size_m = [0.03, 0.03, 0.06]",
            "cube_size_m = [0.03, 0.03, 0.06, 0.01]",
        ),
        (
            "negative_cube",
            "cube_size_m = [0.03, 0.03, 0.06]",
            "cube_size_m = [-0.03, 0.03, 0.06]",
        ),
    ] {
        assert!(cell.contains(from), "{from}");
        let p = write(d, &format!("cell_{name}.toml"), cell.replacen(from, to, 1));
        cases.push((
            format!("cell {name}"),
            os(&["scene", "check", &scene_path, "--cell", &p]),
            p,
        ));
    }
    cases.push((
        "cell /dev/zero".into(),
        os(&["scene", "check", &scene_path, "--cell", "/dev/zero"]),
        "/dev/zero".into(),
    ));

    // recordings
    let rec = serde_json::to_value(Recorder::new("plan", &JAKA_ZU3, &PAPER_CELL).unwrap().recording()).unwrap();
    let redit = |f: &dyn Fn(&mut serde_json::Value)| {
        let mut v = rec.clone();
        f(&mut v);
        v.to_string()
    };
    let good = rec.to_string();
    let recordings: Vec<(&str, Vec<u8>)> = vec![
        ("truncated", good.as_bytes()[..good.len() / 2].to_vec()),
        ("garbage", garbage(4096)),
        (
            "negative_cube",
            redit(&|v| v["cell"]["cube_size_m"][0] = serde_json::json!(-0.03)).into_bytes(),
        ),
        (
            "infinite_table",
            redit(&|v| v["cell"]["table"]["max_xy_m"][0] = serde_json::json!(1e300)).into_bytes(),
        ),
        (
            "inverted_picking_area",
            redit(&|v| {
                let min = v["cell"]["picking_area"]["min_xy_m"].clone();
                v["cell"]["picking_area"]["min_xy_m"] = v["cell"]["picking_area"]["max_xy_m"].clone();
                v["cell"]["picking_area"]["max_xy_m"] = min;
            })
            .into_bytes(),
        ),
        (
            "opening_minus_1",
            redit(&|v| v["cell"]["gripper"]["max_opening_m"] = serde_json::json!(-1.0)).into_bytes(),
        ),
        (
            "huge_summary",
            good.replacen(
                "\"summary\":null",
                &format!("\"summary\":[{}0]", "0,".repeat(20 << 20)),
                1,
            )
            .into_bytes(),
        ),
    ];
    for (name, bytes) in recordings {
        let p = write(d, &format!("recording_{name}.json"), bytes);
        cases.push((format!("replay {name}"), os(&["replay", &p]), p));
    }
    cases.push((
        "replay /dev/zero".into(),
        os(&["replay", "/dev/zero"]),
        "/dev/zero".into(),
    ));

    // camera images
    let huge_png = png_header_only(20_000, 20_000);
    for (name, bytes) in [
        ("20000x20000", huge_png),
        ("garbage", garbage(4096)),
        ("empty", Vec::new()),
    ] {
        let p = write(d, &format!("image_{name}.png"), bytes);
        cases.push((format!("perceive {name}"), os(&["perceive", "--image", &p]), p));
    }
    cases.push((
        "perceive /dev/zero".into(),
        os(&["perceive", "--image", "/dev/zero"]),
        "/dev/zero".into(),
    ));

    // policy files
    let obs = vec!["0"; twinarm_shared::OBS_DIM].join(",");
    let model = || onnx::float_onnx_model(&MlpWeights::random_policy(5), &ExportMeta::default()).unwrap();
    let mut string_init = model();
    string_init
        .graph
        .as_mut()
        .unwrap()
        .initializer
        .push(tract_onnx::pb::TensorProto {
            name: "extra".into(),
            data_type: tract_onnx::pb::tensor_proto::DataType::String as i32,
            dims: vec![3],
            raw_data: vec![1, 2, 3],
            ..Default::default()
        });
    let mut no_nodes = model();
    no_nodes.graph.as_mut().unwrap().node.clear();
    let mut nan = model();
    for t in &mut nan.graph.as_mut().unwrap().initializer {
        if t.raw_data.len() >= 4 {
            t.raw_data[..4].copy_from_slice(&f32::NAN.to_le_bytes());
        } else if let Some(v) = t.float_data.first_mut() {
            *v = f32::NAN;
        }
    }
    for (name, m) in [
        ("string_initializer", string_init),
        ("no_nodes", no_nodes),
        ("nan_weights", nan),
    ] {
        let p = write(d, &format!("policy_{name}.onnx"), m.encode_to_vec());
        cases.push((
            format!("policy {name}"),
            os(&["policy", "run", "--policy", &p, "--obs", &obs]),
            p,
        ));
    }
    // finite weights a flipped exponent bit made 1e38: the outputs are NaN
    let mut nan_outputs = model();
    for t in &mut nan_outputs.graph.as_mut().unwrap().initializer {
        if !t.name.ends_with(".weight") {
            continue;
        }
        let first = t.name == "l0.weight";
        let value = |i: usize| if first || i.is_multiple_of(2) { 1e38_f32 } else { -1e38 };
        for (i, c) in t.raw_data.chunks_exact_mut(4).enumerate() {
            c.copy_from_slice(&value(i).to_le_bytes());
        }
        for (i, v) in t.float_data.iter_mut().enumerate() {
            *v = value(i);
        }
    }
    let p = write(d, "policy_nan_outputs.onnx", nan_outputs.encode_to_vec());
    let half = vec!["0.5"; twinarm_shared::OBS_DIM].join(",");
    cases.push((
        "policy nan_outputs".into(),
        os(&["policy", "run", "--policy", &p, "--obs", &half]),
        p,
    ));
    for (name, bytes) in [("garbage", garbage(4096)), ("empty", Vec::new())] {
        let p = write(d, &format!("policy_{name}.onnx"), bytes);
        cases.push((
            format!("policy {name}"),
            os(&["policy", "run", "--policy", &p, "--obs", &obs]),
            p,
        ));
    }
    cases.push((
        "policy /dev/zero".into(),
        os(&["policy", "run", "--policy", "/dev/zero", "--obs", &obs]),
        "/dev/zero".into(),
    ));
    cases
}

fn crc32(bytes: &[u8]) -> u32 {
    let mut c = 0xFFFF_FFFFu32;
    for &b in bytes {
        c ^= u32::from(b);
        for _ in 0..8 {
            c = if c & 1 != 0 { 0xEDB8_8320 ^ (c >> 1) } else { c >> 1 };
        }
    }
    !c
}

/// A PNG whose header says `w` x `h` grey pixels, with almost no data.
fn png_header_only(w: u32, h: u32) -> Vec<u8> {
    let mut out = b"\x89PNG\r\n\x1a\n".to_vec();
    let mut push = |kind: &[u8], data: &[u8]| {
        let mut chunk = kind.to_vec();
        chunk.extend_from_slice(data);
        out.extend_from_slice(&(data.len() as u32).to_be_bytes());
        out.extend_from_slice(&chunk);
        out.extend_from_slice(&crc32(&chunk).to_be_bytes());
    };
    let mut ihdr = w.to_be_bytes().to_vec();
    ihdr.extend_from_slice(&h.to_be_bytes());
    ihdr.extend_from_slice(&[8, 0, 0, 0, 0]);
    push(b"IHDR", &ihdr);
    push(b"IDAT", &[0x78, 0x9c]);
    push(b"IEND", &[]);
    out
}

#[test]
fn every_bad_file_is_refused_in_one_line_naming_it() {
    let d = dir();
    let cases = file_cases(&d);
    let failures: Vec<String> = cases
        .iter()
        .filter_map(|(case, args, names)| refused(case, args, 2, names, HANG_AFTER))
        .collect();
    let _ = std::fs::remove_dir_all(&d);
    assert!(
        failures.is_empty(),
        "{} of {} bad files not refused cleanly:\n{}",
        failures.len(),
        cases.len(),
        failures.join("\n")
    );
}

/// A controller that answers every command after `reply` (a function of the
/// command's bytes) and so on; `None` trickles a space every 100 ms instead.
fn fake_controller(reply: Option<fn(&str) -> String>) -> u16 {
    let l = TcpListener::bind("127.0.0.1:0").unwrap();
    let port = l.local_addr().unwrap().port();
    thread::spawn(move || {
        for s in l.incoming() {
            let Ok(mut s) = s else { return };
            thread::spawn(move || {
                let end = Instant::now() + Duration::from_secs(30);
                let mut buf = [0u8; 4096];
                while Instant::now() < end {
                    match reply {
                        None => {
                            if s.write_all(b" ").is_err() {
                                return;
                            }
                            thread::sleep(Duration::from_millis(100));
                        }
                        Some(f) => {
                            let Ok(n) = s.read(&mut buf) else { return };
                            if n == 0 {
                                return;
                            }
                            let cmd = String::from_utf8_lossy(&buf[..n]).into_owned();
                            if s.write_all(f(&cmd).as_bytes()).is_err() {
                                return;
                            }
                        }
                    }
                }
            });
        }
    });
    port
}

fn huge_joints(cmd: &str) -> String {
    let name = ["get_robot_state", "get_joint_pos"]
        .into_iter()
        .find(|n| cmd.contains(n))
        .unwrap_or("other");
    format!(
        r#"{{"cmdName":"{name}","errorCode":"0","errorMsg":"","power":"powered_on","enable":"robot_enabled","joint_pos":[0,1e300,0,0,0,0]}}"#
    )
}

#[test]
fn a_trickling_or_lying_controller_is_a_link_failure_within_the_timeout() {
    let within = Duration::from_secs(15);
    let mut failures = Vec::new();
    let trickle = fake_controller(None);
    let addr = format!("127.0.0.1:{trickle}");
    failures.extend(refused(
        "diag jaka, trickling command port",
        &os(&["diag", "jaka", "--addr", &addr, "--timeout-ms", "500"]),
        4,
        &addr,
        within,
    ));
    let liar = fake_controller(Some(huge_joints));
    let addr = format!("127.0.0.1:{liar}");
    failures.extend(refused(
        "diag jaka, joints of 1e300 degrees",
        &os(&["diag", "jaka", "--addr", &addr, "--timeout-ms", "500"]),
        4,
        &addr,
        within,
    ));
    let sim =
        twinarm_host::jaka::SimController::spawn(twinarm_host::jaka::SimControllerConfig::loopback(0, 0)).unwrap();
    let addr = sim.command_addr().to_string();
    failures.extend(refused(
        "diag jaka, trickling status port",
        &os(&[
            "diag",
            "jaka",
            "--addr",
            &addr,
            "--status-port",
            &trickle.to_string(),
            "--timeout-ms",
            "500",
        ]),
        4,
        "127.0.0.1",
        within,
    ));
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

/// A gripper on a pseudo-terminal that answers every request with a 0x03
/// reply whose byte count is 0xFF, then noise.
fn noisy_gripper() -> String {
    let (mut master, mut slave) = (0, 0);
    let mut name = [0 as libc::c_char; 128];
    // SAFETY: the out-pointers are valid; name holds any pty path.
    let rc = unsafe {
        libc::openpty(
            &mut master,
            &mut slave,
            name.as_mut_ptr(),
            core::ptr::null(),
            core::ptr::null(),
        )
    };
    assert_eq!(rc, 0, "openpty failed");
    // SAFETY: openpty wrote a NUL-terminated path.
    let path = unsafe { core::ffi::CStr::from_ptr(name.as_ptr()) }
        .to_string_lossy()
        .into_owned();
    thread::spawn(move || {
        let _keep_slave_open = slave;
        let mut buf = [0u8; 256];
        let mut noise = vec![0x09, 0x03, 0xFF];
        noise.extend(core::iter::repeat_n(0xAA, 300));
        loop {
            // SAFETY: master is an open fd, buf a valid buffer.
            let n = unsafe { libc::read(master, buf.as_mut_ptr().cast(), buf.len()) };
            if n <= 0 {
                return;
            }
            // SAFETY: as above.
            unsafe { libc::write(master, noise.as_ptr().cast(), noise.len()) };
        }
    });
    path
}

#[test]
fn a_gripper_answering_noise_is_a_link_failure_not_a_panic() {
    let port = noisy_gripper();
    let failure = refused(
        "diag gripper, byte count 0xFF",
        &os(&["diag", "gripper", "--port", &port, "--timeout-ms", "100"]),
        4,
        &port,
        Duration::from_secs(15),
    );
    assert!(failure.is_none(), "{}", failure.unwrap_or_default());
}
