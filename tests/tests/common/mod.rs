//! Pieces shared by the executor's cross-process tests (`mod common;`).

use twinarm_host::planner::{HOME, IkMethod, Screening, screen};
use twinarm_host::run::TaskInput;
use twinarm_host::scene_gen::{self, SceneMode};
use twinarm_host::twin::{Twin, TwinConfig};
use twinarm_shared::{JAKA_ZU3, PAPER_CELL};

/// Group 1's first task the IK method plans from home and the twin certifies.
pub(crate) fn certified_task() -> TaskInput {
    let scene = scene_gen::generate(&PAPER_CELL, 1, SceneMode::Paper).unwrap();
    let ik = IkMethod::new(&JAKA_ZU3, &PAPER_CELL).unwrap();
    let twin = Twin::new(&JAKA_ZU3, &PAPER_CELL, &scene, TwinConfig::default()).unwrap();
    for c in &scene.cubes {
        if let Ok(p) = ik.plan(&scene, c.id, &HOME)
            && matches!(screen(&twin, &p), Ok(Screening::Clear { .. }))
        {
            return TaskInput::new(&PAPER_CELL, &scene, &p).unwrap();
        }
    }
    panic!("group 1 has no certified IK task");
}
