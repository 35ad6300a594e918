//! Scene files: a [`Scene`] as JSON, read with validation against the cell and
//! written atomically.
//!
//! The format is the serde form of [`Scene`] (unknown fields are refused):
//!
//! ```json
//! {
//!   "cubes": [ { "id": 0, "xy_m": [0.1, 0.4], "yaw_rad": 0.3 } ],
//!   "obstacles": [ { "xy_m": [-0.1, 0.45], "yaw_rad": 0.0 } ]
//! }
//! ```
//!
//! Reading refuses malformed JSON (with line and column), a missing, unknown
//! or mistyped field (with line, column and the field's path, e.g.
//! `cubes[2].xy_m[0]`; JSON has no NaN, so a `null` or a string where a number
//! belongs is refused here), and a scene that [`Scene::validate`] refuses
//! (NaN or infinite values, an item off the table, overlapping footprints,
//! duplicate cube ids), naming the item, e.g. `cubes[2] and obstacles[0] overlap`.

use std::io;
use std::path::{Path, PathBuf};

use twinarm_shared::{CellSpec, MAX_CUBES, MAX_OBSTACLES, Scene, SceneError};

use crate::robot_file::{Location, one_line};

/// Largest scene file read, bytes (a full scene is a few kilobytes).
pub const MAX_FILE_BYTES: u64 = 1 << 20;
/// Longest piece of a line an error shows, characters.
const SHOWN_CHARS: usize = 60;

/// Why a scene file was refused or could not be written. Every variant names
/// the file; `Display` is one line.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum SceneFileError {
    /// The file could not be read.
    #[error("scene file {}: cannot read it: {source}", .path.display())]
    Read {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        source: io::Error,
    },
    /// The file is larger than [`MAX_FILE_BYTES`].
    #[error("scene file {}: more than the {MAX_FILE_BYTES} bytes a scene file may have", .path.display())]
    TooLarge {
        /// The file.
        path: PathBuf,
        /// Bytes read before it was refused (one past the limit).
        bytes: u64,
    },
    /// The file is not JSON, or not a scene: a field is missing, unknown or
    /// of the wrong type (a `null` or string where a number belongs).
    #[error("scene file {}{location}{}: {message}", .path.display(), at_field(.field))]
    Parse {
        /// The file.
        path: PathBuf,
        /// Where in the file, when the parser knows.
        location: Location,
        /// The path of the field in error, e.g. `cubes[2].xy_m[0]`; empty for
        /// a syntax error or the top level.
        field: String,
        /// What is wrong, one line.
        message: String,
    },
    /// The file is a scene, but a physically impossible one.
    #[error("scene file {}: {source}", .path.display())]
    Invalid {
        /// The file.
        path: PathBuf,
        /// The refused item and why.
        source: SceneError,
    },
    /// The scene could not be written (nothing already at the path was changed).
    #[error("scene file {}: cannot write it: {source}", .path.display())]
    Write {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        source: io::Error,
    },
}

fn at_field(field: &str) -> String {
    if field.is_empty() {
        String::new()
    } else {
        format!(", at {field}")
    }
}

/// Reads the scene file at `path` and validates it against `cell`.
pub fn load(path: &Path, cell: &CellSpec) -> Result<Scene, SceneFileError> {
    let read = |source| SceneFileError::Read {
        path: path.into(),
        source,
    };
    let text = crate::bounded_read::read_text_max(path, MAX_FILE_BYTES).map_err(|source| {
        if source.kind() == io::ErrorKind::FileTooLarge {
            SceneFileError::TooLarge {
                path: path.into(),
                bytes: MAX_FILE_BYTES + 1,
            }
        } else {
            read(source)
        }
    })?;
    parse(&text, path, cell)
}

/// Parses scene JSON `text` and validates it against `cell`; `path` is only
/// used in errors.
pub fn parse(text: &str, path: &Path, cell: &CellSpec) -> Result<Scene, SceneFileError> {
    let parse_error = |e: serde_json::Error| {
        let offset = offset_of(text, e.line(), e.column());
        let field = if e.is_syntax() || e.is_eof() {
            String::new()
        } else {
            field_path(text, offset)
        };
        let message = with_hint(&field, one_line(&message_of(&e)));
        SceneFileError::Parse {
            path: path.into(),
            location: if e.line() == 0 {
                Location::default()
            } else {
                // serde_json's column is just past the offending byte
                shortened(Location::at(text, offset.saturating_sub(usize::from(e.column() > 0))))
            },
            field,
            message,
        }
    };
    // serde also reads a struct from an array of its fields in order; a scene
    // file writes every struct as an object, so refuse the array form first
    let value: serde_json::Value = serde_json::from_str(text).map_err(parse_error)?;
    objects_only(&value).map_err(|(field, found)| SceneFileError::Parse {
        path: path.into(),
        location: Location::default(),
        field,
        message: format!("expected an object {{\"name\": value, ...}}, found {found}"),
    })?;
    let scene: Scene = serde_json::from_str(text).map_err(parse_error)?;
    scene.validate(cell).map_err(|source| SceneFileError::Invalid {
        path: path.into(),
        source,
    })?;
    Ok(scene)
}

/// Checks that the scene and each of its cubes and obstacles is a JSON
/// object; else the path of the first that is not, and what it is.
fn objects_only(value: &serde_json::Value) -> Result<(), (String, &'static str)> {
    let kind = |v: &serde_json::Value| match v {
        serde_json::Value::Null => "null",
        serde_json::Value::Bool(_) => "a boolean",
        serde_json::Value::Number(_) => "a number",
        serde_json::Value::String(_) => "a string",
        serde_json::Value::Array(_) => "an array",
        serde_json::Value::Object(_) => "an object",
    };
    let serde_json::Value::Object(top) = value else {
        return Err((String::new(), kind(value)));
    };
    for list in ["cubes", "obstacles"] {
        if let Some(serde_json::Value::Array(items)) = top.get(list)
            && let Some((i, v)) = items.iter().enumerate().find(|(_, v)| !v.is_object())
        {
            return Err((format!("{list}[{i}]"), kind(v)));
        }
    }
    Ok(())
}

/// `scene` as pretty JSON (two-space indent, no trailing newline), the format
/// [`save`] writes and `twinarm scene generate` prints. Not validated: a NaN
/// is written as `null`, which [`parse`] refuses.
pub fn to_json(scene: &Scene) -> Result<String, serde_json::Error> {
    serde_json::to_string_pretty(scene)
}

/// Validates `scene` against `cell` and writes it to `path` as [`to_json`]
/// plus a newline: first to a temporary file in the same directory, flushed to
/// disk, then renamed over `path`, so a failure leaves whatever was at `path`
/// as it was.
pub fn save(path: &Path, scene: &Scene, cell: &CellSpec) -> Result<(), SceneFileError> {
    scene.validate(cell).map_err(|source| SceneFileError::Invalid {
        path: path.into(),
        source,
    })?;
    let write = |source| SceneFileError::Write {
        path: path.into(),
        source,
    };
    let mut json = to_json(scene).map_err(|e| write(io::Error::other(e)))?;
    json.push('\n');
    crate::atomic_write::write_atomic(path, json.as_bytes()).map_err(write)
}

/// `message`, with what a scene holds when a list is too long.
fn with_hint(field: &str, message: String) -> String {
    if !message.starts_with("invalid length") {
        return message;
    }
    match field {
        "cubes" => format!("{message} (a scene holds at most {MAX_CUBES} cubes)"),
        "obstacles" => format!("{message} (a scene holds at most {MAX_OBSTACLES} obstacles)"),
        _ => message,
    }
}

/// `location` with a long line cut to a window of [`SHOWN_CHARS`] characters
/// around its column (a one-line JSON file would otherwise be shown whole).
fn shortened(mut location: Location) -> Location {
    let n = location.text.chars().count();
    if n > SHOWN_CHARS {
        // the column counts from the line's start, the text is trimmed: close enough for a window
        let start = location.column.saturating_sub(SHOWN_CHARS * 2 / 3).min(n - SHOWN_CHARS);
        let window: String = location.text.chars().skip(start).take(SHOWN_CHARS).collect();
        let head = if start > 0 { "…" } else { "" };
        let tail = if start + SHOWN_CHARS < n { "…" } else { "" };
        location.text = format!("{head}{window}{tail}");
    }
    location
}

/// serde_json's message without its own " at line L column C" suffix (the
/// error's Display says where instead).
fn message_of(e: &serde_json::Error) -> String {
    let s = e.to_string();
    let suffix = format!(" at line {} column {}", e.line(), e.column());
    s.strip_suffix(&suffix).map_or_else(|| s.clone(), str::to_owned)
}

/// The byte offset of serde_json's 1-based `line` and byte `column` (the
/// number of bytes of that line read so far).
fn offset_of(text: &str, line: usize, column: usize) -> usize {
    let mut start = 0;
    for _ in 1..line {
        match text[start..].find('\n') {
            Some(i) => start += i + 1,
            None => return text.len(),
        }
    }
    (start + column).min(text.len())
}

/// One open container while scanning JSON.
enum Frame {
    /// An object; the current key, and whether its value has begun.
    Object { key: Option<String>, in_value: bool },
    /// An array; the current index, and whether its element has begun.
    Array { index: usize, in_value: bool },
}

/// The path (e.g. `cubes[2].xy_m[0]`) of the value being read at byte
/// `offset` of the JSON `text`, which is syntactically valid up to there.
fn field_path(text: &str, offset: usize) -> String {
    let bytes = text.as_bytes();
    let end = offset.min(bytes.len());
    let mut stack: Vec<Frame> = Vec::new();
    let mut i = 0;
    // marks the innermost container's value as begun
    let begin_value = |stack: &mut Vec<Frame>| {
        if let Some(Frame::Array { in_value, .. }) = stack.last_mut() {
            *in_value = true;
        }
    };
    while i < end {
        match bytes[i] {
            b'"' => {
                let start = i + 1;
                i += 1;
                while i < bytes.len() && bytes[i] != b'"' {
                    i += if bytes[i] == b'\\' { 2 } else { 1 };
                }
                let s = text.get(start..i.min(text.len())).unwrap_or("");
                match stack.last_mut() {
                    Some(Frame::Object { key, in_value: false }) => *key = Some(s.to_owned()),
                    _ => begin_value(&mut stack),
                }
            }
            b'{' => {
                begin_value(&mut stack);
                stack.push(Frame::Object {
                    key: None,
                    in_value: false,
                });
            }
            b'[' => {
                begin_value(&mut stack);
                stack.push(Frame::Array {
                    index: 0,
                    in_value: false,
                });
            }
            b'}' | b']' => {
                stack.pop();
            }
            b':' => {
                if let Some(Frame::Object { in_value, .. }) = stack.last_mut() {
                    *in_value = true;
                }
            }
            b',' => match stack.last_mut() {
                Some(Frame::Object { key, in_value }) => {
                    *key = None;
                    *in_value = false;
                }
                Some(Frame::Array { index, in_value }) => {
                    *index += 1;
                    *in_value = false;
                }
                None => {}
            },
            b if b.is_ascii_whitespace() => {}
            _ => begin_value(&mut stack),
        }
        i += 1;
    }
    let mut path = String::new();
    for frame in &stack {
        match frame {
            Frame::Object { key: Some(k), .. } => {
                if !path.is_empty() {
                    path.push('.');
                }
                path.push_str(k);
            }
            Frame::Array { index, in_value: true } => path.push_str(&format!("[{index}]")),
            _ => break,
        }
    }
    path
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

    use super::*;
    use std::fs;
    use twinarm_shared::{Cube, Obstacle, PAPER_CELL, SceneItem};

    fn sample() -> Scene {
        let mut s = Scene::default();
        for (id, (xy_m, yaw_rad)) in [([0.0f32, 0.38f32], 0.3f32), ([0.2, 0.5], -0.7), ([-0.2, 0.52], 0.0)]
            .into_iter()
            .enumerate()
        {
            s.cubes
                .push(Cube {
                    id: id as u8,
                    xy_m,
                    yaw_rad,
                })
                .unwrap();
        }
        for xy_m in PAPER_CELL.paper_obstacles_xy_m {
            s.obstacles.push(Obstacle::at(xy_m, 0.0)).unwrap();
        }
        s
    }

    fn parse_err(text: &str) -> SceneFileError {
        parse(text, Path::new("bad.json"), &PAPER_CELL).unwrap_err()
    }

    fn tmp_dir(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("twinarm-scene-file-{}-{name}", std::process::id()));
        let _ = fs::remove_dir_all(&d);
        fs::create_dir_all(&d).unwrap();
        d
    }

    #[test]
    fn a_scene_survives_json_bit_for_bit() {
        let s = sample();
        let text = to_json(&s).unwrap();
        assert!(text.starts_with("{\n  \"cubes\": [\n"), "{text}");
        assert_eq!(parse(&text, Path::new("s.json"), &PAPER_CELL).unwrap(), s);
    }

    #[test]
    fn null_in_place_of_a_coordinate_names_the_field_and_line() {
        let text = to_json(&sample()).unwrap().replacen("0.2,", "null,", 1);
        let e = parse_err(&text);
        let line = text.lines().position(|l| l.contains("null")).unwrap() + 1;
        let s = e.to_string();
        assert!(
            s.starts_with(&format!("scene file bad.json, line {line}, column ")),
            "{s}"
        );
        assert!(
            s.contains("at cubes[1].xy_m[0]: invalid type: null, expected f32"),
            "{s}"
        );
        assert!(!s.contains(" at line "), "{s}");
    }

    #[test]
    fn a_string_nan_names_the_field() {
        let text = r#"{"cubes": [{"id": 0, "xy_m": [0.0, 0.4], "yaw_rad": "NaN"}], "obstacles": []}"#;
        let s = parse_err(text).to_string();
        // the column of the string's closing quote, where the parser stands
        assert!(
            s.contains(&format!("line 1, column {}", text.find("\"}").unwrap() + 1)),
            "{s}"
        );
        assert!(
            s.contains("at cubes[0].yaw_rad: invalid type: string \"NaN\", expected f32"),
            "{s}"
        );
    }

    #[test]
    fn missing_unknown_and_short_fields_are_named() {
        let s = parse_err(r#"{"cubes": [{"id": 0, "xy_m": [0.0, 0.4]}], "obstacles": []}"#).to_string();
        assert!(s.contains("at cubes[0]: missing field `yaw_rad`"), "{s}");
        let s = parse_err(r#"{"cubes": [], "obstacles": [{"xy_m": [0.0, 0.4], "yaw_rad": 0, "h": 1}]}"#).to_string();
        assert!(s.contains("at obstacles[0].h: unknown field `h`"), "{s}");
        let s = parse_err(r#"{"cubes": [{"id": 0, "xy_m": [0.0], "yaw_rad": 0}], "obstacles": []}"#).to_string();
        assert!(s.contains("at cubes[0].xy_m: invalid length 1"), "{s}");
        let s = parse_err(r#"{"cubes": [{"id": 300, "xy_m": [0.0, 0.4], "yaw_rad": 0}], "obstacles": []}"#).to_string();
        assert!(s.contains("at cubes[0].id: invalid value: integer `300`"), "{s}");
        let s = parse_err(r#"{"cubes": []}"#).to_string();
        assert!(s.contains("missing field `obstacles`"), "{s}");
    }

    #[test]
    fn too_many_cubes_are_refused() {
        let cubes: Vec<String> = (0..17)
            .map(|i| {
                format!(
                    r#"{{"id": {i}, "xy_m": [{}, 0.0], "yaw_rad": 0}}"#,
                    -0.5 + 0.06 * f64::from(i)
                )
            })
            .collect();
        let text = format!(r#"{{"cubes": [{}], "obstacles": []}}"#, cubes.join(", "));
        let s = parse_err(&text).to_string();
        assert!(s.contains("at cubes: invalid length 17"), "{s}");
        assert!(s.contains("a scene holds at most 16 cubes"), "{s}");
        // a long line is shown as a window around the column
        assert!(s.contains("(`…") && s.len() < 300, "{s}");
    }

    #[test]
    fn malformed_json_gives_line_and_column() {
        let s = parse_err("{\n  \"cubes\": [\n    {\"id\": 0,,}\n").to_string();
        assert!(
            s.starts_with("scene file bad.json, line 3, column 14 (`{\"id\": 0,,}`)"),
            "{s}"
        );
        assert!(s.contains("key must be a string"), "{s}");
        let s = parse_err("").to_string();
        assert!(s.contains("EOF while parsing"), "{s}");
        let s = parse_err(r#"{"cubes": [], "obstacles": []} trailing"#).to_string();
        assert!(s.contains("trailing characters"), "{s}");
        let s = parse_err(r#"[[], []]"#).to_string();
        assert_eq!(
            s,
            "scene file bad.json: expected an object {\"name\": value, ...}, found an array"
        );
        let s = parse_err(r#"{"cubes": [[0, [0.0, 0.4], 0.0]], "obstacles": []}"#).to_string();
        assert!(s.contains("at cubes[0]: expected an object"), "{s}");
        let s = parse_err(r#"{"cubes": [], "obstacles": [7]}"#).to_string();
        assert!(
            s.contains("at obstacles[0]: expected an object {\"name\": value, ...}, found a number"),
            "{s}"
        );
    }

    #[test]
    fn physically_impossible_scenes_name_the_items() {
        let mut s = sample();
        s.cubes[2].xy_m = [-0.1, 0.46];
        let e = parse_err(&to_json(&s).unwrap());
        assert!(matches!(
            e,
            SceneFileError::Invalid {
                source: SceneError::Overlap(SceneItem::Cube(2), SceneItem::Obstacle(0)),
                ..
            }
        ));
        assert_eq!(e.to_string(), "scene file bad.json: cubes[2] and obstacles[0] overlap");
        let mut s = sample();
        s.cubes[1].xy_m = [0.61, 0.0];
        let e = parse_err(&to_json(&s).unwrap()).to_string();
        assert_eq!(e, "scene file bad.json: cubes[1]: footprint is not wholly on the table");
        // 1e39 is a JSON number, but infinite as an f32
        let text = to_json(&sample()).unwrap().replacen("0.2,", "1e39,", 1);
        let e = parse_err(&text).to_string();
        assert!(e.contains("cubes[1]: position or yaw is not a finite number"), "{e}");
        let text = to_json(&sample()).unwrap().replacen("\"id\": 1", "\"id\": 0", 1);
        assert!(parse_err(&text).to_string().contains("cube id 0 is used twice"));
    }

    #[test]
    fn save_writes_what_load_reads_and_replaces_atomically() {
        let dir = tmp_dir("save");
        let path = dir.join("s.json");
        let s = sample();
        save(&path, &s, &PAPER_CELL).unwrap();
        assert_eq!(
            fs::read_to_string(&path).unwrap(),
            format!("{}\n", to_json(&s).unwrap())
        );
        assert_eq!(load(&path, &PAPER_CELL).unwrap(), s);
        // an invalid scene is refused before anything is written
        let mut bad = s.clone();
        bad.cubes[0].xy_m = [f32::NAN, 0.4];
        assert!(matches!(
            save(&path, &bad, &PAPER_CELL),
            Err(SceneFileError::Invalid { .. })
        ));
        assert_eq!(load(&path, &PAPER_CELL).unwrap(), s);
        // no temporary file is left behind
        assert_eq!(fs::read_dir(&dir).unwrap().count(), 1);
        let _ = fs::remove_dir_all(&dir);
    }

    #[test]
    fn a_failed_write_keeps_the_old_file_and_leaves_no_temporary() {
        let dir = tmp_dir("fail");
        // the target is a directory: the rename fails after the temporary was written
        let target = dir.join("taken");
        fs::create_dir(&target).unwrap();
        fs::write(target.join("keep"), "x").unwrap();
        let e = save(&target, &sample(), &PAPER_CELL).unwrap_err();
        assert!(matches!(e, SceneFileError::Write { .. }), "{e:?}");
        assert!(e.to_string().contains("cannot write it"), "{e}");
        assert_eq!(fs::read_to_string(target.join("keep")).unwrap(), "x");
        assert_eq!(fs::read_dir(&dir).unwrap().count(), 1);
        // a directory that does not exist
        let e = save(&dir.join("none/s.json"), &sample(), &PAPER_CELL).unwrap_err();
        assert!(e.to_string().contains("none/s.json"), "{e}");
        let _ = fs::remove_dir_all(&dir);
    }

    #[test]
    fn concurrent_saves_to_one_path_all_succeed_and_leave_one_file() {
        let dir = tmp_dir("concurrent");
        let path = dir.join("s.json");
        std::thread::scope(|scope| {
            for _ in 0..4 {
                scope.spawn(|| {
                    for _ in 0..25 {
                        save(&path, &sample(), &PAPER_CELL).unwrap();
                    }
                });
            }
        });
        assert_eq!(load(&path, &PAPER_CELL).unwrap(), sample());
        assert_eq!(fs::read_dir(&dir).unwrap().count(), 1);
        let _ = fs::remove_dir_all(&dir);
    }

    #[test]
    fn a_missing_or_huge_file_is_refused_naming_it() {
        let e = load(Path::new("/nonexistent/s.json"), &PAPER_CELL)
            .unwrap_err()
            .to_string();
        assert!(e.contains("scene file /nonexistent/s.json: cannot read it"), "{e}");
        let dir = tmp_dir("huge");
        let path = dir.join("huge.json");
        fs::write(&path, vec![b' '; MAX_FILE_BYTES as usize + 1]).unwrap();
        let e = load(&path, &PAPER_CELL).unwrap_err().to_string();
        assert!(e.contains("huge.json") && e.contains("more than the 1048576"), "{e}");
        let e = load(Path::new("/dev/zero"), &PAPER_CELL).unwrap_err().to_string();
        assert!(e.contains("/dev/zero") && e.contains("more than the 1048576"), "{e}");
        let _ = fs::remove_dir_all(&dir);
    }

    #[test]
    fn field_paths_follow_keys_and_indices() {
        let t = r#"{"a": [1, {"b": [2, 3]}], "c": {"d": 4}}"#;
        assert_eq!(field_path(t, t.find('3').unwrap() + 1), "a[1].b[1]");
        assert_eq!(field_path(t, t.find('4').unwrap() + 1), "c.d");
        assert_eq!(field_path(t, t.find("\"c\"").unwrap() + 3), "c");
        assert_eq!(field_path(t, 1), "");
        let t = r#"{"k\"q": [0]}"#;
        assert_eq!(field_path(t, t.find('0').unwrap() + 1), "k\\\"q[0]");
    }
}
