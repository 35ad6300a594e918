//! Guaranteed collision screening of joint-space motions by conservative
//! advancement from distance bounds; no sample count anywhere.
//!
//! Along the straight line `q(s) = q_from + s (q_to - q_from)`, `s` in 0..=1,
//! a point `p` of a body on link `k` moves at most
//! `V_b = sum_{j <= k} |dq_j| L_jb` per unit of `s`, where
//! `L_jb >= |p - o_j|` whatever the joint angles: the sum of the joint
//! offsets from joint `j` to link `k`, plus the body's farthest point from its
//! link frame origin (a finger also slides by `|d opening| / 2`). A second,
//! usually tighter bound starts from the body's velocity at `s` (the joints'
//! contributions added as vectors, not magnitudes) and grows it by a
//! configuration-free bound `A` on the acceleration: no point travels more
//! than `v t + A t^2 / 2` over a further `t`. So a body whose clearance (to
//! the table and every cube and obstacle it is checked against) is `c` at
//! `s` cannot collide before `s + t`, the larger `t` of the two bounds for a
//! travel of `c`.
//!
//! Every moving body keeps its own horizon, up to which it is proven clear.
//! The motion advances to the nearest horizon; there, the forward kinematics
//! are evaluated once, and every body whose horizon is near (within one more
//! step of the same length) is measured again: the table in closed form, the
//! cubes and obstacles nearest bounding box first, a separating-axis bound
//! standing in for a box pair's exact distance when it is within 70 % of it,
//! and nothing at all for those whose bounding boxes show enough clearance
//! to reach `s = 1`. Each measurement pushes the body's horizon on by the
//! travel its clearance minus `epsilon/2` allows, until every horizon passes
//! `s = 1` (certified: every counted pair keeps at least `epsilon/2` of
//! clearance along the whole motion) or a measured clearance falls below
//! `epsilon` (reported as a collision at that `s`, naming the pair). Each
//! advance is at least `epsilon / (2 V_b)`, so it always ends.
//!
//! The robot's pairs with itself keep horizons of their own. For a body on
//! link `h` against a link `l < h`, only the joints between them move one
//! relative to the other: in link `l`'s frame no point of the body moves
//! faster than `V_lh = sum_{l <= j < h} |dq_j| L_jb` (plus a finger's slide),
//! so a pair with clearance `c` at `s` is clear up to `s + c / V_lh`.

use nalgebra::Vector3;
use twinarm_rt_core::Frames;
use twinarm_shared::{JOINT_COUNT, JointVector};

use super::bodies::{BodySet, MAX_BODIES, MovingBody, Posed, Shape, finger_shape};
use super::body::Body;
use super::check::ignores;
use super::digital_twin::Twin;
use super::distance::{aabb_gap_sq, exact, lower_bound, table_distance, table_lower_bound, tight_lower_bound};
use super::error::TwinError;
use super::self_collision;
use super::state::{Grasp, TwinState};

/// A motion or path proven clear.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct Certified {
    /// The least clearance measured, metres: exactly at the ends of each
    /// motion; in between, at the advancement points, over the pairs that
    /// were measured there (a pair whose cheap bound already carried it to the
    /// end of its motion is not measured; a box pair's separating-axis bound
    /// may stand in for its distance). Between the measurements the guarantee
    /// is `certify_epsilon_m / 2`.
    pub min_clearance_m: f32,
    /// Advancement steps (forward-kinematics evaluations), all segments.
    pub steps: u32,
    /// Exact distance computations, all segments.
    pub exact_queries: u32,
    /// Body measurements (one body against the table and every cube and
    /// obstacle), all segments.
    pub body_checks: u32,
}

impl Certified {
    fn still() -> Self {
        Self {
            min_clearance_m: f32::INFINITY,
            steps: 0,
            exact_queries: 0,
            body_checks: 0,
        }
    }

    fn add(&mut self, other: &Certified) {
        self.min_clearance_m = self.min_clearance_m.min(other.min_clearance_m);
        self.steps += other.steps;
        self.exact_queries += other.exact_queries;
        self.body_checks += other.body_checks;
    }
}

/// Where a motion could not be certified.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct MotionCollision {
    /// The segment of the path (0 for [`Twin::certify_motion`]).
    pub segment: usize,
    /// The motion parameter where the clearance fell below epsilon, 0..=1.
    pub s: f32,
    /// The joints there.
    pub joints: JointVector,
    /// The pair: (moving body, static body).
    pub pair: (Body, Body),
    /// Its clearance there, metres (below `certify_epsilon_m`; <= 0 is a
    /// collision that [`Twin::check`] reports too).
    pub clearance_m: f32,
}

/// Why a motion or path is not certified.
#[derive(Clone, Copy, Debug, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum CertifyError {
    /// A pair comes (within epsilon of) colliding.
    #[error(
        "segment {} at s = {:.4}: {} and {} collide (clearance {:.4} m)",
        .0.segment, .0.s, .0.pair.0, .0.pair.1, .0.clearance_m
    )]
    Collision(MotionCollision),
    /// A state is refused.
    #[error(transparent)]
    Input(#[from] TwinError),
}

impl CertifyError {
    /// The collision, when that is the reason.
    pub fn collision(&self) -> Option<&MotionCollision> {
        match self {
            Self::Collision(c) => Some(c),
            Self::Input(_) => None,
        }
    }
}

/// Bodies whose horizon lies within this many last steps ahead are measured
/// along with the nearest one.
const LOOKAHEAD: f32 = 1.0;

/// A box pair's separating-axis bound is used for the advance when it is at
/// least this fraction of the pair's distance (the exact distance otherwise).
const TIGHT_FRACTION: f32 = 0.7;

/// Most blocks a scene holds.
const MAX_BLOCKS: usize = twinarm_shared::MAX_CUBES + twinarm_shared::MAX_OBSTACLES;

/// A moving body and the motion parameter up to which it is proven clear of
/// everything it is checked against (the table, every cube and obstacle).
#[derive(Clone, Copy, Debug)]
struct Slot {
    /// Index into the body set.
    body: u8,
    /// Proven clear on `[0, horizon]`.
    horizon: f32,
}

/// A counted pair of moving bodies and the motion parameter up to which it
/// is proven clear.
#[derive(Clone, Copy, Debug)]
struct PairSlot {
    /// Indices into the body set.
    a: u8,
    b: u8,
    /// Proven clear on `[0, horizon]`.
    horizon: f32,
}

/// The speed bounds of one body along one motion.
#[derive(Clone, Copy, Debug, Default)]
struct BodySpeed {
    /// The body's farthest point from its link frame origin (a finger at
    /// the wider of the two openings), metres.
    reach: f32,
    /// `V_b = sum_j |dq_j| L_jb` plus the finger slide: the
    /// configuration-free bound on any point's speed, metres per unit of `s`.
    total: f32,
    /// The finger slide, `|d opening| / 2` (0 for other bodies).
    slide: f32,
    /// A bound on any point's acceleration, `|d^2 p / ds^2|`, metres.
    accel: f32,
}

/// One straight motion being certified.
struct Motion<'a> {
    twin: &'a Twin,
    from: &'a TwinState,
    dq: [f32; JOINT_COUNT],
    dopening: f32,
    set: BodySet,
    speed: [BodySpeed; MAX_BODIES],
    half_eps: f32,
    eps: f32,
    segment: usize,
    stats: Certified,
}

impl Motion<'_> {
    fn joints_at(&self, s: f32) -> JointVector {
        let mut q = self.from.joints;
        for (v, d) in q.rad.iter_mut().zip(self.dq.iter()) {
            *v += s * d;
        }
        q
    }

    /// Body `i` posed at `s` (its frames from `frames`).
    fn posed(&self, i: usize, s: f32, frames: &Frames) -> Posed {
        let mut b = self.set.as_slice()[i];
        let right = b.body == Body::FingerRight;
        if (right || b.body == Body::FingerLeft) && self.dopening != 0.0 {
            b.local = finger_shape(&self.twin.cell.gripper, right, self.from.opening_m + s * self.dopening);
        }
        self.twin.pose(&b, &frames.joints)
    }

    /// Body `i` at `s`: posed, with its speed bound there.
    ///
    /// At `s`, a reference point of the body moves at
    /// `v_ref = sum_j dq_j a_j x (p_ref - o_j)` and the body turns at
    /// `w = sum_j dq_j a_j` (`a_j`, `o_j`: joint `j`'s axis and origin), so
    /// no point moves faster than `v = |v_ref| + |w| rho + slide` (`rho`, the
    /// body's radius about `p_ref`).
    fn body_at(&self, i: usize, s: f32, frames: &Frames) -> BodyAt {
        let posed = self.posed(i, s, frames);
        let sp = &self.speed[i];
        let link = usize::from(self.set.as_slice()[i].link).min(JOINT_COUNT);
        let (p_ref, rho) = match posed.shape {
            Shape::Capsule { a, b, radius } => ((a + b) * 0.5, (b - a).norm() * 0.5 + radius),
            Shape::Cuboid { center, half, .. } => (center, half.norm()),
        };
        let mut v_ref = Vector3::zeros();
        let mut w = Vector3::zeros();
        for j in 0..link {
            let dq = self.dq[j];
            if dq != 0.0 {
                let a = &frames.axes[j];
                v_ref += a.cross(&(p_ref - frames.joints[j].t)) * dq;
                w += a * dq;
            }
        }
        BodyAt {
            posed,
            total: sp.total,
            v: v_ref.norm() + w.norm() * rho + sp.slide,
            accel: sp.accel,
        }
    }

    /// Measures `slot` at `s` and moves its horizon on; a collision when the
    /// clearance is below epsilon.
    fn advance(&mut self, slot: &mut Slot, s: f32, at: &BodyAt) -> Result<(), MotionCollision> {
        let i = usize::from(slot.body);
        let b = self.set.as_slice()[i];
        self.stats.body_checks += 1;
        // a clearance that lasts to the end of the motion
        let need = (at.travel(1.0 - s) + self.half_eps).max(self.eps);
        let (mut c, mut other) = (need, Body::Table);
        if b.table_margin_m.is_some() {
            (c, other) = self.measure_table(&b, &at.posed, need);
        }
        if !self.twin.env.blocks.is_empty() {
            let (cb, ob) = self.measure_blocks(&b, &at.posed, need.min(c));
            if cb < c {
                (c, other) = (cb, ob);
            }
        }
        if c < self.eps {
            return Err(MotionCollision {
                segment: self.segment,
                s,
                joints: self.joints_at(s),
                pair: (b.body, other),
                clearance_m: c,
            });
        }
        slot.horizon = if c >= need {
            f32::INFINITY
        } else {
            s + at.reach(c - self.half_eps)
        };
        Ok(())
    }

    /// The clearance of `b` (posed `p`) to the table: its bounding box's gap
    /// when that shows at least `need` (over the table, it is the distance),
    /// else the distance.
    fn measure_table(&mut self, b: &MovingBody, p: &Posed, need: f32) -> (f32, Body) {
        let table = &self.twin.env.table;
        let m = b.table_margin_m.unwrap_or(0.0);
        let lb = table_lower_bound(p, table) - m;
        if lb >= need {
            // over the table, the bound is the distance
            self.stats.min_clearance_m = self.stats.min_clearance_m.min(lb);
            return (lb, Body::Table);
        }
        self.stats.exact_queries += 1;
        let c = table_distance(p, table) - m;
        self.stats.min_clearance_m = self.stats.min_clearance_m.min(c);
        (c, Body::Table)
    }

    /// A lower bound on the clearance of `b` (posed `p`) to every cube and
    /// obstacle, and the block that has it: blocks whose bounding boxes show
    /// at least `need` count as `need`; the others are measured nearest
    /// bounding box first (a separating-axis bound or the exact distance),
    /// skipping those whose cheap bounds cannot beat the least clearance found.
    fn measure_blocks(&mut self, b: &MovingBody, p: &Posed, need: f32) -> (f32, Body) {
        let env = &self.twin.env;
        let m = b.margin_m;
        let mut best = need;
        let mut arg = Body::Table;
        let limit = need + m;
        if aabb_gap_sq(&p.aabb_min, &p.aabb_max, &env.blocks_min, &env.blocks_max) >= limit * limit {
            return (best, arg);
        }
        // bounding-box gaps first (squared, cheap); then nearest box first
        let mut cands = [(0.0_f32, 0_u8); MAX_BLOCKS];
        let mut n = 0;
        for (k, o) in env.blocks.iter().enumerate() {
            let gap2 = aabb_gap_sq(&p.aabb_min, &p.aabb_max, &o.aabb_min, &o.aabb_max);
            if gap2 >= limit * limit || ignores(b, o) {
                continue;
            }
            if let Some(c) = cands.get_mut(n) {
                *c = (gap2, u8::try_from(k).unwrap_or(u8::MAX));
                n += 1;
            }
        }
        let cands = &mut cands[..n];
        let mut left = cands.len();
        while left > 0 {
            let mut k_min = 0;
            for k in 1..left {
                if cands[k].0 < cands[k_min].0 {
                    k_min = k;
                }
            }
            let (gap2, k) = cands[k_min];
            left -= 1;
            cands.swap(k_min, left);
            // no box left is nearer than this one's bounding box
            if gap2.sqrt() - m >= best {
                break;
            }
            let o = &env.blocks[usize::from(k)];
            if lower_bound(p, o) - m >= best {
                continue;
            }
            let (d, exact_used) = tight_lower_bound(p, o, TIGHT_FRACTION);
            let mut c = d - m;
            if exact_used {
                self.stats.exact_queries += 1;
            } else if c < self.eps {
                // the bound is not enough: is the pair really that close?
                self.stats.exact_queries += 1;
                c = exact(p, o) - m;
            }
            self.stats.min_clearance_m = self.stats.min_clearance_m.min(c);
            if c < best {
                best = c;
                arg = o.body;
            }
        }
        (best, arg)
    }
}

impl Motion<'_> {
    /// A bound on how fast any point of one body of pair `a`, `b` moves
    /// relative to the other, metres per unit of `s`: only the joints between
    /// their links count.
    fn pair_speed(&self, a: usize, b: usize) -> f32 {
        let bodies = self.set.as_slice();
        let (ba, bb) = (&bodies[a], &bodies[b]);
        let (low, high) = self_collision::links_of(ba, bb);
        let upper = if ba.link == high { a } else { b };
        let sp = &self.speed[upper];
        let high = usize::from(high).min(JOINT_COUNT);
        let mut v = sp.slide;
        for j in usize::from(low)..high {
            v += self.dq[j].abs() * (self.twin.offsets_m[j][high] + sp.reach);
        }
        v
    }

    /// Measures pair `slot` at `s` (bodies posed from `frames`) and moves its
    /// horizon on; a collision when the clearance is below epsilon.
    fn advance_pair(&mut self, slot: &mut PairSlot, s: f32, frames: &Frames) -> Result<(), MotionCollision> {
        let (a, b) = (usize::from(slot.a), usize::from(slot.b));
        let (ba, bb) = (self.set.as_slice()[a], self.set.as_slice()[b]);
        let (pa, pb) = (self.posed(a, s, frames), self.posed(b, s, frames));
        let v = self.pair_speed(a, b);
        let m = self_collision::pair_margin(&ba, &bb);
        let need = (v * (1.0 - s) + self.half_eps).max(self.eps);
        self.stats.body_checks += 1;
        let mut c = self_collision::lower_bound(&pa, &pb) - m;
        if c < need {
            self.stats.exact_queries += 1;
            c = self_collision::distance(&pa, &pb) - m;
            self.stats.min_clearance_m = self.stats.min_clearance_m.min(c);
        }
        if c < self.eps {
            return Err(MotionCollision {
                segment: self.segment,
                s,
                joints: self.joints_at(s),
                pair: self_collision::ordered(ba.body, bb.body),
                clearance_m: c,
            });
        }
        slot.horizon = if c >= need || v <= 0.0 {
            f32::INFINITY
        } else {
            s + (c - self.half_eps) / v
        };
        Ok(())
    }
}

/// A body posed at one `s`, with its speed bounds there.
#[derive(Clone, Copy, Debug)]
struct BodyAt {
    posed: Posed,
    /// The configuration-free speed bound `V_b`.
    total: f32,
    /// The speed bound from the velocity at `s`.
    v: f32,
    /// The acceleration bound `A`.
    accel: f32,
}

/// The `t >= 0` solving `v t + a t^2 / 2 = gap` (infinite when nothing moves).
fn solve_travel(v: f32, a: f32, gap: f32) -> f32 {
    if a > 0.0 {
        2.0 * gap / (v + (v * v + 2.0 * a * gap).sqrt())
    } else if v > 0.0 {
        gap / v
    } else {
        f32::INFINITY
    }
}

impl BodyAt {
    /// How far any point of the body can travel over a further `t` of `s`,
    /// metres: the smaller of `V_b t` and `v t + A t^2 / 2`.
    fn travel(&self, t: f32) -> f32 {
        (self.total * t).min(self.v * t + 0.5 * self.accel * t * t)
    }

    /// How far in `s` the body can move before any of its points has
    /// travelled `gap` metres: the larger `t` of the two bounds of
    /// [`BodyAt::travel`].
    fn reach(&self, gap: f32) -> f32 {
        if self.total <= 0.0 {
            return f32::INFINITY;
        }
        (gap / self.total).max(solve_travel(self.v, self.accel, gap))
    }
}

impl Twin {
    /// Certifies the joint-space straight line from `from` to `to`: proven
    /// free of collisions (every counted pair of [`Twin::check`] keeps at
    /// least `certify_epsilon_m / 2` of clearance) or the first place found
    /// where a clearance falls below `certify_epsilon_m`. The grasp must be
    /// the same at both ends, except that a held cube may rest on the table
    /// at one end only (see [`Grasp::along_motion`]); the opening may differ
    /// (the fingers slide linearly with `s`).
    pub fn certify_motion(&self, from: &TwinState, to: &TwinState) -> Result<Certified, CertifyError> {
        self.certify_segment(from, to, 0, true)
    }

    /// Certifies a path: every consecutive pair of states as by
    /// [`Twin::certify_motion`]. Where the grasp changes (closing on a cube,
    /// attaching it, setting it down), the arm and the fingers must stand
    /// still between the two states; both are then checked as they are.
    pub fn certify_path(&self, states: &[TwinState]) -> Result<Certified, CertifyError> {
        let Some(first) = states.first() else {
            return Err(TwinError::EmptyPath.into());
        };
        if states.len() == 1 {
            return self.certify_segment(first, first, 0, true);
        }
        let mut total = Certified::still();
        for (i, w) in states.windows(2).enumerate() {
            let (a, b) = (&w[0], &w[1]);
            let part = if Grasp::along_motion(&a.grasp, &b.grasp).is_some() {
                self.certify_segment(a, b, i, i == 0)?
            } else if a.joints == b.joints && a.opening_m == b.opening_m {
                let mut both = self.certify_segment(a, a, i, true)?;
                both.add(&self.certify_segment(b, b, i, true).map_err(|e| match e {
                    CertifyError::Collision(c) => CertifyError::Collision(MotionCollision { s: 1.0, ..c }),
                    other => other,
                })?);
                both
            } else {
                return Err(TwinError::GraspChangesInMotion { from: i }.into());
            };
            total.add(&part);
        }
        Ok(total)
    }

    /// One motion of a path (`segment`); with `measure_start`, the least
    /// clearance includes the start state's, exactly.
    fn certify_segment(
        &self,
        from: &TwinState,
        to: &TwinState,
        segment: usize,
        measure_start: bool,
    ) -> Result<Certified, CertifyError> {
        self.validate_state(from)?;
        self.validate_state(to)?;
        let Some(grasp) = Grasp::along_motion(&from.grasp, &to.grasp) else {
            return Err(TwinError::GraspChangesInMotion { from: segment }.into());
        };
        let from = &from.with_grasp(grasp);
        let to = &to.with_grasp(grasp);
        let eps = self.config.certify_epsilon_m;
        if from.joints == to.joints && from.opening_m == to.opening_m {
            // nothing moves: one check
            let c = self.check(from)?;
            return match c.closest {
                Some(pair) if c.clearance_m < eps => Err(CertifyError::Collision(MotionCollision {
                    segment,
                    s: 0.0,
                    joints: from.joints,
                    pair,
                    clearance_m: c.clearance_m,
                })),
                _ => Ok(Certified {
                    min_clearance_m: c.clearance_m,
                    steps: 1,
                    ..Certified::still()
                }),
            };
        }
        let mut dq = [0.0; JOINT_COUNT];
        for (d, (a, b)) in dq.iter_mut().zip(from.joints.rad.iter().zip(to.joints.rad.iter())) {
            *d = b - a;
        }
        let dopening = to.opening_m - from.opening_m;
        let set = self.bodies(from);
        let g = &self.cell.gripper;
        let mut speed = [BodySpeed::default(); MAX_BODIES];
        for (sp, b) in speed.iter_mut().zip(set.as_slice()) {
            let finger = matches!(b.body, Body::FingerLeft | Body::FingerRight);
            let (reach, slide) = if finger {
                let right = b.body == Body::FingerRight;
                let r = finger_shape(g, right, from.opening_m.max(to.opening_m)).reach_m();
                (r, dopening.abs() / 2.0)
            } else {
                (b.local.reach_m(), 0.0)
            };
            let k = usize::from(b.link).min(JOINT_COUNT);
            let mut l = [0.0; JOINT_COUNT];
            for (j, lj) in l.iter_mut().enumerate().take(k) {
                *lj = self.offsets_m[j][k] + reach;
            }
            // dp/ds = sum_j dq_j a_j x (p - o_j) (+ the slide); differentiating,
            // axis j turns at most at sum_{i<j} |dq_i|, p - o_j changes at most
            // at sum_{i<j} |dq_i| L_jb + sum_{i>=j} |dq_i| L_ib + slide, and the
            // slide direction turns with the flange
            sp.reach = reach;
            sp.slide = slide;
            sp.total = slide;
            let turn: f32 = dq.iter().take(k).map(|d| d.abs()).sum();
            sp.accel = turn * slide;
            for j in 0..k {
                sp.total += dq[j].abs() * l[j];
                let before: f32 = dq.iter().take(j).map(|d| d.abs()).sum();
                let after: f32 = (j..k).map(|i| dq[i].abs() * l[i]).sum();
                sp.accel += dq[j].abs() * (2.0 * before * l[j] + after + slide);
            }
        }
        let mut m = Motion {
            twin: self,
            from,
            dq,
            dopening,
            set,
            speed,
            half_eps: eps / 2.0,
            eps,
            segment,
            stats: Certified::still(),
        };

        // every moving body, measured at s = 0
        let frames = self.chain.forward(&from.joints);
        m.stats.steps = 1;
        let mut slots = Vec::with_capacity(set.as_slice().len());
        for (i, b) in set.as_slice().iter().enumerate() {
            let at = m.body_at(i, 0.0, &frames);
            let body = u8::try_from(i).unwrap_or(u8::MAX);
            if b.table_margin_m.is_none() && self.env.blocks.is_empty() {
                continue;
            }
            let mut slot = Slot { body, horizon: 0.0 };
            m.advance(&mut slot, 0.0, &at).map_err(CertifyError::Collision)?;
            if slot.horizon < 1.0 {
                slots.push(slot);
            }
        }

        // the robot against itself, every counted pair at s = 0
        let mut pair_slots = Vec::new();
        for (a, b) in self_collision::pairs(&set) {
            let mut slot = PairSlot {
                a: u8::try_from(a).unwrap_or(u8::MAX),
                b: u8::try_from(b).unwrap_or(u8::MAX),
                horizon: 0.0,
            };
            m.advance_pair(&mut slot, 0.0, &frames)
                .map_err(CertifyError::Collision)?;
            if slot.horizon < 1.0 {
                pair_slots.push(slot);
            }
        }

        // Advance to the nearest horizon and measure there every body and
        // pair whose horizon is near too: the forward kinematics are paid
        // once for all of them, and a body measured early keeps its old
        // horizon if the new one falls short of it.
        let mut last = 0.0_f32;
        while let Some(s) = slots
            .iter()
            .map(|sl| sl.horizon)
            .chain(pair_slots.iter().map(|sl| sl.horizon))
            .min_by(f32::total_cmp)
        {
            if s >= 1.0 {
                break;
            }
            let window = s + LOOKAHEAD * (s - last);
            last = s;
            let frames = self.chain.forward(&m.joints_at(s));
            m.stats.steps += 1;
            let mut k = 0;
            while k < slots.len() {
                let mut slot = slots[k];
                if slot.horizon <= window {
                    let at = m.body_at(usize::from(slot.body), s, &frames);
                    let proven = slot.horizon;
                    m.advance(&mut slot, s, &at).map_err(CertifyError::Collision)?;
                    // the earlier proof still holds up to where it reached
                    slot.horizon = slot.horizon.max(proven);
                    if slot.horizon >= 1.0 {
                        slots.swap_remove(k);
                        continue;
                    }
                    slots[k] = slot;
                }
                k += 1;
            }
            let mut k = 0;
            while k < pair_slots.len() {
                let mut slot = pair_slots[k];
                if slot.horizon <= window {
                    let proven = slot.horizon;
                    m.advance_pair(&mut slot, s, &frames).map_err(CertifyError::Collision)?;
                    slot.horizon = slot.horizon.max(proven);
                    if slot.horizon >= 1.0 {
                        pair_slots.swap_remove(k);
                        continue;
                    }
                    pair_slots[k] = slot;
                }
                k += 1;
            }
        }

        // the end states, exactly, for the least clearance (cheap: only pairs
        // that may beat the least clearance so far are measured)
        for (state, s, wanted) in [(from, 0.0, measure_start), (to, 1.0, true)] {
            if !wanted {
                continue;
            }
            let c = self.check_within(state, m.stats.min_clearance_m)?;
            if let Some(pair) = c.closest {
                m.stats.min_clearance_m = c.clearance_m;
                if c.clearance_m < eps {
                    return Err(CertifyError::Collision(MotionCollision {
                        segment,
                        s,
                        joints: state.joints,
                        pair,
                        clearance_m: c.clearance_m,
                    }));
                }
            }
        }
        Ok(m.stats)
    }
}
