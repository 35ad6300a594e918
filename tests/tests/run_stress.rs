//! `twinarm run --method ik --groups 2` on a busy machine: two CPU hogs (one
//! per core of a 2-core machine; as many as `available_parallelism` says)
//! spin beside it for the whole run. Host load must not become a fault: the
//! emulated controller runs its own 8 ms cycle and counts the cycles the
//! stream left without a target (late cycles, printed), but a busy machine
//! must not leave it more than its bound in a row. Every certified task must
//! run, with no fault and the certified digests.
//!
//! cyclictest (rt-tests) runs beside it over the same time, at the core's
//! priority with a thread on each CPU, and counts its wake-ups later than
//! one servo period: what the machine itself did to a real-time thread on
//! any CPU. A late cycle is a target more
//! than the controller's one-cycle reserve late; the test prints the late
//! cycles beside the servo cycles those wake-ups span, with the one cycle
//! that refills the reserve after each (`Histogram::stall_cycles`): more late
//! cycles than that is the host's own lateness.
//! A test file of its own, so no other test of this crate runs beside it.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, missing_docs)]

use core::sync::atomic::{AtomicBool, Ordering};
use std::process::Command;
use std::sync::Arc;

use twinarm_tests::{twinarm_binary, twinarm_rt_binary};

/// Threads that keep every core busy until dropped.
struct Hogs {
    stop: Arc<AtomicBool>,
    threads: Vec<std::thread::JoinHandle<u64>>,
}

impl Hogs {
    fn start(n: usize) -> Self {
        let stop = Arc::new(AtomicBool::new(false));
        let threads = (0..n)
            .map(|_| {
                let s = Arc::clone(&stop);
                std::thread::spawn(move || {
                    let mut x: u64 = 1;
                    while !s.load(Ordering::Relaxed) {
                        for _ in 0..10_000 {
                            x = core::hint::black_box(x.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1));
                        }
                    }
                    x
                })
            })
            .collect();
        Self { stop, threads }
    }
}

impl Drop for Hogs {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        for t in self.threads.drain(..) {
            let _ = t.join();
        }
    }
}

#[test]
fn two_groups_beside_two_cpu_hogs_run_every_certified_task_with_no_fault() {
    let bin = twinarm_binary().unwrap();
    let rt = twinarm_rt_binary().unwrap();
    let dir = std::env::temp_dir().join(format!("twinarm_run_stress_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let json = dir.join("run.json");
    let cores = std::thread::available_parallelism().map_or(2, |n| n.get()).max(2);
    // the machine's own stalls over the run, where cyclictest can run at real-time priority
    // (one thread per CPU: the run's threads are spread over them, and a stall on either can hold one up)
    let cyclic = match twinarm_host::cyclictest::start_per_cpu(80, 1_000) {
        Ok(c) => Some(c),
        Err(e) => {
            println!("no cyclictest beside the run ({e}): late cycles are not compared");
            None
        }
    };
    let hogs = Hogs::start(cores);
    let out = Command::new(bin)
        .args(["run", "--method", "ik", "--groups", "2", "--json"])
        .arg(&json)
        .env("TWINARM_RT_BIN", rt)
        .current_dir(&dir)
        .output()
        .unwrap();
    drop(hogs);
    let machine = cyclic.map(|c| c.stop());
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(0), "{stdout}\n{stderr}");
    assert!(stdout.contains("faults: 0"), "{stdout}");
    let report: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    let f = &report["figures"];
    let certified = f["certified"].as_u64().unwrap();
    assert!(certified >= 2, "{f}");
    assert_eq!(
        f["executed"].as_u64().unwrap(),
        certified,
        "every certified task ran: {f}"
    );
    assert_eq!(f["faults"].as_u64().unwrap(), 0, "{f}");
    assert_eq!(f["digests_equal"], serde_json::Value::Bool(true), "{f}");
    assert_eq!(report["tasks"].as_array().unwrap().len(), 14, "two groups of 7");
    // the controller's count of late cycles is reported (a measurement, printed, not bounded here)
    let late = f["servo_late_cycles"]
        .as_u64()
        .expect("the emulator reports its late cycles");
    let run = f["servo_max_consecutive_late"].as_u64().unwrap();
    assert!(run <= f["servo_late_limit"].as_u64().unwrap(), "{f}");
    println!(
        "beside {cores} hogs: controller late cycles {late} (longest run {run}), core steps without a fresh measurement {} (longest run {})",
        f["stale_measurements"], f["max_consecutive_stale"]
    );
    match machine {
        Some(Ok(h)) => {
            let stalls = h.at_least_us(8_000);
            let stall_cycles = h.stall_cycles(8_000);
            println!(
                "cyclictest beside it over the same time (FIFO 80, 1 ms, a thread per CPU): {} wake-ups, {stalls} later than one servo period (8 ms), spanning {stall_cycles} servo cycles with a refill after each; p99 {} us, max {} us",
                h.count(),
                h.quantile_us(0.99),
                h.max_us()
            );
            // printed beside each other, not bounded here: on a shared VM the
            // two can differ in either direction (docs/figures.md keeps them)
            println!(
                "late cycles {late} {} the {stall_cycles} servo cycles those wake-ups span",
                if late <= stall_cycles { "within" } else { "beyond" }
            );
        }
        Some(Err(e)) => panic!("cyclictest beside the run: {e}"),
        None => {}
    }
    std::fs::remove_dir_all(&dir).unwrap();
}
