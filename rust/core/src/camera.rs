//! Pinhole depth camera: intrinsics and back-projection (deprojection) of depth to 3D points.
//!
//! Frames and units: the camera frame is RealSense/OpenCV's (x right, y down, z forward), in
//! metres. Depth is planar Z (distance along the optical axis), as librealsense's
//! `rs2_deproject_pixel_to_point` expects for a rectified (distortion-free) depth stream.
//! Pixel coordinates are `(u, v)` = (column, row) with integer values at pixel centres.

use ndarray::{Array3, ArrayView2};

use crate::error::{positive, Error, Result};

mod rows;
use rows::{DepthSample, Kernel, RowSpec};

/// Pinhole intrinsics of a rectified depth stream, with pyrealsense2's field names.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Intrinsics {
    /// Image width (pixels).
    pub width: usize,
    /// Image height (pixels).
    pub height: usize,
    /// Focal length along x (pixels).
    pub fx: f64,
    /// Focal length along y (pixels).
    pub fy: f64,
    /// Principal point, column (pixels).
    pub ppx: f64,
    /// Principal point, row (pixels).
    pub ppy: f64,
}

/// Largest frame accepted (pixels): 4096 × 4096, far above any depth camera's (a D435's is
/// 1280 × 720); what a caller can make the core allocate for a frame is bounded by it.
pub const MAX_FRAME_PIXELS: usize = 4096 * 4096;

impl Intrinsics {
    /// Validated intrinsics: positive size of at most [`MAX_FRAME_PIXELS`], positive focal
    /// lengths, finite principal point.
    pub fn new(width: usize, height: usize, fx: f64, fy: f64, ppx: f64, ppy: f64) -> Result<Self> {
        if width == 0 || height == 0 {
            return Err(Error::InvalidParameter {
                name: if width == 0 { "width" } else { "height" },
                value: 0.0,
                reason: "image size must be at least 1 pixel",
            });
        }
        if width.saturating_mul(height) > MAX_FRAME_PIXELS {
            return Err(Error::InvalidParameter {
                name: "width",
                value: width as f64,
                reason: "with this height the frame exceeds 4096x4096 pixels",
            });
        }
        positive("fx", fx)?;
        positive("fy", fy)?;
        for (name, value) in [("ppx", ppx), ("ppy", ppy)] {
            if !value.is_finite() {
                return Err(Error::InvalidParameter {
                    name,
                    value,
                    reason: "must be finite",
                });
            }
        }
        Ok(Self {
            width,
            height,
            fx,
            fy,
            ppx,
            ppy,
        })
    }

    /// The camera-frame point (metres) seen at pixel `(u, v)` with planar depth `z_m`.
    #[inline]
    pub fn deproject(&self, u: f64, v: f64, z_m: f64) -> [f64; 3] {
        [
            (u - self.ppx) / self.fx * z_m,
            (v - self.ppy) / self.fy * z_m,
            z_m,
        ]
    }

    /// The pixel `(u, v)` at which the camera-frame point `p` (metres, z > 0) is seen.
    #[inline]
    pub fn project(&self, p: [f64; 3]) -> [f64; 2] {
        [
            p[0] / p[2] * self.fx + self.ppx,
            p[1] / p[2] * self.fy + self.ppy,
        ]
    }

    /// Whether pixel `(u, v)` lies in the image (pixel centres at integers, so the image
    /// spans `[-0.5, width - 0.5] × [-0.5, height - 0.5]`).
    #[inline]
    pub fn contains(&self, u: f64, v: f64) -> bool {
        u >= -0.5 && v >= -0.5 && u <= self.width as f64 - 0.5 && v <= self.height as f64 - 0.5
    }

    pub(crate) fn check_frame(&self, what: &'static str, shape: &[usize]) -> Result<()> {
        if shape != [self.height, self.width] {
            return Err(Error::Shape {
                what,
                expected: format!("({}, {}) as in the intrinsics", self.height, self.width),
                got: format!("{shape:?}"),
            });
        }
        Ok(())
    }
}

/// Depths (metres) accepted as measurements; anything outside is a hole.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DepthRange {
    /// Nearest valid depth (metres, inclusive).
    pub min_m: f64,
    /// Farthest valid depth (metres, inclusive).
    pub max_m: f64,
}

impl Default for DepthRange {
    /// The D435's usable range: from its minimum depth at 848×480 (about 0.1 m) to 10 m.
    ///
    /// ```
    /// let r = backstroke_core::camera::DepthRange::default();
    /// assert!(r.min_m < 0.2 && r.max_m >= 3.0);
    /// ```
    fn default() -> Self {
        Self {
            min_m: 0.1,
            max_m: 10.0,
        }
    }
}

impl DepthRange {
    /// Checks that `0 <= min_m < max_m`, both finite.
    pub fn validated(self) -> Result<Self> {
        if !(self.min_m.is_finite() && self.min_m >= 0.0) {
            return Err(Error::InvalidParameter {
                name: "min_depth_m",
                value: self.min_m,
                reason: "must be finite and >= 0",
            });
        }
        if !(self.max_m.is_finite() && self.max_m > self.min_m) {
            return Err(Error::InvalidParameter {
                name: "max_depth_m",
                value: self.max_m,
                reason: "must be finite and greater than min_depth_m",
            });
        }
        Ok(self)
    }

    #[inline]
    pub(crate) fn accepts(&self, z_m: f64) -> bool {
        z_m >= self.min_m && z_m <= self.max_m
    }
}

/// The coarsest raw depth unit a plan accepts (metres per unit). A RealSense can be set to
/// 1 cm units; on the back's gentle slopes those read as terraces several centimetres wide.
/// Measured on the analytic back (one frame, 30 cm beside the spine): 1, 2, 3 mm units give
/// the surface plan 0.34°, 0.41°, 0.50° mean; 5 mm 0.60° / 2.07° max, and 3.58° max on the
/// noise-free frame.
pub const MAX_DEPTH_UNIT_M: f64 = 0.0025;

/// A depth frame in either of the two encodings a RealSense pipeline produces.
#[derive(Debug, Clone, Copy)]
pub enum DepthView<'a> {
    /// Raw depth units; multiply by `depth_scale` (metres per unit, 0.001 on a D435). 0 = no depth.
    Raw {
        /// The (H, W) frame.
        data: ArrayView2<'a, u16>,
        /// Metres per raw unit.
        depth_scale: f64,
    },
    /// Depth in metres; 0 and NaN are holes, ±inf is rejected.
    Metres(ArrayView2<'a, f32>),
}

impl DepthView<'_> {
    /// (rows, columns) of the frame.
    pub fn shape(&self) -> [usize; 2] {
        let s = match self {
            DepthView::Raw { data, .. } => data.shape(),
            DepthView::Metres(d) => d.shape(),
        };
        [s[0], s[1]]
    }

    /// Checks the scale (positive, at most [`MAX_DEPTH_UNIT_M`]) and, for metres, that no
    /// value is ±inf: what a planner needs of a frame.
    pub fn validate(&self) -> Result<()> {
        match self {
            DepthView::Raw { depth_scale, .. } => {
                let unit = positive("depth_scale", *depth_scale)?;
                if unit > MAX_DEPTH_UNIT_M {
                    return Err(Error::InvalidParameter {
                        name: "depth_scale",
                        value: unit,
                        reason: "a depth unit coarser than 2.5 mm steps a smooth back into terraces the fit would follow (1 cm units turned the shipped sample's normals 8° on average, 19° at worst); set the camera's depth units to 1 mm or finer (a D435 reports 0.001)",
                    });
                }
                Ok(())
            }
            DepthView::Metres(d) => {
                for ((row, col), &z) in d.indexed_iter() {
                    if z.is_infinite() {
                        return Err(Error::NonFinite {
                            what: "depth",
                            row,
                            col,
                            value: z as f64,
                        });
                    }
                }
                Ok(())
            }
        }
    }

    /// Depth (metres) at (row, col), or `None` for a hole or a value outside `range`.
    #[inline]
    pub fn depth_m(&self, row: usize, col: usize, range: &DepthRange) -> Option<f64> {
        let z = self.reading_m(row, col)?;
        // 0 is "no depth" even when min_m is 0; NaN fails every comparison and so is a hole too.
        (z > 0.0 && range.accepts(z)).then_some(z)
    }

    /// The frame's reading at (row, col) in metres before any range test (a float frame's
    /// value as it is, NaN and 0 included), `None` for a raw 0.
    #[inline]
    fn reading_m(&self, row: usize, col: usize) -> Option<f64> {
        match self {
            DepthView::Raw { data, depth_scale } => match data[(row, col)] {
                0 => None,
                raw => Some(raw as f64 * depth_scale),
            },
            DepthView::Metres(d) => Some(d[(row, col)] as f64),
        }
    }
}

/// Why a path found (almost) no valid depth, when the reason is the depth range, the
/// frame's unit or a frame without any depth: among the pixels nearest `pixels` (u, v; those
/// outside the image skipped), the readings that are not holes but lie outside `range`. When
/// at least half of all sampled pixels read outside it, the error naming the side (the more
/// common one), their median and — when no camera reads such depths
/// ([`crate::error::PLAUSIBLE_DEPTH_M`]) — the unit to check. When every sampled pixel is a
/// hole and so is every pixel of the frame, [`Error::NoDepth`] (the wrong stream, or the
/// depth lost in a conversion). Otherwise `None` (holes on the path: the caller's own error
/// says so). Only called once a plan has failed: the frame scan costs nothing on success.
pub fn out_of_range(
    depth: &DepthView<'_>,
    pixels: &[[f64; 2]],
    range: &DepthRange,
) -> Option<Error> {
    let [h, w] = depth.shape();
    let (mut far, mut near) = (Vec::new(), Vec::new());
    let (mut sampled, mut valid) = (0usize, 0usize);
    for &[u, v] in pixels {
        let (c, r) = (u.round(), v.round());
        if !(c >= 0.0 && r >= 0.0 && (c as usize) < w && (r as usize) < h) {
            continue;
        }
        sampled += 1;
        let Some(z) = depth.reading_m(r as usize, c as usize) else {
            continue;
        };
        if !(z.is_finite() && z > 0.0) {
            continue;
        }
        if z > range.max_m {
            far.push(z);
        } else if z < range.min_m {
            near.push(z);
        } else {
            valid += 1;
        }
    }
    let (mut outside, side) = if far.len() >= near.len() {
        (far, "farther")
    } else {
        (near, "nearer")
    };
    if sampled > 0 && valid == 0 && outside.is_empty() {
        return no_depth(depth);
    }
    if sampled == 0 || 2 * outside.len() < sampled {
        return None;
    }
    let count = outside.len();
    let median_m = crate::profile::median(&mut outside)?;
    let unit = !crate::error::PLAUSIBLE_DEPTH_M.contains(&median_m);
    let hint = match (unit, depth) {
        (true, DepthView::Metres(_)) => {
            "no camera reads that: a float frame must be in metres (is it in millimetres?)"
        }
        (true, DepthView::Raw { .. }) => {
            "no camera reads that: raw depth × depth_scale must give metres (0.001 m per unit on a D435; is depth_scale right?)"
        }
        (false, _) => {
            "the path is not on a surface within the depth range (min_depth_m, max_depth_m)"
        }
    };
    Some(Error::DepthOutOfRange {
        sampled,
        valid,
        outside: count,
        side,
        median_m,
        min_m: range.min_m,
        max_m: range.max_m,
        unit,
        hint,
    })
}

/// [`Error::NoDepth`] when no pixel of `depth` holds a reading (> 0: every raw value 0, every
/// float value 0, NaN or negative), else `None`.
fn no_depth(depth: &DepthView<'_>) -> Option<Error> {
    let [rows, cols] = depth.shape();
    let (any, holes, hint) = match depth {
        DepthView::Raw { data, .. } => (
            data.iter().any(|&raw| raw != 0),
            "0",
            "is it the depth stream (not the colour or infrared one, not a frame from before the camera streamed depth), is the lens uncovered, and if the frame was converted, were float metres cast to uint16 (every value below 1 m truncates to 0; keep float metres, or store metres / depth_scale)?",
        ),
        DepthView::Metres(d) => (
            d.iter().any(|&z| z > 0.0),
            "0, NaN or negative",
            "is it the depth stream (not the colour or infrared one), is the lens uncovered, and if the frame was converted, was the depth kept (metres = raw units × depth_scale; a scale of 0 or a mask over every pixel leaves none)?",
        ),
    };
    (!any).then_some(Error::NoDepth {
        rows,
        cols,
        holes,
        hint,
    })
}

/// Back-projects a whole depth frame to an (H, W, 3) image of camera-frame points (metres),
/// NaN where there is no valid depth.
pub fn deproject_frame(
    depth: DepthView<'_>,
    intrinsics: &Intrinsics,
    range: DepthRange,
) -> Result<Array3<f32>> {
    intrinsics.check_frame("depth", &depth.shape())?;
    let (h, w) = (intrinsics.height, intrinsics.width);
    let mut out: Vec<f32> = Vec::with_capacity(h * w * 3);
    deproject_frame_into(
        depth,
        intrinsics,
        range,
        &mut out.spare_capacity_mut()[..h * w * 3],
    )?;
    // SAFETY: deproject_frame_into wrote all h·w·3 elements (it returned Ok).
    unsafe { out.set_len(h * w * 3) };
    Ok(Array3::from_shape_vec((h, w, 3), out).expect("length is h*w*3 by construction"))
}

/// [`deproject_frame`] into a caller's buffer of `H·W·3` floats (row-major `(H, W, 3)`), which
/// need not be initialised: every element is written when this returns `Ok`. Lets the caller
/// own the allocation (numpy's, for the Python bindings).
pub fn deproject_frame_into(
    depth: DepthView<'_>,
    intrinsics: &Intrinsics,
    range: DepthRange,
    out: &mut [std::mem::MaybeUninit<f32>],
) -> Result<()> {
    intrinsics.check_frame("depth", &depth.shape())?;
    if let DepthView::Raw { depth_scale, .. } = depth {
        positive("depth_scale", depth_scale)?;
    }
    let range = range.validated()?;
    let (h, w) = (intrinsics.height, intrinsics.width);
    if out.len() != h * w * 3 {
        return Err(Error::Shape {
            what: "output buffer",
            expected: format!("{} floats", h * w * 3),
            got: format!("{}", out.len()),
        });
    }
    // Per-column and per-row ray slopes, so each pixel is two multiplies.
    let ray_x: Vec<f32> = (0..w)
        .map(|u| ((u as f64 - intrinsics.ppx) / intrinsics.fx) as f32)
        .collect();
    let ray_y: Vec<f32> = (0..h)
        .map(|v| ((v as f64 - intrinsics.ppy) / intrinsics.fy) as f32)
        .collect();
    let spec = RowSpec {
        ray_x: &ray_x,
        ray_y: 0.0,
        scale: 1.0,
        // The smallest positive float: "z >= lo" then also means "z > 0", so 0 is a hole.
        lo_m: (range.min_m as f32).max(f32::from_bits(1)),
        hi_m: range.max_m as f32,
    };
    let kernel = Kernel::detect();
    let infinite = match depth {
        DepthView::Raw { data, depth_scale } => write_rows(
            kernel,
            out,
            data,
            &ray_y,
            RowSpec {
                scale: depth_scale as f32,
                ..spec
            },
        ),
        DepthView::Metres(data) => write_rows(kernel, out, data, &ray_y, spec),
    };
    if infinite {
        // Only now look for where: the validation pass costs as much as the back-projection.
        depth.validate()?;
    }
    Ok(())
}

/// Every row of `data` into `out`; whether any depth was infinite.
fn write_rows<T: DepthSample>(
    kernel: Kernel,
    out: &mut [std::mem::MaybeUninit<f32>],
    data: ArrayView2<'_, T>,
    ray_y: &[f32],
    spec: RowSpec,
) -> bool {
    let mut infinite = false;
    let rows = out.chunks_exact_mut(3 * spec.ray_x.len()).zip(ray_y);
    for ((dst, &ray_y), row) in rows.zip(data.rows()) {
        let spec = RowSpec { ray_y, ..spec };
        infinite |= match row.to_slice() {
            Some(row) => kernel.write_row(dst, row, &spec),
            None => kernel.write_row(dst, &row.to_vec(), &spec),
        };
    }
    infinite
}

#[cfg(test)]
mod tests {
    use super::*;
    use ndarray::Array2;

    fn d435() -> Intrinsics {
        Intrinsics::new(848, 480, 421.0, 421.0, 424.5, 239.5).unwrap()
    }

    #[test]
    fn deproject_then_project_is_identity() {
        let k = d435();
        let p = k.deproject(100.0, 400.0, 0.55);
        let uv = k.project(p);
        assert!((uv[0] - 100.0).abs() < 1e-12 && (uv[1] - 400.0).abs() < 1e-12);
    }

    #[test]
    fn frame_matches_pixelwise_deprojection_and_marks_holes() {
        let k = Intrinsics::new(4, 3, 2.0, 3.0, 1.5, 1.0).unwrap();
        let mut raw = Array2::<u16>::from_elem((3, 4), 550);
        raw[(1, 2)] = 0;
        raw[(2, 3)] = 20_000; // 20 m: outside the default range
        let pts = deproject_frame(
            DepthView::Raw {
                data: raw.view(),
                depth_scale: 0.001,
            },
            &k,
            DepthRange::default(),
        )
        .unwrap();
        let expect = k.deproject(0.0, 2.0, 0.55);
        for c in 0..3 {
            assert!((pts[(2, 0, c)] as f64 - expect[c]).abs() < 1e-6);
        }
        assert!(pts[(1, 2, 0)].is_nan() && pts[(2, 3, 2)].is_nan());
    }

    #[test]
    fn a_full_frame_equals_pixelwise_deprojection() {
        let k = d435();
        let raw = Array2::<u16>::from_shape_fn((480, 848), |(v, u)| ((u * 3 + v * 7) % 900) as u16);
        let view = DepthView::Raw {
            data: raw.view(),
            depth_scale: 0.001,
        };
        let pts = deproject_frame(view, &k, DepthRange::default()).unwrap();
        for ((v, u), &r) in raw.indexed_iter() {
            let z = r as f64 * 0.001;
            if (0.1..=10.0).contains(&z) {
                let p = k.deproject(u as f64, v as f64, z);
                for c in 0..3 {
                    assert!((pts[(v, u, c)] as f64 - p[c]).abs() < 1e-6);
                }
            } else {
                assert!(pts[(v, u, 2)].is_nan());
            }
        }
    }

    #[test]
    fn infinite_metres_are_rejected_nan_is_a_hole() {
        let k = Intrinsics::new(2, 2, 1.0, 1.0, 0.5, 0.5).unwrap();
        let mut d = Array2::<f32>::from_elem((2, 2), 0.5);
        d[(0, 1)] = f32::NAN;
        let pts = deproject_frame(DepthView::Metres(d.view()), &k, DepthRange::default()).unwrap();
        assert!(pts[(0, 1, 2)].is_nan());
        // 0 m is "no depth" even when the valid range starts at 0.
        d[(1, 1)] = 0.0;
        let from_zero = DepthRange {
            min_m: 0.0,
            max_m: 1.0,
        };
        let pts = deproject_frame(DepthView::Metres(d.view()), &k, from_zero).unwrap();
        assert!(pts[(1, 1, 2)].is_nan() && pts[(0, 0, 2)] == 0.5);
        d[(1, 0)] = f32::INFINITY;
        let err = deproject_frame(DepthView::Metres(d.view()), &k, DepthRange::default());
        assert!(matches!(err, Err(Error::NonFinite { row: 1, col: 0, .. })));
    }

    #[test]
    fn wrong_shape_is_named() {
        let k = d435();
        let d = Array2::<u16>::zeros((10, 10));
        let err = deproject_frame(
            DepthView::Raw {
                data: d.view(),
                depth_scale: 0.001,
            },
            &k,
            DepthRange::default(),
        )
        .unwrap_err();
        assert!(err.to_string().contains("(480, 848)"));
    }

    #[test]
    fn a_frame_in_the_wrong_unit_or_range_is_named() {
        let range = DepthRange::default();
        let line: Vec<[f64; 2]> = (0..50).map(|i| [10.0, i as f64]).collect();
        // Millimetres in a float frame: every reading is hundreds of "metres".
        let mm = Array2::<f32>::from_elem((60, 20), 550.0);
        let e = out_of_range(&DepthView::Metres(mm.view()), &line, &range).unwrap();
        assert!(matches!(
            e,
            Error::DepthOutOfRange {
                side: "farther",
                outside: 50,
                valid: 0,
                unit: true,
                ..
            }
        ));
        assert!(e.to_string().contains("millimetres"), "{e}");
        assert_eq!(e.kind(), crate::error::ErrorKind::Input);
        // A raw frame with a scale a hundred times too small reads millimetres.
        let raw = Array2::<u16>::from_elem((60, 20), 550);
        let view = DepthView::Raw {
            data: raw.view(),
            depth_scale: 1e-5,
        };
        let e = out_of_range(&view, &line, &range).unwrap();
        assert!(matches!(
            e,
            Error::DepthOutOfRange {
                side: "nearer",
                unit: true,
                ..
            }
        ));
        assert!(e.to_string().contains("depth_scale"), "{e}");
        // A wall at 1.6 m beyond a 1.2 m range is a real scene: a fit error naming the range.
        let wall = Array2::<f32>::from_elem((60, 20), 1.6);
        let near_range = DepthRange {
            min_m: 0.1,
            max_m: 1.2,
        };
        let e = out_of_range(&DepthView::Metres(wall.view()), &line, &near_range).unwrap();
        assert!(matches!(e, Error::DepthOutOfRange { unit: false, .. }));
        assert_eq!(e.kind(), crate::error::ErrorKind::Fit);
        assert!(
            e.to_string()
                .contains("not on a surface within the depth range"),
            "{e}"
        );
        // Holes on the path, or a back mostly in range, are neither.
        let mut holes = Array2::<f32>::from_elem((60, 20), f32::NAN);
        holes[(0, 0)] = 0.55;
        assert!(out_of_range(&DepthView::Metres(holes.view()), &line, &range).is_none());
        let mut mixed = Array2::<f32>::from_elem((60, 20), 0.55);
        mixed.slice_mut(ndarray::s![..20, ..]).fill(550.0);
        assert!(out_of_range(&DepthView::Metres(mixed.view()), &line, &range).is_none());
        // A frame with no depth anywhere is named as such, with what to check.
        holes[(0, 0)] = f32::NAN;
        let e = out_of_range(&DepthView::Metres(holes.view()), &line, &range).unwrap();
        assert!(
            matches!(
                e,
                Error::NoDepth {
                    rows: 60,
                    cols: 20,
                    ..
                }
            ),
            "{e}"
        );
        assert_eq!(e.kind(), crate::error::ErrorKind::Fit);
        assert!(e.to_string().contains("no depth at all"), "{e}");
        let zeros = Array2::<u16>::zeros((60, 20));
        let view = DepthView::Raw {
            data: zeros.view(),
            depth_scale: 0.001,
        };
        let e = out_of_range(&view, &line, &range).unwrap();
        assert!(e.to_string().contains("cast to uint16"), "{e}");
        // Pixels outside the image are skipped, not read.
        let outside = [[-5.0, 3.0], [500.0, 3.0]];
        assert!(out_of_range(&DepthView::Metres(mm.view()), &outside, &range).is_none());
    }
}
