//! The twin's link shapes against the real robot: every point of the convex
//! hull of each official JAKA Zu3 link mesh (`assets/robot/zu3_link_hulls.json`)
//! lies inside that link's collision box, in the built-in model and in the
//! shipped robot file; and what the cover costs, as the boxes' volume over
//! the hulls'.
//!
//! Each link has one box, and a box is convex: a convex shape that holds
//! every vertex of a convex hull holds the whole hull (its facets and
//! inside), so the vertices are the whole test. (A link covered by a union of
//! shapes would need points on the hull's facets as well.)

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::path::Path;

use twinarm_shared::{JAKA_ZU3, LINK_COUNT, RobotModel};

struct Hull {
    points_m: Vec<[f32; 3]>,
    volume_m3: f64,
}

fn hulls() -> Vec<Hull> {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../assets/robot/zu3_link_hulls.json");
    let text = std::fs::read_to_string(&path).unwrap();
    let json: serde_json::Value = serde_json::from_str(&text).unwrap();
    (0..LINK_COUNT)
        .map(|k| {
            let link = &json["links"][format!("Link_{k}")];
            let points_m: Vec<[f32; 3]> = link["hull_m"]
                .as_array()
                .unwrap()
                .iter()
                .map(|p| {
                    let p = p.as_array().unwrap();
                    assert_eq!(p.len(), 3);
                    [0, 1, 2].map(|i| p[i].as_f64().unwrap() as f32)
                })
                .collect();
            assert_eq!(
                points_m.len(),
                link["hull_points"].as_u64().unwrap() as usize,
                "Link_{k}"
            );
            Hull {
                points_m,
                volume_m3: link["hull_volume_m3"].as_f64().unwrap(),
            }
        })
        .collect()
}

fn shipped_model() -> RobotModel {
    twinarm_host::robot_file::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("../assets/robot/jaka_zu3.toml"))
        .unwrap()
}

/// The largest signed distance of a hull point to its link's box (<= 0: inside).
fn worst_per_link(model: &RobotModel, hulls: &[Hull]) -> Vec<(f32, [f32; 3])> {
    model
        .link_boxes
        .iter()
        .zip(hulls)
        .map(|(b, h)| {
            h.points_m
                .iter()
                .map(|p| (b.signed_distance_m(p), *p))
                .fold((f32::NEG_INFINITY, [0.0; 3]), |a, x| if x.0 > a.0 { x } else { a })
        })
        .collect()
}

#[test]
fn every_hull_point_of_every_link_is_inside_its_box() {
    let hulls = hulls();
    for (name, model) in [("built-in", JAKA_ZU3), ("robot file", shipped_model())] {
        let worst = worst_per_link(&model, &hulls);
        for (k, (d, p)) in worst.iter().enumerate() {
            println!(
                "{name}: Link_{k}: {} hull points, worst {:+.2} mm (at {:?} m)",
                hulls[k].points_m.len(),
                d * 1e3,
                p
            );
        }
        for (k, (d, p)) in worst.iter().enumerate() {
            assert!(
                *d <= 0.0,
                "{name}: Link_{k}: hull point {p:?} is {:.2} mm outside its box",
                d * 1e3
            );
        }
    }
}

#[test]
fn the_old_skeleton_geometry_would_fail_this_test() {
    // the test can fail: a box drawn around the line between joint 2 and
    // joint 3 (where the upper arm was assumed to be) misses the real tube
    let hulls = hulls();
    let mut model = JAKA_ZU3;
    model.link_boxes[2].min_m = [-0.047, -0.047, -0.047];
    model.link_boxes[2].max_m = [0.295, 0.047, 0.047];
    let (d, _) = worst_per_link(&model, &hulls)[2];
    assert!(
        d > 0.1,
        "the skeleton box should leave the tube about 0.13 m out, got {d}"
    );
}

#[test]
fn the_boxes_cost_at_most_two_hull_volumes_each() {
    let hulls = hulls();
    let mut total_box = 0.0;
    let mut total_hull = 0.0;
    for (k, (b, h)) in JAKA_ZU3.link_boxes.iter().zip(&hulls).enumerate() {
        let [hx, hy, hz] = b.half_extents_m();
        let volume = 8.0 * f64::from(hx) * f64::from(hy) * f64::from(hz);
        let ratio = volume / h.volume_m3;
        println!(
            "Link_{k}: box {:.6} m3, hull {:.6} m3, ratio {ratio:.3}",
            volume, h.volume_m3
        );
        // a box holding the hull cannot be smaller than it
        assert!(ratio >= 1.0, "Link_{k}: box smaller than the hull ({ratio:.3})");
        assert!(ratio <= 2.0, "Link_{k}: box costs {ratio:.3} hull volumes");
        total_box += volume;
        total_hull += h.volume_m3;
    }
    println!("all links: ratio {:.3}", total_box / total_hull);
}

#[test]
fn the_real_upper_arm_never_reaches_the_base_box_whatever_the_shoulder_does() {
    // why the twin leaves Link_2 against Link_0 out (twin::self_collision):
    // joints 1 and 2 alone place Link_2 against Link_0. The base's box lies
    // inside the upright cylinder about joint 1's axis through its corners,
    // and a point's distance to that cylinder does not change as joint 1
    // turns; so sweeping joint 2 alone (every 0.002 rad: no point moves more
    // than 0.002 rad x 0.35 m = 0.7 mm between samples) bounds every
    // configuration. No hull point of the real upper arm comes within the
    // link margin of it.
    use twinarm_host::twin::TwinConfig;
    use twinarm_rt_core::{Chain, Iso};
    use twinarm_shared::JointVector;

    assert_eq!(twinarm_host::twin::self_collision::NEVER_MEET, [(0, 2)]);
    let hull = &hulls()[2];
    let chain = Chain::new(&JAKA_ZU3).unwrap();
    let base = Iso::from_origin(&JAKA_ZU3.base);
    let [bx, by, _] = JAKA_ZU3.link_boxes[0].max_m;
    let [ax, ay, z_low] = JAKA_ZU3.link_boxes[0].min_m;
    let z_high = JAKA_ZU3.link_boxes[0].max_m[2];
    // joint 1's axis is the z axis of the base frame (joint_1's origin is straight above it)
    assert_eq!(JAKA_ZU3.joints[0].origin.xyz_m[..2], [0.0, 0.0]);
    let radius = bx.abs().max(ax.abs()).hypot(by.abs().max(ay.abs()));
    let margin = TwinConfig::default().link_margin_m;
    let step_rad = 0.002;
    let reach_m = hull
        .points_m
        .iter()
        .map(|p| nalgebra::Vector3::from(*p).norm())
        .fold(0.0, f32::max);
    assert!(reach_m < 0.35, "{reach_m}");
    let (lower, upper) = (JAKA_ZU3.joints[1].lower_rad, JAKA_ZU3.joints[1].upper_rad);
    let mut least = f32::INFINITY;
    let mut q2 = lower;
    while q2 <= upper + step_rad {
        let f = chain.forward(&JointVector::from_rad([0.0, q2.min(upper), 0.0, 0.0, 0.0, 0.0]));
        let link2 = f.joints[1];
        for p in &hull.points_m {
            let world = link2.r * nalgebra::Vector3::from(*p) + link2.t;
            let b = base.r.transpose() * (world - base.t);
            let dr = (b.x.hypot(b.y) - radius).max(0.0);
            let dz = (z_low - b.z).max(b.z - z_high).max(0.0);
            least = least.min(dr.hypot(dz));
        }
        q2 += step_rad;
    }
    let between_samples_m = step_rad * 0.35;
    println!(
        "Link_2 hull to the base's cylinder, least over joint 2's range: {:.1} mm",
        least * 1e3
    );
    assert!(
        least - between_samples_m > margin,
        "the real upper arm comes {:.1} mm from the base",
        least * 1e3
    );
}
