//! The trainer's settings (`assets/policy/ppo.toml`): the paper's Table 2 as
//! defaults, plus the value-loss weight, gradient clipping and the step
//! budget. Loaded and validated, every error naming its field.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use twinarm_shared::HIDDEN;

use crate::env::Curriculum;

/// The paper's Table 2.
#[derive(Clone, Copy, Debug, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct PpoSettings {
    /// Experiences per gradient step.
    pub batch_size: usize,
    /// Experiences collected per update.
    pub buffer_size: usize,
    /// Initial learning rate (linear decay to 0 at `max_steps`).
    pub learning_rate: f32,
    /// Clip range of the ratio.
    pub epsilon: f32,
    /// GAE lambda.
    pub lambda: f32,
    /// Entropy bonus.
    pub beta: f32,
    /// Epochs per update.
    pub num_epoch: usize,
    /// Discount.
    pub gamma: f32,
    /// Hidden width (fixed by the policy's layout).
    pub hidden_units: usize,
    /// Steps per environment per update.
    pub time_horizon: usize,
}

/// What the paper leaves to defaults.
#[derive(Clone, Copy, Debug, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct ExtraSettings {
    /// Weight of the value loss.
    pub value_coef: f32,
    /// Global gradient-norm clip per network.
    pub max_grad_norm: f32,
    /// Environment steps per curriculum.
    pub max_steps: u64,
    /// Normalise advantages per minibatch.
    pub normalize_advantages: bool,
    /// Normalise the networks' inputs by the teacher's state statistics per
    /// curriculum ([`super::obs_norm`]), folded into the first layer at export.
    #[serde(default)]
    pub normalize_observations: bool,
}

/// Behavioural cloning of the scripted teacher ([`crate::env::expert_action`]),
/// as ML-Agents' `behavioral_cloning` option: the loss gains
/// `w * (-log pi(a_teacher | s))` on the states the policy visits, the
/// weight `w` decaying linearly from `strength` to `floor` over the first
/// `anneal_fraction` of the steps and staying at `floor` after (a floor
/// above 0 keeps the teacher labelling the policy's own states to the end,
/// as DAgger does).
#[derive(Clone, Copy, Debug, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct BcSettings {
    /// Initial weight (0: off, pure PPO).
    pub strength: f32,
    /// Share of the step budget over which the weight decays to `floor`.
    pub anneal_fraction: f32,
    /// The weight after the decay (0: PPO alone at the end).
    pub floor: f32,
    /// The teacher labels every environment's state on every this many steps
    /// (2-4 us a label on average; the rows between carry no cloning term).
    pub label_every: usize,
}

impl BcSettings {
    /// The cloning weight after `steps` of a `max_steps` budget: linear from
    /// `strength` to `floor` over `anneal_fraction` of the budget, `floor`
    /// after; 0 when `strength` is 0.
    pub fn weight_at(&self, steps: u64, max_steps: u64) -> f32 {
        if self.strength <= 0.0 {
            return 0.0;
        }
        let span = f64::from(self.anneal_fraction) * max_steps as f64;
        let left = if span > 0.0 {
            (1.0 - steps as f64 / span).max(0.0)
        } else {
            0.0
        };
        (f64::from(self.floor) + f64::from(self.strength - self.floor) * left) as f32
    }
}

/// Step budgets per curriculum (the optional `[steps]` table); a curriculum
/// left out trains for `extra.max_steps`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct StepBudgets {
    /// Approach's budget.
    pub approach: Option<u64>,
    /// Grab's budget.
    pub grab: Option<u64>,
    /// Place's budget.
    pub place: Option<u64>,
}

/// The whole file.
#[derive(Clone, Copy, Debug, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct PpoConfig {
    /// Table 2.
    pub ppo: PpoSettings,
    /// The rest.
    pub extra: ExtraSettings,
    /// Behavioural cloning of the teacher.
    pub bc: BcSettings,
    /// Per-curriculum step budgets (optional).
    #[serde(default)]
    pub steps: StepBudgets,
}

/// Why the settings were refused.
#[derive(Debug, thiserror::Error)]
pub enum PpoConfigError {
    /// The file could not be read.
    #[error("{path}: cannot read: {source}")]
    Read {
        /// The file.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// Not valid TOML for these settings.
    #[error("{path}: {message}")]
    Parse {
        /// The file.
        path: PathBuf,
        /// The parser's message.
        message: String,
    },
    /// A field holds a bad value.
    #[error("{field}: {want}")]
    Field {
        /// The field, `section.name`.
        field: &'static str,
        /// What it must be.
        want: &'static str,
    },
}

impl Default for PpoConfig {
    fn default() -> Self {
        Self {
            ppo: PpoSettings {
                batch_size: 512,
                buffer_size: 10240,
                learning_rate: 3e-4,
                epsilon: 0.2,
                lambda: 0.95,
                beta: 0.005,
                num_epoch: 3,
                gamma: 0.99,
                hidden_units: HIDDEN,
                time_horizon: 64,
            },
            extra: ExtraSettings {
                value_coef: 0.5,
                max_grad_norm: 0.5,
                max_steps: 600_000,
                normalize_advantages: true,
                normalize_observations: false,
            },
            bc: BcSettings {
                strength: 1.0,
                anneal_fraction: 0.8,
                floor: 0.0,
                label_every: 1,
            },
            steps: StepBudgets::default(),
        }
    }
}

fn check(ok: bool, field: &'static str, want: &'static str) -> Result<(), PpoConfigError> {
    if ok {
        Ok(())
    } else {
        Err(PpoConfigError::Field { field, want })
    }
}

fn unit(v: f32) -> bool {
    v.is_finite() && (0.0..=1.0).contains(&v)
}

impl PpoConfig {
    /// Environments stepped together: `buffer_size / time_horizon`.
    pub fn envs(&self) -> usize {
        self.ppo.buffer_size / self.ppo.time_horizon.max(1)
    }

    /// Environment steps for curriculum `c`: its `[steps]` entry, else `extra.max_steps`.
    pub fn max_steps_for(&self, c: Curriculum) -> u64 {
        let s = &self.steps;
        match c {
            Curriculum::Approach => s.approach,
            Curriculum::Grab => s.grab,
            Curriculum::Place => s.place,
        }
        .unwrap_or(self.extra.max_steps)
    }

    /// Checks every field; the first problem names its field.
    pub fn validate(&self) -> Result<(), PpoConfigError> {
        let p = &self.ppo;
        check((1..=65_536).contains(&p.batch_size), "ppo.batch_size", "in 1 ..= 65536")?;
        check(
            p.buffer_size >= p.batch_size && p.buffer_size <= 1 << 22,
            "ppo.buffer_size",
            "at least batch_size and at most 4194304",
        )?;
        check(
            p.learning_rate.is_finite() && p.learning_rate > 0.0 && p.learning_rate < 1.0,
            "ppo.learning_rate",
            "a finite number in (0, 1)",
        )?;
        check(unit(p.epsilon) && p.epsilon > 0.0, "ppo.epsilon", "in (0, 1]")?;
        check(unit(p.lambda), "ppo.lambda", "in 0 ..= 1")?;
        check(
            p.beta.is_finite() && (0.0..=1.0).contains(&p.beta),
            "ppo.beta",
            "in 0 ..= 1",
        )?;
        check((1..=100).contains(&p.num_epoch), "ppo.num_epoch", "in 1 ..= 100")?;
        check(unit(p.gamma), "ppo.gamma", "in 0 ..= 1")?;
        check(
            p.hidden_units == HIDDEN,
            "ppo.hidden_units",
            "128: the policy layout (twinarm_shared::HIDDEN) fixes it",
        )?;
        check(
            p.time_horizon >= 1 && p.buffer_size.is_multiple_of(p.time_horizon),
            "ppo.time_horizon",
            "at least 1 and a divisor of buffer_size",
        )?;
        let e = &self.extra;
        check(
            e.value_coef.is_finite() && e.value_coef >= 0.0,
            "extra.value_coef",
            "a finite number >= 0",
        )?;
        check(
            e.max_grad_norm.is_finite() && e.max_grad_norm > 0.0,
            "extra.max_grad_norm",
            "a finite number > 0",
        )?;
        check(e.max_steps >= 1, "extra.max_steps", "at least 1")?;
        for (v, field) in [
            (self.steps.approach, "steps.approach"),
            (self.steps.grab, "steps.grab"),
            (self.steps.place, "steps.place"),
        ] {
            check(v.is_none_or(|n| n >= 1), field, "at least 1")?;
        }
        check(
            self.bc.strength.is_finite() && (0.0..=100.0).contains(&self.bc.strength),
            "bc.strength",
            "a finite number in 0 ..= 100",
        )?;
        check(unit(self.bc.anneal_fraction), "bc.anneal_fraction", "in 0 ..= 1")?;
        check(
            self.bc.floor.is_finite() && self.bc.floor >= 0.0 && self.bc.floor <= self.bc.strength,
            "bc.floor",
            "a finite number in 0 ..= bc.strength",
        )?;
        check(
            (1..=1000).contains(&self.bc.label_every),
            "bc.label_every",
            "in 1 ..= 1000",
        )?;
        Ok(())
    }

    /// Parses and validates TOML text; `path` names it in errors.
    pub fn from_toml(text: &str, path: &Path) -> Result<Self, PpoConfigError> {
        let c: Self = toml::from_str(text).map_err(|e| PpoConfigError::Parse {
            path: path.to_path_buf(),
            message: e.to_string(),
        })?;
        crate::toml_strict::exact_lengths::<Self>(text).map_err(|message| PpoConfigError::Parse {
            path: path.to_path_buf(),
            message,
        })?;
        c.validate()?;
        Ok(c)
    }

    /// Reads, parses and validates `path`.
    pub fn load(path: &Path) -> Result<Self, PpoConfigError> {
        let text = crate::bounded_read::read_text_file(path).map_err(|source| PpoConfigError::Read {
            path: path.to_path_buf(),
            source,
        })?;
        Self::from_toml(&text, path)
    }

    /// The shipped file, `assets/policy/ppo.toml` (the paper's Table 2).
    pub fn shipped_path() -> PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../assets/policy/ppo.toml")
    }

    /// The settings the shipped policies are trained with (`cargo xtask
    /// train`), `assets/policy/train.toml`.
    pub fn train_path() -> PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../assets/policy/train.toml")
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

    use super::*;

    #[test]
    fn the_shipped_file_is_table_2() {
        let c = PpoConfig::load(&PpoConfig::shipped_path()).unwrap();
        assert_eq!(c, PpoConfig::default());
        assert_eq!(c.envs(), 160);
    }

    #[test]
    fn the_cloning_weight_decays_to_its_floor_and_stays() {
        let b = BcSettings {
            strength: 1.0,
            anneal_fraction: 0.8,
            floor: 0.5,
            label_every: 1,
        };
        // by hand: 1000 steps, decay over 800
        assert_eq!(b.weight_at(0, 1000), 1.0);
        assert!((b.weight_at(400, 1000) - 0.75).abs() < 1e-6);
        assert_eq!(b.weight_at(800, 1000), 0.5);
        assert_eq!(b.weight_at(1000, 1000), 0.5);
        assert_eq!(BcSettings { floor: 0.0, ..b }.weight_at(900, 1000), 0.0);
        assert_eq!(
            BcSettings {
                strength: 0.0,
                floor: 0.0,
                ..b
            }
            .weight_at(0, 1000),
            0.0
        );
        assert_eq!(
            BcSettings {
                anneal_fraction: 0.0,
                ..b
            }
            .weight_at(0, 1000),
            0.5
        );
        // a floor above the strength is refused, naming the field
        let mut c = PpoConfig::default();
        c.bc.floor = 2.0;
        assert!(c.validate().unwrap_err().to_string().contains("bc.floor"));
    }

    #[test]
    fn the_train_file_sets_per_curriculum_budgets_and_a_missing_one_falls_back() {
        let c = PpoConfig::load(&PpoConfig::train_path()).unwrap();
        assert_eq!(c.max_steps_for(Curriculum::Approach), c.steps.approach.unwrap());
        let d = PpoConfig::default();
        assert_eq!(d.max_steps_for(Curriculum::Place), 600_000);
        let text = std::fs::read_to_string(PpoConfig::train_path()).unwrap();
        let bad = text.replace("grab = ", "grab = 0 #");
        let e = PpoConfig::from_toml(&bad, Path::new("t.toml")).unwrap_err();
        assert!(e.to_string().contains("steps.grab"), "{e}");
    }

    #[test]
    fn a_bad_value_names_its_field() {
        let text = std::fs::read_to_string(PpoConfig::shipped_path()).unwrap();
        let e = PpoConfig::from_toml(
            &text.replace("hidden_units = 128", "hidden_units = 64"),
            Path::new("p.toml"),
        )
        .unwrap_err();
        assert!(e.to_string().contains("ppo.hidden_units"), "{e}");
        let e = PpoConfig::from_toml(
            &text.replace("time_horizon = 64", "time_horizon = 100"),
            Path::new("p.toml"),
        )
        .unwrap_err();
        assert!(e.to_string().contains("ppo.time_horizon"), "{e}");
        let e = PpoConfig::from_toml(&text.replace("beta =", "betta ="), Path::new("p.toml")).unwrap_err();
        assert!(e.to_string().contains("betta"), "{e}");
    }
}
