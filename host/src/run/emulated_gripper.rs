//! The emulated gripper ([`GripperDriver`]) in this process: the register
//! map's semantics, finger motion and grip detection
//! ([`SimGripperModel`], as the Modbus emulator serves them) without a
//! port; time advances by the wall clock. [`EmulatedGripper`] is a handle:
//! clones share one gripper, so the caller can put a cube between the
//! fingers and read where they stand.

use core::time::Duration;
use std::sync::{Arc, Mutex, MutexGuard, PoisonError};
use std::time::Instant;

use super::gripper_driver::GripperDriver;
use crate::gripper::client::wait_until_stopped;
use crate::gripper::model::SimGripperModel;
use crate::gripper::registers::{GripState, OpeningScale, Register, RegisterMap};
use crate::gripper::{GripperError, GripperStatus};

/// The name an emulated gripper's errors give as its port.
const NAME: &str = "the emulated gripper";

/// An emulated gripper; clones share one gripper.
#[derive(Clone, Debug)]
pub struct EmulatedGripper {
    shared: Arc<Shared>,
}

#[derive(Debug)]
struct Shared {
    map: RegisterMap,
    scale: OpeningScale,
    /// The model and the time it was last advanced to.
    model: Mutex<(SimGripperModel, Instant)>,
    /// Answers the model's contact queries at once, under the model's lock
    /// (every thread here is a normal one).
    contact: Mutex<Option<Arc<dyn crate::gripper::FingerContact>>>,
}

impl EmulatedGripper {
    /// A gripper with `map` and largest gap `max_opening_m`, not initialised.
    pub fn new(map: RegisterMap, max_opening_m: f32) -> Self {
        Self {
            shared: Arc::new(Shared {
                map,
                scale: OpeningScale::new(&map, max_opening_m),
                model: Mutex::new((SimGripperModel::new(map, max_opening_m), Instant::now())),
                contact: Mutex::new(None),
            }),
        }
    }

    /// The model advanced to now.
    fn now(&self) -> MutexGuard<'_, (SimGripperModel, Instant)> {
        // every update of the model is one call that leaves it consistent
        let mut m = self.shared.model.lock().unwrap_or_else(PoisonError::into_inner);
        let now = Instant::now();
        let dt_s = now.saturating_duration_since(m.1).as_secs_f32();
        m.0.advance(dt_s);
        m.1 = now;
        m
    }

    /// Puts a cube of `width_m` between the fingers (`None`: takes it away).
    pub fn set_cube_width_m(&self, width_m: Option<f32>) {
        self.now().0.set_cube_width_m(width_m);
    }

    /// From now on `contact` decides what lies between the fingers at every close.
    pub fn set_contact(&self, contact: Arc<dyn crate::gripper::FingerContact>) {
        let mut m = self.now();
        m.0.use_contact();
        *self.shared.contact.lock().unwrap_or_else(PoisonError::into_inner) = Some(contact);
    }

    /// Gap between the fingers now, metres.
    pub fn opening_m(&self) -> f32 {
        self.now().0.opening_m()
    }

    fn write(&self, reg: &Register, value: u32) -> Result<(), GripperError> {
        let words = [(value >> 16) as u16, (value & 0xFFFF) as u16];
        let words: &[u16] = if reg.words == 2 { &words } else { &words[1..] };
        let mut m = self.now();
        let written = m.0.write(reg.address, words).map_err(|code| GripperError::Exception {
            port: NAME.into(),
            register: reg.name,
            code,
        });
        if let Some(contact) = &*self.shared.contact.lock().unwrap_or_else(PoisonError::into_inner) {
            m.0.settle_with(contact.as_ref());
        }
        written
    }

    fn read(&self, reg: &Register) -> Result<u32, GripperError> {
        let words = self
            .now()
            .0
            .read(reg.address, u16::from(reg.words))
            .map_err(|code| GripperError::Exception {
                port: NAME.into(),
                register: reg.name,
                code,
            })?;
        Ok(words.iter().fold(0_u32, |v, w| (v << 16) | u32::from(*w)))
    }

    /// Init state, position and grip state, read through the registers.
    pub fn status(&self) -> Result<GripperStatus, GripperError> {
        let initialized = self.read(&self.shared.map.init)? == 1;
        let position_units = self.read(&self.shared.map.position_feedback)?;
        let raw = self.read(&self.shared.map.grip_state)?;
        let state = u16::try_from(raw)
            .ok()
            .and_then(GripState::from_register)
            .ok_or_else(|| GripperError::BadValue {
                port: NAME.into(),
                register: self.shared.map.grip_state.name,
                value: raw,
            })?;
        Ok(GripperStatus {
            initialized,
            position_units,
            opening_m: self.shared.scale.opening_m(position_units),
            state,
            object_held: state == GripState::Caught,
        })
    }
}

impl GripperDriver for EmulatedGripper {
    fn init(&mut self) -> Result<(), GripperError> {
        self.write(&self.shared.map.init, 1)
    }

    fn command_opening_m(&mut self, opening_m: f32) -> Result<(), GripperError> {
        let units = self.shared.scale.units(opening_m)?;
        self.write(&self.shared.map.target_position, units)?;
        self.write(&self.shared.map.trigger, 1)
    }

    fn close_fingers(&mut self) -> Result<(), GripperError> {
        self.command_opening_m(0.0)
    }

    fn wait_idle(&mut self, timeout: Duration) -> Result<GripperStatus, GripperError> {
        wait_until_stopped(|| self.status(), NAME, timeout)
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]

    use super::*;
    use crate::gripper::CTEK_MAP;

    #[test]
    fn closing_on_a_cube_catches_it_at_its_width_and_opening_releases_it() {
        let mut g = EmulatedGripper::new(CTEK_MAP, 0.05);
        let handle = g.clone();
        handle.set_cube_width_m(Some(0.03));
        g.init().unwrap();
        let s = g.wait_idle(Duration::from_secs(2)).unwrap();
        assert!(s.initialized);
        assert!((s.opening_m - 0.05).abs() < 1e-4, "{s:?}");
        g.close_fingers().unwrap();
        let s = g.wait_idle(Duration::from_secs(2)).unwrap();
        assert_eq!(s.state, GripState::Caught);
        assert!(s.object_held);
        assert!((s.opening_m - 0.03).abs() < 1e-3, "{s:?}");
        g.command_opening_m(0.045).unwrap();
        let s = g.wait_idle(Duration::from_secs(2)).unwrap();
        assert_eq!(s.state, GripState::Reached);
        assert!((handle.opening_m() - 0.045).abs() < 1e-3);
    }

    #[test]
    fn closing_on_nothing_reaches_zero_and_bad_commands_are_refused() {
        let mut g = EmulatedGripper::new(CTEK_MAP, 0.05);
        // motion before init: the device's failure, named
        let e = g.close_fingers().unwrap_err();
        assert!(matches!(e, GripperError::Exception { .. }), "{e}");
        g.init().unwrap();
        g.wait_idle(Duration::from_secs(2)).unwrap();
        let e = g.command_opening_m(0.2).unwrap_err();
        assert!(matches!(e, GripperError::Opening(_)), "{e}");
        g.close_fingers().unwrap();
        let s = g.wait_idle(Duration::from_secs(2)).unwrap();
        assert!(!s.object_held);
        assert!(s.opening_m < 1e-4, "{s:?}");
        // a motion cannot finish in no time
        g.command_opening_m(0.05).unwrap();
        let e = g.wait_idle(Duration::ZERO).unwrap_err();
        assert!(matches!(e, GripperError::MotionTimeout { .. }), "{e}");
    }
}
