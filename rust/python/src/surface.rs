//! Bindings of the surface stages: the back as a surface and the stroke along it.

use backstroke_core::camera::DepthRange;
use backstroke_core::frames::rigid_from_matrix;
use backstroke_core::surface::SurfaceConfig;
use backstroke_core::surface_stroke::{
    path_tool_poses, plan_surface_stroke, SurfacePlan, SurfacePlanConfig,
};
use backstroke_core::Error;
use nalgebra::{IsometryMatrix3, Vector3};
use ndarray::{Array1, Array2};
use numpy::{IntoPyArray, PyArray1, PyArray3, PyReadonlyArray2};
use pyo3::intern;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::camera::{intrinsics, DepthArray, IntrinsicsTuple};
use crate::errors::BindResult;
use crate::scene::{self_filter, FilterArgs};
use crate::stroke::{matrix4, pose_matrices_array, read_only, rows3};

/// A count argument from Python: any integer; a negative or huge one is an InputError naming
/// it instead of an OverflowError.
fn count(name: &'static str, v: i64, max: i64) -> BindResult<usize> {
    if v < 0 || v > max {
        return Err(Error::InvalidParameter {
            name,
            value: v as f64,
            reason: "out of range",
        }
        .into());
    }
    Ok(v as usize)
}

/// The plan as the dict `backstroke.StrokePlan` is filled from: its fields' names (the ones
/// Python knows — pixels, frame, settings — are added there), every array read-only.
fn plan_dict<'py>(
    py: Python<'py>,
    plan: SurfacePlan,
    t: Option<IsometryMatrix3<f64>>,
) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    let s = &plan.surface;
    let c = plan.coefficients;
    d.set_item(intern!(py, "method"), intern!(py, "surface"))?;
    d.set_item(intern!(py, "coefficients"), (c[0], c[1], c[2], c[3]))?;
    d.set_item(intern!(py, "fit_rms_m"), s.rms_m)?;
    d.set_item(intern!(py, "n_points"), s.n_points)?;
    d.set_item(intern!(py, "n_inliers"), s.n_inliers)?;
    d.set_item(intern!(py, "max_gap_m"), s.max_gap_m)?;
    let centre: Vec<f64> = s
        .centre_line
        .iter()
        .flat_map(|(p, _)| [p.dot(&plan.frame.s_axis), p.z])
        .collect();
    let rows = centre.len() / 2;
    d.set_item(
        intern!(py, "profile_sz_m"),
        read_only(
            Array2::from_shape_vec((rows, 2), centre)
                .expect("2 a row")
                .into_pyarray(py),
        ),
    )?;
    let mask: Vec<bool> = s.centre_line.iter().map(|(_, m)| *m).collect();
    d.set_item(
        intern!(py, "inlier_mask"),
        read_only(Array1::from(mask).into_pyarray(py)),
    )?;
    let vector = |v: Vec<f64>| read_only(Array1::from(v).into_pyarray(py));
    d.set_item(intern!(py, "arc_m"), vector(plan.arc_m))?;
    d.set_item(intern!(py, "s_m"), vector(plan.s_m))?;
    d.set_item(intern!(py, "tilt_rad"), vector(plan.tilt_rad))?;
    d.set_item(intern!(py, "roll_rad"), vector(plan.roll_rad))?;
    d.set_item(
        intern!(py, "waypoints_camera"),
        read_only(rows3(&plan.waypoints_camera).into_pyarray(py)),
    )?;
    let normals_camera = read_only(rows3(&plan.normals_camera).into_pyarray(py));
    d.set_item(intern!(py, "normals_camera"), &normals_camera)?;
    let poses: Vec<IsometryMatrix3<f64>> = match t {
        Some(t) => plan.poses_camera.iter().map(|p| t * p).collect(),
        None => plan.poses_camera,
    };
    // In the camera frame the normals are the camera-frame normals: one read-only array.
    match t {
        Some(t) => {
            let normals: Vec<Vector3<f64>> =
                plan.normals_camera.iter().map(|n| t.rotation * n).collect();
            d.set_item(
                intern!(py, "normals"),
                read_only(rows3(&normals).into_pyarray(py)),
            )?;
        }
        None => d.set_item(intern!(py, "normals"), &normals_camera)?,
    }
    let positions: Vec<Vector3<f64>> = poses.iter().map(|p| p.translation.vector).collect();
    d.set_item(
        intern!(py, "positions"),
        read_only(rows3(&positions).into_pyarray(py)),
    )?;
    d.set_item(
        intern!(py, "poses"),
        read_only(pose_matrices_array(&poses).into_pyarray(py)),
    )?;
    Ok(d)
}

/// Plans a stroke on the back's surface through `pixels` (start, vias…, end); poses,
/// positions and normals in the frame of `T_frame_camera` (camera when None).
#[pyfunction(name = "plan_surface_stroke")]
// Every parameter may be given by position: `plan_stroke`'s common case passes them so, which
// spares the keyword matching of some twenty names on every call.
#[pyo3(signature = (depth, intrinsics, depth_scale, pixels, step_m, band_m, margin_m,
    knot_m, pad_radius_m, min_depth_m, max_depth_m, press_depth_m, min_points, max_gap_m,
    max_extrapolation_m, stride_px = 1.0, penalty = None, adaptive_penalty = true,
    local_penalty = None, min_bend_radius_m = None, edge_margin_m = None, max_noise_m = None,
    robot_capsules = None,
    transform = None, detail_threshold = None))]
#[allow(clippy::too_many_arguments)]
fn py_plan_surface_stroke<'py>(
    py: Python<'py>,
    depth: &Bound<'py, PyAny>,
    intrinsics: IntrinsicsTuple,
    depth_scale: f64,
    pixels: Vec<(f64, f64)>,
    step_m: f64,
    band_m: f64,
    margin_m: f64,
    knot_m: f64,
    pad_radius_m: f64,
    min_depth_m: f64,
    max_depth_m: f64,
    press_depth_m: f64,
    min_points: i64,
    max_gap_m: f64,
    max_extrapolation_m: f64,
    stride_px: f64,
    penalty: Option<f64>,
    adaptive_penalty: bool,
    local_penalty: Option<bool>,
    min_bend_radius_m: Option<f64>,
    edge_margin_m: Option<f64>,
    max_noise_m: Option<f64>,
    robot_capsules: Option<FilterArgs<'py>>,
    transform: Option<PyReadonlyArray2<'py, f64>>,
    detail_threshold: Option<f64>,
) -> BindResult<Bound<'py, PyDict>> {
    let _timer = crate::timing::CallTimer::start();
    let k = self::intrinsics(intrinsics)?;
    let filter = robot_capsules.as_ref().map(self_filter).transpose()?;
    let t = match &transform {
        Some(t) => {
            let iso =
                rigid_from_matrix("T_robot_camera", &matrix4("T_robot_camera", t.as_array())?)?;
            Some(IsometryMatrix3::from_parts(
                iso.translation,
                iso.rotation.to_rotation_matrix(),
            ))
        }
        None => None,
    };
    let config = SurfacePlanConfig {
        surface: SurfaceConfig {
            band_m,
            margin_m,
            knot_m,
            depth_range: DepthRange {
                min_m: min_depth_m,
                max_m: max_depth_m,
            },
            min_points: count("min_points", min_points, 1_000_000)?,
            max_gap_m,
            max_extrapolation_m,
            stride_px,
            penalty: penalty.unwrap_or(SurfaceConfig::default().penalty),
            adaptive_penalty,
            local_penalty: local_penalty.unwrap_or(SurfaceConfig::default().local_penalty),
            edge_margin_m: edge_margin_m.unwrap_or(SurfaceConfig::default().edge_margin_m),
            max_noise_m: max_noise_m.unwrap_or(SurfaceConfig::default().max_noise_m),
            detail_threshold: detail_threshold.unwrap_or(SurfaceConfig::default().detail_threshold),
            ..SurfaceConfig::default()
        },
        step_m,
        pad_radius_m,
        press_depth_m,
        min_bend_radius_m: min_bend_radius_m
            .unwrap_or(SurfacePlanConfig::default().min_bend_radius_m),
    };
    let px: Vec<[f64; 2]> = pixels.iter().map(|&(u, v)| [u, v]).collect();
    let depth = DepthArray::extract(depth)?;
    let view = depth.view(depth_scale);
    let plan = py.detach(|| {
        crate::timing::core(|| match &filter {
            Some(f) => {
                let keep = |p: &[f64; 3]| f.keep(p);
                plan_surface_stroke(&view, &k, &px, &config, Some(&keep))
            }
            None => plan_surface_stroke(&view, &k, &px, &config, None),
        })
    })?;
    Ok(plan_dict(py, plan, t)?)
}

/// Tool poses (N, 4, 4) and lateral tilts (N,).
type PosesAndRolls<'py> = (Bound<'py, PyArray3<f64>>, Bound<'py, PyArray1<f64>>);

/// (N, 3) finite rows of `a` as vectors, or a shape error naming `what`.
fn vectors(what: &'static str, a: &PyReadonlyArray2<'_, f64>) -> BindResult<Vec<Vector3<f64>>> {
    let a = a.as_array();
    if a.ncols() != 3 || a.nrows() < 2 || a.iter().any(|v| !v.is_finite()) {
        return Err(Error::Shape {
            what,
            expected: "(N >= 2, 3) finite values".into(),
            got: format!("{:?}", a.shape()),
        }
        .into());
    }
    Ok(a.rows()
        .into_iter()
        .map(|r| Vector3::new(r[0], r[1], r[2]))
        .collect())
}

/// Tool poses (N, 4, 4) in the frame of `transform` (`T_frame_camera`) and lateral tilts
/// (N,) (rad) of surface waypoints `points_camera` with outward unit normals
/// `normals_camera` (camera frame), built as `plan_surface_stroke` builds them: for a
/// displaced reference plan (the replanner's).
#[pyfunction(name = "surface_path_poses")]
#[pyo3(signature = (points_camera, normals_camera, fallback_tangent, press_depth_m, transform))]
fn py_surface_path_poses<'py>(
    py: Python<'py>,
    points_camera: PyReadonlyArray2<'py, f64>,
    normals_camera: PyReadonlyArray2<'py, f64>,
    fallback_tangent: [f64; 3],
    press_depth_m: f64,
    transform: PyReadonlyArray2<'py, f64>,
) -> BindResult<PosesAndRolls<'py>> {
    let points = vectors("points_camera", &points_camera)?;
    let normals = vectors("normals_camera", &normals_camera)?;
    if normals.len() != points.len() {
        return Err(Error::Shape {
            what: "normals_camera",
            expected: format!("({}, 3), one per point", points.len()),
            got: format!("({}, 3)", normals.len()),
        }
        .into());
    }
    if normals.iter().any(|n| (n.norm() - 1.0).abs() > 1e-6) {
        return Err(Error::InvalidParameter {
            name: "normals_camera",
            value: f64::NAN,
            reason: "must be unit vectors",
        }
        .into());
    }
    let fallback = Vector3::from(fallback_tangent);
    if !(fallback.iter().all(|v| v.is_finite()) && press_depth_m.is_finite()) {
        return Err(Error::InvalidParameter {
            name: "fallback_tangent/press_depth_m",
            value: press_depth_m,
            reason: "must be finite",
        }
        .into());
    }
    let t = rigid_from_matrix("transform", &matrix4("transform", transform.as_array())?)?;
    let t = IsometryMatrix3::from_parts(t.translation, t.rotation.to_rotation_matrix());
    let (poses, roll) = path_tool_poses(&points, &normals, &fallback, press_depth_m);
    let poses: Vec<IsometryMatrix3<f64>> = poses.iter().map(|p| t * p).collect();
    Ok((
        pose_matrices_array(&poses).into_pyarray(py),
        Array1::from(roll).into_pyarray(py),
    ))
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(py_plan_surface_stroke, m)?)?;
    m.add_function(wrap_pyfunction!(py_surface_path_poses, m)?)?;
    Ok(())
}
