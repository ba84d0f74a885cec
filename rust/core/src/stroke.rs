//! From a depth frame and two pixels to the stroke: fitted profile, waypoints every `step_m`
//! along the stroke, the paper's tilt (eq. 1), outward surface normals and full tool poses.
//!
//! The stroke frame. The paper strokes image-vertically and fits `z(y)` with `x` held
//! constant. For any direction we do the same in rotated axes: `s` is the unit vector of the
//! image direction (start → end) in the camera's x–y plane, `w` the unit vector across it in
//! that plane, and z stays the optical axis. The pixels of an image line all lie in one plane
//! through the optical centre (the stroke plane), where `w = κ·z`; the profile is fitted there
//! as `z(s)`. [`Lateral::Constant`] (the default) then holds `w` at the profile's median, as
//! the paper holds x: for a vertical segment `s = y` and `w = x`, exactly the paper's method.
//! [`Lateral::InPlane`] keeps the waypoints in the stroke plane (`w = κ·z(s)`), so they stay
//! on the sampled line of the surface even far off the image centre.
//!
//! Tool pose per waypoint (in the camera frame, or the robot frame after
//! [`StrokePlan::transformed`]): tool z along the inward normal (pressing into the back),
//! tool y along the stroke direction, tool x = y × z; origin at the surface point moved
//! `press_depth_m` inwards.

use nalgebra::{Isometry3, IsometryMatrix3, Matrix3, Rotation3, Translation3, Vector3};

use crate::camera::{DepthRange, DepthView, Intrinsics};
use crate::error::{non_negative, Error, Result};
use crate::fit::{fit_cubic, CubicFit, FitConfig};
use crate::profile::{extract_profile, median, PointFilter, Profile, Segment};

/// How the stroke's path is made.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Method {
    /// The paper's method: follow the fitted cubic, tilting the tool with the surface.
    Cubic,
    /// The conventional stroke of earlier studies: a straight chord from the start point to
    /// the end point at one fixed orientation.
    Linear,
    /// The back as a surface (the default of the Python API and the CLI): planned by
    /// [`crate::surface_stroke::plan_surface_stroke`], not by [`plan_stroke`], which refuses it.
    Surface,
}

impl Method {
    /// The name used in JSON and on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Method::Cubic => "cubic",
            Method::Linear => "linear",
            Method::Surface => "surface",
        }
    }
}

/// Where the waypoints lie across the stroke.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Lateral {
    /// The paper's `p_way(x, y_i, z_i)`: the across-stroke coordinate is held constant.
    Constant,
    /// On the stroke plane through the optical centre, i.e. on the pixels' own line.
    InPlane,
}

/// Everything that shapes a plan besides the frame and the two pixels.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlanConfig {
    /// Cubic (the paper's) or linear (baseline).
    pub method: Method,
    /// Across-stroke placement of the waypoints.
    pub lateral: Lateral,
    /// Distance between waypoints along the stroke axis `s` (metres; the paper: 1 mm of y).
    pub step_m: f64,
    /// Half-width of the band across the segment whose median depth makes one sample (pixels).
    pub band_px: usize,
    /// Depths accepted as valid (metres).
    pub depth_range: DepthRange,
    /// How far the tool is placed inside the measured surface, along the normal (metres).
    pub press_depth_m: f64,
    /// Robust-fit settings.
    pub fit: FitConfig,
}

impl Default for PlanConfig {
    /// The paper's settings: cubic, 1 mm steps, the centre line only, no press.
    ///
    /// ```
    /// use backstroke_core::stroke::{Method, PlanConfig};
    /// let cfg = PlanConfig::default();
    /// assert_eq!(cfg.method, Method::Cubic);
    /// assert_eq!(cfg.step_m, 0.001);
    /// ```
    fn default() -> Self {
        Self {
            method: Method::Cubic,
            lateral: Lateral::Constant,
            step_m: 0.001,
            band_px: 0,
            depth_range: DepthRange::default(),
            press_depth_m: 0.0,
            fit: FitConfig::default(),
        }
    }
}

/// Shortest step accepted (metres): below this the waypoint count explodes.
pub const MIN_STEP_M: f64 = 1e-5;

/// The waypoint step (metres, in [`MIN_STEP_M`], 0.1]) and the press depth (metres, in
/// [0, 0.05]) every planner takes.
pub(crate) fn check_step_and_press(step_m: f64, press_depth_m: f64) -> Result<()> {
    if !(step_m.is_finite() && (MIN_STEP_M..=0.1).contains(&step_m)) {
        return Err(Error::InvalidParameter {
            name: "step_m",
            value: step_m,
            reason: "must lie in [1e-5, 0.1] m",
        });
    }
    non_negative("press_depth_m", press_depth_m)?;
    if press_depth_m > 0.05 {
        return Err(Error::InvalidParameter {
            name: "press_depth_m",
            value: press_depth_m,
            reason: "must not exceed 0.05 m",
        });
    }
    Ok(())
}

impl PlanConfig {
    /// Checks every field.
    pub fn validated(self) -> Result<Self> {
        check_step_and_press(self.step_m, self.press_depth_m)?;
        if self.band_px > 50 {
            return Err(Error::InvalidParameter {
                name: "band_px",
                value: self.band_px as f64,
                reason: "must be at most 50 pixels",
            });
        }
        self.depth_range.validated()?;
        self.fit.validated()?;
        Ok(self)
    }
}

/// The axes a stroke is planned in (camera frame): see the module docs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StrokeFrame {
    /// Along the stroke (unit, in the camera x–y plane).
    pub s_axis: Vector3<f64>,
    /// Across the stroke (unit, in the camera x–y plane).
    pub w_axis: Vector3<f64>,
    /// The constant `w` of every waypoint (metres), for [`Lateral::Constant`].
    pub w_m: f64,
    /// `w = κ·z` on the stroke plane, for [`Lateral::InPlane`].
    pub kappa: f64,
    /// Which of the two is used.
    pub lateral: Lateral,
}

impl StrokeFrame {
    /// The stroke axes of an image segment.
    pub fn of_segment(segment: &Segment, intrinsics: &Intrinsics) -> Self {
        let du = (segment.end_px[0] - segment.start_px[0]) / intrinsics.fx;
        let dv = (segment.end_px[1] - segment.start_px[1]) / intrinsics.fy;
        let n = du.hypot(dv);
        let (su, sv) = (du / n, dv / n);
        let w_axis = Vector3::new(sv, -su, 0.0);
        // The start ray's w per unit depth is the same for every ray on the line.
        let r = intrinsics.deproject(segment.start_px[0], segment.start_px[1], 1.0);
        Self {
            s_axis: Vector3::new(su, sv, 0.0),
            w_axis,
            w_m: 0.0,
            kappa: r[0] * w_axis.x + r[1] * w_axis.y,
            lateral: Lateral::Constant,
        }
    }

    /// The camera-frame point at stroke coordinates `(s, z)` (metres).
    #[inline]
    pub fn point(&self, s_m: f64, z_m: f64) -> Vector3<f64> {
        let w = match self.lateral {
            Lateral::Constant => self.w_m,
            Lateral::InPlane => self.kappa * z_m,
        };
        self.w_axis * w + self.s_axis * s_m + Vector3::z() * z_m
    }

    /// Unit tangent of the path where `dz/ds = slope`.
    #[inline]
    pub fn tangent(&self, slope: f64) -> Vector3<f64> {
        let dw = match self.lateral {
            Lateral::Constant => 0.0,
            Lateral::InPlane => self.kappa * slope,
        };
        (self.s_axis + self.w_axis * dw + Vector3::z() * slope).normalize()
    }
}

/// A planned stroke in the camera frame.
#[derive(Debug, Clone, PartialEq)]
pub struct StrokePlan {
    /// Which method made the path.
    pub method: Method,
    /// The robust fit of the profile (used by both methods to locate the back).
    pub fit: CubicFit,
    /// Axes of the stroke.
    pub frame: StrokeFrame,
    /// Samples taken on the segment, and how many had valid depth.
    pub samples: usize,
    /// Valid samples (after holes were dropped).
    pub n_points: usize,
    /// The profile samples `(s, z)` the fit saw (metres).
    pub profile_sz_m: Vec<[f64; 2]>,
    /// Stroke coordinate of each waypoint (metres).
    pub s_m: Vec<f64>,
    /// Surface waypoints in the camera frame (metres).
    pub waypoints_camera: Vec<Vector3<f64>>,
    /// Tilt of the path per waypoint (rad): paper eq. 1, `atan(Δz/Δs)`; the first waypoint
    /// takes the fitted slope.
    pub tilt_rad: Vec<f64>,
    /// Outward unit normals of the path, camera frame (pointing towards the camera side).
    pub normals_camera: Vec<Vector3<f64>>,
    /// Tool poses in the camera frame.
    pub poses_camera: Vec<IsometryMatrix3<f64>>,
}

impl StrokePlan {
    /// Tool poses in another frame: `T_to_camera * pose`.
    pub fn transformed(&self, t_to_camera: &Isometry3<f64>) -> Vec<IsometryMatrix3<f64>> {
        let t = IsometryMatrix3::from_parts(
            t_to_camera.translation,
            t_to_camera.rotation.to_rotation_matrix(),
        );
        self.poses_camera.iter().map(|p| t * p).collect()
    }
}

/// Plans a stroke from `segment.start_px` to `segment.end_px` on a depth frame.
///
/// `keep` may veto single depth pixels by their camera-frame point (the self-filter).
pub fn plan_stroke(
    depth: &DepthView<'_>,
    intrinsics: &Intrinsics,
    segment: Segment,
    config: &PlanConfig,
    keep: Option<PointFilter<'_>>,
) -> Result<StrokePlan> {
    let config = config.validated()?;
    depth.validate()?;
    surface_not_here(config.method)?;
    let profile = extract_profile(
        depth,
        intrinsics,
        segment,
        config.band_px,
        config.depth_range,
        keep,
    )?;
    if profile.points_camera.len() < config.fit.min_points {
        let n = profile.samples.max(2);
        let [du, dv] = segment.delta();
        let line: Vec<[f64; 2]> = (0..n)
            .map(|i| {
                let t = i as f64 / (n - 1) as f64;
                [segment.start_px[0] + t * du, segment.start_px[1] + t * dv]
            })
            .collect();
        if let Some(e) = crate::camera::out_of_range(depth, &line, &config.depth_range) {
            return Err(e);
        }
    }
    plan_from_profile(&profile, intrinsics, segment, &config)
}

/// The rest of [`plan_stroke`] once the profile exists.
pub fn plan_from_profile(
    profile: &Profile,
    intrinsics: &Intrinsics,
    segment: Segment,
    config: &PlanConfig,
) -> Result<StrokePlan> {
    surface_not_here(config.method)?;
    let n_points = profile.points_camera.len();
    if n_points < config.fit.min_points {
        return Err(Error::TooFewPoints {
            valid: n_points,
            total: profile.samples,
            required: config.fit.min_points,
        });
    }
    let mut frame = StrokeFrame::of_segment(&segment, intrinsics);
    let s: Vec<f64> = profile
        .points_camera
        .iter()
        .map(|p| p.dot(&frame.s_axis))
        .collect();
    let z: Vec<f64> = profile.points_camera.iter().map(|p| p.z).collect();
    let fit = fit_cubic(&s, &z, &config.fit)?;

    let mut w: Vec<f64> = profile
        .points_camera
        .iter()
        .zip(&fit.weights)
        .filter(|(_, &wt)| wt > 0.0)
        .map(|(p, _)| p.dot(&frame.w_axis))
        .collect();
    frame.w_m = median(&mut w).expect("the fit has inliers");
    frame.lateral = config.lateral;

    let z_guess = fit.eval(0.5 * (fit.s_range_m[0] + fit.s_range_m[1]));
    let s_start = ray_meets_curve(&fit, &frame, intrinsics, segment.start_px, z_guess, "start")?;
    let s_end = ray_meets_curve(&fit, &frame, intrinsics, segment.end_px, z_guess, "end")?;
    let max_gap = config.fit.max_extrapolation_m;
    for (which, beyond) in [
        ("start", fit.s_range_m[0] - s_start),
        ("end", s_end - fit.s_range_m[1]),
    ] {
        if beyond > max_gap {
            return Err(Error::Extrapolation {
                which,
                beyond_m: beyond,
                max_gap_m: max_gap,
            });
        }
    }
    let length = s_end - s_start;
    if length < config.step_m {
        return Err(Error::DegenerateFit {
            reason: format!(
                "the stroke spans {length:.4} m along its axis, less than one step ({:.4} m); \
                 is the back seen edge-on?",
                config.step_m
            ),
        });
    }
    if length / config.step_m > MAX_WAYPOINTS as f64 {
        return Err(Error::InvalidParameter {
            name: "step_m",
            value: config.step_m,
            reason: "would give this stroke more than 100000 waypoints; use a larger step",
        });
    }
    let s_m = stations(s_start, s_end, config.step_m);
    let (z_m, slope): (Vec<f64>, Vec<f64>) = match config.method {
        Method::Cubic => s_m.iter().map(|&si| (fit.eval(si), fit.slope(si))).unzip(),
        Method::Surface => unreachable!("refused above"),
        Method::Linear => {
            let (z0, z1) = (fit.eval(s_start), fit.eval(s_end));
            let k = (z1 - z0) / length;
            s_m.iter().map(|&si| (z0 + k * (si - s_start), k)).unzip()
        }
    };
    let mut tilt_rad = Vec::with_capacity(s_m.len());
    tilt_rad.push(slope[0].atan());
    for i in 1..s_m.len() {
        tilt_rad.push(((z_m[i] - z_m[i - 1]) / (s_m[i] - s_m[i - 1])).atan());
    }
    let (waypoints_camera, normals_camera, poses_camera) =
        poses_along(&frame, &s_m, &z_m, &slope, config.press_depth_m);
    Ok(StrokePlan {
        method: config.method,
        profile_sz_m: s.iter().zip(&z).map(|(&a, &b)| [a, b]).collect(),
        fit,
        frame,
        samples: profile.samples,
        n_points,
        s_m,
        waypoints_camera,
        tilt_rad,
        normals_camera,
        poses_camera,
    })
}

/// The profile planner makes cubic and linear strokes only.
fn surface_not_here(method: Method) -> Result<()> {
    if method == Method::Surface {
        return Err(Error::InvalidParameter {
            name: "method",
            value: f64::NAN,
            reason: "surface strokes are planned by surface_stroke::plan_surface_stroke",
        });
    }
    Ok(())
}

/// Surface waypoints, outward unit normals and tool poses of a path, camera frame.
pub type PathPoses = (
    Vec<Vector3<f64>>,
    Vec<Vector3<f64>>,
    Vec<IsometryMatrix3<f64>>,
);

/// Surface waypoints, outward normals and tool poses (camera frame) of the path with depth
/// `z_m[i]` and slope `slope[i]` (dz/ds) at stroke coordinate `s_m[i]`, pressed `press_m`.
pub fn poses_along(
    frame: &StrokeFrame,
    s_m: &[f64],
    z_m: &[f64],
    slope: &[f64],
    press_m: f64,
) -> PathPoses {
    let n = s_m.len();
    let (mut points, mut normals, mut poses) = (
        Vec::with_capacity(n),
        Vec::with_capacity(n),
        Vec::with_capacity(n),
    );
    for ((&si, &zi), &k) in s_m.iter().zip(z_m).zip(slope) {
        let p = frame.point(si, zi);
        let tangent = frame.tangent(k);
        // ⟂ to the tangent and to w: the paper's normal, and the same in the stroke plane.
        let outward = (frame.s_axis * k - Vector3::z()).normalize();
        poses.push(tool_pose(&p, &tangent, &outward, press_m));
        normals.push(outward);
        points.push(p);
    }
    (points, normals, poses)
}

/// Tool pose at surface point `p`: z inwards (−`outward`), y along `tangent`, origin pressed
/// `press_m` into the surface.
pub fn tool_pose(
    p: &Vector3<f64>,
    tangent: &Vector3<f64>,
    outward: &Vector3<f64>,
    press_m: f64,
) -> IsometryMatrix3<f64> {
    let z = -outward;
    let y = *tangent;
    let x = y.cross(&z);
    let r = Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[x, y, z]));
    IsometryMatrix3::from_parts(Translation3::from(p + z * press_m), r)
}

/// Most waypoints a stroke may have: what a caller can make the planner allocate is bounded.
pub const MAX_WAYPOINTS: usize = 100_000;

/// `s_start, s_start + step, …` up to `s_end`, with `s_end` itself appended when the last
/// regular station falls short of it.
fn stations(s_start: f64, s_end: f64, step: f64) -> Vec<f64> {
    let length = s_end - s_start;
    let n = (length / step + 1e-9).floor() as usize;
    let mut s: Vec<f64> = (0..=n).map(|i| s_start + i as f64 * step).collect();
    if length - n as f64 * step > 1e-9 {
        s.push(s_end);
    }
    s
}

/// The stroke coordinate `s` at which the ray through `pixel` meets the fitted curve, found
/// by Newton's method on `t ↦ f(t·a) − t` where the ray is `t·r` and `a = r·s_axis`.
fn ray_meets_curve(
    fit: &CubicFit,
    frame: &StrokeFrame,
    intrinsics: &Intrinsics,
    pixel: [f64; 2],
    z_guess: f64,
    which: &'static str,
) -> Result<f64> {
    let r = intrinsics.deproject(pixel[0], pixel[1], 1.0);
    let a = r[0] * frame.s_axis.x + r[1] * frame.s_axis.y;
    let mut t = z_guess;
    for _ in 0..60 {
        let g = fit.eval(t * a) - t;
        let dg = fit.slope(t * a) * a - 1.0;
        if dg.abs() < 1e-9 {
            break;
        }
        let next = t - g / dg;
        if !next.is_finite() {
            break;
        }
        if (next - t).abs() < 1e-13 {
            return Ok(next * a);
        }
        t = next;
    }
    if (fit.eval(t * a) - t).abs() < 1e-9 && t > 0.0 {
        return Ok(t * a);
    }
    Err(Error::DegenerateFit {
        reason: format!(
            "the {which} pixel's viewing ray does not meet the fitted curve near the measured back"
        ),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use ndarray::Array2;

    /// A cylinder-like back: z depends on the camera y only.
    fn render(intr: &Intrinsics, z_of_y: impl Fn(f64) -> f64) -> Array2<f32> {
        let mut d = Array2::<f32>::zeros((intr.height, intr.width));
        for v in 0..intr.height {
            // Solve z = f(y), y = ry·z by fixed-point iteration (f is flat enough).
            let ry = (v as f64 - intr.ppy) / intr.fy;
            let mut z = 0.6;
            for _ in 0..100 {
                z = z_of_y(ry * z);
            }
            for u in 0..intr.width {
                d[(v, u)] = z as f32;
            }
        }
        d
    }

    fn intr() -> Intrinsics {
        Intrinsics::new(160, 120, 100.0, 100.0, 79.5, 59.5).unwrap()
    }

    #[test]
    fn waypoint_count_is_capped() {
        // A 2 m stroke at the smallest step would be 200,000 waypoints: refused, not allocated.
        let k = intr();
        let d = render(&k, |_| 2.0);
        let seg = Segment {
            start_px: [80.0, 10.0],
            end_px: [80.0, 110.0],
        };
        let cfg = |step_m| PlanConfig {
            step_m,
            ..PlanConfig::default()
        };
        let view = DepthView::Metres(d.view());
        let e = plan_stroke(&view, &k, seg, &cfg(MIN_STEP_M), None).unwrap_err();
        assert!(e.to_string().contains("more than 100000 waypoints"), "{e}");
        assert!(plan_stroke(&view, &k, seg, &cfg(0.001), None).is_ok());
    }

    #[test]
    fn cubic_back_is_followed_with_exact_tilt() {
        let k = intr();
        let f = |y: f64| 0.6 + 0.3 * y * y - 0.5 * y * y * y;
        let d = render(&k, f);
        let seg = Segment {
            start_px: [80.0, 10.0],
            end_px: [80.0, 110.0],
        };
        let plan = plan_stroke(
            &DepthView::Metres(d.view()),
            &k,
            seg,
            &PlanConfig::default(),
            None,
        )
        .unwrap();
        for (p, n) in plan.waypoints_camera.iter().zip(&plan.normals_camera) {
            assert!((p.z - f(p.y)).abs() < 2e-6, "waypoint off the surface");
            let slope = 0.6 * p.y - 1.5 * p.y * p.y;
            let want = Vector3::new(0.0, slope, -1.0).normalize();
            assert!(n.angle(&want) < 1e-4);
        }
        // Steps of 1 mm along y (the last may be shorter).
        for w in plan.s_m.windows(2) {
            assert!(w[1] - w[0] <= 0.001 + 1e-12);
        }
        let pose = plan.poses_camera[10];
        let rot = pose.rotation;
        assert!((rot.matrix().column(2) + plan.normals_camera[10]).norm() < 1e-12);
        assert!(rot.matrix().determinant() > 0.999);
    }

    #[test]
    fn linear_has_one_orientation_and_shares_the_ends() {
        let k = intr();
        let d = render(&k, |y| 0.6 + 0.4 * y * y);
        let seg = Segment {
            start_px: [80.0, 10.0],
            end_px: [80.0, 110.0],
        };
        let view = DepthView::Metres(d.view());
        let cubic = plan_stroke(&view, &k, seg, &PlanConfig::default(), None).unwrap();
        let cfg = PlanConfig {
            method: Method::Linear,
            ..PlanConfig::default()
        };
        let linear = plan_stroke(&view, &k, seg, &cfg, None).unwrap();
        assert_eq!(cubic.s_m, linear.s_m);
        let first = linear.normals_camera[0];
        assert!(linear
            .normals_camera
            .iter()
            .all(|n| (n - first).norm() < 1e-12));
        let (a, b) = (cubic.waypoints_camera[0], linear.waypoints_camera[0]);
        assert!((a - b).norm() < 1e-12);
    }

    #[test]
    fn press_depth_moves_the_tool_inwards() {
        let k = intr();
        let d = render(&k, |_| 0.6);
        let seg = Segment {
            start_px: [80.0, 10.0],
            end_px: [80.0, 110.0],
        };
        let cfg = PlanConfig {
            press_depth_m: 0.004,
            ..PlanConfig::default()
        };
        let plan = plan_stroke(&DepthView::Metres(d.view()), &k, seg, &cfg, None).unwrap();
        let gap = plan.poses_camera[5].translation.vector - plan.waypoints_camera[5];
        assert!((gap - Vector3::new(0.0, 0.0, 0.004)).norm() < 1e-9);
    }

    #[test]
    fn missing_end_data_is_an_extrapolation_error() {
        let k = intr();
        let mut d = render(&k, |_| 0.6);
        for v in 80..120 {
            for u in 0..160 {
                d[(v, u)] = 0.0;
            }
        }
        let seg = Segment {
            start_px: [80.0, 10.0],
            end_px: [80.0, 110.0],
        };
        let err = plan_stroke(
            &DepthView::Metres(d.view()),
            &k,
            seg,
            &PlanConfig::default(),
            None,
        )
        .unwrap_err();
        assert!(
            matches!(err, Error::Extrapolation { which: "end", .. }),
            "{err}"
        );
    }

    #[test]
    fn stations_cover_the_ends() {
        let s = stations(0.0, 0.0105, 0.001);
        assert_eq!(s.len(), 12);
        assert_eq!(*s.last().unwrap(), 0.0105);
        assert_eq!(stations(0.0, 0.01, 0.001).len(), 11);
    }
}
