//! The robot's state as the page reads it: idle (through the session's
//! client), while a motion starts, and every live step of a motion.

use core::sync::atomic::Ordering;
use std::sync::PoisonError;

use serde_json::{Value, json};
use twinarm_shared::{GripperCommand, JointVector};

use super::{App, lock};
use crate::run::LiveStep;

impl App {
    /// The robot's state now (idle: read through the client).
    pub fn state(&self) -> Result<Value, String> {
        let q = self.link.measured().map_err(|e| format!("robot link: {e}"))?;
        Ok(self.idle_state(&q))
    }

    /// The state while a motion runs (the executor holds the link): the
    /// joints of its last step, or, before its first one, those it starts
    /// from with `starting` true.
    pub(super) fn motion_state(&self) -> Value {
        let live = *self.live.lock().unwrap_or_else(PoisonError::into_inner);
        match live {
            Some(s) => self.idle_state(&s.measured),
            None => {
                let start = *self.motion_start.lock().unwrap_or_else(PoisonError::into_inner);
                let mut v = self.idle_state(&start);
                v["starting"] = Value::Bool(true);
                v
            }
        }
    }

    fn tcp_m(&self, q: &JointVector) -> [f32; 3] {
        lock(&self.inner).recorder.tcp_m(q)
    }

    pub(super) fn idle_state(&self, q: &JointVector) -> Value {
        let mut v = json!({
            "type": "state",
            "executing": self.executing(),
            "experimenting": self.experimenting.load(Ordering::SeqCst),
            "starting": false,
            "joints": q.rad,
            "tcp_m": self.tcp_m(q),
            "emulator_joints": self.emulator_joints().map(|e| e.rad),
        });
        self.add_link_errors(&mut v);
        v
    }

    fn add_link_errors(&self, v: &mut Value) {
        let (first, last) = self.link.errors();
        if let (Some(f), Value::Object(o)) = (first, v) {
            o.insert(
                "link_first_error".into(),
                json!({"unix_ms": f.unix_ms, "error": f.error}),
            );
            if let Some(l) = last {
                o.insert(
                    "link_last_error".into(),
                    json!({"unix_ms": l.unix_ms, "error": l.error}),
                );
            }
        }
    }

    pub(super) fn live_state(&self, s: &LiveStep, tcp_m: [f32; 3]) -> Value {
        json!({
            "type": "state",
            "executing": true,
            "starting": false,
            "t_s": s.t_s,
            "joints": s.measured.rad,
            "setpoint": s.setpoint.rad,
            "tcp_m": tcp_m,
            "controller": format!("{:?}", s.state).to_lowercase(),
            "points_done": s.points_done,
            "points_total": s.points_total,
            "segment": s.segment,
            "gripper": match s.gripper { GripperCommand::Open => "open", GripperCommand::Close => "close" },
            "opening_m": s.opening_m.unwrap_or(self.geometry.approach_opening_m),
        })
    }

    /// Pushes an idle state (the state thread calls this while no motion runs).
    pub fn push_idle_state(&self) {
        if self.executing() {
            return;
        }
        if self.link.retry_due() {
            // automatic retry with backoff; a failure is kept as a link error
            let _ = self.link.reconnect();
        }
        match self.link.measured() {
            Ok(q) => self.push(&self.idle_state(&q)),
            Err(e) => {
                let mut v = json!({"type": "state", "executing": false, "link_error": e.to_string()});
                self.add_link_errors(&mut v);
                self.push(&v);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]

    use std::path::Path;
    use std::sync::Arc;

    use twinarm_shared::{JAKA_ZU3, PAPER_CELL};

    use super::*;
    use crate::run::GripperLink;
    use crate::run::arm::{Arm, JAKA_STATUS_PORT, RobotArg};
    use crate::scene_gen::{self, SceneMode};
    use crate::ui::access::DataDir;
    use crate::ui::session::{ExecSettings, SessionConfig};

    fn app() -> Arc<App> {
        let scene = scene_gen::generate(&PAPER_CELL, 1, SceneMode::Paper).unwrap();
        let link = Arm::connect(&RobotArg::Sim, &JAKA_ZU3, JAKA_STATUS_PORT).unwrap();
        App::new(
            SessionConfig {
                model: JAKA_ZU3,
                cell: PAPER_CELL,
                scene: (scene, "group 1".into()),
                adaptive: Err("not loaded in this test".into()),
                rl: Err("not loaded in this test".into()),
                record_path: None,
                policy_path: "none".into(),
                exec: ExecSettings {
                    core_bin: Err("not in this test".into()),
                    gripper: GripperLink::Modbus("/dev/null".into()),
                    period_ms: 8,
                    velocity_scale: 0.5,
                },
                cameras: json!([]),
                data_dir: DataDir::new(Path::new("/")).unwrap(),
                sim_cell: None,
            },
            link,
        )
        .unwrap()
    }

    #[test]
    fn a_state_request_while_a_motion_starts_is_answered_with_the_start_joints_and_a_starting_flag() {
        let app = app();
        let start = JointVector::from_rad([0.1, -0.2, 0.3, 0.0, 0.5, -0.6]);
        // the motion has started and its executor has sent no step yet
        *app.motion_start.lock().unwrap() = start;
        app.executing.store(true, Ordering::SeqCst);
        let r = app.handle(r#"{"id": 1, "type": "state"}"#);
        assert!(r.get("error").is_none(), "{r}");
        assert_eq!(r["request"], "state", "{r}");
        assert_eq!(r["starting"], true, "{r}");
        assert_eq!(r["executing"], true, "{r}");
        assert_eq!(r["joints"], json!(start.rad), "{r}");
        // once idle, the link's joints and no flag
        app.executing.store(false, Ordering::SeqCst);
        let r = app.handle(r#"{"id": 2, "type": "state"}"#);
        assert!(r.get("error").is_none(), "{r}");
        assert_eq!(r["starting"], false, "{r}");
    }
}
