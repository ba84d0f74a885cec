//! The band's pixels, each once.
//!
//! The lattice takes the pixel nearest each of its points. Along an image row or column its
//! points are the pixels themselves, but where the path runs oblique to the image's rows, or
//! bends, some pixels are taken twice and others never: at 45°, 21 % twice and 17 % not at
//! all (a band of one D435 frame's noise then weighs like 0.74 of its pixels, and the fit's
//! noise error grows by about 15 %). The lattice stays the band's structure — its regions,
//! coverage and edge checks are per station — while the fit takes every pixel inside it once:
//! a repeated pixel's later samples are left out, and a pixel the lattice passed over between
//! taken pixels (on both sides along a row or a column) is added, in the region of the
//! neighbour whose depth it continues.

use super::band::{one_surface, Lattice, Regions, Sampler, NO_PIXEL, NO_REGION};

/// A pixel no lattice sample took (in [`Footprint::build`]'s map).
const FREE: u32 = u32::MAX;

/// What the fit takes beyond the lattice, and what it leaves out of it.
#[derive(Default)]
pub(super) struct Footprint {
    /// Per lattice sample, the sample that took its pixel first (itself when it did, or when
    /// it lies outside the image); empty when no pixel was taken twice.
    pub owner: Vec<u32>,
    /// Camera points (metres) of the pixels inside the band no lattice sample took, with
    /// valid depth.
    pub extra: Vec<[f64; 3]>,
    /// The region of each of `extra`.
    pub extra_label: Vec<u32>,
    /// Lattice samples with valid depth whose pixel an earlier sample took.
    pub repeated_valid: usize,
}

impl Footprint {
    /// The footprint of `lattice` (spacing `stride` pixels; focal length `f` pixels) with its
    /// `regions`. Pixels are added only when the lattice is no coarser than the pixels
    /// (`stride ≤ 1`): a coarser one samples the band by design. `map` (taken, returned)
    /// holds the pixel map of the lattice's bounding box.
    pub(super) fn build(
        lattice: &Lattice,
        regions: &Regions,
        sampler: &Sampler<'_, '_>,
        stride: f64,
        f: f64,
        map: &mut Vec<u32>,
    ) -> Self {
        if lattice.is_pixel_grid() {
            return Self::default();
        }
        let (mut c0, mut c1, mut r0, mut r1) = (u16::MAX, 0, u16::MAX, 0);
        for &[c, r] in &lattice.pixel {
            if c != NO_PIXEL[0] {
                (c0, c1, r0, r1) = (c0.min(c), c1.max(c), r0.min(r), r1.max(r));
            }
        }
        if c0 > c1 {
            return Self::default();
        }
        let (c0, r0) = (c0 as usize, r0 as usize);
        let (bw, r1) = (c1 as usize - c0 + 1, r1 as usize);
        let at = |[c, r]: [u16; 2]| (r as usize - r0) * bw + (c as usize - c0);
        let bh = r1 - r0 + 1;
        map.clear();
        map.resize(bw * bh, FREE);
        // Per row of the box, the first and last column taken (bounding the scan below).
        let mut span = vec![(u16::MAX, 0u16); bh];
        let mut owner: Vec<u32> = Vec::new();
        let mut out_repeated = 0;
        for (k, &px) in lattice.pixel.iter().enumerate() {
            if px == NO_PIXEL {
                continue;
            }
            let sp = &mut span[px[1] as usize - r0];
            *sp = (sp.0.min(px[0]), sp.1.max(px[0]));
            let m = &mut map[at(px)];
            if *m == FREE {
                *m = k as u32;
            } else {
                if owner.is_empty() {
                    owner = (0..lattice.pixel.len() as u32).collect();
                }
                owner[k] = *m;
                out_repeated += !lattice.p[k][2].is_nan() as usize;
            }
        }
        let mut out = Self {
            owner,
            repeated_valid: out_repeated,
            ..Self::default()
        };
        if stride > 1.0 {
            return out;
        }
        // A skipped pixel lies between taken ones along its row or its column.
        let p = &lattice.p;
        for (r, &(first, last)) in span.iter().enumerate().take(bh.saturating_sub(1)).skip(1) {
            if first >= last {
                continue;
            }
            for c in first as usize - c0 + 1..last as usize - c0 {
                let i = r * bw + c;
                if map[i] != FREE {
                    continue;
                }
                let (l, rt, up, dn) = (map[i - 1], map[i + 1], map[i - bw], map[i + bw]);
                if !((l != FREE && rt != FREE) || (up != FREE && dn != FREE)) {
                    continue;
                }
                let Some(q) = sampler.at_pixel(c0 + c, r0 + r) else {
                    continue;
                };
                // The region of the taken neighbour whose depth is nearest, when one surface
                // explains the step (the regions' own rule at one pixel's spacing).
                let mut best: Option<(f64, u32)> = None;
                for k in [l, rt, up, dn] {
                    if k == FREE || regions.label[k as usize] == NO_REGION {
                        continue;
                    }
                    let step = (p[k as usize][2] - q[2]).abs();
                    if best.is_none_or(|(s, _)| step < s) {
                        best = Some((step, k));
                    }
                }
                if let Some((_, k)) = best {
                    if one_surface(q[2], p[k as usize][2], 1.0, f, regions.min_jump_m) {
                        out.extra.push(q);
                        out.extra_label.push(regions.label[k as usize]);
                    }
                }
            }
        }
        out
    }

    /// Whether lattice sample `k`'s pixel was taken by an earlier sample.
    #[inline]
    pub(super) fn repeats(&self, k: usize) -> bool {
        k < self.owner.len() && self.owner[k] as usize != k
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::{DepthRange, DepthView};
    use crate::surface::band::Lattice;
    use crate::surface::curve::ImageCurve;
    use crate::surface::test_backs::{camera, errors_along, render, smooth, SIGMA_1};
    use crate::surface::{SurfaceConfig, JUMP_M};

    /// The pixels the fit takes of a straight band at `deg` from the image's columns, 200 px
    /// long and ±`half` px wide, on a flat frame: (the pixels of the fresh samples and the
    /// extra pixels, each with how often it was taken; the band's half-width and direction).
    fn taken(deg: f64, half: i64) -> (std::collections::HashMap<(usize, usize), usize>, [f64; 2]) {
        let k = camera();
        let depth = ndarray::Array2::<f32>::from_elem((k.height, k.width), 0.55);
        let view = DepthView::Metres(depth.view());
        let sampler = Sampler::new(&view, &k, DepthRange::default(), None);
        let a = deg.to_radians();
        let t = [a.sin(), a.cos()];
        let c = [k.ppx, k.ppy];
        let ends = [-100.0, 100.0].map(|s| [c[0] + s * t[0], c[1] + s * t[1]]);
        let (curve, _, _) = ImageCurve::through(&ends, 0.0);
        let ni = curve.length_px().floor() as usize + 1;
        let lattice = Lattice::build(&sampler, &curve, 1.0, ni, half, Vec::new());
        let regions = Regions::label(&lattice, 1.0, k.fx, JUMP_M, [0.0, 0.0, 0.55], Vec::new());
        let fp = Footprint::build(&lattice, &regions, &sampler, 1.0, k.fx, &mut Vec::new());
        let mut count = std::collections::HashMap::new();
        let pixel_of = |q: &[f64; 3]| {
            (
                (q[0] / q[2] * k.fx + k.ppx).round() as usize,
                (q[1] / q[2] * k.fy + k.ppy).round() as usize,
            )
        };
        for (kk, q) in lattice.p.iter().enumerate() {
            if !fp.repeats(kk) {
                *count.entry(pixel_of(q)).or_insert(0) += 1;
            }
        }
        for q in &fp.extra {
            *count.entry(pixel_of(q)).or_insert(0) += 1;
        }
        assert_eq!(fp.extra_label.len(), fp.extra.len());
        (count, t)
    }

    #[test]
    fn an_oblique_band_takes_each_of_its_pixels_once() {
        let half = 20;
        for deg in [0.0, 30.0, 45.0, 60.0, 90.0, 135.0] {
            let (count, t) = taken(deg, half);
            assert!(
                count.values().all(|&n| n == 1),
                "{deg}°: a pixel taken twice"
            );
            // Every pixel whose centre lies a pixel inside the band's rectangle is taken.
            let k = camera();
            let mut inside = 0;
            for v in 0..k.height {
                for u in 0..k.width {
                    let d = [u as f64 - k.ppx, v as f64 - k.ppy];
                    let along = d[0] * t[0] + d[1] * t[1];
                    let across = -d[0] * t[1] + d[1] * t[0];
                    if along.abs() <= 99.0 && across.abs() <= half as f64 - 1.0 {
                        inside += 1;
                        assert!(
                            count.contains_key(&(u, v)),
                            "{deg}°: pixel ({u}, {v}) skipped"
                        );
                    }
                }
            }
            // And hardly any beyond it: the rectangle's rim is a pixel wide.
            let rim = 2.0 * (200.0 + 2.0 * half as f64) * 1.5;
            assert!(
                (count.len() as f64) < inside as f64 + rim,
                "{deg}°: {} taken for {inside} inside",
                count.len()
            );
        }
    }

    #[test]
    fn an_oblique_stroke_weighs_the_noise_as_a_vertical_one() {
        // One D435 frame's noise on a smooth back: the mean error of a path at 45° to the
        // image's columns and of a vertical one, over the same frames. Sampling the lattice's
        // nearest pixels alone, the oblique one read 17 % more (0.44° against 0.38°).
        let k = camera();
        let cfg = SurfaceConfig::default();
        let ends = |deg: f64| {
            let a: f64 = deg.to_radians();
            [-90.0, 90.0].map(|s| [k.ppx + s * a.sin(), k.ppy + s * a.cos()])
        };
        let (mut vertical, mut oblique) = (0.0, 0.0);
        for seed in 0..12 {
            let depth = render(&k, &smooth, SIGMA_1, seed);
            vertical += errors_along(&k, &depth, &smooth, &ends(0.0), &cfg).0;
            oblique += errors_along(&k, &depth, &smooth, &ends(45.0), &cfg).0;
        }
        let ratio = oblique / vertical;
        assert!(ratio < 1.08, "oblique / vertical noise error {ratio:.3}");
    }
}
