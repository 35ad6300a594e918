//! The recording types, reading (with every check a replay relies on) and
//! writing. The format is described in the [module doc](super).

use std::fs;
use std::io::{self, Read};
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use twinarm_shared::{CellSpec, Cube, GripperCommand, Method, Phase, Plan, RobotModel, Scene};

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
    /// The experiment's summary, when the recording is of one.
    pub summary: Option<serde_json::Value>,
    /// Faults of the whole run.
    pub faults: Vec<RecordedFault>,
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
    /// Reads and checks the recording at `path`.
    pub fn load(path: &Path) -> Result<Self, RecordError> {
        let read = |source| RecordError::Read {
            path: path.to_path_buf(),
            source,
        };
        let file = fs::File::open(path).map_err(read)?;
        let mut bytes = Vec::new();
        file.take(MAX_FILE_BYTES + 1).read_to_end(&mut bytes).map_err(read)?;
        if bytes.len() as u64 > MAX_FILE_BYTES {
            return Err(RecordError::TooLarge {
                path: path.to_path_buf(),
            });
        }
        Self::from_json(&bytes, path)
    }

    /// Parses and checks a recording's bytes; `path` names it in errors.
    pub fn from_json(bytes: &[u8], path: &Path) -> Result<Self, RecordError> {
        let p = || path.to_path_buf();
        // first as loose JSON: tells truncation, another format and another version apart
        let value: serde_json::Value = serde_json::from_slice(bytes).map_err(|e| {
            if e.is_eof() {
                RecordError::Truncated {
                    path: p(),
                    line: e.line(),
                    column: e.column(),
                }
            } else {
                RecordError::Malformed {
                    path: p(),
                    problem: format!("malformed JSON: {e}"),
                }
            }
        })?;
        match value.get("format").and_then(serde_json::Value::as_str) {
            Some(FORMAT) => {}
            Some(other) => {
                return Err(RecordError::NotARecording {
                    path: p(),
                    problem: format!("format is {other:?}, not {FORMAT:?}"),
                });
            }
            None => {
                return Err(RecordError::NotARecording {
                    path: p(),
                    problem: format!("no \"format\": {FORMAT:?} field"),
                });
            }
        }
        match value.get("version").and_then(serde_json::Value::as_u64) {
            Some(v) if v == u64::from(RECORDING_VERSION) => {}
            Some(found) => return Err(RecordError::WrongVersion { path: p(), found }),
            None => {
                return Err(RecordError::Malformed {
                    path: p(),
                    problem: "\"version\" is missing or not a whole number".into(),
                });
            }
        }
        let rec: Recording = serde_json::from_value(value).map_err(|e| RecordError::Malformed {
            path: p(),
            problem: e.to_string(),
        })?;
        rec.check()
            .map_err(|problem| RecordError::Inconsistent { path: p(), problem })?;
        Ok(rec)
    }

    /// Checks what serde cannot: indices in range, finite numbers, scenes valid in the cell.
    pub fn check(&self) -> Result<(), String> {
        self.robot.validate().map_err(|e| format!("robot: {e}"))?;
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
                if !g.t_s.is_finite() || !done_ok || g.opening_m.is_some_and(|o| !o.is_finite()) {
                    return Err(format!(
                        "tasks[{i}].gripper_events[{k}] is not finite or is done before it was commanded"
                    ));
                }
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
