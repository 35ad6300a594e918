//! `twinarm replay FILE`: reads a recording (refusing bad, truncated and
//! other-version files with the reason) and prints its summary as JSON.

use std::path::PathBuf;

use serde::Serialize;
use twinarm_shared::Method;

use crate::cli::{CmdError, Output};
use crate::input::InputError;
use crate::record::{RecordedScreening, Recording};

/// Arguments of `twinarm replay`.
#[derive(Debug, clap::Args)]
pub(crate) struct ReplayArgs {
    /// The recording (JSON, one object or lines, as `--record` writes it)
    #[arg(value_name = "FILE")]
    file: PathBuf,
}

#[derive(Serialize, Default)]
struct ReplaySummary {
    file: String,
    source: String,
    version: u32,
    scenes: usize,
    tasks: usize,
    certified: usize,
    collided: usize,
    not_planned: usize,
    repaired: usize,
    ik_segments: usize,
    policy_segments: usize,
    trajectory_points: usize,
    executed_tasks: usize,
    executed_steps: usize,
    executed_s: f64,
    gripper_events: usize,
    faults: usize,
    max_following_error_rad: Option<f32>,
    placing_mean_mm: Option<f32>,
    placing_max_mm: Option<f32>,
    experiment: Option<serde_json::Value>,
    /// A recording in lines whose torn last line was left out says so here.
    note: Option<String>,
}

fn summarise(file: &str, r: &Recording) -> ReplaySummary {
    let mut s = ReplaySummary {
        file: file.into(),
        source: r.source.clone(),
        version: r.version,
        scenes: r.scenes.len(),
        tasks: r.tasks.len(),
        faults: r.faults.len(),
        experiment: r.summary.clone(),
        ..ReplaySummary::default()
    };
    let mut placed = Vec::new();
    for t in &r.tasks {
        match &t.screening {
            RecordedScreening::Certified { placing_error_mm, .. } => {
                s.certified += 1;
                placed.push(*placing_error_mm);
            }
            RecordedScreening::Collision(_) => s.collided += 1,
            RecordedScreening::NotPlanned { .. } => s.not_planned += 1,
        }
        if let Some(plan) = &t.plan {
            let policy = plan.segments.iter().filter(|g| g.made_by == Method::Policy).count();
            s.policy_segments += policy;
            s.ik_segments += plan.segments.len() - policy;
            s.repaired += usize::from(policy > 0);
        }
        s.trajectory_points += t.trajectory.len();
        if !t.executed.is_empty() {
            s.executed_tasks += 1;
            s.executed_steps += t.executed.len();
            s.executed_s += t.executed.last().map_or(0.0, |e| e.t_s);
        }
        s.gripper_events += t.gripper_events.len();
        s.faults += t.faults.len();
        if let Some(e) = t.metrics.max_following_error_rad {
            s.max_following_error_rad = Some(s.max_following_error_rad.map_or(e, |m| m.max(e)));
        }
    }
    if !placed.is_empty() {
        s.placing_mean_mm = Some(placed.iter().sum::<f32>() / placed.len() as f32);
        s.placing_max_mm = placed.iter().copied().reduce(f32::max);
    }
    s
}

pub(crate) fn run(args: &ReplayArgs) -> Result<Output, CmdError> {
    let (rec, note) = Recording::load_with_note(&args.file).map_err(|e| InputError::new("FILE", e.to_string()))?;
    let mut summary = summarise(&args.file.display().to_string(), &rec);
    if let Some(note) = &note {
        eprintln!("twinarm: warning: {note}");
    }
    summary.note = note;
    Output::json(&summary, 0)
}
