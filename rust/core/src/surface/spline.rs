//! A penalised tensor-product cubic B-spline height field `h(a, b)` (a P-spline): uniform
//! knots, weighted least squares with a third-difference penalty along both axes, solved by
//! a banded Cholesky factorisation of the normal equations.
//!
//! Coefficient `(i, j)` (i along `a`, j along `b`) sits at index `i·nb + j`, so each data
//! point touches 4×4 coefficients within a band of half-width `3·nb + 3`.

use crate::error::{Error, Result};

/// Uniform cubic B-spline basis values and derivatives (per unit of the knot spacing) at the
/// fraction `u ∈ [0, 1]` of a knot interval.
#[inline(always)]
fn basis(u: f64) -> ([f64; 4], [f64; 4]) {
    let v = 1.0 - u;
    let u2 = u * u;
    let u3 = u2 * u;
    (
        [
            v * v * v / 6.0,
            (3.0 * u3 - 6.0 * u2 + 4.0) / 6.0,
            (-3.0 * u3 + 3.0 * u2 + 3.0 * u + 1.0) / 6.0,
            u3 / 6.0,
        ],
        [
            -0.5 * v * v,
            1.5 * u2 - 2.0 * u,
            -1.5 * u2 + u + 0.5,
            0.5 * u2,
        ],
    )
}

/// One axis of the grid: origin, knot spacing, number of knot intervals.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Axis {
    /// Coordinate of the first knot (metres).
    pub origin_m: f64,
    /// Knot spacing (metres).
    pub knot_m: f64,
    /// Number of knot intervals (≥ 1); the axis has `intervals + 3` basis functions.
    pub intervals: usize,
    /// `1 / knot_m`.
    inv_knot: f64,
}

impl Axis {
    /// An axis covering `[lo, hi]` with knots about `knot_m` apart (centred on the range).
    pub fn covering(lo: f64, hi: f64, knot_m: f64) -> Self {
        let span = (hi - lo).max(1e-6);
        let intervals = ((span / knot_m).ceil() as usize).max(1);
        let pad = 0.5 * (intervals as f64 * knot_m - span);
        Self {
            origin_m: lo - pad,
            knot_m,
            intervals,
            inv_knot: 1.0 / knot_m,
        }
    }

    /// Number of basis functions.
    #[inline]
    pub fn len(&self) -> usize {
        self.intervals + 3
    }

    /// Always false (an axis has at least four basis functions).
    #[inline]
    pub fn is_empty(&self) -> bool {
        false
    }

    /// The grid's length (metres): `intervals` knot spacings.
    #[inline]
    pub fn span_m(&self) -> f64 {
        self.intervals as f64 * self.knot_m
    }

    /// Coordinate of the last knot (metres).
    #[inline]
    pub fn end_m(&self) -> f64 {
        self.origin_m + self.span_m()
    }

    /// First basis index, values and derivatives (per metre) at `x` (clamped into the grid).
    #[inline(always)]
    pub(super) fn eval(&self, x: f64) -> (usize, [f64; 4], [f64; 4]) {
        let inv = self.inv_knot;
        let t = ((x - self.origin_m) * inv).clamp(0.0, self.intervals as f64);
        // `t` lies in [0, intervals] (or is NaN: 0 either way): i64 is the cheaper conversion.
        let i = (t as i64 as usize).min(self.intervals - 1);
        let (b, d) = basis(t - i as f64);
        (i, b, [d[0] * inv, d[1] * inv, d[2] * inv, d[3] * inv])
    }
}

/// A fitted height field.
#[derive(Debug, Clone, PartialEq)]
pub struct HeightField {
    /// Along the first coordinate.
    pub a: Axis,
    /// Along the second coordinate.
    pub b: Axis,
    /// Coefficients, `a` major (`i·nb + j`).
    pub coef: Vec<f64>,
    /// Finer fields added on top where this one could not hold the data's shape (see
    /// `surface::detail`); each is zero, with its first and second derivatives, on and beyond
    /// the edge of its own grid, so the sum is as smooth as this field.
    pub detail: Vec<HeightField>,
}

impl HeightField {
    /// `h`, `∂h/∂a`, `∂h/∂b` at `(a, b)` (metres; outside the grid the edge pieces continue),
    /// the detail fields' added where they hold `(a, b)`.
    #[inline(always)]
    pub fn eval(&self, a: f64, b: f64) -> [f64; 3] {
        let mut v = self.eval_own(a, b);
        for d in &self.detail {
            if d.holds(a, b) {
                let w = d.eval_own(a, b);
                v = [v[0] + w[0], v[1] + w[1], v[2] + w[2]];
            }
        }
        v
    }

    /// [`Self::eval`] of this field's own coefficients (a detail field has no detail).
    #[inline(always)]
    fn eval_own(&self, a: f64, b: f64) -> [f64; 3] {
        let (ia, ba, da) = self.a.eval(a);
        let (ib, bb, db) = self.b.eval(b);
        let nb = self.b.len();
        let (mut h, mut ha, mut hb) = (0.0, 0.0, 0.0);
        for r in 0..4 {
            let start = (ia + r) * nb + ib;
            let row: &[f64; 4] = self.coef[start..start + 4]
                .try_into()
                .expect("four coefficients");
            let s = row[0] * bb[0] + row[1] * bb[1] + row[2] * bb[2] + row[3] * bb[3];
            let sd = row[0] * db[0] + row[1] * db[1] + row[2] * db[2] + row[3] * db[3];
            h += ba[r] * s;
            ha += da[r] * s;
            hb += ba[r] * sd;
        }
        [h, ha, hb]
    }

    /// Whether `(a, b)` lies strictly inside the grid (a detail field's support).
    #[inline]
    fn holds(&self, a: f64, b: f64) -> bool {
        let inside = |x: f64, axis: &Axis| x > axis.origin_m && x < axis.end_m();
        inside(a, &self.a) && inside(b, &self.b)
    }
}

/// Pivot rows per block of the Cholesky factorisation.
const PIVOTS: usize = 4;

/// `x ← (…(x − c₀·v₀) − c₁·v₁)… − c_{P−1}·v_{P−1}` elementwise over `x` (each `vs[q]` at
/// least as long).
#[inline(always)]
fn fused<const P: usize>(x: &mut [f64], c: &[f64; P], vs: &[&[f64]; P]) {
    let len = x.len();
    let vs: [&[f64]; P] = std::array::from_fn(|q| &vs[q][..len]);
    for j in 0..len {
        let mut v = x[j];
        for q in 0..P {
            v -= c[q] * vs[q][j];
        }
        x[j] = v;
    }
}

/// Weighted samples binned for a fit: `(a, b, h, weight)`.
pub type Sample = [f64; 4];

/// Normal equations in banded storage: row `k`, offsets `0..=bw` to the right (the storage
/// borrowed, so a caller's buffer serves every fit).
struct Banded<'m> {
    n: usize,
    bw: usize,
    m: &'m mut [f64],
}

impl<'m> Banded<'m> {
    /// Zeroed storage for `n` rows of half-bandwidth `bw`, taken from `buf` (grown as needed).
    #[inline(always)]
    fn new(n: usize, bw: usize, buf: &'m mut Vec<f64>) -> Self {
        let len = n * (bw + 1);
        buf.clear();
        buf.resize(len, 0.0);
        Self {
            n,
            bw,
            m: &mut buf[..len],
        }
    }

    #[inline(always)]
    fn add(&mut self, r: usize, c: usize, v: f64) {
        debug_assert!(c >= r && c - r <= self.bw);
        self.m[r * (self.bw + 1) + (c - r)] += v;
    }

    /// In-place Cholesky `A = Uᵀ U` (U upper, stored in the band); false if not positive.
    ///
    /// Right-looking, [`PIVOTS`] pivot rows at a time: the block's rows are finished one
    /// after the other, then every trailing row takes the block's rank-1 updates in one pass,
    /// each element `x ← (…(x − u₀v₀) − u₁v₁)…` in pivot order — the operations, in the
    /// order, of one pivot at a time (a row whose multiplier is exactly 0 skips that pivot,
    /// as before), so the same factor to the bit with a fraction of the memory traffic.
    #[inline(always)]
    fn factor(&mut self) -> bool {
        let mut k = 0;
        while k < self.n {
            let p = PIVOTS.min(self.n - k);
            let ok = if p == PIVOTS {
                self.factor_block::<PIVOTS>(k)
            } else {
                self.factor_block_tail(k, p)
            };
            if !ok {
                return false;
            }
            k += p;
        }
        true
    }

    /// Off-diagonal entries of U's row `k` (columns `k+1..=min(k+bw, n−1)`).
    #[inline(always)]
    fn row_len(&self, k: usize) -> usize {
        (k + self.bw).min(self.n - 1) - k
    }

    /// Finishes pivot rows `k..k+p` (each row's square root and division, then its update of
    /// the block's later rows); false if a pivot is not positive.
    #[inline(always)]
    fn finish_block_rows(&mut self, k: usize, p: usize) -> bool {
        let w = self.bw + 1;
        for q in 0..p {
            let kq = k + q;
            let row = kq * w;
            let d = self.m[row];
            if d.is_nan() || d <= 0.0 || d.is_infinite() {
                return false;
            }
            let d = d.sqrt();
            self.m[row] = d;
            let len = self.row_len(kq);
            let (head, tail) = self.m.split_at_mut(row + w);
            let urow = &mut head[row + 1..row + 1 + len];
            for x in urow.iter_mut() {
                *x /= d;
            }
            // The block's later rows k+q+1+off (off < p−q−1).
            for off in 0..(p - q - 1).min(len) {
                let urk = urow[off];
                if urk == 0.0 {
                    continue;
                }
                let dst = &mut tail[off * w..off * w + (len - off)];
                for (x, &u) in dst.iter_mut().zip(&urow[off..]) {
                    *x -= urk * u;
                }
            }
        }
        true
    }

    /// Pivot rows `k..k+P` and their update of the trailing rows.
    #[inline(always)]
    fn factor_block<const P: usize>(&mut self, k: usize) -> bool {
        if !self.finish_block_rows(k, P) {
            return false;
        }
        let (n, w) = (self.n, self.bw + 1);
        let lens: [usize; P] = std::array::from_fn(|q| self.row_len(k + q));
        let (head, tail) = self.m.split_at_mut((k + P) * w);
        let urows: [&[f64]; P] = std::array::from_fn(|q| {
            let row = (k + q) * w;
            &head[row + 1..row + 1 + lens[q]]
        });
        let last_row = (k + P - 1 + self.bw).min(n - 1);
        for r in k + P..=last_row {
            // Row r in pivot q's row: offset r − (k+q) − 1, present if below its length.
            let offs: [usize; P] = std::array::from_fn(|q| r - (k + q) - 1);
            let dst_all = &mut tail[(r - k - P) * w..(r - k - P) * w + w];
            let all = (0..P).all(|q| offs[q] < lens[q] && urows[q][offs[q]] != 0.0);
            if all {
                let c: [f64; P] = std::array::from_fn(|q| urows[q][offs[q]]);
                let vs: [&[f64]; P] = std::array::from_fn(|q| &urows[q][offs[q]..]);
                // Columns every pivot reaches (pivot 0's), then the later pivots' extra ones.
                let common = lens[0] - offs[0];
                fused::<P>(&mut dst_all[..common], &c, &vs);
                let most = lens[P - 1] - offs[P - 1];
                for j in common..most {
                    let mut x = dst_all[j];
                    for q in 1..P {
                        if j < lens[q] - offs[q] {
                            x -= c[q] * vs[q][j];
                        }
                    }
                    dst_all[j] = x;
                }
            } else {
                for q in 0..P {
                    if offs[q] >= lens[q] {
                        continue;
                    }
                    let urk = urows[q][offs[q]];
                    if urk == 0.0 {
                        continue;
                    }
                    let v = &urows[q][offs[q]..];
                    for (x, &u) in dst_all[..lens[q] - offs[q]].iter_mut().zip(v) {
                        *x -= urk * u;
                    }
                }
            }
        }
        true
    }

    /// The last `p < PIVOTS` pivot rows (nothing trails them but the block itself).
    fn factor_block_tail(&mut self, k: usize, p: usize) -> bool {
        debug_assert_eq!(k + p, self.n);
        self.finish_block_rows(k, p)
    }

    /// Solves `Uᵀ U x = rhs` in place.
    #[inline(always)]
    fn solve(&self, x: &mut [f64]) {
        let (n, bw, w) = (self.n, self.bw, self.bw + 1);
        for k in 0..n {
            let row = k * w;
            let len = (k + bw).min(n - 1) - k;
            x[k] /= self.m[row];
            let xk = x[k];
            let (_, rest) = x.split_at_mut(k + 1);
            for (xc, &u) in rest[..len].iter_mut().zip(&self.m[row + 1..row + 1 + len]) {
                *xc -= u * xk;
            }
        }
        for k in (0..n).rev() {
            let row = k * w;
            let len = (k + bw).min(n - 1) - k;
            let mut s = x[k];
            for (&xc, &u) in x[k + 1..k + 1 + len]
                .iter()
                .zip(&self.m[row + 1..row + 1 + len])
            {
                s -= u * xc;
            }
            x[k] = s / self.m[row];
        }
    }
}

/// Fits the height field on the grid `a × b` to `samples` with penalty weight `lambda`
/// (relative: multiplied by the mean data weight per coefficient).
pub fn fit(a: Axis, b: Axis, samples: &[Sample], lambda: f64) -> Result<HeightField> {
    fit_into(a, b, samples, lambda, None, &mut Vec::new())
}

/// [`fit`] with the penalty weighted locally: `factors` (one per coefficient, `i·nb + j`,
/// each in `(0, 1]`) scale every third difference by the mean of its four coefficients'
/// factors (see `surface::penalty`).
pub fn fit_local(
    a: Axis,
    b: Axis,
    samples: &[Sample],
    lambda: f64,
    factors: &[f64],
) -> Result<HeightField> {
    fit_into(a, b, samples, lambda, Some(factors), &mut Vec::new())
}

/// [`fit`] with the normal equations' storage taken from `band` (kept for the next fit: no
/// allocation, and no page faults, per fit). Runs the same arithmetic in the same order with
/// 256-bit vectors where the CPU has AVX2 (no fused multiply-adds: the same numbers).
pub(super) fn fit_into(
    a: Axis,
    b: Axis,
    samples: &[Sample],
    lambda: f64,
    factors: Option<&[f64]>,
    band: &mut Vec<f64>,
) -> Result<HeightField> {
    fit_pinned(a, b, samples, lambda, factors, 0, band)
}

/// A field that is zero, with its first and second derivatives, on the edge of its grid and
/// beyond: [`fit`] with the outer three rings of coefficients held at zero (their basis
/// functions reach past the grid's edge), so it may be added to a coarser field without a
/// seam. Needs at least seven basis functions along each axis.
pub fn fit_detail(
    a: Axis,
    b: Axis,
    samples: &[Sample],
    lambda: f64,
    band: &mut Vec<f64>,
) -> Result<HeightField> {
    if a.len() < 2 * PINNED_RINGS + 1 || b.len() < 2 * PINNED_RINGS + 1 {
        return Err(Error::DegenerateFit {
            reason: "a detail field needs at least seven basis functions per axis".into(),
        });
    }
    fit_pinned(a, b, samples, lambda, None, PINNED_RINGS, band)
}

/// Rings of coefficients a detail field holds at zero (a cubic's support is four knot
/// intervals: the three outer basis functions reach past the grid's edge).
const PINNED_RINGS: usize = 3;

/// One fit's inputs: the grid, the binned samples, the relative penalty, the local penalty's
/// factors (if any) and the rings of coefficients held at zero.
#[derive(Clone, Copy)]
struct Problem<'s> {
    a: Axis,
    b: Axis,
    samples: &'s [Sample],
    lambda: f64,
    factors: Option<&'s [f64]>,
    pinned: usize,
}

/// [`fit_into`], the outer `pinned` rings of coefficients held at zero.
fn fit_pinned(
    a: Axis,
    b: Axis,
    samples: &[Sample],
    lambda: f64,
    factors: Option<&[f64]>,
    pinned: usize,
    band: &mut Vec<f64>,
) -> Result<HeightField> {
    let problem = Problem {
        a,
        b,
        samples,
        lambda,
        factors,
        pinned,
    };
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU supports AVX2 (checked just above).
        return unsafe { fit_avx2(problem, band) };
    }
    fit_impl(problem, band)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn fit_avx2(problem: Problem<'_>, band: &mut Vec<f64>) -> Result<HeightField> {
    fit_impl(problem, band)
}

#[inline(always)]
fn fit_impl(problem: Problem<'_>, band: &mut Vec<f64>) -> Result<HeightField> {
    let Problem {
        a,
        b,
        samples,
        lambda,
        factors,
        pinned,
    } = problem;
    let (na, nb) = (a.len(), b.len());
    let n = na * nb;
    if factors.is_some_and(|f| f.len() != n) {
        return Err(Error::DegenerateFit {
            reason: "the local penalty's factors do not match the surface's coefficients".into(),
        });
    }
    let bw = 3 * nb + 3;
    let mut normal = Banded::new(n, bw, band);
    let mut rhs = vec![0.0; n];
    let mut total_w = 0.0;
    assemble(a, b, samples, normal.m, &mut rhs, &mut total_w);
    if total_w <= 0.0 {
        return Err(Error::DegenerateFit {
            reason: "no weighted depth samples left for the surface".into(),
        });
    }
    // Third differences along a (stride nb) and along b (stride 1), whose null space holds
    // every quadratic (so the penalty does not flatten the back's curvature), plus a tiny
    // ridge. With local `factors`, each difference weighs the mean of its coefficients'.
    let lam = lambda * total_w / n as f64;
    let ridge = 1e-10 * total_w / n as f64;
    let mut pen = |i0: usize, stride: usize| {
        // DᵀD for the difference −c[i0] + 3 c[i0+s] − 3 c[i0+2s] + c[i0+3s].
        let ix = [i0, i0 + stride, i0 + 2 * stride, i0 + 3 * stride];
        let co = [-1.0, 3.0, -3.0, 1.0];
        let lam = match factors {
            Some(f) => lam * 0.25 * (f[ix[0]] + f[ix[1]] + f[ix[2]] + f[ix[3]]),
            None => lam,
        };
        for p in 0..4 {
            for q in p..4 {
                normal.add(ix[p], ix[q], lam * co[p] * co[q]);
            }
        }
    };
    for i in 0..na {
        for j in 0..nb {
            if i + 3 < na {
                pen(i * nb + j, nb);
            }
            if j + 3 < nb {
                pen(i * nb + j, 1);
            }
        }
    }
    for k in 0..n {
        normal.add(k, k, ridge);
    }
    let is_pinned = |k: usize| {
        let (i, j) = (k / nb, k % nb);
        i < pinned || j < pinned || i + pinned >= na || j + pinned >= nb
    };
    if pinned > 0 {
        // A pinned coefficient's row is dominated by its diagonal (its solution ~1e-9 of the
        // others'), then set to exactly zero below.
        let big = 1e9 * (lam + total_w / n as f64);
        for k in (0..n).filter(|&k| is_pinned(k)) {
            normal.add(k, k, big);
        }
    }
    if !normal.factor() {
        return Err(Error::DegenerateFit {
            reason: "the surface's normal equations are not positive definite".into(),
        });
    }
    normal.solve(&mut rhs);
    if rhs.iter().any(|c| !c.is_finite()) {
        return Err(Error::DegenerateFit {
            reason: "the surface fit produced non-finite coefficients".into(),
        });
    }
    if pinned > 0 {
        for (k, c) in rhs.iter_mut().enumerate() {
            if is_pinned(k) {
                *c = 0.0;
            }
        }
    }
    Ok(HeightField {
        a,
        b,
        coef: rhs,
        detail: Vec::new(),
    })
}

/// One data sample's B-spline products: first coefficient `base` (`ia·nb + ib`), height,
/// `B_r(a)·B_c(b)`, and those times the weight.
struct Touch {
    base: usize,
    h: f64,
    val: [[f64; 4]; 4],
    wval: [[f64; 4]; 4],
}

/// Adds the weighted samples' normal equations (the band `m`, half-width `3·nb + 3`, and
/// `rhs`) and their weights to `total_w`, in sample order.
///
/// Sample (ia, ib) touches coefficients base + r·nb + c (r, c < 4); pair (r1 c1, r2 c2)
/// lands in row base + r1·nb + c1 at band offset (r2 − r1)·nb + c2 − c1, so each
/// (r1 c1, r2 > r1) pair of rows is four consecutive band entries. Two consecutive samples
/// with the same first coefficient (the two cells of one knot interval's row, next to each
/// other in cell order) are added in one pass: `x ← (x + s₁) + s₂`, the sums of one sample
/// after the other.
#[inline(always)]
fn assemble(
    a: Axis,
    b: Axis,
    samples: &[Sample],
    m: &mut [f64],
    rhs: &mut [f64],
    total_w: &mut f64,
) {
    let nb = b.len();
    let w1 = 3 * nb + 4;
    let mut pending: Option<Touch> = None;
    for &[sa, sb, h, w] in samples {
        if w <= 0.0 {
            continue;
        }
        *total_w += w;
        let (ia, ba, _) = a.eval(sa);
        let (ib, bb, _) = b.eval(sb);
        let val: [[f64; 4]; 4] = std::array::from_fn(|r| std::array::from_fn(|c| ba[r] * bb[c]));
        let wval = val.map(|row| row.map(|v| w * v));
        let t = Touch {
            base: ia * nb + ib,
            h,
            val,
            wval,
        };
        match pending.take() {
            None => pending = Some(t),
            Some(p) if p.base == t.base => add_touches(m, rhs, nb, w1, [&p, &t]),
            Some(p) => {
                add_touches(m, rhs, nb, w1, [&p]);
                pending = Some(t);
            }
        }
    }
    if let Some(p) = pending {
        add_touches(m, rhs, nb, w1, [&p]);
    }
}

/// Adds samples sharing one first coefficient, in order (see [`assemble`]).
#[inline(always)]
fn add_touches<const S: usize>(
    m: &mut [f64],
    rhs: &mut [f64],
    nb: usize,
    w1: usize,
    ts: [&Touch; S],
) {
    let base = ts[0].base;
    for r1 in 0..4 {
        for c1 in 0..4 {
            let ip = base + r1 * nb + c1;
            let mut x = rhs[ip];
            for t in ts {
                x += t.wval[r1][c1] * t.h;
            }
            rhs[ip] = x;
            let row = &mut m[ip * w1..ip * w1 + w1];
            for c2 in c1..4 {
                let mut x = row[c2 - c1];
                for t in ts {
                    x += t.wval[r1][c1] * t.val[r1][c2];
                }
                row[c2 - c1] = x;
            }
            for r2 in r1 + 1..4 {
                let off = (r2 - r1) * nb - c1;
                let dst: &mut [f64; 4] = (&mut row[off..off + 4]).try_into().expect("4");
                let mut d = *dst;
                for t in ts {
                    let wp = t.wval[r1][c1];
                    for (x, &v) in d.iter_mut().zip(&t.val[r2]) {
                        *x += wp * v;
                    }
                }
                *dst = d;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn grid_samples(f: impl Fn(f64, f64) -> f64) -> Vec<Sample> {
        let mut s = Vec::new();
        for i in 0..80 {
            for j in 0..30 {
                let (a, b) = (-0.2 + i as f64 * 0.005, -0.05 + j as f64 * 0.0035);
                s.push([a, b, f(a, b), 1.0]);
            }
        }
        s
    }

    #[test]
    fn reproduces_a_quadratic_and_its_gradient() {
        let f = |a: f64, b: f64| 0.3 * a * a - 0.8 * a * b + 1.1 * b * b + 0.05 * a - 0.02;
        let samples = grid_samples(f);
        let hf = fit(
            Axis::covering(-0.2, 0.195, 0.02),
            Axis::covering(-0.05, 0.0515, 0.02),
            &samples,
            1e-3,
        )
        .unwrap();
        for &(a, b) in &[(0.0, 0.0), (0.1, 0.02), (-0.15, -0.04)] {
            let [h, ha, hb] = hf.eval(a, b);
            assert!((h - f(a, b)).abs() < 1e-9, "{h} vs {}", f(a, b));
            assert!((ha - (0.6 * a - 0.8 * b + 0.05)).abs() < 1e-7);
            assert!((hb - (-0.8 * a + 2.2 * b)).abs() < 1e-7);
        }
    }

    #[test]
    fn banded_cholesky_solves_a_small_system() {
        // Tridiagonal 2, -1: known solution.
        let mut buf = Vec::new();
        let mut m = Banded::new(5, 1, &mut buf);
        for k in 0..5 {
            m.add(k, k, 2.0);
            if k + 1 < 5 {
                m.add(k, k + 1, -1.0);
            }
        }
        assert!(m.factor());
        let mut x = vec![1.0; 5];
        m.solve(&mut x);
        let want = [2.5, 4.0, 4.5, 4.0, 2.5];
        for (a, b) in x.iter().zip(want) {
            assert!((a - b).abs() < 1e-12);
        }
    }

    /// The factorisation one pivot at a time (the blocked one must match it to the bit).
    fn factor_one_pivot_at_a_time(m: &mut Banded) -> bool {
        let (n, bw, w) = (m.n, m.bw, m.bw + 1);
        for k in 0..n {
            let row = k * w;
            let d = m.m[row];
            if d.is_nan() || d <= 0.0 || d.is_infinite() {
                return false;
            }
            let d = d.sqrt();
            m.m[row] = d;
            let len = (k + bw).min(n - 1) - k;
            let (head, tail) = m.m.split_at_mut(row + w);
            let urow = &mut head[row + 1..row + 1 + len];
            for x in urow.iter_mut() {
                *x /= d;
            }
            for (off, &urk) in urow.iter().enumerate() {
                if urk == 0.0 {
                    continue;
                }
                let dst = &mut tail[off * w..off * w + (len - off)];
                for (x, &u) in dst.iter_mut().zip(&urow[off..]) {
                    *x -= urk * u;
                }
            }
        }
        true
    }

    #[test]
    fn the_blocked_factor_is_the_one_pivot_factor_to_the_bit() {
        // Diagonally dominant band matrices with exact zeros (and negative zeros) among the
        // off-diagonals, every size mod the block and bandwidths below and above it.
        let mut seed = 0x9e37_79b9_7f4a_7c15u64;
        let mut next = move || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            (seed >> 11) as f64 / (1u64 << 53) as f64
        };
        for n in 1..=23 {
            for bw in [1, 2, 3, 4, 5, 7, 11] {
                let (mut a, mut b) = (Vec::new(), Vec::new());
                let mut ma = Banded::new(n, bw, &mut a);
                for r in 0..n {
                    for c in r..(r + bw + 1).min(n) {
                        let x = next();
                        let v = if c == r {
                            2.0 * bw as f64 + x
                        } else if x < 0.2 {
                            0.0
                        } else if x < 0.25 {
                            -0.0
                        } else {
                            x - 0.6
                        };
                        ma.add(r, c, v);
                    }
                }
                let mut mb = Banded::new(n, bw, &mut b);
                mb.m.copy_from_slice(ma.m);
                assert!(ma.factor());
                assert!(factor_one_pivot_at_a_time(&mut mb));
                let bits = |m: &Banded| m.m.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
                assert_eq!(bits(&ma), bits(&mb), "n {n}, bw {bw}");
            }
        }
        // A matrix that is not positive definite is refused by both.
        let mut buf = Vec::new();
        let mut m = Banded::new(6, 2, &mut buf);
        for k in 0..6 {
            m.add(k, k, 1.0);
            if k + 1 < 6 {
                m.add(k, k + 1, 2.0);
            }
        }
        assert!(!m.factor());
    }

    #[test]
    #[allow(clippy::needless_range_loop)] // the reference loops, as the fit had them
    fn pairs_of_samples_assemble_as_one_after_the_other() {
        // The normal equations one sample at a time, as the fit assembled them before pairs.
        let (a, b) = (
            Axis::covering(-0.1, 0.1, 0.02),
            Axis::covering(-0.04, 0.04, 0.02),
        );
        let nb = b.len();
        let (n, w1) = (a.len() * nb, 3 * nb + 4);
        let mut samples = grid_samples(|a, b| 0.5 + 0.3 * a * a - b);
        samples.retain(|s| s[0] < 0.1 && s[1] < 0.04);
        for (i, s) in samples.iter_mut().enumerate() {
            s[3] = [1.0, 0.25, 0.0, 3.5, -1.0][i % 5];
        }
        let (mut want_m, mut want_rhs, mut want_w) = (vec![0.0; n * w1], vec![0.0; n], 0.0);
        for &[sa, sb, h, w] in &samples {
            if w <= 0.0 {
                continue;
            }
            want_w += w;
            let (ia, ba, _) = a.eval(sa);
            let (ib, bb, _) = b.eval(sb);
            let base = ia * nb + ib;
            for r1 in 0..4 {
                for c1 in 0..4 {
                    let wp = w * (ba[r1] * bb[c1]);
                    let ip = base + r1 * nb + c1;
                    want_rhs[ip] += wp * h;
                    for r2 in r1..4 {
                        for c2 in 0..4 {
                            if r2 > r1 || c2 >= c1 {
                                let off = (r2 - r1) * nb + c2 - c1;
                                want_m[ip * w1 + off] += wp * (ba[r2] * bb[c2]);
                            }
                        }
                    }
                }
            }
        }
        let (mut m, mut rhs, mut total_w) = (vec![0.0; n * w1], vec![0.0; n], 0.0);
        assemble(a, b, &samples, &mut m, &mut rhs, &mut total_w);
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&m), bits(&want_m));
        assert_eq!(bits(&rhs), bits(&want_rhs));
        assert_eq!(total_w.to_bits(), want_w.to_bits());
    }

    #[test]
    fn empty_data_is_refused() {
        let ax = Axis::covering(0.0, 0.1, 0.02);
        assert!(fit(ax, ax, &[], 1e-3).is_err());
    }
}
