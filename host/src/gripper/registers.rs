//! The gripper's register map as one data table, and the conversion between
//! finger opening in metres and position units.
//!
//! No public map of the CTEK CTP2F50 was found; [`CTEK_MAP`] is CTEK's 90 mm
//! model's (docs/cell-facts.md, "The gripper's Modbus RTU registers"): 115200 8N1, slave 1, position 0 (open) to 9000
//! (closed) as a 32-bit value in two registers, high word first. Where that
//! source gives no semantics the map takes the DH-Robotics ones and says so:
//! the grip state codes (0 moving, 1 reached, 2 caught, 3 dropped) and reading
//! the init register back as 1 once initialised. A different unit replaces
//! this one table.

/// Whether the client may read or write a register.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Access {
    /// Read and written.
    ReadWrite,
    /// Feedback: read only; a write gets an illegal-data-address exception.
    ReadOnly,
}

/// One register (or a pair holding a 32-bit value, high word first).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Register {
    /// Name for messages.
    pub name: &'static str,
    /// Address of the (first) register.
    pub address: u16,
    /// 1, or 2 for a 32-bit value.
    pub words: u8,
    /// Read only or read/write.
    pub access: Access,
    /// Smallest value accepted on write.
    pub min: u32,
    /// Largest value accepted on write.
    pub max: u32,
    /// Value at power-up.
    pub default: u32,
}

impl Register {
    const fn rw(name: &'static str, address: u16, words: u8, min: u32, max: u32, default: u32) -> Self {
        Self {
            name,
            address,
            words,
            access: Access::ReadWrite,
            min,
            max,
            default,
        }
    }

    const fn ro(name: &'static str, address: u16, words: u8, max: u32) -> Self {
        Self {
            name,
            address,
            words,
            access: Access::ReadOnly,
            min: 0,
            max,
            default: 0,
        }
    }

    /// True when `address` is one of this register's words.
    pub fn covers(&self, address: u16) -> bool {
        address >= self.address && u32::from(address) < u32::from(self.address) + u32::from(self.words)
    }
}

/// Grip state as the grip state register reports it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum GripState {
    /// 0: fingers moving.
    Moving,
    /// 1: reached the commanded position, nothing held.
    Reached,
    /// 2: stopped on an object before the commanded position: an object is held.
    Caught,
    /// 3: an object was held and is lost.
    Dropped,
}

impl GripState {
    /// The state from its register value, `None` for an unknown value.
    pub fn from_register(v: u16) -> Option<Self> {
        match v {
            0 => Some(Self::Moving),
            1 => Some(Self::Reached),
            2 => Some(Self::Caught),
            3 => Some(Self::Dropped),
            _ => None,
        }
    }

    /// The register value of this state.
    pub fn to_register(self) -> u16 {
        match self {
            Self::Moving => 0,
            Self::Reached => 1,
            Self::Caught => 2,
            Self::Dropped => 3,
        }
    }
}

/// A gripper's link settings and registers, one field per role.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct RegisterMap {
    /// Name of the unit the map is for.
    pub unit: &'static str,
    /// Modbus slave address.
    pub slave: u8,
    /// Baud rate (8 data bits, no parity, 1 stop bit).
    pub baud: u32,
    /// Position units at fully closed (0 is fully open).
    pub closed_units: u32,
    /// Write 1: initialise (the fingers home to open); reads 1 once done.
    pub init: Register,
    /// Target position, 0 (open) to `closed_units`, 32-bit.
    pub target_position: Register,
    /// Speed, percent.
    pub speed: Register,
    /// Force (torque) limit, 0 to 40.
    pub force: Register,
    /// Acceleration.
    pub accel: Register,
    /// Deceleration.
    pub decel: Register,
    /// Write 1: start the motion to the target position.
    pub trigger: Register,
    /// Position feedback, 16-bit.
    pub position_feedback: Register,
    /// Grip state ([`GripState`]).
    pub grip_state: Register,
    /// Position feedback, 32-bit.
    pub position_feedback_32: Register,
}

/// The CTEK map of docs/cell-facts.md (see the module doc for what is assumed).
pub const CTEK_MAP: RegisterMap = RegisterMap {
    unit: "CTEK CTP2F50 (CTEK 90 mm model's map)",
    slave: 0x01,
    baud: 115_200,
    closed_units: 9000,
    //                           name                 address  words  min  max    default
    init: Register::rw("init", 0x0100, 1, 0, 1, 0),
    target_position: Register::rw("target position", 0x0102, 2, 0, 9000, 0),
    speed: Register::rw("speed", 0x0104, 1, 1, 100, 50),
    force: Register::rw("force", 0x0105, 1, 0, 40, 20),
    accel: Register::rw("acceleration", 0x0106, 1, 1, 10_000, 2000),
    decel: Register::rw("deceleration", 0x0107, 1, 1, 10_000, 2000),
    trigger: Register::rw("trigger motion", 0x0108, 1, 0, 1, 0),
    position_feedback: Register::ro("position feedback", 0x060A, 1, 9000),
    grip_state: Register::ro("grip state", 0x060C, 1, 3),
    position_feedback_32: Register::ro("position feedback (32-bit)", 0x060D, 2, 9000),
};

impl RegisterMap {
    /// Every register of the map.
    pub fn all(&self) -> [&Register; 10] {
        [
            &self.init,
            &self.target_position,
            &self.speed,
            &self.force,
            &self.accel,
            &self.decel,
            &self.trigger,
            &self.position_feedback,
            &self.grip_state,
            &self.position_feedback_32,
        ]
    }

    /// The register one of whose words is `address`.
    pub fn find(&self, address: u16) -> Option<&Register> {
        self.all().into_iter().find(|r| r.covers(address))
    }
}

/// A finger opening refused before it is sent.
#[derive(Clone, Copy, Debug, PartialEq, thiserror::Error)]
#[error("opening {opening_m} m is outside [0, {max_opening_m}] m")]
pub struct OpeningError {
    /// The opening asked for.
    pub opening_m: f32,
    /// The gripper's largest opening.
    pub max_opening_m: f32,
}

/// Finger opening (gap between the inner faces) <-> position units:
/// `units = closed_units * (1 - opening / max_opening)`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct OpeningScale {
    /// Gap at position 0, metres (`PAPER_CELL.gripper.max_opening_m`).
    pub max_opening_m: f32,
    /// Position units at gap 0.
    pub closed_units: u32,
}

impl OpeningScale {
    /// The scale of `map` for a gripper whose largest gap is `max_opening_m`.
    pub fn new(map: &RegisterMap, max_opening_m: f32) -> Self {
        Self {
            max_opening_m,
            closed_units: map.closed_units,
        }
    }

    /// Position units for a gap of `opening_m`, rounded to the nearest unit;
    /// refuses a gap outside `[0, max_opening_m]` or not finite.
    pub fn units(&self, opening_m: f32) -> Result<u32, OpeningError> {
        if !(0.0..=self.max_opening_m).contains(&opening_m) {
            return Err(OpeningError {
                opening_m,
                max_opening_m: self.max_opening_m,
            });
        }
        let closed = self.closed_units as f32;
        // in [0, closed] by the check above
        Ok((closed * (1.0 - opening_m / self.max_opening_m)).round() as u32)
    }

    /// Gap in metres at `units` (clamped to the stroke).
    pub fn opening_m(&self, units: u32) -> f32 {
        let u = units.min(self.closed_units) as f32;
        self.max_opening_m * (1.0 - u / self.closed_units as f32)
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]

    use super::*;

    #[test]
    fn no_two_registers_share_an_address() {
        let all = CTEK_MAP.all();
        for (i, a) in all.iter().enumerate() {
            for b in &all[i + 1..] {
                let overlap = (0..u16::from(a.words)).any(|w| b.covers(a.address + w));
                assert!(!overlap, "{} and {} overlap", a.name, b.name);
            }
            assert!(a.default >= a.min && a.default <= a.max, "{}", a.name);
        }
    }

    #[test]
    fn map_matches_cell_facts() {
        assert_eq!(CTEK_MAP.target_position.address, 0x0102);
        assert_eq!(CTEK_MAP.target_position.words, 2);
        assert_eq!(CTEK_MAP.trigger.address, 0x0108);
        assert_eq!(CTEK_MAP.position_feedback_32.address, 0x060D);
        assert_eq!(CTEK_MAP.find(0x0103).map(|r| r.name), Some("target position"));
        assert_eq!(CTEK_MAP.find(0x060B), None);
    }

    #[test]
    fn opening_scale_maps_open_to_zero_and_closed_to_9000() {
        let s = OpeningScale::new(&CTEK_MAP, twinarm_shared::PAPER_CELL.gripper.max_opening_m);
        assert_eq!(s.units(0.05).unwrap(), 0);
        assert_eq!(s.units(0.0).unwrap(), 9000);
        assert_eq!(s.units(0.025).unwrap(), 4500);
        assert!((s.opening_m(4500) - 0.025).abs() < 1e-6);
        assert_eq!(s.opening_m(20_000), 0.0);
        for bad in [-0.001, 0.0501, f32::NAN, f32::INFINITY] {
            assert!(s.units(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn grip_state_codes_round_trip() {
        for v in 0..4 {
            assert_eq!(GripState::from_register(v).map(GripState::to_register), Some(v));
        }
        assert_eq!(GripState::from_register(4), None);
    }
}
