//! Command-line arguments of `twinarm-rt`, checked with a clear message.

use std::path::PathBuf;

use anyhow::{anyhow, bail};
use twinarm_shared::PolicyCurriculum;

/// The parsed arguments.
pub(crate) struct Args {
    pub(crate) period_us: u64,
    pub(crate) service_prefix: String,
    pub(crate) policies: Vec<(PolicyCurriculum, PathBuf)>,
    pub(crate) priority: i32,
    pub(crate) max_steps: Option<u64>,
    /// The controller's following-error bound, radians (default: the controller's own).
    pub(crate) following_error_rad: Option<f32>,
    /// The fraction of the joint velocity limits plans run at (default: the controller's own).
    pub(crate) velocity_scale: Option<f32>,
    /// Step once per host message instead of on the clock (IPC round-trip benchmark).
    pub(crate) step_on_message: bool,
}

const USAGE: &str = "usage: twinarm-rt [--period-ms MS (1..=100, default 8)] [--service-prefix NAME] \
                     [--policy approach|grab|place=FILE]... [--priority 1..=99] [--max-steps N] \
                     [--following-error-rad R (0 < R <= 0.5)] [--velocity-scale S (0 < S <= 1)] \
                     [--step-on-message]";

impl Args {
    pub(crate) fn parse(mut it: impl Iterator<Item = String>) -> anyhow::Result<Self> {
        let mut a = Self {
            period_us: 8_000,
            service_prefix: "twinarm".to_owned(),
            policies: Vec::new(),
            priority: 80,
            max_steps: None,
            following_error_rad: None,
            velocity_scale: None,
            step_on_message: false,
        };
        while let Some(flag) = it.next() {
            let mut value = |name: &str| it.next().ok_or_else(|| anyhow!("{name} needs a value\n{USAGE}"));
            match flag.as_str() {
                "--period-ms" => {
                    let v = value("--period-ms")?;
                    let ms: f64 = v
                        .parse()
                        .map_err(|_| anyhow!("--period-ms {v}: not a number\n{USAGE}"))?;
                    if !(1.0..=100.0).contains(&ms) {
                        bail!("--period-ms {v}: must be within 1..=100 ms");
                    }
                    a.period_us = (ms * 1e3).round() as u64;
                }
                "--service-prefix" => {
                    let v = value("--service-prefix")?;
                    if v.is_empty() || !v.chars().all(|c| c.is_ascii_alphanumeric() || "_-/".contains(c)) {
                        bail!("--service-prefix {v:?}: use letters, digits, '_', '-', '/'");
                    }
                    a.service_prefix = v;
                }
                "--policy" => {
                    let v = value("--policy")?;
                    let (name, path) = v
                        .split_once('=')
                        .ok_or_else(|| anyhow!("--policy {v}: expected CURRICULUM=FILE"))?;
                    let c = match name {
                        "approach" => PolicyCurriculum::Approach,
                        "grab" => PolicyCurriculum::Grab,
                        "place" => PolicyCurriculum::Place,
                        _ => bail!("--policy {v}: curriculum must be approach, grab or place"),
                    };
                    a.policies.push((c, PathBuf::from(path)));
                }
                "--priority" => {
                    let v = value("--priority")?;
                    let p: i32 = v.parse().map_err(|_| anyhow!("--priority {v}: not an integer"))?;
                    if !(1..=99).contains(&p) {
                        bail!("--priority {v}: must be within 1..=99");
                    }
                    a.priority = p;
                }
                "--max-steps" => {
                    let v = value("--max-steps")?;
                    a.max_steps = Some(v.parse().map_err(|_| anyhow!("--max-steps {v}: not a count"))?);
                }
                "--following-error-rad" => {
                    let v = value("--following-error-rad")?;
                    let r: f32 = v
                        .parse()
                        .map_err(|_| anyhow!("--following-error-rad {v}: not a number\n{USAGE}"))?;
                    if !(r > 0.0 && r <= 0.5) {
                        bail!("--following-error-rad {v}: must be within (0, 0.5] rad");
                    }
                    a.following_error_rad = Some(r);
                }
                "--velocity-scale" => {
                    let v = value("--velocity-scale")?;
                    let s: f32 = v
                        .parse()
                        .map_err(|_| anyhow!("--velocity-scale {v}: not a number\n{USAGE}"))?;
                    if !(s > 0.0 && s <= 1.0) {
                        bail!("--velocity-scale {v}: must be within (0, 1]");
                    }
                    a.velocity_scale = Some(s);
                }
                "--step-on-message" => a.step_on_message = true,
                "--help" | "-h" => bail!("{USAGE}"),
                other => bail!("unknown argument {other:?}\n{USAGE}"),
            }
        }
        Ok(a)
    }
}
