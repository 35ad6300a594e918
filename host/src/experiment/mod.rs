//! The paper's experiment on the twin: scenes by group, tasks in sequence,
//! each planned by a method, screened (certified) in the twin, placed and
//! measured; the table of the paper's Fig. 9.

pub mod noise;
pub mod perceived;
pub mod planners;
pub mod protocol;
pub mod report;
pub mod summary;

pub use planners::PlannerSetupError;
pub use protocol::{
    Executor, ExperimentConfig, ExperimentError, FailureKind, MethodName, TaskObservation, TaskRecord, run,
    run_executing, run_observed, run_with,
};
pub use summary::{Placing, Summary, paper_figures, table, table_with};
