//! `--displace-cube ID:DX_M,DY_M[,DYAW_DEG]`: a cube of the world stands
//! elsewhere than the planner's scene says (in every group).

use serde::Serialize;
use twinarm_shared::Scene;

/// One cube moved from where the scene has it.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Displacement {
    /// The cube's id.
    pub cube: u8,
    /// Shift along x and y, metres.
    pub dxy_m: [f32; 2],
    /// Turn about the vertical, radians.
    pub dyaw_rad: f32,
}

/// The largest shift a displacement may give, metres (a cube stays on the table).
pub const MAX_SHIFT_M: f32 = 0.5;

impl Displacement {
    /// Parses `ID:DX_M,DY_M[,DYAW_DEG]`.
    pub fn parse(text: &str) -> Result<Self, String> {
        let form = "give ID:DX_M,DY_M[,DYAW_DEG] (metres, degrees), e.g. 0:0.02,0";
        let (id, rest) = text
            .split_once(':')
            .ok_or_else(|| format!("{text:?}: no ':'; {form}"))?;
        let cube: u8 = id
            .trim()
            .parse()
            .map_err(|_| format!("{text:?}: cube id {id:?} is not a number 0-255; {form}"))?;
        let parts: Vec<&str> = rest.split(',').collect();
        if !(2..=3).contains(&parts.len()) {
            return Err(format!("{text:?}: {} values after ':'; {form}", parts.len()));
        }
        let mut v = [0.0_f32; 3];
        for (slot, p) in v.iter_mut().zip(parts.iter()) {
            *slot = p
                .trim()
                .parse::<f32>()
                .ok()
                .filter(|x| x.is_finite())
                .ok_or_else(|| format!("{text:?}: {p:?} is not a finite number; {form}"))?;
        }
        if v[0].abs() > MAX_SHIFT_M || v[1].abs() > MAX_SHIFT_M {
            return Err(format!("{text:?}: a shift beyond {MAX_SHIFT_M} m; {form}"));
        }
        if v[2].abs() > 180.0 {
            return Err(format!("{text:?}: a turn beyond 180 degrees; {form}"));
        }
        Ok(Self {
            cube,
            dxy_m: [v[0], v[1]],
            dyaw_rad: v[2].to_radians(),
        })
    }

    /// `scene` with every displacement of `all` applied to its cube.
    pub fn apply_all(all: &[Self], scene: &mut Scene) {
        for d in all {
            if let Some(c) = scene.cubes.iter_mut().find(|c| c.id == d.cube) {
                c.xy_m[0] += d.dxy_m[0];
                c.xy_m[1] += d.dxy_m[1];
                c.yaw_rad += d.dyaw_rad;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]

    use super::*;

    #[test]
    fn a_displacement_parses_or_says_what_is_wrong() {
        let d = Displacement::parse("3:0.02,-0.01").unwrap();
        assert_eq!((d.cube, d.dxy_m, d.dyaw_rad), (3, [0.02, -0.01], 0.0));
        let d = Displacement::parse("0:0,0,90").unwrap();
        assert!((d.dyaw_rad - core::f32::consts::FRAC_PI_2).abs() < 1e-6);
        for bad in [
            "3",
            "x:0,0",
            "3:0.02",
            "3:0,0,0,0",
            "3:nan,0",
            "3:1,0",
            "3:0,0,200",
            "300:0,0",
        ] {
            let e = Displacement::parse(bad).unwrap_err();
            assert!(e.contains("ID:DX_M,DY_M"), "{bad}: {e}");
        }
    }
}
