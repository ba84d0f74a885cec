//! Joint paths re-timed on a time law: the replanner's hot loop.
//!
//! A joint path is given at increasing path parameters `a_i` (metres of TCP arc). A time law
//! gives the path parameter and its first two time derivatives at each controller sample.
//! [`resample_path`] evaluates the path there with a cubic Hermite interpolant whose tangents
//! are the finite-difference slopes (C¹ in the path parameter), and returns joint positions,
//! velocities `q'(a)·ȧ` and accelerations `q''(a)·ȧ² + q'(a)·ä`.

use crate::error::{Error, Result};

/// Joint positions, velocities and accelerations at the time-law samples, row-major (K × 6).
#[derive(Debug, Clone, PartialEq)]
pub struct Resampled {
    /// Positions (rad), 6 per sample.
    pub q_rad: Vec<f64>,
    /// Velocities (rad/s).
    pub qd_rad_s: Vec<f64>,
    /// Accelerations (rad/s²).
    pub qdd_rad_s2: Vec<f64>,
}

/// Finite-difference tangents dq/da of a path (second-order inside, one-sided at the ends,
/// as numpy's `gradient` with coordinates).
fn tangents(knots: &[f64], q: &[[f64; 6]]) -> Vec<[f64; 6]> {
    let n = knots.len();
    let mut m = vec![[0.0; 6]; n];
    for i in 0..n {
        for j in 0..6 {
            m[i][j] = if i == 0 {
                (q[1][j] - q[0][j]) / (knots[1] - knots[0])
            } else if i == n - 1 {
                (q[n - 1][j] - q[n - 2][j]) / (knots[n - 1] - knots[n - 2])
            } else {
                let (h0, h1) = (knots[i] - knots[i - 1], knots[i + 1] - knots[i]);
                (h0 * h0 * q[i + 1][j] + (h1 * h1 - h0 * h0) * q[i][j] - h1 * h1 * q[i - 1][j])
                    / (h0 * h1 * (h0 + h1))
            };
        }
    }
    m
}

/// Evaluates the joint path `q` (at strictly increasing `knots`, metres) at path parameters
/// `a` with rates `a_dot`, `a_ddot` (per sample); parameters outside the knots are clamped.
///
/// ```
/// use backstroke_core::resample::resample_path;
/// let knots = [0.0, 0.1, 0.2];
/// let q = [[0.0; 6], [0.1; 6], [0.2; 6]];
/// let r = resample_path(&knots, &q, &[0.05], &[2.0], &[0.0]).unwrap();
/// assert!((r.q_rad[0] - 0.05).abs() < 1e-12 && (r.qd_rad_s[0] - 2.0).abs() < 1e-12);
/// ```
pub fn resample_path(
    knots: &[f64],
    q: &[[f64; 6]],
    a: &[f64],
    a_dot: &[f64],
    a_ddot: &[f64],
) -> Result<Resampled> {
    check_path(knots, q)?;
    check_law(a, a_dot, a_ddot)?;
    let law = |s: usize| (a[s], a_dot[s], a_ddot[s]);
    let (out, finite, _) = resample_checked(knots, q, a.len(), law, None);
    if !finite {
        return Err(overflow(&out));
    }
    Ok(out)
}

/// [`resample_path`] on a time law given as the executing trajectory's path parameter `p`
/// (metres along its path), its rate and its acceleration, mapped onto a path `scale` times
/// as long from `p_begin` on: `a = (p − p_begin)·scale`, `ȧ = ṗ·scale`, `ä = p̈·scale` (the
/// same arc-length fraction at the same instant) — and checked against the joint limits in
/// the same pass: `None` when a sample has |q̇_j| > `velocity_rad_s[j]` or |q̈_j| >
/// `acceleration_rad_s2[j]`.
#[allow(clippy::too_many_arguments)]
pub fn resample_scaled_within(
    knots: &[f64],
    q: &[[f64; 6]],
    p: &[f64],
    p_dot: &[f64],
    p_ddot: &[f64],
    p_begin: f64,
    scale: f64,
    velocity_rad_s: &[f64; 6],
    acceleration_rad_s2: &[f64; 6],
) -> Result<Option<Resampled>> {
    check_path(knots, q)?;
    check_law(p, p_dot, p_ddot)?;
    for (name, value) in [("p_begin", p_begin), ("scale", scale)] {
        if !value.is_finite() {
            return Err(Error::InvalidParameter {
                name,
                value,
                reason: "must be finite",
            });
        }
    }
    let law = |s: usize| {
        (
            (p[s] - p_begin) * scale,
            p_dot[s] * scale,
            p_ddot[s] * scale,
        )
    };
    let limits = (velocity_rad_s, acceleration_rad_s2);
    let (out, finite, within) = resample_checked(knots, q, p.len(), law, Some(limits));
    if !finite {
        return Err(overflow(&out));
    }
    Ok(within.then_some(out))
}

fn overflow(out: &Resampled) -> Error {
    let value = out
        .qd_rad_s
        .iter()
        .chain(&out.q_rad)
        .chain(&out.qdd_rad_s2)
        .copied()
        .find(|v| !v.is_finite())
        .unwrap_or(f64::NAN);
    Error::InvalidParameter {
        name: "a_dot",
        value,
        reason: "the re-timed path overflows (rates or path parameters far too large)",
    }
}

fn check_path(knots: &[f64], q: &[[f64; 6]]) -> Result<()> {
    if knots.len() < 2 || knots.len() != q.len() {
        return Err(Error::InvalidParameter {
            name: "knots",
            value: knots.len() as f64,
            reason: "a path needs at least 2 knots, one per joint configuration",
        });
    }
    if knots
        .windows(2)
        .any(|w| w[1].partial_cmp(&w[0]) != Some(std::cmp::Ordering::Greater))
    {
        return Err(Error::InvalidParameter {
            name: "knots",
            value: f64::NAN,
            reason: "path parameters must increase strictly",
        });
    }
    for (i, row) in q.iter().enumerate() {
        crate::error::joint_angles(i, row)?;
    }
    if let Some(&value) = knots.iter().find(|v| !v.is_finite()) {
        return Err(Error::InvalidParameter {
            name: "knots",
            value,
            reason: "must be finite",
        });
    }
    Ok(())
}

fn check_law(a: &[f64], a_dot: &[f64], a_ddot: &[f64]) -> Result<()> {
    if a_dot.len() != a.len() || a_ddot.len() != a.len() {
        return Err(Error::InvalidParameter {
            name: "a_dot",
            value: a_dot.len() as f64,
            reason: "one rate and one acceleration per sample are needed",
        });
    }
    for (name, values) in [("a", a), ("a_dot", a_dot), ("a_ddot", a_ddot)] {
        if let Some(&value) = values.iter().find(|v| !v.is_finite()) {
            return Err(Error::InvalidParameter {
                name,
                value,
                reason: "must be finite",
            });
        }
    }
    Ok(())
}

/// The Hermite evaluation of a checked path at the `k` samples of the law
/// `(a, ȧ, ä) = law(s)` → (the samples, every value finite, every sample within `limits`
/// (velocity, acceleration) when given).
fn resample_checked(
    knots: &[f64],
    q: &[[f64; 6]],
    k: usize,
    law: impl Fn(usize) -> (f64, f64, f64),
    limits: Option<(&[f64; 6], &[f64; 6])>,
) -> (Resampled, bool, bool) {
    let m = tangents(knots, q);
    let mut out = Resampled {
        q_rad: vec![0.0; 6 * k],
        qd_rad_s: vec![0.0; 6 * k],
        qdd_rad_s2: vec![0.0; 6 * k],
    };
    let none = [f64::INFINITY; 6];
    let (vmax, amax) = limits.unwrap_or((&none, &none));
    let (mut finite, mut within) = (true, true);
    let last = knots.len() - 2;
    let mut seg = 0usize;
    let rows = out
        .q_rad
        .chunks_exact_mut(6)
        .zip(out.qd_rad_s.chunks_exact_mut(6))
        .zip(out.qdd_rad_s2.chunks_exact_mut(6));
    for (s, ((q_out, qd_out), qdd_out)) in rows.enumerate() {
        let (a, ad, add) = law(s);
        let x = a.clamp(knots[0], knots[last + 1]);
        // samples come in order along the path: walk, but allow going back
        while seg < last && x > knots[seg + 1] {
            seg += 1;
        }
        while seg > 0 && x < knots[seg] {
            seg -= 1;
        }
        let h = knots[seg + 1] - knots[seg];
        // one division a sample (they dominated the cost): the rest multiply by 1/h
        let inv_h = 1.0 / h;
        let t = (x - knots[seg]) * inv_h;
        let (t2, t3) = (t * t, t * t * t);
        let (h00, h10, h01, h11) = (
            2.0 * t3 - 3.0 * t2 + 1.0,
            t3 - 2.0 * t2 + t,
            -2.0 * t3 + 3.0 * t2,
            t3 - t2,
        );
        let (d00, d10, d11) = (
            (6.0 * t2 - 6.0 * t) * inv_h,
            3.0 * t2 - 4.0 * t + 1.0,
            3.0 * t2 - 2.0 * t,
        );
        let (e00, e10, e11) = (
            (12.0 * t - 6.0) * (inv_h * inv_h),
            (6.0 * t - 4.0) * inv_h,
            (6.0 * t - 2.0) * inv_h,
        );
        let (q0, q1, m0, m1) = (&q[seg], &q[seg + 1], &m[seg], &m[seg + 1]);
        let (mut ok_f, mut ok_w) = (true, true);
        for j in 0..6 {
            let pos = h00 * q0[j] + h10 * h * m0[j] + h01 * q1[j] + h11 * h * m1[j];
            let d1 = d00 * (q0[j] - q1[j]) + d10 * m0[j] + d11 * m1[j];
            let d2 = e00 * (q0[j] - q1[j]) + e10 * m0[j] + e11 * m1[j];
            let (vel, acc) = (d1 * ad, d2 * ad * ad + d1 * add);
            q_out[j] = pos;
            qd_out[j] = vel;
            qdd_out[j] = acc;
            ok_f &= pos.is_finite() & vel.is_finite() & acc.is_finite();
            // NaN fails both comparisons
            ok_w &= (vel.abs() <= vmax[j]) & (acc.abs() <= amax[j]);
        }
        finite &= ok_f;
        within &= ok_w;
    }
    (out, finite, within)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reproduces_a_cubic_path_and_its_derivatives_inside() {
        let knots: Vec<f64> = (0..41).map(|i| i as f64 * 0.005).collect();
        let f = |a: f64| 0.3 * a * a - a + 0.2;
        let q: Vec<[f64; 6]> = knots.iter().map(|&a| [f(a); 6]).collect();
        let a = [0.0525, 0.1, 0.13];
        let r = resample_path(&knots, &q, &a, &[0.03; 3], &[0.1; 3]).unwrap();
        for (s, &x) in a.iter().enumerate() {
            assert!((r.q_rad[6 * s] - f(x)).abs() < 1e-9);
            assert!((r.qd_rad_s[6 * s] - (0.6 * x - 1.0) * 0.03).abs() < 1e-6);
            let want = 0.6 * 0.03 * 0.03 + (0.6 * x - 1.0) * 0.1;
            assert!((r.qdd_rad_s2[6 * s] - want).abs() < 1e-4);
        }
    }

    #[test]
    fn scaled_law_equals_the_mapped_one_and_limits_are_checked() {
        let knots: Vec<f64> = (0..11).map(|i| i as f64 * 0.01).collect();
        let q: Vec<[f64; 6]> = knots.iter().map(|&a| [a * 2.0; 6]).collect();
        let p = [0.51, 0.52, 0.55];
        let r = resample_scaled_within(
            &knots, &q, &p, &[0.02; 3], &[0.1; 3], 0.5, 2.0, &[1.0; 6], &[1.0; 6],
        )
        .unwrap()
        .unwrap();
        let a: Vec<f64> = p.iter().map(|x| (x - 0.5) * 2.0).collect();
        let want = resample_path(&knots, &q, &a, &[0.04; 3], &[0.2; 3]).unwrap();
        assert_eq!(r, want);
        let within = |v: f64, a: f64| {
            resample_scaled_within(
                &knots, &q, &p, &[0.02; 3], &[0.1; 3], 0.5, 2.0, &[v; 6], &[a; 6],
            )
            .unwrap()
            .is_some()
        };
        assert!(within(0.08 + 1e-12, 1.0));
        assert!(!within(0.079, 1.0));
        assert!(!within(1.0, 0.3));
    }

    #[test]
    fn refuses_unordered_knots() {
        let q = [[0.0; 6]; 3];
        assert!(resample_path(&[0.0, 0.2, 0.1], &q, &[0.0], &[0.0], &[0.0]).is_err());
        assert!(resample_path(&[0.0], &q[..1], &[0.0], &[0.0], &[0.0]).is_err());
    }
}
