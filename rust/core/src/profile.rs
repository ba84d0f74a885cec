//! The depth profile under a stroke: the pixels on the image segment from the start pixel to
//! the end pixel (any direction), optionally the median over a band of ±k pixels across it,
//! back-projected to camera-frame points (metres). Holes are dropped.

use nalgebra::Vector3;

use crate::camera::{DepthRange, DepthView, Intrinsics};
use crate::error::{Error, Result};

/// A veto on single depth pixels by their camera-frame point (metres): `false` drops it.
pub type PointFilter<'a> = &'a dyn Fn(&[f64; 3]) -> bool;

/// Shortest segment accepted (pixels between start and end).
pub const MIN_SEGMENT_PX: f64 = 2.0;

/// The image segment a stroke runs along, as pixel coordinates `(u, v)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Segment {
    /// Where the stroke starts (the paper: on the upper back).
    pub start_px: [f64; 2],
    /// Where it ends (the paper: on the lower back).
    pub end_px: [f64; 2],
}

impl Segment {
    /// Checks that both pixels are in the image and far enough apart.
    pub fn validated(self, intrinsics: &Intrinsics) -> Result<Self> {
        for (which, [u, v]) in [("start", self.start_px), ("end", self.end_px)] {
            if !(u.is_finite() && v.is_finite() && intrinsics.contains(u, v)) {
                return Err(Error::PixelOutside {
                    which,
                    u,
                    v,
                    width: intrinsics.width,
                    height: intrinsics.height,
                });
            }
        }
        let length_px = self.length_px();
        if length_px < MIN_SEGMENT_PX {
            return Err(Error::DegenerateSegment {
                length_px,
                min_px: MIN_SEGMENT_PX,
            });
        }
        Ok(self)
    }

    /// Length in pixels.
    pub fn length_px(&self) -> f64 {
        let d = self.delta();
        d[0].hypot(d[1])
    }

    pub(crate) fn delta(&self) -> [f64; 2] {
        [
            self.end_px[0] - self.start_px[0],
            self.end_px[1] - self.start_px[1],
        ]
    }
}

/// Valid samples of the depth along a segment, in order from start to end.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Profile {
    /// Camera-frame points (metres), one per sample that had valid depth.
    pub points_camera: Vec<Vector3<f64>>,
    /// Pixel `(u, v)` of each point: on the segment, or the pixel the depth came from.
    pub pixels: Vec<[f64; 2]>,
    /// How many samples were taken (valid or not).
    pub samples: usize,
}

/// Samples every pixel on `segment` (one per pixel step along its longer image axis). Each
/// sample lies exactly on the segment: its depth is blended from the pixels around it (or
/// taken from the nearest pixel where they straddle an edge or a hole).
///
/// With `band_px = k > 0`, each sample is the point of median depth among the 2k+1 points
/// across the segment there. `keep` can veto single
/// band pixels by their camera-frame point (the self-filter uses it to drop the arm).
pub fn extract_profile(
    depth: &DepthView<'_>,
    intrinsics: &Intrinsics,
    segment: Segment,
    band_px: usize,
    range: DepthRange,
    keep: Option<PointFilter<'_>>,
) -> Result<Profile> {
    intrinsics.check_frame("depth", &depth.shape())?;
    let segment = segment.validated(intrinsics)?;
    let range = range.validated()?;
    let [du, dv] = segment.delta();
    let steps = du.abs().max(dv.abs()).ceil() as usize;
    let len = du.hypot(dv);
    // Unit vector across the segment, in pixels.
    let across = [-dv / len, du / len];
    let (w, h) = (intrinsics.width as i64, intrinsics.height as i64);
    let blend = Blend {
        spread_per_m: BLEND_INCIDENCE_TAN * (1.0 / intrinsics.fx + 1.0 / intrinsics.fy),
        range,
    };
    let mut profile = Profile {
        points_camera: Vec::with_capacity(steps + 1),
        pixels: Vec::with_capacity(steps + 1),
        samples: steps + 1,
    };
    let mut band: Vec<(f64, f64, f64)> = Vec::with_capacity(2 * band_px + 1);
    for i in 0..=steps {
        let t = i as f64 / steps as f64;
        let cu = segment.start_px[0] + t * du;
        let cv = segment.start_px[1] + t * dv;
        band.clear();
        for j in -(band_px as i64)..=(band_px as i64) {
            let u = cu + j as f64 * across[0];
            let v = cv + j as f64 * across[1];
            let Some((z, su, sv)) = sample_depth(depth, u, v, w, h, &blend) else {
                continue;
            };
            if let Some(keep) = keep {
                if !keep(&intrinsics.deproject(su, sv, z)) {
                    continue;
                }
            }
            band.push((z, su, sv));
        }
        if band.is_empty() {
            continue;
        }
        // The band's median depth, as the point where it was measured (lower middle for an
        // even count, so every point is a real measurement).
        let mid = (band.len() - 1) / 2;
        let (_, &mut (z, su, sv), _) = band.select_nth_unstable_by(mid, |a, b| a.0.total_cmp(&b.0));
        let p = intrinsics.deproject(su, sv, z);
        profile.points_camera.push(Vector3::new(p[0], p[1], p[2]));
        profile.pixels.push([su, sv]);
    }
    Ok(profile)
}

/// Largest depth spread (metres) among the pixels around a point for them to be blended; a
/// wider spread is an edge between surfaces, where blending would invent a flying pixel.
const BLEND_SPREAD_M: f64 = 0.02;

/// tan 80°: a surface seen this obliquely spreads the depth across one pixel by
/// `z · tan / f` (the pixel's footprint `z / f` times the slope), and is still one surface.
/// Coarse or far views need this on top of [`BLEND_SPREAD_M`]; at a D435's resolution it
/// only matters beyond about 0.74 m.
const BLEND_INCIDENCE_TAN: f64 = 5.67;

/// When the pixels around a sample count as one surface.
struct Blend {
    /// Spread allowed per metre of depth: `tan(incidence) · (1/fx + 1/fy)`, across a pixel
    /// cell.
    spread_per_m: f64,
    /// Depths that count at all.
    range: DepthRange,
}

/// Depth (metres) at the fractional pixel `(u, v)`: blended bilinearly from the pixels around
/// it when all are valid and on one surface, else the nearest pixel's. Also returns the pixel
/// the depth belongs to.
///
/// The blend is of inverse depth: on a plane 1/z is affine in the pixel coordinates, so the
/// blend is exact there (blending z itself bows the profile of a slanted surface).
#[inline]
fn sample_depth(
    depth: &DepthView<'_>,
    u: f64,
    v: f64,
    w: i64,
    h: i64,
    blend: &Blend,
) -> Option<(f64, f64, f64)> {
    let range = &blend.range;
    let (u0, v0) = (u.floor(), v.floor());
    let (fu, fv) = (u - u0, v - v0);
    let (iu, iv) = (u0 as i64, v0 as i64);
    let mut acc = 0.0;
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    let mut blended = true;
    for (du, dv, weight) in [
        (0, 0, (1.0 - fu) * (1.0 - fv)),
        (1, 0, fu * (1.0 - fv)),
        (0, 1, (1.0 - fu) * fv),
        (1, 1, fu * fv),
    ] {
        if weight < 1e-9 {
            continue;
        }
        let (pu, pv) = (iu + du, iv + dv);
        let z = if pu < 0 || pv < 0 || pu >= w || pv >= h {
            None
        } else {
            depth.depth_m(pv as usize, pu as usize, range)
        };
        match z {
            Some(z) => {
                acc += weight / z;
                lo = lo.min(z);
                hi = hi.max(z);
            }
            None => {
                blended = false;
                break;
            }
        }
    }
    if blended && hi - lo <= BLEND_SPREAD_M.max(blend.spread_per_m * lo) {
        return Some((1.0 / acc, u, v));
    }
    let (nu, nv) = (u.round() as i64, v.round() as i64);
    if nu < 0 || nv < 0 || nu >= w || nv >= h {
        return None;
    }
    depth
        .depth_m(nv as usize, nu as usize, range)
        .map(|z| (z, nu as f64, nv as f64))
}

/// Median of a small slice (mean of the two middle values for an even count).
pub(crate) fn median(values: &mut [f64]) -> Option<f64> {
    let n = values.len();
    if n == 0 {
        return None;
    }
    let cmp = |a: &f64, b: &f64| a.total_cmp(b);
    let (_, &mut hi, _) = values.select_nth_unstable_by(n / 2, cmp);
    if n % 2 == 1 {
        return Some(hi);
    }
    let lo = values[..n / 2]
        .iter()
        .copied()
        .fold(f64::NEG_INFINITY, f64::max);
    Some(0.5 * (lo + hi))
}

#[cfg(test)]
mod tests {
    use super::*;
    use ndarray::Array2;

    fn intr() -> Intrinsics {
        Intrinsics::new(64, 48, 50.0, 50.0, 31.5, 23.5).unwrap()
    }

    #[test]
    fn vertical_segment_takes_every_row_and_drops_holes() {
        let k = intr();
        let mut d = Array2::<u16>::from_elem((48, 64), 600);
        d[(12, 20)] = 0;
        let view = DepthView::Raw {
            data: d.view(),
            depth_scale: 0.001,
        };
        let seg = Segment {
            start_px: [20.0, 5.0],
            end_px: [20.0, 40.0],
        };
        let p = extract_profile(&view, &k, seg, 0, DepthRange::default(), None).unwrap();
        assert_eq!(p.samples, 36);
        assert_eq!(p.points_camera.len(), 35);
        assert!(p.pixels.iter().all(|px| px[0] == 20.0));
    }

    #[test]
    fn band_median_rejects_a_single_spike() {
        let k = intr();
        let mut d = Array2::<u16>::from_elem((48, 64), 600);
        d[(10, 20)] = 2000;
        let view = DepthView::Raw {
            data: d.view(),
            depth_scale: 0.001,
        };
        let seg = Segment {
            start_px: [20.0, 5.0],
            end_px: [20.0, 40.0],
        };
        let p = extract_profile(&view, &k, seg, 2, DepthRange::default(), None).unwrap();
        assert!(p.points_camera.iter().all(|q| (q.z - 0.6).abs() < 1e-9));
    }

    #[test]
    fn keep_predicate_vetoes_points() {
        let k = intr();
        let d = Array2::<f32>::from_elem((48, 64), 0.6);
        let seg = Segment {
            start_px: [5.0, 5.0],
            end_px: [40.0, 30.0],
        };
        let only_left = |p: &[f64; 3]| p[0] < 0.0;
        let p = extract_profile(
            &DepthView::Metres(d.view()),
            &k,
            seg,
            0,
            DepthRange::default(),
            Some(&only_left),
        )
        .unwrap();
        assert!(!p.points_camera.is_empty() && p.points_camera.iter().all(|q| q.x < 0.0));
        assert!(p.points_camera.len() < p.samples);
    }

    #[test]
    fn segment_errors_name_the_problem() {
        let k = intr();
        let out = Segment {
            start_px: [70.0, 5.0],
            end_px: [20.0, 40.0],
        };
        assert!(matches!(
            out.validated(&k),
            Err(Error::PixelOutside { which: "start", .. })
        ));
        let short = Segment {
            start_px: [20.0, 5.0],
            end_px: [20.0, 5.5],
        };
        assert!(matches!(
            short.validated(&k),
            Err(Error::DegenerateSegment { .. })
        ));
    }

    #[test]
    fn median_of_even_and_odd() {
        assert_eq!(median(&mut [3.0, 1.0, 2.0]), Some(2.0));
        assert_eq!(median(&mut [4.0, 1.0, 3.0, 2.0]), Some(2.5));
        assert_eq!(median(&mut []), None);
    }
}
