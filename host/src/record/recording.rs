//! The recording types, reading (with every check a replay relies on) and
//! writing. The format is described in the [module doc](super).

use std::fs;
use std::io::{self, BufRead, Read};
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use twinarm_shared::{CellSpec, Cube, GripperCommand, Method, Phase, Plan, RobotModel, Scene};

use super::header::{Header, Scalar};
use crate::atomic_write::write_atomic;
use crate::experiment::MethodName;

/// The `format` field of every recording.
pub const FORMAT: &str = "twinarm-recording";
/// The version this build writes and reads.
pub const RECORDING_VERSION: u32 = 1;
/// Largest recording read, bytes (an experiment of 10 groups is a few MiB).
pub const MAX_FILE_BYTES: u64 = 256 << 20;

/// A scene a recording's tasks were planned in.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RecordedScene {
    /// The experiment group (1-based), when the scene is one.
    pub group: Option<u64>,
    /// The scene.
    pub scene: Scene,
}

/// One trajectory point with where it came from.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RecordedPoint {
    /// Joint angles, radians.
    pub joints: [f32; 6],
    /// Finger gap, metres.
    pub opening_m: f32,
    /// The cube held, if any.
    pub held_cube: Option<u8>,
    /// The task phase.
    pub phase: Phase,
    /// The plan segment that made the point (0 for the start point).
    pub segment: u16,
    /// The method that made that segment.
    pub made_by: Method,
    /// TCP position at the point, metres (host forward kinematics).
    pub tcp_m: [f32; 3],
}

/// Where a path collided in the twin.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RecordedCollision {
    /// The colliding pair (moving body, static body).
    pub pair: [String; 2],
    /// The task phase of the colliding motion.
    pub phase: Phase,
    /// The motion's index within the screened part of the path.
    pub segment: usize,
    /// Where along that motion, 0..=1.
    pub s: f32,
    /// Clearance there, metres.
    pub clearance_m: f32,
    /// The joints there, radians.
    pub joints: [f32; 6],
    /// The TCP there, metres.
    pub tcp_m: [f32; 3],
}

/// What screening in the twin found.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "result", rename_all = "snake_case", deny_unknown_fields)]
pub enum RecordedScreening {
    /// The whole task is certified.
    Certified {
        /// Least certified clearance, metres.
        min_clearance_m: f32,
        /// Where the cube landed.
        placed: Cube,
        /// Distance of the landed cube's centre from the place target, mm.
        placing_error_mm: f32,
    },
    /// The path collides.
    Collision(RecordedCollision),
    /// No plan was made.
    NotPlanned {
        /// Why.
        reason: String,
    },
}

/// One servo step of an execution.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ExecutedSample {
    /// Time since the execution started, seconds.
    pub t_s: f64,
    /// The controller's setpoint, radians.
    pub setpoint: [f32; 6],
    /// The robot's measured joints, radians.
    pub measured: [f32; 6],
}

/// A gripper command during an execution, and its outcome.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GripperEvent {
    /// When it was commanded, seconds since the execution started.
    pub t_s: f64,
    /// Open or close.
    pub command: GripperCommand,
    /// When the gripper reported it done (none: it never did).
    pub done_t_s: Option<f64>,
    /// The gap between the fingers once they stopped, metres (none: not known).
    #[serde(default)]
    pub opening_m: Option<f32>,
    /// The gripper reported an object held once the fingers stopped (none: not known).
    #[serde(default)]
    pub object_held: Option<bool>,
    /// Why the command failed (none: it did not).
    #[serde(default)]
    pub fault: Option<String>,
}

/// A fault, with when it happened.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RecordedFault {
    /// Seconds since the execution (or the run) started.
    pub t_s: f64,
    /// What happened, one line.
    pub fault: String,
}

/// The measured figures of one task.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TaskMetrics {
    /// Planning plus screening time, microseconds.
    pub plan_time_us: f64,
    /// Joint-space path length, radians.
    pub path_length_rad: f32,
    /// The tool had to tilt.
    pub tilted: bool,
    /// Collision-free and placed within the success radius without a retry.
    pub first_attempt_success: bool,
    /// Placing error, mm (placed tasks).
    pub placing_error_mm: Option<f32>,
    /// Repair tries used (adaptive).
    pub repair_tries: Option<u32>,
    /// Largest distance of a measured joint from its setpoint during execution, radians.
    pub max_following_error_rad: Option<f32>,
    /// Largest distance of the executed (measured) end from the plan's last point, radians.
    pub end_error_rad: Option<f32>,
}

/// One task: its plan, trajectory, screening and, if run, execution.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RecordedTask {
    /// Index into [`Recording::scenes`].
    pub scene: usize,
    /// The experiment group, if any.
    pub group: Option<u64>,
    /// The cube picked.
    pub cube: u8,
    /// The method asked for.
    pub method: MethodName,
    /// The plan (none when none was made).
    pub plan: Option<Plan>,
    /// The planned trajectory (certified when `screening` says so).
    pub trajectory: Vec<RecordedPoint>,
    /// What screening found.
    pub screening: RecordedScreening,
    /// The collision of the IK path that the adaptive method repaired.
    pub ik_collision: Option<RecordedCollision>,
    /// The IK path that collided (adaptive, when repaired or tried).
    pub ik_trajectory: Vec<RecordedPoint>,
    /// Executed steps (empty when not executed).
    pub executed: Vec<ExecutedSample>,
    /// Gripper commands while executing.
    pub gripper_events: Vec<GripperEvent>,
    /// Faults while executing.
    pub faults: Vec<RecordedFault>,
    /// Figures.
    pub metrics: TaskMetrics,
}

/// A whole recording (see the [module doc](super)).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Recording {
    /// Always [`FORMAT`].
    pub format: String,
    /// Always [`RECORDING_VERSION`] for what this build writes.
    pub version: u32,
    /// What wrote it (`plan`, `experiment`, `ui`, `run`).
    pub source: String,
    /// The arm.
    pub robot: RobotModel,
    /// The cell.
    pub cell: CellSpec,
    /// The scenes.
    pub scenes: Vec<RecordedScene>,
    /// The tasks, in the order they ran.
    pub tasks: Vec<RecordedTask>,
    /// The experiment's summary, when the recording is of one (read with a
    /// bound on its size).
    #[serde(default, deserialize_with = "super::bounded_value::option")]
    pub summary: Option<serde_json::Value>,
    /// Faults of the whole run.
    pub faults: Vec<RecordedFault>,
}

/// Most bytes of a recording's first line read to tell its form: a header
/// line of the lines form (the robot and the cell) is a few KiB.
const FIRST_LINE_BYTES: u64 = 1 << 20;

/// Whether `start` (a file's first bytes) begins with the header line of
/// the lines form.
fn in_lines(start: &[u8]) -> bool {
    let Some(end) = start.iter().position(|b| *b == b'\n') else {
        return false;
    };
    serde_json::from_slice::<Header>(&start[..end]).is_ok_and(|h| super::journal::is_lines(&h.format))
}

/// Where a text ends, as serde_json counts positions: 1-based line, and
/// the bytes of the last line.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
struct EndPos {
    newlines: usize,
    column: usize,
}

impl EndPos {
    fn of(bytes: &[u8]) -> Self {
        let mut end = Self::default();
        end.feed(bytes);
        end
    }

    fn feed(&mut self, chunk: &[u8]) {
        match chunk.iter().rposition(|b| *b == b'\n') {
            Some(i) => {
                self.newlines += chunk.iter().filter(|b| **b == b'\n').count();
                self.column = chunk.len() - i - 1;
            }
            None => self.column += chunk.len(),
        }
    }

    /// Whether serde_json's error position `e` is at this end (its last byte).
    fn reached_by(self, e: &serde_json::Error) -> bool {
        e.line() > self.newlines + 1 || (e.line() == self.newlines + 1 && e.column() >= self.column)
    }
}

/// The error of the first, loose pass: cut short or not JSON. `end`: where
/// the text ends. serde_json reports most texts cut short as an early end,
/// but a number cut short (`12.`, `1e`, `-`) as an invalid number at the
/// last byte: that is a truncation too.
fn json_error(e: &serde_json::Error, end: EndPos, path: &Path) -> RecordError {
    let number_cut_short = e.is_syntax() && end.reached_by(e) && e.to_string().starts_with("invalid number");
    if e.is_eof() || number_cut_short {
        RecordError::Truncated {
            path: path.to_path_buf(),
            line: e.line(),
            column: e.column(),
        }
    } else if e.is_data() {
        RecordError::NotARecording {
            path: path.to_path_buf(),
            problem: "not a JSON object".into(),
        }
    } else {
        RecordError::Malformed {
            path: path.to_path_buf(),
            problem: format!("malformed JSON: {e}"),
        }
    }
}

fn typed_error(e: &serde_json::Error, path: &Path) -> RecordError {
    RecordError::Malformed {
        path: path.to_path_buf(),
        problem: e.to_string(),
    }
}

fn check_header(h: &Header, path: &Path) -> Result<(), RecordError> {
    let p = || path.to_path_buf();
    match &h.format {
        Scalar::Str(f) if f == FORMAT => {}
        Scalar::Str(other) => {
            return Err(RecordError::NotARecording {
                path: p(),
                problem: format!("format is {other:?}, not {FORMAT:?}"),
            });
        }
        _ => {
            return Err(RecordError::NotARecording {
                path: p(),
                problem: format!("no \"format\": {FORMAT:?} field"),
            });
        }
    }
    match h.version {
        Scalar::U64(v) if v == u64::from(RECORDING_VERSION) => Ok(()),
        Scalar::U64(found) => Err(RecordError::WrongVersion { path: p(), found }),
        _ => Err(RecordError::Malformed {
            path: p(),
            problem: "\"version\" is missing or not a whole number".into(),
        }),
    }
}

/// Why a recording could not be read or written. Every variant names the file.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum RecordError {
    /// The file could not be read.
    #[error("recording {}: cannot read it: {source}", .path.display())]
    Read {
        /// The file.
        path: PathBuf,
        /// Why.
        source: io::Error,
    },
    /// The file is larger than [`MAX_FILE_BYTES`].
    #[error("recording {}: larger than {} bytes", .path.display(), MAX_FILE_BYTES)]
    TooLarge {
        /// The file.
        path: PathBuf,
    },
    /// The file ends before the JSON does.
    #[error("recording {}: truncated (the JSON ends early at line {line}, column {column})", .path.display())]
    Truncated {
        /// The file.
        path: PathBuf,
        /// Line of the end.
        line: usize,
        /// Column of the end.
        column: usize,
    },
    /// Not a recording at all (no `format` field or another one).
    #[error("recording {}: not a twinarm recording ({problem})", .path.display())]
    NotARecording {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        problem: String,
    },
    /// A recording of another version.
    #[error(
        "recording {}: version {found}, this twinarm reads version {}",
        .path.display(), RECORDING_VERSION
    )]
    WrongVersion {
        /// The file.
        path: PathBuf,
        /// The version in the file.
        found: u64,
    },
    /// Malformed JSON or a field missing, unknown or of the wrong type.
    #[error("recording {}: {problem}", .path.display())]
    Malformed {
        /// The file.
        path: PathBuf,
        /// What and where.
        problem: String,
    },
    /// The JSON is well formed but its contents do not fit together.
    #[error("recording {}: {problem}", .path.display())]
    Inconsistent {
        /// The file.
        path: PathBuf,
        /// What does not fit.
        problem: String,
    },
    /// The file could not be written.
    #[error("recording {}: cannot write it: {problem}", .path.display())]
    Write {
        /// The file.
        path: PathBuf,
        /// Why.
        problem: String,
    },
}

impl Recording {
    /// Reads and checks the recording at `path`, at most [`MAX_FILE_BYTES`],
    /// streamed into its types (never held whole as bytes or a JSON tree):
    /// one JSON object, or [lines](super::journal) (a torn last line is left
    /// out; [`Self::load_with_note`] says so).
    pub fn load(path: &Path) -> Result<Self, RecordError> {
        Self::load_with_note(path).map(|(r, _)| r)
    }

    /// As [`Self::load`], with the note that a recording in lines had its
    /// torn last line left out (a write that did not finish), naming the file.
    pub fn load_with_note(path: &Path) -> Result<(Self, Option<String>), RecordError> {
        let read = |source| RecordError::Read {
            path: path.to_path_buf(),
            source,
        };
        let open = || fs::File::open(path).map(|f| io::BufReader::new(f.take(MAX_FILE_BYTES + 1)));
        let mut first = Vec::new();
        open()
            .and_then(|r| r.take(FIRST_LINE_BYTES).read_until(b'\n', &mut first))
            .map_err(read)?;
        if in_lines(&first) {
            let size = fs::metadata(path).map_err(read)?.len();
            if size > MAX_FILE_BYTES {
                return Err(RecordError::TooLarge {
                    path: path.to_path_buf(),
                });
            }
            let (rec, note) = super::journal::read_lines(open().map_err(read)?, path)?;
            return Ok((rec.checked(path)?, note));
        }
        let (mut size, mut end, mut buf) = (0_u64, EndPos::default(), vec![0_u8; 64 * 1024]);
        let mut reader = open().map_err(read)?;
        loop {
            let n = reader.read(&mut buf).map_err(read)?;
            if n == 0 {
                break;
            }
            size += n as u64;
            end.feed(&buf[..n]);
        }
        if size > MAX_FILE_BYTES {
            return Err(RecordError::TooLarge {
                path: path.to_path_buf(),
            });
        }
        let header = serde_json::from_reader(open().map_err(read)?).map_err(|e| json_error(&e, end, path))?;
        check_header(&header, path)?;
        let rec: Recording = serde_json::from_reader(open().map_err(read)?).map_err(|e| typed_error(&e, path))?;
        Ok((rec.checked(path)?, None))
    }

    /// Parses and checks a recording's bytes (one JSON object, or lines: a
    /// torn last line is left out); `path` names it in errors.
    pub fn from_json(bytes: &[u8], path: &Path) -> Result<Self, RecordError> {
        if in_lines(&bytes[..bytes.len().min(FIRST_LINE_BYTES as usize)]) {
            let (rec, _) = super::journal::read_lines(bytes, path)?;
            return rec.checked(path);
        }
        let header = serde_json::from_slice(bytes).map_err(|e| json_error(&e, EndPos::of(bytes), path))?;
        check_header(&header, path)?;
        let rec: Recording = serde_json::from_slice(bytes).map_err(|e| typed_error(&e, path))?;
        rec.checked(path)
    }

    fn checked(self, path: &Path) -> Result<Self, RecordError> {
        self.check().map_err(|problem| RecordError::Inconsistent {
            path: path.to_path_buf(),
            problem,
        })?;
        Ok(self)
    }

    /// Checks what serde cannot, as a scene file is checked: the robot and
    /// the cell valid, scenes valid in the cell, indices in range, every
    /// number finite, finger gaps within the gripper's stroke.
    pub fn check(&self) -> Result<(), String> {
        self.robot.validate().map_err(|e| format!("robot: {e}"))?;
        self.cell.validate().map_err(|e| format!("cell: {e}"))?;
        let max_opening_m = self.cell.gripper.max_opening_m;
        let in_stroke = |o: f32| (0.0..=max_opening_m).contains(&o);
        for (k, f) in self.faults.iter().enumerate() {
            if !f.t_s.is_finite() {
                return Err(format!("faults[{k}].t_s is not finite"));
            }
        }
        for (i, s) in self.scenes.iter().enumerate() {
            s.scene.validate(&self.cell).map_err(|e| format!("scenes[{i}]: {e}"))?;
        }
        for (i, t) in self.tasks.iter().enumerate() {
            if t.scene >= self.scenes.len() {
                return Err(format!(
                    "tasks[{i}].scene is {}, but there are {} scenes",
                    t.scene,
                    self.scenes.len()
                ));
            }
            let finite = |v: &[f32]| v.iter().all(|x| x.is_finite());
            for (k, p) in t.trajectory.iter().chain(t.ik_trajectory.iter()).enumerate() {
                if !finite(&p.joints) || !finite(&p.tcp_m) || !p.opening_m.is_finite() {
                    return Err(format!("tasks[{i}]: trajectory point {k} is not finite"));
                }
                if !in_stroke(p.opening_m) {
                    return Err(format!(
                        "tasks[{i}]: trajectory point {k} opens the fingers {} m, outside the gripper's 0..={max_opening_m} m",
                        p.opening_m
                    ));
                }
            }
            let mut last_t = f64::NEG_INFINITY;
            for (k, e) in t.executed.iter().enumerate() {
                if !finite(&e.setpoint) || !finite(&e.measured) || !e.t_s.is_finite() || e.t_s < last_t {
                    return Err(format!("tasks[{i}].executed[{k}] is not finite or goes back in time"));
                }
                last_t = e.t_s;
            }
            for (k, g) in t.gripper_events.iter().enumerate() {
                let done_ok = g.done_t_s.is_none_or(|d| d.is_finite() && d >= g.t_s);
                if !g.t_s.is_finite() || !done_ok || g.opening_m.is_some_and(|o| !in_stroke(o)) {
                    return Err(format!(
                        "tasks[{i}].gripper_events[{k}] is not finite, opens outside the stroke or is done before it was commanded"
                    ));
                }
            }
            for (k, f) in t.faults.iter().enumerate() {
                if !f.t_s.is_finite() {
                    return Err(format!("tasks[{i}].faults[{k}].t_s is not finite"));
                }
            }
            check_metrics(&t.metrics).map_err(|field| format!("tasks[{i}].metrics.{field} is not finite"))?;
            check_screening(&t.screening).map_err(|field| format!("tasks[{i}].screening.{field} is not finite"))?;
            if let Some(c) = &t.ik_collision {
                check_collision(c).map_err(|field| format!("tasks[{i}].ik_collision.{field} is not finite"))?;
            }
            if let Some(plan) = &t.plan
                && plan.cube_id != t.cube
            {
                return Err(format!(
                    "tasks[{i}]: the plan picks cube {}, the task cube {}",
                    plan.cube_id, t.cube
                ));
            }
        }
        Ok(())
    }

    /// Writes the recording to `path` (atomically: a reader never sees half a file).
    pub fn save(&self, path: &Path) -> Result<(), RecordError> {
        let w = |problem: String| RecordError::Write {
            path: path.to_path_buf(),
            problem,
        };
        let mut text = serde_json::to_string(self).map_err(|e| w(e.to_string()))?;
        text.push('\n');
        write_atomic(path, text.as_bytes()).map_err(|e| w(e.to_string()))
    }
}

/// The first field of `m` that is not finite.
fn check_metrics(m: &TaskMetrics) -> Result<(), &'static str> {
    let opt = |v: Option<f32>| v.is_none_or(f32::is_finite);
    for (ok, field) in [
        (m.plan_time_us.is_finite(), "plan_time_us"),
        (m.path_length_rad.is_finite(), "path_length_rad"),
        (opt(m.placing_error_mm), "placing_error_mm"),
        (opt(m.max_following_error_rad), "max_following_error_rad"),
        (opt(m.end_error_rad), "end_error_rad"),
    ] {
        if !ok {
            return Err(field);
        }
    }
    Ok(())
}

fn check_collision(c: &RecordedCollision) -> Result<(), &'static str> {
    if !c.s.is_finite() {
        return Err("s");
    }
    if !c.clearance_m.is_finite() {
        return Err("clearance_m");
    }
    if !c.joints.iter().chain(&c.tcp_m).all(|v| v.is_finite()) {
        return Err("joints");
    }
    Ok(())
}

fn check_screening(s: &RecordedScreening) -> Result<(), &'static str> {
    match s {
        RecordedScreening::Certified {
            min_clearance_m,
            placed,
            placing_error_mm,
        } => {
            if !min_clearance_m.is_finite() {
                return Err("min_clearance_m");
            }
            if !placing_error_mm.is_finite() {
                return Err("placing_error_mm");
            }
            if !placed.xy_m.iter().all(|v| v.is_finite()) || !placed.yaw_rad.is_finite() {
                return Err("placed");
            }
            Ok(())
        }
        RecordedScreening::Collision(c) => check_collision(c),
        RecordedScreening::NotPlanned { .. } => Ok(()),
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]

    use super::*;

    fn kind(text: &str) -> RecordError {
        Recording::from_json(text.as_bytes(), Path::new("x.json")).unwrap_err()
    }

    #[test]
    fn a_text_cut_inside_a_number_or_a_literal_is_truncated() {
        for cut in [
            "{\"a\": 12.",
            "{\"a\": 1e",
            "{\"a\": tr",
            "{\"a\": -",
            "{\"a\":\n  [1, 2",
            "{\"a\": \"x",
        ] {
            assert!(
                matches!(kind(cut), RecordError::Truncated { .. }),
                "{cut:?}: {}",
                kind(cut)
            );
        }
    }

    #[test]
    fn a_bad_byte_before_the_end_is_malformed_not_truncated() {
        for bad in ["{\"a\": 1}x", "{\"a\": 1.x}", "{\"a\": 1,,}", "{\"a\": 1}\n}"] {
            assert!(
                matches!(kind(bad), RecordError::Malformed { .. }),
                "{bad:?}: {}",
                kind(bad)
            );
        }
    }

    #[test]
    fn the_end_position_counts_lines_and_the_last_line() {
        let mut end = EndPos::default();
        end.feed(b"ab\ncd");
        end.feed(b"e");
        assert_eq!(end, EndPos { newlines: 1, column: 3 });
        assert_eq!(EndPos::of(b"abc\n"), EndPos { newlines: 1, column: 0 });
    }
}
