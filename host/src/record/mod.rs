//! Recordings: one JSON file per `plan`, `experiment`, `run` or `ui` session
//! with everything needed to replay it and judge it. A session that records
//! as it goes (`ui`) writes the same recording as lines, appended entry by
//! entry ([`journal`]); reading takes either form. Every `experiment`
//! leaves one (a new file in [`default_path::DEFAULT_DIR`] unless told where).
//!
//! # Format, version 1
//!
//! A recording is one JSON object (UTF-8, at most [`MAX_FILE_BYTES`]); SI
//! units, radians, metres, seconds; unknown fields are refused.
//!
//! ```json
//! {
//!   "format": "twinarm-recording",        // always this string
//!   "version": 1,                         // RECORDING_VERSION; others are refused
//!   "source": "experiment",               // what wrote it: plan | experiment | ui | run
//!   "robot": { ...RobotModel... },        // the arm (joints, link boxes, tool), as the robot file
//!   "cell": { ...CellSpec... },           // table, areas, sizes, place target, gripper
//!   "scenes": [ { "group": 1, "scene": { "cubes": [...], "obstacles": [...] } } ],
//!   "tasks": [ {
//!     "scene": 0,                         // index into scenes: the scene as planned in
//!     "group": 1, "cube": 3, "method": "adaptive",
//!     "plan": { ...Plan... } | null,      // segments, each with made_by (ik | policy) and phase; digest
//!     "trajectory": [ { "joints": [6], "opening_m": 0.04, "held_cube": null, "phase": "approach",
//!                       "segment": 1, "made_by": "ik", "tcp_m": [x, y, z] } ],
//!     "screening": { "result": "certified", "min_clearance_m": .., "placed": {cube}, "placing_error_mm": .. }
//!                | { "result": "collision", "pair": [a, b], "phase": .., "segment": .., "s": ..,
//!                    "clearance_m": .., "joints": [6], "tcp_m": [3] }
//!                | { "result": "not_planned", "reason": ".." },
//!     "ik_collision": null | { ...the collision of the IK path the adaptive method repaired... },
//!     "executed": [ { "t_s": 0.008, "setpoint": [6], "measured": [6] } ],
//!     "gripper_events": [ { "t_s": 0.0, "command": "close", "done_t_s": 0.3,
//!                           "opening_m": 0.025, "object_held": true, "fault": null } ],
//!     "faults": [ { "t_s": 1.2, "fault": "following error ..." } ],
//!     "metrics": { "plan_time_us": .., "path_length_rad": .., "first_attempt_success": true, ... }
//!   } ],
//!   "summary": null | { ...the experiment's Summary... },
//!   "faults": [ { "t_s": .., "fault": ".." } ]   // faults of the whole run (a lost link)
//! }
//! ```
//!
//! The `trajectory` of a task whose screening is `certified` is its certified
//! trajectory (the points the controller regenerates and digests); `segment`
//! and `made_by` say which plan segment, and so which method, made each point
//! (point 0 is the start and belongs to segment 0). `tcp_m` is the TCP
//! position at the point from the host's forward kinematics, for drawing.
//! A gripper event's `opening_m`, `object_held` and `fault` may be left out
//! (read as null): `opening_m` and `object_held` are what the gripper
//! reported once its fingers stopped, `fault` why the command failed.

mod bounded_value;
pub mod default_path;
mod header;
pub mod journal;
pub mod recorder;
pub mod recording;

pub use journal::{Journal, LINES_FORMAT};
pub use recorder::{Recorder, point_segments};
pub use recording::{
    ExecutedSample, FORMAT, GripperEvent, MAX_FILE_BYTES, RECORDING_VERSION, RecordError, RecordedCollision,
    RecordedFault, RecordedPoint, RecordedScene, RecordedScreening, RecordedTask, Recording, TaskMetrics,
};
