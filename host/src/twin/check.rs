//! One configuration: is anything in collision, which pair, and how much
//! clearance is left.
//!
//! Clearance of a pair = distance between the bare shapes (0 when they touch
//! or overlap) minus the pair's margin (the moving body's margin; 0 for the
//! held cube against the table; the larger of the two margins for a pair of
//! moving bodies). A pair collides when its clearance is <= 0: it touches,
//! overlaps, or comes within its margin.

use super::bodies::{BodySet, MAX_BODIES, MovingBody, Posed};
use super::body::Body;
use super::digital_twin::Twin;
use super::distance::{aabb_gap, aabb_gap_sq, exact, lower_bound, table_distance, touches_table};
use super::error::TwinError;
use super::self_collision;
use super::state::TwinState;
use super::world::Block;

/// The answer to one configuration query.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct Check {
    /// The colliding pair (moving body, static body; for self-collision, the
    /// body farther along the chain first), if any pair's clearance is <= 0;
    /// the one with the least clearance (from [`Twin::collides`]: the first
    /// one found).
    pub collision: Option<(Body, Body)>,
    /// The least clearance over all counted pairs, metres; <= 0 in collision.
    /// From [`Twin::check_within`] with a cutoff, the cutoff itself when every
    /// pair has at least that much.
    pub clearance_m: f32,
    /// The pair with that clearance (`None` when every pair is beyond the cutoff).
    pub closest: Option<(Body, Body)>,
}

impl Check {
    /// True when a pair collides.
    pub fn is_collision(&self) -> bool {
        self.collision.is_some()
    }
}

/// A pair waiting for its exact distance.
#[derive(Clone, Copy, Debug)]
struct Candidate {
    /// Lower bound on its clearance.
    lb: f32,
    /// Index into the body set.
    body: u8,
    /// Index into the blocks.
    block: u8,
}

impl Candidate {
    const NONE: Self = Self {
        lb: 0.0,
        body: 0,
        block: 0,
    };
}

/// Candidate slots; pairs beyond them are measured at once (correct, slower).
const CANDIDATES: usize = 48;

/// Is `o` left out for `b`?
pub(crate) fn ignores(b: &MovingBody, o: &Block) -> bool {
    matches!((b.ignores_cube, o.body), (Some(id), Body::Cube(c)) if id == c)
}

impl Twin {
    /// Every counted pair of `state`: the least clearance, the pair that has
    /// it, and whether it collides. Pairs counted: every link from `Link_2`
    /// on, the palm, the fingers and the held cube against the table; every
    /// link, the palm, the fingers and the held cube against every obstacle
    /// and every cube. Left out: `Link_0` and `Link_1` against the table
    /// (bolted to it); the fingers against the cube they are at
    /// ([`crate::twin::Grasp::AtCube`]); anything against the held cube's
    /// empty place; the held cube against the table while it rests. The
    /// robot against itself: links that are not neighbours in the chain, and
    /// the gripper and the held cube against `Link_0` ..= `Link_4` (see
    /// `twin::self_collision`).
    pub fn check(&self, state: &TwinState) -> Result<Check, TwinError> {
        self.check_within(state, f32::INFINITY)
    }

    /// As [`Twin::check`], but exact distances are computed only for pairs
    /// that may have less than `cutoff_m` of clearance; when every pair has
    /// more, `clearance_m` is `cutoff_m` and `closest` is `None`. A small
    /// cutoff makes the yes/no answer cheap.
    pub fn check_within(&self, state: &TwinState, cutoff_m: f32) -> Result<Check, TwinError> {
        if cutoff_m.is_nan() {
            return Err(TwinError::CutoffNotANumber);
        }
        self.validate_state(state)?;
        let set = self.bodies(state);
        let mut posed = [Posed::NONE; MAX_BODIES];
        self.pose_all(&set, state, &mut posed);
        let (clearance_m, closest) = self.least_clearance(&set, &posed, cutoff_m, false);
        Ok(Check {
            collision: closest.filter(|_| clearance_m <= 0.0),
            clearance_m,
            closest,
        })
    }

    /// The first colliding pair found in `state`, if any: a body touching the
    /// table or two of the robot's bodies overlapping (found without a
    /// distance), else the first pair measured within its margin; no exact
    /// distance is computed for pairs whose bounding volumes are clear.
    pub fn collides(&self, state: &TwinState) -> Result<Option<(Body, Body)>, TwinError> {
        self.validate_state(state)?;
        let set = self.bodies(state);
        let mut posed = [Posed::NONE; MAX_BODIES];
        self.pose_all(&set, state, &mut posed);
        // any pair at or below 0 is below the smallest positive cutoff
        let (clearance, pair) = self.least_clearance(&set, &posed, f32::MIN_POSITIVE, true);
        Ok(pair.filter(|_| clearance <= 0.0))
    }

    fn pose_all(&self, set: &BodySet, state: &TwinState, posed: &mut [Posed; MAX_BODIES]) {
        let links = self.chain.link_frames(&state.joints);
        for (p, b) in posed.iter_mut().zip(set.as_slice()) {
            *p = self.pose(b, &links);
        }
    }

    /// The least clearance below `cutoff` and its pair; with `first_hit`,
    /// returns at the first pair at or below 0. Stops as soon as the best
    /// clearance is at the least any pair can have (minus the largest
    /// margin: distances are never below 0), which no pair left can beat;
    /// of pairs with the same clearance the first one measured is kept, so
    /// the answer does not depend on the stop.
    pub(crate) fn least_clearance(
        &self,
        set: &BodySet,
        posed: &[Posed],
        cutoff: f32,
        first_hit: bool,
    ) -> (f32, Option<(Body, Body)>) {
        let env = &self.env;
        let mut best = cutoff;
        let mut pair = None;
        let floor = self_collision::clearance_floor(set);
        if best <= floor {
            return (best, pair);
        }
        let pairs = self.self_pairs(set);
        // overlaps first, found without a distance: a pair that overlaps
        // with the largest margin is at the floor, which no pair can beat
        // (with `first_hit`, any overlapping pair collides); the table's
        // before the robot's own, each in measuring order, so the pair is
        // the one the measuring below would stop at
        if let Some(hit) = self
            .first_table_contact(set, posed, best, floor, first_hit)
            .or_else(|| self_collision::first_overlap(set, &pairs, posed, best, floor, first_hit))
        {
            return hit;
        }
        // the table: exact in closed form, and often the closest
        for (b, p) in set.as_slice().iter().zip(posed) {
            if let Some(m) = b.table_margin_m {
                let c = table_distance(p, &env.table) - m;
                if c < best {
                    best = c;
                    pair = Some((b.body, Body::Table));
                    if (first_hit && c <= 0.0) || best <= floor {
                        return (best, pair);
                    }
                }
            }
        }
        // the robot against itself: bounding volumes rule out most pairs
        let (c, self_pair) = self_collision::least_clearance(set, &pairs, posed, best, floor, first_hit);
        if c < best {
            best = c;
            pair = self_pair;
            if (first_hit && c <= 0.0) || best <= floor {
                return (best, pair);
            }
        }
        if env.blocks.is_empty() {
            return (best, pair);
        }
        // the blocks: cheap bounds for every pair first, then exact distances
        // in order of the bounds, until the next bound cannot beat the best
        let mut cands = [Candidate::NONE; CANDIDATES];
        let mut n = 0;
        for (i, (b, p)) in set.as_slice().iter().zip(posed).enumerate() {
            let m = b.margin_m;
            if aabb_gap(&p.aabb_min, &p.aabb_max, &env.blocks_min, &env.blocks_max) - m >= best {
                continue;
            }
            for (k, o) in env.blocks.iter().enumerate() {
                // the bounding boxes' gap, squared, rules most pairs out
                let limit = best + m;
                if limit > 0.0 && aabb_gap_sq(&p.aabb_min, &p.aabb_max, &o.aabb_min, &o.aabb_max) >= limit * limit {
                    continue;
                }
                if ignores(b, o) {
                    continue;
                }
                let lb = lower_bound(p, o) - m;
                if lb >= best {
                    continue;
                }
                if first_hit && lb > 0.0 {
                    continue;
                }
                if let Some(c) = cands.get_mut(n) {
                    *c = Candidate {
                        lb,
                        body: i as u8,
                        block: k as u8,
                    };
                    n += 1;
                } else {
                    // more candidates than slots: measure this one now
                    let c = exact(p, o) - m;
                    if c < best {
                        best = c;
                        pair = Some((b.body, o.body));
                    }
                }
            }
        }
        let cands = &mut cands[..n];
        let mut left = cands.len();
        while left > 0 && best > floor {
            // the candidate with the least bound; drop those that cannot win
            let mut k_min = 0;
            for k in 1..left {
                if cands[k].lb < cands[k_min].lb {
                    k_min = k;
                }
            }
            let c = cands[k_min];
            if c.lb >= best {
                break;
            }
            left -= 1;
            cands.swap(k_min, left);
            let b = &set.as_slice()[usize::from(c.body)];
            let o = &env.blocks[usize::from(c.block)];
            let d = exact(&posed[usize::from(c.body)], o) - b.margin_m;
            if d < best {
                best = d;
                pair = Some((b.body, o.body));
                if first_hit && d <= 0.0 {
                    return (best, pair);
                }
            }
        }
        (best, pair)
    }

    /// The first body of `set` in order that touches the table and whose
    /// clearance there (minus its table margin) is at `floor` and below
    /// `best` (with `first_hit`: whose margin is any), with that clearance.
    fn first_table_contact(
        &self,
        set: &BodySet,
        posed: &[Posed],
        best: f32,
        floor: f32,
        first_hit: bool,
    ) -> Option<(f32, Option<(Body, Body)>)> {
        let table = &self.env.table;
        for (b, p) in set.as_slice().iter().zip(posed) {
            let Some(m) = b.table_margin_m else {
                continue;
            };
            // a touching body's distance is 0, its clearance minus its margin
            let c = -m;
            if c < best && (first_hit || c <= floor) && touches_table(p, table) {
                return Some((c, Some((b.body, Body::Table))));
            }
        }
        None
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used)]

    use proptest::prelude::*;
    use twinarm_shared::{JAKA_ZU3, JOINT_COUNT, JointVector, PAPER_CELL};

    use super::*;
    use crate::sampling::SplitMix64;
    use crate::twin::distance::exact_reference;
    use crate::twin::state::Grasp;
    use crate::twin::{TwinConfig, self_collision};

    /// Every counted pair of `state` with its clearance, the straightforward
    /// way: the table, the self-collision pairs, then every body against
    /// every block, each measured without bounds, overlap shortcut or stop.
    fn every_pair(t: &Twin, state: &TwinState) -> Vec<(f32, (Body, Body))> {
        let set = t.bodies(state);
        let frames = t.chain.forward(&state.joints);
        let posed: Vec<Posed> = set.as_slice().iter().map(|b| t.pose(b, &frames.joints)).collect();
        let table = &t.env.table;
        let mut out = Vec::new();
        for (b, p) in set.as_slice().iter().zip(&posed) {
            if let Some(m) = b.table_margin_m {
                let over = p.aabb_min.x >= table.aabb_min.x
                    && p.aabb_max.x <= table.aabb_max.x
                    && p.aabb_min.y >= table.aabb_min.y
                    && p.aabb_max.y <= table.aabb_max.y;
                let d = if over {
                    (p.aabb_min.z - table.aabb_max.z).max(0.0)
                } else {
                    exact_reference(p, table)
                };
                out.push((d - m, (b.body, Body::Table)));
            }
        }
        let bodies = set.as_slice();
        for (i, j) in self_collision::pairs(&set) {
            let d = self_collision::distance_reference(&posed[i], &posed[j]);
            let c = d - self_collision::pair_margin(&bodies[i], &bodies[j]);
            out.push((c, self_collision::ordered(bodies[i].body, bodies[j].body)));
        }
        for (b, p) in bodies.iter().zip(&posed) {
            for o in &t.env.blocks {
                if !ignores(b, o) {
                    out.push((exact_reference(p, o) - b.margin_m, (b.body, o.body)));
                }
            }
        }
        // the self pairs alone, by their own reference, agree with the above
        let (c, _) = self_collision::least_clearance_reference(&set, &posed, f32::INFINITY);
        let least_self = out
            .iter()
            .filter(|(_, (a, b))| a.is_moving() && b.is_moving())
            .map(|(c, _)| *c)
            .fold(f32::INFINITY, f32::min);
        assert_eq!(c, least_self);
        out
    }

    /// The clearance the reference gives `pair`.
    fn clearance_of(all: &[(f32, (Body, Body))], pair: (Body, Body)) -> f32 {
        all.iter()
            .find(|(_, p)| *p == pair)
            .map(|(c, _)| *c)
            .expect("a counted pair")
    }

    /// A random state: joints uniform within the limits (most collide), a
    /// random opening, free, at a cube or holding one (its centre at the TCP,
    /// turned about the TCP's z axis).
    fn random_state(t: &Twin, r: &mut SplitMix64) -> TwinState {
        let mut q = [0.0_f32; JOINT_COUNT];
        for (v, j) in q.iter_mut().zip(JAKA_ZU3.joints.iter()) {
            *v = r.uniform(f64::from(j.lower_rad), f64::from(j.upper_rad)) as f32;
        }
        let opening = r.uniform(0.0, f64::from(PAPER_CELL.gripper.max_opening_m)) as f32;
        let state = TwinState::new(JointVector::from_rad(q), opening);
        let cubes = &t.scene().cubes;
        if cubes.is_empty() {
            return state;
        }
        let id = cubes[(r.next_u64() % cubes.len() as u64) as usize].id;
        match r.next_u64() % 3 {
            0 => state,
            1 => state.with_grasp(Grasp::AtCube(id)),
            _ => {
                let yaw = r.uniform(-3.2, 3.2) as f32;
                let held = crate::twin::HeldCube {
                    id,
                    tcp_to_cube: twinarm_rt_core::Iso {
                        r: *nalgebra::Rotation3::from_axis_angle(&nalgebra::Vector3::z_axis(), yaw).matrix(),
                        t: nalgebra::Vector3::zeros(),
                    },
                    resting: r.next_u64().is_multiple_of(4),
                };
                state.with_grasp(Grasp::Holding(held))
            }
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(64))]

        /// `check`, `check_within` and `collides`, with their bounds, overlap
        /// shortcut and early stops, give what measuring every pair gives: the
        /// same least clearance, a pair that has it (the same pair when no
        /// other comes within 1e-6 of it), the same verdict.
        #[test]
        fn the_fast_queries_agree_with_measuring_every_pair(group in 1u64..=10, seed in any::<u64>()) {
            let scene = crate::scene_gen::standard_group(&PAPER_CELL, group).unwrap();
            let t = Twin::new(&JAKA_ZU3, &PAPER_CELL, &scene, TwinConfig::default()).unwrap();
            let mut r = SplitMix64::new(seed);
            for _ in 0..16 {
                let state = random_state(&t, &mut r);
                let all = every_pair(&t, &state);
                let (least, first) = all.iter().fold((f32::INFINITY, None), |(c0, p0), &(c, p)| {
                    if c < c0 { (c, Some(p)) } else { (c0, p0) }
                });
                let near = all.iter().filter(|(c, _)| (c - least).abs() <= 1e-6).count();
                let check = t.check(&state).unwrap();
                prop_assert!((check.clearance_m - least).abs() <= 1e-6, "{} vs {}", check.clearance_m, least);
                let closest = check.closest.expect("a closest pair");
                prop_assert!((clearance_of(&all, closest) - least).abs() <= 1e-6, "{:?} vs {:?}", closest, first);
                if near == 1 {
                    prop_assert_eq!(Some(closest), first);
                }
                let hit = t.collides(&state).unwrap();
                if least.abs() > 1e-6 {
                    prop_assert_eq!(check.collision.is_some(), least <= 0.0);
                    prop_assert_eq!(hit.is_some(), least <= 0.0);
                }
                if let Some(p) = hit {
                    prop_assert!(clearance_of(&all, p) <= 1e-6);
                }
                let cutoff = r.uniform(-0.01, 0.1) as f32;
                let within = t.check_within(&state, cutoff).unwrap();
                if least < cutoff - 1e-6 {
                    prop_assert!((within.clearance_m - least).abs() <= 1e-6);
                    let p = within.closest.expect("a pair below the cutoff");
                    prop_assert!((clearance_of(&all, p) - least).abs() <= 1e-6);
                } else if least > cutoff + 1e-6 {
                    prop_assert_eq!(within.clearance_m, cutoff);
                    prop_assert_eq!(within.closest, None);
                }
            }
        }
    }
}
