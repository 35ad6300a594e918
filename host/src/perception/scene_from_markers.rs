//! From detected markers to a scene: each marker's pose (planar PnP in the
//! camera, then the world through the extrinsics), its object's pose on the
//! table (x, y, yaw; refined on the reprojection error of the marker's
//! corners with the object standing upright on the table, z = 0), and the
//! checks that refuse an outlier with a reason. Each object has its box of
//! the cell: a cube the cube size, obstacle j its block size from the cell's
//! obstacle-block table ([`object_size_m`]), which the perceived scene's
//! obstacle carries (and so its height: the top face the marker is on, the
//! centre half the block's height below it). The checks: an id not in the map, an id
//! seen twice, a marker too small to trust, a pose that is not upright on
//! the table, off the table, or inside another object. Objects of the map
//! that were not seen are listed as missing, never guessed.

use core::f64::consts::{FRAC_PI_2, PI};
use core::fmt;

use nalgebra::{Matrix3, Vector2, Vector3};
use twinarm_shared::{CellSpec, Cube, Footprint, Obstacle, Scene};

use crate::perception::camera::CameraModel;
use crate::perception::detect::Detection;
use crate::perception::lm;
use crate::perception::marker_map::{MarkerEntry, MarkerMap, ObjectKind, ObjectRef, object_size_m};
use crate::perception::pose::{MarkerPose, solve_square_both};

/// Acceptance limits.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AcceptParams {
    /// Smallest side of a trusted marker in the image, pixels.
    pub min_marker_side_px: f64,
    /// Largest RMS corner reprojection error of an object's fit, pixels.
    pub max_reprojection_px: f64,
    /// Largest tilt of an object from upright, degrees.
    pub max_tilt_deg: f64,
    /// Largest height of an object's base above or below the table, metres.
    pub max_base_height_m: f64,
}

impl Default for AcceptParams {
    fn default() -> Self {
        Self {
            min_marker_side_px: 12.0,
            max_reprojection_px: 1.5,
            max_tilt_deg: 20.0,
            max_base_height_m: 0.02,
        }
    }
}

/// An object's pose on the table, measured.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct ObjectPose {
    /// The object.
    #[serde(skip)]
    pub object: ObjectRef,
    /// The marker it was measured by.
    pub marker_id: u16,
    /// Footprint centre, metres.
    pub xy_m: [f64; 2],
    /// Yaw, radians, reduced by the footprint's symmetry (a square's quarter turn).
    pub yaw_rad: f64,
    /// Yaw as the marker gives it, not reduced, radians.
    pub marker_yaw_rad: f64,
    /// RMS reprojection error of the corners after the fit, pixels.
    pub reprojection_px: f64,
    /// Shortest side of the marker in the image, pixels.
    pub marker_side_px: f64,
    /// The free (6-DOF) marker pose's object base height, metres (about 0 for a good one).
    pub pnp_base_height_m: f64,
    /// The free marker pose's tilt from upright, degrees.
    pub pnp_tilt_deg: f64,
    /// The object's box, x, y, z, metres (the cell's, for this object).
    pub size_m: [f64; 3],
    /// The box centre's height by the free marker pose: its base height and
    /// half its height (for a top marker, the top face less half the box), metres.
    pub centre_z_m: f64,
}

/// Why a marker was not used.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum RefusalReason {
    /// Its id is not in the marker map.
    UnknownId,
    /// The id was seen more than once.
    DuplicateId,
    /// Smaller than [`AcceptParams::min_marker_side_px`].
    TooSmall {
        /// Its shortest side, pixels.
        side_px: f64,
    },
    /// No pose could be computed (degenerate corners).
    NoPose,
    /// The free pose is not an object standing on the table.
    NotUpright {
        /// Tilt, degrees.
        tilt_deg: f64,
        /// Base height, metres.
        base_height_m: f64,
    },
    /// The fit leaves too large a reprojection error.
    PoorFit {
        /// RMS error, pixels.
        rms_px: f64,
    },
    /// The footprint is not wholly on the table.
    OffTable {
        /// Where, metres.
        xy_m: [f64; 2],
    },
    /// The footprint overlaps an object already accepted.
    InsideAnother(ObjectRef),
}

impl fmt::Display for RefusalReason {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Self::UnknownId => write!(f, "unknown id (not in the marker map)"),
            Self::DuplicateId => write!(f, "duplicate id (seen more than once)"),
            Self::TooSmall { side_px } => write!(f, "marker too small to trust ({side_px:.1} px side)"),
            Self::NoPose => write!(f, "no pose (degenerate corners)"),
            Self::NotUpright {
                tilt_deg,
                base_height_m,
            } => write!(
                f,
                "pose is not an object standing on the table (tilt {tilt_deg:.1} deg, base {:.1} mm from the table)",
                base_height_m * 1e3
            ),
            Self::PoorFit { rms_px } => write!(f, "corners fit poorly ({rms_px:.2} px RMS)"),
            Self::OffTable { xy_m } => write!(f, "pose off the table at ({:.3}, {:.3}) m", xy_m[0], xy_m[1]),
            Self::InsideAnother(o) => write!(f, "pose inside {o}"),
        }
    }
}

/// A marker that was not used, and why.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Refusal {
    /// The marker id as decoded.
    pub marker_id: u16,
    /// Its centre in the image, pixels.
    pub centre_px: [f64; 2],
    /// Why.
    pub reason: RefusalReason,
}

impl fmt::Display for Refusal {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "marker {} at ({:.0}, {:.0}) px refused: {}",
            self.marker_id, self.centre_px[0], self.centre_px[1], self.reason
        )
    }
}

/// What perception made of one image.
#[derive(Clone, Debug, PartialEq)]
pub struct Perceived {
    /// The scene: the accepted cubes (by id) and obstacles (by index).
    pub scene: Scene,
    /// Every accepted object's measured pose.
    pub objects: Vec<ObjectPose>,
    /// Markers not used.
    pub refused: Vec<Refusal>,
    /// Objects of the map not seen (or whose marker was refused).
    pub missing: Vec<ObjectRef>,
}

/// Reduces `yaw` by the symmetry of a footprint of size `x` by `y`: a square
/// repeats every quarter turn (into [-pi/4, pi/4)), a rectangle every half
/// turn (into [-pi/2, pi/2)), as the scene generator draws them.
pub fn reduce_yaw(yaw: f64, size_x: f64, size_y: f64) -> f64 {
    let period = if (size_x - size_y).abs() < 1e-9 { FRAC_PI_2 } else { PI };
    (yaw + period / 2.0).rem_euclid(period) - period / 2.0
}

/// Smallest difference of two yaws under the symmetry of `reduce_yaw`.
pub fn yaw_difference(a: f64, b: f64, size_x: f64, size_y: f64) -> f64 {
    reduce_yaw(a - b, size_x, size_y).abs()
}

/// The world corners of `marker` for an object at (`x`, `y`, `yaw`) standing on the table.
fn corners_world(marker: &MarkerEntry, x: f64, y: f64, yaw: f64) -> [Vector3<f64>; 4] {
    let (s, c) = yaw.sin_cos();
    let r = Matrix3::new(c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0);
    marker
        .corners_marker()
        .map(|m| r * marker.marker_to_object(m) + Vector3::new(x, y, 0.0))
}

fn fit_residuals(
    camera: &CameraModel,
    marker: &MarkerEntry,
    obs: &[Vector2<f64>; 4],
    p: &[f64; 3],
) -> Option<Vec<f64>> {
    let mut r = Vec::with_capacity(8);
    for (w, o) in corners_world(marker, p[0], p[1], p[2]).iter().zip(obs) {
        let px = camera.project(*w)?;
        r.push(px.x - o.x);
        r.push(px.y - o.y);
    }
    Some(r)
}

/// The pose of the object carrying `marker`, from one detection.
fn object_pose(
    camera: &CameraModel,
    cell: &CellSpec,
    marker: &MarkerEntry,
    d: &Detection,
    params: &AcceptParams,
) -> Result<ObjectPose, RefusalReason> {
    let side_px = d.min_side_px();
    if side_px < params.min_marker_side_px {
        return Err(RefusalReason::TooSmall { side_px });
    }
    let normalized = d
        .corners_normalized
        .unwrap_or_else(|| d.corners_px.map(|p| camera.undistort_px(p)));
    let poses = solve_square_both(marker.side_m, &normalized).ok_or(RefusalReason::NoPose)?;
    // of IPPE's two poses, the upright one when both fit (the planar
    // ambiguity of a small marker), else the better fit
    let upright = |mp: &MarkerPose| {
        let cm = mp.camera_from_marker;
        let r_wm = camera.world_from_camera * cm.rotation;
        let p_wm = camera.world_from_camera * cm.translation + camera.position_m;
        let r_wo = r_wm * marker.face.object_from_marker().transpose();
        let p_wo = p_wm - r_wo * Vector3::from(marker.offset_m);
        let tilt_deg = r_wo[(2, 2)].clamp(-1.0, 1.0).acos().to_degrees();
        (r_wo, p_wo, tilt_deg)
    };
    let candidates = poses.map(|p| (upright(&p), p.rms_normalized));
    let best_rms = candidates[0].1;
    let (r_wo, p_wo, tilt_deg) = candidates
        .iter()
        .filter(|(_, e)| *e <= 4.0 * best_rms + 1e-9 / camera.intrinsics.fx_px)
        .map(|(u, _)| *u)
        .min_by(|a, b| a.2.total_cmp(&b.2))
        .unwrap_or(candidates[0].0);
    let base_height_m = p_wo.z;
    if tilt_deg > params.max_tilt_deg || base_height_m.abs() > params.max_base_height_m {
        return Err(RefusalReason::NotUpright {
            tilt_deg,
            base_height_m,
        });
    }
    let yaw0 = r_wo[(1, 0)].atan2(r_wo[(0, 0)]);
    let (fit, cost) = lm::minimize(
        [p_wo.x, p_wo.y, yaw0],
        |p| fit_residuals(camera, marker, &d.corners_px, p),
        40,
    )
    .ok_or(RefusalReason::NoPose)?;
    let rms_px = (cost / 4.0).sqrt();
    if rms_px > params.max_reprojection_px {
        return Err(RefusalReason::PoorFit { rms_px });
    }
    let size_m = object_size_m(cell, marker.object_ref());
    let [sx, sy, sz] = size_m;
    Ok(ObjectPose {
        object: marker.object_ref(),
        marker_id: marker.id,
        xy_m: [fit[0], fit[1]],
        yaw_rad: reduce_yaw(fit[2], sx, sy),
        marker_yaw_rad: (fit[2] + PI).rem_euclid(2.0 * PI) - PI,
        reprojection_px: rms_px,
        marker_side_px: side_px,
        pnp_base_height_m: base_height_m,
        pnp_tilt_deg: tilt_deg,
        size_m,
        centre_z_m: base_height_m + sz / 2.0,
    })
}

fn footprint(o: &ObjectPose) -> Footprint {
    let [sx, sy, _] = o.size_m;
    Footprint {
        xy_m: [o.xy_m[0] as f32, o.xy_m[1] as f32],
        half_m: [(sx / 2.0) as f32, (sy / 2.0) as f32],
        yaw_rad: o.yaw_rad as f32,
    }
}

/// The scene of measured `objects` (in their order): the cubes by id, the
/// obstacles with their sizes from `cell`'s obstacle-block table.
pub fn scene_of(objects: &[ObjectPose], cell: &CellSpec) -> Scene {
    let mut scene = Scene::default();
    for p in objects {
        let xy_m = [p.xy_m[0] as f32, p.xy_m[1] as f32];
        let yaw_rad = p.yaw_rad as f32;
        // capacity: the map holds at most MAX_MARKERS; a scene file past the
        // scene's capacity keeps the first ones, the rest are reported missing
        let _ = match p.object.kind {
            ObjectKind::Cube => scene
                .cubes
                .push(Cube {
                    id: p.object.index,
                    xy_m,
                    yaw_rad,
                })
                .map_err(|_| ()),
            ObjectKind::Obstacle => scene
                .obstacles
                .push(Obstacle {
                    xy_m,
                    yaw_rad,
                    // the table's size (the cell's when it does not list it)
                    size_m: cell.listed_obstacle_size_m(usize::from(p.object.index)),
                })
                .map_err(|_| ()),
        };
    }
    scene
}

/// The objects of several views of one scene in one list, ordered by object:
/// each object as the first view that accepted it measured it; an object a
/// later view puts into one already listed is left out.
pub fn merge_views(views: &[Perceived]) -> Vec<ObjectPose> {
    let mut out: Vec<ObjectPose> = Vec::new();
    for p in views.iter().flat_map(|v| &v.objects) {
        let fp = footprint(p);
        if !out.iter().any(|o| o.object == p.object || footprint(o).overlaps(&fp)) {
            out.push(*p);
        }
    }
    out.sort_by_key(|p| p.object);
    out
}

/// Turns `detections` made in `camera`'s image into a scene, per `map` and `cell`.
pub fn perceive(
    detections: &[Detection],
    camera: &CameraModel,
    map: &MarkerMap,
    cell: &CellSpec,
    params: &AcceptParams,
) -> Perceived {
    let mut refused = Vec::new();
    let refuse = |d: &Detection, reason| Refusal {
        marker_id: d.id,
        centre_px: [d.centre_px().x, d.centre_px().y],
        reason,
    };
    let mut measured: Vec<ObjectPose> = Vec::new();
    for d in detections {
        let Some(entry) = map.by_id(d.id) else {
            refused.push(refuse(d, RefusalReason::UnknownId));
            continue;
        };
        if detections.iter().filter(|o| o.id == d.id).count() > 1 {
            refused.push(refuse(d, RefusalReason::DuplicateId));
            continue;
        }
        match object_pose(camera, cell, entry, d, params) {
            Ok(p) => measured.push(p),
            Err(reason) => refused.push(refuse(d, reason)),
        }
    }
    // best fits first: of two overlapping objects the worse fit is refused
    measured.sort_by(|a, b| a.reprojection_px.total_cmp(&b.reprojection_px));
    let mut accepted: Vec<ObjectPose> = Vec::new();
    for p in measured {
        let fp = footprint(&p);
        let centre_px = map
            .by_id(p.marker_id)
            .and_then(|e| {
                let w = corners_world(e, p.xy_m[0], p.xy_m[1], p.marker_yaw_rad);
                let s: Vector3<f64> = w.iter().sum::<Vector3<f64>>() / 4.0;
                camera.project(s)
            })
            .map_or([0.0, 0.0], |c| [c.x, c.y]);
        let refusal = |reason| Refusal {
            marker_id: p.marker_id,
            centre_px,
            reason,
        };
        if !fp.corners().iter().all(|c| cell.table.contains(*c)) {
            refused.push(refusal(RefusalReason::OffTable { xy_m: p.xy_m }));
            continue;
        }
        if let Some(o) = accepted.iter().find(|o| footprint(o).overlaps(&fp)) {
            refused.push(refusal(RefusalReason::InsideAnother(o.object)));
            continue;
        }
        accepted.push(p);
    }
    accepted.sort_by_key(|p| p.object);
    let scene = scene_of(&accepted, cell);
    let missing = map
        .markers
        .iter()
        .map(MarkerEntry::object_ref)
        .filter(|o| !accepted.iter().any(|p| p.object == *o))
        .collect();
    Perceived {
        scene,
        objects: accepted,
        refused,
        missing,
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

    use super::*;
    use crate::perception::camera::named_or_file;
    use crate::perception::marker_map::builtin;
    use twinarm_shared::PAPER_CELL;

    /// The detection a perfect detector makes of `id` on its object at (x, y, yaw).
    fn seen(cam: &CameraModel, map: &MarkerMap, id: u16, x: f64, y: f64, yaw: f64) -> Detection {
        let e = map.by_id(id).unwrap();
        let corners_px = corners_world(e, x, y, yaw).map(|w| cam.project(w).unwrap());
        Detection {
            id,
            corners_px,
            corners_normalized: None,
            corrected_bits: 0,
            refined: true,
        }
    }

    fn setup() -> (CameraModel, MarkerMap) {
        (named_or_file("front").unwrap(), builtin(&PAPER_CELL).unwrap())
    }

    #[test]
    fn yaw_is_reduced_by_the_footprints_symmetry() {
        let q = FRAC_PI_2;
        assert!((reduce_yaw(0.3 + q, 1.0, 1.0) - 0.3).abs() < 1e-12);
        assert!((reduce_yaw(-0.3 - 3.0 * q, 1.0, 1.0) + 0.3).abs() < 1e-12);
        assert!((reduce_yaw(0.3 + PI, 1.0, 2.0) - 0.3).abs() < 1e-12);
        assert!(reduce_yaw(core::f64::consts::FRAC_PI_4, 1.0, 1.0) < 0.0);
        assert!(yaw_difference(0.78, -0.78, 1.0, 1.0) < 0.02);
    }

    #[test]
    fn exact_corners_give_the_exact_pose_and_the_rest_is_missing() {
        let (cam, map) = setup();
        let d = [
            seen(&cam, &map, 0, 0.1, 0.38, 1.2),
            seen(&cam, &map, 40, -0.1, 0.45, 0.0),
        ];
        let p = perceive(&d, &cam, &map, &PAPER_CELL, &AcceptParams::default());
        assert!(p.refused.is_empty(), "{:?}", p.refused);
        assert_eq!(p.scene.cubes.len(), 1);
        let c = p.scene.cubes[0];
        assert!((f64::from(c.xy_m[0]) - 0.1).abs() < 1e-6 && (f64::from(c.xy_m[1]) - 0.38).abs() < 1e-6);
        // 1.2 rad reduced by the quarter turn
        assert!((f64::from(c.yaw_rad) - (1.2 - FRAC_PI_2)).abs() < 1e-6, "{}", c.yaw_rad);
        assert_eq!(p.scene.obstacles.len(), 1);
        // 7 cubes, 6 obstacles, 2 seen
        assert_eq!(p.missing.len(), 11);
        assert!(p.missing.contains(&ObjectRef {
            kind: ObjectKind::Obstacle,
            index: 1
        }));
        assert!(
            p.objects
                .iter()
                .all(|o| o.pnp_tilt_deg < 1.0 && o.pnp_base_height_m.abs() < 1e-4)
        );
    }

    #[test]
    fn unknown_and_duplicate_ids_are_refused() {
        let (cam, map) = setup();
        let mut unknown = seen(&cam, &map, 1, 0.0, 0.5, 0.0);
        unknown.id = 20;
        let d = [
            unknown,
            seen(&cam, &map, 3, 0.0, 0.40, 0.0),
            seen(&cam, &map, 3, 0.2, 0.40, 0.0),
        ];
        let p = perceive(&d, &cam, &map, &PAPER_CELL, &AcceptParams::default());
        assert!(p.scene.cubes.is_empty());
        let reasons: Vec<String> = p.refused.iter().map(|r| r.to_string()).collect();
        assert!(reasons[0].starts_with("marker 20 at (") && reasons[0].ends_with("unknown id (not in the marker map)"));
        assert!(reasons[1].contains("marker 3") && reasons[1].contains("duplicate id"));
        assert!(reasons[2].contains("duplicate id"));
    }

    #[test]
    fn a_too_small_marker_is_refused() {
        let (cam, map) = setup();
        let mut d = seen(&cam, &map, 2, 0.0, 0.45, 0.3);
        let c = d.centre_px();
        d.corners_px = d.corners_px.map(|p| c + (p - c) * (8.0 / d.min_side_px()));
        let p = perceive(&[d], &cam, &map, &PAPER_CELL, &AcceptParams::default());
        assert!(
            matches!(p.refused[0].reason, RefusalReason::TooSmall { .. }),
            "{:?}",
            p.refused
        );
        assert!(
            p.refused[0]
                .to_string()
                .contains("marker too small to trust (8.0 px side)")
        );
    }

    #[test]
    fn poses_off_the_table_inside_another_or_not_upright_are_refused() {
        let (cam, map) = setup();
        // off the table: the footprint crosses y = 0.6
        let p = perceive(
            &[seen(&cam, &map, 0, 0.0, 0.595, 0.0)],
            &cam,
            &map,
            &PAPER_CELL,
            &AcceptParams::default(),
        );
        assert!(
            matches!(p.refused[0].reason, RefusalReason::OffTable { .. }),
            "{:?}",
            p.refused
        );
        // cube 5 standing inside obstacle 0
        let d = [
            seen(&cam, &map, 40, -0.1, 0.45, 0.0),
            seen(&cam, &map, 5, -0.1, 0.45, 0.3),
        ];
        let p = perceive(&d, &cam, &map, &PAPER_CELL, &AcceptParams::default());
        assert_eq!(p.scene.obstacles.len() + p.scene.cubes.len(), 1);
        assert!(p.refused[0].to_string().contains("pose inside"), "{:?}", p.refused);
        // a marker tilted 45 degrees (a cube lying on its side)
        let e = map.by_id(4).unwrap();
        let tilt = nalgebra::Rotation3::from_euler_angles(45f64.to_radians(), 0.0, 0.0).into_inner();
        let corners_px = e
            .corners_marker()
            .map(|m| cam.project(tilt * m + Vector3::new(0.0, 0.45, 0.04)).unwrap());
        let d = Detection {
            id: 4,
            corners_px,
            corners_normalized: None,
            corrected_bits: 0,
            refined: true,
        };
        let p = perceive(&[d], &cam, &map, &PAPER_CELL, &AcceptParams::default());
        assert!(
            matches!(p.refused[0].reason, RefusalReason::NotUpright { .. }),
            "{:?}",
            p.refused
        );
    }

    #[test]
    fn an_obstacle_of_its_own_size_is_perceived_with_that_size_and_height() {
        let (cam, map) = setup();
        // obstacle 4: the shipped table's 0.042 x 0.042 x 0.072 m block, marker 44
        let d = [
            seen(&cam, &map, 44, 0.05, 0.42, 0.3),
            seen(&cam, &map, 40, -0.12, 0.45, 0.0),
        ];
        let p = perceive(&d, &cam, &map, &PAPER_CELL, &AcceptParams::default());
        assert!(p.refused.is_empty(), "{:?}", p.refused);
        assert_eq!(p.scene.obstacles.len(), 2);
        // obstacle 0 is the cell's block; obstacle 4 carries its own size
        assert_eq!(p.scene.obstacles[0].size_m, None);
        assert_eq!(p.scene.obstacles[1].size_m, Some([0.042, 0.042, 0.072]));
        let o4 = p.objects.iter().find(|o| o.marker_id == 44).unwrap();
        assert_eq!(o4.size_m, object_size_m(&PAPER_CELL, o4.object));
        assert!((o4.centre_z_m - 0.036).abs() < 1e-4, "{}", o4.centre_z_m);
        let o0 = p.objects.iter().find(|o| o.marker_id == 40).unwrap();
        assert!((o0.centre_z_m - 0.045).abs() < 1e-4, "{}", o0.centre_z_m);
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig::with_cases(64))]

        /// Reference: the block drawn, its size from the table and its
        /// pose; perfect corners of its top marker give both back.
        #[test]
        fn a_block_of_any_size_is_perceived_at_its_pose_with_its_size(
            sx in 0.03_f32..0.075,
            sy in 0.03_f32..0.075,
            sz in 0.05_f32..0.09,
            x in -0.2_f64..0.2,
            y in 0.38_f64..0.52,
            yaw in -1.5_f64..1.5,
            index in 0_u8..8,
        ) {
            let cell = CellSpec {
                obstacle_blocks: twinarm_shared::ObstacleBlocks::new(&[twinarm_shared::ObstacleBlock {
                    index,
                    size_m: [sx, sy, sz],
                }]),
                ..PAPER_CELL
            };
            let (cam, shipped) = setup();
            let side_m = 0.75 * f64::from(sx.min(sy));
            let map = MarkerMap {
                dictionary: shipped.dictionary.clone(),
                markers: vec![MarkerEntry {
                    id: 40,
                    object: ObjectKind::Obstacle,
                    index,
                    side_m,
                    face: crate::perception::marker_map::Face::Top,
                    offset_m: [0.0, 0.0, f64::from(sz)],
                }],
            };
            let p = perceive(&[seen(&cam, &map, 40, x, y, yaw)], &cam, &map, &cell, &AcceptParams::default());
            proptest::prop_assert!(p.refused.is_empty(), "{:?}", p.refused);
            let o = p.scene.obstacles[0];
            proptest::prop_assert_eq!(o.size_m, Some([sx, sy, sz]));
            proptest::prop_assert!((f64::from(o.xy_m[0]) - x).abs() < 1e-5 && (f64::from(o.xy_m[1]) - y).abs() < 1e-5);
            let dyaw = yaw_difference(f64::from(o.yaw_rad), yaw, f64::from(sx), f64::from(sy));
            proptest::prop_assert!(dyaw < 1e-4, "{}", dyaw);
            proptest::prop_assert!((p.objects[0].centre_z_m - f64::from(sz) / 2.0).abs() < 1e-4);
        }
    }

    #[test]
    fn corner_noise_moves_a_cube_by_less_than_a_millimetre() {
        let (cam, map) = setup();
        let mut d = seen(&cam, &map, 6, 0.22, 0.37, -0.5);
        // a tenth of a pixel on every corner, in different directions
        for (k, p) in d.corners_px.iter_mut().enumerate() {
            let a = k as f64 * 1.9;
            *p += Vector2::new(a.cos(), a.sin()) * 0.1;
        }
        let p = perceive(&[d], &cam, &map, &PAPER_CELL, &AcceptParams::default());
        let c = p.scene.cubes[0];
        let e = ((f64::from(c.xy_m[0]) - 0.22).powi(2) + (f64::from(c.xy_m[1]) - 0.37).powi(2)).sqrt();
        assert!(e < 1e-3, "{e}");
    }
}
