//! A penalty that follows the back's local detail (`SurfaceConfig::local_penalty`).
//!
//! The noise-scaled penalty is one number for the whole surface: where the back's shape
//! changes within a centimetre (a shoulder blade's edge, the lumbar spine groove) it keeps the
//! surface from following, and that bias is what is left in the fit's residuals there. So,
//! before the last robust refit, the previous fit's Tukey-weighted residuals are summed per
//! knot cell (`Σ w r`, `Σ w`; samples the biweight dropped add nothing): a cell's
//! `ρ = (Σ w r)² / Σ w`, divided by the median over all cells (÷ 0.455, the median of a χ²₁,
//! so a cell of pure noise has `ρ ≈ 1` whatever the noise, its correlation or the fit's
//! shrinkage), capped at [`CELL_CAP`] so one cell — an outlier cluster the biweight kept, a
//! hole's edge — cannot carry a neighbourhood alone. Each coefficient's statistic is the mean
//! `ρ̄` over the `4 × 4` knot cells of its basis function's support (at least
//! [`MIN_CELLS`] of them with data); its excess over the noise, `e = ρ̄ − 1 − K·√(2/n)`
//! ([`K_SD`] standard deviations of a mean of `n` χ²₁), sets its factor
//! `max(FLOOR, 1 / (1 + GAIN·e))` (1 where `e ≤ 0`), and each third difference of the penalty
//! weighs the mean of its four coefficients' factors. Smooth backs keep the global penalty;
//! the one fit this changes is the last one, so the plan costs no extra solve. On exact depth
//! (a residual scale at the penalty's floor) the rule is off: the structure left there is the
//! rendering's facets, not a noise-limited bias (README, "Unseen bodies").

use super::spline::Axis;

/// Smallest factor of the penalty anywhere (a quarter of the global one).
pub const FLOOR: f64 = 0.25;
/// A cell's normalised statistic counts at most this (a χ²₁ exceeds it with p ≈ 0.3 %).
pub const CELL_CAP: f64 = 9.0;
/// Standard deviations of the neighbourhood's mean above the noise before the penalty yields.
pub const K_SD: f64 = 2.0;
/// How fast the penalty yields with the excess.
pub const GAIN: f64 = 2.0;
/// Fewest knot cells with data under a coefficient for its penalty to yield.
pub const MIN_CELLS: usize = 6;
/// Least summed weight (about samples) of a knot cell that counts.
pub const MIN_CELL_WEIGHT: f64 = 8.0;
/// The median of a χ²₁ variable.
const CHI2_1_MEDIAN: f64 = 0.454_936;

/// Per-coefficient penalty factors in `[FLOOR, 1]` (`i·nb + j`, as the field's coefficients)
/// from the residual sums `cells[p·pb + q] = [Σ w r, Σ w]` of knot cell `(p, q)`
/// (`p < a.intervals`, `q < pb = b.intervals`), into `out`. All 1 when too few cells carry
/// data or their residuals are all zero.
pub fn factors(a: Axis, b: Axis, cells: &[[f64; 2]], out: &mut Vec<f64>) {
    let (pa, pb) = (a.intervals, b.intervals);
    let (na, nb) = (a.len(), b.len());
    debug_assert_eq!(cells.len(), pa * pb);
    out.clear();
    out.resize(na * nb, 1.0);
    // ρ per cell (NaN: no data), then the noise level from their median.
    let mut rho: Vec<f64> = cells
        .iter()
        .map(|&[sr, sw]| {
            if sw >= MIN_CELL_WEIGHT && sr.is_finite() {
                sr * sr / sw
            } else {
                f64::NAN
            }
        })
        .collect();
    let mut have: Vec<f64> = rho.iter().copied().filter(|r| !r.is_nan()).collect();
    if have.len() < MIN_CELLS {
        return;
    }
    let mid = have.len() / 2;
    let (_, &mut median, _) = have.select_nth_unstable_by(mid, f64::total_cmp);
    let null = median / CHI2_1_MEDIAN;
    if !(null.is_finite() && null > 0.0) {
        return;
    }
    for r in rho.iter_mut() {
        *r = (*r / null).min(CELL_CAP);
    }
    for i in 0..na {
        for j in 0..nb {
            // Basis (i, j) lives on knot cells i−3..=i × j−3..=j.
            let (mut sum, mut n) = (0.0, 0usize);
            for p in i.saturating_sub(3)..=i.min(pa - 1) {
                for q in j.saturating_sub(3)..=j.min(pb - 1) {
                    let r = rho[p * pb + q];
                    if !r.is_nan() {
                        sum += r;
                        n += 1;
                    }
                }
            }
            if n < MIN_CELLS {
                continue;
            }
            let excess = sum / n as f64 - 1.0 - K_SD * (2.0 / n as f64).sqrt();
            if excess > 0.0 {
                out[i * nb + j] = (1.0 / (1.0 + GAIN * excess)).max(FLOOR);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::surface::test_backs::{camera, errors, render, smooth, SIGMA_1, SIGMA_8};
    use crate::surface::SurfaceConfig;

    fn axes() -> (Axis, Axis) {
        (
            Axis::covering(0.0, 0.2, 0.01),
            Axis::covering(0.0, 0.08, 0.01),
        )
    }

    /// Residual sums of pure noise: a cell's mean is N(0, 1/√w) (a fixed pseudo-random draw).
    fn noise_cells(a: Axis, b: Axis, w: f64) -> Vec<[f64; 2]> {
        let mut state = 0x2545_f491_4f6c_dd1du64;
        let mut normal = || {
            // Box–Muller on a xorshift: deterministic.
            let mut u = || {
                state ^= state << 13;
                state ^= state >> 7;
                state ^= state << 17;
                ((state >> 11) as f64 + 0.5) / (1u64 << 53) as f64
            };
            let (u1, u2) = (u(), u());
            (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
        };
        (0..a.intervals * b.intervals)
            .map(|_| [normal() * w.sqrt() * 1e-4, w])
            .collect()
    }

    #[test]
    fn noise_alone_keeps_the_penalty() {
        let (a, b) = axes();
        let cells = noise_cells(a, b, 60.0);
        let mut f = Vec::new();
        factors(a, b, &cells, &mut f);
        let lowered = f.iter().filter(|&&x| x < 1.0).count();
        assert!(lowered * 20 < f.len(), "{lowered} of {} lowered", f.len());
        assert!(f.iter().all(|&x| (FLOOR..=1.0).contains(&x)));
    }

    #[test]
    fn structure_over_many_cells_lowers_the_penalty_there_only() {
        let (a, b) = axes();
        let mut cells = noise_cells(a, b, 60.0);
        let pb = b.intervals;
        // A residual of 5 noise standard errors over a 3 × 3 block of cells around (10, 4).
        for p in 9..12 {
            for q in 3..6 {
                cells[p * pb + q][0] += 5.0 * 60f64.sqrt() * 1e-4;
            }
        }
        let mut f = Vec::new();
        factors(a, b, &cells, &mut f);
        let nb = b.len();
        assert!(f[11 * nb + 5] < 0.5, "{}", f[11 * nb + 5]);
        assert_eq!(f[nb + 1], 1.0);
        assert_eq!(f[20 * nb + 5], 1.0);
    }

    #[test]
    fn one_wild_cell_does_not_carry_a_neighbourhood() {
        let (a, b) = axes();
        let mut cells = noise_cells(a, b, 60.0);
        cells[10 * b.intervals + 4][0] += 1e3;
        let mut f = Vec::new();
        factors(a, b, &cells, &mut f);
        let nb = b.len();
        for i in 10..14 {
            for j in 4..8 {
                assert!(f[i * nb + j] > 0.6, "({i}, {j}): {}", f[i * nb + j]);
            }
        }
    }

    #[test]
    fn empty_or_exact_data_keep_the_penalty() {
        let (a, b) = axes();
        let mut f = Vec::new();
        factors(a, b, &vec![[0.0, 0.0]; a.intervals * b.intervals], &mut f);
        assert!(f.iter().all(|&x| x == 1.0));
        factors(a, b, &vec![[0.0, 50.0]; a.intervals * b.intervals], &mut f);
        assert!(f.iter().all(|&x| x == 1.0));
    }

    /// Mean of the means and max of the maxima over three noise draws of `sigma_m`.
    fn errors3(g: &dyn Fn(f64, f64) -> f64, sigma_m: f64, x_m: f64, local: bool) -> (f64, f64) {
        let k = camera();
        (0..3).fold((0.0, 0.0f64), |(m, x), seed| {
            let cfg = SurfaceConfig {
                local_penalty: local,
                ..SurfaceConfig::default()
            };
            let (a, b) = errors(&k, &render(&k, g, sigma_m, seed), g, x_m, &cfg);
            (m + a / 3.0, x.max(b))
        })
    }

    #[test]
    fn a_narrow_groove_or_ridge_is_followed_closer() {
        // A spine groove along the path, 6 mm beside it (2 mm deep, σ 8 mm wide), and a ridge
        // across the path (a shoulder blade's edge: 2 mm high, σ 8 mm wide): on 8 averaged
        // frames the fixed penalty's bias dominates there (measured: groove 3.04° → 2.86°
        // mean, ridge 0.50° / 3.49° → 0.43° / 3.27°).
        let groove =
            |x: f64, y: f64| smooth(x, y) + 0.002 * (-x * x / (2.0 * 0.008f64.powi(2))).exp();
        let ridge =
            |x: f64, y: f64| smooth(x, y) + 0.002 * (-y * y / (2.0 * 0.008f64.powi(2))).exp();
        let (old, new) = (
            errors3(&groove, SIGMA_8, 0.006, false),
            errors3(&groove, SIGMA_8, 0.006, true),
        );
        assert!(
            new.0 < 0.97 * old.0 && new.1 < old.1,
            "groove {old:?} → {new:?}"
        );
        let (old, new) = (
            errors3(&ridge, SIGMA_8, 0.006, false),
            errors3(&ridge, SIGMA_8, 0.006, true),
        );
        assert!(
            new.0 < 0.92 * old.0 && new.1 < 0.97 * old.1,
            "ridge {old:?} → {new:?}"
        );
    }

    #[test]
    fn a_smooth_back_keeps_its_fit_to_the_noise() {
        for sigma in [SIGMA_8, SIGMA_1] {
            let (old, new) = (
                errors3(&smooth, sigma, 0.006, false),
                errors3(&smooth, sigma, 0.006, true),
            );
            assert!(
                (new.0 - old.0).abs() < 0.01 && (new.1 - old.1).abs() < 0.03,
                "σ {sigma}: {old:?} → {new:?}"
            );
        }
    }

    #[test]
    fn an_outlier_cluster_is_not_followed() {
        // Half the pixels of a 2 cm disc on the path 4 mm nearer (flying pixels, a speckle
        // cluster): the biweight drops them, and the local penalty does not read them as
        // detail.
        let k = camera();
        let clean = render(&k, &smooth, SIGMA_8, 0);
        let mut speckled = clean.clone();
        let mut state = 77u64;
        for ((v, u), z) in speckled.indexed_iter_mut() {
            let (x, y) = (
                (u as f64 - k.ppx) / k.fx * 0.55,
                (v as f64 - k.ppy) / k.fy * 0.55,
            );
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            if (x - 0.006).powi(2) + y * y < 0.01f64.powi(2) && state.is_multiple_of(2) {
                *z -= 0.004;
            }
        }
        let cfg = SurfaceConfig::default();
        let base = errors(&k, &clean, &smooth, 0.006, &cfg);
        let with = errors(&k, &speckled, &smooth, 0.006, &cfg);
        assert!(
            with.0 < base.0 + 0.03 && with.1 < base.1 + 0.05,
            "{base:?} → {with:?}"
        );
    }
}
