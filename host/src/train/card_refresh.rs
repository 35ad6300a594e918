//! Re-measuring a shipped model card: the card names its policy (start mode
//! and curriculum) and its files' sha256; the held-out section is measured
//! again from the files beside it, with the evaluation training runs
//! ([`super::card::held_out_section`]), so a card states what `twinarm
//! policy eval` gives today.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use twinarm_shared::{ACT_DIM, OBS_DIM};

use super::card::{HeldOut, held_out_section, sha256_hex};
use super::eval::{EvalReport, Pick, evaluate, evaluate_teacher, held_out_pool};
use super::run::{TrainError, curriculum_name, start_name};
use crate::env::{Curriculum, EnvConfig, StartMode};
use crate::onnx::{PolicyRunner, load_runner};

/// The heading the held-out section starts with; it is the card's last section.
pub const HELD_OUT_HEADING: &str = "## Held-out evaluation";

/// Which policy a card describes, read from its title line.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct CardPolicy {
    /// Start mode.
    pub start: StartMode,
    /// Curriculum.
    pub curriculum: Curriculum,
}

/// The outcome of [`refresh_card`].
#[derive(Debug)]
pub struct CardRefresh {
    /// The card.
    pub card: PathBuf,
    /// The card's policy.
    pub policy: CardPolicy,
    /// What was measured.
    pub held_out: HeldOut,
    /// The card's held-out section equalled the measurement before the refresh.
    pub was_current: bool,
}

fn card_err(card: &Path, message: impl Into<String>) -> TrainError {
    TrainError::File {
        path: card.to_path_buf(),
        message: message.into(),
    }
}

/// Reads the start mode and curriculum from a card's title,
/// `` # Policy `adaptive_place`: curriculum place, start mode adaptive ``.
pub fn card_policy(text: &str) -> Option<CardPolicy> {
    let title = text.lines().next()?.strip_prefix("# Policy `")?;
    let (name, _) = title.split_once('`')?;
    let (start, curriculum) = name.split_once('_')?;
    let start = [StartMode::Adaptive, StartMode::Rl]
        .into_iter()
        .find(|s| start_name(*s) == start)?;
    let curriculum = [Curriculum::Approach, Curriculum::Grab, Curriculum::Place]
        .into_iter()
        .find(|c| curriculum_name(*c) == curriculum)?;
    Some(CardPolicy { start, curriculum })
}

/// The sha256 the card's file table gives for `file_name` (`` | `f` | `hex` | ``).
pub fn card_sha256<'a>(text: &'a str, file_name: &str) -> Option<&'a str> {
    let cell = format!("| `{file_name}` | `");
    text.lines()
        .find_map(|l| l.strip_prefix(cell.as_str()))
        .and_then(|rest| rest.split_once('`'))
        .map(|(hex, _)| hex)
}

/// Measures the held-out section of `policy` (the float and int8 files of one
/// curriculum) as training does: the teacher, float greedy, int8 greedy and
/// int8 sampled, `episodes` episodes each from `seed`, on `threads` threads.
#[allow(clippy::too_many_arguments)]
pub fn measure_held_out(
    policy: CardPolicy,
    float_onnx: &Path,
    int8_onnx: &Path,
    env: EnvConfig,
    groups: u64,
    episodes: u32,
    seed: u64,
    threads: usize,
) -> Result<HeldOut, TrainError> {
    let pool = Arc::new(held_out_pool(groups)?);
    let (c, s) = (policy.curriculum, policy.start);
    let run = |pick: Pick,
               logits_of: &(dyn Fn(&[f32; OBS_DIM]) -> [f32; ACT_DIM] + Sync)|
     -> Result<EvalReport, TrainError> {
        Ok(evaluate(
            Arc::clone(&pool),
            env,
            c,
            s,
            episodes,
            pick,
            seed,
            threads,
            logits_of,
        )?)
    };
    let float = match load_runner(float_onnx).map_err(|e| card_err(float_onnx, e.to_string()))? {
        PolicyRunner::Float(p) => p.weights().map_err(|e| card_err(float_onnx, e.to_string()))?,
        PolicyRunner::Int8(_) => {
            return Err(card_err(
                float_onnx,
                "is an int8 policy; the card's float file must be float",
            ));
        }
    };
    let int8 = match load_runner(int8_onnx).map_err(|e| card_err(int8_onnx, e.to_string()))? {
        PolicyRunner::Int8(core) => core,
        PolicyRunner::Float(_) => {
            return Err(card_err(
                int8_onnx,
                "is a float policy; the card's int8 file must be int8",
            ));
        }
    };
    Ok(HeldOut {
        teacher: evaluate_teacher(Arc::clone(&pool), env, c, s, episodes, seed, threads)?,
        float_greedy: run(Pick::Greedy, &|o| float.policy_logits(o))?,
        int8_greedy: run(Pick::Greedy, &|o| int8.forward(o))?,
        int8_sample: run(Pick::Sample, &|o| int8.forward(o))?,
    })
}

/// Re-measures the card at `card` (its files beside it, their sha256 checked
/// against the card's) and, unless `check_only`, rewrites its held-out
/// section with the measurement. With `check_only` the card is left as it
/// is; [`CardRefresh::was_current`] says whether it agreed.
pub fn refresh_card(
    card: &Path,
    env: EnvConfig,
    episodes: u32,
    seed: u64,
    threads: usize,
    check_only: bool,
) -> Result<CardRefresh, TrainError> {
    let text = crate::bounded_read::read_max(card, 1 << 20)
        .map_err(|e| card_err(card, format!("cannot read: {e}")))
        .and_then(|b| String::from_utf8(b).map_err(|_| card_err(card, "is not UTF-8")))?;
    let policy = card_policy(&text).ok_or_else(|| {
        card_err(
            card,
            "its first line is not `# Policy `START_CURRICULUM`: ...` with a known start mode and curriculum",
        )
    })?;
    let dir = card.parent().unwrap_or_else(|| Path::new("."));
    let stem = format!("{}_{}", start_name(policy.start), curriculum_name(policy.curriculum));
    let float_onnx = dir.join(format!("{stem}.onnx"));
    let int8_onnx = dir.join(format!("{stem}.int8.onnx"));
    for f in [&float_onnx, &int8_onnx] {
        let name = f
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        let stated =
            card_sha256(&text, &name).ok_or_else(|| card_err(card, format!("gives no sha256 for `{name}`")))?;
        let actual = sha256_hex(f)?;
        if stated != actual {
            return Err(card_err(
                card,
                format!("says `{name}` has sha256 {stated}, the file has {actual}: the card is not this file's"),
            ));
        }
    }
    let at = text
        .find(HELD_OUT_HEADING)
        .ok_or_else(|| card_err(card, format!("has no `{HELD_OUT_HEADING}` section")))?;
    let held_out = measure_held_out(policy, &float_onnx, &int8_onnx, env, 10, episodes, seed, threads)?;
    let section = held_out_section(&held_out, episodes, seed);
    let was_current = text[at..] == section;
    if !check_only && !was_current {
        let fresh = format!("{}{section}", &text[..at]);
        crate::atomic_write::write_atomic(card, fresh.as_bytes())
            .map_err(|e| card_err(card, format!("cannot write: {e}")))?;
    }
    Ok(CardRefresh {
        card: card.to_path_buf(),
        policy,
        held_out,
        was_current,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_card_title_names_its_start_and_curriculum() {
        let p = card_policy("# Policy `rl_grab`: curriculum grab, start mode rl\n\nmore");
        assert_eq!(
            p,
            Some(CardPolicy {
                start: StartMode::Rl,
                curriculum: Curriculum::Grab
            })
        );
        assert_eq!(card_policy("# Policy `rl_fly`: ..."), None);
        assert_eq!(card_policy("# Something else"), None);
        assert_eq!(card_policy(""), None);
    }

    #[test]
    fn the_file_table_gives_each_files_sha256() {
        let t = "| file | sha256 |\n|---|---|\n| `a.onnx` | `00ff` |\n| `a.int8.onnx` | `abcd` |\n";
        assert_eq!(card_sha256(t, "a.onnx"), Some("00ff"));
        assert_eq!(card_sha256(t, "a.int8.onnx"), Some("abcd"));
        assert_eq!(card_sha256(t, "b.onnx"), None);
    }

    #[test]
    fn a_card_whose_files_differ_is_refused_before_any_episode() {
        let dir = std::env::temp_dir().join(format!("twinarm-card-refresh-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(dir.join("adaptive_grab.onnx"), b"float").unwrap();
        std::fs::write(dir.join("adaptive_grab.int8.onnx"), b"int8").unwrap();
        let card = dir.join("adaptive_grab.md");
        std::fs::write(
            &card,
            "# Policy `adaptive_grab`: curriculum grab, start mode adaptive\n\n\
             | `adaptive_grab.onnx` | `0000` |\n| `adaptive_grab.int8.onnx` | `0000` |\n\n## Held-out evaluation\n",
        )
        .unwrap();
        let env = EnvConfig::load(&EnvConfig::shipped_path()).unwrap();
        let e = refresh_card(&card, env, 1, 1, 1, true).unwrap_err().to_string();
        assert!(e.contains("adaptive_grab.onnx") && e.contains("not this file's"), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
