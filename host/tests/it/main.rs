//! The host's integration tests, one binary: one link of the host and its
//! dependencies instead of one per test file. Each file here is the module of
//! its name (`cargo test -p twinarm-host --test it jaka_link::` runs one).
//! Apart, each its own process: `env_alloc` (a counting global allocator) and
//! `layers` (reads the sources, links nothing of the host).

#[path = "../cli_common/mod.rs"]
mod cli_common;
#[path = "../env_common/mod.rs"]
mod env_common;
#[path = "../twin_common/mod.rs"]
mod twin_common;

mod adaptive_repair;
mod cli;
mod core_rollout;
mod env_determinism;
mod env_episodes;
mod env_expert;
mod env_observation;
mod env_rl_starts;
mod env_scripted;
mod experiment_cli;
mod gripper_link;
mod jaka_link;
mod link_hulls;
mod links_cli;
mod onnx_bad_files;
mod onnx_int8_matches_core;
mod perception_cli;
mod perception_opencv;
mod perception_robustness;
mod record_cli;
mod scene_cli;
mod scene_file;
mod scene_gen;
mod train_cli;
mod twin_certify;
mod twin_classes;
mod twin_errors;
mod twin_proptest;
mod twin_self_collision;
mod ui_api;
mod ui_cli;
mod ui_world;
