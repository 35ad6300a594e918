//! The twinarm host, behind the `twinarm` command line: robot, cell and scene
//! files, the digital twin (collision screening and certification), the IK,
//! RL and adaptive planners and the paper's experiment, the RL environment and
//! PPO trainer, ONNX export and import, perception, the JAKA controller and
//! gripper links with their emulators, the executor that runs certified plans
//! through `twinarm-rt`, recordings, and the operator page server.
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
mod bench_cmd;
mod bench_collision_cmd;
mod bench_env_cmd;
mod bench_ipc_cmd;
mod bench_perception_cmd;
mod bench_policy_cmd;
mod bench_train_cmd;
pub mod bounded_read;
pub mod cell_file;
mod cli;
mod diag_cmd;
pub mod env;
pub mod experiment;
mod experiment_cmd;
mod fk_cmd;
pub mod gripper;
mod ik_cmd;
mod input;
pub mod jaka;
pub mod onnx;
mod perceive_cmd;
pub mod perception;
mod plan_cmd;
pub mod planner;
pub mod plot_font;
mod policy_cmd;
pub mod progress;
pub mod reach;
mod reach_cmd;
pub mod record;
mod render_cmd;
mod replay_cmd;
pub mod robot_file;
pub mod run;
mod run_cmd;
pub mod sampling;
mod scene_cmd;
pub mod scene_file;
pub mod scene_gen;
mod sim_cmd;
pub mod stats;
mod toml_strict;
pub mod train;
mod train_cmd;
pub mod twin;
pub mod ui;

pub use cli::run;
