//! Cell files: read, parse (TOML) and validate a [`CellSpec`], with errors
//! that name the file and the field.
//!
//! The format is the serde form of [`CellSpec`] (unknown fields are refused),
//! with the obstacle-block table as `[[obstacle_block]]` entries (`index`,
//! `size_m`; obstacles not listed have `obstacle_size_m`; an entry with an
//! index past a scene's obstacles, listed twice, a size not finite and
//! positive, or taller than `obstacle_size_m` is refused, naming the entry);
//! `assets/cell/paper.toml` is the shipped example and equals the built-in
//! [`twinarm_shared::PAPER_CELL`], which is what the host uses when no cell
//! file is given.

use std::io;
use std::path::{Path, PathBuf};

use twinarm_shared::{CellError, CellSpec};

use crate::robot_file::{Location, one_line};

/// Why a cell file was refused. Every variant names the file; `Display` is
/// one line.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum CellFileError {
    /// The file could not be read.
    #[error("cell file {}: cannot read it: {source}", .path.display())]
    Read {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        source: io::Error,
    },
    /// The file is not valid TOML, or a field is missing, unknown or of the
    /// wrong type (as the TOML parser reports it).
    #[error("cell file {}{location}: {message}", .path.display())]
    Parse {
        /// The file.
        path: PathBuf,
        /// Where in the file, when the parser knows.
        location: Location,
        /// What is wrong, one line.
        message: String,
    },
    /// The file parsed, but a value is refused by [`CellSpec::validate`].
    #[error("cell file {}: {source}", .path.display())]
    Invalid {
        /// The file.
        path: PathBuf,
        /// The refused field and why.
        source: CellError,
    },
}

/// Reads, parses and validates the cell file at `path`.
pub fn load(path: &Path) -> Result<CellSpec, CellFileError> {
    let text = crate::bounded_read::read_text_file(path).map_err(|source| CellFileError::Read {
        path: path.into(),
        source,
    })?;
    parse(&text, path)
}

/// Parses and validates cell-file `text`; `path` is only used in errors.
pub fn parse(text: &str, path: &Path) -> Result<CellSpec, CellFileError> {
    let cell: CellSpec = toml::from_str(text).map_err(|e| CellFileError::Parse {
        path: path.into(),
        location: e.span().map(|s| Location::at(text, s.start)).unwrap_or_default(),
        message: one_line(e.message()),
    })?;
    crate::toml_strict::exact_lengths::<CellSpec>(text).map_err(|message| CellFileError::Parse {
        path: path.into(),
        location: Location::default(),
        message,
    })?;
    cell.validate().map_err(|source| CellFileError::Invalid {
        path: path.into(),
        source,
    })?;
    Ok(cell)
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

    use super::*;
    use twinarm_shared::{JAKA_ZU3, PAPER_CELL};

    const SHIPPED: &str = include_str!("../../assets/cell/paper.toml");

    fn shipped_path() -> PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../assets/cell/paper.toml")
    }

    /// The shipped file with the first occurrence of `from` replaced by `to`.
    fn edited(from: &str, to: &str) -> String {
        assert!(SHIPPED.contains(from), "test edit does not apply: {from}");
        SHIPPED.replacen(from, to, 1)
    }

    fn parse_err(text: &str) -> String {
        parse(text, Path::new("bad.toml")).unwrap_err().to_string()
    }

    #[test]
    fn shipped_cell_file_equals_the_built_in_paper_cell_exactly() {
        let c = load(&shipped_path()).unwrap();
        assert_eq!(c.table, PAPER_CELL.table);
        assert_eq!(c.picking_area, PAPER_CELL.picking_area);
        assert_eq!(c.gripper, PAPER_CELL.gripper);
        // bit for bit, not only within a tolerance
        let bits = |c: &CellSpec| {
            let mut v: Vec<u32> = Vec::new();
            v.extend(c.table.min_xy_m.iter().chain(&c.table.max_xy_m).map(|x| x.to_bits()));
            v.extend(
                c.picking_area
                    .min_xy_m
                    .iter()
                    .chain(&c.picking_area.max_xy_m)
                    .map(|x| x.to_bits()),
            );
            v.extend(c.cube_size_m.iter().chain(&c.obstacle_size_m).map(|x| x.to_bits()));
            v.extend(c.paper_obstacles_xy_m.iter().flatten().map(|x| x.to_bits()));
            v.extend([c.min_cube_spacing_m, c.place_success_radius_m].map(f32::to_bits));
            v.extend(c.place_xy_m.iter().map(|x| x.to_bits()));
            let g = &c.gripper;
            v.extend(g.palm_size_m.iter().chain(&g.finger_size_m).map(|x| x.to_bits()));
            v.push(g.max_opening_m.to_bits());
            v.push(u32::from(c.cubes_per_group));
            for b in c.obstacle_blocks.as_slice() {
                v.push(u32::from(b.index));
                v.extend(b.size_m.map(f32::to_bits));
            }
            v
        };
        assert_eq!(bits(&c), bits(&PAPER_CELL));
        assert_eq!(c, PAPER_CELL);
    }

    #[test]
    fn gripper_fingertip_length_equals_the_robot_models_tool() {
        let c = load(&shipped_path()).unwrap();
        // palm z + finger z is a sum of two f32s: equal to the tool's length
        // to within the rounding of that one addition
        let tol = f32::EPSILON * JAKA_ZU3.tool.fingertip_length_m;
        for g in [c.gripper, PAPER_CELL.gripper] {
            let d = (g.fingertip_length_m() - JAKA_ZU3.tool.fingertip_length_m).abs();
            assert!(
                d <= tol,
                "fingertip {} vs tool {}",
                g.fingertip_length_m(),
                JAKA_ZU3.tool.fingertip_length_m
            );
        }
        // the TCP (the catch centre) lies between the palm's face and the fingertips
        let tcp_z = JAKA_ZU3.tool.tcp.xyz_m[2];
        assert!(tcp_z > c.gripper.palm_size_m[2] && tcp_z < c.gripper.fingertip_length_m());
    }

    #[test]
    fn missing_file_names_the_path() {
        let e = load(Path::new("/nonexistent/cell.toml")).unwrap_err().to_string();
        assert!(
            e.contains("cell file /nonexistent/cell.toml") && e.contains("cannot read"),
            "{e}"
        );
    }

    #[test]
    fn missing_field_is_named() {
        let e = parse_err(&edited("min_cube_spacing_m = 0.05\n", ""));
        assert!(e.starts_with("cell file bad.toml"), "{e}");
        assert!(e.contains("missing field `min_cube_spacing_m`"), "{e}");
        assert!(!e.contains('\n'), "{e}");
    }

    #[test]
    fn wrong_type_is_named_with_its_line_and_text() {
        let text = edited("cubes_per_group = 7", "cubes_per_group = \"seven\"");
        let line = text.lines().position(|l| l.starts_with("cubes_per_group")).unwrap() + 1;
        let e = parse_err(&text);
        assert!(e.contains(&format!("line {line}, column 19")), "{e}");
        assert!(
            e.contains("cubes_per_group = \"seven\"") && e.contains("invalid type: string"),
            "{e}"
        );
    }

    #[test]
    fn unknown_field_is_refused() {
        let e = parse_err(&edited(
            "max_opening_m = 0.05",
            "max_opening_m = 0.05\nfinger_colour = 1",
        ));
        assert!(e.contains("unknown field `finger_colour`"), "{e}");
    }

    #[test]
    fn invalid_values_name_the_field() {
        let e = parse_err(&edited("place_xy_m = [0.0, -0.50]", "place_xy_m = [0.0, -0.90]"));
        assert!(e.contains("cell file bad.toml: place_xy_m: not on the table"), "{e}");
        let e = parse_err(&edited(
            "cube_size_m = [0.03, 0.03, 0.06]",
            "cube_size_m = [0.03, nan, 0.06]",
        ));
        assert!(e.contains("cube_size_m: value is not a finite number"), "{e}");
        let e = parse_err(&edited("max_opening_m = 0.05", "max_opening_m = 0.08"));
        assert!(
            e.contains("gripper: fingers at full opening are wider than the palm"),
            "{e}"
        );
        let e = parse_err(&edited("cubes_per_group = 7", "cubes_per_group = 300"));
        assert!(e.contains("cubes_per_group"), "{e}");
    }

    #[test]
    fn the_obstacle_block_table_is_read_and_bad_entries_name_the_file_and_the_entry() {
        let c = parse(SHIPPED, Path::new("bad.toml")).unwrap();
        assert_eq!(c.obstacle_block_size_m(2), [0.036, 0.072, 0.081]);
        assert_eq!(c.obstacle_block_size_m(1), c.obstacle_size_m);
        // without the table: every obstacle the cell's size
        let cut = &SHIPPED[..SHIPPED.find("\n[[obstacle_block]]").unwrap()];
        let c = parse(cut, Path::new("bad.toml")).unwrap();
        assert!(c.obstacle_blocks.is_empty());
        assert_eq!(c.obstacle_block_size_m(3), c.obstacle_size_m);
        let e = parse_err(&edited("index = 3\n", "index = 2\n"));
        assert_eq!(
            e,
            "cell file bad.toml: obstacle_block[1] (obstacle 2): index: obstacle_block[0] lists it already"
        );
        let e = parse_err(&edited("index = 4\n", "index = 9\n"));
        assert!(
            e.contains("obstacle_block[2] (obstacle 9): index: a scene holds obstacles 0 to 7"),
            "{e}"
        );
        let e = parse_err(&edited(
            "size_m = [0.042, 0.042, 0.072]",
            "size_m = [0.042, -0.042, 0.072]",
        ));
        assert!(
            e.contains("obstacle_block[2] (obstacle 4): size_m: must be greater than zero"),
            "{e}"
        );
        let e = parse_err(&edited(
            "size_m = [0.042, 0.042, 0.072]",
            "size_m = [0.042, 0.042, 0.12]",
        ));
        assert!(
            e.contains("obstacle_block[2] (obstacle 4): size_m: taller than obstacle_size_m"),
            "{e}"
        );
        let e = parse_err(&edited("size_m = [0.042, 0.042, 0.072]", "size_m = [0.042, 0.042]"));
        assert!(e.starts_with("cell file bad.toml, line"), "{e}");
        let e = parse_err(&edited(
            "size_m = [0.042, 0.042, 0.072]",
            "size_m = [0.042, 0.042, 0.07, 0.01]",
        ));
        assert!(e.contains("has 4 elements, the field holds 3"), "{e}");
        let e = parse_err(&edited("index = 4\n", "index = 4\ncolour = 1\n"));
        assert!(e.contains("unknown field `colour`"), "{e}");
        let nine: String = (0..9)
            .map(|k| format!("[[obstacle_block]]\nindex = {k}\nsize_m = [0.05, 0.05, 0.08]\n"))
            .collect();
        let e = parse_err(&format!("{cut}\n{nine}"));
        assert!(
            e.starts_with("cell file bad.toml") && e.contains("invalid length 9"),
            "{e}"
        );
    }

    #[test]
    fn locations_count_characters_and_survive_offsets_past_the_end() {
        let l = Location::at("a = 1\nbé = x\n", 10);
        assert_eq!((l.line, l.column, l.text.as_str()), (2, 4, "bé = x"));
        let l = Location::at("a", 99);
        assert_eq!((l.line, l.column), (1, 2));
        // an offset inside a multi-byte character does not panic
        let l = Location::at("é", 1);
        assert_eq!((l.line, l.column), (1, 1));
    }

    #[test]
    fn arrays_longer_than_their_field_are_refused_not_cut() {
        let e = parse_err(&edited(
            "paper_obstacles_xy_m = [[-0.10, 0.45], [0.10, 0.45]]",
            "paper_obstacles_xy_m = [[-0.10, 0.45], [0.10, 0.45], [0.0, 0.5]]",
        ));
        assert!(
            e.starts_with("cell file bad.toml")
                && e.contains("`paper_obstacles_xy_m` has 3 elements, the field holds 2"),
            "{e}"
        );
        let e = parse_err(&edited(
            "cube_size_m = [0.03, 0.03, 0.06]",
            "cube_size_m = [0.03, 0.03, 0.06, 0.01]",
        ));
        assert!(e.contains("`cube_size_m` has 4 elements, the field holds 3"), "{e}");
    }
}
