//! The WebSocket API of `twinarm ui`: JSON text messages.
//!
//! The page sends requests `{"id": N, "type": T, ...}`; every request gets
//! exactly one answer with the same `id`: `{"id": N, "type": "reply",
//! "request": T, ...}` or `{"id": N, "type": "error", "request": T,
//! "error": "..."}`. A request that is refused changes nothing. The server
//! also pushes, without an id: `{"type": "info", ...}` once on connect (robot
//! model, cell, cameras, robot link, `fig9`: each method's table name and
//! the paper's physical figures), `{"type": "state", ...}` (joints,
//! controller, gripper, faults: every 4th servo step while executing, every
//! 200 ms otherwise), `{"type": "scene", ...}` when the scene changes and
//! `{"type": "execution_done", ...}` when a motion ends.
//!
//! | request `type` | fields | reply |
//! |---|---|---|
//! | `get_scene` | `source`: `file` (+`path`), `group` (+`group`, `mode`), `perception` (+`group`), `current` | `scene` |
//! | `plan` | `cube`, `method` (`ik`, `ik_grasps`, `adaptive`, `rl`) | the plan, its trajectory, screening, the IK path and collision it repaired; a method that made no plan: its reason (`not_planned`) |
//! | `execute` | | `started`; the motion then streams `state` |
//! | `stop` | | `stopping` |
//! | `state` | | the robot state; in `sim` also the emulator's own joints |
//! | `replay` | `path` (a recording file), or none for this session's recording | the recording |
//! | `experiment` | `method`, `groups` (1..=10) | the Fig. 9 table and summary; `recording`: the new file in `recordings/` it left (or `recording_error`) |
//! | `reconnect` | | a new connection to the robot; the state |
//! | `clear_errors` | | `cleared`: the kept link errors are forgotten |
//! | `sim_drop_link` | | `dropped`: the in-process emulator drops the client's connection (fault injection, `sim` only) |
//!
//! `stop` is answered in the connection loop the moment it arrives (the
//! other requests run off the loop, so state pushes and a stop never wait
//! behind a plan or an experiment); it stops the motion and cancels a
//! running experiment. File paths are read only under the server's data
//! directory (`--data-dir`).

use serde::Deserialize;
use serde_json::{Value, json};

use crate::experiment::MethodName;
use crate::scene_gen::SceneMode;

/// Where a scene comes from.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(tag = "source", rename_all = "snake_case", deny_unknown_fields)]
pub enum SceneSource {
    /// A scene file on the host.
    File {
        /// Its path (relative to the server's working directory).
        path: String,
    },
    /// A generated group (seed = group).
    Group {
        /// The group, 1-based.
        group: u64,
        /// Paper layout or random obstacles.
        #[serde(default = "paper")]
        mode: SceneMode,
    },
    /// What the front camera sees of a generated group (rendered, then detected).
    Perception {
        /// The group.
        group: u64,
    },
    /// The scene in use.
    Current,
}

fn paper() -> SceneMode {
    SceneMode::Paper
}

/// A request's body.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(tag = "type", rename_all = "snake_case")]
pub enum Request {
    /// Load (and use) a scene.
    GetScene {
        /// Where from.
        #[serde(flatten)]
        source: SceneSource,
    },
    /// Plan a cube of the current scene from where the arm stands.
    Plan {
        /// The cube's id.
        cube: u8,
        /// The method.
        method: MethodName,
    },
    /// Execute the last plan on the robot.
    Execute,
    /// Stop the motion (a controlled stop).
    Stop,
    /// The robot's state.
    State,
    /// A recording, to replay.
    Replay {
        /// The file; none for this session's recording.
        #[serde(default)]
        path: Option<String>,
    },
    /// Reconnect to the robot.
    Reconnect,
    /// Forget the kept link errors.
    ClearErrors,
    /// Fault injection (`sim` only): the emulator drops the client's connection.
    SimDropLink,
    /// Run the experiment on the standard groups.
    Experiment {
        /// The method.
        method: MethodName,
        /// Groups, 1..=10.
        groups: u64,
    },
}

impl Request {
    /// The request's type name, as sent.
    pub fn name(&self) -> &'static str {
        match self {
            Self::GetScene { .. } => "get_scene",
            Self::Plan { .. } => "plan",
            Self::Execute => "execute",
            Self::Stop => "stop",
            Self::State => "state",
            Self::Replay { .. } => "replay",
            Self::Experiment { .. } => "experiment",
            Self::Reconnect => "reconnect",
            Self::ClearErrors => "clear_errors",
            Self::SimDropLink => "sim_drop_link",
        }
    }
}

/// A parsed message: its id (if any could be read) and the request or why it was refused.
#[derive(Debug)]
pub struct Parsed {
    /// The `id` field.
    pub id: Option<u64>,
    /// The `type` field, as sent.
    pub kind: Option<String>,
    /// The request, or the reason it was refused.
    pub request: Result<Request, String>,
}

/// Parses one text message.
pub fn parse(text: &str) -> Parsed {
    let value: Value = match serde_json::from_str(text) {
        Ok(v) => v,
        Err(e) => {
            return Parsed {
                id: None,
                kind: None,
                request: Err(format!("malformed JSON: {e}")),
            };
        }
    };
    let id = value.get("id").and_then(Value::as_u64);
    let kind = value.get("type").and_then(Value::as_str).map(str::to_string);
    let Value::Object(mut map) = value else {
        return Parsed {
            id,
            kind,
            request: Err("a request must be a JSON object".into()),
        };
    };
    map.remove("id");
    let request = serde_json::from_value::<Request>(Value::Object(map)).map_err(|e| match &kind {
        None => "a request needs a \"type\" (get_scene, plan, execute, stop, state, replay, experiment, reconnect, clear_errors, sim_drop_link)".into(),
        Some(k) => format!("bad {k:?} request: {e}"),
    });
    Parsed { id, kind, request }
}

/// An error answer.
pub fn error(id: Option<u64>, request: Option<&str>, message: &str) -> Value {
    json!({ "id": id, "type": "error", "request": request, "error": message })
}

/// A reply: `body`'s fields with `id`, `type: reply` and `request`.
pub fn reply(id: Option<u64>, request: &str, body: Value) -> Value {
    let mut out = json!({ "id": id, "type": "reply", "request": request });
    if let (Value::Object(o), Value::Object(b)) = (&mut out, body) {
        o.extend(b);
    }
    out
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

    use super::*;

    #[test]
    fn requests_parse_with_their_fields() {
        let p = parse(r#"{"id": 3, "type": "plan", "cube": 2, "method": "adaptive"}"#);
        assert_eq!(p.id, Some(3));
        assert_eq!(
            p.request.unwrap(),
            Request::Plan {
                cube: 2,
                method: MethodName::Adaptive
            }
        );
        let p = parse(r#"{"id": 1, "type": "get_scene", "source": "file", "path": "a.json"}"#);
        assert_eq!(
            p.request.unwrap(),
            Request::GetScene {
                source: SceneSource::File { path: "a.json".into() }
            }
        );
        let p = parse(r#"{"type": "get_scene", "source": "group", "group": 4}"#);
        assert!(matches!(
            p.request.unwrap(),
            Request::GetScene {
                source: SceneSource::Group { group: 4, .. }
            }
        ));
    }

    #[test]
    fn bad_messages_are_refused_with_the_reason() {
        assert!(parse("{nope").request.unwrap_err().contains("malformed JSON"));
        assert!(parse("[1]").request.unwrap_err().contains("JSON object"));
        assert!(parse(r#"{"id": 1}"#).request.unwrap_err().contains("needs a \"type\""));
        let e = parse(r#"{"id": 1, "type": "fly"}"#).request.unwrap_err();
        assert!(e.contains("bad \"fly\" request"), "{e}");
        let e = parse(r#"{"id": 1, "type": "plan", "cube": "x", "method": "ik"}"#)
            .request
            .unwrap_err();
        assert!(e.contains("bad \"plan\""), "{e}");
        let e = parse(r#"{"id": 1, "type": "plan", "cube": 1, "method": "magic"}"#)
            .request
            .unwrap_err();
        assert!(e.contains("magic"), "{e}");
    }

    #[test]
    fn replies_carry_id_and_request() {
        let r = reply(Some(7), "state", json!({"joints": [0.0]}));
        assert_eq!(r["id"], 7);
        assert_eq!(r["type"], "reply");
        assert_eq!(r["request"], "state");
        assert_eq!(r["joints"][0], 0.0);
        assert_eq!(error(None, None, "x")["type"], "error");
    }
}
