//! The band of depth samples around the path (a lattice following the image curve) and its
//! connected regions of one surface, with each region's size and principal-plane sums
//! gathered while it is labelled (one pass over the samples for both).

use crate::camera::{DepthRange, DepthView, Intrinsics};
use crate::profile::PointFilter;

use super::curve::ImageCurve;
use super::INCIDENCE_TAN;
#[cfg(doc)]
use super::JUMP_M;

/// Region label of a hole (no valid depth).
pub(super) const NO_REGION: u32 = u32::MAX;

/// Depth samples of the frame at whole pixels, camera frame: the nearest pixel to `(u, v)`,
/// its depth accepted by `range` and, when given, by `keep`.
pub(super) struct Sampler<'a, 'd> {
    depth: &'a DepthView<'d>,
    range: DepthRange,
    keep: Option<PointFilter<'a>>,
    /// `(u − ppx) / fx` per image column and `(v − ppy) / fy` per row (the deprojection's
    /// own arithmetic, once per column/row instead of once per sample).
    ray_x: Vec<f64>,
    ray_y: Vec<f64>,
}

impl<'a, 'd> Sampler<'a, 'd> {
    pub(super) fn new(
        depth: &'a DepthView<'d>,
        intrinsics: &Intrinsics,
        range: DepthRange,
        keep: Option<PointFilter<'a>>,
    ) -> Self {
        let ray_x = (0..intrinsics.width)
            .map(|u| (u as f64 - intrinsics.ppx) / intrinsics.fx)
            .collect();
        let ray_y = (0..intrinsics.height)
            .map(|v| (v as f64 - intrinsics.ppy) / intrinsics.fy)
            .collect();
        Self {
            depth,
            range,
            keep,
            ray_x,
            ray_y,
        }
    }

    /// The camera point at the pixel nearest `(u, v)`, or None (outside, hole, out of range,
    /// vetoed).
    #[inline]
    pub(super) fn at(&self, u: f64, v: f64) -> Option<[f64; 3]> {
        self.nearest(u, v)
            .and_then(|(iu, iv)| self.at_pixel(iu, iv))
    }

    /// The camera point of pixel `(iu, iv)` of the image, or None (hole, out of range,
    /// vetoed).
    pub(super) fn at_pixel(&self, iu: usize, iv: usize) -> Option<[f64; 3]> {
        match self.depth {
            DepthView::Raw { data, depth_scale } => self
                .pixel_or_veto(iu, iv, &|r, c| data[(r, c)] as f64 * depth_scale)
                .ok(),
            DepthView::Metres(d) => self.pixel_or_veto(iu, iv, &|r, c| d[(r, c)] as f64).ok(),
        }
    }

    /// The pixel `(column, row)` nearest `(u, v)`, or None outside the image.
    #[inline(always)]
    fn nearest(&self, u: f64, v: f64) -> Option<(usize, usize)> {
        // The cast truncates, which is rounding for u, v > −0.5 (and avoids a libm call per
        // pixel). NaN fails the test. Through i64 (the cheaper conversion): the same index
        // below 2⁶³, and beyond it one the image does not hold either way.
        if !(u > -0.5 && v > -0.5) {
            return None;
        }
        let (iu, iv) = ((u + 0.5) as i64 as usize, (v + 0.5) as i64 as usize);
        (iu < self.ray_x.len() && iv < self.ray_y.len()).then_some((iu, iv))
    }

    /// The camera point of pixel `(iu, iv)` (inside the image), or why not: `Err(true)` when
    /// the `keep` filter vetoed it, `Err(false)` at a hole or out of range.
    #[inline(always)]
    fn pixel_or_veto(
        &self,
        iu: usize,
        iv: usize,
        z_at: &impl Fn(usize, usize) -> f64,
    ) -> std::result::Result<[f64; 3], bool> {
        // 0 is "no depth" (a raw 0 scales to 0); NaN fails every comparison.
        let z = z_at(iv, iu);
        if !(z > 0.0 && self.range.accepts(z)) {
            return Err(false);
        }
        let p = [self.ray_x[iu] * z, self.ray_y[iv] * z, z];
        match self.keep {
            Some(k) if !k(&p) => Err(true),
            _ => Ok(p),
        }
    }
}

/// The lattice: station `i` every `stride` pixels of arc length along the curve, offset
/// `j ∈ −half..=half` strides across it; sample `k = i·nj + (j + half)`.
pub(super) struct Lattice {
    pub ni: usize,
    pub nj: usize,
    pub half: i64,
    /// Camera-frame point of each sample (metres); `z` is NaN at a hole.
    pub p: Vec<[f64; 3]>,
    /// Samples with valid depth.
    pub n_valid: usize,
    /// Per sample, whether the `keep` filter vetoed it (the arm's own pixel); empty when no
    /// filter was given.
    pub vetoed: Vec<bool>,
    /// Per sample, its pixel `[column, row]`, [`NO_PIXEL`] outside the image (images are at
    /// most 4096 pixels wide and high).
    pub pixel: Vec<[u16; 2]>,
}

/// [`Lattice::pixel`] of a sample outside the image.
pub(super) const NO_PIXEL: [u16; 2] = [u16::MAX; 2];

impl Lattice {
    /// The lattice, its points in `storage` (taken: a previous fit's buffer, reused).
    pub(super) fn build(
        sampler: &Sampler<'_, '_>,
        curve: &ImageCurve,
        stride: f64,
        ni: usize,
        half: i64,
        storage: Vec<[f64; 3]>,
    ) -> Self {
        // The depth lookup `(row, col) → metres` (0 or NaN at a hole), specialised to the
        // frame's encoding and layout.
        let w = sampler.ray_x.len();
        let s = sampler;
        match sampler.depth {
            DepthView::Raw { data, depth_scale } => match data.as_slice() {
                Some(d) => {
                    let z = |r: usize, c: usize| d[r * w + c] as f64 * depth_scale;
                    Self::build_with(s, &z, curve, stride, ni, half, storage)
                }
                None => {
                    let z = |r: usize, c: usize| data[(r, c)] as f64 * depth_scale;
                    Self::build_with(s, &z, curve, stride, ni, half, storage)
                }
            },
            DepthView::Metres(m) => match m.as_slice() {
                Some(d) => {
                    let z = |r: usize, c: usize| d[r * w + c] as f64;
                    Self::build_with(s, &z, curve, stride, ni, half, storage)
                }
                None => {
                    let z = |r: usize, c: usize| m[(r, c)] as f64;
                    Self::build_with(s, &z, curve, stride, ni, half, storage)
                }
            },
        }
    }

    #[inline(always)]
    fn build_with(
        sampler: &Sampler<'_, '_>,
        z_at: &impl Fn(usize, usize) -> f64,
        curve: &ImageCurve,
        stride: f64,
        ni: usize,
        half: i64,
        mut p: Vec<[f64; 3]>,
    ) -> Self {
        let nj = (2 * half + 1) as usize;
        p.clear();
        p.reserve(ni * nj);
        let mut n_valid = 0;
        let hole = [f64::NAN; 3];
        let mut cursor = 0;
        // The arm's own pixels are recorded (with a filter only), to say so when they hide the
        // back.
        let track = sampler.keep.is_some();
        let mut vetoed = Vec::with_capacity(if track { ni * nj } else { 0 });
        let mut pixel = Vec::with_capacity(ni * nj);
        for i in 0..ni {
            let (c, t) = curve.at_from(i as f64 * stride, &mut cursor);
            let across = [-t[1], t[0]];
            for j in -half..=half {
                let d = j as f64 * stride;
                let sample = match sampler.nearest(c[0] + d * across[0], c[1] + d * across[1]) {
                    Some((iu, iv)) => {
                        pixel.push([iu as u16, iv as u16]);
                        sampler.pixel_or_veto(iu, iv, z_at)
                    }
                    None => {
                        pixel.push(NO_PIXEL);
                        Err(false)
                    }
                };
                if track {
                    vetoed.push(sample == Err(true));
                }
                match sample {
                    Ok(q) => {
                        n_valid += 1;
                        p.push(q);
                    }
                    Err(_) => p.push(hole),
                }
            }
        }
        Self {
            ni,
            nj,
            half,
            p,
            n_valid,
            vetoed,
            pixel,
        }
    }

    /// Whether the samples are the pixels of an image-aligned grid: sample `(i, j)` at the
    /// first sample's pixel plus `i·A + j·B`, with `A` and `B` perpendicular one-pixel steps
    /// along the image's rows or columns (a straight path along a column or a row, the
    /// lattice a pixel apart): then every pixel of the band is taken once and none is skipped.
    pub(super) fn is_pixel_grid(&self) -> bool {
        let (ni, nj, p) = (self.ni, self.nj, &self.pixel);
        if ni < 2 || nj < 2 || p.len() != ni * nj || p.contains(&NO_PIXEL) {
            return false;
        }
        let step =
            |a: [u16; 2], b: [u16; 2]| [b[0] as i32 - a[0] as i32, b[1] as i32 - a[1] as i32];
        let (a, b) = (step(p[0], p[nj]), step(p[0], p[1]));
        let unit = |s: [i32; 2]| s[0].abs() + s[1].abs() == 1;
        if !unit(a) || !unit(b) || a[0] * b[0] + a[1] * b[1] != 0 {
            return false;
        }
        let origin = [p[0][0] as i32, p[0][1] as i32];
        p.chunks_exact(nj).enumerate().all(|(i, row)| {
            let start = [origin[0] + i as i32 * a[0], origin[1] + i as i32 * a[1]];
            row.iter().enumerate().all(|(j, q)| {
                q[0] as i32 == start[0] + j as i32 * b[0]
                    && q[1] as i32 == start[1] + j as i32 * b[1]
            })
        })
    }

    /// Whether lattice column `jj` lies in the inner half of the band.
    #[inline]
    pub(super) fn is_near(&self, jj: usize) -> bool {
        super::coverage::lattice_near(jj, self.half)
    }
}

/// Sums over one region's points `d = p − reference`: count, Σd, Σddᵀ (upper triangle).
#[derive(Clone, Copy, Default)]
pub(super) struct Moments {
    pub n: usize,
    pub s: [f64; 3],
    /// xx, xy, xz, yy, yz, zz.
    pub ss: [f64; 6],
}

impl Moments {
    fn merge(&mut self, o: &Self) {
        self.n += o.n;
        for (a, b) in self.s.iter_mut().zip(o.s) {
            *a += b;
        }
        for (a, b) in self.ss.iter_mut().zip(o.ss) {
            *a += b;
        }
    }

    #[inline]
    fn add(&mut self, d: [f64; 3]) {
        self.n += 1;
        for (s, x) in self.s.iter_mut().zip(d) {
            *s += x;
        }
        self.ss[0] += d[0] * d[0];
        self.ss[1] += d[0] * d[1];
        self.ss[2] += d[0] * d[2];
        self.ss[3] += d[1] * d[1];
        self.ss[4] += d[1] * d[2];
        self.ss[5] += d[2] * d[2];
    }
}

/// 4-connected regions of valid samples whose depths differ by at most what one surface at
/// 80° incidence explains (and at least [`JUMP_M`], more on a frame whose noise alone would
/// split the back: [`noise_scale_m`]).
pub(super) struct Regions {
    /// Region of each sample, [`NO_REGION`] at holes; regions are numbered in the order of
    /// their first sample.
    pub label: Vec<u32>,
    /// Samples per region.
    pub size: Vec<usize>,
    /// Samples per region in the inner half of the band.
    pub near: Vec<usize>,
    /// Moments of each region's points about the reference point.
    pub moments: Vec<Moments>,
    /// The smallest depth step between neighbours that split two regions (metres).
    pub min_jump_m: f64,
}

/// Whether neighbours `spacing_px` pixels apart at depths `z` (valid) and `zm` (metres) lie
/// on one surface, for a focal length of `f` pixels: their step is at most
/// `max(min_jump_m, spacing_px·min(z, zm)·tan 80° / f)` (`min_jump_m`: [`JUMP_M`], or more on a
/// noisy frame). A hole's NaN `zm` fails: the comparisons are `min` and `max` exactly (a NaN
/// `zm` picks `z`, as `min` does), without their NaN handling.
#[inline(always)]
pub(super) fn one_surface(z: f64, zm: f64, spacing_px: f64, f: f64, min_jump_m: f64) -> bool {
    let lo = if zm < z { zm } else { z };
    let s = spacing_px * INCIDENCE_TAN / f * lo;
    (zm - z).abs() <= if s > min_jump_m { s } else { min_jump_m }
}

/// The root of `k` in the forest `parent` (every pointer goes to a smaller index), halving
/// the path on the way.
#[inline]
fn find(parent: &mut [u32], mut k: u32) -> u32 {
    while parent[k as usize] != k {
        let up = parent[parent[k as usize] as usize];
        parent[k as usize] = up;
        k = up;
    }
    k
}

impl Regions {
    /// Labels the lattice with spacing `stride` pixels and focal length `f` pixels: one scan
    /// joining each sample to its neighbours before it (along and across the path) in a
    /// union–find forest whose roots are each region's first sample, then one scan numbering
    /// the roots in order (the same regions and numbers a flood fill from each unlabelled
    /// sample in turn gives), with each region's moments about `reference`.
    /// `storage` (taken) holds the labels.
    pub(super) fn label(
        lattice: &Lattice,
        stride: f64,
        f: f64,
        min_jump_m: f64,
        reference: [f64; 3],
        storage: Vec<u32>,
    ) -> Self {
        let (ni, nj) = (lattice.ni, lattice.nj);
        let p = &lattice.p;
        let joined = |z: f64, zm: f64| one_surface(z, zm, stride, f, min_jump_m);
        let mut parent = storage;
        parent.clear();
        parent.resize(p.len(), NO_REGION);
        for i in 0..ni {
            for jj in 0..nj {
                let k = i * nj + jj;
                let z = p[k][2];
                if z.is_nan() {
                    continue;
                }
                let mut root = k as u32;
                if jj > 0 && joined(z, p[k - 1][2]) {
                    root = find(&mut parent, (k - 1) as u32);
                }
                if i > 0 && joined(z, p[k - nj][2]) {
                    let up = find(&mut parent, (k - nj) as u32);
                    if root == k as u32 {
                        root = up;
                    } else if up != root {
                        // Merge: the smaller root (the earlier first sample) stays the root.
                        let (lo, hi) = (up.min(root), up.max(root));
                        parent[hi as usize] = lo;
                        root = lo;
                    }
                }
                parent[k] = root;
            }
        }
        // Every pointer goes to a smaller index, already numbered: in place, in order. The
        // moments and counts of the current run of one region are summed in registers.
        let mut label = parent;
        let (mut near, mut moments) = (Vec::new(), Vec::<Moments>::new());
        let near_col: Vec<usize> = (0..nj).map(|jj| lattice.is_near(jj) as usize).collect();
        let (mut run_label, mut run, mut run_near) = (NO_REGION, Moments::default(), 0);
        for i in 0..ni {
            for (jj, &is_near) in near_col.iter().enumerate() {
                let k = i * nj + jj;
                let up = label[k];
                if up == NO_REGION {
                    continue;
                }
                let l = if up as usize == k {
                    near.push(0);
                    moments.push(Moments::default());
                    (moments.len() - 1) as u32
                } else {
                    label[up as usize]
                };
                label[k] = l;
                if l != run_label {
                    if run_label != NO_REGION {
                        moments[run_label as usize].merge(&run);
                        near[run_label as usize] += run_near;
                    }
                    (run_label, run, run_near) = (l, Moments::default(), 0);
                }
                run_near += is_near;
                let q = p[k];
                run.add([
                    q[0] - reference[0],
                    q[1] - reference[1],
                    q[2] - reference[2],
                ]);
            }
        }
        if run_label != NO_REGION {
            moments[run_label as usize].merge(&run);
            near[run_label as usize] += run_near;
        }
        let size = moments.iter().map(|m| m.n).collect();
        Self {
            label,
            size,
            near,
            moments,
            min_jump_m,
        }
    }

    /// The share of the valid samples that lie in regions of fewer than `size` samples.
    pub(super) fn share_in_fragments(&self, size: usize, n_valid: usize) -> f64 {
        let small: usize = self.size.iter().filter(|&&n| n < size).sum();
        small as f64 / n_valid.max(1) as f64
    }

    /// The back: the region with most samples near the path (then the larger; the last of
    /// equals).
    pub(super) fn main(&self) -> Option<u32> {
        (0..self.size.len())
            .max_by_key(|&l| (self.near[l], self.size[l]))
            .map(|l| l as u32)
    }
}

/// Depth units a frame in metres is tested for, coarsest first (metres): a camera's raw
/// units scaled to metres (a D435's default 1 mm and the finer units it can be set to).
const QUANTA_M: [f64; 5] = [0.001, 0.0005, 0.0004, 0.0002, 0.0001];
/// Share of the tested samples that must lie on a unit's grid for the frame to be quantised.
const ON_GRID_SHARE: f64 = 0.9;
/// Samples tested for the depth's unit, at most (every k-th valid one).
const QUANTUM_SAMPLES: usize = 512;

/// The depth's quantum (metres): a raw frame's `depth_scale`; for a frame in metres, the
/// coarsest unit of [`QUANTA_M`] on whose grid at least [`ON_GRID_SHARE`] of the lattice's
/// samples lie (every k-th lattice sample; within a thousandth of the unit: a float32 depth's rounding), else 0
/// (continuous depth: an average of frames, a rendering, a filtered frame).
pub(super) fn depth_quantum_m(depth: &DepthView<'_>, points: &[[f64; 3]]) -> f64 {
    if let DepthView::Raw { depth_scale, .. } = depth {
        return *depth_scale;
    }
    let every = (points.len() / QUANTUM_SAMPLES).max(1);
    let zs: Vec<f64> = points
        .iter()
        .step_by(every)
        .map(|p| p[2])
        .filter(|z| !z.is_nan())
        .collect();
    if zs.is_empty() {
        return 0.0;
    }
    QUANTA_M
        .into_iter()
        .find(|&q| {
            let on = zs
                .iter()
                .filter(|&&z| {
                    let k = z / q;
                    (k - k.round()).abs() <= 1e-3
                })
                .count();
            on as f64 >= ON_GRID_SHARE * zs.len() as f64
        })
        .unwrap_or(0.0)
}

/// The depth noise of one sample (metres), robustly, from the second differences across the
/// band (`z[j−1] − 2 z[j] + z[j+1]` of valid neighbours): their variance is 6 σ² for
/// independent noise and the back's own curvature adds about a micrometre at a 1–2 mm pitch,
/// so σ = 1.4826 · median|Δ²| / √6. None with fewer than 100 triples.
pub(super) fn noise_scale_m(lattice: &Lattice) -> Option<f64> {
    let (ni, nj, p) = (lattice.ni, lattice.nj, &lattice.p);
    let mut d2: Vec<f64> = Vec::with_capacity(ni * nj.saturating_sub(2));
    for row in p.chunks_exact(nj).take(ni) {
        for w in row.windows(3) {
            let v = w[0][2] - 2.0 * w[1][2] + w[2][2];
            if v.is_finite() {
                d2.push(v.abs());
            }
        }
    }
    if d2.len() < 100 {
        return None;
    }
    let mid = d2.len() / 2;
    let (_, m, _) = d2.select_nth_unstable_by(mid, f64::total_cmp);
    Some(1.4826 * *m / 6f64.sqrt())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::surface::JUMP_M;

    /// A lattice of `ni × nj` samples on a curved surface with Gaussian noise `sigma_m` (a
    /// fixed xorshift draw), every seventh sample a hole.
    fn lattice(ni: usize, nj: usize, sigma_m: f64) -> Lattice {
        let mut state = 0x2545_f491_4f6c_dd1du64;
        let mut u01 = move || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            ((state >> 11) as f64 + 0.5) / (1u64 << 53) as f64
        };
        let p: Vec<[f64; 3]> = (0..ni * nj)
            .map(|k| {
                let (x, y) = ((k % nj) as f64 * 0.0013, (k / nj) as f64 * 0.0013);
                let n = (-2.0 * u01().ln()).sqrt() * (std::f64::consts::TAU * u01()).cos();
                let z = if k % 7 == 3 {
                    f64::NAN
                } else {
                    0.55 + 1.5 * x * x + 0.4 * y * y + sigma_m * n
                };
                [x, y, z]
            })
            .collect();
        let n_valid = p.iter().filter(|q| !q[2].is_nan()).count();
        Lattice {
            ni,
            nj,
            half: (nj / 2) as i64,
            p,
            n_valid,
            vetoed: Vec::new(),
            pixel: Vec::new(),
        }
    }

    #[test]
    fn the_depth_quantum_is_the_frames_unit() {
        let l = lattice(40, 21, 0.001);
        let on = |q: f64| -> Vec<[f64; 3]> {
            l.p.iter()
                .map(|p| [p[0], p[1], ((p[2] / q).round() * q) as f32 as f64])
                .collect()
        };
        let raw = ndarray::Array2::<u16>::zeros((2, 2));
        let f32s = ndarray::Array2::<f32>::zeros((2, 2));
        let metres = DepthView::Metres(f32s.view());
        let view = DepthView::Raw {
            data: raw.view(),
            depth_scale: 0.000125,
        };
        assert_eq!(depth_quantum_m(&view, &l.p), 0.000125);
        assert_eq!(depth_quantum_m(&metres, &on(0.001)), 0.001);
        assert_eq!(depth_quantum_m(&metres, &on(0.0001)), 0.0001);
        // Continuous depth, or the mean of frames in 1 mm units: no unit.
        assert_eq!(depth_quantum_m(&metres, &l.p), 0.0);
        assert_eq!(depth_quantum_m(&metres, &on(0.000125)), 0.0);
        assert_eq!(depth_quantum_m(&metres, &[[0.0, 0.0, f64::NAN]; 4]), 0.0);
    }

    #[test]
    fn the_noise_scale_is_the_samples_own() {
        for sigma in [0.0005, 0.001, 0.004, 0.01] {
            let est = noise_scale_m(&lattice(200, 61, sigma)).unwrap();
            assert!(
                (est / sigma - 1.0).abs() < 0.05,
                "σ {sigma}: estimated {est}"
            );
        }
        assert!(noise_scale_m(&lattice(200, 61, 0.0)).unwrap() < 1e-5);
        assert_eq!(noise_scale_m(&lattice(3, 5, 0.001)), None);
    }

    #[test]
    fn noise_splits_the_lattice_at_the_fixed_cut_and_not_at_the_noise_cut() {
        let l = lattice(200, 61, 0.007); // 6× one D435 frame's noise at 0.55 m
        let f = 426.0;
        let fixed = Regions::label(&l, 1.0, f, JUMP_M, [0.0; 3], Vec::new());
        let share = fixed.share_in_fragments(16, l.n_valid);
        assert!(share > 0.05, "fragments {share}");
        let sigma = noise_scale_m(&l).unwrap();
        let cut = 5.0 * std::f64::consts::SQRT_2 * sigma;
        let noisy = Regions::label(&l, 1.0, f, cut, [0.0; 3], Vec::new());
        assert!(noisy.share_in_fragments(16, l.n_valid) < 0.001);
        let main = noisy.main().unwrap() as usize;
        assert!(noisy.size[main] as f64 > 0.999 * l.n_valid as f64);
    }
}
