//! Binning the samples for a fit and the robust (Tukey-biweight, MAD-scaled) reweighting:
//! each round computes every member's residual against the previous fit, its weight and its
//! cell's weighted sums in one pass, without materialising the residuals.

use super::penalty;
use super::spline::{self, Axis, HeightField, Sample};
use crate::error::Result;

/// Tukey biweight tuning constant (95 % efficiency under Gaussian noise).
const TUKEY_C: f64 = 4.685;
/// Residuals the robust scale is taken from, at most (about).
const MAD_SAMPLES: usize = 4000;
/// Floor of the robust scale (metres): the D435 quantises depth to 1 mm.
pub(super) const MIN_SCALE_M: f64 = 0.0005;

/// Square cells over the grid's extent for binning weighted samples.
pub(super) struct Bins {
    origin: [f64; 2],
    inv_size: f64,
    n: [usize; 2],
    /// Each row (along `a`) and column (along `b`) of cell centres: coordinate, and the
    /// axis's first basis index, values and derivatives there.
    centre_a: Vec<(f64, usize, [f64; 4], [f64; 4])>,
    centre_b: Vec<(f64, usize, [f64; 4], [f64; 4])>,
}

/// Buffers the fits of one surface reuse (grown, never shrunk).
#[derive(Default)]
pub(super) struct FitBuffers {
    samples: Vec<Sample>,
    band: Vec<f64>,
    planes: Vec<[f64; 5]>,
    /// Per coefficient row and cell column, `Σ_c coef·B_c` and `Σ_c coef·B'_c`.
    rows: Vec<[f64; 2]>,
    abs: Vec<u64>,
    /// Per knot cell `[Σ w r, Σ w]` and per coefficient the local penalty's factor.
    cells: Vec<[f64; 2]>,
    factors: Vec<f64>,
}

impl FitBuffers {
    /// The binned samples `(a, b, h, Σw)` of the last fit (cell means, in cell order).
    pub(super) fn last_samples(&self) -> &[Sample] {
        &self.samples
    }

    /// The normal equations' storage, for another fit.
    pub(super) fn band(&mut self) -> &mut Vec<f64> {
        &mut self.band
    }
}

impl Bins {
    pub(super) fn new(a: Axis, b: Axis, size: f64) -> Self {
        let n = [
            ((a.span_m() / size).ceil() as usize).max(1),
            ((b.span_m() / size).ceil() as usize).max(1),
        ];
        let origin = [a.origin_m, b.origin_m];
        let centres = |axis: Axis, o: f64, count: usize| -> Vec<(f64, usize, [f64; 4], [f64; 4])> {
            (0..count)
                .map(|i| {
                    let x = o + (i as f64 + 0.5) * size;
                    let (first, v, d) = axis.eval(x);
                    (x, first, v, d)
                })
                .collect()
        };
        Self {
            origin,
            inv_size: 1.0 / size,
            n,
            centre_a: centres(a, origin[0], n[0]),
            centre_b: centres(b, origin[1], n[1]),
        }
    }

    fn len(&self) -> usize {
        self.n[0] * self.n[1]
    }

    /// Cells along `a` and along `b`.
    pub(super) fn shape(&self) -> [usize; 2] {
        self.n
    }

    /// Plane coordinates of the corner of cell `(i, j)` nearest the origin.
    pub(super) fn corner(&self, i: usize, j: usize) -> (f64, f64) {
        let size = 1.0 / self.inv_size;
        (
            self.origin[0] + i as f64 * size,
            self.origin[1] + j as f64 * size,
        )
    }

    /// Per knot cell of `a × b`, the residuals' sums `[Σ w r, Σ w]` against the cells'
    /// linearised fit `planes`, from the weighted sums `acc` (the residual is linear in the
    /// sample, so the cell's sums give its sum exactly), into `out`.
    fn knot_cell_sums(
        &self,
        acc: &Accumulator,
        planes: &[[f64; 5]],
        intervals: [usize; 2],
        out: &mut Vec<[f64; 2]>,
    ) {
        out.clear();
        out.resize(intervals[0] * intervals[1], [0.0; 2]);
        let n1 = self.n[1];
        for (ca, &(_, ia, _, _)) in self.centre_a.iter().enumerate() {
            for (cb, &(_, ib, _, _)) in self.centre_b.iter().enumerate() {
                let k = ca * n1 + cb;
                let [sa, sb, sh, sw] = acc.0[k];
                if sw <= 0.0 {
                    continue;
                }
                let p = &planes[k];
                let sr = sh - p[2] * sw - p[3] * (sa - p[0] * sw) - p[4] * (sb - p[1] * sw);
                let cell = &mut out[ia * intervals[1] + ib];
                cell[0] += sr;
                cell[1] += sw;
            }
        }
    }

    /// The cell holding plane coordinates `q`.
    #[inline]
    pub(super) fn cell(&self, q: &[f64; 3]) -> u32 {
        // Truncating a non-negative value is its floor (and `max` maps NaN to 0); through i64
        // (the cheaper conversion), the same cell after the `min`.
        let ia =
            (((q[0] - self.origin[0]) * self.inv_size).max(0.0) as i64 as usize).min(self.n[0] - 1);
        let ib =
            (((q[1] - self.origin[1]) * self.inv_size).max(0.0) as i64 as usize).min(self.n[1] - 1);
        (ia * self.n[1] + ib) as u32
    }

    /// The fit linearised at each cell's centre, `[a0, b0, h, ∂h/∂a, ∂h/∂b]` (the curvature
    /// term over half a cell is far below the noise), into `out`. The same arithmetic as
    /// [`HeightField::eval`] at every centre, with each coefficient row's sums along `b`
    /// shared by the cells of one column.
    pub(super) fn planes_into(
        &self,
        field: &HeightField,
        out: &mut Vec<[f64; 5]>,
        rows: &mut Vec<[f64; 2]>,
    ) {
        let nb = field.b.len();
        let (n0, n1) = (self.n[0], self.n[1]);
        let na = field.a.len();
        rows.clear();
        rows.resize(na * n1, [0.0; 2]);
        for r in 0..na {
            for (cb, &(_, ib, bb, db)) in self.centre_b.iter().enumerate() {
                let start = r * nb + ib;
                let row: &[f64; 4] = field.coef[start..start + 4]
                    .try_into()
                    .expect("four coefficients");
                let s = row[0] * bb[0] + row[1] * bb[1] + row[2] * bb[2] + row[3] * bb[3];
                let sd = row[0] * db[0] + row[1] * db[1] + row[2] * db[2] + row[3] * db[3];
                rows[r * n1 + cb] = [s, sd];
            }
        }
        out.clear();
        out.reserve(n0 * n1);
        for &(a0, ia, ba, da) in &self.centre_a {
            for (cb, &(b0, _, _, _)) in self.centre_b.iter().enumerate() {
                let (mut h, mut ha, mut hb) = (0.0, 0.0, 0.0);
                for r in 0..4 {
                    let [s, sd] = rows[(ia + r) * n1 + cb];
                    h += ba[r] * s;
                    ha += da[r] * s;
                    hb += ba[r] * sd;
                }
                out.push([a0, b0, h, ha, hb]);
            }
        }
    }

    /// [`Self::planes_into`] into a new vector.
    pub(super) fn planes(&self, field: &HeightField) -> Vec<[f64; 5]> {
        let mut out = Vec::new();
        self.planes_into(field, &mut out, &mut Vec::new());
        out
    }
}

/// Residual `h − h_fit` of plane-frame sample `q` against its cell's linearised fit `p`.
#[inline(always)]
pub(super) fn residual(q: &[f64; 3], p: &[f64; 5]) -> f64 {
    q[2] - (p[2] + p[3] * (q[0] - p[0]) + p[4] * (q[1] - p[1]))
}

/// Per-cell weighted sums `(Σwa, Σwb, Σwh, Σw)`, turned into the fit's samples.
pub(super) struct Accumulator(Vec<[f64; 4]>);

impl Accumulator {
    /// Zeroed sums for `bins`, in `storage` (taken; [`Self::into_storage`] gives it back).
    pub(super) fn new(bins: &Bins, mut storage: Vec<[f64; 4]>) -> Self {
        storage.clear();
        storage.resize(bins.len(), [0.0; 4]);
        Self(storage)
    }

    /// The sums' storage, for the next fit.
    pub(super) fn into_storage(self) -> Vec<[f64; 4]> {
        self.0
    }

    #[inline(always)]
    pub(super) fn add(&mut self, cell: u32, q: &[f64; 3], w: f64) {
        let c = &mut self.0[cell as usize];
        c[0] += w * q[0];
        c[1] += w * q[1];
        c[2] += w * q[2];
        c[3] += w;
    }

    /// Weighted means `(a, b, h, Σw)` of the non-empty cells into `out`; the sums restart at
    /// zero.
    pub(super) fn take_into(&mut self, out: &mut Vec<Sample>) {
        out.clear();
        out.extend(
            self.0
                .iter()
                .filter(|c| c[3] > 0.0)
                .map(|c| [c[0] / c[3], c[1] / c[3], c[2] / c[3], c[3]]),
        );
        self.0.iter_mut().for_each(|c| *c = [0.0; 4]);
    }
}

/// The samples of one fit: plane-frame coordinates, cells and (in/out) weights.
pub(super) struct Robust<'a> {
    pub local: &'a [[f64; 3]],
    pub cell: &'a [u32],
    pub bins: &'a Bins,
    pub axes: (Axis, Axis),
    pub penalty: f64,
    /// Refits scale `penalty` with the residuals' variance ([`super::noise_scaled_penalty`]).
    pub adaptive_penalty: bool,
    /// The last refit's penalty follows the residuals' local structure ([`penalty`]).
    pub local_penalty: bool,
    /// The depth's quantum (metres; 0: continuous), for the staircase test of
    /// [`super::averaged_frame`].
    pub quantum_m: f64,
    /// Valid samples (the MAD's stride is over every sample, `n_valid / MAD_SAMPLES`).
    pub n_valid: usize,
}

impl Robust<'_> {
    /// Fits the field to the binned `weight`ed samples.
    pub(super) fn fit(&self, acc: &mut Accumulator, buf: &mut FitBuffers) -> Result<HeightField> {
        self.fit_with(acc, self.penalty, buf)
    }

    /// [`Self::fit`] with the penalty `lambda`.
    fn fit_with(
        &self,
        acc: &mut Accumulator,
        lambda: f64,
        buf: &mut FitBuffers,
    ) -> Result<HeightField> {
        self.fit_local(acc, lambda, false, buf)
    }

    /// [`Self::fit_with`], the penalty weighted by `buf.factors` when `local`.
    fn fit_local(
        &self,
        acc: &mut Accumulator,
        lambda: f64,
        local: bool,
        buf: &mut FitBuffers,
    ) -> Result<HeightField> {
        acc.take_into(&mut buf.samples);
        spline::fit_into(
            self.axes.0,
            self.axes.1,
            &buf.samples,
            lambda,
            local.then_some(&buf.factors[..]),
            &mut buf.band,
        )
    }

    /// `rounds` robust rounds starting from `field` (fitted with weight 1 on the members
    /// `member`): each takes the MAD scale of the members' residuals, reweights them by the
    /// Tukey biweight and refits. Returns the last field, its scale and the last round's MAD
    /// itself (unfloored; NaN after no round); `weight` holds the last fit's weights (the
    /// members' 1 after no round).
    pub(super) fn reweight(
        &self,
        mut field: HeightField,
        member: &[bool],
        weight: &mut [f64],
        rounds: usize,
        acc: &mut Accumulator,
        buf: &mut FitBuffers,
    ) -> Result<(HeightField, f64, f64)> {
        let every = (self.n_valid / MAD_SAMPLES).max(1);
        let mut scale = MIN_SCALE_M;
        let mut last_mad = f64::NAN;
        let mut abs = std::mem::take(&mut buf.abs);
        let mut planes = std::mem::take(&mut buf.planes);
        for round in 0..rounds {
            self.bins.planes_into(&field, &mut planes, &mut buf.rows);
            // The scale from at most ~4,000 members (every k-th): a MAD needs no more.
            abs.clear();
            abs.extend(
                (0..self.local.len())
                    .step_by(every)
                    .filter(|&k| member[k])
                    .map(|k| {
                        residual(&self.local[k], &planes[self.cell[k] as usize])
                            .abs()
                            .to_bits()
                    }),
            );
            let mad_m = 1.4826 * median_of_magnitudes(&mut abs);
            scale = mad_m.max(MIN_SCALE_M);
            last_mad = mad_m;
            let cut = TUKEY_C * scale;
            let samples = self.local.iter().zip(self.cell).zip(member);
            for (wt, ((q, &c), &m)) in weight.iter_mut().zip(samples) {
                *wt = 0.0;
                if !m {
                    continue;
                }
                let r = residual(q, &planes[c as usize]);
                if r.abs() < cut {
                    let u = r / cut;
                    let w = (1.0 - u * u) * (1.0 - u * u);
                    *wt = w;
                    acc.add(c, q, w);
                }
            }
            let lambda = super::scaled_penalty(self.penalty, self.adaptive_penalty, mad_m);
            // The last refit's penalty yields where the previous fit left structure.
            // On exact depth (a residual scale at the penalty's floor) the residuals' structure
            // is the rendering's facets, not a noise-limited bias: the penalty stays.
            // A noisy frame (one D435 frame: σ̂ ≈ 0.9–1.7 mm) keeps the global penalty: its
            // error is noise, and the rule measured a little worse there.
            let local = self.local_penalty
                && round + 1 == rounds
                && super::averaged_frame(mad_m, self.quantum_m);
            if local {
                let (a, b) = self.axes;
                self.bins
                    .knot_cell_sums(acc, &planes, [a.intervals, b.intervals], &mut buf.cells);
                penalty::factors(a, b, &buf.cells, &mut buf.factors);
            }
            field = self.fit_local(acc, lambda, local, buf)?;
        }
        buf.abs = abs;
        buf.planes = planes;
        Ok((field, scale, last_mad))
    }

    /// `(Σ w r², Σ w, count)` over the samples with weight `w > 0`, `r` against `field`.
    pub(super) fn weighted_squares(
        &self,
        field: &HeightField,
        weight: &[f64],
        buf: &mut FitBuffers,
    ) -> (f64, f64, usize) {
        self.bins.planes_into(field, &mut buf.planes, &mut buf.rows);
        let planes = &buf.planes;
        let (mut ss, mut sw, mut n) = (0.0, 0.0, 0);
        for ((&wt, q), &c) in weight.iter().zip(self.local).zip(self.cell) {
            if wt > 0.0 {
                let r = residual(q, &planes[c as usize]);
                ss += wt * r * r;
                sw += wt;
                n += 1;
            }
        }
        (ss, sw, n)
    }
}

/// The median of non-negative values given by their bit patterns (which order like the
/// values), 0 for none; the mean of the middle two for an even count.
fn median_of_magnitudes(bits: &mut [u64]) -> f64 {
    let n = bits.len();
    if n == 0 {
        return 0.0;
    }
    let (lower, &mut hi, _) = bits.select_nth_unstable(n / 2);
    let hi = f64::from_bits(hi);
    if n % 2 == 1 {
        return hi;
    }
    let lo = lower
        .iter()
        .copied()
        .max()
        .map_or(f64::NEG_INFINITY, f64::from_bits);
    0.5 * (lo + hi)
}

#[cfg(test)]
mod tests {
    #[test]
    fn median_of_magnitudes_is_the_median() {
        for v in [
            vec![3.0, 1.0, 2.0],
            vec![4.0, 1.0, 3.0, 2.0],
            vec![0.0, 1e-300, 5e-4, 2e-4, 7.0, 0.1],
        ] {
            let mut bits: Vec<u64> = v.iter().map(|x: &f64| x.to_bits()).collect();
            let mut f = v.clone();
            assert_eq!(
                super::median_of_magnitudes(&mut bits),
                crate::profile::median(&mut f).unwrap()
            );
        }
        assert_eq!(super::median_of_magnitudes(&mut []), 0.0);
    }
}
