//! Where a run's recording goes when no `--record FILE` names it: a new file
//! in a `recordings/` folder, never one that exists.

use std::fs::{self, OpenOptions};
use std::io;
use std::path::{Path, PathBuf};

/// The folder default recordings go into, under the current directory.
pub const DEFAULT_DIR: &str = "recordings";

/// Most numbered names tried before giving up on a stem.
const MAX_TRIES: u32 = 1000;

/// Creates `dir` if missing and reserves a new, empty file there named
/// `{stem}.json` (or `{stem}-2.json`, `{stem}-3.json`, ... when taken),
/// created exclusively, so an existing file is never overwritten; returns
/// its path. The recording is then written over the reserved file.
pub fn reserve(dir: &Path, stem: &str) -> io::Result<PathBuf> {
    fs::create_dir_all(dir)?;
    for n in 1..=MAX_TRIES {
        let name = if n == 1 {
            format!("{stem}.json")
        } else {
            format!("{stem}-{n}.json")
        };
        let path = dir.join(name);
        match OpenOptions::new().write(true).create_new(true).open(&path) {
            Ok(_) => return Ok(path),
            Err(e) if e.kind() == io::ErrorKind::AlreadyExists => {}
            Err(e) => return Err(e),
        }
    }
    Err(io::Error::new(
        io::ErrorKind::AlreadyExists,
        format!("{stem}.json and {MAX_TRIES} numbered variants exist already"),
    ))
}

/// The stem of an experiment's default recording: its groups, seed, method and the time.
pub fn experiment_stem(first_group: u64, last_group: u64, seed: u64, method: &str, unix_s: u64) -> String {
    format!("experiment-g{first_group}-{last_group}-seed{seed}-{method}-{unix_s}")
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

    use super::*;

    #[test]
    fn a_taken_name_is_never_reused_and_the_folder_is_created() {
        let base = std::env::temp_dir().join(format!("twinarm-default-path-{}", std::process::id()));
        let dir = base.join("recordings");
        let a = reserve(&dir, "x").unwrap();
        assert_eq!(a, dir.join("x.json"));
        fs::write(&a, "kept").unwrap();
        let b = reserve(&dir, "x").unwrap();
        assert_eq!(b, dir.join("x-2.json"));
        assert_eq!(fs::read_to_string(&a).unwrap(), "kept", "the first file is untouched");
        assert_eq!(reserve(&dir, "x").unwrap(), dir.join("x-3.json"));
        fs::remove_dir_all(&base).unwrap();
    }

    #[test]
    fn the_experiment_stem_names_groups_seed_method_and_time() {
        assert_eq!(
            experiment_stem(1, 10, 1, "adaptive", 1_800_000_000),
            "experiment-g1-10-seed1-adaptive-1800000000"
        );
    }
}
