//! The emulated gripper behind `twinarm sim-gripper`: the register map's
//! semantics, finger motion and grip detection. Pure: time advances only by
//! [`SimGripperModel::advance`].
//!
//! Motion: the fingers move at constant speed, a full stroke taking
//! [`FULL_STROKE_S`] at speed 100 % (proportionally longer at lower speed);
//! acceleration is not modelled. Grip: with a cube of known width between the
//! fingers, closing stops where the gap equals the width and the state reads
//! caught; removing the cube while caught reads dropped. Writes are checked
//! against the table (read-only, range, a 32-bit register written whole) and
//! refused with the Modbus exception a device would send; motion before init
//! is a server device failure.
//!
//! With a contact rule ([`SimGripperModel::use_contact`]) the model asks the
//! world, not a fixed width: every finger motion queues a [`ContactQuery`]
//! ([`SimGripperModel::take_contact_query`]); a close then holds the fingers
//! where they are until its answer comes ([`SimGripperModel::answer_closing`]).
//! The model never calls the world itself, so a real-time thread serving it
//! can hand the queries to a normal thread ([`super::emulator`]) and a
//! normal one can answer at once ([`SimGripperModel::settle_with`]).

use heapless::Deque;

use super::contact::FingerContact;
use super::frame::{ExceptionCode, Words};
use super::registers::{Access, GripState, OpeningScale, Register, RegisterMap};

/// Full stroke (open to closed) at speed 100 %, seconds.
pub const FULL_STROKE_S: f32 = 0.5;

/// The emulated gripper's state.
#[derive(Clone, Debug)]
pub struct SimGripperModel {
    map: RegisterMap,
    scale: OpeningScale,
    /// Values of the read/write registers, in `map.all()` order.
    values: [u32; 10],
    initialized: bool,
    position_units: f32,
    goal_units: Option<f32>,
    state: GripState,
    cube_width_m: Option<f32>,
    /// True: the world decides what is between the fingers at every close
    /// (through [`ContactQuery`]s), not `cube_width_m`.
    contact: bool,
    /// Queries not yet taken, oldest first.
    queries: Deque<ContactQuery, MAX_QUERIES>,
    /// The close whose answer the fingers wait for.
    awaiting: Option<u32>,
    /// The last close's number.
    closes: u32,
}

/// Queries that may wait untaken: a write starts at most two motions (init
/// and trigger) and a server takes them after every write.
const MAX_QUERIES: usize = 4;

/// What the model asks the world at a finger motion.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ContactQuery {
    /// Close number `close` starts from a gap of `opening_m`: answer with
    /// [`SimGripperModel::answer_closing`].
    Closing {
        /// The close's number (an answer to an older close is ignored).
        close: u32,
        /// The gap the fingers start from, metres.
        opening_m: f32,
    },
    /// The fingers start opening: whatever they held is let go.
    Opening,
}

impl ContactQuery {
    /// Asks `contact`: the answer to a close (`Some(width)`), `None` for an opening.
    pub fn ask(self, contact: &dyn FingerContact) -> Option<(u32, Option<f32>)> {
        match self {
            Self::Closing { close, opening_m } => Some((close, contact.closing(opening_m))),
            Self::Opening => {
                contact.opening();
                None
            }
        }
    }
}

impl SimGripperModel {
    /// A gripper with `map`, largest gap `max_opening_m`, not initialised,
    /// fingers fully open.
    pub fn new(map: RegisterMap, max_opening_m: f32) -> Self {
        let values = map.all().map(|r| r.default);
        Self {
            map,
            scale: OpeningScale::new(&map, max_opening_m),
            values,
            initialized: false,
            position_units: 0.0,
            goal_units: None,
            state: GripState::Reached,
            cube_width_m: None,
            contact: false,
            queries: Deque::new(),
            awaiting: None,
            closes: 0,
        }
    }

    /// From now on the world says at every close what lies between the
    /// fingers (in place of [`Self::set_cube_width_m`]) and hears of every
    /// opening, through [`ContactQuery`]s.
    pub fn use_contact(&mut self) {
        self.contact = true;
    }

    /// The oldest query not yet taken.
    pub fn take_contact_query(&mut self) -> Option<ContactQuery> {
        self.queries.pop_front()
    }

    /// Close number `close` stops on an object `width_m` wide (`None`:
    /// nothing lies between the fingers); the fingers move on.
    pub fn answer_closing(&mut self, close: u32, width_m: Option<f32>) {
        if self.awaiting == Some(close) {
            self.awaiting = None;
            self.cube_width_m = width_m;
        }
    }

    /// Answers every waiting query from `contact`, now.
    pub fn settle_with(&mut self, contact: &dyn FingerContact) {
        while let Some(q) = self.take_contact_query() {
            if let Some((close, width_m)) = q.ask(contact) {
                self.answer_closing(close, width_m);
            }
        }
    }

    /// True while a close waits for the world's answer.
    pub fn awaiting_contact(&self) -> bool {
        self.awaiting.is_some()
    }

    /// Puts a cube of `width_m` between the fingers (`None`: takes it away).
    pub fn set_cube_width_m(&mut self, width_m: Option<f32>) {
        self.cube_width_m = width_m;
        if width_m.is_none() && self.state == GripState::Caught {
            self.state = GripState::Dropped;
        }
    }

    /// Gap between the fingers, metres.
    pub fn opening_m(&self) -> f32 {
        self.scale.opening_m(self.position_units.round() as u32)
    }

    /// The grip state.
    pub fn state(&self) -> GripState {
        self.state
    }

    /// True once initialised.
    pub fn initialized(&self) -> bool {
        self.initialized
    }

    fn index(&self, reg: &Register) -> usize {
        self.map
            .all()
            .iter()
            .position(|r| r.address == reg.address)
            .unwrap_or(0)
    }

    fn value(&self, reg: &Register) -> u32 {
        let m = &self.map;
        let pos = self.position_units.round().clamp(0.0, m.closed_units as f32) as u32;
        if reg.address == m.init.address {
            u32::from(self.initialized)
        } else if reg.address == m.position_feedback.address || reg.address == m.position_feedback_32.address {
            pos
        } else if reg.address == m.grip_state.address {
            u32::from(self.state.to_register())
        } else if reg.address == m.trigger.address {
            0
        } else {
            self.values[self.index(reg)]
        }
    }

    /// Function 0x03: `count` registers from `address`.
    pub fn read(&self, address: u16, count: u16) -> Result<Words, ExceptionCode> {
        let mut out = Words::new();
        for i in 0..count {
            let a = address.checked_add(i).ok_or(ExceptionCode::IllegalDataAddress)?;
            let reg = self.map.find(a).ok_or(ExceptionCode::IllegalDataAddress)?;
            let v = self.value(reg);
            let word = if reg.words == 2 && a == reg.address {
                (v >> 16) as u16
            } else {
                (v & 0xFFFF) as u16
            };
            out.push(word).map_err(|_| ExceptionCode::IllegalDataAddress)?;
        }
        Ok(out)
    }

    /// Functions 0x06 / 0x10: `values` to consecutive registers from
    /// `address`; checked whole before any is applied.
    pub fn write(&mut self, address: u16, values: &[u16]) -> Result<(), ExceptionCode> {
        // at most one write per register of the map
        let mut writes: heapless::Vec<(Register, u32), 16> = heapless::Vec::new();
        let mut i = 0usize;
        while i < values.len() {
            let a = u16::try_from(i)
                .ok()
                .and_then(|i| address.checked_add(i))
                .ok_or(ExceptionCode::IllegalDataAddress)?;
            let reg = *self.map.find(a).ok_or(ExceptionCode::IllegalDataAddress)?;
            if reg.access == Access::ReadOnly || a != reg.address {
                return Err(ExceptionCode::IllegalDataAddress);
            }
            let v = if reg.words == 2 {
                let lo = *values.get(i + 1).ok_or(ExceptionCode::IllegalDataAddress)?;
                (u32::from(values[i]) << 16) | u32::from(lo)
            } else {
                u32::from(values[i])
            };
            if v < reg.min || v > reg.max {
                return Err(ExceptionCode::IllegalDataValue);
            }
            writes.push((reg, v)).map_err(|_| ExceptionCode::IllegalDataAddress)?;
            i += usize::from(reg.words);
        }
        let m = self.map;
        if writes.iter().any(|(r, v)| r.address == m.trigger.address && *v == 1) && !self.initialized {
            return Err(ExceptionCode::ServerDeviceFailure);
        }
        for (reg, v) in writes {
            let idx = self.index(&reg);
            self.values[idx] = v;
            if reg.address == m.init.address && v == 1 {
                self.initialized = true;
                self.start_motion(0.0);
            } else if reg.address == m.trigger.address && v == 1 {
                let goal = self.values[self.index(&m.target_position)] as f32;
                self.start_motion(goal);
            }
        }
        Ok(())
    }

    fn start_motion(&mut self, goal_units: f32) {
        if self.contact {
            let query = if goal_units > self.position_units {
                self.closes = self.closes.wrapping_add(1);
                self.awaiting = Some(self.closes);
                self.cube_width_m = None;
                Some(ContactQuery::Closing {
                    close: self.closes,
                    opening_m: self.opening_m(),
                })
            } else if goal_units < self.position_units || self.state == GripState::Caught {
                self.awaiting = None;
                self.cube_width_m = None;
                Some(ContactQuery::Opening)
            } else {
                None
            };
            if let Some(q) = query {
                if self.queries.is_full() {
                    // never with a server that takes them after every write
                    let _ = self.queries.pop_front();
                }
                let _ = self.queries.push_back(q);
            }
        }
        self.goal_units = Some(goal_units);
        self.state = GripState::Moving;
    }

    /// Gap of the cube in position units, if one is between the fingers.
    fn contact_units(&self) -> Option<f32> {
        let w = self.cube_width_m?.clamp(0.0, self.scale.max_opening_m);
        self.scale.units(w).ok().map(|u| u as f32)
    }

    /// Advances time by `dt_s` seconds.
    pub fn advance(&mut self, dt_s: f32) {
        let Some(goal) = self.goal_units else {
            return;
        };
        if self.awaiting.is_some() {
            // the world has not said yet what lies between the fingers
            return;
        }
        let speed_pct = self.values[self.index(&self.map.speed)].max(1) as f32;
        let rate = self.map.closed_units as f32 / FULL_STROKE_S * speed_pct / 100.0;
        let step = rate * dt_s.max(0.0);
        let closing = goal > self.position_units;
        let next = if closing {
            (self.position_units + step).min(goal)
        } else {
            (self.position_units - step).max(goal)
        };
        if closing
            && let Some(contact) = self.contact_units()
            && next >= contact
            && goal > contact
        {
            self.position_units = contact.max(self.position_units);
            self.goal_units = None;
            self.state = GripState::Caught;
            return;
        }
        self.position_units = next;
        if next == goal {
            self.goal_units = None;
            self.state = GripState::Reached;
        }
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]

    use super::*;
    use crate::gripper::registers::CTEK_MAP;

    fn inited() -> SimGripperModel {
        let mut g = SimGripperModel::new(CTEK_MAP, 0.05);
        g.write(0x0100, &[1]).unwrap();
        g.advance(1.0);
        g
    }

    fn close(g: &mut SimGripperModel) {
        g.write(0x0102, &[0, 9000]).unwrap();
        g.write(0x0108, &[1]).unwrap();
    }

    #[test]
    fn motion_before_init_is_a_device_failure() {
        let mut g = SimGripperModel::new(CTEK_MAP, 0.05);
        assert_eq!(g.write(0x0108, &[1]), Err(ExceptionCode::ServerDeviceFailure));
        assert_eq!(g.read(0x0100, 1).unwrap(), [0]);
    }

    #[test]
    fn closing_on_nothing_reaches_closed() {
        let mut g = inited();
        close(&mut g);
        assert_eq!(g.state(), GripState::Moving);
        g.advance(FULL_STROKE_S / 4.0);
        assert_eq!(g.state(), GripState::Moving);
        g.advance(10.0);
        assert_eq!(g.state(), GripState::Reached);
        assert_eq!(g.read(0x060A, 1).unwrap(), [9000]);
        assert_eq!(g.read(0x060D, 2).unwrap(), [0, 9000]);
        assert_eq!(g.opening_m(), 0.0);
    }

    #[test]
    fn closing_on_a_cube_stops_at_its_width_and_reports_caught() {
        let mut g = inited();
        g.set_cube_width_m(Some(0.03));
        close(&mut g);
        g.advance(10.0);
        assert_eq!(g.state(), GripState::Caught);
        assert!((g.opening_m() - 0.03).abs() < 1e-4);
        assert_eq!(g.read(0x060C, 1).unwrap(), [2]);
        g.set_cube_width_m(None);
        assert_eq!(g.state(), GripState::Dropped);
    }

    #[derive(Debug)]
    struct Fixed(Option<f32>);

    impl FingerContact for Fixed {
        fn closing(&self, _opening_m: f32) -> Option<f32> {
            self.0
        }
        fn opening(&self) {}
    }

    #[test]
    fn with_a_contact_rule_a_close_waits_for_the_world_and_takes_its_width() {
        let mut g = inited();
        g.use_contact();
        // init opened the fingers before the rule was set: nothing queued
        assert_eq!(g.take_contact_query(), None);
        close(&mut g);
        let Some(ContactQuery::Closing { close: n, opening_m }) = g.take_contact_query() else {
            panic!("a close asks the world");
        };
        assert!((opening_m - 0.05).abs() < 1e-4);
        // unanswered, the fingers hold still however long
        g.advance(10.0);
        assert!(g.awaiting_contact());
        assert_eq!(g.state(), GripState::Moving);
        assert!((g.opening_m() - 0.05).abs() < 1e-4);
        // an answer to another close changes nothing
        g.answer_closing(n.wrapping_add(1), Some(0.01));
        assert!(g.awaiting_contact());
        g.answer_closing(n, Some(0.03));
        g.advance(10.0);
        assert_eq!(g.state(), GripState::Caught);
        assert!((g.opening_m() - 0.03).abs() < 1e-4);
        // opening tells the world and asks nothing back
        g.write(0x0102, &[0, 0]).unwrap();
        g.write(0x0108, &[1]).unwrap();
        assert_eq!(g.take_contact_query(), Some(ContactQuery::Opening));
        assert!(!g.awaiting_contact());
        g.advance(10.0);
        assert_eq!(g.state(), GripState::Reached);
        // settled at once by a rule that sees nothing: the fingers close fully
        close(&mut g);
        g.settle_with(&Fixed(None));
        g.advance(10.0);
        assert_eq!(g.state(), GripState::Reached);
        assert_eq!(g.opening_m(), 0.0);
    }

    #[test]
    fn bad_writes_get_the_device_exceptions_and_change_nothing() {
        let mut g = inited();
        assert_eq!(g.write(0x060A, &[1]), Err(ExceptionCode::IllegalDataAddress));
        assert_eq!(g.write(0x0103, &[1]), Err(ExceptionCode::IllegalDataAddress));
        assert_eq!(g.write(0x0102, &[0]), Err(ExceptionCode::IllegalDataAddress));
        assert_eq!(g.write(0x0104, &[101]), Err(ExceptionCode::IllegalDataValue));
        // speed 50 is valid but the target 9001 is not: neither is applied
        assert_eq!(g.write(0x0102, &[0, 9001, 50]), Err(ExceptionCode::IllegalDataValue));
        assert_eq!(g.read(0x0102, 3).unwrap(), [0, 0, 50]);
        assert_eq!(g.read(0x7000, 1), Err(ExceptionCode::IllegalDataAddress));
        assert_eq!(g.read(0x060A, 3), Err(ExceptionCode::IllegalDataAddress));
    }

    proptest::proptest! {
        #[test]
        fn any_write_sequence_keeps_the_fingers_in_the_stroke(
            ops in proptest::collection::vec((0x00FFu16..0x010A, proptest::collection::vec(0u16..12000, 1..4), 0.0f32..0.3), 1..40),
            cube in proptest::option::of(0.0f32..0.06),
        ) {
            let mut g = SimGripperModel::new(CTEK_MAP, 0.05);
            g.set_cube_width_m(cube);
            let all = |g: &SimGripperModel| -> Vec<Vec<u16>> {
                CTEK_MAP.all().iter().map(|r| g.read(r.address, u16::from(r.words)).unwrap().to_vec()).collect()
            };
            for (address, values, dt) in ops {
                let before = all(&g);
                if g.write(address, &values).is_err() {
                    // a refused write changes no register
                    proptest::prop_assert_eq!(all(&g), before);
                }
                g.advance(dt);
                let pos = g.read(0x060A, 1).unwrap()[0];
                proptest::prop_assert!(pos <= 9000);
                proptest::prop_assert!(GripState::from_register(g.read(0x060C, 1).unwrap()[0]).is_some());
                proptest::prop_assert!((0.0..=0.05).contains(&g.opening_m()));
                if g.state() == GripState::Caught {
                    let w = cube.unwrap_or(0.0).min(0.05);
                    proptest::prop_assert!((g.opening_m() - w).abs() < 1e-4 || g.opening_m() < w);
                }
            }
        }
    }
}
