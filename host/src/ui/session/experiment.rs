//! The paper's experiment run from the page (planned in the twin, as
//! `twinarm experiment`), its recording saved, and the Fig. 9 figures.

use core::ops::ControlFlow;
use core::sync::atomic::Ordering;
use std::path::{Path, PathBuf};

use serde_json::{Value, json};

use super::{App, lock};
use crate::experiment::{self, ExperimentConfig, MethodName, Summary};
use crate::planner::PlanMethod;
use crate::record::{Recorder, default_path};
use crate::scene_gen::SceneMode;

impl App {
    pub(super) fn experiment(&self, method: MethodName, groups: u64) -> Result<Value, String> {
        if !(1..=10).contains(&groups) {
            return Err(format!("groups must be 1 to 10, not {groups}"));
        }
        if self.executing() {
            return Err("a motion is running: run the experiment once it has ended".into());
        }
        if self
            .experimenting
            .compare_exchange(false, true, Ordering::SeqCst, Ordering::SeqCst)
            .is_err()
        {
            return Err("an experiment is running: wait for it (or stop it)".into());
        }
        let generation = self.stop.generation();
        let out = self.run_experiment(method, groups, generation);
        self.experimenting.store(false, Ordering::SeqCst);
        out
    }

    fn run_experiment(&self, method: MethodName, groups: u64, generation: u64) -> Result<Value, String> {
        // a fresh planner, as `twinarm experiment` runs it
        let planner: Box<dyn PlanMethod> = match method {
            MethodName::Ik => Box::new(self.ik),
            MethodName::IkGrasps => Box::new(self.ik_grasps),
            MethodName::Adaptive => {
                if let Err(e) = &self.adaptive {
                    return Err(format!("adaptive is not available: {e}"));
                }
                Box::new(crate::ui::load_adaptive(&self.model, &self.cell, &self.policy_path)?)
            }
            MethodName::Rl => {
                if let Err(e) = &self.rl {
                    return Err(format!("rl is not available: {e}"));
                }
                Box::new(crate::ui::load_rl(&self.model, &self.cell)?)
            }
        };
        let config = ExperimentConfig {
            method,
            groups,
            seed: 1,
            scenes: SceneMode::Paper,
            noise: None,
        };
        // every experiment leaves a recording, as `twinarm experiment` does
        let mut recorder = Recorder::new("experiment", &self.model, &self.cell).map_err(|e| e.to_string())?;
        let ik = planner.repairs_ik_path().then(|| planner.ik());
        let mut done = 0_u64;
        let records = experiment::run_executing(
            &self.model,
            &self.cell,
            &config,
            planner.as_ref(),
            None,
            |_, _| {},
            // a stop cancels the experiment at its next certified task
            &mut |_, _, _| {
                if self.stop.cancelled(generation) {
                    ControlFlow::Break(())
                } else {
                    ControlFlow::Continue(())
                }
            },
            |obs| {
                done += 1;
                recorder.add_observed(method, &obs, ik);
            },
        )
        .map_err(|e| e.to_string())?;
        if self.stop.cancelled(generation) {
            return Err(format!(
                "cancelled by a stop after {done} tasks of {groups} groups (no table, no recording)"
            ));
        }
        let summary = Summary::of(method, &records);
        recorder.set_summary(&summary);
        let (recording, recording_error) = match self.save_experiment(&recorder, method, groups) {
            Ok(p) => (Some(p.display().to_string()), None),
            Err(e) => {
                self.push(&json!({"type": "fault", "fault": e}));
                (None, Some(e))
            }
        };
        let table = experiment::table(core::slice::from_ref(&summary));
        let v = json!({"table": table, "summary": summary, "groups": groups, "method": method,
            "recording": recording, "recording_error": recording_error});
        lock(&self.inner).last_experiment = Some(v.clone());
        Ok(v)
    }

    /// Writes an experiment's recording to a new file in `recordings/` of the current directory.
    fn save_experiment(&self, recorder: &Recorder, method: MethodName, groups: u64) -> Result<PathBuf, String> {
        let unix_s = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.as_secs());
        let method = format!("{method:?}").to_lowercase();
        let stem = default_path::experiment_stem(1, groups, 1, &method, unix_s);
        let dir = self.data_dir.root().join(default_path::DEFAULT_DIR);
        let path = default_path::reserve(&dir, &stem)
            .map_err(|e| format!("the experiment's recording in {}/: {e}", dir.display()))?;
        recorder.save(&path).map_err(|e| e.to_string())?;
        // relative to the data directory, as the page asks for files
        Ok(path
            .strip_prefix(self.data_dir.root())
            .map_or_else(|_| path.clone(), Path::to_path_buf))
    }
}

/// Each method's name in the tables and the paper's physical figures (Fig. 9;
/// `null` for the ablation), for the page's chart beside the results.
pub(super) fn fig9_methods() -> Value {
    let methods = [
        MethodName::Ik,
        MethodName::IkGrasps,
        MethodName::Adaptive,
        MethodName::Rl,
    ];
    let mut out = serde_json::Map::new();
    for m in methods {
        let paper = experiment::paper_figures(m).map(|(ca, fa, acc)| {
            json!({"collision_avoidance_pct": ca, "first_attempt_success_pct": fa, "placing_mean_mm": acc})
        });
        let key = serde_json::to_value(m)
            .ok()
            .and_then(|v| v.as_str().map(str::to_string))
            .unwrap_or_else(|| format!("{m:?}"));
        out.insert(key, json!({"name": experiment::summary::name(m), "paper": paper}));
    }
    Value::Object(out)
}
