//! The paper's Fig. 6: the mean episode reward over training steps for each
//! curriculum, the adaptive and rl start modes on the same axes, one panel
//! per curriculum, from the CSV logs of a training folder.

use std::path::{Path, PathBuf};

use plotters::prelude::*;

use super::run::{TrainError, curriculum_name, read_log, start_name, stem};
use crate::env::{Curriculum, StartMode};
use crate::plot_font;

/// The figure's file name in a training folder.
pub const FIG6: &str = "fig6_cumulative_reward.png";

/// One curve: curriculum, start mode, `(steps, mean episode reward)` per update.
type Series = (Curriculum, StartMode, Vec<(u64, f32)>);

fn err(path: &Path, e: impl core::fmt::Display) -> TrainError {
    TrainError::File {
        path: path.to_path_buf(),
        message: e.to_string(),
    }
}

/// Draws the figure from the logs in `dir` (whichever of the six exist)
/// into `dir/FIG6`; returns its path, or `None` when there is no log.
pub fn plot_dir(dir: &Path) -> Result<Option<PathBuf>, TrainError> {
    let mut series: Vec<Series> = Vec::new();
    for c in Curriculum::ALL {
        for s in [StartMode::Adaptive, StartMode::Rl] {
            let p = dir.join(format!("{}.csv", stem(s, c)));
            if p.exists() {
                let rows: Vec<(u64, f32)> = read_log(&p)?.into_iter().filter(|(_, r)| r.is_finite()).collect();
                series.push((c, s, rows));
            }
        }
    }
    if series.is_empty() {
        return Ok(None);
    }
    let out = dir.join(FIG6);
    plot_font::ensure().map_err(|m| err(&out, m))?;
    draw(&out, &series).map_err(|e| err(&out, e))?;
    Ok(Some(out))
}

fn draw(out: &Path, series: &[Series]) -> Result<(), Box<dyn core::error::Error>> {
    let root = BitMapBackend::new(out, (1500, 480)).into_drawing_area();
    root.fill(&WHITE)?;
    let root = root.titled(
        "Mean episode reward per curriculum (paper Fig. 6): adaptive vs rl start",
        (plot_font::FAMILY, 22),
    )?;
    let panels = root.split_evenly((1, 3));
    for (panel, c) in panels.iter().zip(Curriculum::ALL) {
        let mine: Vec<_> = series.iter().filter(|(sc, _, _)| *sc == c).collect();
        let max_x = mine
            .iter()
            .flat_map(|(_, _, r)| r.iter().map(|p| p.0))
            .max()
            .unwrap_or(1)
            .max(1) as f64
            / 1e6;
        let (mut lo, mut hi) = mine
            .iter()
            .flat_map(|(_, _, r)| r.iter().map(|p| p.1))
            .fold((f32::INFINITY, f32::NEG_INFINITY), |(a, b), v| (a.min(v), b.max(v)));
        if !lo.is_finite() || !hi.is_finite() {
            (lo, hi) = (0.0, 1.0);
        }
        let pad = ((hi - lo) * 0.05).max(0.5);
        let mut chart = ChartBuilder::on(panel)
            .caption(curriculum_name(c), (plot_font::FAMILY, 20))
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(55)
            .build_cartesian_2d(0.0..max_x, f64::from(lo - pad)..f64::from(hi + pad))?;
        chart
            .configure_mesh()
            .x_desc("environment steps (millions)")
            .y_desc("mean episode reward")
            .label_style((plot_font::FAMILY, 14))
            .draw()?;
        for (_, s, rows) in mine {
            let colour = match s {
                StartMode::Adaptive => BLUE,
                StartMode::Rl => RED,
            };
            chart
                .draw_series(LineSeries::new(
                    rows.iter().map(|&(x, y)| (x as f64 / 1e6, f64::from(y))),
                    colour.stroke_width(2),
                ))?
                .label(start_name(*s))
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], colour.stroke_width(2)));
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .label_font((plot_font::FAMILY, 14))
            .draw()?;
    }
    root.present()?;
    Ok(())
}
