//! The model card written beside each trained policy: what the network
//! reads and writes, how it was trained, how long it took, how well it does
//! on held-out scenes, and the files' sha256.

use core::fmt::Write as _;
use std::path::Path;

use sha2::{Digest, Sha256};
use twinarm_shared::{ACT_DIM, HIDDEN, OBS_DIM};

use super::eval::EvalReport;
use super::run::{CurriculumOutcome, RunSpec, TrainError, curriculum_name, start_name};
use crate::env::StartMode;

/// The sha256 of a file, hex.
pub fn sha256_hex(path: &Path) -> Result<String, TrainError> {
    let bytes = std::fs::read(path).map_err(|e| TrainError::File {
        path: path.to_path_buf(),
        message: format!("cannot read: {e}"),
    })?;
    Ok(Sha256::digest(&bytes).iter().fold(String::new(), |mut s, b| {
        let _ = write!(s, "{b:02x}");
        s
    }))
}

fn eval_row(name: &str, e: &EvalReport) -> String {
    format!(
        "| {name} | {} | {:.1} % | {:.1} % | {} | {} | {} | {} | {:.0} |\n",
        e.episodes,
        100.0 * e.success_rate,
        100.0 * e.within_5cm_rate,
        e.collision,
        e.joint_limit,
        e.dropped,
        e.timeout,
        e.mean_steps
    )
}

fn file_name(p: &Path) -> String {
    p.file_name()
        .map(|f| f.to_string_lossy().into_owned())
        .unwrap_or_default()
}

/// A card's held-out measurement: the teacher and the policy's three ways of acting.
#[derive(Clone, Debug)]
pub struct HeldOut {
    /// The scripted teacher (the ceiling of cloning).
    pub teacher: EvalReport,
    /// The float policy, greedy.
    pub float_greedy: EvalReport,
    /// The int8 policy through the core's integer pass, greedy.
    pub int8_greedy: EvalReport,
    /// The int8 policy, sampled.
    pub int8_sample: EvalReport,
}

/// The card's last section, `## Held-out evaluation`: the table of
/// [`HeldOut`] (`episodes` each from `seed`) and the int8 greedy collisions
/// by pair. Training writes it and `twinarm policy card` measures it again.
pub fn held_out_section(h: &HeldOut, episodes: u32, seed: u64) -> String {
    let mut t = String::new();
    let _ = write!(
        t,
        "## Held-out evaluation\n\nThe standard experiment groups 1..10 (never trained on), \
         {episodes} episodes from seed {seed}, as `twinarm policy eval --episodes {episodes} --seed {seed}` measures \
         them (`twinarm policy card --check` re-measures this section).\n\n\
         | policy | episodes | success | within 5 cm (place) | collision | joint limit | dropped | timeout | mean steps |\n\
         |---|---|---|---|---|---|---|---|---|\n",
    );
    t.push_str(&eval_row("scripted teacher (the ceiling of cloning)", &h.teacher));
    t.push_str(&eval_row("float, greedy", &h.float_greedy));
    t.push_str(&eval_row("int8 (core), greedy", &h.int8_greedy));
    t.push_str(&eval_row("int8 (core), sampled", &h.int8_sample));
    if !h.int8_greedy.collision_pairs.is_empty() {
        let pairs: Vec<String> = h
            .int8_greedy
            .collision_pairs
            .iter()
            .map(|(pair, n)| format!("{pair} {n}"))
            .collect();
        let _ = writeln!(
            t,
            "\nCollisions of int8 greedy by pair (moving / static): {}.",
            pairs.join(", ")
        );
    }
    t
}

/// The card's Markdown.
pub fn model_card(spec: &RunSpec, o: &CurriculumOutcome) -> Result<String, TrainError> {
    let c = curriculum_name(o.curriculum);
    let s = start_name(o.start);
    let mut t = String::new();
    let _ = writeln!(t, "# Policy `{s}_{c}`: curriculum {c}, start mode {s}\n");
    let _ = writeln!(
        t,
        "Trained by `twinarm train --start {s} --curriculum {c}{}{}{}` (PPO, twinarm's hand-written trainer), seed {}, {} threads.\n",
        spec.steps.map(|n| format!(" --steps {n}")).unwrap_or_default(),
        spec.ppo_config
            .as_ref()
            .map(|p| format!(" --ppo-config {}", p.display()))
            .unwrap_or_default(),
        spec.env_config
            .as_ref()
            .map(|p| format!(" --env-config {}", p.display()))
            .unwrap_or_default(),
        spec.seed,
        if spec.threads == 0 {
            "all".to_string()
        } else {
            spec.threads.to_string()
        }
    );
    t.push_str("## Files\n\n| file | sha256 |\n|---|---|\n");
    for p in [&o.files.float_onnx, &o.files.int8_onnx] {
        let _ = writeln!(t, "| `{}` | `{}` |", file_name(p), sha256_hex(p)?);
    }
    let _ = writeln!(
        t,
        "\nThe float file is `MatMul + Add + Relu` per layer; the int8 file has int8 weights with per-output-channel \
         scales and `MatMulInteger` (opset 17), each observation entry centred at the midpoint of its \
         calibration range and quantised at its own step (calibrated on the last rollout's observations; \
         format 3). The core's blob is made from the int8 file \
         (`twinarm_host::onnx::blob_from_onnx_file`). Training log: `{}`.\n",
        file_name(&o.files.log)
    );
    let _ = writeln!(
        t,
        "## Network\n\nInput `obs` `[1, {OBS_DIM}]` f32, output `logits` `[1, {ACT_DIM}]` f32; \
         {OBS_DIM} -> {HIDDEN} -> {HIDDEN} -> {ACT_DIM}, ReLU.\n\n\
         Observation (`twinarm_shared::OBS_DIM`): 0..6 joint angles / pi; 6..9 TCP position (m); \
         9..12 gripper sin yaw, cos yaw, tilt; 12..15 target cube centre (m); 15..18 target sin 4 yaw, \
         cos 4 yaw, gripper-to-cube yaw error; 18..21 place position (m); 21 collision flag; 22 gripper closed; \
         23 cube held; 24..48 the three obstacle blocks nearest the TCP, nearest first, eight entries each: \
         centre relative to the TCP in the tool frame (m, clamped to +-1), size x, y, z (m), sin and cos of \
         2 (block yaw - gripper yaw), zeros for no block; 48..54 the two other cubes nearest the TCP, centre \
         relative to the TCP in the tool frame (m, clamped likewise), zeros for none; 54..57 segment goal relative \
         to the TCP (m); 57..63 segment goal joints minus the joints / pi; \
         63..75 clearances (m, clamped to -0.02..0.05) of the left finger tip and root, right finger tip and root, \
         the palm's four bottom corners and the held cube's four bottom corners to the nearest obstacle block \
         (each of its own size and yaw) or other cube.\n\n\
         Action: logits 0..18 are six joints x (-1 degree, stay, +1 degree); 18..20 the gripper (open, close). \
         One categorical per joint and one for the gripper.\n"
    );
    let p = &spec.ppo;
    let _ = writeln!(
        t,
        "## Training\n\n| setting | value |\n|---|---|\n\
         | steps | {} |\n| updates | {} |\n| wall-clock | {:.1} s ({:.2} min) on this machine |\n\
         | batch_size | {} |\n| buffer_size | {} |\n| learning_rate | {} (linear to 0) |\n| epsilon | {} |\n\
         | lambda | {} |\n| beta | {} |\n| num_epoch | {} |\n| gamma | {} |\n| hidden | 2 x {} |\n\
         | time_horizon | {} ({} environments) |\n| value_coef | {} |\n| max_grad_norm | {} |\n\
         | observation normalisation | {} |\n\
         | cloning of the teacher (bc) | weight {} decaying linearly to {} over {} of the steps, then {}; \
         every {} step(s) labelled |\n",
        o.steps,
        o.updates,
        o.wall_clock_s,
        o.wall_clock_s / 60.0,
        p.ppo.batch_size,
        p.ppo.buffer_size,
        p.ppo.learning_rate,
        p.ppo.epsilon,
        p.ppo.lambda,
        p.ppo.beta,
        p.ppo.num_epoch,
        p.ppo.gamma,
        p.ppo.hidden_units,
        p.ppo.time_horizon,
        p.envs(),
        p.extra.value_coef,
        p.extra.max_grad_norm,
        if p.extra.normalize_observations {
            "per entry, by the teacher's state statistics (folded into the first layer: the files take the raw observation)"
        } else {
            "none"
        },
        p.bc.strength,
        p.bc.floor,
        p.bc.anneal_fraction,
        p.bc.floor,
        p.bc.label_every,
    );
    let r = &spec.env.rewards;
    let _ = writeln!(
        t,
        "Rewards (`{}`): lambda1 {}, lambda2 {}, lambda3 {}, lambda4 {}, lambda5 {}, \
         lambda6 {}, success bonus {}, joint-limit penalty {}; grab condition D_gt < {} m, O_gt < {} degrees; \
         training scenes: {} paper-mode scenes from seed {}.\n\n\
         Teacher (`twinarm_host::env::expert_action`): follows each task's IK route (sign step per joint \
         towards the route point {} beyond the next ({} on the place route), checked as a step is, keeping {} mm of clearance when a route \
         move can; a joint-space, then the funnel search only when blocked); in grab it closes with the move \
         that meets the grab condition. Adaptive approach starts have at least {} mm of clearance.\n",
        spec.env_config
            .as_ref()
            .map_or_else(|| "assets/policy/rewards.toml".to_string(), |p| p.display().to_string()),
        r.lambda1_per_m,
        r.lambda2_per_rad,
        r.lambda3,
        r.lambda4_m,
        r.lambda5_per_m,
        r.lambda6,
        r.success_bonus,
        r.joint_limit_penalty,
        spec.env.grab.distance_m,
        spec.env.grab.angle_deg,
        spec.env.scenes.count,
        spec.env.scenes.first_seed,
        crate::env::expert::ROUTE_LOOKAHEAD,
        crate::env::expert::PLACE_ROUTE_LOOKAHEAD,
        crate::env::expert::TEACHER_BUFFER_M * 1e3,
        spec.env.adaptive.approach_min_clearance_m * 1e3,
    );
    if o.start == StartMode::Rl {
        let _ = writeln!(
            t,
            "Rl starts, where the pure-RL method's chain hands over: approach at HOME in {:.0} % of the episodes, else where another task of the scene released its cube (a point of its IK place descent within {} m above the release, with {} mm of clearance; the teacher lifts up that descent first and looks {} route points ahead), {} steps at most; grab on the IK descent above the cube, where the approach meets the grab condition; place at the grasp, holding the cube.\n",
            100.0 * spec.env.rl.approach_home_fraction,
            spec.env.place.success_height_m,
            spec.env.rl.release_min_clearance_m * 1e3,
            crate::env::expert::PLACE_ROUTE_LOOKAHEAD,
            spec.env.rl.approach_max_steps,
        );
    }
    let u = &o.last_update;
    let _ = writeln!(
        t,
        "Last update: training success rate {:.1} %, mean episode reward {:.2}, entropy {:.3}, {:.0} steps/s.\n",
        100.0 * u.success_rate,
        u.mean_episode_reward,
        u.entropy,
        u.steps_per_s
    );
    t.push_str(&held_out_section(
        &HeldOut {
            teacher: o.eval_teacher.clone(),
            float_greedy: o.eval_float_greedy.clone(),
            int8_greedy: o.eval_int8_greedy.clone(),
            int8_sample: o.eval_int8_sample.clone(),
        },
        spec.eval_episodes,
        1,
    ));
    Ok(t)
}
