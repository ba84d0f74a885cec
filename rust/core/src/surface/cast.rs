//! Evaluating a fitted [`Surface`]: points, normals, the pad's disc-averaged normal (the disc
//! rule), and casting viewing rays onto it (Newton's method on the ray).

use nalgebra::Vector3;

use super::{Surface, CAST_TOLERANCE_M};
use crate::camera::Intrinsics;

impl Surface {
    /// The camera-frame point of the surface at plane coordinates `(a, b)` (metres).
    #[inline(always)]
    pub fn point(&self, a: f64, b: f64) -> Vector3<f64> {
        let [h, _, _] = self.field.eval(a, b);
        self.origin + self.e1 * a + self.e2 * b + self.n0 * h
    }

    /// The outward unit normal at `(a, b)`.
    #[inline(always)]
    pub fn normal(&self, a: f64, b: f64) -> Vector3<f64> {
        let [_, ha, hb] = self.field.eval(a, b);
        (self.n0 - self.e1 * ha - self.e2 * hb).normalize()
    }

    /// Plane coordinates `(a, b)` of a camera-frame point.
    #[inline]
    pub fn coords(&self, p: &Vector3<f64>) -> (f64, f64) {
        let d = p - self.origin;
        (d.dot(&self.e1), d.dot(&self.e2))
    }

    /// The outward normal averaged over a disc of radius `radius_m` around `(a, b)` (the
    /// point normal for radius 0), by the 7-point disc rule exact for cubics: the centre
    /// with weight ¼ and six points at `√(2/3)·r` with weight ⅛ each.
    pub fn pad_normal(&self, a: f64, b: f64, radius_m: f64) -> Vector3<f64> {
        self.pad_normal_with(a, b, &DiscRule::new(radius_m))
    }

    /// [`Self::point`] and [`Self::pad_normal_with`] at `(a, b)` from one evaluation there.
    #[inline(always)]
    pub(crate) fn point_and_pad_normal(
        &self,
        a: f64,
        b: f64,
        rule: &DiscRule,
    ) -> (Vector3<f64>, Vector3<f64>) {
        let [h, ha, hb] = self.field.eval(a, b);
        let point = self.origin + self.e1 * a + self.e2 * b + self.n0 * h;
        let centre = (self.n0 - self.e1 * ha - self.e2 * hb).normalize();
        let Some(offsets) = &rule.offsets else {
            return (point, centre);
        };
        let mut acc = centre * 2.0;
        for &(da, db) in offsets {
            acc += self.normal(a + da, b + db);
        }
        (point, acc.normalize())
    }

    /// [`Self::pad_normal`] with the rule's points precomputed.
    pub(crate) fn pad_normal_with(&self, a: f64, b: f64, rule: &DiscRule) -> Vector3<f64> {
        let Some(offsets) = &rule.offsets else {
            return self.normal(a, b);
        };
        let mut acc = self.normal(a, b) * 2.0;
        for &(da, db) in offsets {
            acc += self.normal(a + da, b + db);
        }
        acc.normalize()
    }

    /// Where the viewing ray through pixel `(u, v)` meets the surface: plane coordinates and
    /// the ray parameter (the point is `t·(x/z, y/z, 1)`, so `t` is its depth).
    pub fn cast(&self, intrinsics: &Intrinsics, px: [f64; 2]) -> Option<(f64, f64, f64)> {
        self.cast_from(intrinsics, px, None)
    }

    /// [`Self::cast`], starting Newton's method at depth `t0` (a neighbour's) when given.
    pub fn cast_from(
        &self,
        intrinsics: &Intrinsics,
        px: [f64; 2],
        t0: Option<f64>,
    ) -> Option<(f64, f64, f64)> {
        Caster::new(self).cast(intrinsics, px, t0)
    }
}

/// The 7-point disc rule's six outer points `(√(2/3)·r·cos φ, √(2/3)·r·sin φ)`, φ = k·60°
/// (None for radius ≤ 0: the point normal).
pub(crate) struct DiscRule {
    pub(super) offsets: Option<[(f64, f64); 6]>,
}

impl DiscRule {
    pub(crate) fn new(radius_m: f64) -> Self {
        if radius_m <= 0.0 {
            return Self { offsets: None };
        }
        let rr = (2.0f64 / 3.0).sqrt() * radius_m;
        Self {
            offsets: Some(std::array::from_fn(|k| {
                let phi = k as f64 * std::f64::consts::FRAC_PI_3;
                (rr * phi.cos(), rr * phi.sin())
            })),
        }
    }
}

/// Ray casts onto one surface, with its frame's origin terms computed once.
pub(crate) struct Caster<'a> {
    surface: &'a Surface,
    /// The origin's coordinates along e1, e2, n0.
    o: [f64; 3],
}

impl<'a> Caster<'a> {
    pub(crate) fn new(surface: &'a Surface) -> Self {
        let s = surface;
        Self {
            surface,
            o: [
                s.origin.dot(&s.e1),
                s.origin.dot(&s.e2),
                s.origin.dot(&s.n0),
            ],
        }
    }

    /// See [`Surface::cast_from`].
    #[inline(always)]
    pub(crate) fn cast(
        &self,
        intrinsics: &Intrinsics,
        px: [f64; 2],
        t0: Option<f64>,
    ) -> Option<(f64, f64, f64)> {
        let s = self.surface;
        let r = Vector3::from(intrinsics.deproject(px[0], px[1], 1.0));
        let (ra, rb, rn) = (r.dot(&s.e1), r.dot(&s.e2), r.dot(&s.n0));
        let [oa, ob, on] = self.o;
        if rn.abs() < 1e-9 {
            return None;
        }
        let mut t = t0.unwrap_or(on / rn);
        for _ in 0..30 {
            let (a, b) = (t * ra - oa, t * rb - ob);
            let [h, ha, hb] = s.field.eval(a, b);
            let g = t * rn - on - h;
            let dg = rn - ha * ra - hb * rb;
            if dg.is_nan() || dg.abs() <= 1e-9 {
                return None;
            }
            let step = g / dg;
            t -= step;
            if !t.is_finite() || t <= 0.0 {
                return None;
            }
            // Converging quadratically, the error left after a step is about the step
            // squared times the surface's curvature; even linearly (rate ≤ ½) at most the
            // step: 10 nm.
            if step.abs() < CAST_TOLERANCE_M {
                return Some((t * ra - oa, t * rb - ob, t));
            }
        }
        let (a, b) = (t * ra - oa, t * rb - ob);
        let [h, _, _] = s.field.eval(a, b);
        ((t * rn - on - h).abs() < 1e-9).then_some((a, b, t))
    }
}
