//! Bindings of the profile → fit → stroke stages.

use backstroke_core::camera::{DepthRange, DepthView, Intrinsics};
use backstroke_core::fit::{fit_cubic, CubicFit, FitConfig};
use backstroke_core::frames::rigid_from_matrix;
use backstroke_core::profile::{extract_profile, Segment};
use backstroke_core::robust_line::{fit_offset, fit_robust_line};
use backstroke_core::scene::SelfFilter;
use backstroke_core::stroke::{
    plan_stroke, poses_along, Lateral, Method, PlanConfig, StrokeFrame, StrokePlan,
};
use backstroke_core::Error;
use nalgebra::{Isometry3, IsometryMatrix3, Matrix4, Vector3};
use ndarray::{Array1, Array2, Array3, ArrayView2, ArrayView3};
use numpy::{
    IntoPyArray, PyArray, PyArray1, PyArray2, PyArray3, PyReadonlyArray1, PyReadonlyArray2,
    PyReadonlyArray3, PyUntypedArrayMethods,
};
use pyo3::intern;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::camera::{intrinsics, DepthArray, IntrinsicsTuple};
use crate::errors::BindResult;
use crate::scene::{self_filter, FilterArgs};

fn method(name: &str) -> BindResult<Method> {
    match name {
        "cubic" => Ok(Method::Cubic),
        "linear" => Ok(Method::Linear),
        _ => Err(Error::Shape {
            what: "method",
            expected: "one of 'cubic', 'linear' (surface plans: plan_surface_stroke)".into(),
            got: format!("{name:?}"),
        }
        .into()),
    }
}

fn lateral(name: &str) -> BindResult<Lateral> {
    match name {
        "constant" => Ok(Lateral::Constant),
        "in_plane" => Ok(Lateral::InPlane),
        _ => Err(Error::Shape {
            what: "lateral",
            expected: "one of 'constant', 'in_plane'".into(),
            got: format!("{name:?}"),
        }
        .into()),
    }
}

pub fn matrix4(what: &'static str, a: ArrayView2<'_, f64>) -> BindResult<Matrix4<f64>> {
    if a.shape() != [4, 4] {
        return Err(Error::Shape {
            what,
            expected: "(4, 4)".into(),
            got: format!("{:?}", a.shape()),
        }
        .into());
    }
    Ok(Matrix4::from_fn(|r, c| a[(r, c)]))
}

pub fn rows3(v: &[Vector3<f64>]) -> Array2<f64> {
    let flat: Vec<f64> = v.iter().flat_map(|p| [p.x, p.y, p.z]).collect();
    Array2::from_shape_vec((v.len(), 3), flat).expect("3 values a row")
}

pub fn poses_array(poses: &[Isometry3<f64>]) -> Array3<f64> {
    let matrices: Vec<IsometryMatrix3<f64>> = poses
        .iter()
        .map(|p| IsometryMatrix3::from_parts(p.translation, p.rotation.to_rotation_matrix()))
        .collect();
    pose_matrices_array(&matrices)
}

pub fn pose_matrices_array(poses: &[IsometryMatrix3<f64>]) -> Array3<f64> {
    let mut flat: Vec<f64> = Vec::with_capacity(poses.len() * 16);
    for p in poses {
        // nalgebra stores column-major; numpy wants row-major.
        flat.extend_from_slice(p.to_homogeneous().transpose().as_slice());
    }
    Array3::from_shape_vec((poses.len(), 4, 4), flat).expect("16 values a pose")
}

pub fn poses_from_array(
    what: &'static str,
    a: ArrayView3<'_, f64>,
) -> BindResult<Vec<Isometry3<f64>>> {
    if a.shape()[1..] != [4, 4] {
        return Err(Error::Shape {
            what,
            expected: "(N, 4, 4)".into(),
            got: format!("{:?}", a.shape()),
        }
        .into());
    }
    let mut out = Vec::with_capacity(a.shape()[0]);
    for pose in a.outer_iter() {
        out.push(rigid_from_matrix(what, &matrix4(what, pose)?)?);
    }
    Ok(out)
}

fn fit_dict<'py>(py: Python<'py>, fit: &CubicFit, d: &Bound<'py, PyDict>) -> PyResult<()> {
    d.set_item("coefficients", fit.coefficients.to_vec())?;
    d.set_item("fit_rms_m", fit.rms_m)?;
    d.set_item("fit_scale_m", fit.scale_m)?;
    d.set_item("n_inliers", fit.n_inliers)?;
    d.set_item("max_gap_m", fit.max_gap_m)?;
    d.set_item("fit_iterations", fit.iterations)?;
    d.set_item("s_range_m", fit.s_range_m.to_vec())?;
    let inliers: Vec<bool> = fit.weights.iter().map(|&w| w > 0.0).collect();
    d.set_item("inlier_mask", Array1::from(inliers).into_pyarray(py))?;
    Ok(())
}

/// The profile plan as the dict `backstroke.StrokePlan` is filled from: its fields' names
/// (the ones Python knows — pixels, frame, settings, the lateral tilt — are added there), the
/// poses, positions and normals in the camera frame, every array read-only.
/// `a` with numpy's WRITEABLE flag cleared: a plan's arrays are read-only in Python, and one
/// flag here is cheaper than one `setflags` call per array there.
pub fn read_only<T: numpy::Element, D: ndarray::Dimension>(
    a: Bound<'_, PyArray<T, D>>,
) -> Bound<'_, PyArray<T, D>> {
    // SAFETY: the array was just created from a Rust buffer and nothing else refers to it yet;
    // clearing the flag is what numpy's own PyArray_CLEARFLAGS does.
    unsafe {
        (*a.as_array_ptr()).fields.flags &= !numpy::npyffi::NPY_ARRAY_WRITEABLE;
    }
    a
}

fn plan_dict<'py>(py: Python<'py>, plan: StrokePlan) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    let fit = &plan.fit;
    let c = fit.coefficients;
    d.set_item(intern!(py, "method"), plan.method.name())?;
    d.set_item(intern!(py, "coefficients"), (c[0], c[1], c[2], c[3]))?;
    d.set_item(intern!(py, "fit_rms_m"), fit.rms_m)?;
    d.set_item(intern!(py, "n_points"), plan.n_points)?;
    d.set_item(intern!(py, "n_inliers"), fit.n_inliers)?;
    d.set_item(intern!(py, "max_gap_m"), fit.max_gap_m)?;
    let inliers: Vec<bool> = fit.weights.iter().map(|&w| w > 0.0).collect();
    d.set_item(
        intern!(py, "inlier_mask"),
        read_only(Array1::from(inliers).into_pyarray(py)),
    )?;
    let profile = Array2::from_shape_fn((plan.profile_sz_m.len(), 2), |(i, c)| {
        plan.profile_sz_m[i][c]
    });
    d.set_item(
        intern!(py, "profile_sz_m"),
        read_only(profile.into_pyarray(py)),
    )?;
    d.set_item(
        intern!(py, "s_m"),
        read_only(Array1::from(plan.s_m).into_pyarray(py)),
    )?;
    d.set_item(
        intern!(py, "tilt_rad"),
        read_only(Array1::from(plan.tilt_rad).into_pyarray(py)),
    )?;
    d.set_item(
        intern!(py, "waypoints_camera"),
        read_only(rows3(&plan.waypoints_camera).into_pyarray(py)),
    )?;
    let normals = read_only(rows3(&plan.normals_camera).into_pyarray(py));
    d.set_item(intern!(py, "normals_camera"), &normals)?;
    d.set_item(intern!(py, "normals"), &normals)?;
    let positions: Vec<Vector3<f64>> = plan
        .poses_camera
        .iter()
        .map(|p| p.translation.vector)
        .collect();
    d.set_item(
        intern!(py, "positions"),
        read_only(rows3(&positions).into_pyarray(py)),
    )?;
    d.set_item(
        intern!(py, "poses"),
        read_only(pose_matrices_array(&plan.poses_camera).into_pyarray(py)),
    )?;
    Ok(d)
}

/// Plans a stroke on a depth frame; returns a dict of camera-frame arrays (see `plan.py`).
#[pyfunction(name = "plan_stroke")]
// Every parameter may be given by position (`plan_stroke`'s common case passes them so).
#[pyo3(signature = (depth, intrinsics, depth_scale, start_px, end_px, method, lateral,
    step_m, band_px, min_depth_m, max_depth_m, press_depth_m, min_points, max_gap_m,
    max_extrapolation_m, robot_capsules = None))]
#[allow(clippy::too_many_arguments)]
fn py_plan_stroke<'py>(
    py: Python<'py>,
    depth: &Bound<'py, PyAny>,
    intrinsics: IntrinsicsTuple,
    depth_scale: f64,
    start_px: (f64, f64),
    end_px: (f64, f64),
    method: &str,
    lateral: &str,
    step_m: f64,
    band_px: usize,
    min_depth_m: f64,
    max_depth_m: f64,
    press_depth_m: f64,
    min_points: usize,
    max_gap_m: f64,
    max_extrapolation_m: f64,
    robot_capsules: Option<FilterArgs<'py>>,
) -> BindResult<Bound<'py, PyDict>> {
    let _timer = crate::timing::CallTimer::start();
    let k = self::intrinsics(intrinsics)?;
    // The self-filter, when given, vetoes depth pixels on the arm inside the same call.
    let filter = robot_capsules.as_ref().map(self_filter).transpose()?;
    let config = PlanConfig {
        method: self::method(method)?,
        lateral: self::lateral(lateral)?,
        step_m,
        band_px,
        depth_range: DepthRange {
            min_m: min_depth_m,
            max_m: max_depth_m,
        },
        press_depth_m,
        fit: FitConfig {
            min_points,
            max_gap_m,
            max_extrapolation_m,
            ..FitConfig::default()
        },
    };
    let segment = Segment {
        start_px: [start_px.0, start_px.1],
        end_px: [end_px.0, end_px.1],
    };
    let depth = DepthArray::extract(depth)?;
    let view = depth.view(depth_scale);
    let plan = py.detach(|| {
        crate::timing::core(|| match &filter {
            Some(f) => {
                let keep = |p: &[f64; 3]| f.keep(p);
                plan_stroke(&view, &k, segment, &config, Some(&keep))
            }
            None => plan_stroke(&view, &k, segment, &config, None),
        })
    })?;
    Ok(plan_dict(py, plan)?)
}

/// A line of the image from `(u0, v0)` to `(u1, v1)` (pixels).
type PixelLine = ((f64, f64), (f64, f64));

/// The profile samples `[s, z]` (metres, camera frame; `s` along each line's stroke axis) of
/// every line on one view, arm pixels dropped by `filter`.
fn line_samples(
    view: &DepthView<'_>,
    k: &Intrinsics,
    lines: &[PixelLine],
    band_px: usize,
    range: DepthRange,
    filter: Option<&SelfFilter>,
) -> Result<Vec<Vec<[f64; 2]>>, Error> {
    lines
        .iter()
        .map(|&((u0, v0), (u1, v1))| {
            let segment = Segment {
                start_px: [u0, v0],
                end_px: [u1, v1],
            };
            let profile = match filter {
                Some(f) => {
                    let keep = |p: &[f64; 3]| f.keep(p);
                    extract_profile(view, k, segment, band_px, range, Some(&keep))?
                }
                None => extract_profile(view, k, segment, band_px, range, None)?,
            };
            let axis = StrokeFrame::of_segment(&segment, k).s_axis;
            Ok(profile
                .points_camera
                .iter()
                .map(|p| [p.dot(&axis), p.z])
                .collect())
        })
        .collect()
}

/// The profile lines of one frame, their arguments checked: [`Self::run`] extracts their
/// samples ([`line_samples`]) and hands them to a function, both without the GIL.
struct LineQuery<'py> {
    depth: DepthArray<'py>,
    k: Intrinsics,
    lines: Vec<PixelLine>,
    band_px: usize,
    range: DepthRange,
}

impl<'py> LineQuery<'py> {
    fn new(
        depth: &Bound<'py, PyAny>,
        intrinsics: IntrinsicsTuple,
        lines: Vec<PixelLine>,
        band_px: usize,
        min_depth_m: f64,
        max_depth_m: f64,
    ) -> BindResult<Self> {
        Ok(Self {
            depth: DepthArray::extract(depth)?,
            k: self::intrinsics(intrinsics)?,
            lines,
            band_px,
            range: DepthRange {
                min_m: min_depth_m,
                max_m: max_depth_m,
            },
        })
    }

    /// `then(samples)` of the lines on the frame (`depth_scale` for raw units), arm pixels
    /// dropped by the self-filter of `robot_capsules`.
    fn run<R: Send>(
        &self,
        py: Python<'py>,
        depth_scale: f64,
        robot_capsules: Option<FilterArgs<'py>>,
        then: impl FnOnce(Vec<Vec<[f64; 2]>>) -> Result<R, Error> + Send,
    ) -> BindResult<R> {
        let filter = robot_capsules.as_ref().map(self_filter).transpose()?;
        let view = self.depth.view(depth_scale);
        view.validate()?;
        let (k, lines, band_px, range) = (&self.k, &self.lines, self.band_px, self.range);
        Ok(py.detach(|| {
            then(line_samples(
                &view,
                k,
                lines,
                band_px,
                range,
                filter.as_ref(),
            )?)
        })?)
    }
}

/// The profile samples `(s, z)` (metres, camera frame; `s` along each line's stroke axis) of
/// several lines on one frame, arm pixels dropped by one self-filter built once: what the
/// replanner reads every camera frame, without fitting or posing anything.
#[pyfunction(name = "profile_lines")]
#[pyo3(signature = (depth, intrinsics, depth_scale, lines, *, band_px, min_depth_m,
    max_depth_m, robot_capsules = None))]
#[allow(clippy::too_many_arguments)]
fn py_profile_lines<'py>(
    py: Python<'py>,
    depth: &Bound<'py, PyAny>,
    intrinsics: IntrinsicsTuple,
    depth_scale: f64,
    lines: Vec<PixelLine>,
    band_px: usize,
    min_depth_m: f64,
    max_depth_m: f64,
    robot_capsules: Option<FilterArgs<'py>>,
) -> BindResult<Vec<Bound<'py, PyArray2<f64>>>> {
    let lines = LineQuery::new(depth, intrinsics, lines, band_px, min_depth_m, max_depth_m)?;
    let samples = lines.run(py, depth_scale, robot_capsules, Ok)?;
    Ok(samples
        .into_iter()
        .map(|v| {
            let flat: Vec<f64> = v.into_iter().flatten().collect();
            Array2::from_shape_vec((flat.len() / 2, 2), flat)
                .expect("2 values a sample")
                .into_pyarray(py)
        })
        .collect())
}

/// The replanner's per-frame offset fit in one call: the profile samples of `lines` (as
/// `profile_lines`), their residuals against each line's reference cubic `references[i]`
/// (`(c3, c2, c1, c0)`, camera frame), the robust line `dz = a + b·(s − s_mid)` through them
/// (`fit_robust_line` with `iterations`, `min_scale_m`). → `(samples, (a, b, inlier
/// fraction, inlier RMS m))`, or `(samples, None)` with fewer than `min_points`.
#[pyfunction(name = "profile_offset_fit")]
#[pyo3(signature = (depth, intrinsics, depth_scale, lines, references, s_mid_m, *, band_px,
    min_depth_m, max_depth_m, min_points, iterations, min_scale_m, robot_capsules = None))]
#[allow(clippy::too_many_arguments, clippy::type_complexity)]
fn py_profile_offset_fit<'py>(
    py: Python<'py>,
    depth: &Bound<'py, PyAny>,
    intrinsics: IntrinsicsTuple,
    depth_scale: f64,
    lines: Vec<PixelLine>,
    references: Vec<[f64; 4]>,
    s_mid_m: f64,
    band_px: usize,
    min_depth_m: f64,
    max_depth_m: f64,
    min_points: usize,
    iterations: usize,
    min_scale_m: f64,
    robot_capsules: Option<FilterArgs<'py>>,
) -> BindResult<(usize, Option<(f64, f64, f64, f64)>)> {
    if references.len() != lines.len() {
        return Err(Error::Shape {
            what: "references",
            expected: format!("one cubic per line ({})", lines.len()),
            got: format!("{}", references.len()),
        }
        .into());
    }
    let query = LineQuery::new(depth, intrinsics, lines, band_px, min_depth_m, max_depth_m)?;
    let (n, fit) = query.run(py, depth_scale, robot_capsules, |samples| {
        let per_line: Vec<(&[[f64; 2]], [f64; 4])> = samples
            .iter()
            .zip(&references)
            .map(|(v, c)| (&v[..], *c))
            .collect();
        Ok(fit_offset(
            &per_line,
            s_mid_m,
            min_points,
            iterations,
            min_scale_m,
        ))
    })?;
    Ok((
        n,
        fit.map(|f| (f.intercept_m, f.slope, f.inlier_fraction, f.rms_m)),
    ))
}

/// (N, 4, 4) tool poses in the frame of `transform` (`T_frame_camera`) along the curve
/// `z(s) = a·s³ + b·s² + c·s + d` (camera frame; `method` "linear" takes the chord between the
/// first and last station) at stations `s_m`, across-stroke coordinate held at `w_m`: the poses
/// `plan_stroke` makes, for a curve the caller already has (the replanner's).
#[pyfunction(name = "curve_poses")]
#[pyo3(signature = (coefficients, method, s_m, s_axis, w_axis, w_m, press_depth_m, transform))]
#[allow(clippy::too_many_arguments)]
fn py_curve_poses<'py>(
    py: Python<'py>,
    coefficients: [f64; 4],
    method: &str,
    s_m: PyReadonlyArray1<'py, f64>,
    s_axis: [f64; 3],
    w_axis: [f64; 3],
    w_m: f64,
    press_depth_m: f64,
    transform: PyReadonlyArray2<'py, f64>,
) -> BindResult<Bound<'py, PyArray3<f64>>> {
    let method = self::method(method)?;
    let t = rigid_from_matrix("transform", &matrix4("transform", transform.as_array())?)?;
    let t = IsometryMatrix3::from_parts(t.translation, t.rotation.to_rotation_matrix());
    let s: Vec<f64> = s_m.as_array().to_vec();
    if s.len() < 2 || s.iter().any(|v| !v.is_finite()) {
        return Err(Error::Shape {
            what: "s_m",
            expected: "(N >= 2,) finite stations".into(),
            got: format!("{} values", s.len()),
        }
        .into());
    }
    for (name, values) in [
        ("coefficients", &coefficients[..]),
        ("s_axis", &s_axis[..]),
        ("w_axis", &w_axis[..]),
        ("w_m", &[w_m][..]),
        ("press_depth_m", &[press_depth_m][..]),
    ] {
        if let Some(&value) = values.iter().find(|v| !v.is_finite()) {
            return Err(Error::InvalidParameter {
                name,
                value,
                reason: "must be finite",
            }
            .into());
        }
    }
    let frame = StrokeFrame {
        s_axis: Vector3::from(s_axis),
        w_axis: Vector3::from(w_axis),
        w_m,
        kappa: 0.0,
        lateral: Lateral::Constant,
    };
    let [a, b, c, d] = coefficients;
    let f = |x: f64| ((a * x + b) * x + c) * x + d;
    let df = |x: f64| (3.0 * a * x + 2.0 * b) * x + c;
    let (z, k): (Vec<f64>, Vec<f64>) = match method {
        Method::Cubic => s.iter().map(|&x| (f(x), df(x))).unzip(),
        Method::Surface => unreachable!("method() maps no name onto Surface"),
        Method::Linear => {
            let (s0, s1) = (s[0], s[s.len() - 1]);
            let slope = (f(s1) - f(s0)) / (s1 - s0);
            s.iter().map(|&x| (f(s0) + slope * (x - s0), slope)).unzip()
        }
    };
    let (_, _, poses) = poses_along(&frame, &s, &z, &k, press_depth_m);
    let poses: Vec<IsometryMatrix3<f64>> = poses.iter().map(|p| t * p).collect();
    let out = pose_matrices_array(&poses);
    if let Some(&value) = out.iter().find(|v| !v.is_finite()) {
        return Err(Error::InvalidParameter {
            name: "coefficients",
            value,
            reason: "give non-finite poses on these stations (a curve far too steep or far)",
        }
        .into());
    }
    Ok(out.into_pyarray(py))
}

/// Robust cubic fit of `z(s)` (metres); returns the fit's dict entries.
#[pyfunction(name = "fit_cubic")]
#[pyo3(signature = (s_m, z_m, *, min_points, max_gap_m))]
fn py_fit_cubic<'py>(
    py: Python<'py>,
    s_m: PyReadonlyArray1<'py, f64>,
    z_m: PyReadonlyArray1<'py, f64>,
    min_points: usize,
    max_gap_m: f64,
) -> BindResult<Bound<'py, PyDict>> {
    let (s, z) = (s_m.as_array(), z_m.as_array());
    let (s, z) = (s.to_vec(), z.to_vec());
    let config = FitConfig {
        min_points,
        max_gap_m,
        ..FitConfig::default()
    };
    let fit = py.detach(|| fit_cubic(&s, &z, &config))?;
    let d = PyDict::new(py);
    fit_dict(py, &fit, &d)?;
    Ok(d)
}

/// Robust line `r ≈ a + b·s` (metres): `(a, b, inliers (N,) bool, residuals (N,))`.
#[pyfunction(name = "fit_robust_line")]
#[pyo3(signature = (s_m, r_m, iterations, min_scale_m))]
fn py_fit_robust_line<'py>(
    py: Python<'py>,
    s_m: PyReadonlyArray1<'py, f64>,
    r_m: PyReadonlyArray1<'py, f64>,
    iterations: usize,
    min_scale_m: f64,
) -> BindResult<RobustLineTuple<'py>> {
    let (s, r) = (s_m.as_array(), r_m.as_array());
    if s.len() != r.len() {
        return Err(Error::Shape {
            what: "r_m",
            expected: format!("({},) like s_m", s.len()),
            got: format!("({},)", r.len()),
        }
        .into());
    }
    if !(min_scale_m.is_finite() && min_scale_m > 0.0) {
        return Err(Error::InvalidParameter {
            name: "min_scale_m",
            value: min_scale_m,
            reason: "must be finite and > 0",
        }
        .into());
    }
    let (s, r) = (s.to_vec(), r.to_vec());
    let line = py.detach(|| fit_robust_line(&s, &r, iterations, min_scale_m));
    Ok((
        line.intercept_m,
        line.slope,
        Array1::from(line.inliers).into_pyarray(py),
        Array1::from(line.residuals_m).into_pyarray(py),
    ))
}

/// `(a, b, inliers, residuals)` of [`py_fit_robust_line`].
type RobustLineTuple<'py> = (
    f64,
    f64,
    Bound<'py, PyArray1<bool>>,
    Bound<'py, PyArray1<f64>>,
);

/// `T_to_from @ poses` for (N, 4, 4) poses, after checking `T` is rigid.
#[pyfunction(name = "transform_poses")]
fn py_transform_poses<'py>(
    py: Python<'py>,
    poses: PyReadonlyArray3<'py, f64>,
    transform: PyReadonlyArray2<'py, f64>,
) -> BindResult<Bound<'py, PyArray3<f64>>> {
    let t = rigid_from_matrix("transform", &matrix4("transform", transform.as_array())?)?;
    let poses = poses_from_array("poses", poses.as_array())?;
    let out: Vec<Isometry3<f64>> = poses.iter().map(|p| t * p).collect();
    Ok(poses_array(&out).into_pyarray(py))
}

/// Checks that a 4×4 matrix is a rigid transform; raises InputError if not.
#[pyfunction(name = "check_rigid")]
fn py_check_rigid(transform: PyReadonlyArray2<'_, f64>) -> BindResult<()> {
    rigid_from_matrix("transform", &matrix4("transform", transform.as_array())?)?;
    Ok(())
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(py_plan_stroke, m)?)?;
    m.add_function(wrap_pyfunction!(py_fit_cubic, m)?)?;
    m.add_function(wrap_pyfunction!(py_fit_robust_line, m)?)?;
    m.add_function(wrap_pyfunction!(py_profile_lines, m)?)?;
    m.add_function(wrap_pyfunction!(py_profile_offset_fit, m)?)?;
    m.add_function(wrap_pyfunction!(py_curve_poses, m)?)?;
    m.add_function(wrap_pyfunction!(py_transform_poses, m)?)?;
    m.add_function(wrap_pyfunction!(py_check_rigid, m)?)?;
    Ok(())
}
