//! A small Levenberg-Marquardt least-squares solver with a numeric Jacobian
//! (central differences), for the few-parameter pose fits.

use nalgebra::{DMatrix, DVector};

/// Minimizes the sum of squared `residuals` from `x0`; returns the solution
/// and its cost (sum of squares). `residuals` returns `None` where it is
/// undefined (a point behind the camera), which the solver treats as a
/// failed step. `None` when it is undefined at `x0`.
pub fn minimize<const N: usize>(
    x0: [f64; N],
    residuals: impl Fn(&[f64; N]) -> Option<Vec<f64>>,
    iterations: usize,
) -> Option<([f64; N], f64)> {
    let mut x = x0;
    let mut r = DVector::from_vec(residuals(&x)?);
    let mut cost = r.norm_squared();
    let mut lambda = 1e-3;
    for _ in 0..iterations {
        let m = r.len();
        let mut j = DMatrix::<f64>::zeros(m, N);
        for k in 0..N {
            let h = 1e-6 * x[k].abs().max(1e-3);
            let (mut xp, mut xm) = (x, x);
            xp[k] += h;
            xm[k] -= h;
            let (rp, rm) = (residuals(&xp)?, residuals(&xm)?);
            if rp.len() != m || rm.len() != m {
                return None;
            }
            for i in 0..m {
                j[(i, k)] = (rp[i] - rm[i]) / (2.0 * h);
            }
        }
        let jt = j.transpose();
        let jtj = &jt * &j;
        let g = &jt * &r;
        let mut improved = false;
        for _ in 0..10 {
            let mut a = jtj.clone();
            for k in 0..N {
                a[(k, k)] += lambda * jtj[(k, k)].max(1e-12);
            }
            let Some(step) = a.lu().solve(&(-&g)) else {
                lambda *= 10.0;
                continue;
            };
            let mut xn = x;
            for k in 0..N {
                xn[k] += step[k];
            }
            if let Some(rn) = residuals(&xn).map(DVector::from_vec)
                && rn.len() == m
                && rn.norm_squared() < cost
            {
                let gain = cost - rn.norm_squared();
                x = xn;
                r = rn;
                cost = r.norm_squared();
                lambda = (lambda / 10.0).max(1e-12);
                improved = true;
                if gain < 1e-18 * cost.max(1e-30) {
                    return Some((x, cost));
                }
                break;
            }
            lambda *= 10.0;
        }
        if !improved || cost < 1e-30 {
            break;
        }
    }
    Some((x, cost))
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

    use super::*;

    #[test]
    fn fits_a_curve_and_refuses_an_undefined_start() {
        // y = a * exp(b t) through five exact points
        let ts = [0.0, 0.5, 1.0, 1.5, 2.0];
        let f = |p: &[f64; 2]| {
            Some(
                ts.iter()
                    .map(|t| p[0] * (p[1] * t).exp() - 2.0 * (-0.7 * t).exp())
                    .collect(),
            )
        };
        let (p, cost) = minimize([1.0, 0.0], f, 100).unwrap();
        assert!(
            (p[0] - 2.0).abs() < 1e-8 && (p[1] + 0.7).abs() < 1e-8 && cost < 1e-16,
            "{p:?}"
        );
        assert!(minimize([0.0], |_| None, 10).is_none());
    }
}
