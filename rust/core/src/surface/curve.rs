//! The stroke's path in the image: a smooth curve through the start pixel, any via pixels and
//! the end pixel (centripetal Catmull–Rom, which neither overshoots into loops nor cusps),
//! sampled densely and indexed by arc length in pixels.

use crate::camera::Intrinsics;
use crate::error::{Error, Result};
use crate::profile::MIN_SEGMENT_PX;

/// Most pixels a path may pass through (start, vias, end).
pub const MAX_PATH_PIXELS: usize = 64;

/// Samples per pixel of chord along the dense curve.
const SAMPLES_PER_PX: f64 = 2.0;

/// A dense polyline in the image with cumulative arc length (pixels).
#[derive(Debug, Clone, PartialEq)]
pub struct ImageCurve {
    /// Points `(u, v)`, from start to end.
    pub points: Vec<[f64; 2]>,
    /// Arc length from the start at each point (pixels).
    pub arc_px: Vec<f64>,
}

/// Checks the path pixels: 2..=64 of them, finite, inside the image, consecutive pixels at
/// least [`MIN_SEGMENT_PX`] apart, and the end that far from the start (no closed loop).
pub fn validate_path(pixels: &[[f64; 2]], intrinsics: &Intrinsics) -> Result<()> {
    if pixels.len() < 2 || pixels.len() > MAX_PATH_PIXELS {
        return Err(Error::InvalidParameter {
            name: "path pixels",
            value: pixels.len() as f64,
            reason: "a path needs a start, an end and at most 62 via pixels",
        });
    }
    let last = pixels.len() - 1;
    for (i, &[u, v]) in pixels.iter().enumerate() {
        if !(u.is_finite() && v.is_finite() && intrinsics.contains(u, v)) {
            return Err(match i {
                0 => Error::PixelOutside {
                    which: "start",
                    u,
                    v,
                    width: intrinsics.width,
                    height: intrinsics.height,
                },
                i if i == last => Error::PixelOutside {
                    which: "end",
                    u,
                    v,
                    width: intrinsics.width,
                    height: intrinsics.height,
                },
                i => Error::ViaOutside {
                    index: i - 1,
                    u,
                    v,
                    width: intrinsics.width,
                    height: intrinsics.height,
                },
            });
        }
    }
    for (i, w) in pixels.windows(2).enumerate() {
        let d = (w[1][0] - w[0][0]).hypot(w[1][1] - w[0][1]);
        if d < MIN_SEGMENT_PX {
            if pixels.len() == 2 {
                return Err(Error::DegenerateSegment {
                    length_px: d,
                    min_px: MIN_SEGMENT_PX,
                });
            }
            return Err(Error::PathPixelsTooClose {
                index: i,
                distance_px: d,
                min_px: MIN_SEGMENT_PX,
            });
        }
    }
    let (first, end) = (pixels[0], pixels[last]);
    let d = (end[0] - first[0]).hypot(end[1] - first[1]);
    if d < MIN_SEGMENT_PX {
        return Err(Error::ClosedPath {
            distance_px: d,
            min_px: MIN_SEGMENT_PX,
        });
    }
    Ok(())
}

/// Centripetal Catmull–Rom point between `p1` and `p2` at `t ∈ [0, 1]`.
fn catmull_rom(p: [[f64; 2]; 4], t: f64) -> [f64; 2] {
    let knot = |a: [f64; 2], b: [f64; 2]| ((b[0] - a[0]).hypot(b[1] - a[1])).sqrt().max(1e-9);
    let t0 = 0.0;
    let t1 = t0 + knot(p[0], p[1]);
    let t2 = t1 + knot(p[1], p[2]);
    let t3 = t2 + knot(p[2], p[3]);
    let tt = t1 + t * (t2 - t1);
    let lerp = |a: [f64; 2], b: [f64; 2], ta: f64, tb: f64| {
        let (wa, wb) = ((tb - tt) / (tb - ta), (tt - ta) / (tb - ta));
        [wa * a[0] + wb * b[0], wa * a[1] + wb * b[1]]
    };
    let a1 = lerp(p[0], p[1], t0, t1);
    let a2 = lerp(p[1], p[2], t1, t2);
    let a3 = lerp(p[2], p[3], t2, t3);
    let b1 = lerp(a1, a2, t0, t2);
    let b2 = lerp(a2, a3, t1, t3);
    lerp(b1, b2, t1, t2)
}

impl ImageCurve {
    /// The curve through `pixels` (already validated), extended straight by `extend_px` beyond
    /// each end along the end tangents; returns it with the arc length at which the real start
    /// and end lie.
    pub fn through(pixels: &[[f64; 2]], extend_px: f64) -> (Self, f64, f64) {
        let n = pixels.len();
        let mut pts: Vec<[f64; 2]> = Vec::new();
        // Phantom end points mirror the neighbours, so the ends are natural.
        let mirror = |a: [f64; 2], b: [f64; 2]| [2.0 * a[0] - b[0], 2.0 * a[1] - b[1]];
        for i in 0..n - 1 {
            let p0 = if i == 0 {
                mirror(pixels[0], pixels[1])
            } else {
                pixels[i - 1]
            };
            let p3 = if i + 2 < n {
                pixels[i + 2]
            } else {
                mirror(pixels[n - 1], pixels[n - 2])
            };
            let (p1, p2) = (pixels[i], pixels[i + 1]);
            let chord = (p2[0] - p1[0]).hypot(p2[1] - p1[1]);
            let m = ((chord * SAMPLES_PER_PX).ceil() as usize).max(2);
            let first = if i == 0 { 0 } else { 1 };
            for k in first..=m {
                let t = k as f64 / m as f64;
                pts.push(if n == 2 {
                    [p1[0] + t * (p2[0] - p1[0]), p1[1] + t * (p2[1] - p1[1])]
                } else {
                    catmull_rom([p0, p1, p2, p3], t)
                });
            }
        }
        let mut core = Self::from_points(pts);
        let (l0, l1) = (0.0, *core.arc_px.last().expect("at least two points"));
        if extend_px <= 0.0 {
            return (core, l0, l1);
        }
        let m = ((extend_px * SAMPLES_PER_PX).ceil() as usize).max(1);
        let dir = |a: [f64; 2], b: [f64; 2]| {
            let (du, dv) = (b[0] - a[0], b[1] - a[1]);
            let l = du.hypot(dv).max(1e-12);
            [du / l, dv / l]
        };
        let last = core.points.len() - 1;
        let d0 = dir(core.points[1], core.points[0]);
        let d1 = dir(core.points[last - 1], core.points[last]);
        let (s, e) = (core.points[0], core.points[last]);
        let mut ext: Vec<[f64; 2]> = (1..=m)
            .rev()
            .map(|k| {
                let t = extend_px * k as f64 / m as f64;
                [s[0] + t * d0[0], s[1] + t * d0[1]]
            })
            .collect();
        ext.append(&mut core.points);
        ext.extend((1..=m).map(|k| {
            let t = extend_px * k as f64 / m as f64;
            [e[0] + t * d1[0], e[1] + t * d1[1]]
        }));
        core = Self::from_points(ext);
        let start = core.arc_px[m];
        (core, start, start + (l1 - l0))
    }

    fn from_points(points: Vec<[f64; 2]>) -> Self {
        let mut arc_px = Vec::with_capacity(points.len());
        let mut acc = 0.0;
        arc_px.push(0.0);
        for w in points.windows(2) {
            acc += (w[1][0] - w[0][0]).hypot(w[1][1] - w[0][1]);
            arc_px.push(acc);
        }
        Self { points, arc_px }
    }

    /// Total arc length (pixels).
    pub fn length_px(&self) -> f64 {
        *self.arc_px.last().expect("non-empty")
    }

    /// Point and unit tangent at arc length `l` (clamped to the curve).
    pub fn at(&self, l: f64) -> ([f64; 2], [f64; 2]) {
        let l = l.clamp(0.0, self.length_px());
        let i = match self.arc_px.binary_search_by(|x| x.total_cmp(&l)) {
            Ok(i) => i.min(self.points.len() - 2),
            Err(i) => i.saturating_sub(1).min(self.points.len() - 2),
        };
        self.on_segment(i, l)
    }

    /// [`Self::at`] for arc lengths visited in increasing order: `cursor` (start at 0) is the
    /// segment of the last call, searched forward from instead of bisecting the whole curve.
    pub fn at_from(&self, l: f64, cursor: &mut usize) -> ([f64; 2], [f64; 2]) {
        let l = l.clamp(0.0, self.length_px());
        let last = self.points.len() - 2;
        let mut i = (*cursor).min(last);
        if self.arc_px[i] > l {
            // Not increasing after all: the general search.
            *cursor = 0;
            return self.at(l);
        }
        // The segment `at` picks on a strictly increasing arc: the last i with arc[i] ≤ l.
        while i < last && self.arc_px[i + 1] <= l {
            i += 1;
        }
        *cursor = i;
        self.on_segment(i, l)
    }

    #[inline]
    fn on_segment(&self, i: usize, l: f64) -> ([f64; 2], [f64; 2]) {
        let (a, b) = (self.points[i], self.points[i + 1]);
        let seg = (self.arc_px[i + 1] - self.arc_px[i]).max(1e-12);
        let t = ((l - self.arc_px[i]) / seg).clamp(0.0, 1.0);
        let (du, dv) = (b[0] - a[0], b[1] - a[1]);
        let n = du.hypot(dv).max(1e-12);
        ([a[0] + t * du, a[1] + t * dv], [du / n, dv / n])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn passes_through_every_pixel_and_extends_straight() {
        let px = [[100.0, 50.0], [130.0, 150.0], [100.0, 250.0]];
        let (c, l0, l1) = ImageCurve::through(&px, 10.0);
        let (p0, _) = c.at(l0);
        let (p2, _) = c.at(l1);
        assert!((p0[0] - 100.0).abs() < 1e-9 && (p0[1] - 50.0).abs() < 1e-9);
        assert!((p2[0] - 100.0).abs() < 1e-9 && (p2[1] - 250.0).abs() < 1e-9);
        assert!(c
            .points
            .iter()
            .any(|p| (p[0] - 130.0).abs() < 1e-9 && (p[1] - 150.0).abs() < 1e-9));
        assert!((l0 - 10.0).abs() < 1e-9);
        assert!((c.length_px() - l1 - 10.0).abs() < 1e-9);
    }

    #[test]
    fn the_cursor_finds_what_the_search_finds() {
        let px = [[100.0, 50.0], [130.0, 150.0], [100.0, 250.0]];
        let (c, _, _) = ImageCurve::through(&px, 10.0);
        let mut cursor = 0;
        let n = 997;
        for k in 0..=n {
            let l = -3.0 + (c.length_px() + 6.0) * k as f64 / n as f64;
            assert_eq!(c.at_from(l, &mut cursor), c.at(l), "at {l}");
        }
        // Going back falls back to the search.
        assert_eq!(c.at_from(5.0, &mut cursor), c.at(5.0));
        for &l in &c.arc_px.clone() {
            assert_eq!(c.at_from(l, &mut cursor), c.at(l));
        }
    }

    #[test]
    fn two_pixels_make_a_line() {
        let (c, l0, l1) = ImageCurve::through(&[[10.0, 10.0], [10.0, 110.0]], 0.0);
        assert_eq!(l0, 0.0);
        assert!((l1 - 100.0).abs() < 1e-9);
        assert!(c.points.iter().all(|p| p[0] == 10.0));
    }
}
