//! The `--cell` option the scene commands share, and why a cell or scene
//! given on the command line is refused.

use std::path::PathBuf;

use twinarm_shared::{CellSpec, PAPER_CELL};

use crate::cell_file::{self, CellFileError};
use crate::scene_file::SceneFileError;
use crate::scene_gen::GenerateError;

/// The cell option shared by the scene commands.
#[derive(Debug, clap::Args)]
pub(crate) struct CellArg {
    /// Cell file (TOML, the format of assets/cell/paper.toml). Default: the
    /// built-in paper cell (twinarm_shared::PAPER_CELL, equal to that file)
    #[arg(long, value_name = "FILE")]
    cell: Option<PathBuf>,
}

impl CellArg {
    pub(crate) fn load(&self) -> Result<CellSpec, CellFileError> {
        match &self.cell {
            Some(path) => cell_file::load(path),
            None => Ok(PAPER_CELL),
        }
    }
}

/// Why a scene command failed; all of it is bad input (exit 2).
#[derive(Debug, thiserror::Error)]
pub(crate) enum SceneCmdError {
    /// The `--cell` file is refused.
    #[error(transparent)]
    Cell(#[from] CellFileError),
    /// The scene file is refused.
    #[error(transparent)]
    SceneFile(#[from] SceneFileError),
    /// No scene can be generated for this cell.
    #[error("scene generate --seed {seed}: {source}")]
    Generate {
        /// The `--seed`.
        seed: u64,
        /// Why.
        source: GenerateError,
    },
}
