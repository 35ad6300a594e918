//! A recording as lines (JSON lines), the form a session that records as it
//! goes writes (`twinarm ui --record`): a header line, then one line per
//! scene, per planned task and per execution, each appended once. Appending
//! costs the size of that entry, not of the recording so far; a write cut
//! short (a crash) leaves at most the last line torn, and reading it back
//! leaves that line out, saying so.
//!
//! ```text
//! {"format":"twinarm-recording-lines","version":1,"source":"ui","robot":{..},"cell":{..}}
//! {"scene":{"group":null,"scene":{..}}}
//! {"task":{ ..a task as in the one-object form.. }}
//! {"execution":{"task":0,"executed":[..],"gripper_events":[..],"faults":[..],
//!               "max_following_error_rad":0.001,"end_error_rad":0.0002}}
//! ```
//!
//! An `execution` line sets the executed steps, gripper events, faults and
//! the two execution figures of an earlier task (the last line for a task
//! wins). The lines are read into the same [`Recording`] the one-object form
//! gives, with the same checks.

use std::fs::{File, OpenOptions};
use std::io::{BufRead, Write};
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use twinarm_shared::{CellSpec, RobotModel};

use super::recording::{
    ExecutedSample, GripperEvent, RECORDING_VERSION, RecordError, RecordedFault, RecordedScene, RecordedTask, Recording,
};

/// The `format` field of a recording's header line in the lines form.
pub const LINES_FORMAT: &str = "twinarm-recording-lines";

/// The first line.
#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct LinesHeader {
    format: String,
    version: u32,
    source: String,
    robot: RobotModel,
    cell: CellSpec,
}

/// The execution of an earlier task.
#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct Execution {
    task: usize,
    executed: Vec<ExecutedSample>,
    gripper_events: Vec<GripperEvent>,
    faults: Vec<RecordedFault>,
    max_following_error_rad: Option<f32>,
    end_error_rad: Option<f32>,
}

/// One line after the header, as read.
#[derive(Debug, Deserialize)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
enum Entry {
    Scene(Box<RecordedScene>),
    Task(Box<RecordedTask>),
    Execution(Box<Execution>),
}

/// A line as read: the header (the first line) or an entry.
enum Line {
    Header(Box<LinesHeader>),
    Entry(Entry),
}

/// One line after the header, as written (borrowing the recording).
#[derive(Serialize)]
#[serde(rename_all = "snake_case")]
enum EntryRef<'a> {
    Scene(&'a RecordedScene),
    Task(&'a RecordedTask),
    Execution(ExecutionRef<'a>),
}

#[derive(Serialize)]
struct ExecutionRef<'a> {
    task: usize,
    executed: &'a [ExecutedSample],
    gripper_events: &'a [GripperEvent],
    faults: &'a [RecordedFault],
    max_following_error_rad: Option<f32>,
    end_error_rad: Option<f32>,
}

/// Writes a recording as lines, appending what is new.
#[derive(Debug)]
pub struct Journal {
    path: PathBuf,
    /// Open once the header is written.
    file: Option<File>,
    /// Bytes in the file that are whole lines.
    len: u64,
    scenes: usize,
    tasks: usize,
}

impl Journal {
    /// A journal to `path`; nothing is written until the first append (which
    /// replaces whatever file is there).
    pub fn new(path: &Path) -> Self {
        Self {
            path: path.to_path_buf(),
            file: None,
            len: 0,
            scenes: 0,
            tasks: 0,
        }
    }

    /// Bytes written so far (whole lines).
    pub fn bytes_written(&self) -> u64 {
        self.len
    }

    fn fail(&self, problem: impl ToString) -> RecordError {
        RecordError::Write {
            path: self.path.clone(),
            problem: problem.to_string(),
        }
    }

    /// Appends one line (`line` without its newline) and flushes it to disk;
    /// a failed write is cut off again, so the file stays whole lines.
    fn append_line(&mut self, mut line: Vec<u8>) -> Result<(), RecordError> {
        line.push(b'\n');
        let Some(file) = self.file.as_mut() else {
            return Err(self.fail("the journal is not open"));
        };
        let written = file.write_all(&line).and_then(|()| file.sync_data());
        match written {
            Ok(()) => {
                self.len += line.len() as u64;
                Ok(())
            }
            Err(e) => {
                let _ = file.set_len(self.len);
                Err(self.fail(e))
            }
        }
    }

    fn open(&mut self, rec: &Recording) -> Result<(), RecordError> {
        let header = LinesHeader {
            format: LINES_FORMAT.into(),
            version: RECORDING_VERSION,
            source: rec.source.clone(),
            robot: rec.robot,
            cell: rec.cell,
        };
        let line = serde_json::to_vec(&header).map_err(|e| self.fail(e))?;
        let file = OpenOptions::new()
            .create(true)
            .write(true)
            .truncate(true)
            .open(&self.path)
            .map_err(|e| self.fail(e))?;
        self.file = Some(file);
        self.len = 0;
        self.append_line(line).inspect_err(|_| self.file = None)
    }

    fn append_entry(&mut self, entry: &EntryRef<'_>) -> Result<(), RecordError> {
        let line = serde_json::to_vec(entry).map_err(|e| self.fail(e))?;
        self.append_line(line)
    }

    /// Appends the scenes and tasks of `rec` not written yet, one line each
    /// (the first call writes the header line first).
    pub fn append_new(&mut self, rec: &Recording) -> Result<(), RecordError> {
        if self.file.is_none() {
            self.open(rec)?;
        }
        while let Some(s) = rec.scenes.get(self.scenes) {
            self.append_entry(&EntryRef::Scene(s))?;
            self.scenes += 1;
        }
        while let Some(t) = rec.tasks.get(self.tasks) {
            self.append_entry(&EntryRef::Task(t))?;
            self.tasks += 1;
        }
        Ok(())
    }

    /// Appends the execution of task `task` as `rec` holds it now (after
    /// anything new in `rec`).
    pub fn append_execution(&mut self, rec: &Recording, task: usize) -> Result<(), RecordError> {
        self.append_new(rec)?;
        let Some(t) = rec.tasks.get(task) else {
            return Err(self.fail(format!("no task {task} to record an execution of")));
        };
        self.append_entry(&EntryRef::Execution(ExecutionRef {
            task,
            executed: &t.executed,
            gripper_events: &t.gripper_events,
            faults: &t.faults,
            max_following_error_rad: t.metrics.max_following_error_rad,
            end_error_rad: t.metrics.end_error_rad,
        }))
    }
}

/// Whether `first` (the first JSON value of a file) names the lines form.
pub(crate) fn is_lines(format: &super::header::Scalar) -> bool {
    matches!(format, super::header::Scalar::Str(f) if f == LINES_FORMAT)
}

/// A recording read from its lines, unchecked, with a note when its last
/// line was torn and left out. `reader` is bounded by the caller. Every line
/// is written with its newline in one write, so a last line without one is
/// a write that did not finish: it is left out when it does not parse.
pub(crate) fn read_lines(mut reader: impl BufRead, path: &Path) -> Result<(Recording, Option<String>), RecordError> {
    let p = || path.to_path_buf();
    let mut line = Vec::new();
    let mut number = 0_usize;
    let mut rec: Option<Recording> = None;
    loop {
        line.clear();
        let n = reader
            .read_until(b'\n', &mut line)
            .map_err(|source| RecordError::Read { path: p(), source })?;
        if n == 0 {
            break;
        }
        number += 1;
        let whole = line.last() == Some(&b'\n');
        let text = line.strip_suffix(b"\n").unwrap_or(&line);
        if text.iter().all(u8::is_ascii_whitespace) {
            continue;
        }
        let parsed = if rec.is_none() {
            serde_json::from_slice::<LinesHeader>(text).map(|h| Line::Header(Box::new(h)))
        } else {
            serde_json::from_slice::<Entry>(text).map(Line::Entry)
        };
        match parsed {
            Ok(Line::Header(h)) => {
                if h.version != RECORDING_VERSION {
                    return Err(RecordError::WrongVersion {
                        path: p(),
                        found: u64::from(h.version),
                    });
                }
                rec = Some(Recording {
                    format: super::recording::FORMAT.into(),
                    version: h.version,
                    source: h.source,
                    robot: h.robot,
                    cell: h.cell,
                    scenes: Vec::new(),
                    tasks: Vec::new(),
                    summary: None,
                    faults: Vec::new(),
                });
            }
            Ok(Line::Entry(entry)) => {
                if let Some(r) = rec.as_mut() {
                    apply(r, entry).map_err(|problem| RecordError::Inconsistent {
                        path: p(),
                        problem: format!("line {number}: {problem}"),
                    })?;
                }
            }
            Err(e) if !whole => {
                return match rec.take() {
                    Some(r) => Ok((
                        r,
                        Some(format!(
                            "recording {}: its last line (line {number}, {} bytes) is cut short, \
                             a write that did not finish: that entry is left out",
                            path.display(),
                            text.len()
                        )),
                    )),
                    None => Err(RecordError::Truncated {
                        path: p(),
                        line: number,
                        column: e.column(),
                    }),
                };
            }
            Err(e) => {
                return Err(RecordError::Malformed {
                    path: p(),
                    problem: format!("line {number}: {e}"),
                });
            }
        }
    }
    rec.map(|r| (r, None)).ok_or_else(|| RecordError::Truncated {
        path: p(),
        line: number.max(1),
        column: 0,
    })
}

fn apply(rec: &mut Recording, entry: Entry) -> Result<(), String> {
    match entry {
        Entry::Scene(s) => rec.scenes.push(*s),
        Entry::Task(t) => rec.tasks.push(*t),
        Entry::Execution(e) => {
            let n = rec.tasks.len();
            let t = rec
                .tasks
                .get_mut(e.task)
                .ok_or_else(|| format!("an execution of task {}, but {n} tasks come before it", e.task))?;
            t.executed = e.executed;
            t.gripper_events = e.gripper_events;
            t.faults = e.faults;
            t.metrics.max_following_error_rad = e.max_following_error_rad;
            t.metrics.end_error_rad = e.end_error_rad;
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

    use twinarm_shared::{JAKA_ZU3, PAPER_CELL};

    use super::*;
    use crate::experiment::MethodName;
    use crate::plan_stack::on_plan_stack;
    use crate::planner::{HOME, IkMethod, screen};
    use crate::record::{Recorder, TaskMetrics};
    use crate::twin::{Twin, TwinConfig};

    fn dir(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("twinarm-journal-{name}-{}", std::process::id()));
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    /// A session's recorder after `plans` plans of cube 0 of group 1, each in its own scene.
    fn session(plans: usize) -> Recorder {
        let scene = crate::scene_gen::generate(&PAPER_CELL, 1, crate::scene_gen::SceneMode::Paper).unwrap();
        let ik = IkMethod::new(&JAKA_ZU3, &PAPER_CELL).unwrap();
        let cube = scene.cubes[0].id;
        let p = ik.plan(&scene, cube, &HOME).unwrap();
        let twin = Twin::new(&JAKA_ZU3, &PAPER_CELL, &scene, TwinConfig::default()).unwrap();
        let screened = screen(&twin, &p).unwrap();
        let mut rec = Recorder::new("ui", &JAKA_ZU3, &PAPER_CELL).unwrap();
        for _ in 0..plans {
            let s = rec.add_scene(None, &scene);
            let screening = rec.screening(&screened);
            rec.add_task(
                s,
                None,
                MethodName::Ik,
                cube,
                Some(&p),
                screening,
                TaskMetrics::default(),
            );
        }
        rec
    }

    fn executed(rec: &mut Recorder, task: usize) {
        let t = rec.task_mut(task).unwrap();
        t.executed = (1..=3)
            .map(|k| ExecutedSample {
                t_s: 0.008 * f64::from(k),
                setpoint: HOME.rad,
                measured: HOME.rad,
            })
            .collect();
        t.metrics.max_following_error_rad = Some(0.001);
        t.metrics.end_error_rad = Some(0.0002);
    }

    #[test]
    fn a_session_written_as_lines_reads_back_as_the_recording() {
        on_plan_stack(|| {
            let d = dir("round");
            let path = d.join("ui.recording.json");
            let mut rec = session(2);
            let mut j = Journal::new(&path);
            j.append_new(rec.recording()).unwrap();
            executed(&mut rec, 1);
            j.append_execution(rec.recording(), 1).unwrap();
            let (back, note) = Recording::load_with_note(&path).unwrap();
            assert_eq!(note, None);
            assert_eq!(&back, rec.recording());
            let bytes = std::fs::read(&path).unwrap();
            assert_eq!(Recording::from_json(&bytes, &path).unwrap(), back);
            assert_eq!(j.bytes_written(), bytes.len() as u64);
            std::fs::remove_dir_all(&d).unwrap();
        })
        .unwrap();
    }

    #[test]
    fn appending_a_plan_writes_that_plan_alone_while_a_whole_save_grows_with_the_recording() {
        on_plan_stack(|| {
            let d = dir("bytes");
            let (lines, whole) = (d.join("lines.json"), d.join("whole.json"));
            let plans = 50;
            let full = session(plans);
            let mut rec = Recorder::new("ui", &JAKA_ZU3, &PAPER_CELL).unwrap();
            let mut j = Journal::new(&lines);
            let (mut appended, mut saved) = (Vec::new(), Vec::new());
            for k in 0..plans {
                let t = &full.recording().tasks[k];
                let s = rec.add_scene(None, &full.recording().scenes[t.scene].scene);
                let i = rec.add_task(s, None, t.method, t.cube, None, t.screening.clone(), t.metrics.clone());
                *rec.task_mut(i).unwrap() = RecordedTask { scene: s, ..t.clone() };
                let before = j.bytes_written();
                j.append_new(rec.recording()).unwrap();
                appended.push(j.bytes_written() - before);
                rec.save(&whole).unwrap();
                saved.push(std::fs::metadata(&whole).unwrap().len());
            }
            // the first append holds the header line too; every later one is one scene and one
            // task (the same plan: equal but for the digits of its scene index)
            assert!(appended[0] > appended[1], "{appended:?}");
            assert!(
                appended[1..].iter().all(|&b| b.abs_diff(appended[1]) < 8),
                "{appended:?}"
            );
            // a plan's line is as long as the plan in the one-object form (give or take its wrapper)
            let per_plan = saved[1] - saved[0];
            assert!(appended[1].abs_diff(per_plan) < 64, "{} vs {per_plan}", appended[1]);
            // while the whole save after the last plan rewrites all of them
            assert!(saved[plans - 1] >= plans as u64 * per_plan, "{saved:?}");
            // and both hold the same recording
            assert_eq!(Recording::load(&lines).unwrap(), Recording::load(&whole).unwrap());
            std::fs::remove_dir_all(&d).unwrap();
        })
        .unwrap();
    }

    #[test]
    fn a_torn_last_line_is_left_out_with_a_note_and_every_earlier_entry_kept() {
        on_plan_stack(|| {
            let d = dir("torn");
            let path = d.join("ui.recording.json");
            let mut rec = session(2);
            let mut j = Journal::new(&path);
            j.append_new(rec.recording()).unwrap();
            let kept = rec.recording().clone();
            executed(&mut rec, 0);
            j.append_execution(rec.recording(), 0).unwrap();
            let bytes = std::fs::read(&path).unwrap();
            let last_start = bytes[..bytes.len() - 1].iter().rposition(|b| *b == b'\n').unwrap() + 1;
            for cut in (last_start + 1..bytes.len() - 1).step_by(37) {
                std::fs::write(&path, &bytes[..cut]).unwrap();
                let (back, note) = Recording::load_with_note(&path).unwrap();
                assert_eq!(back, kept, "cut at {cut}");
                let note = note.unwrap();
                assert!(
                    note.contains("ui.recording.json") && note.contains("cut short"),
                    "{note}"
                );
                assert_eq!(Recording::from_json(&bytes[..cut], &path).unwrap(), kept);
            }
            // only the newline missing: the entry is whole
            std::fs::write(&path, &bytes[..bytes.len() - 1]).unwrap();
            assert_eq!(
                Recording::load_with_note(&path).unwrap(),
                (rec.recording().clone(), None)
            );
            // a header cut short is a truncated file
            let e = Recording::from_json(&bytes[..40], &path).unwrap_err();
            assert!(matches!(e, RecordError::Truncated { .. }), "{e}");
            std::fs::remove_dir_all(&d).unwrap();
        })
        .unwrap();
    }

    #[test]
    fn a_bad_line_before_the_last_or_an_execution_of_no_task_is_refused_naming_the_line() {
        let rec = Recorder::new("ui", &JAKA_ZU3, &PAPER_CELL).unwrap();
        let d = dir("bad");
        let path = d.join("r.json");
        Journal::new(&path).append_new(rec.recording()).unwrap();
        let header = std::fs::read_to_string(&path).unwrap();
        let e = Recording::from_json(format!("{header}{{\"scene\": 3\n{{\"scene\":1}}\n").as_bytes(), &path)
            .unwrap_err()
            .to_string();
        assert!(e.contains("line 2"), "{e}");
        let execution = r#"{"execution":{"task":0,"executed":[],"gripper_events":[],"faults":[],"max_following_error_rad":null,"end_error_rad":null}}"#;
        let e = Recording::from_json(format!("{header}{execution}\n").as_bytes(), &path)
            .unwrap_err()
            .to_string();
        assert!(e.contains("line 2: an execution of task 0, but 0 tasks"), "{e}");
        let e = Recording::from_json(header.replace("\"version\":1", "\"version\":7").as_bytes(), &path)
            .unwrap_err()
            .to_string();
        assert!(e.contains("version 7"), "{e}");
        std::fs::remove_dir_all(&d).unwrap();
    }
}
