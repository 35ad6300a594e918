//! The controller emulator's state of the last cycle, written by the cycle
//! thread and read by any other thread without a lock: a sequence lock over
//! atomic words. The writer never waits; a reader that overlaps a write
//! reads again.

use core::sync::atomic::{AtomicU64, Ordering, fence};

use twinarm_shared::{JOINT_COUNT, JointVector};

use super::servo_cycle::LateCycles;
use super::sim_robot::{STREAM_FAULT_ERRCODE, SimRobot, stream_fault_message};
use super::status::{RobotStatus, ServoTiming};

/// One cycle's state, as the status stream reports it.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Snapshot {
    /// Measured joints, radians.
    pub joint_actual: [f32; JOINT_COUNT],
    /// Setpoint, radians.
    pub joint_command: [f32; JOINT_COUNT],
    /// Powered on.
    pub powered: bool,
    /// Enabled.
    pub enabled: bool,
    /// In position.
    pub inpos: bool,
    /// In servo mode.
    pub servo: bool,
    /// Latched error code (0: none).
    pub errcode: i64,
    /// The servo stream's late cycles.
    pub late: LateCycles,
    /// The bound on consecutive late cycles.
    pub late_limit: u32,
    /// Cycles the cycle thread itself started a whole period or more late.
    pub overruns: u64,
}

impl Snapshot {
    /// The robot's state after a cycle.
    pub fn of(robot: &SimRobot, late: LateCycles, late_limit: u32, overruns: u64) -> Self {
        Self {
            joint_actual: robot.joints().rad,
            joint_command: robot.setpoint().rad,
            powered: robot.powered(),
            enabled: robot.enabled(),
            inpos: robot.in_position(),
            servo: robot.in_servo_mode(),
            errcode: robot.errcode(),
            late,
            late_limit,
            overruns,
        }
    }

    /// The status message of this state.
    pub fn status(&self) -> RobotStatus {
        let errmsg = match self.errcode {
            0 => String::new(),
            STREAM_FAULT_ERRCODE => stream_fault_message(self.late.max_consecutive_late, self.late_limit),
            code => format!("error {code}"),
        };
        RobotStatus {
            errcode: self.errcode,
            errmsg,
            joint_actual: JointVector::from_rad(self.joint_actual),
            joint_command: JointVector::from_rad(self.joint_command),
            powered_on: self.powered,
            enabled: self.enabled,
            inpos: self.inpos,
            emergency_stop: false,
            protective_stop: false,
            on_soft_limit: false,
            servo_timing: Some(ServoTiming {
                late_cycles: self.late.late_cycles,
                max_consecutive_late: self.late.max_consecutive_late,
                late_limit: self.late_limit,
                replaced_targets: self.late.replaced_targets,
                controller_overruns: self.overruns,
            }),
        }
    }
}

const WORDS: usize = 2 * JOINT_COUNT + 7;

fn encode(s: &Snapshot) -> [u64; WORDS] {
    let mut w = [0u64; WORDS];
    for i in 0..JOINT_COUNT {
        w[i] = u64::from(s.joint_actual[i].to_bits());
        w[JOINT_COUNT + i] = u64::from(s.joint_command[i].to_bits());
    }
    let k = 2 * JOINT_COUNT;
    w[k] = u64::from(s.powered) | u64::from(s.enabled) << 1 | u64::from(s.inpos) << 2 | u64::from(s.servo) << 3;
    w[k + 1] = s.errcode as u64;
    w[k + 2] = s.late.late_cycles;
    w[k + 3] = u64::from(s.late.max_consecutive_late) | u64::from(s.late.consecutive_late) << 32;
    w[k + 4] = s.late.replaced_targets;
    w[k + 5] = u64::from(s.late_limit);
    w[k + 6] = s.overruns;
    w
}

fn decode(w: &[u64; WORDS]) -> Snapshot {
    let k = 2 * JOINT_COUNT;
    Snapshot {
        joint_actual: core::array::from_fn(|i| f32::from_bits(w[i] as u32)),
        joint_command: core::array::from_fn(|i| f32::from_bits(w[JOINT_COUNT + i] as u32)),
        powered: w[k] & 1 != 0,
        enabled: w[k] & 2 != 0,
        inpos: w[k] & 4 != 0,
        servo: w[k] & 8 != 0,
        errcode: w[k + 1] as i64,
        late: LateCycles {
            late_cycles: w[k + 2],
            max_consecutive_late: w[k + 3] as u32,
            consecutive_late: (w[k + 3] >> 32) as u32,
            replaced_targets: w[k + 4],
        },
        late_limit: w[k + 5] as u32,
        overruns: w[k + 6],
    }
}

/// The slot: one writer (the cycle thread), any number of readers.
#[derive(Debug)]
pub struct StatusSlot {
    /// Odd while a write is under way.
    seq: AtomicU64,
    words: [AtomicU64; WORDS],
}

impl StatusSlot {
    /// A slot holding `s`.
    pub fn new(s: &Snapshot) -> Self {
        Self {
            seq: AtomicU64::new(0),
            words: encode(s).map(AtomicU64::new),
        }
    }

    /// Writes `s` (the single writer only; never waits).
    pub fn write(&self, s: &Snapshot) {
        let seq = self.seq.load(Ordering::Relaxed);
        self.seq.store(seq.wrapping_add(1), Ordering::Relaxed);
        fence(Ordering::Release);
        for (slot, w) in self.words.iter().zip(encode(s)) {
            slot.store(w, Ordering::Relaxed);
        }
        self.seq.store(seq.wrapping_add(2), Ordering::Release);
    }

    /// The last state written whole.
    pub fn read(&self) -> Snapshot {
        loop {
            let before = self.seq.load(Ordering::Acquire);
            if before & 1 == 1 {
                core::hint::spin_loop();
                continue;
            }
            let w: [u64; WORDS] = core::array::from_fn(|i| self.words[i].load(Ordering::Relaxed));
            fence(Ordering::Acquire);
            if self.seq.load(Ordering::Relaxed) == before {
                return decode(&w);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]

    use super::*;
    use std::sync::Arc;

    fn snapshot(n: u64) -> Snapshot {
        let v = n as f32;
        Snapshot {
            joint_actual: [v; JOINT_COUNT],
            joint_command: [-v; JOINT_COUNT],
            powered: n.is_multiple_of(2),
            enabled: true,
            inpos: false,
            servo: n.is_multiple_of(3),
            errcode: -(n as i64),
            late: LateCycles {
                late_cycles: n,
                max_consecutive_late: n as u32,
                consecutive_late: (n / 2) as u32,
                replaced_targets: n + 1,
            },
            late_limit: 12,
            overruns: n * 2,
        }
    }

    #[test]
    fn a_snapshot_round_trips() {
        let s = snapshot(77);
        let slot = StatusSlot::new(&Snapshot::default());
        slot.write(&s);
        assert_eq!(slot.read(), s);
    }

    #[test]
    fn readers_never_see_half_a_write() {
        let slot = Arc::new(StatusSlot::new(&snapshot(0)));
        let w = Arc::clone(&slot);
        let writer = std::thread::spawn(move || {
            for n in 1..20_000 {
                w.write(&snapshot(n));
            }
        });
        let mut last = 0;
        while !writer.is_finished() {
            let s = slot.read();
            let n = s.late.late_cycles;
            assert_eq!(s, snapshot(n), "a torn read");
            assert!(n >= last);
            last = n;
        }
        writer.join().unwrap();
        assert_eq!(slot.read(), snapshot(19_999));
    }
}
