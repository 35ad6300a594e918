use std::time::Instant;
use twinarm_rt_core::{Chain, IkConfig, IkSolver, PoseTarget};
use twinarm_shared::{JAKA_ZU3, JointVector};

struct Rng(u64);
impl Rng {
    fn next(&mut self) -> f32 {
        self.0 = self.0.wrapping_add(0x9E3779B97F4A7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58476D1CE4E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D049BB133111EB);
        ((z ^ (z >> 31)) >> 40) as f32 / (1u64 << 24) as f32
    }
}

fn main() {
    let w: f32 = std::env::args().nth(1).map(|s| s.parse().unwrap()).unwrap_or(0.01);
    let chain = Chain::new(&JAKA_ZU3).unwrap();
    let cfg = IkConfig { orientation_weight_m2: w, ..IkConfig::default() };
    let solver = IkSolver::new(chain, cfg);
    let home = JointVector::from_rad([1.5708, 1.5708, -1.5708, 1.5708, 1.5708, 0.0]);
    let mut rng = Rng(1);
    let n = 2000;
    let mut ok = 0;
    let mut tilted = 0;
    let mut its = vec![];
    let mut times = vec![];
    let mut fails = vec![];
    for i in 0..n {
        let (x, y) = if i % 4 == 3 {
            let a = rng.next() * 6.283;
            let r = 0.05 * rng.next().sqrt();
            (r * a.cos(), -0.5 + r * a.sin())
        } else {
            (-0.25 + 0.5 * rng.next(), 0.35 + 0.2 * rng.next())
        };
        let z = 0.02 + 0.28 * rng.next();
        let yaw = (rng.next() - 0.5) * 6.283;
        let t = PoseTarget::tool_down([x, y, z], yaw);
        let t0 = Instant::now();
        let r = solver.solve_pose(&t, &home).unwrap();
        times.push(t0.elapsed().as_secs_f64() * 1e6);
        its.push(r.iterations);
        if r.converged {
            ok += 1;
            if r.tilted {
                tilted += 1;
            }
        } else {
            fails.push((x, y, z, r.position_error_m, r.orientation_error_rad, r.tilt_rad));
        }
    }
    times.sort_by(|a, b| a.partial_cmp(b).unwrap());
    its.sort();
    println!(
        "w={w} ok {ok}/{n} tilted {tilted} median_us {:.1} p99 {:.1} it median {} p90 {} p99 {}",
        times[n / 2],
        times[n * 99 / 100],
        its[n / 2],
        its[n * 9 / 10],
        its[n * 99 / 100]
    );
    for f in fails.iter().take(10) {
        println!("fail {:?}", f);
    }
}
