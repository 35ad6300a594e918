//! The environment's settings: reward scales (paper eq. 7-11), the grab
//! condition, and per-curriculum step budgets and start settings, loaded from
//! a TOML file (`assets/policy/rewards.toml`) and validated, every error
//! naming its field.

use std::path::{Path, PathBuf};

use serde::Deserialize;

/// The reward scales of eq. 7-11 and the documented shaping terms.
#[derive(Clone, Copy, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RewardConfig {
    /// lambda_1: f1 = -lambda_1 D_gt, per metre.
    pub lambda1_per_m: f32,
    /// lambda_2: f2 = -lambda_2 O_gt, per radian.
    pub lambda2_per_rad: f32,
    /// lambda_3: f3 = -lambda_3 while the gripper is open.
    pub lambda3: f32,
    /// lambda_4: f4's distance threshold, metres (f4 > 0 while D_tp < lambda_4).
    pub lambda4_m: f32,
    /// lambda_5: f4 = lambda_5 (lambda_4 - D_tp), per metre.
    pub lambda5_per_m: f32,
    /// lambda_6: f5 = -lambda_6 on a collision.
    pub lambda6: f32,
    /// Shaping (not in the paper; 0 switches it off): added once on success.
    pub success_bonus: f32,
    /// Shaping (0 switches it off): subtracted once when a step would leave
    /// the joint limits (the episode ends there, like a collision).
    pub joint_limit_penalty: f32,
    /// Shaping (false switches it off): a place success also pays
    /// `lambda_5 * lambda_4` for every step left in the budget, so ending the
    /// episode by succeeding never forfeits f4's positive reward.
    pub place_success_pays_remaining: bool,
    /// Shaping (0 switches it off): potential-based progress (Ng, Harada,
    /// Russell 1999). Each step also pays `progress_gain * (phi_before -
    /// phi_after)`, where phi is the curriculum's distance measure: approach
    /// and grab `lambda_1 D_gt + lambda_2 O_gt`, place `lambda_5 D_tp`. A
    /// telescoping sum, so it pays for getting closer without changing which
    /// paths are best.
    pub progress_gain: f32,
}

/// The grab condition (paper 2.5.3): D_gt below `distance_m` and O_gt below `angle_deg`.
#[derive(Clone, Copy, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GrabConfig {
    /// Largest D_gt, metres (paper: 10 mm).
    pub distance_m: f32,
    /// Largest O_gt, degrees (paper: 5 degrees).
    pub angle_deg: f32,
}

/// One curriculum's budget and start noise.
#[derive(Clone, Copy, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CurriculumConfig {
    /// Steps before the episode ends by timeout.
    pub max_steps: u32,
    /// Each start joint is moved by a uniform draw in +- this, degrees.
    pub start_noise_deg: f32,
}

/// Where place succeeds.
#[derive(Clone, Copy, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlaceConfig {
    /// Largest horizontal distance of the held cube's centre from the place target, metres.
    pub success_radius_m: f32,
    /// Largest height of the held cube's centre above its release height, metres.
    pub success_height_m: f32,
}

/// The adaptive start's sampling along the IK path.
#[derive(Clone, Copy, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AdaptiveConfig {
    /// Approach starts on the IK approach move (home to pre-grasp in joint
    /// space) at a fraction drawn uniformly in `[approach_from, 1]`.
    pub approach_from: f32,
    /// An approach start (after its noise) must have at least this much
    /// clearance, or it is drawn again: the planner hands over to the policy
    /// where one step (up to about 10 mm at the TCP) cannot touch anything
    /// ([`crate::methods::AdaptiveMethod`]'s hand-over points). Metres; 0: none.
    pub approach_min_clearance_m: f32,
}

/// The rl start's hand-over between tasks: the pure-RL method chains a
/// scene's tasks, each starting where the one before it released its cube
/// (the first from HOME), so its approach episodes start there too.
#[derive(Clone, Copy, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RlConfig {
    /// The share of rl approach (and grab) episodes that start at HOME; the
    /// rest start at the release joints of another task of the same scene.
    pub approach_home_fraction: f32,
    /// The rl approach's step budget, in place of `approach.max_steps`
    /// (from the release of another task the arm swings around the base).
    pub approach_max_steps: u32,
    /// A start at another task's release (after its noise) must have at
    /// least this much clearance, or it is drawn again: the place policy
    /// ends its episode as soon as the cube is within the success band,
    /// a step or two above the lowest release. Metres; 0: none.
    pub release_min_clearance_m: f32,
}

/// The scenes the environments draw tasks from.
#[derive(Clone, Copy, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScenesConfig {
    /// Scenes generated (paper mode), seeds `first_seed ..`.
    pub count: u32,
    /// Seed of the first scene (held-out evaluation uses other seeds).
    pub first_seed: u64,
    /// Cluttered scenes generated beside them (`SceneMode::Cluttered`,
    /// seeds `first_seed ..`: other draws than the paper mode's); 0 when absent.
    #[serde(default)]
    pub cluttered: u32,
}

/// Everything in `rewards.toml`.
#[derive(Clone, Copy, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EnvConfig {
    /// Reward scales.
    pub rewards: RewardConfig,
    /// The grab condition.
    pub grab: GrabConfig,
    /// The approach curriculum.
    pub approach: CurriculumConfig,
    /// The grab curriculum.
    pub grabbing: CurriculumConfig,
    /// The place curriculum.
    pub placing: CurriculumConfig,
    /// Where place succeeds.
    pub place: PlaceConfig,
    /// Adaptive start sampling.
    pub adaptive: AdaptiveConfig,
    /// Rl start sampling.
    pub rl: RlConfig,
    /// The scene pool.
    pub scenes: ScenesConfig,
}

impl Default for EnvConfig {
    /// The values of `assets/policy/rewards.toml` (see there for why).
    fn default() -> Self {
        Self {
            rewards: RewardConfig {
                lambda1_per_m: 1.0,
                lambda2_per_rad: 0.2,
                lambda3: 0.05,
                lambda4_m: 0.5,
                lambda5_per_m: 0.2,
                lambda6: 50.0,
                success_bonus: 20.0,
                joint_limit_penalty: 50.0,
                place_success_pays_remaining: true,
                progress_gain: 20.0,
            },
            grab: GrabConfig {
                distance_m: 0.01,
                angle_deg: 5.0,
            },
            approach: CurriculumConfig {
                max_steps: 200,
                start_noise_deg: 2.0,
            },
            grabbing: CurriculumConfig {
                max_steps: 100,
                start_noise_deg: 1.0,
            },
            placing: CurriculumConfig {
                max_steps: 300,
                start_noise_deg: 2.0,
            },
            place: PlaceConfig {
                success_radius_m: 0.02,
                success_height_m: 0.02,
            },
            adaptive: AdaptiveConfig {
                approach_from: 0.6,
                approach_min_clearance_m: 0.01,
            },
            rl: RlConfig {
                approach_home_fraction: 0.25,
                approach_max_steps: 400,
                release_min_clearance_m: 0.01,
            },
            scenes: ScenesConfig {
                count: 64,
                first_seed: 1000,
                cluttered: 32,
            },
        }
    }
}

/// Why the settings were refused.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum EnvConfigError {
    /// The file could not be read.
    #[error("{}: cannot read: {source}", path.display())]
    Read {
        /// The file.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// The TOML is malformed or a field is missing, unknown or of the wrong type.
    #[error("{}: {message}", path.display())]
    Parse {
        /// The file.
        path: PathBuf,
        /// The parser's message (names the field and line).
        message: String,
    },
    /// A value is out of range.
    #[error("{field} must be {requirement}")]
    Invalid {
        /// The field, as `table.key`.
        field: &'static str,
        /// What it must be.
        requirement: &'static str,
    },
}

fn check(ok: bool, field: &'static str, requirement: &'static str) -> Result<(), EnvConfigError> {
    if ok {
        Ok(())
    } else {
        Err(EnvConfigError::Invalid { field, requirement })
    }
}

fn non_negative(v: f32, field: &'static str) -> Result<(), EnvConfigError> {
    check(v.is_finite() && v >= 0.0, field, "a finite number >= 0")
}

fn positive(v: f32, field: &'static str) -> Result<(), EnvConfigError> {
    check(v.is_finite() && v > 0.0, field, "a finite number > 0")
}

fn curriculum(c: &CurriculumConfig, steps: &'static str, noise: &'static str) -> Result<(), EnvConfigError> {
    check((1..=100_000).contains(&c.max_steps), steps, "in 1 ..= 100000")?;
    check(
        c.start_noise_deg.is_finite() && (0.0..=30.0).contains(&c.start_noise_deg),
        noise,
        "a finite number of degrees in 0 ..= 30",
    )
}

impl EnvConfig {
    /// Checks every field; the first problem found names its field.
    pub fn validate(&self) -> Result<(), EnvConfigError> {
        let r = &self.rewards;
        non_negative(r.lambda1_per_m, "rewards.lambda1_per_m")?;
        non_negative(r.lambda2_per_rad, "rewards.lambda2_per_rad")?;
        non_negative(r.lambda3, "rewards.lambda3")?;
        non_negative(r.lambda4_m, "rewards.lambda4_m")?;
        non_negative(r.lambda5_per_m, "rewards.lambda5_per_m")?;
        non_negative(r.lambda6, "rewards.lambda6")?;
        non_negative(r.success_bonus, "rewards.success_bonus")?;
        non_negative(r.joint_limit_penalty, "rewards.joint_limit_penalty")?;
        non_negative(r.progress_gain, "rewards.progress_gain")?;
        positive(self.grab.distance_m, "grab.distance_m")?;
        check(
            self.grab.angle_deg.is_finite() && self.grab.angle_deg > 0.0 && self.grab.angle_deg <= 45.0,
            "grab.angle_deg",
            "a finite number of degrees in (0, 45]",
        )?;
        curriculum(&self.approach, "approach.max_steps", "approach.start_noise_deg")?;
        curriculum(&self.grabbing, "grabbing.max_steps", "grabbing.start_noise_deg")?;
        curriculum(&self.placing, "placing.max_steps", "placing.start_noise_deg")?;
        positive(self.place.success_radius_m, "place.success_radius_m")?;
        positive(self.place.success_height_m, "place.success_height_m")?;
        check(
            self.adaptive.approach_from.is_finite() && (0.0..=1.0).contains(&self.adaptive.approach_from),
            "adaptive.approach_from",
            "a finite number in 0 ..= 1",
        )?;
        check(
            self.adaptive.approach_min_clearance_m.is_finite()
                && (0.0..=0.1).contains(&self.adaptive.approach_min_clearance_m),
            "adaptive.approach_min_clearance_m",
            "a finite number in 0 ..= 0.1 (metres)",
        )?;
        check(
            self.rl.approach_home_fraction.is_finite() && (0.0..=1.0).contains(&self.rl.approach_home_fraction),
            "rl.approach_home_fraction",
            "a finite number in 0 ..= 1",
        )?;
        check(
            self.rl.release_min_clearance_m.is_finite() && (0.0..=0.1).contains(&self.rl.release_min_clearance_m),
            "rl.release_min_clearance_m",
            "a finite number in 0 ..= 0.1 (metres)",
        )?;
        check(
            (1..=100_000).contains(&self.rl.approach_max_steps),
            "rl.approach_max_steps",
            "in 1 ..= 100000",
        )?;
        check(
            (1..=10_000).contains(&self.scenes.count),
            "scenes.count",
            "in 1 ..= 10000",
        )?;
        Ok(())
    }

    /// Parses and validates TOML text; `path` names it in errors.
    pub fn from_toml(text: &str, path: &Path) -> Result<Self, EnvConfigError> {
        let c: Self = toml::from_str(text).map_err(|e| EnvConfigError::Parse {
            path: path.to_path_buf(),
            message: e.to_string(),
        })?;
        crate::toml_strict::exact_lengths::<Self>(text).map_err(|message| EnvConfigError::Parse {
            path: path.to_path_buf(),
            message,
        })?;
        c.validate()?;
        Ok(c)
    }

    /// Reads, parses and validates `path`.
    pub fn load(path: &Path) -> Result<Self, EnvConfigError> {
        let text = crate::bounded_read::read_text_file(path).map_err(|source| EnvConfigError::Read {
            path: path.to_path_buf(),
            source,
        })?;
        Self::from_toml(&text, path)
    }

    /// The shipped file, `assets/policy/rewards.toml` of this workspace.
    pub fn shipped_path() -> PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../assets/policy/rewards.toml")
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

    use super::*;

    #[test]
    fn the_shipped_file_loads_and_equals_the_defaults() {
        let c = EnvConfig::load(&EnvConfig::shipped_path()).unwrap();
        assert_eq!(c, EnvConfig::default());
        assert!(EnvConfig::default().validate().is_ok());
    }

    #[test]
    fn a_bad_value_is_refused_naming_its_field() {
        let text = std::fs::read_to_string(EnvConfig::shipped_path()).unwrap();
        let bad = text.replace("lambda6 = 50.0", "lambda6 = -1.0");
        let e = EnvConfig::from_toml(&bad, Path::new("x.toml")).unwrap_err();
        assert!(e.to_string().contains("rewards.lambda6"), "{e}");
        let bad = text.replace("angle_deg = 5.0", "angle_deg = nan");
        let e = EnvConfig::from_toml(&bad, Path::new("x.toml")).unwrap_err();
        assert!(e.to_string().contains("grab.angle_deg"), "{e}");
    }

    #[test]
    fn an_unknown_or_missing_field_is_a_parse_error_naming_it() {
        let text = std::fs::read_to_string(EnvConfig::shipped_path()).unwrap();
        let bad = text.replace("lambda3 =", "lambda33 =");
        let e = EnvConfig::from_toml(&bad, Path::new("x.toml")).unwrap_err();
        assert!(matches!(e, EnvConfigError::Parse { .. }));
        assert!(e.to_string().contains("lambda33"), "{e}");
        let e = EnvConfig::load(Path::new("/nonexistent/rewards.toml")).unwrap_err();
        assert!(e.to_string().contains("/nonexistent/rewards.toml"), "{e}");
    }
}
