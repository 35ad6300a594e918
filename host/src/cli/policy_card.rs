//! `twinarm policy card CARD.md...`: each model card's held-out section
//! measured again from the policy files beside it (their sha256 checked
//! against the card's first), and rewritten; with `--check`, only compared.

use std::path::PathBuf;

use serde::Serialize;

use crate::cli::{CmdError, Output};
use crate::env::EnvConfig;
use crate::input::InputError;
use crate::train::card_refresh::refresh_card;
use crate::train::run::{curriculum_name, start_name};

/// Exit code of `--check` when a card differs from the measurement.
pub(crate) const EXIT_CARD_DIFFERS: u8 = 6;

/// Arguments of `twinarm policy card`.
#[derive(Debug, clap::Args)]
pub(crate) struct PolicyCardArgs {
    /// Model cards (`policies/*.md` written by `twinarm train`); the policy files lie beside each
    #[arg(value_name = "CARD", required = true)]
    cards: Vec<PathBuf>,
    /// Only compare: leave the cards as they are, exit 6 if one differs from the measurement
    #[arg(long)]
    check: bool,
    /// Episodes per evaluation (the cards: 200)
    #[arg(long, value_name = "N", default_value_t = 200, value_parser = clap::value_parser!(u32).range(1..=1_000_000))]
    episodes: u32,
    /// Seed of the episodes (the cards: 1)
    #[arg(long, value_name = "S", default_value_t = 1)]
    seed: u64,
    /// Environment settings (TOML; default assets/policy/rewards.toml)
    #[arg(long, value_name = "FILE")]
    env_config: Option<PathBuf>,
}

#[derive(Debug, Serialize)]
struct CardJson {
    card: PathBuf,
    policy: String,
    int8_greedy_success: f64,
    float_greedy_success: f64,
    int8_sampled_success: f64,
    teacher_success: f64,
    /// The card agreed with the measurement before this run.
    was_current: bool,
    /// The card was rewritten.
    rewritten: bool,
}

#[derive(Debug, Serialize)]
struct CardsJson {
    cards: Vec<CardJson>,
    all_current: bool,
}

pub(crate) fn run(args: &PolicyCardArgs) -> Result<Output, CmdError> {
    let env_path = args.env_config.clone().unwrap_or_else(EnvConfig::shipped_path);
    let env = EnvConfig::load(&env_path).map_err(|e| InputError::new("--env-config", e.to_string()))?;
    let threads = std::thread::available_parallelism().map_or(1, core::num::NonZeroUsize::get);
    let mut cards = Vec::with_capacity(args.cards.len());
    for card in &args.cards {
        let r = refresh_card(card, env, args.episodes, args.seed, threads, args.check)
            .map_err(|e| InputError::new("CARD", e.to_string()))?;
        // the place curriculum's figure is "within 5 cm", as on the card and in policy eval
        let rate = |e: &crate::train::eval::EvalReport| {
            if r.policy.curriculum == crate::env::Curriculum::Place {
                e.within_5cm_rate
            } else {
                e.success_rate
            }
        };
        eprintln!(
            "{}: int8 greedy {:.1} %, float greedy {:.1} %, int8 sampled {:.1} %: {}",
            card.display(),
            100.0 * rate(&r.held_out.int8_greedy),
            100.0 * rate(&r.held_out.float_greedy),
            100.0 * rate(&r.held_out.int8_sample),
            match (r.was_current, args.check) {
                (true, _) => "the card agrees",
                (false, true) => "the card DIFFERS",
                (false, false) => "the card is rewritten",
            }
        );
        cards.push(CardJson {
            card: card.clone(),
            policy: format!(
                "{}_{}",
                start_name(r.policy.start),
                curriculum_name(r.policy.curriculum)
            ),
            int8_greedy_success: rate(&r.held_out.int8_greedy),
            float_greedy_success: rate(&r.held_out.float_greedy),
            int8_sampled_success: rate(&r.held_out.int8_sample),
            teacher_success: rate(&r.held_out.teacher),
            was_current: r.was_current,
            rewritten: !r.was_current && !args.check,
        });
    }
    let all_current = cards.iter().all(|c| c.was_current);
    let code = if args.check && !all_current {
        EXIT_CARD_DIFFERS
    } else {
        0
    };
    Output::json(&CardsJson { cards, all_current }, code)
}
