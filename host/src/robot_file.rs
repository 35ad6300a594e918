//! Robot model files: read, parse (TOML) and validate a [`RobotModel`], with
//! errors that name the file and the field.
//!
//! The format is the serde form of [`RobotModel`] (unknown fields are
//! refused); `assets/robot/jaka_zu3.toml` is the shipped example and equals
//! the built-in [`twinarm_shared::JAKA_ZU3`].

use std::fmt;
use std::io;
use std::path::{Path, PathBuf};

use twinarm_shared::{ModelError, RobotModel};

/// Why a robot file was refused. Every variant names the file; `Display` is
/// one line.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum RobotFileError {
    /// The file could not be read.
    #[error("robot file {}: cannot read it: {source}", .path.display())]
    Read {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        source: io::Error,
    },
    /// The file is not valid TOML, or a field is missing, unknown or of the
    /// wrong type (as the TOML parser reports it).
    #[error("robot file {}{location}: {message}", .path.display())]
    Parse {
        /// The file.
        path: PathBuf,
        /// Where in the file, when the parser knows.
        location: Location,
        /// What is wrong, one line.
        message: String,
    },
    /// The file parsed, but a value is refused by [`RobotModel::validate`].
    #[error("robot file {}: {source}", .path.display())]
    Invalid {
        /// The file.
        path: PathBuf,
        /// The refused field and why.
        source: ModelError,
    },
}

/// A place in a text file: 1-based line and column, and the line's text.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Location {
    /// 1-based line; 0 when unknown.
    pub line: usize,
    /// 1-based column (in characters); 0 when unknown.
    pub column: usize,
    /// The text of that line, trimmed.
    pub text: String,
}

impl Location {
    /// The 1-based line and column of byte `offset` in `source` (moved back
    /// to a character boundary, clamped to the end), with that line's text.
    pub(crate) fn at(source: &str, offset: usize) -> Self {
        let mut offset = offset.min(source.len());
        while !source.is_char_boundary(offset) {
            offset -= 1;
        }
        let before = &source[..offset];
        let line_start = before.rfind('\n').map_or(0, |i| i + 1);
        Self {
            line: before.matches('\n').count() + 1,
            column: before[line_start..].chars().count() + 1,
            text: source[line_start..].lines().next().unwrap_or("").trim().to_owned(),
        }
    }
}

impl fmt::Display for Location {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.line == 0 {
            return Ok(());
        }
        write!(f, ", line {}, column {}", self.line, self.column)?;
        if !self.text.is_empty() {
            write!(f, " (`{}`)", self.text)?;
        }
        Ok(())
    }
}

/// Reads, parses and validates the robot file at `path`.
pub fn load(path: &Path) -> Result<RobotModel, RobotFileError> {
    let text = crate::bounded_read::read_text_file(path).map_err(|source| RobotFileError::Read {
        path: path.into(),
        source,
    })?;
    parse(&text, path)
}

/// Parses and validates robot-file `text`; `path` is only used in errors.
pub fn parse(text: &str, path: &Path) -> Result<RobotModel, RobotFileError> {
    let model: RobotModel = toml::from_str(text).map_err(|e| RobotFileError::Parse {
        path: path.into(),
        location: e.span().map(|s| Location::at(text, s.start)).unwrap_or_default(),
        message: one_line(e.message()),
    })?;
    crate::toml_strict::exact_lengths::<RobotModel>(text).map_err(|message| RobotFileError::Parse {
        path: path.into(),
        location: Location::default(),
        message,
    })?;
    model.validate().map_err(|source| RobotFileError::Invalid {
        path: path.into(),
        source,
    })?;
    Ok(model)
}

/// `s` folded into one line: trimmed lines joined by "; ".
pub(crate) fn one_line(s: &str) -> String {
    s.trim().lines().map(str::trim).collect::<Vec<_>>().join("; ")
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

    use super::*;
    use twinarm_shared::{JAKA_ZU3, ModelField};

    const SHIPPED: &str = include_str!("../../assets/robot/jaka_zu3.toml");

    fn shipped_path() -> PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../assets/robot/jaka_zu3.toml")
    }

    /// The shipped file with the first occurrence of `from` replaced by `to`.
    fn edited(from: &str, to: &str) -> String {
        assert!(SHIPPED.contains(from), "test edit does not apply: {from}");
        SHIPPED.replacen(from, to, 1)
    }

    /// 1-based line of the first line of `text` that contains `needle`.
    fn line_of(text: &str, needle: &str) -> usize {
        text.lines().position(|l| l.contains(needle)).unwrap() + 1
    }

    fn parse_err(text: &str) -> String {
        parse(text, Path::new("bad.toml")).unwrap_err().to_string()
    }

    #[test]
    fn shipped_asset_equals_the_built_in_model_exactly() {
        let m = load(&shipped_path()).unwrap();
        assert_eq!(m.base, JAKA_ZU3.base);
        for (i, (a, b)) in m.joints.iter().zip(JAKA_ZU3.joints.iter()).enumerate() {
            assert_eq!(a, b, "joints[{i}]");
        }
        for (i, (a, b)) in m.link_boxes.iter().zip(JAKA_ZU3.link_boxes.iter()).enumerate() {
            assert_eq!(a, b, "link_boxes[{i}]");
        }
        assert_eq!(m.tool, JAKA_ZU3.tool);
        assert_eq!(m, JAKA_ZU3);
    }

    #[test]
    fn missing_file_names_the_path() {
        let e = load(Path::new("/nonexistent/robot.toml")).unwrap_err().to_string();
        assert!(
            e.contains("/nonexistent/robot.toml") && e.contains("cannot read"),
            "{e}"
        );
    }

    #[test]
    fn missing_field_is_named_with_its_line() {
        let e = parse_err(&edited("velocity_rad_s = 3.14\n", ""));
        assert!(e.starts_with("robot file bad.toml, line "), "{e}");
        assert!(e.contains("missing field `velocity_rad_s`"), "{e}");
        assert!(!e.contains('\n'), "{e}");
    }

    #[test]
    fn wrong_type_is_named_with_its_line_and_text() {
        let text = edited("upper_rad = 4.62", "upper_rad = \"4.62\"");
        let e = parse_err(&text);
        assert!(
            e.contains(&format!("line {}, column 13", line_of(&text, "upper_rad = \""))),
            "{e}"
        );
        assert!(e.contains("upper_rad = \"4.62\""), "{e}");
        assert!(e.contains("invalid type: string"), "{e}");
    }

    #[test]
    fn syntax_error_is_located() {
        let text = edited("lower_rad = -3.05", "lower_rad = -3.05.1");
        let e = parse_err(&text);
        assert!(e.contains(&format!("line {}", line_of(&text, "-3.05.1"))), "{e}");
        assert!(!e.contains('\n'), "{e}");
    }

    #[test]
    fn inverted_limits_name_the_joint() {
        let text = edited(
            "lower_rad = -3.05\nupper_rad = 3.05",
            "lower_rad = 3.05\nupper_rad = -3.05",
        );
        let e = parse(&text, Path::new("bad.toml")).unwrap_err();
        match &e {
            RobotFileError::Invalid { source, .. } => assert_eq!(source.field(), ModelField::JointLimits(2)),
            other => panic!("expected a validation error, got {other:?}"),
        }
        let s = e.to_string();
        assert!(s.contains("joints[2].lower_rad/upper_rad (joint_3)"), "{s}");
    }

    #[test]
    fn nan_is_refused_naming_the_field() {
        let e = parse_err(&edited(
            "max_m = [0.2905, 0.0475, -0.0485]",
            "max_m = [0.2905, nan, -0.0485]",
        ));
        assert!(
            e.contains("link_boxes[2].min_m/max_m (Link_2)") && e.contains("not a finite number"),
            "{e}"
        );
    }

    #[test]
    fn a_following_error_bound_out_of_range_is_refused_naming_the_field() {
        for (value, words) in [
            ("0.0", "must be greater than zero"),
            ("0.9", "out of range (up to 0.5 rad)"),
            ("nan", "not a finite number"),
        ] {
            let e = parse_err(&edited(
                "following_error_rad = 0.1",
                &format!("following_error_rad = {value}"),
            ));
            assert!(
                e.contains("servo.following_error_rad") && e.contains(words),
                "{value}: {e}"
            );
        }
        let e = parse_err(&edited("[servo]\nfollowing_error_rad = 0.1\n", ""));
        assert!(e.contains("servo"), "{e}");
    }

    #[test]
    fn unknown_field_is_refused() {
        let e = parse_err(&edited(
            "fingertip_length_m = 0.160",
            "fingertip_length_m = 0.160\nfinger_colour = 1",
        ));
        assert!(e.contains("unknown field `finger_colour`"), "{e}");
    }

    #[test]
    fn wrong_number_of_joints_is_refused() {
        let start = SHIPPED.find("[[joints]] # joint_6").unwrap();
        let end = SHIPPED.find("# Link collision boxes").unwrap();
        let text = format!("{}{}", &SHIPPED[..start], &SHIPPED[end..]);
        let e = parse_err(&text);
        assert!(e.contains("invalid length 5"), "{e}");
    }

    #[test]
    fn a_missing_link_box_is_refused() {
        let start = SHIPPED.find("[[link_boxes]] # Link_6").unwrap();
        let end = SHIPPED.find("# The tool: CTEK").unwrap();
        let text = format!("{}{}", &SHIPPED[..start], &SHIPPED[end..]);
        let e = parse_err(&text);
        assert!(e.contains("invalid length 6"), "{e}");
    }

    /// The first `[[header]]` block of the shipped file, to its blank line.
    fn first_block(header: &str) -> String {
        let start = SHIPPED.find(header).unwrap();
        let len = SHIPPED[start..].find("\n\n").unwrap();
        SHIPPED[start..start + len].to_string()
    }

    #[test]
    fn arrays_longer_than_their_field_are_refused_not_cut() {
        let parse_err = |text: &str| parse(text, Path::new("long.toml")).unwrap_err().to_string();
        // one more joint, one more link box than the model holds (array of tables appended at the end)
        for (header, count) in [
            ("[[joints]]", twinarm_shared::JOINT_COUNT),
            ("[[link_boxes]]", twinarm_shared::LINK_COUNT),
        ] {
            let text = format!("{SHIPPED}\n{}\n", first_block(header));
            let name = header.trim_matches(['[', ']']);
            let e = parse_err(&text);
            assert!(
                e.starts_with("robot file long.toml")
                    && e.contains(&format!("`{name}` has {} elements, the field holds {count}", count + 1)),
                "{e}"
            );
        }
        let e = parse_err(&edited(
            "xyz_m = [-0.002, 0.0, -0.00001]",
            "xyz_m = [-0.002, 0.0, -0.00001, 0.0]",
        ));
        assert!(e.contains("`base.xyz_m` has 4 elements, the field holds 3"), "{e}");
    }
}
