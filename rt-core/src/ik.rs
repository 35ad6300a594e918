//! The IK API: a fixed-budget, warm-started step (what the fixed-step
//! controller calls) and solve-to-tolerance built on it, which tries the arm's
//! configuration branches and, for the full-pose variant, a bounded tool tilt.

use core::f32::consts::{FRAC_PI_2, PI, TAU};

use nalgebra::{Matrix3, Vector3};
use twinarm_shared::{JOINT_COUNT, JointVector};

use crate::ccd::{self, ToolDownGoal};
use crate::error::IkError;
use crate::kinematics::{Chain, Iso};
use crate::yaw::{cube_yaw_nearest_rad, tool_yaw_and_tilt_rad, wrap_pi};

/// Settings of the solver.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct IkConfig {
    /// Sweeps per [`IkSolver::step_pose`] / [`IkSolver::step_position`] call.
    /// A position sweep visits every joint once; a full-pose sweep runs up
    /// to `ARM_SWEEPS` (24) arm sweeps and one wrist regulation, so a step's
    /// work is bounded by `sweeps_per_step * 24` arm sweeps.
    pub sweeps_per_step: u16,
    /// Sweeps allowed per start before the solver moves to the next branch.
    pub max_sweeps_per_start: u16,
    /// Arm sweeps (see [`IkResult::iterations`]) one solve may spend over
    /// all its starts, the vertical and the tilted search together: past
    /// this the solve stops and reports its best, unconverged. It bounds a
    /// solve's work where the searches find nothing (a target beyond reach
    /// within the tilt cone, or by the base, tries every start).
    pub max_sweeps_per_solve: u16,
    /// Converged when the TCP is this close to the target, metres.
    pub position_tolerance_m: f32,
    /// Converged when the tool frame is this close to the goal frame, radians.
    pub orientation_tolerance_rad: f32,
    /// Largest tool tilt from straight down the full-pose solver may take when
    /// the target is out of reach with the tool vertical, radians.
    pub max_tilt_rad: f32,
}

impl Default for IkConfig {
    fn default() -> Self {
        Self {
            sweeps_per_step: 4,
            max_sweeps_per_start: 400,
            max_sweeps_per_solve: 1024,
            position_tolerance_m: 2e-5,
            orientation_tolerance_rad: 2e-4,
            max_tilt_rad: 0.5,
        }
    }
}

/// A full-pose target: TCP position, tool axis straight down, tool yaw.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PoseTarget {
    /// TCP position, metres, world frame.
    pub position_m: [f32; 3],
    /// Yaw of the tool x axis (the closing direction of the fingers), radians.
    pub yaw_rad: f32,
    /// When true, any of `yaw_rad + k * pi/2` will do (a square cube); the one
    /// closest to the seed's yaw is taken.
    pub quarter_turn_symmetric: bool,
}

impl PoseTarget {
    /// Tool straight down over a square cube at `position_m` with yaw `cube_yaw_rad`.
    pub fn tool_down(position_m: [f32; 3], cube_yaw_rad: f32) -> Self {
        Self {
            position_m,
            yaw_rad: cube_yaw_rad,
            quarter_turn_symmetric: true,
        }
    }
}

/// Outcome of a step or a solve.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct IkResult {
    /// Joint angles reached; always within limits.
    pub joints: JointVector,
    /// True when both errors are within the configured tolerances.
    pub converged: bool,
    /// Distance from the TCP to the target, metres.
    pub position_error_m: f32,
    /// Angle between the tool frame and the goal frame (straight down, or
    /// tilted by `tilt_rad` when the solver had to tilt), radians. For a
    /// position-only solve with a yaw, the yaw error; without, zero.
    pub orientation_error_rad: f32,
    /// CCD sweeps used, over all starts.
    pub iterations: u32,
    /// Angle between the tool axis and straight down, radians.
    pub tilt_rad: f32,
    /// True when the target was out of reach with the tool vertical and the
    /// solver tilted it (at most [`IkConfig::max_tilt_rad`]).
    pub tilted: bool,
}

/// Warm-start state carried between [`IkSolver::step_pose`] calls.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct IkState {
    /// Current joint angles.
    pub joints: JointVector,
    /// Sweeps used so far.
    pub iterations: u32,
}

impl IkState {
    /// State starting at `joints`.
    pub fn new(joints: JointVector) -> Self {
        Self { joints, iterations: 0 }
    }
}

/// CCD inverse kinematics for one chain.
#[derive(Clone, Copy, Debug)]
pub struct IkSolver {
    chain: Chain,
    config: IkConfig,
    tool_down: Option<ToolDown>,
}

/// How a goal is met: which sweep runs and how errors are measured.
#[derive(Clone, Copy, Debug)]
enum Goal {
    Position { target: Vector3<f32>, yaw_rad: Option<f32> },
    Pose(ToolDownGoal),
}

/// A start is given up after `sweeps` sweeps in a row that each cut the
/// error by less than `1 - ratio`: the target is out of reach from there (a
/// limit, a stretched arm, or a branch that cannot get there). Plain CCD
/// creeps near a stretched arm, so the position-only solve is more patient.
#[derive(Clone, Copy)]
struct Stall {
    sweeps: u32,
    ratio: f32,
}

impl Goal {
    fn stall(&self) -> Stall {
        match self {
            Goal::Position { .. } => Stall {
                sweeps: 16,
                ratio: 0.995,
            },
            Goal::Pose(_) => Stall { sweeps: 4, ratio: 0.97 },
        }
    }
}

/// Branch seeds relative to the target's azimuth: (q1 offset, q2, q3, q5).
/// q4 is set so the tool points down for q5 = pi/2 (q2 + q3 + q4 = pi/2), q6 = 0.
/// They cover elbow up/down and shoulder in front/behind of the base.
const BRANCHES: [(f32, f32, f32, f32); 8] = [
    (0.0, 1.2, -1.6, FRAC_PI_2),
    (0.0, 0.7, -0.9, FRAC_PI_2),
    (0.0, 2.2, 1.6, FRAC_PI_2),
    (0.0, 1.7, 0.9, FRAC_PI_2),
    (PI, 1.9, 1.6, -FRAC_PI_2),
    (PI, 2.4, 0.9, -FRAC_PI_2),
    (PI, 0.9, -1.6, -FRAC_PI_2),
    (PI, 1.4, -0.9, -FRAC_PI_2),
];

/// Closed-form tool-down seeds: two shoulder sides, two wrist sides, two elbows.
const CLOSED_FORM_SEEDS: usize = 8;

/// Starts of one solve, at most: the caller's seed, the closed-form seeds, the branches.
const STARTS: usize = 1 + CLOSED_FORM_SEEDS + BRANCHES.len();

/// Joints 1 to 5 place and point the tool; joint 6 only turns it about its axis.
const WRIST_YAW_JOINT: usize = JOINT_COUNT - 1;

/// A target beyond tool-down reach by more than this goes straight to the
/// tilted solve, metres: the position tolerance plus what the orientation
/// tolerance lets the wrist-to-TCP drop (0.25 m) move, with room to spare.
const TOOL_DOWN_REACH_MARGIN_M: f32 = 2e-4;

/// A target within this much of the edge of tool-down reach (closed form,
/// metres) tries the closed-form tool-down configurations before the
/// caller's seed: from a far seed, CCD creeps there along a stretched arm
/// (hundreds of sweeps), while the closed form is exact.
const CLOSED_FORM_FIRST_BAND_M: f32 = 5e-3;

/// Halvings of the tilt cone after a tilted solve converged (the tilt is
/// then within 1/256 of the first tilt found above the least one); only for
/// the CCD fallback when the closed-form tilt finds nothing (joint limits).
const TILT_BISECTIONS: u32 = 8;

/// The closed-form tilt keeps joint 4 this far inside the links' reach,
/// metres: a fully stretched (or folded) elbow is singular, and f32 needs
/// room for the polish. About 0.025 degrees of tilt.
const TILT_REACH_MARGIN_M: f32 = 1e-4;

/// Steps of the coarse scan of the tilt cone for each shoulder side, wrist
/// side and tilt sign, before the bisection of the first step that reaches.
const TILT_SCAN_STEPS: u32 = 16;

/// Bisections of the scan step that first reaches (a 2^-12 share of a step:
/// below 1e-5 rad in a 0.5 rad cone).
const TILT_SCAN_BISECTIONS: u32 = 12;

/// Tilted closed-form configurations tried, at most: two shoulder sides, two
/// wrist sides, two tilt signs, two elbows.
const TILTED_SEEDS: usize = 16;

/// Sweeps of the CCD polish of a tilted closed-form configuration (it starts
/// on the solution up to f32 rounding, with joint 6 still to turn to the yaw).
const TILT_POLISH_SWEEPS: u32 = 8;

/// The polish may tilt the tool this much past the closed-form tilt, radians.
const TILT_POLISH_SLACK_RAD: f32 = 1e-4;

/// The closed-form geometry of the arm with the tool straight down (joints
/// 2 to 4 parallel, joint 4 offset sideways from the arm's plane, the wrist
/// two perpendicular offsets, as the Zu3 and the UR family are built). With
/// the tool vertical, joint 5's origin is a fixed drop above the TCP, and
/// joint 4's a fixed radial step beside it, so the arm's plane and its two
/// links follow in closed form.
#[derive(Clone, Copy, Debug)]
struct ToolDown {
    /// Joint 2's origin, world, metres (on joint 1's axis).
    shoulder: Vector3<f32>,
    /// Joint 2 to joint 3, metres.
    upper_m: f32,
    /// Joint 3 to joint 4 within the arm's plane, metres.
    forearm_m: f32,
    /// Joint 4's origin beside the arm's plane, along the plane's normal
    /// turned by joint 1 (the world's -y at q1 = 0), metres.
    lateral_m: f32,
    /// Joint 4 to joint 5, metres (radial when the tool is vertical).
    wrist_m: f32,
    /// Joint 5's origin above the TCP when the tool is vertical, metres.
    drop_m: f32,
}

impl ToolDown {
    /// The geometry of `chain`, checked against its forward kinematics: the
    /// seeds of a known tool-down configuration's TCP must contain it.
    fn of(chain: &Chain) -> Option<Self> {
        let o = chain.origins();
        let shoulder = chain.base().compose(&o[0]).compose(&o[1]).t;
        let g = Self {
            shoulder,
            upper_m: o[2].t.norm(),
            forearm_m: libm::hypotf(o[3].t.x, o[3].t.y),
            lateral_m: -o[3].t.z,
            wrist_m: o[4].t.norm(),
            drop_m: o[5].t.norm() + chain.tool().t.norm(),
        };
        let (q2, q3) = (1.0_f32, -1.2_f32);
        let known = JointVector::from_rad([0.3, q2, q3, FRAC_PI_2 - q2 - q3, FRAC_PI_2, 0.0]);
        let tcp = chain.tcp(&known).t;
        let matches = g
            .seeds(chain, &tcp)
            .joints()
            .iter()
            .any(|s| (0..WRIST_YAW_JOINT).all(|i| wrap_pi(s.rad[i] - known.rad[i]).abs() < 1e-3));
        (matches && g.excess_m(&tcp) < 0.0).then_some(g)
    }

    /// Joint 5's origin with the tool vertical over `p`, relative to the
    /// shoulder: (horizontal distance from joint 1's axis squared, height).
    fn wrist_centre(&self, p: &Vector3<f32>) -> (f32, f32, f32) {
        let wx = p.x - self.shoulder.x;
        let wy = p.y - self.shoulder.y;
        (wx, wy, p.z + self.drop_m - self.shoulder.z)
    }

    /// See [`IkSolver::tool_down_excess_m`].
    fn excess_m(&self, p: &Vector3<f32>) -> f32 {
        let (wx, wy, height) = self.wrist_centre(p);
        let d_sq = wx * wx + wy * wy;
        let lat_sq = self.lateral_m * self.lateral_m;
        if d_sq < lat_sq {
            return self.lateral_m.abs() - libm::sqrtf(d_sq);
        }
        let reach = self.upper_m + self.forearm_m;
        let fold = (self.upper_m - self.forearm_m).abs();
        let mut best = f32::INFINITY;
        for side in [1.0, -1.0] {
            let u = side * libm::sqrtf(d_sq - lat_sq);
            for wrist in [1.0, -1.0] {
                let l = libm::hypotf(u - wrist * self.wrist_m, height);
                best = best.min((l - reach).max(fold - l));
            }
        }
        best
    }

    /// The tool-down configurations of `p` (joint 6 at 0: the wrist
    /// regulation turns it to the yaw), within the joint limits (clamped);
    /// where `p` is beyond the links' reach, the arm stretched towards it.
    /// Each is marked exact when it reaches `p` as it is: the links reach
    /// and no joint was clamped.
    fn seeds(&self, chain: &Chain, p: &Vector3<f32>) -> ToolDownSeeds {
        let mut out = ToolDownSeeds {
            joints: [JointVector::ZERO; CLOSED_FORM_SEEDS],
            exact: [false; CLOSED_FORM_SEEDS],
            count: 0,
        };
        let (wx, wy, height) = self.wrist_centre(p);
        let d_sq = wx * wx + wy * wy;
        let lat_sq = self.lateral_m * self.lateral_m;
        if d_sq < lat_sq {
            return out;
        }
        let azimuth = libm::atan2f(wy, wx);
        let (a, b) = (self.upper_m, self.forearm_m);
        for side in [1.0, -1.0] {
            let u = side * libm::sqrtf(d_sq - lat_sq);
            // the wrist centre is u along the arm's plane and lateral_m beside it
            let q1 = wrap_pi(azimuth - libm::atan2f(self.lateral_m, u));
            for wrist in [1.0_f32, -1.0] {
                let x = u - wrist * self.wrist_m;
                let c3_links = (x * x + height * height - a * a - b * b) / (2.0 * a * b);
                let c3 = c3_links.clamp(-1.0, 1.0);
                let elbow = libm::acosf(c3);
                for q3 in [elbow, -elbow] {
                    let (s3, c3) = libm::sincosf(q3);
                    let q2 = libm::atan2f(height, x) - libm::atan2f(b * s3, a + b * c3);
                    let q4 = wrist * FRAC_PI_2 - q2 - q3;
                    let q = JointVector::from_rad([q1, q2, q3, q4, wrist * FRAC_PI_2, 0.0]);
                    let n = out.count;
                    if n < CLOSED_FORM_SEEDS {
                        let (within, fits) = into_limits_fits(chain, &q);
                        out.joints[n] = within;
                        out.exact[n] = fits && (-1.0..=1.0).contains(&c3_links);
                        out.count += 1;
                    }
                }
            }
        }
        out
    }
}

/// The closed-form tool-down configurations of a target (see
/// [`ToolDown::seeds`]): the first `count` of `joints`, and which of them
/// reach the target as they are.
#[derive(Clone, Copy, Debug)]
struct ToolDownSeeds {
    joints: [JointVector; CLOSED_FORM_SEEDS],
    exact: [bool; CLOSED_FORM_SEEDS],
    count: usize,
}

impl ToolDownSeeds {
    /// The configurations set.
    fn joints(&self) -> &[JointVector] {
        &self.joints[..self.count.min(CLOSED_FORM_SEEDS)]
    }
}

/// A tilted closed-form candidate: the signed tilt in the arm's plane and
/// the shoulder and wrist sides (each +-1).
#[derive(Clone, Copy, Debug)]
struct TiltBranch {
    theta: f32,
    side: f32,
    wrist: f32,
}

impl ToolDown {
    /// The TCP over `p` in the arm's plane: (u, h) with u along the plane
    /// from joint 1's axis (sign `side`: in front of or behind the base), h
    /// the height above the shoulder, and joint 1's angle; `None` when `p`
    /// is closer to joint 1's axis than the lateral offset.
    fn in_plane(&self, p: &Vector3<f32>, side: f32) -> Option<(f32, f32, f32)> {
        let wx = p.x - self.shoulder.x;
        let wy = p.y - self.shoulder.y;
        let d_sq = wx * wx + wy * wy;
        let lat_sq = self.lateral_m * self.lateral_m;
        if d_sq < lat_sq {
            return None;
        }
        let u = side * libm::sqrtf(d_sq - lat_sq);
        let q1 = wrap_pi(libm::atan2f(wy, wx) - libm::atan2f(self.lateral_m, u));
        Some((u, p.z - self.shoulder.z, q1))
    }

    /// Joint 4's origin in the arm's plane for the TCP at (u, h) with the
    /// tool tilted by `theta` in the plane (sine `s`, cosine `c`; positive
    /// turns like joints 2 to 4), wrist side `wrist`: the wrist (joint 4 to
    /// the TCP) is a rigid body in the plane, `theta` from its tool-down place.
    fn joint4_in_plane(&self, u: f32, h: f32, wrist: f32, s: f32, c: f32) -> (f32, f32) {
        let x5 = u - self.drop_m * s;
        let h5 = h + self.drop_m * c;
        (x5 - wrist * self.wrist_m * c, h5 - wrist * self.wrist_m * s)
    }

    /// How far joint 4's origin at (x, h) is outside the two links' annulus
    /// of reach, metres (negative: inside by that much).
    fn link_excess_m(&self, x: f32, h: f32) -> f32 {
        let l = libm::hypotf(x, h);
        let reach = self.upper_m + self.forearm_m;
        let fold = (self.upper_m - self.forearm_m).abs();
        (l - reach).max(fold - l)
    }

    /// For each shoulder side, wrist side and tilt sign, the least tilt in
    /// the arm's plane (within `cone`) that brings joint 4 at least
    /// [`TILT_REACH_MARGIN_M`] inside the links' reach, closed form: a scan
    /// of [`TILT_SCAN_STEPS`] steps, then [`TILT_SCAN_BISECTIONS`] halvings
    /// of the first step that reaches. Bounded work, no solve. Sorted by
    /// tilt, least first; returns them and how many are set.
    fn least_tilts(&self, p: &Vector3<f32>, cone: f32) -> ([TiltBranch; 8], usize) {
        let mut out = [TiltBranch {
            theta: 0.0,
            side: 1.0,
            wrist: 1.0,
        }; 8];
        let mut n = 0;
        if cone.partial_cmp(&0.0) != Some(core::cmp::Ordering::Greater) {
            return (out, 0);
        }
        for side in [1.0_f32, -1.0] {
            let Some((u, h, _)) = self.in_plane(p, side) else {
                continue;
            };
            for wrist in [1.0_f32, -1.0] {
                for sign in [1.0_f32, -1.0] {
                    let reaches = |theta: f32| {
                        let (s, c) = libm::sincosf(sign * theta);
                        let (x, hh) = self.joint4_in_plane(u, h, wrist, s, c);
                        self.link_excess_m(x, hh) <= -TILT_REACH_MARGIN_M
                    };
                    let step = cone / TILT_SCAN_STEPS as f32;
                    let mut found = None;
                    for k in 0..=TILT_SCAN_STEPS {
                        let theta = step * k as f32;
                        if reaches(theta) {
                            found = Some(theta);
                            break;
                        }
                    }
                    let Some(mut hi) = found else { continue };
                    if hi > 0.0 {
                        let mut lo = hi - step;
                        for _ in 0..TILT_SCAN_BISECTIONS {
                            let mid = 0.5 * (lo + hi);
                            if reaches(mid) {
                                hi = mid;
                            } else {
                                lo = mid;
                            }
                        }
                    }
                    if n < out.len() {
                        out[n] = TiltBranch {
                            theta: sign * hi,
                            side,
                            wrist,
                        };
                        n += 1;
                    }
                }
            }
        }
        out[..n].sort_unstable_by(|a, b| a.theta.abs().total_cmp(&b.theta.abs()));
        (out, n)
    }

    /// The two configurations (elbow up and down) of `branch` for the TCP
    /// at `p`: joints 1 to 5 in closed form (joint 5 at `wrist * pi/2`, so
    /// the tool axis stays in the arm's plane), joint 6 at 0, moved into the
    /// limits by whole turns where that fits (else clamped: the caller
    /// checks the forward kinematics).
    fn tilted_seeds(&self, chain: &Chain, p: &Vector3<f32>, branch: &TiltBranch) -> ([JointVector; 2], usize) {
        let mut out = [JointVector::ZERO; 2];
        let Some((u, h, q1)) = self.in_plane(p, branch.side) else {
            return (out, 0);
        };
        let (s, c) = libm::sincosf(branch.theta);
        let (x, hh) = self.joint4_in_plane(u, h, branch.wrist, s, c);
        let (a, b) = (self.upper_m, self.forearm_m);
        let c3 = ((x * x + hh * hh - a * a - b * b) / (2.0 * a * b)).clamp(-1.0, 1.0);
        let elbow = libm::acosf(c3);
        for (k, q3) in [elbow, -elbow].into_iter().enumerate() {
            let (s3, c3) = libm::sincosf(q3);
            let q2 = libm::atan2f(hh, x) - libm::atan2f(b * s3, a + b * c3);
            let q4 = branch.wrist * FRAC_PI_2 - q2 - q3 + branch.theta;
            let q = JointVector::from_rad([q1, q2, q3, q4, branch.wrist * FRAC_PI_2, 0.0]);
            out[k] = into_limits(chain, &q);
        }
        (out, 2)
    }
}

/// `q` with each joint moved by whole turns into its limits where that
/// fits, then clamped.
fn into_limits(chain: &Chain, q: &JointVector) -> JointVector {
    into_limits_fits(chain, q).0
}

/// [`into_limits`], and whether every joint fitted (none was clamped).
fn into_limits_fits(chain: &Chain, q: &JointVector) -> (JointVector, bool) {
    let mut out = *q;
    let mut fits = true;
    for i in 0..JOINT_COUNT {
        let (lo, hi) = (chain.lower_rad()[i], chain.upper_rad()[i]);
        let mut v = out.rad[i];
        let mut fitted = false;
        for turn in [0.0, TAU, -TAU] {
            if (lo..=hi).contains(&(out.rad[i] + turn)) {
                v = out.rad[i] + turn;
                fitted = true;
                break;
            }
        }
        fits &= fitted;
        out.rad[i] = v.clamp(lo, hi);
    }
    (out, fits)
}

impl IkSolver {
    /// A solver for `chain` with `config`.
    pub fn new(chain: Chain, config: IkConfig) -> Self {
        Self {
            tool_down: ToolDown::of(&chain),
            chain,
            config,
        }
    }

    /// By how much the target `position_m` is out of reach with the tool
    /// straight down, metres (negative: within reach by that much), from the
    /// arm's closed-form geometry over its four shoulder and wrist choices,
    /// joint limits aside; `None` when the chain is not of the Zu3's family
    /// (three parallel axes, a lateral offset, a wrist of two offsets), which
    /// the solver checks on construction.
    pub fn tool_down_excess_m(&self, position_m: &[f32; 3]) -> Option<f32> {
        self.tool_down.map(|g| g.excess_m(&Vector3::from(*position_m)))
    }

    /// The chain.
    pub fn chain(&self) -> &Chain {
        &self.chain
    }

    /// The configuration.
    pub fn config(&self) -> &IkConfig {
        &self.config
    }

    fn check_seed(&self, seed: &JointVector) -> Result<(), IkError> {
        if !seed.is_finite() {
            return Err(IkError::SeedNotFinite);
        }
        for i in 0..JOINT_COUNT {
            if seed.rad[i] < self.chain.lower_rad()[i] || seed.rad[i] > self.chain.upper_rad()[i] {
                return Err(IkError::SeedOutsideLimits(i as u8));
            }
        }
        Ok(())
    }

    fn pose_goal(&self, target: &PoseTarget, seed: &JointVector, max_tilt_rad: f32) -> ToolDownGoal {
        let yaw = if target.quarter_turn_symmetric {
            let (seed_yaw, _) = tool_yaw_and_tilt_rad(&self.chain.tcp(seed).r);
            cube_yaw_nearest_rad(target.yaw_rad, seed_yaw)
        } else {
            wrap_pi(target.yaw_rad)
        };
        ToolDownGoal {
            position: Vector3::from(target.position_m),
            yaw_rad: yaw,
            max_tilt_rad,
        }
    }

    /// Errors of `q` against `goal`: (position m, orientation rad, tilt rad).
    fn errors(&self, q: &JointVector, goal: &Goal) -> (f32, f32, f32) {
        let tcp = self.chain.tcp(q);
        let (yaw, tilt) = tool_yaw_and_tilt_rad(&tcp.r);
        match goal {
            Goal::Position { target, yaw_rad } => {
                let o = yaw_rad.map_or(0.0, |y| wrap_pi(y - yaw).abs());
                ((tcp.t - target).norm(), o, tilt)
            }
            Goal::Pose(g) => {
                let (zg, xg) = ccd::goal_axes(&tcp.z_axis(), g);
                ((tcp.t - g.position).norm(), frame_angle(&tcp, &zg, &xg), tilt)
            }
        }
    }

    fn result(&self, state: &IkState, goal: &Goal) -> IkResult {
        let (p, o, tilt) = self.errors(&state.joints, goal);
        let converged = p <= self.config.position_tolerance_m && o <= self.config.orientation_tolerance_rad;
        let tilted =
            matches!(goal, Goal::Pose(g) if g.max_tilt_rad > 0.0) && tilt > self.config.orientation_tolerance_rad;
        IkResult {
            joints: state.joints,
            converged,
            position_error_m: p,
            orientation_error_rad: o,
            iterations: state.iterations,
            tilt_rad: tilt,
            tilted,
        }
    }

    /// Runs up to `sweeps` sweeps towards `goal`, stopping early once
    /// converged, or once `state.iterations` reaches `budget`. Bounded work:
    /// at most `sweeps` forward passes plus one per check.
    fn run(&self, state: &mut IkState, goal: &Goal, sweeps: u32, budget: u32) -> IkResult {
        let mut r = self.result(state, goal);
        let mut stalled = 0;
        let stall = goal.stall();
        for _ in 0..sweeps {
            if r.converged || stalled >= stall.sweeps || state.iterations >= budget {
                break;
            }
            let before = score(&r);
            match goal {
                Goal::Position { target, yaw_rad } => {
                    ccd::position_sweep(&self.chain, &mut state.joints, target);
                    if let Some(y) = yaw_rad {
                        ccd::regulate_end_joint(&self.chain, &mut state.joints, *y);
                    }
                }
                Goal::Pose(g) => {
                    let arm = ccd::pose_sweep(&self.chain, &mut state.joints, g, self.config.position_tolerance_m);
                    state.iterations += arm.saturating_sub(1);
                }
            }
            state.iterations += 1;
            r = self.result(state, goal);
            stalled = if score(&r) > stall.ratio * before {
                stalled + 1
            } else {
                0
            };
        }
        r
    }

    /// One fixed-budget step of Algorithm 1 towards `target_m` (position),
    /// then the end-joint regulation to `yaw_rad` if given, warm-started from
    /// `state`: at most [`IkConfig::sweeps_per_step`] sweeps, no restarts.
    pub fn step_position(
        &self,
        state: &mut IkState,
        target_m: &[f32; 3],
        yaw_rad: Option<f32>,
    ) -> Result<IkResult, IkError> {
        check_target(target_m, yaw_rad.unwrap_or(0.0))?;
        self.check_seed(&state.joints)?;
        let goal = Goal::Position {
            target: Vector3::from(*target_m),
            yaw_rad,
        };
        Ok(self.run(state, &goal, u32::from(self.config.sweeps_per_step), u32::MAX))
    }

    /// One fixed-budget step of the full-pose variant towards `target`,
    /// warm-started from `state`, tool straight down (no tilt, no restarts).
    pub fn step_pose(&self, state: &mut IkState, target: &PoseTarget) -> Result<IkResult, IkError> {
        check_target(&target.position_m, target.yaw_rad)?;
        self.check_seed(&state.joints)?;
        let goal = Goal::Pose(self.pose_goal(target, &state.joints, 0.0));
        Ok(self.run(state, &goal, u32::from(self.config.sweeps_per_step), u32::MAX))
    }

    /// Seeds to try: the caller's; then, for a full-pose solve, the
    /// closed-form tool-down configurations of `target`, those that reach
    /// it first (then the arm stretched or clamped towards it), each kind
    /// nearest the caller's seed first; then the fixed branch seeds aimed
    /// at `target`. Returns the seeds and how many of them are set.
    fn starts(&self, seed: &JointVector, target: &Vector3<f32>, closed_form: bool) -> ([JointVector; STARTS], usize) {
        let mut out = [*seed; STARTS];
        let mut n = 1;
        if closed_form && let Some(g) = self.tool_down {
            let seeds = g.seeds(&self.chain, target);
            let mut order = [0usize; CLOSED_FORM_SEEDS];
            for (k, o) in order.iter_mut().enumerate() {
                *o = k;
            }
            let order = &mut order[..seeds.joints().len()];
            let distance = |q: &JointVector| {
                (0..WRIST_YAW_JOINT)
                    .map(|i| (q.rad[i] - seed.rad[i]).abs())
                    .fold(0.0_f32, f32::max)
            };
            // a stretched or clamped arm has CCD creep from it and then give
            // up (tens of sweeps); an exact one converges in one or two
            order.sort_unstable_by(|&a, &b| {
                seeds.exact[b]
                    .cmp(&seeds.exact[a])
                    .then(distance(&seeds.joints[a]).total_cmp(&distance(&seeds.joints[b])))
            });
            for &k in order.iter() {
                out[n] = seeds.joints[k];
                n += 1;
            }
            // near the edge of tool-down reach, CCD from a far seed creeps
            // along the stretched arm: the (exact) closed form goes first
            if g.excess_m(target) > -CLOSED_FORM_FIRST_BAND_M {
                out[..n].rotate_left(1);
            }
        }
        let azimuth = libm::atan2f(target.y, target.x);
        for (d1, q2, q3, q5) in BRANCHES.iter() {
            let q4 = FRAC_PI_2 - q2 - q3;
            let q = JointVector::from_rad([wrap_pi(azimuth + d1), *q2, *q3, q4, *q5, 0.0]);
            out[n] = clamp(&self.chain, &q);
            n += 1;
        }
        (out, n)
    }

    /// CCD from each start in turn (see [`IkSolver::starts`]) until one
    /// converges, counting sweeps on from `spent` and stopping at
    /// [`IkConfig::max_sweeps_per_solve`]; else the best unconverged result.
    fn solve(
        &self,
        seed: &JointVector,
        goal_for: impl Fn(&JointVector) -> Goal,
        target: &Vector3<f32>,
        spent: u32,
    ) -> IkResult {
        let unmoved = IkState {
            joints: *seed,
            iterations: spent,
        };
        if self.chain.beyond_reach(target) {
            return self.result(&unmoved, &goal_for(seed));
        }
        let per_start = u32::from(self.config.max_sweeps_per_start);
        let budget = u32::from(self.config.max_sweeps_per_solve);
        let mut best: Option<IkResult> = None;
        let mut used = spent;
        let closed_form = matches!(goal_for(seed), Goal::Pose(_));
        let (starts, count) = self.starts(seed, target, closed_form);
        for (k, start) in starts.into_iter().take(count).enumerate() {
            if used >= budget {
                break;
            }
            // the runs are deterministic: a start equal to one already run
            // (a stretched arm's two elbows, a clamped branch) fails again
            if starts[..k].contains(&start) {
                continue;
            }
            let goal = goal_for(&start);
            let mut state = IkState {
                joints: start,
                iterations: used,
            };
            let r = self.run(&mut state, &goal, per_start, budget);
            used = state.iterations;
            if r.converged {
                return r;
            }
            if best.is_none_or(|b| score(&r) < score(&b)) {
                best = Some(r);
            }
        }
        let mut b = best.unwrap_or_else(|| self.result(&unmoved, &goal_for(seed)));
        b.iterations = used;
        b
    }

    /// Position-only CCD (Algorithm 1) to tolerance, then the end-joint
    /// regulation to `yaw_rad` if given; tries `seed` first, then the branches.
    pub fn solve_position(
        &self,
        target_m: &[f32; 3],
        yaw_rad: Option<f32>,
        seed: &JointVector,
    ) -> Result<IkResult, IkError> {
        check_target(target_m, yaw_rad.unwrap_or(0.0))?;
        self.check_seed(seed)?;
        let target = Vector3::from(*target_m);
        Ok(self.solve(seed, |_| Goal::Position { target, yaw_rad }, &target, 0))
    }

    /// Full-pose CCD to tolerance: TCP at the target, tool straight down, tool
    /// yaw as asked; tries `seed` first, then the closed-form tool-down
    /// configurations (those that reach the target before those stretched
    /// or clamped towards it, each nearest `seed` first; within
    /// [`CLOSED_FORM_FIRST_BAND_M`] of the edge of tool-down reach these go
    /// before `seed`), then the fixed branches. Beyond tool-down reach (closed
    /// form), or if no start converges with the tool vertical, it takes the
    /// least tilt in the arm's plane that reaches, in closed form, polished
    /// by a few CCD sweeps (see [`ToolDown::least_tilts`]); only if that
    /// fails (joint limits), solves again allowing a tilt of up to
    /// [`IkConfig::max_tilt_rad`] and brings the tilt down to the least that
    /// converges (a bounded bisection). The tilt is reported in `tilt_rad` /
    /// `tilted`. All of it spends at most [`IkConfig::max_sweeps_per_solve`]
    /// arm sweeps (and one sweep's over).
    pub fn solve_pose(&self, target: &PoseTarget, seed: &JointVector) -> Result<IkResult, IkError> {
        check_target(&target.position_m, target.yaw_rad)?;
        self.check_seed(seed)?;
        let p = Vector3::from(target.position_m);
        let goal = |cone: f32| move |s: &JointVector| Goal::Pose(self.pose_goal(target, s, cone));
        let cone = self.config.max_tilt_rad;
        // beyond tool-down reach at all: the least tilt in closed form first
        let beyond = self.tool_down.is_some_and(|g| g.excess_m(&p) > 0.0) && cone > 0.0;
        let (early, mut spent) = if beyond && !self.chain.beyond_reach(&p) {
            self.closed_form_tilt(target, seed, &p, cone, 0)
        } else {
            (None, 0)
        };
        if let Some(r) = early {
            return Ok(r);
        }
        // beyond tool-down reach by more than the tolerances can make up: no
        // vertical solve is tried
        let vertical_hopeless = self
            .tool_down
            .is_some_and(|g| g.excess_m(&p) > TOOL_DOWN_REACH_MARGIN_M)
            && cone > 0.0;
        let straight = if vertical_hopeless {
            let unmoved = IkState {
                joints: *seed,
                iterations: spent,
            };
            self.result(&unmoved, &goal(0.0)(seed))
        } else {
            self.solve(seed, goal(0.0), &p, spent)
        };
        if straight.converged || cone <= 0.0 || self.chain.beyond_reach(&p) {
            return Ok(straight);
        }
        spent = straight.iterations;
        let closed = if beyond {
            None
        } else {
            let (closed, used) = self.closed_form_tilt(target, seed, &p, cone, spent);
            spent = used;
            closed
        };
        let tilted = match closed {
            Some(r) => r,
            None => {
                let r = self.solve(seed, goal(cone), &p, spent);
                if r.converged { self.least_tilt(target, r) } else { r }
            }
        };
        if tilted.converged || score(&tilted) < score(&straight) {
            Ok(tilted)
        } else {
            Ok(IkResult {
                iterations: tilted.iterations,
                ..straight
            })
        }
    }

    /// The least tilt in closed form (see [`ToolDown::least_tilts`]): the
    /// tilted configurations of the least tilts, least first (elbow nearer
    /// `seed` first), each whose forward kinematics puts the TCP within a
    /// millimetre of the target polished by at most [`TILT_POLISH_SWEEPS`]
    /// CCD sweeps in a cone just above its tilt; the first that converges.
    /// `None` when none does (joint limits, or a chain outside the closed
    /// form's family); the sweeps spent either way, counted on from `spent`.
    fn closed_form_tilt(
        &self,
        target: &PoseTarget,
        seed: &JointVector,
        p: &Vector3<f32>,
        cone: f32,
        spent: u32,
    ) -> (Option<IkResult>, u32) {
        let Some(g) = self.tool_down else {
            return (None, spent);
        };
        let budget = u32::from(self.config.max_sweeps_per_solve);
        let (branches, n) = g.least_tilts(p, cone);
        let mut used = spent;
        let distance = |q: &JointVector| {
            (0..WRIST_YAW_JOINT)
                .map(|i| (q.rad[i] - seed.rad[i]).abs())
                .fold(0.0_f32, f32::max)
        };
        let mut tried = 0;
        for b in &branches[..n] {
            let (mut qs, k) = g.tilted_seeds(&self.chain, p, b);
            if k == 2 && distance(&qs[1]) < distance(&qs[0]) {
                qs.swap(0, 1);
            }
            for q in &qs[..k] {
                tried += 1;
                if tried > TILTED_SEEDS || (self.chain.tcp(q).t - p).norm() > 1e-3 {
                    continue;
                }
                let cone_here = (b.theta.abs() + TILT_POLISH_SLACK_RAD).min(cone);
                let goal = Goal::Pose(self.pose_goal(target, q, cone_here));
                let mut state = IkState {
                    joints: *q,
                    iterations: used,
                };
                let r = self.run(&mut state, &goal, TILT_POLISH_SWEEPS, budget);
                used = state.iterations;
                if r.converged {
                    return (Some(r), used);
                }
            }
        }
        (None, used)
    }

    /// The converged tilted solve `found` brought down to the smallest tilt
    /// that still converges, within a 2^-[`TILT_BISECTIONS`] share of its
    /// tilt: a bisection of the cone, each solve warm-started from the last
    /// converged one (so on its branch). Bounded: [`TILT_BISECTIONS`] runs of
    /// at most [`IkConfig::max_sweeps_per_start`] sweeps.
    fn least_tilt(&self, target: &PoseTarget, found: IkResult) -> IkResult {
        let per_start = u32::from(self.config.max_sweeps_per_start);
        let budget = u32::from(self.config.max_sweeps_per_solve);
        let mut best = found;
        let mut lo = 0.0_f32;
        let mut used = found.iterations;
        for _ in 0..TILT_BISECTIONS {
            let hi = best.tilt_rad;
            if hi - lo <= self.config.orientation_tolerance_rad {
                break;
            }
            let cone = 0.5 * (lo + hi);
            let goal = Goal::Pose(self.pose_goal(target, &best.joints, cone));
            let mut state = IkState {
                joints: best.joints,
                iterations: used,
            };
            let r = self.run(&mut state, &goal, per_start, budget);
            used = state.iterations;
            if r.converged && r.tilt_rad < best.tilt_rad {
                best = r;
            } else {
                lo = cone;
            }
        }
        best.iterations = used;
        best
    }

    /// Full-pose CCD from `seed` alone, without restarts from the branch
    /// seeds: the tool vertical first (unless `tilt_first`), then, if that
    /// does not converge, allowing a tilt of up to [`IkConfig::max_tilt_rad`].
    /// For dense lines (a vertical descent or lift) whose points must stay
    /// on the seed's branch; `tilt_first` for a point past one that already
    /// needed a tilt, where the vertical tool is most likely still out of
    /// reach. A result that has not converged says so; the caller may then
    /// fall back to [`IkSolver::solve_pose`].
    pub fn solve_pose_warm(
        &self,
        target: &PoseTarget,
        seed: &JointVector,
        tilt_first: bool,
    ) -> Result<IkResult, IkError> {
        check_target(&target.position_m, target.yaw_rad)?;
        self.check_seed(seed)?;
        let per_start = u32::from(self.config.max_sweeps_per_start);
        let budget = u32::from(self.config.max_sweeps_per_solve);
        let run = |cone: f32, spent: u32| {
            let goal = Goal::Pose(self.pose_goal(target, seed, cone));
            let mut state = IkState {
                joints: *seed,
                iterations: spent,
            };
            self.run(&mut state, &goal, per_start, budget)
        };
        let cone = self.config.max_tilt_rad.max(0.0);
        if tilt_first && cone > 0.0 {
            return Ok(run(cone, 0));
        }
        let straight = run(0.0, 0);
        if straight.converged || cone <= 0.0 {
            return Ok(straight);
        }
        Ok(run(cone, straight.iterations))
    }
}

/// Targets farther than this from the world origin are refused (the arm
/// reaches about 0.63 m); it keeps every error finite in f32.
pub const MAX_TARGET_DISTANCE_M: f32 = 10.0;

fn check_target(position_m: &[f32; 3], yaw_rad: f32) -> Result<(), IkError> {
    if !position_m.iter().all(|v| v.is_finite()) || !yaw_rad.is_finite() {
        return Err(IkError::TargetNotFinite);
    }
    if position_m.iter().any(|v| v.abs() > MAX_TARGET_DISTANCE_M) {
        return Err(IkError::TargetOutOfRange);
    }
    Ok(())
}

/// Ranking of unconverged results: position error plus orientation error at 0.1 m lever.
fn score(r: &IkResult) -> f32 {
    r.position_error_m + 0.1 * r.orientation_error_rad
}

fn clamp(chain: &Chain, q: &JointVector) -> JointVector {
    let mut out = *q;
    for i in 0..JOINT_COUNT {
        out.rad[i] = out.rad[i].clamp(chain.lower_rad()[i], chain.upper_rad()[i]);
    }
    out
}

/// Rotation angle between `frame`'s axes and the goal axes (z, x), accurate
/// for small angles: `||R - G||_F = 2 sqrt(2) sin(angle / 2)`.
fn frame_angle(frame: &Iso, z_goal: &Vector3<f32>, x_goal: &Vector3<f32>) -> f32 {
    let y_goal = z_goal.cross(x_goal);
    let g = Matrix3::from_columns(&[*x_goal, y_goal, *z_goal]);
    let d = (frame.r - g).norm();
    2.0 * libm::asinf((d / (2.0 * core::f32::consts::SQRT_2)).min(1.0))
}

#[cfg(test)]
mod tests {
    use super::*;
    use twinarm_shared::JAKA_ZU3;

    fn solver() -> IkSolver {
        IkSolver::new(Chain::new(&JAKA_ZU3).unwrap(), IkConfig::default())
    }

    #[test]
    fn nan_far_and_out_of_limit_inputs_are_refused() {
        let s = solver();
        let home = JointVector::ZERO;
        assert_eq!(
            s.solve_pose(&PoseTarget::tool_down([f32::NAN, 0.4, 0.1], 0.0), &home),
            Err(IkError::TargetNotFinite)
        );
        assert_eq!(
            s.solve_pose(&PoseTarget::tool_down([1e30, 0.4, 0.1], 0.0), &home),
            Err(IkError::TargetOutOfRange)
        );
        assert_eq!(
            s.solve_position(&[0.1, 0.4, 0.1], Some(f32::INFINITY), &home),
            Err(IkError::TargetNotFinite)
        );
        let mut bad = home;
        bad.rad[2] = 4.0;
        assert_eq!(
            s.solve_position(&[0.1, 0.4, 0.1], None, &bad),
            Err(IkError::SeedOutsideLimits(2))
        );
        bad.rad[2] = f32::NAN;
        assert_eq!(
            s.step_pose(&mut IkState::new(bad), &PoseTarget::tool_down([0.1, 0.4, 0.1], 0.0)),
            Err(IkError::SeedNotFinite)
        );
    }

    #[test]
    fn an_unreachable_target_is_reported_unconverged_within_limits() {
        let s = solver();
        let r = s
            .solve_pose(&PoseTarget::tool_down([2.0, 0.0, 0.0], 0.0), &JointVector::ZERO)
            .unwrap();
        assert!(!r.converged);
        assert!(r.position_error_m > 1.0);
        assert!(s.chain().within_limits(&r.joints));
        assert_eq!(r.iterations, 0, "beyond the reach bound: no sweeps spent");
    }

    #[test]
    fn a_solve_that_finds_nothing_stops_at_its_sweep_budget() {
        // beyond reach within the tilt cone (the far corner of the picking
        // area, 30 cm up), a point by the base below the table and two high
        // above the base beside it: every start and the tilted search fail
        // (without the budget, such solves took up to 120 000 sweeps)
        let s = solver();
        let home = JointVector::from_rad([FRAC_PI_2, FRAC_PI_2, -FRAC_PI_2, FRAC_PI_2, FRAC_PI_2, 0.0]);
        let budget = u32::from(s.config().max_sweeps_per_solve);
        for p in [
            [-0.2433, 0.5462, 0.2995],
            [0.112, -0.127, -0.189],
            [-0.406, -0.155, 0.588],
            [0.487, -0.061, 0.564],
        ] {
            let r = s.solve_pose(&PoseTarget::tool_down(p, 0.0), &home).unwrap();
            assert!(!r.converged, "{p:?}: {r:?}");
            // a run stops at the first check past the budget: one sweep's arm sweeps over it at most
            assert!(r.iterations <= budget + ccd::ARM_SWEEPS, "{p:?}: {r:?}");
            assert!(r.iterations >= budget / 2, "{p:?}: {r:?}");
            assert!(s.chain().within_limits(&r.joints));
            let warm = s.solve_pose_warm(&PoseTarget::tool_down(p, 0.0), &home, false).unwrap();
            assert!(warm.iterations <= budget + ccd::ARM_SWEEPS, "{p:?}: {warm:?}");
        }
    }

    #[test]
    fn the_place_disc_from_home_starts_from_an_exact_closed_form_configuration() {
        // behind the base, seen from home over the picking area: CCD from
        // home gives up; of the closed-form tool-down configurations, those
        // that reach the target go before those stretched towards it (and a
        // stretched arm's two equal elbows are tried once), so the solve
        // converges from the first exact one in a sweep or two
        let s = solver();
        let home = JointVector::from_rad([FRAC_PI_2, FRAC_PI_2, -FRAC_PI_2, FRAC_PI_2, FRAC_PI_2, 0.0]);
        let g = s.tool_down.expect("the Zu3 is of the closed form's family");
        for p in [
            [0.0356, -0.5299, 0.0422],
            [-0.0232, -0.4655, 0.2144],
            [0.0143, -0.5360, 0.0687],
        ] {
            let pv = Vector3::from(p);
            let seeds = g.seeds(s.chain(), &pv);
            assert!(
                seeds.exact[..seeds.count].contains(&false),
                "{p:?}: a stretched configuration"
            );
            for (q, &exact) in seeds.joints().iter().zip(&seeds.exact) {
                let reaches = (s.chain().tcp(q).t - pv).norm() < 1e-4;
                assert_eq!(reaches, exact, "{p:?}: {q:?}");
            }
            let (starts, n) = s.starts(&home, &pv, true);
            let first_stretched = starts[1..n]
                .iter()
                .position(|q| (s.chain().tcp(q).t - pv).norm() > 1e-3);
            let last_exact = starts[1..n]
                .iter()
                .rposition(|q| (s.chain().tcp(q).t - pv).norm() < 1e-4);
            assert!(last_exact < first_stretched, "{p:?}: {:?}", &starts[..n]);
            let r = s.solve_pose(&PoseTarget::tool_down(p, 0.3), &home).unwrap();
            assert!(r.converged && !r.tilted, "{p:?}: {r:?}");
            // CCD from home (about 22 sweeps) and a sweep or two from the exact one
            assert!(r.iterations <= 32, "{p:?}: {r:?}");
        }
    }

    #[test]
    fn a_step_is_bounded_by_its_sweep_budget_and_warm_starts() {
        let s = solver();
        let target = PoseTarget::tool_down([0.05, 0.42, 0.08], 0.4);
        let mut state = IkState::new(JointVector::from_rad([
            FRAC_PI_2, FRAC_PI_2, -FRAC_PI_2, FRAC_PI_2, FRAC_PI_2, 0.0,
        ]));
        let first = s.step_pose(&mut state, &target).unwrap();
        let budget = u32::from(s.config().sweeps_per_step) * ccd::ARM_SWEEPS;
        assert!(first.iterations <= budget);
        let mut last = first;
        for _ in 0..20 {
            last = s.step_pose(&mut state, &target).unwrap();
        }
        assert!(last.converged, "{last:?}");
        assert!(last.position_error_m <= first.position_error_m);
    }

    #[test]
    fn a_corner_of_the_picking_area_needs_a_reported_tilt() {
        // docs/cell-facts.md, "Reach": (+-0.25, 0.55) is out of reach with the tool straight down
        let s = solver();
        let r = s
            .solve_pose(&PoseTarget::tool_down([0.25, 0.55, 0.04], 0.0), &JointVector::ZERO)
            .unwrap();
        assert!(r.converged, "{r:?}");
        assert!(
            r.tilted && r.tilt_rad > 0.0 && r.tilt_rad <= s.config().max_tilt_rad + 1e-4,
            "{r:?}"
        );
        let straight = IkSolver::new(
            *s.chain(),
            IkConfig {
                max_tilt_rad: 0.0,
                ..IkConfig::default()
            },
        );
        let r = straight
            .solve_pose(&PoseTarget::tool_down([0.25, 0.55, 0.04], 0.0), &JointVector::ZERO)
            .unwrap();
        assert!(!r.converged && !r.tilted);
    }

    #[test]
    fn position_only_ccd_regulates_the_end_joint_to_the_cube_yaw() {
        let s = solver();
        let home = JointVector::from_rad([FRAC_PI_2, FRAC_PI_2, -FRAC_PI_2, FRAC_PI_2, FRAC_PI_2, 0.0]);
        let r = s.solve_position(&[0.0, 0.45, 0.1], Some(0.7), &home).unwrap();
        assert!(r.converged, "{r:?}");
        let (yaw, _) = tool_yaw_and_tilt_rad(&s.chain().tcp(&r.joints).r);
        assert!(wrap_pi(yaw - 0.7).abs() < 1e-3, "{yaw}");
    }

    #[test]
    fn the_warm_solve_follows_a_vertical_line_from_its_seed_tilting_where_needed() {
        // a lift at the far corner of the picking area: vertical at first,
        // tilted higher up (the tool vertical is out of reach there)
        let s = solver();
        let home = JointVector::from_rad([FRAC_PI_2, FRAC_PI_2, -FRAC_PI_2, FRAC_PI_2, FRAC_PI_2, 0.0]);
        let target = |z: f32| PoseTarget::tool_down([0.2, 0.52, z], 0.0);
        let mut q = s.solve_pose(&target(0.03), &home).unwrap().joints;
        let (mut seen_straight, mut seen_tilted, mut tilted) = (false, false, false);
        for k in 1..=30 {
            let t = target(0.03 + 0.01 * k as f32);
            let warm = s.solve_pose_warm(&t, &q, tilted).unwrap();
            assert!(warm.converged, "z {}: {warm:?}", t.position_m[2]);
            // the same answer as the full solve wherever that converges from
            // the seed (to within the tolerances: within a few mm of the edge
            // of tool-down reach, the full solve starts from the closed form)
            let full = s.solve_pose(&t, &q).unwrap();
            if !warm.tilted {
                for (a, b) in warm.joints.rad.iter().zip(full.joints.rad.iter()) {
                    assert!((a - b).abs() < 2e-3, "z {}: {warm:?} vs {full:?}", t.position_m[2]);
                }
            }
            // continuous: no branch jump between neighbouring points
            for (a, b) in warm.joints.rad.iter().zip(q.rad.iter()) {
                assert!((a - b).abs() < 0.2, "z {}: {warm:?} from {q:?}", t.position_m[2]);
            }
            seen_straight |= !warm.tilted;
            seen_tilted |= warm.tilted;
            tilted = warm.tilted;
            q = warm.joints;
        }
        assert!(seen_straight && seen_tilted);
        // refused inputs as the full solve refuses them
        assert_eq!(
            s.solve_pose_warm(&PoseTarget::tool_down([f32::NAN, 0.4, 0.1], 0.0), &home, false),
            Err(IkError::TargetNotFinite)
        );
    }

    #[test]
    fn the_closed_form_tool_down_geometry_agrees_with_the_forward_kinematics() {
        let s = solver();
        let chain = *s.chain();
        let g = s.tool_down.expect("the Zu3 is of the closed form's family");
        let mut rng = 0x2545_f491_4f6c_dd1d_u64;
        let mut next = || {
            rng ^= rng << 13;
            rng ^= rng >> 7;
            rng ^= rng << 17;
            (rng >> 40) as f32 / (1u64 << 24) as f32
        };
        let mut checked = 0;
        for _ in 0..2000 {
            let wrist = if next() < 0.5 { 1.0 } else { -1.0 };
            let (q1, q2, q3) = (-3.0 + 6.0 * next(), -1.4 + 6.0 * next(), -3.0 + 6.0 * next());
            let q = JointVector::from_rad([q1, q2, q3, wrist * FRAC_PI_2 - q2 - q3, wrist * FRAC_PI_2, 0.0]);
            let q = into_limits(&chain, &q);
            let tcp = chain.tcp(&q);
            let (_, tilt) = tool_yaw_and_tilt_rad(&tcp.r);
            if !chain.within_limits(&q) || tilt > 1e-4 || tcp.t.z < -0.5 {
                continue;
            }
            checked += 1;
            // a tool-down configuration's TCP is within tool-down reach ...
            let e = g.excess_m(&tcp.t);
            assert!(e <= 1e-5, "{q:?}: excess {e}");
            // ... and the closed form finds that configuration among its seeds
            // (away from a stretched or folded elbow, where f32's acos is coarse)
            if libm::sinf(q.rad[2]).abs() < 0.05 {
                continue;
            }
            let seeds = g.seeds(&chain, &tcp.t);
            let found = seeds
                .joints()
                .iter()
                .any(|sd| (0..WRIST_YAW_JOINT).all(|i| wrap_pi(sd.rad[i] - q.rad[i]).abs() < 2e-3));
            assert!(found, "{q:?} not among {:?}", seeds.joints());
        }
        assert!(checked > 500, "{checked}");
        // the far corner of the picking area is beyond it (docs/cell-facts.md, "Reach": about 2 cm)
        let far = s.tool_down_excess_m(&[0.25, 0.55, 0.04]).unwrap();
        assert!(far > 0.005 && far < 0.04, "{far}");
        assert!(s.tool_down_excess_m(&[0.0, 0.45, 0.05]).unwrap() < -0.01);
    }

    #[test]
    fn at_the_edge_of_tool_down_reach_the_tool_stays_down_or_tilts_by_the_least() {
        // along the far edge of the picking area, the last point within
        // tool-down reach and the first beyond it (each within 1 mm of the edge)
        let s = solver();
        let home = JointVector::from_rad([FRAC_PI_2, FRAC_PI_2, -FRAC_PI_2, FRAC_PI_2, FRAC_PI_2, 0.0]);
        let at = |x: f32| [x, 0.55, 0.04];
        let mut x = 0.10;
        while s.tool_down_excess_m(&at(x + 0.0005)).unwrap() < -0.0002 {
            x += 0.0005;
        }
        let inside = s.solve_pose(&PoseTarget::tool_down(at(x), 0.3), &home).unwrap();
        assert!(inside.converged && !inside.tilted, "x {x}: {inside:?}");
        let mut x_out = x;
        while s.tool_down_excess_m(&at(x_out)).unwrap() < 0.0005 {
            x_out += 0.0005;
        }
        let out = s.solve_pose(&PoseTarget::tool_down(at(x_out), 0.3), &home).unwrap();
        assert!(out.converged && out.tilted, "x {x_out}: {out:?}");
        // wrist 0.25 m above the TCP: a millimetre of reach is about 0.25 degrees of tilt
        assert!(out.tilt_rad < 1.0_f32.to_radians(), "x {x_out}: {out:?}");
    }

    #[test]
    fn the_closed_form_least_tilt_is_the_least_ccd_reaches_and_costs_a_few_sweeps() {
        // beyond tool-down reach: the picking area's far corners and edge up
        // high, and the place disc up high (a stretched arm behind the base)
        let s = solver();
        let chain = *s.chain();
        let g = s.tool_down.expect("the Zu3 is of the closed form's family");
        let home = JointVector::from_rad([FRAC_PI_2, FRAC_PI_2, -FRAC_PI_2, FRAC_PI_2, FRAC_PI_2, 0.0]);
        let cone = s.config().max_tilt_rad;
        for p in [
            [0.25, 0.55, 0.04],
            [-0.25, 0.55, 0.04],
            [0.0, 0.55, 0.25],
            [0.2, 0.5, 0.28],
            [0.04, -0.5, 0.27],
        ] {
            let pv = Vector3::from(p);
            assert!(g.excess_m(&pv) > 0.0, "{p:?}");
            // the tilted configurations land on the target, tilted as the closed form says
            let (branches, n) = g.least_tilts(&pv, cone);
            assert!(n > 0, "{p:?}");
            let mut landed = 0;
            for b in &branches[..n] {
                let (qs, k) = g.tilted_seeds(&chain, &pv, b);
                for q in &qs[..k] {
                    let tcp = chain.tcp(q);
                    let (_, tilt) = tool_yaw_and_tilt_rad(&tcp.r);
                    if chain.within_limits(q) && (tcp.t - pv).norm() < 1e-4 {
                        assert!((tilt - b.theta.abs()).abs() < 1e-3, "{p:?}: tilt {tilt} for {b:?}");
                        landed += 1;
                    }
                }
            }
            assert!(landed > 0, "{p:?}");
            let target = PoseTarget::tool_down(p, 0.4);
            let r = s.solve_pose(&target, &home).unwrap();
            assert!(r.converged && r.tilted, "{p:?}: {r:?}");
            // a few polish sweeps, not whole CCD solves (the bisection of
            // the cone took a thousand arm sweeps and more)
            assert!(r.iterations <= 64, "{p:?}: {r:?}");
            // the CCD with its bisection of the cone (the fallback) ends no lower
            let ccd = s.solve(&home, |q| Goal::Pose(s.pose_goal(&target, q, cone)), &pv, 0);
            assert!(ccd.converged, "{p:?}: {ccd:?}");
            let ccd = s.least_tilt(&target, ccd);
            assert!(r.tilt_rad <= ccd.tilt_rad + 1e-3, "{p:?}: {r:?} vs CCD {ccd:?}");
            // and a cone a little below the closed form's tilt does not reach
            let below = (r.tilt_rad - 2e-3).max(0.0);
            let tight = s.solve(&home, |q| Goal::Pose(s.pose_goal(&target, q, below)), &pv, 0);
            assert!(!tight.converged, "{p:?}: {tight:?} below {r:?}");
        }
    }
}
