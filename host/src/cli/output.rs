//! What a command gives back: its stdout line ([`Output`]), why it failed
//! ([`CmdError`]) and the exit codes: 0 ok, 2 bad input, 3 IK not converged,
//! 1 the output cannot be written, 4 the controller or gripper link failed,
//! 5 an internal error (a fault of twinarm itself, not of its input).
//! A leaf: every command imports it, it imports no command.

use super::cell_arg::SceneCmdError;
use crate::experiment::PlannerSetupError;
use crate::input::InputError;
use crate::robot_file::RobotFileError;

/// Exit code for bad input (clap uses it for usage errors too).
pub(crate) const EXIT_BAD_INPUT: u8 = 2;
/// Exit code when IK did not converge (the JSON result is still printed).
pub(crate) const EXIT_NOT_CONVERGED: u8 = 3;
/// Exit code when the output cannot be written.
const EXIT_OUTPUT: u8 = 1;
/// Exit code when the controller or gripper link failed.
pub(crate) const EXIT_LINK: u8 = 4;
/// Exit code of an internal error: twinarm itself failed (e.g. a planned
/// path it cannot screen), not its input; what was done before is reported.
pub(crate) const EXIT_INTERNAL: u8 = 5;

/// Why a command failed.
#[derive(Debug, thiserror::Error)]
pub(crate) enum CmdError {
    /// A command-line value is refused.
    #[error(transparent)]
    Input(#[from] InputError),
    /// The robot file is refused.
    #[error(transparent)]
    RobotFile(#[from] RobotFileError),
    /// A scene command's cell or scene is refused.
    #[error(transparent)]
    Scene(#[from] SceneCmdError),
    /// The output could not be made or written.
    #[error("cannot write the output: {0}")]
    Output(String),
    /// The controller or gripper link failed.
    #[error("{0}")]
    Link(String),
}

impl CmdError {
    pub(crate) fn exit_code(&self) -> u8 {
        match self {
            Self::Input(_) | Self::RobotFile(_) | Self::Scene(_) => EXIT_BAD_INPUT,
            Self::Output(_) => EXIT_OUTPUT,
            Self::Link(_) => EXIT_LINK,
        }
    }
}

/// What a command prints on stdout, and its exit code.
#[derive(Debug)]
pub(crate) struct Output {
    pub(crate) json: String,
    pub(crate) exit_code: u8,
}

impl Output {
    /// `value` as one line of JSON with exit code `exit_code`.
    pub(crate) fn json(value: &impl serde::Serialize, exit_code: u8) -> Result<Self, CmdError> {
        let json = serde_json::to_string(value).map_err(|e| CmdError::Output(e.to_string()))?;
        Ok(Self { json, exit_code })
    }
}

impl From<PlannerSetupError> for CmdError {
    /// A method's planner cannot be built: bad input, named by the option
    /// that chose what is refused.
    fn from(e: PlannerSetupError) -> Self {
        let flag = match &e {
            PlannerSetupError::Policy(_) => "--policy",
            PlannerSetupError::Env(_) => "--method",
            PlannerSetupError::Model(_) => "--robot",
        };
        Self::Input(InputError::new(flag, e.to_string()))
    }
}
