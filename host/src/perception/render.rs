//! Synthetic camera images of a scene: each pixel's ray is cast through the
//! camera model (distortion included) onto the table, the cubes and the
//! obstacles (each block at its own size,
//! [`twinarm_shared::Obstacle::size_in`]; ArUco markers printed on them, bits
//! from the dictionary, a top marker on the block's own top face), and
//! shaded with seeded lighting; pixels that straddle an edge are
//! supersampled so that marker corners land where the geometry puts them.
//! Blur and sensor noise follow ([`super::sensor`]). Deterministic: equal
//! inputs and seed give equal images.
//!
//! Only tests, the demo and the benchmark use this module; the detector
//! never does.

use image::RgbImage;
use nalgebra::{Vector2, Vector3};
use twinarm_shared::{CellSpec, Scene};

use crate::perception::camera::CameraModel;
use crate::perception::dictionary::Dictionary;
use crate::perception::marker_map::{Face, MarkerEntry, MarkerMap, ObjectKind, ObjectRef};
use crate::perception::sensor;
use crate::sampling::SplitMix64;

/// How to render.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RenderOptions {
    /// Seed of the lighting, texture, occluder and noise.
    pub seed: u64,
    /// Standard deviation of the sensor noise, grey levels (0..255).
    pub noise_sigma: f64,
    /// Standard deviation of the Gaussian blur, pixels (0 for none).
    pub blur_sigma_px: f64,
    /// How much the lighting varies with the seed (0: fixed, 1: full).
    pub lighting_variation: f64,
    /// Put a part of the arm (a capsule) over the area the camera looks at.
    pub occlusion: bool,
    /// Samples per axis in pixels that straddle an edge.
    pub supersample: u32,
}

impl Default for RenderOptions {
    fn default() -> Self {
        Self {
            seed: 1,
            noise_sigma: 2.0,
            blur_sigma_px: 0.6,
            lighting_variation: 1.0,
            occlusion: false,
            supersample: 4,
        }
    }
}

/// An upright box on the table: footprint centre, yaw, size, and its marker.
#[derive(Clone, Copy, Debug)]
struct Block {
    xy_m: [f64; 2],
    cos_sin: [f64; 2],
    half_m: [f64; 2],
    height_m: f64,
    albedo: [f64; 3],
    marker: Option<MarkerEntry>,
}

/// A capsule: the occluding arm link.
#[derive(Clone, Copy, Debug)]
struct Capsule {
    a: Vector3<f64>,
    b: Vector3<f64>,
    radius_m: f64,
}

#[derive(Clone, Copy, Debug)]
struct Lighting {
    to_light: Vector3<f64>,
    ambient: f64,
    diffuse: f64,
    spot_xy_m: [f64; 2],
    falloff: f64,
    gain: f64,
}

/// What a ray hit: a label (equal labels = no edge between two samples) and
/// the shaded colour.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Sample {
    label: u32,
    rgb: [f64; 3],
}

const LABEL_FLOOR: u32 = 0;
const LABEL_TABLE: u32 = 1;
const LABEL_ARM: u32 = 2;

const INK: f64 = 0.05;
const PAPER: f64 = 0.92;
const WOOD: [f64; 3] = [0.80, 0.64, 0.44];
const OBSTACLE_PAINT: [f64; 3] = [0.30, 0.42, 0.68];
const TABLE: [f64; 3] = [0.56, 0.56, 0.53];
const FLOOR: [f64; 3] = [0.22, 0.22, 0.24];
const ARM: [f64; 3] = [0.85, 0.86, 0.88];

/// The renderer of one scene for one camera.
struct World<'a> {
    cell: &'a CellSpec,
    dictionary: &'a Dictionary,
    blocks: Vec<Block>,
    arm: Option<Capsule>,
    light: Lighting,
    texture_seed: u64,
}

/// Renders `scene` as `camera` sees it, markers per `markers`.
pub fn render(
    scene: &Scene,
    cell: &CellSpec,
    camera: &CameraModel,
    markers: &MarkerMap,
    options: &RenderOptions,
) -> RgbImage {
    let world = World::new(scene, cell, camera, markers, options);
    let (w, h) = camera.size_px();
    let (wu, hu) = (w as usize, h as usize);
    // samples at the pixel corners (u - 0.5, v - 0.5), shared by four pixels
    let corners = parallel_rows(hu + 1, |v| {
        (0..=wu)
            .map(|u| world.sample(camera, Vector2::new(u as f64 - 0.5, v as f64 - 0.5)))
            .collect::<Vec<_>>()
    });
    let ss = options.supersample.clamp(1, 16) as usize;
    let rows = parallel_rows(hu, |v| {
        let mut row = Vec::with_capacity(wu);
        for u in 0..wu {
            let c = [
                corners[v][u],
                corners[v][u + 1],
                corners[v + 1][u],
                corners[v + 1][u + 1],
            ];
            let uniform = c.iter().all(|s| s.label == c[0].label);
            let rgb = if uniform {
                avg(c.iter().map(|s| s.rgb), 4)
            } else {
                let mut samples = Vec::with_capacity(ss * ss);
                for j in 0..ss {
                    for i in 0..ss {
                        let px = Vector2::new(
                            u as f64 - 0.5 + (i as f64 + 0.5) / ss as f64,
                            v as f64 - 0.5 + (j as f64 + 0.5) / ss as f64,
                        );
                        samples.push(world.sample(camera, px).rgb);
                    }
                }
                avg(samples.into_iter(), ss * ss)
            };
            row.push(rgb);
        }
        row
    });
    let mut planes = sensor::Planes::new(w, h);
    for (v, row) in rows.iter().enumerate() {
        for (u, rgb) in row.iter().enumerate() {
            for (k, value) in rgb.iter().enumerate() {
                planes.set(k, u, v, (*value * 255.0) as f32);
            }
        }
    }
    sensor::blur(&mut planes, options.blur_sigma_px);
    sensor::add_noise(&mut planes, options.noise_sigma, options.seed ^ 0x006E_6F69_7365);
    planes.to_rgb()
}

fn avg(it: impl Iterator<Item = [f64; 3]>, n: usize) -> [f64; 3] {
    let mut s = [0.0; 3];
    for c in it {
        for k in 0..3 {
            s[k] += c[k];
        }
    }
    s.map(|v| v / n as f64)
}

/// The markers of `scene` that `camera` sees whole: every corner and the
/// centre in the image (10 px in from the border) and the first thing on the
/// ray to each of them is that marker (not another object, not the arm).
pub fn visible_markers(
    scene: &Scene,
    cell: &CellSpec,
    camera: &CameraModel,
    markers: &MarkerMap,
    options: &RenderOptions,
) -> Vec<u16> {
    let world = World::new(scene, cell, camera, markers, options);
    let mut out = Vec::new();
    for (k, b) in world.blocks.iter().enumerate() {
        let Some(m) = b.marker else { continue };
        let [c, s] = b.cos_sin;
        let to_world =
            |p: Vector3<f64>| Vector3::new(b.xy_m[0] + c * p.x - s * p.y, b.xy_m[1] + s * p.x + c * p.y, p.z);
        // points just inside the corners, and the centre
        let mut pts: Vec<Vector3<f64>> = m
            .corners_marker()
            .iter()
            .map(|q| m.marker_to_object(q * 0.97))
            .collect();
        pts.push(m.marker_to_object(Vector3::zeros()));
        let seen = pts.iter().all(|p| {
            let Some(px) = camera.project(to_world(*p)) else {
                return false;
            };
            camera.in_image(px, 10.0) && (world.sample(camera, px).label >> 16) == k as u32 + 1
        });
        if seen {
            out.push(m.id);
        }
    }
    out
}

/// Runs `f` for rows 0..n on all cores, in order.
fn parallel_rows<T: Send>(n: usize, f: impl Fn(usize) -> T + Sync) -> Vec<T> {
    let threads = std::thread::available_parallelism().map_or(1, |t| t.get()).clamp(1, 16);
    let chunk = n.div_ceil(threads).max(1);
    let mut out: Vec<Vec<T>> = Vec::new();
    std::thread::scope(|s| {
        let handles: Vec<_> = (0..n)
            .step_by(chunk)
            .map(|start| {
                let f = &f;
                s.spawn(move || (start..(start + chunk).min(n)).map(f).collect::<Vec<T>>())
            })
            .collect();
        for h in handles {
            // a panicking row is a bug in the renderer; propagate it
            out.push(h.join().unwrap_or_else(|e| std::panic::resume_unwind(e)));
        }
    });
    out.into_iter().flatten().collect()
}

impl<'a> World<'a> {
    fn new(scene: &Scene, cell: &'a CellSpec, camera: &CameraModel, markers: &'a MarkerMap, o: &RenderOptions) -> Self {
        let mut blocks = Vec::new();
        let mut add = |object: ObjectRef, xy: [f32; 2], yaw: f32, size_m: [f32; 3], albedo: [f64; 3]| {
            let [sx, sy, sz] = size_m.map(f64::from);
            let yaw = f64::from(yaw);
            // a top marker lies on this block's top face, whatever height the map gives
            let marker = markers.for_object(object).map(|m| MarkerEntry {
                offset_m: if m.face == Face::Top {
                    [m.offset_m[0], m.offset_m[1], sz]
                } else {
                    m.offset_m
                },
                ..*m
            });
            blocks.push(Block {
                xy_m: [f64::from(xy[0]), f64::from(xy[1])],
                cos_sin: [yaw.cos(), yaw.sin()],
                half_m: [sx / 2.0, sy / 2.0],
                height_m: sz,
                albedo,
                marker,
            });
        };
        for c in &scene.cubes {
            add(
                ObjectRef {
                    kind: ObjectKind::Cube,
                    index: c.id,
                },
                c.xy_m,
                c.yaw_rad,
                cell.cube_size_m,
                WOOD,
            );
        }
        for (j, ob) in scene.obstacles.iter().enumerate() {
            add(
                ObjectRef {
                    kind: ObjectKind::Obstacle,
                    index: j as u8,
                },
                ob.xy_m,
                ob.yaw_rad,
                ob.size_in(cell),
                OBSTACLE_PAINT,
            );
        }
        let mut rng = SplitMix64::new(o.seed ^ 0x006C_6967_6874);
        let var = o.lighting_variation.clamp(0.0, 1.0);
        let mut vary = |nominal: f64, spread: f64| nominal + var * rng.uniform(-spread, spread);
        let elevation = vary(65f64.to_radians(), 15f64.to_radians());
        let azimuth = vary(0.8, 3.1);
        let light = Lighting {
            to_light: Vector3::new(
                elevation.cos() * azimuth.cos(),
                elevation.cos() * azimuth.sin(),
                elevation.sin(),
            ),
            ambient: vary(0.42, 0.08),
            diffuse: vary(0.62, 0.12),
            spot_xy_m: [vary(0.0, 0.4), vary(0.0, 0.4)],
            falloff: vary(0.5, 0.3),
            gain: vary(1.0, 0.12),
        };
        let arm = o.occlusion.then(|| {
            // a forearm-sized capsule reaching down into the middle of the view
            let mut r = SplitMix64::new(o.seed ^ 0x0061_726D);
            let (w, h) = camera.size_px();
            let px = Vector2::new(
                f64::from(w) * r.uniform(0.35, 0.65),
                f64::from(h) * r.uniform(0.35, 0.65),
            );
            let ray = camera.ray_world(px);
            // where the ray is 0.15 m above the table
            let t = (camera.position_m.z - 0.15) / (-ray.z).max(1e-3);
            let low = camera.position_m + ray * t;
            let high = Vector3::new(0.0, 0.0, 0.45);
            Capsule {
                a: low,
                b: high,
                radius_m: 0.04,
            }
        });
        Self {
            cell,
            dictionary: &markers.dictionary,
            blocks,
            arm,
            light,
            texture_seed: o.seed,
        }
    }

    fn sample(&self, camera: &CameraModel, px: Vector2<f64>) -> Sample {
        let o = camera.position_m;
        let d = camera.ray_world(px);
        let mut best_t = f64::INFINITY;
        let mut hit: Option<Sample> = None;
        // the table top, z = 0
        if d.z < -1e-12 {
            let t = -o.z / d.z;
            let p = o + d * t;
            let on_table = self.cell.table.contains([p.x as f32, p.y as f32]);
            let (label, albedo) = if on_table {
                (LABEL_TABLE, TABLE.map(|c| c * self.texture(p.x, p.y)))
            } else {
                (LABEL_FLOOR, FLOOR)
            };
            best_t = t;
            hit = Some(Sample {
                label,
                rgb: self.shade(albedo, Vector3::z(), p),
            });
        }
        for (k, b) in self.blocks.iter().enumerate() {
            if let Some((t, face, local)) = ray_block(b, o, d)
                && t < best_t
            {
                best_t = t;
                let p = o + d * t;
                let (region, albedo) = self.surface(b, face, local);
                let normal_local = face_normal(face);
                let [c, s] = b.cos_sin;
                let n = Vector3::new(
                    c * normal_local.x - s * normal_local.y,
                    s * normal_local.x + c * normal_local.y,
                    normal_local.z,
                );
                hit = Some(Sample {
                    label: ((k as u32 + 1) << 16) | ((face as u32) << 12) | region,
                    rgb: self.shade(albedo, n, p),
                });
            }
        }
        if let Some(arm) = &self.arm
            && let Some((t, n)) = ray_capsule(arm, o, d)
            && t < best_t
        {
            hit = Some(Sample {
                label: LABEL_ARM,
                rgb: self.shade(ARM, n, o + d * t),
            });
        }
        hit.unwrap_or(Sample {
            label: LABEL_FLOOR,
            rgb: FLOOR,
        })
    }

    /// The albedo at `local` (block frame) on `face`, and a region label:
    /// 0 the bare face, 1 the paper around the marker, 2 + cell for a marker cell.
    fn surface(&self, b: &Block, face: Face, local: Vector3<f64>) -> (u32, [f64; 3]) {
        let Some(m) = b.marker.filter(|m| m.face == face) else {
            return (0, b.albedo);
        };
        let r = face.object_from_marker();
        let pm = r.transpose() * (local - Vector3::from(m.offset_m));
        let n = self.dictionary.marker_size;
        let cells = n + 2;
        let cell_m = m.side_m / cells as f64;
        let h = m.side_m / 2.0;
        if pm.x.abs() <= h && pm.y.abs() <= h {
            let col = (((pm.x + h) / cell_m) as usize).min(cells - 1);
            let row = (((h - pm.y) / cell_m) as usize).min(cells - 1);
            let white = row > 0
                && col > 0
                && row < cells - 1
                && col < cells - 1
                && self
                    .dictionary
                    .marker(m.id)
                    .is_some_and(|bits| bits.get(row - 1, col - 1));
            let v = if white { PAPER } else { INK };
            return (2 + (row * cells + col) as u32, [v; 3]);
        }
        if pm.x.abs() <= h + cell_m && pm.y.abs() <= h + cell_m {
            return (1, [PAPER; 3]);
        }
        (0, b.albedo)
    }

    fn shade(&self, albedo: [f64; 3], n: Vector3<f64>, p: Vector3<f64>) -> [f64; 3] {
        let l = &self.light;
        let lambert = n.dot(&l.to_light).max(0.0);
        let dx = p.x - l.spot_xy_m[0];
        let dy = p.y - l.spot_xy_m[1];
        let spot = 1.0 - l.falloff * (dx * dx + dy * dy).min(1.0) * 0.5;
        let k = l.gain * spot * (l.ambient + l.diffuse * lambert);
        albedo.map(|a| (a * k).clamp(0.0, 1.0))
    }

    /// A laminate texture: faint grain and blotches, 1 +- 0.08.
    fn texture(&self, x: f64, y: f64) -> f64 {
        let grain = (2.0 * core::f64::consts::PI * (x * 9.0 + 0.35 * (y * 11.0).sin())).sin();
        1.0 + 0.03 * grain + 0.05 * (value_noise(x * 25.0, y * 25.0, self.texture_seed) - 0.5)
    }
}

/// Smooth value noise in [0, 1].
fn value_noise(x: f64, y: f64, seed: u64) -> f64 {
    let (xi, yi) = (x.floor(), y.floor());
    let (fx, fy) = (x - xi, y - yi);
    let h = |i: f64, j: f64| {
        let mut r = SplitMix64::new(seed ^ ((i as i64 as u64).wrapping_mul(0x9E37_79B9)) ^ ((j as i64 as u64) << 32));
        r.next_f64()
    };
    let s = |t: f64| t * t * (3.0 - 2.0 * t);
    let (a, b, c, d) = (h(xi, yi), h(xi + 1.0, yi), h(xi, yi + 1.0), h(xi + 1.0, yi + 1.0));
    let top = a + (b - a) * s(fx);
    let bottom = c + (d - c) * s(fx);
    top + (bottom - top) * s(fy)
}

fn face_normal(f: Face) -> Vector3<f64> {
    f.object_from_marker().column(2).into_owned()
}

/// Ray against an upright box: distance, face and the hit in the box frame.
fn ray_block(b: &Block, o: Vector3<f64>, d: Vector3<f64>) -> Option<(f64, Face, Vector3<f64>)> {
    let [c, s] = b.cos_sin;
    let (ox, oy) = (o.x - b.xy_m[0], o.y - b.xy_m[1]);
    let lo = Vector3::new(c * ox + s * oy, -s * ox + c * oy, o.z);
    let ld = Vector3::new(c * d.x + s * d.y, -s * d.x + c * d.y, d.z);
    let min = [-b.half_m[0], -b.half_m[1], 0.0];
    let max = [b.half_m[0], b.half_m[1], b.height_m];
    let mut t_enter = f64::NEG_INFINITY;
    let mut t_exit = f64::INFINITY;
    let mut enter_face = Face::Top;
    for axis in 0..3 {
        let (oa, da) = (lo[axis], ld[axis]);
        if da.abs() < 1e-15 {
            if oa < min[axis] || oa > max[axis] {
                return None;
            }
            continue;
        }
        let t1 = (min[axis] - oa) / da;
        let t2 = (max[axis] - oa) / da;
        let (near, far, near_is_max) = if t1 < t2 { (t1, t2, false) } else { (t2, t1, true) };
        if near > t_enter {
            t_enter = near;
            enter_face = match (axis, near_is_max) {
                (0, true) => Face::PlusX,
                (0, false) => Face::MinusX,
                (1, true) => Face::PlusY,
                (1, false) => Face::MinusY,
                _ => Face::Top, // the bottom is never seen from above the table
            };
        }
        t_exit = t_exit.min(far);
    }
    if t_enter > t_exit || t_enter <= 0.0 {
        return None;
    }
    Some((t_enter, enter_face, lo + ld * t_enter))
}

/// Ray against a capsule: distance and outward normal.
fn ray_capsule(c: &Capsule, o: Vector3<f64>, d: Vector3<f64>) -> Option<(f64, Vector3<f64>)> {
    // Inigo Quilez's capsule intersection
    let ba = c.b - c.a;
    let oa = o - c.a;
    let baba = ba.dot(&ba);
    let bard = ba.dot(&d);
    let baoa = ba.dot(&oa);
    let rdoa = d.dot(&oa);
    let oaoa = oa.dot(&oa);
    let r = c.radius_m;
    let a = baba - bard * bard;
    let b = baba * rdoa - baoa * bard;
    let cc = baba * oaoa - baoa * baoa - r * r * baba;
    let h = b * b - a * cc;
    if h < 0.0 {
        return None;
    }
    let t = (-b - h.sqrt()) / a;
    let y = baoa + t * bard;
    let t = if y > 0.0 && y < baba {
        t
    } else {
        let oc = if y <= 0.0 { oa } else { o - c.b };
        let b = d.dot(&oc);
        let cc = oc.dot(&oc) - r * r;
        let h = b * b - cc;
        if h <= 0.0 {
            return None;
        }
        -b - h.sqrt()
    };
    if t <= 0.0 {
        return None;
    }
    let p = o + d * t;
    let pa = p - c.a;
    let k = (pa.dot(&ba) / baba).clamp(0.0, 1.0);
    Some((t, (pa - ba * k).normalize()))
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

    use super::*;
    use crate::perception::camera::named_or_file;
    use crate::perception::marker_map::builtin;
    use twinarm_shared::{Cube, PAPER_CELL};

    fn small_camera() -> CameraModel {
        // a 320x180 camera with the front camera's pose and field of view
        let mut c = named_or_file("front").unwrap();
        c.intrinsics.width_px = 320;
        c.intrinsics.height_px = 180;
        c.intrinsics.fx_px /= 4.0;
        c.intrinsics.fy_px /= 4.0;
        c.intrinsics.cx_px /= 4.0;
        c.intrinsics.cy_px /= 4.0;
        c
    }

    fn one_cube() -> Scene {
        let mut s = Scene::default();
        s.cubes
            .push(Cube {
                id: 0,
                xy_m: [0.0, 0.45],
                yaw_rad: 0.2,
            })
            .unwrap();
        s
    }

    fn one_obstacle(yaw_rad: f32) -> Scene {
        let mut s = Scene::default();
        s.obstacles
            .push(twinarm_shared::Obstacle::at([-0.1, 0.45], yaw_rad))
            .unwrap();
        s
    }

    #[test]
    fn rendering_is_deterministic_and_the_seed_matters() {
        let cam = small_camera();
        let map = builtin(&PAPER_CELL).unwrap();
        let o = RenderOptions::default();
        let a = render(&one_cube(), &PAPER_CELL, &cam, &map, &o);
        let b = render(&one_cube(), &PAPER_CELL, &cam, &map, &o);
        assert_eq!(a, b);
        let c = render(&one_cube(), &PAPER_CELL, &cam, &map, &RenderOptions { seed: 2, ..o });
        assert_ne!(a, c);
        assert_eq!(a.dimensions(), (320, 180));
    }

    #[test]
    fn the_marker_is_dark_and_light_where_the_cube_top_projects() {
        let cam = small_camera();
        let map = builtin(&PAPER_CELL).unwrap();
        let o = RenderOptions {
            noise_sigma: 0.0,
            blur_sigma_px: 0.0,
            lighting_variation: 0.0,
            ..RenderOptions::default()
        };
        let img = render(&one_obstacle(0.2), &PAPER_CELL, &cam, &map, &o);
        // a border cell of the 48 mm marker (black) and the paper margin (white)
        let yaw: f64 = 0.2;
        let at = |mx: f64, my: f64| {
            let (c, s) = (yaw.cos(), yaw.sin());
            let p = Vector3::new(-0.1 + c * mx - s * my, 0.45 + s * mx + c * my, 0.09);
            let px = cam.project(p).unwrap();
            img.get_pixel(px.x.round() as u32, px.y.round() as u32).0[0]
        };
        assert!(at(-0.020, 0.0) < 60, "border cell {}", at(-0.020, 0.0));
        assert!(at(0.0, -0.020) < 60, "border cell {}", at(0.0, -0.020));
        assert!(at(0.0275, 0.0) > 150, "paper margin {}", at(0.0275, 0.0));
        // off the top: the obstacle's blue paint or the table, not paper
        let side = img.get_pixel(0, 0).0;
        assert!(side[0] < 200);
    }

    #[test]
    fn the_occluder_hides_part_of_the_view() {
        let cam = small_camera();
        let map = builtin(&PAPER_CELL).unwrap();
        let o = RenderOptions::default();
        let a = render(&one_cube(), &PAPER_CELL, &cam, &map, &o);
        let b = render(
            &one_cube(),
            &PAPER_CELL,
            &cam,
            &map,
            &RenderOptions { occlusion: true, ..o },
        );
        let differing = a.pixels().zip(b.pixels()).filter(|(p, q)| p != q).count();
        assert!(differing > 500, "{differing}");
    }
}
