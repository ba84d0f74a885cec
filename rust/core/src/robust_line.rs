//! A robust straight line `r ≈ a + b·s` (Tukey biweight), the replanner's per-frame fit of how
//! far the measured back has moved from its reference shape (`r`: residual depth, metres,
//! against `s`: position along the stroke, metres).

use crate::error::{within, MAX_COORDINATE_M};
use crate::profile::median;

/// Tukey's biweight constant (95 % efficiency on Gaussian noise).
const TUKEY_C: f64 = 4.685;

/// A fitted line and which samples it kept.
#[derive(Debug, Clone, PartialEq)]
pub struct RobustLine {
    /// `a` (metres).
    pub intercept_m: f64,
    /// `b` (metres per metre).
    pub slope: f64,
    /// Samples with a non-zero weight in the last reweighting.
    pub inliers: Vec<bool>,
    /// `r − a − b·s` per sample (metres).
    pub residuals_m: Vec<f64>,
}

/// Fits `r ≈ a + b·s` by `iterations` rounds of weighted least squares (closed-form normal
/// equations), reweighting with Tukey's biweight on the scale `1.4826·MAD` of the first
/// round's residuals, floored at `min_scale_m`. Degenerate data (fewer than two distinct `s`
/// with weight) stops the rounds and keeps the last line (`0, 0` if none).
///
/// A non-finite sample, or one beyond [`MAX_COORDINATE_M`] (where the sums would overflow),
/// makes the whole fit NaN with no inliers, so no caller's gate can take it for a quiet
/// surface.
pub fn fit_robust_line(s: &[f64], r: &[f64], iterations: usize, min_scale_m: f64) -> RobustLine {
    let n = s.len().min(r.len());
    let (s, r) = (&s[..n], &r[..n]);
    if s.iter().chain(r).any(|v| !within(*v, MAX_COORDINATE_M)) {
        return RobustLine {
            intercept_m: f64::NAN,
            slope: f64::NAN,
            inliers: vec![false; n],
            residuals_m: vec![f64::NAN; n],
        };
    }
    let mut weights = vec![1.0; n];
    let mut residuals = r.to_vec();
    let (mut a, mut b, mut scale) = (0.0, 0.0, 0.0);
    let mut scratch = Vec::with_capacity(n);
    for round in 0..iterations {
        let (mut sw, mut sws, mut swr, mut swss, mut swsr) = (0.0, 0.0, 0.0, 0.0, 0.0);
        for ((&si, &ri), &wi) in s.iter().zip(r).zip(&weights) {
            sw += wi;
            sws += wi * si;
            swr += wi * ri;
            swss += wi * si * si;
            swsr += wi * si * ri;
        }
        // Relative to its scale: for a single s, rounding leaves det a tiny number of either sign.
        let det = sw * swss - sws * sws;
        if det.is_nan() || det <= 1e-12 * sw * swss {
            break;
        }
        a = (swss * swr - sws * swsr) / det;
        b = (sw * swsr - sws * swr) / det;
        for ((res, &si), &ri) in residuals.iter_mut().zip(s).zip(r) {
            *res = ri - a - b * si;
        }
        if round == 0 {
            scratch.clear();
            scratch.extend_from_slice(&residuals);
            let centre = median(&mut scratch).unwrap_or(0.0);
            scratch.clear();
            scratch.extend(residuals.iter().map(|res| (res - centre).abs()));
            scale = (1.4826 * median(&mut scratch).unwrap_or(0.0)).max(min_scale_m);
        }
        for (w, &res) in weights.iter_mut().zip(&residuals) {
            let u = res / (TUKEY_C * scale);
            *w = if u.abs() < 1.0 {
                (1.0 - u * u) * (1.0 - u * u)
            } else {
                0.0
            };
        }
    }
    RobustLine {
        intercept_m: a,
        slope: b,
        inliers: weights.iter().map(|&w| w > 0.0).collect(),
        residuals_m: residuals,
    }
}

/// The replanner's offset fit on one frame: how many profile samples it had, and when there
/// were enough, the robust line `dz = a + b·(s − s_mid)` through their residuals against
/// their lines' reference cubics with its inlier fraction and inlier RMS.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OffsetFit {
    /// `a` (metres).
    pub intercept_m: f64,
    /// `b` (metres per metre).
    pub slope: f64,
    /// Inliers / samples.
    pub inlier_fraction: f64,
    /// RMS of the inliers' residuals (metres; infinite without inliers).
    pub rms_m: f64,
}

/// numpy's pairwise sum of `x` (`np.add.reduce` on a contiguous array): blocks of up to 128
/// values summed in eight interleaved partial sums, longer arrays split in halves (a
/// multiple of 8) — so a mean taken here is bit for bit numpy's.
pub fn numpy_sum(x: &[f64]) -> f64 {
    let n = x.len();
    if n < 8 {
        return x.iter().fold(-0.0, |acc, &v| acc + v);
    }
    if n <= 128 {
        let mut r: [f64; 8] = std::array::from_fn(|j| x[j]);
        let mut i = 8;
        while i + 8 <= n {
            for j in 0..8 {
                r[j] += x[i + j];
            }
            i += 8;
        }
        let mut res = ((r[0] + r[1]) + (r[2] + r[3])) + ((r[4] + r[5]) + (r[6] + r[7]));
        for &v in &x[i..] {
            res += v;
        }
        return res;
    }
    let half = (n / 2) - (n / 2) % 8;
    numpy_sum(&x[..half]) + numpy_sum(&x[half..])
}

/// The offset fit of profile samples `(s, z)` (metres, camera frame) on several lines, each
/// with its reference cubic `z(s) = c3·s³ + c2·s² + c1·s + c0` (`[c3, c2, c1, c0]`): the
/// residuals `z − z_ref(s)` of all lines, the robust line through them against `s − s_mid`
/// ([`fit_robust_line`]), its inlier fraction and the inliers' RMS. → (samples, the fit, or
/// `None` with fewer than `min_points` samples).
pub fn fit_offset(
    lines: &[(&[[f64; 2]], [f64; 4])],
    s_mid: f64,
    min_points: usize,
    iterations: usize,
    min_scale_m: f64,
) -> (usize, Option<OffsetFit>) {
    let n: usize = lines.iter().map(|(p, _)| p.len()).sum();
    if n < min_points || n == 0 {
        return (n, None);
    }
    let (mut s, mut r) = (Vec::with_capacity(n), Vec::with_capacity(n));
    for (samples, [c3, c2, c1, c0]) in lines {
        for &[si, zi] in samples.iter() {
            // Horner, in the order the replanner evaluated it in NumPy
            r.push(zi - (((c3 * si + c2) * si + c1) * si + c0));
            s.push(si - s_mid);
        }
    }
    let line = fit_robust_line(&s, &r, iterations, min_scale_m);
    let kept: Vec<f64> = line
        .inliers
        .iter()
        .zip(&line.residuals_m)
        .filter(|(&k, _)| k)
        .map(|(_, &e)| e * e)
        .collect();
    let rms_m = if kept.is_empty() {
        f64::INFINITY
    } else {
        (numpy_sum(&kept) / kept.len() as f64).sqrt()
    };
    let fit = OffsetFit {
        intercept_m: line.intercept_m,
        slope: line.slope,
        inlier_fraction: kept.len() as f64 / n as f64,
        rms_m,
    };
    (n, Some(fit))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn recovers_a_line_through_outliers() {
        let s: Vec<f64> = (0..60).map(|i| -0.15 + 0.005 * i as f64).collect();
        let mut r: Vec<f64> = s
            .iter()
            .enumerate()
            .map(|(i, si)| 0.002 + 0.01 * si + 1e-4 * ((i * 7 % 5) as f64 - 2.0))
            .collect();
        for i in [3, 17, 40] {
            r[i] += 0.03; // the arm's shadow, a hand
        }
        let line = fit_robust_line(&s, &r, 4, 5e-4);
        assert!(
            (line.intercept_m - 0.002).abs() < 1e-4,
            "{}",
            line.intercept_m
        );
        assert!((line.slope - 0.01).abs() < 1e-3, "{}", line.slope);
        for (i, &inlier) in line.inliers.iter().enumerate() {
            assert_eq!(inlier, ![3, 17, 40].contains(&i), "sample {i}");
        }
        assert!((line.residuals_m[17] - 0.03).abs() < 1e-3);
    }

    #[test]
    fn a_non_finite_sample_leaves_no_inliers() {
        let line = fit_robust_line(&[0.0, 0.1, 0.2], &[0.0, f64::NAN, 0.0], 4, 5e-4);
        assert!(line.intercept_m.is_nan() && line.slope.is_nan());
        assert!(line.inliers.iter().all(|&k| !k));
    }

    #[test]
    fn degenerate_data_keeps_no_line() {
        let line = fit_robust_line(&[0.1, 0.1, 0.1], &[1.0, 2.0, 3.0], 4, 5e-4);
        assert_eq!((line.intercept_m, line.slope), (0.0, 0.0));
        assert_eq!(line.residuals_m, vec![1.0, 2.0, 3.0]);
        assert!(line.inliers.iter().all(|&k| k));
    }

    #[test]
    fn numpy_sum_matches_the_pairwise_order_and_fit_offset_gates() {
        // 8 interleaved sums: exact on integers whatever the order, so check the value and
        // the split on a length past one block
        let x: Vec<f64> = (0..300).map(|i| i as f64).collect();
        assert_eq!(numpy_sum(&x), 44850.0);
        assert_eq!(numpy_sum(&x[..5]), 10.0);
        assert_eq!(numpy_sum(&[]), 0.0);
        // samples on z = ref + 0.002 + 0.01·(s − 0.05): the fit recovers the displacement
        let coef = [0.5, -0.2, 0.1, 0.6];
        let zref = |s: f64| ((coef[0] * s + coef[1]) * s + coef[2]) * s + coef[3];
        let pts: Vec<[f64; 2]> = (0..50)
            .map(|i| {
                let s = 0.002 * i as f64;
                [s, zref(s) + 0.002 + 0.01 * (s - 0.05)]
            })
            .collect();
        let (n, fit) = fit_offset(&[(&pts, coef), (&pts[..10], coef)], 0.05, 20, 4, 5e-4);
        let fit = fit.unwrap();
        assert_eq!(n, 60);
        assert!((fit.intercept_m - 0.002).abs() < 1e-12 && (fit.slope - 0.01).abs() < 1e-9);
        assert_eq!(fit.inlier_fraction, 1.0);
        assert!(fit.rms_m < 1e-12);
        assert_eq!(
            fit_offset(&[(&pts[..10], coef)], 0.05, 20, 4, 5e-4),
            (10, None)
        );
    }
}
