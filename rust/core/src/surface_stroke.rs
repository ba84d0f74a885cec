//! The stroke on the back's surface ([`crate::stroke::Method::Surface`], the default): the
//! image path through the start, via and end pixels is cast onto the fitted
//! [`Surface`], waypoints are placed every `step_m` of arc length along that 3D curve, and
//! each tool pose takes the surface's normal averaged over the pad (`pad_radius_m`).
//!
//! Tool pose per waypoint (camera frame): z = the inward pad normal, y = the path tangent
//! projected into the tangent plane, x = y × z; origin at the surface point moved
//! `press_depth_m` inwards. For comparison with the paper, `tilt_rad` is its eq. 1 in the
//! stroke frame of the start → end direction (`atan(Δz/Δs)`, sagittal), and `roll_rad` the
//! lateral tilt: the rotation of the outward normal about the path tangent,
//! `atan2(n·b, −n·ẑ)` with `b = unit(t × ẑ)` (0 for a normal in the plane of the tangent and
//! the optical axis, as the cubic's always is).

use nalgebra::{IsometryMatrix3, Vector3};

use crate::camera::{DepthView, Intrinsics};
use crate::error::{Error, Result};
use crate::profile::{PointFilter, Segment};
use crate::stroke::{check_step_and_press, tool_pose, StrokeFrame};
use crate::surface::fold::check_pixel_bend;
pub use crate::surface::fold::{check_bend, BEND_WINDOW_M};
use crate::surface::{Caster, DiscRule, Surface, SurfaceConfig};

/// Everything that shapes a surface plan.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SurfacePlanConfig {
    /// The surface fit.
    pub surface: SurfaceConfig,
    /// Waypoint spacing along the path on the surface (metres of arc length).
    pub step_m: f64,
    /// Radius of the disc over which the tool's normal is averaged (metres; the pad's). The
    /// back must go on at least this far past each end of the path (it raises
    /// [`SurfaceConfig::end_margin_m`] for the fit); with the edge checks on it may not exceed
    /// the fit's `margin_m`, over which that is judged.
    pub pad_radius_m: f64,
    /// How far the tool is placed inside the surface along the inward normal (metres).
    pub press_depth_m: f64,
    /// The tightest bend of the back along the path the pad is asked to follow (metres): a
    /// path whose tool normal, or the normal of the depth pixels around it
    /// ([`crate::surface::fold`]), turns by more than `BEND_WINDOW_M / min_bend_radius_m`
    /// radians within [`BEND_WINDOW_M`] of arc length is refused ([`Error::TightBend`]), and
    /// so is one beside which the skin's planes lie too far off the tool's normal
    /// ([`Error::CreaseBeside`], a fold parallel to the path); 0 accepts any bend and turns
    /// both checks off.
    pub min_bend_radius_m: f64,
}

impl Default for SurfacePlanConfig {
    /// 1 mm steps, the normal averaged over a 5 mm radius (see the README: averaging over the
    /// whole 4 cm pad departs from the back's normal under it by 0.8° on real backs), no
    /// press, bends of 3 cm radius and wider (a turn of up to 19° per centimetre of path: the
    /// sharpest on the shipped and drawn ANNY backs is about 9°, a skin fold's 27° and more;
    /// README, "Folds").
    ///
    /// ```
    /// let c = backstroke_core::surface_stroke::SurfacePlanConfig::default();
    /// assert_eq!((c.step_m, c.pad_radius_m, c.min_bend_radius_m), (0.001, 0.005, 0.03));
    /// ```
    fn default() -> Self {
        Self {
            surface: SurfaceConfig::default(),
            step_m: 0.001,
            pad_radius_m: 0.005,
            press_depth_m: 0.0,
            min_bend_radius_m: 0.03,
        }
    }
}

impl SurfacePlanConfig {
    /// Checks every field.
    pub fn validated(self) -> Result<Self> {
        check_step_and_press(self.step_m, self.press_depth_m)?;
        if !(self.pad_radius_m.is_finite() && (0.0..=0.1).contains(&self.pad_radius_m)) {
            return Err(Error::InvalidParameter {
                name: "pad_radius_m",
                value: self.pad_radius_m,
                reason: "must lie in [0, 0.1] m",
            });
        }
        if !(self.min_bend_radius_m.is_finite() && (0.0..=1.0).contains(&self.min_bend_radius_m)) {
            return Err(Error::InvalidParameter {
                name: "min_bend_radius_m",
                value: self.min_bend_radius_m,
                reason: "must lie in [0, 1] m (0 accepts any bend)",
            });
        }
        self.surface.validated()?;
        // The back past each end is judged over the lattice's margin: a pad wider than it
        // would be judged over less than its radius.
        let judged = self.surface.edge_margin_m > 0.0 && self.surface.margin_m > 0.0;
        if judged && self.pad_radius_m > self.surface.margin_m {
            return Err(Error::InvalidParameter {
                name: "pad_radius_m",
                value: self.pad_radius_m,
                reason: "must not exceed margin_m while the edge checks are on (the back past \
                         each end is judged over the margin, for the pad's radius): raise \
                         margin_m, or turn the edge checks off",
            });
        }
        Ok(self)
    }
}

/// A stroke planned on the surface, camera frame.
#[derive(Debug, Clone, PartialEq)]
pub struct SurfacePlan {
    /// The fitted back.
    pub surface: Surface,
    /// The start → end stroke frame (for `s_m` and the eq. 1 tilt).
    pub frame: StrokeFrame,
    /// Arc length along the path on the surface at each waypoint (metres).
    pub arc_m: Vec<f64>,
    /// Stroke coordinate `s` (start → end image direction) of each waypoint (metres).
    pub s_m: Vec<f64>,
    /// Surface waypoints (metres).
    pub waypoints_camera: Vec<Vector3<f64>>,
    /// Outward unit normals at the pad's scale.
    pub normals_camera: Vec<Vector3<f64>>,
    /// Paper eq. 1 along `s` (rad).
    pub tilt_rad: Vec<f64>,
    /// Lateral tilt about the path tangent (rad).
    pub roll_rad: Vec<f64>,
    /// Tool poses.
    pub poses_camera: Vec<IsometryMatrix3<f64>>,
    /// Least-squares cubic `z(s)` through the waypoints (a, b, c, d): a summary for plots.
    pub coefficients: [f64; 4],
}

/// Fewest dense casts per pixel of path when measuring arc length; more where a pixel
/// spans more than a step on the back.
const CASTS_PER_PX: f64 = 1.0;

/// Plans a stroke along the surface through `pixels` (start, vias…, end).
pub fn plan_surface_stroke(
    depth: &DepthView<'_>,
    intrinsics: &Intrinsics,
    pixels: &[[f64; 2]],
    config: &SurfacePlanConfig,
    keep: Option<PointFilter<'_>>,
) -> Result<SurfacePlan> {
    let mut config = config.validated()?;
    // The disc the tool's normal is averaged over must rest on the back past each end.
    config.surface.end_margin_m = config.surface.end_margin_m.max(config.pad_radius_m);
    depth.validate()?;
    let surface = Surface::fit(depth, intrinsics, pixels, &config.surface, keep)?;
    let plan = plan_on_surface(surface, intrinsics, pixels, &config)?;
    // The fit's own normals passed the fold check; the pixels' must too (a noisy frame's stiff
    // fit can smooth a fold under the limit: `surface/fold.rs`).
    check_pixel_bend(
        depth,
        intrinsics,
        &config.surface.depth_range,
        keep,
        &plan.arc_m,
        &plan.waypoints_camera,
        &plan.normals_camera,
        config.min_bend_radius_m,
    )?;
    Ok(plan)
}

/// The rest of [`plan_surface_stroke`] once the surface exists.
///
/// Compiled twice: where the CPU has AVX2 that build runs (the same arithmetic in the same
/// order, no fused multiply-adds: the same numbers).
pub fn plan_on_surface(
    surface: Surface,
    intrinsics: &Intrinsics,
    pixels: &[[f64; 2]],
    config: &SurfacePlanConfig,
) -> Result<SurfacePlan> {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU supports AVX2 (checked just above).
        return unsafe { plan_on_surface_avx2(surface, intrinsics, pixels, config) };
    }
    plan_on_surface_impl(surface, intrinsics, pixels, config)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn plan_on_surface_avx2(
    surface: Surface,
    intrinsics: &Intrinsics,
    pixels: &[[f64; 2]],
    config: &SurfacePlanConfig,
) -> Result<SurfacePlan> {
    plan_on_surface_impl(surface, intrinsics, pixels, config)
}

#[inline(always)]
fn plan_on_surface_impl(
    surface: Surface,
    intrinsics: &Intrinsics,
    pixels: &[[f64; 2]],
    config: &SurfacePlanConfig,
) -> Result<SurfacePlan> {
    let [l0, l1] = surface.path_px;
    let curve = &surface.curve;
    // Dense casts: arc length (metres) as a function of image arc length (pixels).
    let per_px = CASTS_PER_PX.max(1.0 / (config.step_m * surface.px_per_m));
    let m = (((l1 - l0) * per_px).ceil() as usize).max(2);
    let mut lpx = Vec::with_capacity(m + 1);
    let mut arc = Vec::with_capacity(m + 1);
    let mut prev: Option<Vector3<f64>> = None;
    let mut acc = 0.0;
    let caster = Caster::new(&surface);
    let mut depths: Vec<f64> = Vec::with_capacity(m + 1);
    let mut cursor = 0;
    for k in 0..=m {
        let l = l0 + (l1 - l0) * k as f64 / m as f64;
        let (px, _) = curve.at_from(l, &mut cursor);
        // Newton starts from the depth the last two casts extrapolate to (the last one's
        // for the second).
        let depth = match depths[..] {
            [.., t2, t1] => Some(2.0 * t1 - t2),
            [t1] => Some(t1),
            [] => None,
        };
        let Some((a, b, t)) = caster.cast(intrinsics, px, depth) else {
            return Err(Error::OffSurface {
                arc_m: acc,
                u: px[0],
                v: px[1],
            });
        };
        let p = surface.point(a, b);
        if let Some(q) = prev {
            acc += (p - q).norm();
        }
        prev = Some(p);
        depths.push(t);
        lpx.push(l);
        arc.push(acc);
    }
    let length = acc;
    if length < config.step_m {
        return Err(Error::DegenerateFit {
            reason: format!(
                "the path spans {length:.4} m on the back, less than one step ({:.4} m)",
                config.step_m
            ),
        });
    }
    let n = (length / config.step_m + 1e-9).floor() as usize;
    let mut arc_m: Vec<f64> = (0..=n).map(|i| i as f64 * config.step_m).collect();
    let rest = length - n as f64 * config.step_m;
    if rest > 1e-9 {
        if rest < 0.5 * config.step_m && n >= 1 {
            // A sliver of a last step (the tool turning within micrometres: a spike in the
            // joints' acceleration) is shared with the step before: two of (step + rest) / 2.
            arc_m[n] = (n - 1) as f64 * config.step_m + 0.5 * (config.step_m + rest);
        }
        arc_m.push(length);
    }
    let mut ab = Vec::with_capacity(arc_m.len());
    let mut k = 0;
    let mut cursor = 0;
    for &s in &arc_m {
        while k + 2 < arc.len() && arc[k + 1] < s {
            k += 1;
        }
        let t = ((s - arc[k]) / (arc[k + 1] - arc[k]).max(1e-15)).clamp(0.0, 1.0);
        let l = lpx[k] + t * (lpx[k + 1] - lpx[k]);
        let (px, _) = curve.at_from(l, &mut cursor);
        let start = depths[k] + t * (depths[k + 1] - depths[k]);
        let Some((a, b, _)) = caster.cast(intrinsics, px, Some(start)) else {
            return Err(Error::OffSurface {
                arc_m: s,
                u: px[0],
                v: px[1],
            });
        };
        ab.push((a, b));
    }
    // One evaluation per waypoint gives its point and the disc's centre normal.
    let rule = DiscRule::new(config.pad_radius_m);
    let (points, normals): (Vec<Vector3<f64>>, Vec<Vector3<f64>>) = ab
        .iter()
        .map(|&(a, b)| surface.point_and_pad_normal(a, b, &rule))
        .unzip();
    check_bend(&arc_m, &normals, config.min_bend_radius_m)?;
    let segment = Segment {
        start_px: pixels[0],
        end_px: pixels[pixels.len() - 1],
    };
    let frame = StrokeFrame::of_segment(&segment, intrinsics);
    let count = points.len();
    let (poses, roll) = path_tool_poses(&points, &normals, &surface.e1, config.press_depth_m);
    check_turns(&poses, &arc_m, config.step_m)?;
    let s_m: Vec<f64> = points.iter().map(|p| p.dot(&frame.s_axis)).collect();
    let mut tilt = Vec::with_capacity(count);
    let eq1 = |dz: f64, ds: f64| {
        if ds == 0.0 && dz == 0.0 {
            0.0
        } else if ds >= 0.0 {
            dz.atan2(ds)
        } else {
            (-dz).atan2(-ds)
        }
    };
    tilt.push(eq1(points[1].z - points[0].z, s_m[1] - s_m[0]));
    for i in 1..count {
        tilt.push(eq1(points[i].z - points[i - 1].z, s_m[i] - s_m[i - 1]));
    }
    let coefficients = cubic_through(&s_m, &points);
    Ok(SurfacePlan {
        surface,
        frame,
        arc_m,
        s_m,
        waypoints_camera: points,
        normals_camera: normals,
        tilt_rad: tilt,
        roll_rad: roll,
        poses_camera: poses,
        coefficients,
    })
}

/// Tightest radius (m) the path may turn with on the back. The pad is 4 cm across: on a
/// turn tighter than its radius its rim would run backwards, and the tool spins about its
/// axis on the skin (a via that doubles back swings it half a turn within a millimetre). A
/// 90° corner through one via pixel rounds to some 2 cm; an S along the shoulder blades is
/// wider still.
pub const MIN_TURN_RADIUS_M: f64 = 0.01;

/// Refuses poses whose y axis (the path's tangent) turns about the tool's axis faster along
/// the arc length `arc_m` than a turn of [`MIN_TURN_RADIUS_M`]; a last station closer than
/// half a step to the one before (its tangent comes from a chord that short) is not judged.
/// Only the turn about the tool's z (the normal) counts: that is the spin on the skin. The
/// tangent's pitch over a bend of the back is the fold check's (`min_bend_radius_m`).
fn check_turns(poses: &[IsometryMatrix3<f64>], arc_m: &[f64], step_m: f64) -> Result<()> {
    for i in 1..poses.len().min(arc_m.len()) {
        let ds = arc_m[i] - arc_m[i - 1];
        if ds < 0.5 * step_m {
            continue;
        }
        // The new y axis in the previous pose's frame: a turn θ about z is (−sin θ, cos θ, ·).
        let y = poses[i - 1].rotation.matrix().transpose()
            * poses[i].rotation.matrix().column(1).into_owned();
        let angle = (-y.x).atan2(y.y).abs();
        if angle.is_nan() || angle * MIN_TURN_RADIUS_M > ds {
            return Err(Error::SharpTurn {
                arc_m: arc_m[i - 1],
                radius_m: ds / angle.max(1e-12),
                angle_deg: angle.to_degrees(),
                step_m: ds,
                min_radius_m: MIN_TURN_RADIUS_M,
            });
        }
    }
    Ok(())
}

/// Tool poses (camera frame) and lateral tilts (rad) of waypoints `points` with outward unit
/// normals `normals` (see the module doc): y = the chord through the neighbouring waypoints
/// projected into the tangent plane (`fallback` projected where that chord vanishes), z = the
/// inward normal, origin pressed `press_m` inwards. Shared by the planner and the replanner
/// (which displaces a reference plan's waypoints and normals per frame).
pub fn path_tool_poses(
    points: &[Vector3<f64>],
    normals: &[Vector3<f64>],
    fallback: &Vector3<f64>,
    press_m: f64,
) -> (Vec<IsometryMatrix3<f64>>, Vec<f64>) {
    let count = points.len().min(normals.len());
    let mut poses = Vec::with_capacity(count);
    let mut roll = Vec::with_capacity(count);
    for i in 0..count {
        let nrm = normals[i];
        let (lo, hi) = (i.saturating_sub(1), (i + 1).min(count - 1));
        let chord = points[hi] - points[lo];
        let mut t = chord - nrm * chord.dot(&nrm);
        if t.norm().is_nan() || t.norm() <= 1e-12 {
            t = fallback - nrm * fallback.dot(&nrm);
        }
        let t = t.normalize();
        let side = t.cross(&Vector3::z());
        roll.push(if side.norm() > 1e-9 {
            let side = side.normalize();
            nrm.dot(&side).atan2(-nrm.z)
        } else {
            0.0
        });
        poses.push(tool_pose(&points[i], &t, &nrm, press_m));
    }
    (poses, roll)
}

/// Plain least-squares cubic `z(s)` through the waypoints (zeros if `s` barely varies).
fn cubic_through(s: &[f64], p: &[Vector3<f64>]) -> [f64; 4] {
    let (lo, hi) = s
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| {
            (a.min(x), b.max(x))
        });
    let half = 0.5 * (hi - lo);
    if half.is_nan() || half <= 1e-6 || s.len() < 4 {
        return [
            0.0,
            0.0,
            0.0,
            p.iter().map(|q| q.z).sum::<f64>() / p.len() as f64,
        ];
    }
    let mid = 0.5 * (hi + lo);
    let mut ata = nalgebra::Matrix4::<f64>::zeros();
    let mut atb = nalgebra::Vector4::<f64>::zeros();
    for (&si, q) in s.iter().zip(p) {
        let x = (si - mid) / half;
        let row = nalgebra::Vector4::new(1.0, x, x * x, x * x * x);
        ata += row * row.transpose();
        atb += row * q.z;
    }
    let Some(c) = ata.cholesky().map(|ch| ch.solve(&atb)) else {
        return [0.0, 0.0, 0.0, p[0].z];
    };
    // z = Σ c_k ((s - mid)/half)^k → coefficients in s.
    let (m, h) = (mid, half);
    let (c0, c1, c2, c3) = (c[0], c[1] / h, c[2] / (h * h), c[3] / (h * h * h));
    [
        c3,
        c2 - 3.0 * c3 * m,
        c1 - 2.0 * c2 * m + 3.0 * c3 * m * m,
        c0 - c1 * m + c2 * m * m - c3 * m * m * m,
    ]
}

#[cfg(test)]
mod tests {
    use super::*;
    use ndarray::Array2;

    fn intr() -> Intrinsics {
        Intrinsics::new(424, 240, 213.0, 213.0, 211.5, 119.5).unwrap()
    }

    /// A sphere of radius `r` centred on the optical axis at depth `c`: its front cap.
    fn sphere(k: &Intrinsics, r: f64, c: f64) -> Array2<f32> {
        Array2::from_shape_fn((k.height, k.width), |(v, u)| {
            let d = Vector3::new((u as f64 - k.ppx) / k.fx, (v as f64 - k.ppy) / k.fy, 1.0);
            let dn = d.normalize();
            let b = dn.z * c;
            let disc = b * b - (c * c - r * r);
            if disc < 0.0 {
                return 0.0;
            }
            let t = b - disc.sqrt();
            (t * dn.z) as f32
        })
    }

    #[test]
    fn follows_a_sphere_with_its_normals_and_steps() {
        let k = intr();
        let (r, c) = (0.3, 0.9);
        let d = sphere(&k, r, c);
        let view = DepthView::Metres(d.view());
        let cfg = SurfacePlanConfig {
            pad_radius_m: 0.0,
            ..SurfacePlanConfig::default()
        };
        let pixels = [[211.5, 60.0], [240.0, 119.5], [211.5, 180.0]];
        let plan = plan_surface_stroke(&view, &k, &pixels, &cfg, None).unwrap();
        let centre = Vector3::new(0.0, 0.0, c);
        for (p, n) in plan.waypoints_camera.iter().zip(&plan.normals_camera) {
            assert!(((p - centre).norm() - r).abs() < 2e-4, "off the sphere");
            let want = (p - centre).normalize();
            assert!(
                n.angle(&want) < 0.1f64.to_radians(),
                "{}",
                n.angle(&want).to_degrees()
            );
        }
        for w in plan.waypoints_camera.windows(2) {
            // 1 mm steps; the last two share a remainder under half a step (no sliver)
            let step = (w[1] - w[0]).norm();
            assert!((0.0005 - 1e-5..=0.001 + 1e-5).contains(&step), "{step}");
        }
        assert!(
            plan.roll_rad.iter().any(|r| r.abs() > 0.02),
            "a curved path rolls"
        );
        let pose = plan.poses_camera[5];
        assert!((pose.rotation.matrix().column(2) + plan.normals_camera[5]).norm() < 1e-12);
    }

    #[test]
    fn a_focal_length_not_in_pixels_is_refused_before_the_band_is_allocated() {
        // fx = 1e6 px made a band of ±70,000 px: a 400 GB lattice, and the process aborted.
        let k = intr();
        let d = sphere(&k, 0.3, 0.9);
        let huge = Intrinsics::new(424, 240, 1e6, 1e6, 211.5, 119.5).unwrap();
        let view = DepthView::Metres(d.view());
        let pixels = [[211.5, 60.0], [211.5, 180.0]];
        let e = plan_surface_stroke(&view, &huge, &pixels, &SurfacePlanConfig::default(), None)
            .unwrap_err();
        assert!(
            matches!(e, Error::BandBeyondImage { what: "band_m", .. }),
            "{e}"
        );
        assert!(e.to_string().contains("fx/fy"), "{e}");
    }

    #[test]
    fn a_coarse_depth_unit_is_refused() {
        let k = intr();
        let metres = sphere(&k, 0.3, 0.9);
        let pixels = [[211.5, 80.0], [211.5, 160.0]];
        let cfg = SurfacePlanConfig::default();
        for (unit, ok) in [(0.001, true), (0.0025, true), (0.01, false)] {
            let raw = metres.mapv(|z| (z as f64 / unit).round() as u16);
            let view = DepthView::Raw {
                data: raw.view(),
                depth_scale: unit,
            };
            let got = plan_surface_stroke(&view, &k, &pixels, &cfg, None);
            match got {
                Ok(_) => assert!(ok, "{unit} m units planned"),
                Err(e) => {
                    assert!(!ok, "{unit} m units: {e}");
                    assert!(e.to_string().contains("coarser than 2.5 mm"), "{e}");
                }
            }
        }
    }

    #[test]
    fn a_path_off_the_back_is_refused() {
        let k = intr();
        let d = sphere(&k, 0.12, 0.7);
        let view = DepthView::Metres(d.view());
        let pixels = [[211.5, 100.0], [211.5, 235.0]];
        let err = plan_surface_stroke(&view, &k, &pixels, &SurfacePlanConfig::default(), None)
            .unwrap_err();
        assert!(
            matches!(err, Error::Extrapolation { which: "end", .. }),
            "{err}"
        );
    }

    #[test]
    fn the_arm_hiding_the_band_is_named_not_taken_for_the_backs_edge() {
        // A flat back at 0.6 m filling the view; the self-filter vetoes the arm's pixels.
        let k = intr();
        let d = Array2::from_elem((k.height, k.width), 0.6f32);
        let view = DepthView::Metres(d.view());
        let cfg = SurfacePlanConfig::default();
        let u0 = 150.0;
        let path = [[u0, 30.0], [u0, 210.0]];
        let px_per_m = k.fx / 0.6;
        // Beside the path: everything 0.5 cm or more to the right of it (image x).
        let x_edge = (u0 - k.ppx) / k.fx * 0.6 + 0.005;
        let beside = |p: &[f64; 3]| p[0] < x_edge;
        let err = plan_surface_stroke(&view, &k, &path, &cfg, Some(&beside)).unwrap_err();
        match &err {
            Error::ArmInView {
                where_, share_pct, ..
            } => {
                assert!(where_.contains("right"), "{err}");
                assert!(*share_pct > 99.0, "{err}");
            }
            _ => panic!("{err}"),
        }
        assert_eq!(err.kind(), crate::error::ErrorKind::Fit);
        assert!(err.to_string().contains("the arm hides the back"), "{err}");
        // Across the path: rows 100..130 vetoed over the whole band.
        let y0 = (100.0 - k.ppy) / k.fy * 0.6;
        let y1 = (130.0 - k.ppy) / k.fy * 0.6;
        let across = |p: &[f64; 3]| !(p[1] > y0 && p[1] < y1);
        let err = plan_surface_stroke(&view, &k, &path, &cfg, Some(&across)).unwrap_err();
        match &err {
            Error::ArmInView {
                where_, length_m, ..
            } => {
                assert_eq!(where_, "on the path", "{err}");
                assert!((length_m - 30.0 / px_per_m).abs() < 0.01, "{err}");
            }
            _ => panic!("{err}"),
        }
        // The same pixels as holes, no filter: the back's edge and a gap, as before.
        let mut holes = d.clone();
        for ((v, u), z) in holes.indexed_iter_mut() {
            let p = [
                (u as f64 - k.ppx) / k.fx * 0.6,
                (v as f64 - k.ppy) / k.fy * 0.6,
                0.6,
            ];
            if !beside(&p) {
                *z = 0.0;
            }
        }
        let view = DepthView::Metres(holes.view());
        let err = plan_surface_stroke(&view, &k, &path, &cfg, None).unwrap_err();
        assert_near_edge_right(&err);
    }

    fn assert_near_edge_right(err: &Error) {
        assert!(
            matches!(
                err,
                Error::NearEdge {
                    towards: "right",
                    ..
                }
            ),
            "{err}"
        );
    }

    /// A flat back at 0.6 m left of column `edge`, the wall at 1.6 m right of it.
    fn back_and_wall(k: &Intrinsics, edge: usize) -> Array2<f32> {
        Array2::from_shape_fn(
            (k.height, k.width),
            |(_, u)| if u < edge { 0.6 } else { 1.6 },
        )
    }

    #[test]
    fn the_wall_beside_a_flank_neither_widens_the_grid_nor_passes_the_edge_check() {
        let k = intr();
        let edge = 300;
        let d = back_and_wall(&k, edge);
        let view = DepthView::Metres(d.view());
        let px_per_cm = k.fx / 0.6 / 100.0;
        let at = |cm: f64| {
            let u = edge as f64 - cm * px_per_cm;
            [[u, 40.0], [u, 200.0]]
        };
        // 2.5 cm inside the edge: planned, on a grid no wider than the ±4 cm band's own.
        let cfg = SurfacePlanConfig::default();
        plan_surface_stroke(&view, &k, &at(2.5), &cfg, None).unwrap();
        let s = Surface::fit(&view, &k, &at(2.5), &cfg.surface, None).unwrap();
        assert!(s.field.b.len() <= 12, "{} across", s.field.b.len());
        // 0.7 cm inside: the pad would overhang the edge on the image's right.
        let err = plan_surface_stroke(&view, &k, &at(0.7), &cfg, None).unwrap_err();
        assert!(
            matches!(err, Error::NearEdge { towards: "right", at_m, .. } if at_m < 0.01),
            "{err}"
        );
        assert_eq!(err.kind(), crate::error::ErrorKind::Fit);
        // Walked the other way the side is the same; with the check off it plans.
        let back = {
            let [a, b] = at(0.7);
            [b, a]
        };
        let err = plan_surface_stroke(&view, &k, &back, &cfg, None).unwrap_err();
        assert_near_edge_right(&err);
        let off = SurfacePlanConfig {
            surface: SurfaceConfig {
                edge_margin_m: 0.0,
                ..SurfaceConfig::default()
            },
            ..cfg
        };
        plan_surface_stroke(&view, &k, &at(0.7), &off, None).unwrap();
        let s = Surface::fit(&view, &k, &at(0.7), &off.surface, None).unwrap();
        assert!(s.field.b.len() <= 12, "{} across", s.field.b.len());
    }

    #[test]
    fn a_gap_is_refused() {
        let k = intr();
        let mut d = sphere(&k, 0.3, 0.9);
        for v in 100..140 {
            for u in 0..k.width {
                d[(v, u)] = 0.0;
            }
        }
        let view = DepthView::Metres(d.view());
        let pixels = [[211.5, 40.0], [211.5, 200.0]];
        let err = plan_surface_stroke(&view, &k, &pixels, &SurfacePlanConfig::default(), None)
            .unwrap_err();
        assert!(matches!(err, Error::DataGap { .. }), "{err:?}");
    }

    /// A flat back at 0.6 m with a groove across the image rows at `v = v0` (a skin fold seen
    /// from behind): `z = 0.6 + depth·exp(−y²/2w²)`, `w` its half-width.
    fn groove(k: &Intrinsics, v0: f64, depth_m: f64, w_m: f64) -> Array2<f32> {
        let y0 = (v0 - k.ppy) / k.fy;
        Array2::from_shape_fn((k.height, k.width), |(v, _)| {
            let y = (v as f64 - k.ppy) / k.fy;
            let mut z = 0.6;
            for _ in 0..100 {
                let dy = (y - y0) * z;
                z = 0.6 + depth_m * (-dy * dy / (2.0 * w_m * w_m)).exp();
            }
            z as f32
        })
    }

    #[test]
    fn bends_are_measured_over_a_centimetre() {
        // Normals along a circle of radius r: they turn 1 / r radians per metre.
        let arc_of = |r: f64| -> (Vec<f64>, Vec<Vector3<f64>>) {
            let arc: Vec<f64> = (0..=100).map(|i| i as f64 * 0.001).collect();
            let n = arc
                .iter()
                .map(|&s| Vector3::new(0.0, (s / r).sin(), -(s / r).cos()))
                .collect();
            (arc, n)
        };
        let (arc, n) = arc_of(0.05);
        assert!(check_bend(&arc, &n, 0.03).is_ok());
        let (arc, n) = arc_of(0.02);
        match check_bend(&arc, &n, 0.03).unwrap_err() {
            Error::TightBend {
                turn_deg,
                window_mm,
                radius_cm,
                min_radius_cm,
                ..
            } => {
                assert!((window_mm - 10.0).abs() < 1e-6);
                assert!((turn_deg - 0.5f64.to_degrees()).abs() < 1e-6, "{turn_deg}");
                assert!((radius_cm - 2.0).abs() < 1e-6 && min_radius_cm == 3.0);
            }
            e => panic!("{e}"),
        }
        assert!(check_bend(&arc, &n, 0.0).is_ok(), "0 accepts any bend");
        // A path shorter than the window has nothing to measure.
        assert!(check_bend(&arc[..5], &n[..5], 0.03).is_ok());
    }

    #[test]
    fn a_fold_is_refused_and_a_gentle_crease_followed() {
        let k = intr();
        let pixels = [[211.5, 40.0], [211.5, 200.0]];
        let cfg = SurfacePlanConfig::default();
        // A fold 8 mm deep and 4 mm wide (its sides slope at up to 50°), 0.22 m along.
        let d = groove(&k, 119.5, 0.008, 0.004);
        let view = DepthView::Metres(d.view());
        let err = plan_surface_stroke(&view, &k, &pixels, &cfg, None).unwrap_err();
        match &err {
            Error::TightBend { arc_m, .. } => {
                assert!((0.17..0.23).contains(arc_m), "at the fold: {err}")
            }
            e => panic!("{e}"),
        }
        assert!(err.to_string().contains("bends too tightly"), "{err}");
        assert_eq!(err.kind(), crate::ErrorKind::Fit);
        // The same fold with the check off is planned.
        let off = SurfacePlanConfig {
            min_bend_radius_m: 0.0,
            ..cfg
        };
        assert!(plan_surface_stroke(&view, &k, &pixels, &off, None).is_ok());
        // The same depth over 3 cm: an ordinary hollow of a back (slopes up to 9°).
        let d = groove(&k, 119.5, 0.008, 0.03);
        let view = DepthView::Metres(d.view());
        assert!(plan_surface_stroke(&view, &k, &pixels, &cfg, None).is_ok());
        // A bad limit is named.
        let bad = SurfacePlanConfig {
            min_bend_radius_m: f64::NAN,
            ..cfg
        };
        let e = plan_surface_stroke(&view, &k, &pixels, &bad, None).unwrap_err();
        assert!(e.to_string().contains("min_bend_radius_m"), "{e}");
    }

    #[test]
    fn a_via_that_doubles_back_or_a_closed_loop_is_refused() {
        let k = intr();
        let d = sphere(&k, 0.3, 0.9);
        let view = DepthView::Metres(d.view());
        let cfg = SurfacePlanConfig::default();
        let hairpin = [[211.5, 60.0], [211.5, 180.0], [215.0, 180.0], [215.0, 60.0]];
        let err = plan_surface_stroke(&view, &k, &hairpin, &cfg, None).unwrap_err();
        assert!(matches!(err, Error::SharpTurn { .. }), "{err}");
        let corner = [[180.0, 90.0], [211.5, 119.5], [180.0, 150.0]];
        plan_surface_stroke(&view, &k, &corner, &cfg, None).unwrap();
        let loop_ = [[211.5, 60.0], [240.0, 119.5], [211.5, 60.5]];
        let err = plan_surface_stroke(&view, &k, &loop_, &cfg, None).unwrap_err();
        assert!(matches!(err, Error::ClosedPath { .. }), "{err}");
    }

    #[test]
    fn a_surface_too_large_to_solve_is_refused_before_the_solve() {
        let k = intr();
        let d = sphere(&k, 0.3, 0.9);
        let view = DepthView::Metres(d.view());
        let mut cfg = SurfacePlanConfig::default();
        cfg.surface.knot_m = 0.005; // the whole cap (some 0.6 m across) at 5 mm knots
        cfg.surface.band_m = 0.1;
        let pixels = [[150.0, 60.0], [280.0, 119.5], [150.0, 180.0]];
        let err = plan_surface_stroke(&view, &k, &pixels, &cfg, None).unwrap_err();
        assert!(matches!(err, Error::SurfaceTooLarge { .. }), "{err}");
    }

    #[test]
    fn cubic_coefficients_of_a_line() {
        let s = [0.0, 0.1, 0.2, 0.3, 0.4];
        let p: Vec<Vector3<f64>> = s
            .iter()
            .map(|&x| Vector3::new(0.0, x, 0.5 + 0.2 * x))
            .collect();
        let c = cubic_through(&s, &p);
        assert!(c[0].abs() < 1e-9 && c[1].abs() < 1e-9);
        assert!((c[2] - 0.2).abs() < 1e-9 && (c[3] - 0.5).abs() < 1e-9);
    }
}
