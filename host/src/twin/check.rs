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
use super::distance::{aabb_gap, aabb_gap_sq, exact, lower_bound, table_distance};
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

    /// The first colliding pair found in `state`, if any: no exact distance
    /// is computed for pairs whose bounding volumes are clear.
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
        let frames = self.chain.forward(&state.joints);
        for (p, b) in posed.iter_mut().zip(set.as_slice()) {
            *p = self.pose(b, &frames);
        }
    }

    /// The least clearance below `cutoff` and its pair; with `first_hit`,
    /// returns at the first pair at or below 0.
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
        // the table first: exact in closed form, and often the closest
        for (b, p) in set.as_slice().iter().zip(posed) {
            if let Some(m) = b.table_margin_m {
                let c = table_distance(p, &env.table) - m;
                if c < best {
                    best = c;
                    pair = Some((b.body, Body::Table));
                    if first_hit && c <= 0.0 {
                        return (best, pair);
                    }
                }
            }
        }
        // the robot against itself: bounding volumes rule out most pairs
        let (c, self_pair) = self_collision::least_clearance(set, posed, best, first_hit);
        if c < best {
            best = c;
            pair = self_pair;
            if first_hit && c <= 0.0 {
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
        while left > 0 {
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
}
