//! What lies between the emulated gripper's fingers, when something other
//! than a fixed cube width decides it: the emulated cell's world
//! ([`crate::cell_world`]) answers from where the arm and the cubes are.

use core::fmt::Debug;

/// Asked by the emulated gripper ([`super::model::SimGripperModel`]) as its
/// fingers start to move, always on a normal thread (a real-time serving
/// thread hands the question over: [`super::emulator`]).
pub trait FingerContact: Send + Sync + Debug {
    /// The fingers start closing from a gap of `opening_m`: the width of the
    /// object they will stop on, or `None` when nothing lies between them
    /// (they close fully, as the real gripper reports "no object").
    fn closing(&self, opening_m: f32) -> Option<f32>;

    /// The fingers start opening: whatever they held is let go.
    fn opening(&self);
}
