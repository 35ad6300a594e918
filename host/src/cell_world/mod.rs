//! The emulated cell as one world, so the emulated cell can fail as a real
//! one does: the arm's joints (from the controller emulator), the gripper's
//! fingers (the gripper emulator asks the world what lies between them) and
//! every cube as a body, which may stand elsewhere than the planner's scene
//! says ([`Displacement`]). Closing grips a cube only if it lies between the
//! fingers ([`grasp`]), a held cube moves with the TCP, opening drops it
//! ([`release`]), and the rear camera's rendered image of the world measures
//! where it landed ([`PlaceCamera`]).

pub mod body;
pub mod camera;
pub mod displace;
pub mod grasp;
pub mod release;
pub mod task;
pub mod world;

pub use body::CubeBody;
pub use camera::PlaceCamera;
pub use displace::Displacement;
pub use grasp::{ContactKind, GraspOutcome, grasp_outcome};
pub use task::TaskWorld;
pub use world::{CellWorld, WorldEvent, WorldNoise};
