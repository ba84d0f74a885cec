//! Casting viewing rays onto a fitted [`Surface`] (Newton's method on the ray) and the disc
//! rule a pad's normal is averaged with.

use nalgebra::Vector3;

use super::{Surface, CAST_TOLERANCE_M};
use crate::camera::Intrinsics;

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
