//! The experiment's table, as the paper's Fig. 9, with the paper's physical
//! figures beside ours.

use serde::Serialize;

use super::protocol::{MethodName, TaskRecord};
use crate::stats::quantile;

/// The figures of one method over all tasks.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Summary {
    /// The method.
    pub method: MethodName,
    /// Tasks run.
    pub tasks: usize,
    /// Tasks whose path did not collide (in the scene it was planned in, nor
    /// in the true scene), percent.
    pub collision_avoidance_pct: f64,
    /// With perception or noise: the paths certified in the scene the
    /// planner saw that hit the true scene (`None`: the planner saw the truth).
    pub truth_collisions: Option<usize>,
    /// Tasks collision-free and placed within the success radius, percent.
    pub first_attempt_success_pct: f64,
    /// Mean placing error over placed cubes, mm.
    pub placing_mean_mm: Option<f64>,
    /// Largest placing error over placed cubes, mm.
    pub placing_max_mm: Option<f64>,
    /// Median planning time per task, microseconds.
    pub plan_time_median_us: f64,
    /// 95th percentile planning time per task, microseconds.
    pub plan_time_p95_us: f64,
    /// Tasks that could not be planned (a waypoint out of reach).
    pub unplanned: usize,
    /// Tasks that needed a tilted tool.
    pub tilted: usize,
    /// Collisions by pair, most frequent first.
    pub collisions_by_pair: Vec<(String, usize)>,
    /// Planning time of the planned tasks whose IK path was certified as
    /// first planned, median and p95, microseconds.
    pub plan_time_direct_us: Option<(f64, f64)>,
    /// Planning time of the planned tasks certified with another grasp's
    /// IK path (no policy), median and p95, microseconds.
    pub plan_time_regrasp_us: Option<(f64, f64)>,
    /// Planning time of the planned tasks the policy planned or repaired, median and p95, microseconds.
    pub plan_time_policy_us: Option<(f64, f64)>,
    /// Tasks the policy planned or repaired.
    pub policy_tasks: usize,
    /// Policy rollouts (tries) over those tasks.
    pub tries: u32,
    /// Median joint-space path length of the planned tasks, radians.
    pub path_length_median_rad: Option<f64>,
}

/// Median and p95 of `times`, when there are any.
fn spread(mut times: Vec<f64>) -> Option<(f64, f64)> {
    times.sort_by(f64::total_cmp);
    Some((quantile(&times, 0.5)?, quantile(&times, 0.95)?))
}

impl Summary {
    /// Summarises `records` of `method`.
    pub fn of(method: MethodName, records: &[TaskRecord]) -> Self {
        let n = records.len();
        let pct = |k: usize| if n == 0 { 0.0 } else { 100.0 * k as f64 / n as f64 };
        let placed: Vec<f64> = records
            .iter()
            .filter_map(|r| r.placing_error_mm.map(f64::from))
            .collect();
        let mut times: Vec<f64> = records.iter().map(|r| r.plan_time_us).collect();
        times.sort_by(f64::total_cmp);
        let mut pairs: Vec<(String, usize)> = Vec::new();
        for r in records {
            if let Some([a, b]) = &r.pair {
                let key = format!("{a} / {b}");
                match pairs.iter_mut().find(|(k, _)| *k == key) {
                    Some((_, c)) => *c += 1,
                    None => pairs.push((key, 1)),
                }
            }
        }
        pairs.sort_by(|a, b| b.1.cmp(&a.1).then(a.0.cmp(&b.0)));
        let planned: Vec<&TaskRecord> = records.iter().filter(|r| r.failure_kind.is_none()).collect();
        let by_policy = |r: &&TaskRecord| r.repair.as_ref().is_some_and(|p| p.needed && p.tries > 0);
        let regrasped = |r: &&TaskRecord| r.repair.as_ref().is_some_and(|p| p.needed && p.tries == 0);
        let policy: Vec<&TaskRecord> = planned.iter().copied().filter(by_policy).collect();
        let mut lengths: Vec<f64> = planned.iter().map(|r| f64::from(r.path_length_rad)).collect();
        lengths.sort_by(f64::total_cmp);
        Self {
            method,
            tasks: n,
            collision_avoidance_pct: pct(records.iter().filter(|r| !r.collided).count()),
            truth_collisions: records
                .iter()
                .any(|r| r.truth_collided.is_some())
                .then(|| records.iter().filter(|r| r.truth_collided == Some(true)).count()),
            first_attempt_success_pct: pct(records.iter().filter(|r| r.first_attempt_success).count()),
            placing_mean_mm: (!placed.is_empty()).then(|| placed.iter().sum::<f64>() / placed.len() as f64),
            placing_max_mm: placed.iter().copied().reduce(f64::max),
            plan_time_median_us: quantile(&times, 0.5).unwrap_or(0.0),
            plan_time_p95_us: quantile(&times, 0.95).unwrap_or(0.0),
            unplanned: records.iter().filter(|r| r.failure.is_some()).count(),
            tilted: records.iter().filter(|r| r.tilted).count(),
            collisions_by_pair: pairs,
            plan_time_direct_us: spread(
                planned
                    .iter()
                    .filter(|r| !by_policy(r) && !regrasped(r))
                    .map(|r| r.plan_time_us)
                    .collect(),
            ),
            plan_time_regrasp_us: spread(
                planned
                    .iter()
                    .filter(|r| regrasped(r))
                    .map(|r| r.plan_time_us)
                    .collect(),
            ),
            plan_time_policy_us: spread(policy.iter().map(|r| r.plan_time_us).collect()),
            policy_tasks: policy.len(),
            tries: policy.iter().filter_map(|r| r.repair.as_ref()).map(|p| p.tries).sum(),
            path_length_median_rad: quantile(&lengths, 0.5),
        }
    }
}

/// The paper's physical figures (Fig. 9): collision avoidance %, first-attempt
/// success %, placing accuracy mm; `None` for the ablation, which the paper does not have.
pub fn paper_figures(method: MethodName) -> Option<(f64, f64, f64)> {
    match method {
        MethodName::Ik => Some((43.0, 43.0, 3.0)),
        MethodName::Rl => Some((100.0, 41.0, 50.0)),
        MethodName::Adaptive => Some((100.0, 53.0, 19.0)),
        MethodName::IkGrasps => None,
    }
}

/// The method's name in the tables.
pub fn name(m: MethodName) -> &'static str {
    match m {
        MethodName::Ik => "IK (CCD)",
        MethodName::Rl => "RL (PPO)",
        MethodName::Adaptive => "adaptive (CCD+PPO)",
        MethodName::IkGrasps => "IK, other grasps (CCD)",
    }
}

/// Where a table's placing accuracy and first-attempt success come from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Placing {
    /// The plan's held-cube pose at the release (`twinarm experiment`).
    Planned,
    /// The rear camera's image of the emulated cell's world after each
    /// executed place (`twinarm run` on the emulated cell).
    RearCamera,
}

/// The table as Markdown: for each method the paper's row and ours, its
/// placing accuracy as planned.
pub fn table(summaries: &[Summary]) -> String {
    table_with(summaries, Placing::Planned)
}

/// [`table`] with the placing accuracy from `placing`.
pub fn table_with(summaries: &[Summary], placing: Placing) -> String {
    let (placing_head, source) = match placing {
        Placing::Planned => ("placing accuracy (planned)", "twinarm, twin"),
        Placing::RearCamera => ("placing accuracy (rear camera)", "twinarm, emulated cell"),
    };
    let mut out = String::new();
    out.push_str(&format!("| method | source | collision avoidance | first-attempt success | {placing_head} mean / max (mm) | plan time median / p95 (ms) | tasks | certified paths that hit the true scene |\n"));
    out.push_str("|---|---|---|---|---|---|---|---|\n");
    for s in summaries {
        if let Some((ca, fa, acc)) = paper_figures(s.method) {
            out.push_str(&format!(
                "| {} | paper, physical cell | {ca:.0} % | {fa:.0} % | {acc:.0} | - | 70 | - |\n",
                name(s.method)
            ));
        }
        let placing = match (s.placing_mean_mm, s.placing_max_mm) {
            (Some(m), Some(x)) => format!("{m:.2} / {x:.2}"),
            _ => "- (nothing placed)".to_string(),
        };
        // the truth is checked only where the planner did not see it
        let truth = s
            .truth_collisions
            .map_or("- (planned on the truth)".to_string(), |n| n.to_string());
        out.push_str(&format!(
            "| {} | {source} | {:.0} % | {:.0} % | {placing} | {:.2} / {:.2} | {} | {truth} |\n",
            name(s.method),
            s.collision_avoidance_pct,
            s.first_attempt_success_pct,
            s.plan_time_median_us / 1e3,
            s.plan_time_p95_us / 1e3,
            s.tasks
        ));
    }
    out
}

/// The second table: how each method planned (planning time split by
/// whether the policy was needed, tries, path length).
pub fn planning_table(summaries: &[Summary]) -> String {
    let ms = |t: Option<(f64, f64)>| t.map_or("-".to_string(), |(m, p)| format!("{:.2} / {:.2}", m / 1e3, p / 1e3));
    let mut out = String::new();
    out.push_str(
        "| method | plan time, IK path certified as planned: median / p95 (ms) | plan time, another grasp's IK path: median / p95 (ms) | plan time, policy planned or repaired: median / p95 (ms) | tasks by the policy | tries | path length median (rad) |\n",
    );
    out.push_str("|---|---|---|---|---|---|---|\n");
    for s in summaries {
        out.push_str(&format!(
            "| {} | {} | {} | {} | {} | {} | {} |\n",
            name(s.method),
            ms(s.plan_time_direct_us),
            ms(s.plan_time_regrasp_us),
            ms(s.plan_time_policy_us),
            s.policy_tasks,
            s.tries,
            s.path_length_median_rad.map_or("-".to_string(), |l| format!("{l:.2}"))
        ));
    }
    out
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

    use super::*;

    fn record(collided: bool, placed: Option<f32>, t: f64) -> TaskRecord {
        TaskRecord {
            group: 1,
            cube: 0,
            collided,
            truth_collided: None,
            pair: collided.then(|| ["gripper palm".to_string(), "cube 2".to_string()]),
            collision_phase: None,
            first_attempt_success: placed.is_some_and(|p| p < 50.0),
            placing_error_mm: placed,
            plan_time_us: t,
            failure: None,
            failure_kind: None,
            tilted: false,
            path_length_rad: 1.0,
            min_clearance_m: None,
            repair: None,
        }
    }

    #[test]
    fn the_summary_counts_collisions_successes_and_placements() {
        let r = [
            record(true, None, 10.0),
            record(false, Some(2.0), 30.0),
            record(false, Some(4.0), 20.0),
            record(false, Some(60.0), 40.0),
        ];
        let s = Summary::of(MethodName::Ik, &r);
        assert_eq!(s.tasks, 4);
        assert_eq!(s.collision_avoidance_pct, 75.0);
        assert_eq!(s.first_attempt_success_pct, 50.0);
        assert_eq!(s.placing_max_mm, Some(60.0));
        assert!((s.placing_mean_mm.unwrap() - 22.0).abs() < 1e-9);
        assert_eq!(s.plan_time_median_us, 20.0);
        assert_eq!(s.plan_time_p95_us, 40.0);
        assert_eq!(s.collisions_by_pair, vec![("gripper palm / cube 2".to_string(), 1)]);
        let t = table(&[s]);
        assert!(
            t.contains("| IK (CCD) | paper, physical cell | 43 % | 43 % | 3 |"),
            "{t}"
        );
        assert!(
            t.contains("| IK (CCD) | twinarm, twin | 75 % | 50 % | 22.00 / 60.00 |"),
            "{t}"
        );
    }
}
