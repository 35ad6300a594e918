//! The twinarm host, behind the `twinarm` command line: robot, cell and scene
//! files, the digital twin (collision screening and certification), the IK,
//! RL and adaptive planners and the paper's experiment, the RL environment and
//! PPO trainer, ONNX export and import, perception, the JAKA controller and
//! gripper links with their emulators, the executor that runs certified plans
//! through `twinarm-rt`, recordings, and the operator page server.
//!
//! # Layers
//!
//! Imports point down. From the top:
//!
//! 1. `cli` (`host/src/cli/`): the command line, one file per
//!    command, benches in `cli/bench/`, `CmdError` / `Output` / exit codes in
//!    `cli/output.rs`. No other module imports it; library pieces the
//!    commands share (planner construction, policy loading) live in their
//!    modules.
//! 2. [`ui`] and [`run`]: the page server and the executor that runs
//!    certified plans through `twinarm-rt`; `run` does not import `ui`.
//! 3. [`experiment`] (the paper's protocol and table, the planner factory)
//!    and [`record`] (recordings).
//! 4. [`methods`]: the learned methods (adaptive, rl) and their policy
//!    rollouts, above the environment and the trainer.
//! 5. [`train`] (PPO) above [`env`] (the RL environment).
//! 6. [`planner`] and [`reach`]: the pipeline's steps (task geometry,
//!    grasps, the IK method, trajectories, screening in the twin). They
//!    import neither the environment, the trainer, the learned methods nor
//!    the experiment.
//! 7. The leaves: files ([`robot_file`], [`cell_file`], [`scene_file`],
//!    [`scene_gen`]), the twin ([`twin`]), the links ([`jaka`], [`gripper`]),
//!    the emulated cell's world ([`cell_world`]),
//!    [`perception`], [`onnx`], the checker [`cyclictest`] and small helpers ([`plan_stack`], ...). They import only each other.
//!
//! `host/tests/layers.rs` reads every file's `crate::` paths and fails on an
//! import that runs back up.
//!
//! ```
//! use std::path::Path;
//!
//! # fn main() -> Result<(), twinarm_host::robot_file::RobotFileError> {
//! let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../assets/robot/jaka_zu3.toml");
//! let model = twinarm_host::robot_file::load(&path)?;
//! assert_eq!(model, twinarm_shared::JAKA_ZU3);
//! # Ok(())
//! # }
//! ```

pub mod atomic_write;
pub mod bounded_read;
pub mod cell_file;
pub mod cell_world;
mod cli;
pub mod cyclictest;
pub mod env;
pub mod experiment;
pub mod gripper;
mod input;
pub mod jaka;
pub mod methods;
pub mod onnx;
pub mod perception;
pub mod plan_stack;
pub mod planner;
pub mod plot_font;
pub mod progress;
pub mod reach;
pub mod record;
pub mod robot_file;
pub mod run;
pub mod sampling;
pub mod scene_file;
pub mod scene_gen;
pub mod stats;
mod toml_strict;
pub mod train;
pub mod twin;
pub mod ui;

pub use cli::run;
