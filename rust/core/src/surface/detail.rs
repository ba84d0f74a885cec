//! Finer detail where the knots cannot hold the back's shape. A bump narrower than a knot
//! span (the spinous processes of a thin back over the upper thoracic spine) leaves a pattern
//! in the last fit's residuals that no noise explains. There, a field on knots half as far
//! apart is fitted to the residuals around it and added on top, zero on and beyond its own
//! edge with its first and second derivatives (a hierarchical spline). Everywhere else the
//! surface is the fit as it was, to the bit. As the local penalty, it acts on averaged frames
//! only (a residual scale between the penalty's floor and `LOCAL_PENALTY_MAX_SCALE_M`): a
//! single frame's residual pattern is mostly its noise, exact depth's the rendering's facets.
//!
//! The test runs on the last fit's bins (half a knot square): the weighted mean residual `r̄`
//! of each bin's `W` samples against the fit at their centroid, scaled `z = r̄·√W / s` by the
//! bins' own robust spread `s` (the camera's noise as a bin's mean carries it, spatially
//! correlated noise included; at least a tenth of the samples' robust scale, a floor for a
//! frame nearly free of noise). Noise alone makes `Σ z²` over a 3 × 3 window of
//! bins a χ² with 9 degrees of freedom. A window flags its bins when that sum is beyond
//! [`SurfaceConfig::detail_threshold`](super::SurfaceConfig::detail_threshold) *and* its
//! residuals are coherent: a bump the knots cannot hold leaves neighbouring bins with
//! residuals of one sign, the camera's noise on independent pixels leaves them unrelated. The
//! coherence is `Σ zᵢ·zⱼ / √12` over the window's 12 pairs of side-by-side bins, each `z`
//! clipped to ±[`COHERENCE_CLIP`] so that an outlying bin (a cluster of flying pixels) weighs
//! in it as any 3-spread bin, not by its size (noise alone: mean 0, spread about 1). It must
//! exceed [`MIN_COHERENCE`]. Each connected group of flagged bins, grown by a knot, gets one
//! patch.

use super::robust::{Accumulator, Bins};
use super::spline::{self, Axis, HeightField, Sample};
use crate::error::Result;

/// Detail knots, in the fit's knot spacings.
const DETAIL_KNOTS: f64 = 0.5;
/// Bins of a detail fit, in detail knot spacings (as the fit's own bins).
const DETAIL_BIN_KNOTS: f64 = 0.5;
/// Patch margin around its flagged bins, in the fit's knot spacings: the residual of a bump
/// spreads about a knot span around it (the fit's own bending).
const MARGIN_KNOTS: f64 = 1.0;
/// Smallest side of a patch, in the fit's knot spacings (its pinned rings need room).
const MIN_SIDE_KNOTS: f64 = 3.0;
/// The detail fit's penalty, relative to the last fit's noise-scaled one (measured on the
/// population's drawn bodies: README, "Detail where the knots cannot follow").
pub(super) const DETAIL_PENALTY: f64 = 0.3;
/// Bins with less weight than this are not tested (their mean says little).
const MIN_BIN_WEIGHT: f64 = 4.0;
/// Window side, in bins.
const WINDOW: usize = 3;
/// The bins' spread `s` is at least this share of the samples' robust scale.
const MIN_SPREAD_SHARE: f64 = 0.1;
/// Each bin's standardised residual is clipped to ± this for the coherence (a bin 5 spreads
/// out weighs as a 3-spread one).
pub const COHERENCE_CLIP: f64 = 3.0;
/// Least coherence of a flagged window (measured on the accuracy bench's and the
/// population's drawn bodies: README, "Detail only where the residuals cohere"): the windows
/// of sub-knot bumps read 3–15, those noise sent past the χ² threshold −10 to +2.
pub const MIN_COHERENCE: f64 = 3.0;

/// The detail patches for `field`, the last fit of the weighted samples `local`/`weight`
/// (binned into `bins` as `samples`: cell means `(a, b, h, W)`), robust scale `scale_m`:
/// empty when no window of bins exceeds `threshold` (or `threshold` is 0). Each patch is
/// fitted to the residuals with penalty `lambda` (relative, as the fit's own).
#[allow(clippy::too_many_arguments)]
pub(super) fn refine(
    field: &HeightField,
    bins: &Bins,
    samples: &[Sample],
    local: &[[f64; 3]],
    weight: &[f64],
    scale_m: f64,
    threshold: f64,
    lambda: f64,
    band: &mut Vec<f64>,
) -> Result<Vec<HeightField>> {
    if !(threshold > 0.0 && scale_m > 0.0) {
        return Ok(Vec::new());
    }
    let flagged = flag(field, bins, samples, scale_m, threshold);
    if !flagged.iter().any(|&f| f) {
        return Ok(Vec::new());
    }
    let [n0, n1] = bins.shape();
    let knot = field.a.knot_m;
    let mut patches = Vec::new();
    for [lo, hi] in merged(groups(&flagged, n0, n1, bins), knot, field) {
        let ax = Axis::covering(lo[0], hi[0], DETAIL_KNOTS * knot);
        let bx = Axis::covering(lo[1], hi[1], DETAIL_KNOTS * knot);
        let data = residual_samples(field, ax, bx, local, weight);
        if data.len() < 16 {
            continue;
        }
        patches.push(spline::fit_detail(ax, bx, &data, lambda, band)?);
    }
    Ok(patches)
}

/// Per bin, whether a window holding it exceeds `threshold`.
fn flag(
    field: &HeightField,
    bins: &Bins,
    samples: &[Sample],
    scale_m: f64,
    threshold: f64,
) -> Vec<bool> {
    let [n0, n1] = bins.shape();
    // r̄·√W per bin (NaN: not tested).
    let mut zb = vec![f64::NAN; n0 * n1];
    for s in samples.iter().filter(|s| s[3] >= MIN_BIN_WEIGHT) {
        let r = s[2] - field.eval(s[0], s[1])[0];
        zb[bins.cell(&[s[0], s[1], 0.0]) as usize] = r * s[3].sqrt();
    }
    let mut mags: Vec<f64> = zb
        .iter()
        .filter(|v| v.is_finite())
        .map(|v| v.abs())
        .collect();
    let mut flagged = vec![false; n0 * n1];
    if mags.is_empty() || n0 < WINDOW || n1 < WINDOW {
        return flagged;
    }
    let mid = mags.len() / 2;
    let (_, median, _) = mags.select_nth_unstable_by(mid, f64::total_cmp);
    let spread = (1.4826 * *median).max(MIN_SPREAD_SHARE * scale_m);
    // Standardised once: squared for the χ², clipped for the coherence.
    let zs: Vec<f64> = zb.iter().map(|v| v / spread).collect();
    let z2: Vec<f64> = zs.iter().map(|z| z * z).collect();
    let clipped = |k: usize| zs[k].clamp(-COHERENCE_CLIP, COHERENCE_CLIP);
    for i in 0..=n0 - WINDOW {
        for j in 0..=n1 - WINDOW {
            // A window with an untested bin is not tested (NaN fails the comparison).
            let q: f64 = (0..WINDOW)
                .flat_map(|di| (0..WINDOW).map(move |dj| (i + di) * n1 + j + dj))
                .map(|k| z2[k])
                .sum();
            if q > threshold && coherence(&clipped, i * n1 + j, n1) > MIN_COHERENCE {
                for di in 0..WINDOW {
                    for dj in 0..WINDOW {
                        flagged[(i + di) * n1 + j + dj] = true;
                    }
                }
            }
        }
    }
    flagged
}

/// The coherence of the window whose first bin is `corner` (rows of `n1` bins) of clipped
/// residuals `z`: the sum of `z(k)·z(k′)` over its 12 pairs of side-by-side bins (along a row
/// and along a column), over the square root of their number: about a unit normal where the
/// residuals are independent.
fn coherence(z: &impl Fn(usize) -> f64, corner: usize, n1: usize) -> f64 {
    let mut sum = 0.0;
    let mut pairs = 0usize;
    for di in 0..WINDOW {
        for dj in 0..WINDOW {
            let k = corner + di * n1 + dj;
            if dj + 1 < WINDOW {
                sum += z(k) * z(k + 1);
                pairs += 1;
            }
            if di + 1 < WINDOW {
                sum += z(k) * z(k + n1);
                pairs += 1;
            }
        }
    }
    sum / (pairs as f64).sqrt()
}

/// Bounding boxes `[lo, hi]` (plane metres) of the 8-connected groups of flagged bins.
fn groups(flagged: &[bool], n0: usize, n1: usize, bins: &Bins) -> Vec<[[f64; 2]; 2]> {
    let mut seen = vec![false; flagged.len()];
    let mut out = Vec::new();
    let mut stack = Vec::new();
    for start in 0..flagged.len() {
        if !flagged[start] || seen[start] {
            continue;
        }
        seen[start] = true;
        stack.push(start);
        let (mut lo, mut hi) = ([usize::MAX; 2], [0usize; 2]);
        while let Some(k) = stack.pop() {
            let (i, j) = (k / n1, k % n1);
            lo = [lo[0].min(i), lo[1].min(j)];
            hi = [hi[0].max(i), hi[1].max(j)];
            for di in -1i64..=1 {
                for dj in -1i64..=1 {
                    let (ii, jj) = (i as i64 + di, j as i64 + dj);
                    if ii < 0 || jj < 0 || ii >= n0 as i64 || jj >= n1 as i64 {
                        continue;
                    }
                    let kk = ii as usize * n1 + jj as usize;
                    if flagged[kk] && !seen[kk] {
                        seen[kk] = true;
                        stack.push(kk);
                    }
                }
            }
        }
        let (a0, b0) = bins.corner(lo[0], lo[1]);
        let (a1, b1) = bins.corner(hi[0] + 1, hi[1] + 1);
        out.push([[a0, b0], [a1, b1]]);
    }
    out
}

/// The groups' boxes grown by the margin to at least the smallest side, clipped to the
/// field's grid, and merged where they overlap.
fn merged(boxes: Vec<[[f64; 2]; 2]>, knot: f64, field: &HeightField) -> Vec<[[f64; 2]; 2]> {
    let limits = [
        (field.a.origin_m, field.a.end_m()),
        (field.b.origin_m, field.b.end_m()),
    ];
    let grow = |[lo, hi]: [[f64; 2]; 2]| -> [[f64; 2]; 2] {
        let mut out = [[0.0; 2]; 2];
        for d in 0..2 {
            let (mut l, mut h) = (lo[d] - MARGIN_KNOTS * knot, hi[d] + MARGIN_KNOTS * knot);
            let short = MIN_SIDE_KNOTS * knot - (h - l);
            if short > 0.0 {
                l -= 0.5 * short;
                h += 0.5 * short;
            }
            out[0][d] = l.max(limits[d].0);
            out[1][d] = h.min(limits[d].1);
        }
        out
    };
    let mut rects: Vec<[[f64; 2]; 2]> = boxes.into_iter().map(grow).collect();
    let overlap = |p: &[[f64; 2]; 2], q: &[[f64; 2]; 2]| {
        (0..2).all(|d| p[0][d] < q[1][d] && q[0][d] < p[1][d])
    };
    loop {
        let mut joined = false;
        'outer: for i in 0..rects.len() {
            for j in i + 1..rects.len() {
                if overlap(&rects[i], &rects[j]) {
                    let q = rects.swap_remove(j);
                    let p = &mut rects[i];
                    for d in 0..2 {
                        p[0][d] = p[0][d].min(q[0][d]);
                        p[1][d] = p[1][d].max(q[1][d]);
                    }
                    joined = true;
                    break 'outer;
                }
            }
        }
        if !joined {
            break;
        }
    }
    // Narrower than the smallest side after clipping (at the grid's edge): no room.
    rects.retain(|r| (0..2).all(|d| r[1][d] - r[0][d] >= MIN_SIDE_KNOTS * knot * 0.999));
    rects
}

/// The weighted samples inside the grid `ax × bx`, binned (cell means, in cell order, as the
/// fit's own bins) and given as their residuals against `field` at the cell means.
fn residual_samples(
    field: &HeightField,
    ax: Axis,
    bx: Axis,
    local: &[[f64; 3]],
    weight: &[f64],
) -> Vec<Sample> {
    let bins = Bins::new(ax, bx, DETAIL_BIN_KNOTS * ax.knot_m);
    let mut acc = Accumulator::new(&bins, Vec::new());
    let (a0, a1, b0, b1) = (ax.origin_m, ax.end_m(), bx.origin_m, bx.end_m());
    for (q, &w) in local.iter().zip(weight) {
        // NaN (a hole) fails every comparison.
        if w > 0.0 && q[0] > a0 && q[0] < a1 && q[1] > b0 && q[1] < b1 {
            acc.add(bins.cell(q), q, w);
        }
    }
    let mut out = Vec::new();
    acc.take_into(&mut out);
    for s in &mut out {
        s[2] -= field.eval(s[0], s[1])[0];
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::DepthView;
    use crate::surface::test_backs::{
        camera, errors, path_pixels, render, smooth, SIGMA_1, SIGMA_8,
    };
    use crate::surface::SurfaceConfig;
    use crate::surface_stroke::{plan_surface_stroke, SurfacePlan, SurfacePlanConfig};

    /// A bony bump on the path 3 cm from its middle: 1.5 mm high, σ 4 mm (its normal turns
    /// some 13° within a centimetre, as a thin back's spinous process).
    fn bumpy(x: f64, y: f64) -> f64 {
        let (dx, dy) = (x - 0.006, y - 0.03);
        smooth(x, y) + 0.0015 * (-(dx * dx + dy * dy) / (2.0 * 0.004f64.powi(2))).exp()
    }

    /// The default surface plan with `surface` along `pixels`.
    fn plan(view: &DepthView<'_>, pixels: &[[f64; 2]], surface: SurfaceConfig) -> SurfacePlan {
        let cfg = SurfacePlanConfig {
            surface,
            ..SurfacePlanConfig::default()
        };
        plan_surface_stroke(view, &camera(), pixels, &cfg, None).unwrap()
    }

    fn off() -> SurfaceConfig {
        SurfaceConfig {
            detail_threshold: 0.0,
            ..SurfaceConfig::default()
        }
    }

    #[test]
    fn a_bump_narrower_than_a_knot_gets_its_detail() {
        let k = camera();
        for seed in 0..2 {
            let depth = render(&k, &bumpy, SIGMA_8, seed);
            let before = errors(&k, &depth, &bumpy, 0.006, &off());
            let after = errors(&k, &depth, &bumpy, 0.006, &SurfaceConfig::default());
            assert!(
                after.1 < 0.6 * before.1 && after.0 < before.0,
                "seed {seed}: {before:?} → {after:?}"
            );
        }
    }

    #[test]
    fn a_smooth_back_is_fitted_as_it_was() {
        let k = camera();
        let pixels = path_pixels(&k, &smooth, 0.006);
        for sigma in [SIGMA_8, SIGMA_1] {
            for seed in 0..3 {
                let depth = render(&k, &smooth, sigma, seed);
                let view = DepthView::Metres(depth.view());
                let with = plan(&view, &pixels, SurfaceConfig::default());
                let without = plan(&view, &pixels, off());
                assert_eq!(
                    with.normals_camera, without.normals_camera,
                    "σ {sigma}, seed {seed}"
                );
                assert_eq!(with.waypoints_camera, without.waypoints_camera);
            }
        }
    }

    #[test]
    fn a_quantised_frame_is_fitted_by_the_global_rule() {
        // Depth rounded to 1 mm with little noise: the residuals are the rounding's staircase,
        // which neither the detail nor the local penalty may take for the back's shape.
        let k = camera();
        let pixels = path_pixels(&k, &bumpy, 0.006);
        let global = SurfaceConfig {
            local_penalty: false,
            ..off()
        };
        for sigma in [0.0, 0.0001] {
            let depth = render(&k, &bumpy, sigma, 0);
            let raw = depth.mapv(|z| (z as f64 * 1000.0).round() as u16);
            let metres = raw.mapv(|r| (r as f64 * 0.001) as f32);
            for view in [
                DepthView::Raw {
                    data: raw.view(),
                    depth_scale: 0.001,
                },
                DepthView::Metres(metres.view()),
            ] {
                let default = plan(&view, &pixels, SurfaceConfig::default());
                let global = plan(&view, &pixels, global);
                assert_eq!(default.normals_camera, global.normals_camera, "σ {sigma}");
            }
        }
        // The mean of 8 such frames with a D435's noise (1.2 mm) before each rounding is
        // dithered: its bump gets detail.
        let mut sum = ndarray::Array2::<f32>::zeros((k.height, k.width));
        for seed in 0..8 {
            let raw = render(&k, &bumpy, 0.0012, seed).mapv(|z| (z as f64 * 1000.0).round());
            sum = sum + raw.mapv(|r| (r * 0.001 / 8.0) as f32);
        }
        let before = errors(&k, &sum, &bumpy, 0.006, &off());
        let after = errors(&k, &sum, &bumpy, 0.006, &SurfaceConfig::default());
        assert!(after.1 < 0.8 * before.1, "{before:?} → {after:?}");
    }

    /// Which bins `flag` marks on a zero field over a 6 cm square (5 mm bins, threshold 40)
    /// whose bins' standardised residuals are unit normals of `seed` plus `extra(i, j)`.
    fn flagged_with(seed: u64, extra: impl Fn(usize, usize) -> f64) -> Vec<bool> {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let mut normal = move || {
            let (u1, u2): (f64, f64) = (1.0 - rng.random::<f64>(), rng.random::<f64>());
            (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
        };
        let ax = Axis::covering(0.0, 0.06, 0.01);
        let field = spline::fit(ax, ax, &grid(0.06, |_, _| 0.0), 0.05).unwrap();
        let bins = Bins::new(ax, ax, 0.005);
        let [n0, n1] = bins.shape();
        // Weight 9 and a mean of z·σ/3: r̄·√W = z·σ, σ = 0.3 mm (8 frames' bins).
        let sigma = 3e-4;
        let samples: Vec<Sample> = (0..n0)
            .flat_map(|i| (0..n1).map(move |j| (i, j)))
            .map(|(i, j)| {
                let (a, b) = bins.corner(i, j);
                let z = normal() + extra(i, j);
                [a + 0.0025, b + 0.0025, z * sigma / 3.0, 9.0]
            })
            .collect();
        flag(&field, &bins, &samples, sigma, 40.0)
    }

    #[test]
    fn detail_is_set_off_by_coherent_residuals_not_by_outlying_ones() {
        let mut counts = [0usize; 3];
        for seed in 0..40 {
            assert!(
                !flagged_with(seed, |_, _| 0.0).iter().any(|&f| f),
                "noise, seed {seed}"
            );
            let cases: [&dyn Fn(usize, usize) -> f64; 3] = [
                // A 2 × 2 block of bins 4.5 spreads up (a bump narrower than a knot).
                &|i, j| 4.5 * ((6..8).contains(&i) && (6..8).contains(&j)) as u8 as f64,
                // One bin 7 spreads out (a cluster of flying pixels): its windows' sums of
                // squares are at least 49, beyond the threshold of the χ² alone.
                &|i, j| 7.0 * ((i, j) == (6, 6)) as u8 as f64,
                // Two side by side, 5 up and 5 down (a depth step's ringing): at least 50.
                &|i, j| {
                    5.0 * ((i, j) == (6, 6)) as u8 as f64 - 5.0 * ((i, j) == (6, 7)) as u8 as f64
                },
            ];
            for (count, extra) in counts.iter_mut().zip(cases) {
                *count += flagged_with(seed, extra).iter().any(|&f| f) as usize;
            }
        }
        // The χ² alone sets the outlying two off on 37 and 36 of the 40 seeds.
        assert_eq!(counts[0], 40, "{counts:?}");
        assert!(counts[1] <= 10 && counts[2] <= 4, "{counts:?}");
    }

    /// Samples `(a, b, h, 1)` of `h` on a 1 mm grid over `[0, side]²`.
    fn grid(side: f64, h: impl Fn(f64, f64) -> f64) -> Vec<Sample> {
        let n = (side / 0.001) as usize;
        (0..=n)
            .flat_map(|i| (0..=n).map(move |j| (i as f64 * 0.001, j as f64 * 0.001)))
            .map(|(a, b)| [a, b, h(a, b), 1.0])
            .collect()
    }

    #[test]
    fn a_detail_field_vanishes_on_its_edge_and_holds_the_bump_inside() {
        let bump = |a: f64, b: f64| {
            0.001 * (-((a - 0.015).powi(2) + (b - 0.015).powi(2)) / (2.0 * 0.003f64.powi(2))).exp()
        };
        let (ax, bx) = (
            Axis::covering(0.0, 0.03, 0.005),
            Axis::covering(0.0, 0.03, 0.005),
        );
        let f = spline::fit_detail(ax, bx, &grid(0.03, bump), 1e-4, &mut Vec::new()).unwrap();
        let [h, _, _] = f.eval(0.015, 0.015);
        assert!((h - 0.001).abs() < 1e-4, "{h}");
        let (lo, hi) = (ax.origin_m, ax.end_m());
        for t in [0.0, 0.3, 0.5, 0.9] {
            let x = lo + t * (hi - lo);
            for p in [[lo, x], [hi, x], [x, lo], [x, hi]] {
                let v = f.eval(p[0], p[1]);
                assert!(v.iter().all(|c| c.abs() < 1e-12), "{p:?}: {v:?}");
            }
        }
        // Added to a coarser field, it counts only inside its grid.
        let mut coarse = spline::fit(
            Axis::covering(-0.02, 0.05, 0.01),
            Axis::covering(-0.02, 0.05, 0.01),
            &grid(0.03, |_, _| 0.0),
            0.05,
        )
        .unwrap();
        coarse.detail.push(f);
        assert!((coarse.eval(0.015, 0.015)[0] - h).abs() < 1e-9);
        assert!(coarse.eval(0.04, 0.015)[0].abs() < 1e-9);
    }

    #[test]
    fn a_detail_field_needs_room_for_its_pinned_rings() {
        let small = Axis::covering(0.0, 0.015, 0.005);
        let e = spline::fit_detail(
            small,
            small,
            &grid(0.015, |_, _| 0.0),
            1e-4,
            &mut Vec::new(),
        );
        assert!(e.is_err());
    }
}
