//! `twinarm scene generate` and `twinarm scene check`: make a scene from a
//! seed (JSON on stdout), or validate a scene file.

use std::path::PathBuf;

use serde::Serialize;

use crate::cli::cell_arg::{CellArg, SceneCmdError};
use crate::cli::{CmdError, Output};
use crate::scene_file;
use crate::scene_gen::{self, SceneMode};

/// The `scene` subcommands.
#[derive(Debug, clap::Subcommand)]
pub(crate) enum SceneCommand {
    /// Generate a scene from a seed and print it as JSON (group g of the
    /// standard experiment is seed g); redirect it to save it
    Generate(GenerateArgs),
    /// Validate a scene file against the cell; prints a JSON summary
    Check(CheckArgs),
}

/// Arguments of `twinarm scene generate`.
#[derive(Debug, clap::Args)]
pub(crate) struct GenerateArgs {
    /// Seed of the layout (SplitMix64); equal seeds give identical scenes
    #[arg(long, value_name = "S")]
    seed: u64,
    /// paper: obstacles at the paper's fixed positions; random-obstacles:
    /// obstacles at random in and around the picking area; cluttered: 3-6
    /// obstacles of varied sizes, cubes beside them, the place area partly obstructed
    #[arg(long, value_enum, default_value_t = SceneMode::Paper)]
    mode: SceneMode,
    #[command(flatten)]
    cell: CellArg,
}

/// Arguments of `twinarm scene check`.
#[derive(Debug, clap::Args)]
pub(crate) struct CheckArgs {
    /// The scene file (JSON, as `twinarm scene generate` prints it)
    #[arg(value_name = "FILE")]
    file: PathBuf,
    #[command(flatten)]
    cell: CellArg,
}

/// What `twinarm scene check` prints.
#[derive(Debug, Serialize)]
struct CheckJson {
    cubes: usize,
    obstacles: usize,
    valid: bool,
}

pub(crate) fn run(command: &SceneCommand) -> Result<Output, CmdError> {
    match command {
        SceneCommand::Generate(args) => {
            let cell = args.cell.load().map_err(SceneCmdError::from)?;
            let scene = scene_gen::generate(&cell, args.seed, args.mode).map_err(|source| SceneCmdError::Generate {
                seed: args.seed,
                source,
            })?;
            let json = scene_file::to_json(&scene).map_err(|e| CmdError::Output(e.to_string()))?;
            Ok(Output { json, exit_code: 0 })
        }
        SceneCommand::Check(args) => {
            let cell = args.cell.load().map_err(SceneCmdError::from)?;
            let scene = scene_file::load(&args.file, &cell).map_err(SceneCmdError::from)?;
            Output::json(
                &CheckJson {
                    cubes: scene.cubes.len(),
                    obstacles: scene.obstacles.len(),
                    valid: true,
                },
                0,
            )
        }
    }
}
