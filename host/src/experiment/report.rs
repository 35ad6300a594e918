//! The experiment's report folder (`twinarm experiment --report DIR`):
//! `report.md` (the tables and what they mean), `fig9.png` (the paper's
//! Fig. 9 bars: the paper's physical figures beside ours), one
//! `paths/g{group}_c{cube}_{method}.png` per task the policy planned or
//! repaired (the IK path against the planned one, from above and from the
//! side, coloured by the method that made each part, with the point where
//! the IK path collided), and `results.json` (every task's record).

use std::path::{Path, PathBuf};

use plotters::prelude::*;
use serde::Serialize;
use twinarm_rt_core::Chain;
use twinarm_shared::{CellSpec, Method, RobotModel};

use super::protocol::{ExperimentConfig, MethodName, TaskObservation, TaskRecord};
use super::summary::{Summary, name, paper_figures};
use crate::atomic_write::write_atomic;
use crate::planner::IkMethod;
use crate::planner::screen::{Screening, screen};
use crate::plot_font;
use crate::record::point_segments;
use crate::twin::{Twin, TwinConfig};

/// One method's run of the experiment.
pub struct MethodRun {
    /// What ran.
    pub config: ExperimentConfig,
    /// Its figures.
    pub summary: Summary,
    /// Its tasks.
    pub records: Vec<TaskRecord>,
    /// The paths of the tasks the policy planned or repaired (with `--report`).
    pub paths: Vec<TaskPaths>,
}

/// The TCP paths of one task the policy planned or repaired, metres.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct TaskPaths {
    /// Group, 1-based.
    pub group: u64,
    /// The cube.
    pub cube: u8,
    /// The method.
    pub method: MethodName,
    /// The IK method's path from the same start (empty for the rl method).
    pub ik_tcp_m: Vec<[f32; 3]>,
    /// Where the IK path collided, when it did.
    pub ik_collision_tcp_m: Option<[f32; 3]>,
    /// The executed (certified) path.
    pub planned_tcp_m: Vec<[f32; 3]>,
    /// The method that made each point of it.
    pub planned_by: Vec<Method>,
    /// The target cube's centre.
    pub target_xy_m: [f32; 2],
    /// The obstacles' footprint centres.
    pub obstacles_xy_m: Vec<[f32; 2]>,
    /// Each obstacle's size (x, y, z), in the order of `obstacles_xy_m`.
    pub obstacle_sizes_m: Vec<[f32; 3]>,
    /// The cell's cube size (x, y, z).
    pub cube_size_m: [f32; 3],
}

impl TaskPaths {
    /// The paths of the task `obs`, when the policy planned or repaired it
    /// and its plan was certified; `ik` (the adaptive method's) re-plans
    /// the IK path from the same start.
    pub fn of(
        chain: &Chain,
        model: &RobotModel,
        cell: &CellSpec,
        method: MethodName,
        obs: &TaskObservation<'_>,
        ik: Option<&IkMethod>,
    ) -> Option<Self> {
        let needed = obs.record.repair.as_ref().is_some_and(|r| r.needed);
        let planned = obs.planned?;
        if !needed || !matches!(obs.screening, Some(Screening::Clear { .. })) {
            return None;
        }
        let tcp = |q: &twinarm_shared::JointVector| {
            let t = chain.tcp(q).t;
            [t.x, t.y, t.z]
        };
        let (ik_tcp_m, ik_collision_tcp_m) = match ik.and_then(|m| m.plan(obs.scene, obs.record.cube, &obs.start).ok())
        {
            Some(p) => {
                let hit = Twin::new(model, cell, obs.scene, TwinConfig::default())
                    .ok()
                    .and_then(|twin| match screen(&twin, &p) {
                        Ok(Screening::Collision { collision, .. }) => Some(tcp(&collision.joints)),
                        _ => None,
                    });
                (p.trajectory.iter().map(|t| tcp(&t.joints)).collect(), hit)
            }
            None => (Vec::new(), None),
        };
        let target = obs.scene.cube(obs.record.cube)?;
        Some(Self {
            group: obs.record.group,
            cube: obs.record.cube,
            method,
            ik_tcp_m,
            ik_collision_tcp_m,
            planned_tcp_m: planned.trajectory.iter().map(|t| tcp(&t.joints)).collect(),
            planned_by: point_segments(&planned.plan, planned.trajectory.len())
                .into_iter()
                .map(|(_, m)| m)
                .collect(),
            target_xy_m: target.xy_m,
            obstacles_xy_m: obs.scene.obstacles.iter().map(|o| o.xy_m).collect(),
            obstacle_sizes_m: obs.scene.obstacles.iter().map(|o| o.size_in(cell)).collect(),
            cube_size_m: cell.cube_size_m,
        })
    }
}

/// Why the report could not be written.
#[derive(Debug, thiserror::Error)]
#[error("report {path}: {message}")]
pub struct ReportError {
    /// The file or folder.
    pub path: PathBuf,
    /// What went wrong.
    pub message: String,
}

fn fail(path: &Path, e: impl core::fmt::Display) -> ReportError {
    ReportError {
        path: path.to_path_buf(),
        message: e.to_string(),
    }
}

/// Writes the report of `runs` into `dir` (created if missing); `tables`
/// is the text the command printed. Returns the Markdown file's path.
pub(crate) fn write(dir: &Path, runs: &[MethodRun], tables: &str) -> Result<PathBuf, ReportError> {
    let paths_dir = dir.join("paths");
    std::fs::create_dir_all(&paths_dir).map_err(|e| fail(&paths_dir, e))?;
    plot_font::ensure().map_err(|m| fail(dir, m))?;
    let summaries: Vec<&Summary> = runs.iter().map(|r| &r.summary).collect();
    let fig9 = dir.join("fig9.png");
    draw_fig9(&fig9, &summaries).map_err(|e| fail(&fig9, e))?;
    let mut md = String::new();
    md.push_str("# twinarm experiment report\n\n");
    if let Some(r) = runs.first() {
        md.push_str(&format!(
            "{} groups of seven tasks from scene seed {}, {:?} scenes; made by `twinarm experiment`.\n\n",
            r.config.groups, r.config.seed, r.config.scenes
        ));
    }
    md.push_str(
        "The paper's rows are its physical cell (Zhou et al., Fig. 9); ours are the twin, where a task counts \
         as a first-attempt success only if its whole path was certified collision-free and the cube landed \
         within 5 cm of the target. A task that could not be certified is never executed.\n\n",
    );
    md.push_str("![Fig. 9](fig9.png)\n\n```text\n");
    md.push_str(tables.trim_end());
    md.push_str("\n```\n\n## Tasks the policy planned or repaired\n\n");
    md.push_str(
        "Grey: the IK method's path from the same start (red dot: where the twin found it colliding); blue: \
         IK-made parts of the executed path; orange: policy-made parts. Left from above, right from the side \
         (y-z). Boxes are the obstacles, the small square the target cube.\n\n",
    );
    for run in runs {
        for p in &run.paths {
            let file = format!("g{}_c{}_{}.png", p.group, p.cube, method_slug(p.method));
            let out = paths_dir.join(&file);
            draw_paths(&out, p).map_err(|e| fail(&out, e))?;
            md.push_str(&format!(
                "- {}, group {}, cube {}: ![](paths/{file})\n",
                name(p.method),
                p.group,
                p.cube
            ));
        }
        if run.paths.is_empty() {
            md.push_str(&format!("- {}: none\n", name(run.summary.method)));
        }
    }
    let results = dir.join("results.json");
    let records: Vec<_> = runs
        .iter()
        .map(|r| serde_json::json!({"config": r.config, "summary": r.summary, "tasks": r.records}))
        .collect();
    let text = serde_json::to_string_pretty(&records).map_err(|e| fail(&results, e))?;
    write_atomic(&results, text.as_bytes()).map_err(|e| fail(&results, e))?;
    md.push_str("\nEvery task's record: [results.json](results.json).\n");
    let report = dir.join("report.md");
    write_atomic(&report, md.as_bytes()).map_err(|e| fail(&report, e))?;
    Ok(report)
}

fn method_slug(m: MethodName) -> &'static str {
    match m {
        MethodName::Ik => "ik",
        MethodName::Rl => "rl",
        MethodName::Adaptive => "adaptive",
        MethodName::IkGrasps => "ik-grasps",
    }
}

type DrawResult = Result<(), Box<dyn core::error::Error>>;

/// Three panels (collision avoidance, first-attempt success, placing
/// accuracy), a pair of bars per method: the paper's and ours.
fn draw_fig9(out: &Path, summaries: &[&Summary]) -> DrawResult {
    let root = BitMapBackend::new(out, (1500, 500)).into_drawing_area();
    root.fill(&WHITE)?;
    let root = root.titled(
        "Fig. 9: the paper's physical cell (grey) and twinarm on the twin (blue)",
        (plot_font::FAMILY, 22),
    )?;
    let panels = root.split_evenly((1, 3));
    let metrics: [(&str, &str); 3] = [
        ("collision avoidance", "%"),
        ("first-attempt success", "%"),
        ("placing accuracy (planned, mean)", "mm"),
    ];
    for (k, (panel, (title, unit))) in panels.iter().zip(metrics).enumerate() {
        let values: Vec<(MethodName, Option<f64>, Option<f64>)> = summaries
            .iter()
            .map(|s| {
                let paper = paper_figures(s.method);
                match k {
                    0 => (s.method, paper.map(|p| p.0), Some(s.collision_avoidance_pct)),
                    1 => (s.method, paper.map(|p| p.1), Some(s.first_attempt_success_pct)),
                    _ => (s.method, paper.map(|p| p.2), s.placing_mean_mm),
                }
            })
            .collect();
        let top = values
            .iter()
            .flat_map(|(_, p, o)| [p.unwrap_or(0.0), o.unwrap_or(0.0)])
            .fold(1.0f64, f64::max)
            * 1.15;
        let n = values.len().max(1) as f64;
        let mut chart = ChartBuilder::on(panel)
            .caption(title, (plot_font::FAMILY, 18))
            .margin(12)
            .x_label_area_size(35)
            .y_label_area_size(50)
            .build_cartesian_2d(0.0..n, -top * 0.08..top)?;
        chart
            .configure_mesh()
            .disable_x_mesh()
            .x_labels(0)
            .y_desc(unit)
            .label_style((plot_font::FAMILY, 13))
            .draw()?;
        for (i, (method, paper, ours)) in values.iter().enumerate() {
            let x = i as f64;
            chart.draw_series([Text::new(
                name(*method),
                (x + 0.1, -top * 0.03),
                (plot_font::FAMILY, 13),
            )])?;
            // the ablation has no paper figure
            if let Some(paper) = paper {
                chart.draw_series([Rectangle::new(
                    [(x + 0.1, 0.0), (x + 0.45, *paper)],
                    RGBColor(150, 150, 150).filled(),
                )])?;
                chart.draw_series([Text::new(
                    format!("{paper:.0}"),
                    (x + 0.15, paper + top * 0.02),
                    (plot_font::FAMILY, 13),
                )])?;
            }
            match ours {
                Some(v) => {
                    chart.draw_series([Rectangle::new([(x + 0.55, 0.0), (x + 0.9, *v)], BLUE.filled())])?;
                    let text = if k == 2 { format!("{v:.2}") } else { format!("{v:.0}") };
                    chart.draw_series([Text::new(text, (x + 0.57, v + top * 0.02), (plot_font::FAMILY, 13))])?;
                }
                None => {
                    chart.draw_series([Text::new("none placed", (x + 0.5, top * 0.05), (plot_font::FAMILY, 12))])?;
                }
            }
        }
    }
    root.present()?;
    Ok(())
}

/// The task's paths from above (x-y) and from the side (y-z).
fn draw_paths(out: &Path, p: &TaskPaths) -> DrawResult {
    let root = BitMapBackend::new(out, (1200, 520)).into_drawing_area();
    root.fill(&WHITE)?;
    let root = root.titled(
        &format!("{}: group {}, cube {}", name(p.method), p.group, p.cube),
        (plot_font::FAMILY, 20),
    )?;
    let panels = root.split_evenly((1, 2));
    let all: Vec<[f32; 3]> = p.ik_tcp_m.iter().chain(p.planned_tcp_m.iter()).copied().collect();
    let bounds = |axis: usize, pad: f32| {
        let (lo, hi) = all
            .iter()
            .map(|v| v[axis])
            .fold((f32::INFINITY, f32::NEG_INFINITY), |(a, b), v| (a.min(v), b.max(v)));
        if lo.is_finite() {
            (f64::from(lo - pad), f64::from(hi + pad))
        } else {
            (-0.5, 0.5)
        }
    };
    for (panel, (ax, ay)) in panels.iter().zip([(0usize, 1usize), (1, 2)]) {
        let (x0, x1) = bounds(ax, 0.08);
        let (mut y0, y1) = bounds(ay, 0.08);
        if ay == 2 {
            y0 = y0.min(0.0);
        }
        let mut chart = ChartBuilder::on(panel)
            .caption(
                if ay == 1 {
                    "from above (x-y)"
                } else {
                    "from the side (y-z)"
                },
                (plot_font::FAMILY, 16),
            )
            .margin(12)
            .x_label_area_size(35)
            .y_label_area_size(50)
            .build_cartesian_2d(x0..x1, y0..y1)?;
        chart
            .configure_mesh()
            .x_desc(if ax == 0 { "x (m)" } else { "y (m)" })
            .y_desc(if ay == 1 { "y (m)" } else { "z (m)" })
            .label_style((plot_font::FAMILY, 12))
            .draw()?;
        // obstacles and the target cube
        let boxes = p
            .obstacles_xy_m
            .iter()
            .zip(&p.obstacle_sizes_m)
            .map(|(o, size)| (*o, *size, RGBColor(120, 80, 40)))
            .chain([(p.target_xy_m, p.cube_size_m, RGBColor(40, 150, 40))]);
        for (xy, size, colour) in boxes {
            let (cx, hx, cy, hy) = if ay == 1 {
                (xy[0], size[0] / 2.0, xy[1], size[1] / 2.0)
            } else {
                (xy[1], size[1] / 2.0, size[2] / 2.0, size[2] / 2.0)
            };
            chart.draw_series([Rectangle::new(
                [
                    (f64::from(cx - hx), f64::from(cy - hy)),
                    (f64::from(cx + hx), f64::from(cy + hy)),
                ],
                colour.mix(0.35).filled(),
            )])?;
        }
        let pt = |v: &[f32; 3]| (f64::from(v[ax]), f64::from(v[ay]));
        chart.draw_series(LineSeries::new(
            p.ik_tcp_m.iter().map(pt),
            RGBColor(150, 150, 150).stroke_width(2),
        ))?;
        for (w, by) in p.planned_tcp_m.windows(2).zip(p.planned_by.iter().skip(1)) {
            let colour = match by {
                Method::Ik => BLUE,
                Method::Policy => RGBColor(240, 130, 0),
            };
            chart.draw_series(LineSeries::new([pt(&w[0]), pt(&w[1])], colour.stroke_width(2)))?;
        }
        if let Some(hit) = &p.ik_collision_tcp_m {
            chart.draw_series([Circle::new(pt(hit), 6, RED.filled())])?;
        }
    }
    root.present()?;
    Ok(())
}
