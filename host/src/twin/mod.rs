//! The digital twin of the cell and its collision screening (parry3d).
//!
//! Bodies: the arm's link boxes (from the robot model, plus a margin), the
//! gripper's palm and two fingers (their gap follows the opening), the held
//! cube (attached rigidly to the TCP at grasp time); the table (a slab under
//! z = 0), the scene's cubes and obstacles. Every collision class of the paper
//! counts: robot-table, robot-obstacle, robot-cube, gripper-table,
//! gripper-obstacle, gripper-other cube, held cube-obstacle, held cube-other
//! cube, held cube-table; and the robot against itself (links that are not
//! neighbours, the gripper and the held cube against the arm). See
//! [`Twin::check`] for what is left out.
//!
//! Queries: [`Twin::check`] (least clearance and the colliding pair),
//! [`Twin::collides`] (yes/no, cheapest), [`Twin::certify_motion`] and
//! [`Twin::certify_path`] (guaranteed between configurations, by conservative
//! advancement; no sample count).
//!
//! ```
//! use twinarm_host::twin::{Grasp, Twin, TwinConfig, TwinState};
//! use twinarm_shared::{Cube, JAKA_ZU3, JointVector, Obstacle, PAPER_CELL, Scene};
//!
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! let mut scene = Scene::default();
//! scene.cubes.push(Cube { id: 0, xy_m: [0.15, 0.40], yaw_rad: 0.0 }).ok();
//! for xy in PAPER_CELL.paper_obstacles_xy_m {
//!     scene.obstacles.push(Obstacle::at(xy, 0.0)).ok();
//! }
//! let twin = Twin::new(&JAKA_ZU3, &PAPER_CELL, &scene, TwinConfig::default())?;
//!
//! // the arm over the picking area, the flange pointing down, fingers open
//! use core::f32::consts::FRAC_PI_2 as RIGHT;
//! let home = JointVector::from_rad([RIGHT, RIGHT, -RIGHT, RIGHT, RIGHT, 0.0]);
//! let open = PAPER_CELL.gripper.max_opening_m;
//! let a = TwinState::new(home, open).with_grasp(Grasp::AtCube(0));
//! let check = twin.check(&a)?;
//! assert!(check.collision.is_none() && check.clearance_m > 0.0);
//!
//! // turn the base by 0.3 rad: proven clear all the way, not just at samples
//! let mut q = home;
//! q.rad[0] -= 0.3;
//! let b = a.with_joints(q);
//! let certified = twin.certify_motion(&a, &b)?;
//! assert!(certified.steps >= 1);
//! # Ok(())
//! # }
//! ```

mod bodies;
mod body;
mod certify;
mod check;
mod digital_twin;
mod distance;
mod error;
pub mod self_collision;
mod state;
mod world;

pub use body::Body;
pub use certify::{Certified, CertifyError, MotionCollision};
pub use check::Check;
pub use digital_twin::{Twin, TwinConfig};
pub use error::TwinError;
pub use state::{Grasp, HeldCube, TwinState};
