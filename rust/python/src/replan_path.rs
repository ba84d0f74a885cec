//! Bindings of `backstroke_core::replan_path`: the surface replanner's new path per frame
//! (displaced reference → poses → path IK → re-timing with the limit check), built once per
//! reference plan, called per frame with the GIL released.

use backstroke_core::frames::rigid_from_matrix;
use backstroke_core::kinematics::{IkConfig, PathConfig};
use backstroke_core::replan_path::{Law, SurfacePath};
use backstroke_core::Error;
use nalgebra::{IsometryMatrix3, Vector3};
use numpy::{IntoPyArray, PyArray2, PyArray3, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::prelude::*;

use crate::errors::BindResult;
use crate::joints::six;
use crate::kinematics::PyUrKinematics;
use crate::stroke::{matrix4, pose_matrices_array};

type Triple<'py> = (
    Bound<'py, PyArray2<f64>>,
    Bound<'py, PyArray2<f64>>,
    Bound<'py, PyArray2<f64>>,
);

fn vectors(what: &'static str, a: &PyReadonlyArray2<'_, f64>) -> Result<Vec<Vector3<f64>>, Error> {
    let a = a.as_array();
    if a.ncols() != 3 {
        return Err(Error::Shape {
            what,
            expected: "(N, 3)".into(),
            got: format!("{:?}", a.shape()),
        });
    }
    Ok(a.rows()
        .into_iter()
        .map(|r| Vector3::new(r[0], r[1], r[2]))
        .collect())
}

fn slice<'a>(what: &'static str, a: &'a PyReadonlyArray1<'_, f64>) -> Result<&'a [f64], Error> {
    a.as_slice().map_err(|_| Error::Shape {
        what,
        expected: "a C-contiguous (K,) array".into(),
        got: "a strided view".into(),
    })
}

/// A reference surface plan ready to be displaced and re-timed per frame: its waypoints and
/// outward unit normals (N, 3) (camera frame), stations `s_m` (N,) along the unit `s_axis`,
/// the press depth, `T_robot_camera` (4, 4), the arm, the path IK's `max_step_rad` and
/// `weights` (6,), and the joint limits (6,) each.
#[pyclass(frozen, module = "backstroke._core", name = "SurfacePath")]
pub struct PySurfacePath {
    path: SurfacePath,
}

#[pymethods]
impl PySurfacePath {
    #[new]
    #[allow(clippy::too_many_arguments)]
    #[pyo3(signature = (points_camera, normals_camera, s_m, s_axis, press_depth_m, T_robot_camera,
        kinematics, max_step_rad, weights, velocity_rad_s, acceleration_rad_s2))]
    fn new(
        points_camera: PyReadonlyArray2<'_, f64>,
        normals_camera: PyReadonlyArray2<'_, f64>,
        s_m: PyReadonlyArray1<'_, f64>,
        s_axis: [f64; 3],
        press_depth_m: f64,
        #[allow(non_snake_case)] T_robot_camera: PyReadonlyArray2<'_, f64>,
        kinematics: PyRef<'_, PyUrKinematics>,
        max_step_rad: PyReadonlyArray1<'_, f64>,
        weights: PyReadonlyArray1<'_, f64>,
        velocity_rad_s: PyReadonlyArray1<'_, f64>,
        acceleration_rad_s2: PyReadonlyArray1<'_, f64>,
    ) -> BindResult<Self> {
        let t = rigid_from_matrix(
            "T_robot_camera",
            &matrix4("T_robot_camera", T_robot_camera.as_array())?,
        )?;
        let t = IsometryMatrix3::from_parts(t.translation, t.rotation.to_rotation_matrix());
        let path = SurfacePath::new(
            vectors("points_camera", &points_camera)?,
            vectors("normals_camera", &normals_camera)?,
            s_m.as_array().to_vec(),
            Vector3::from(s_axis),
            press_depth_m,
            t,
            kinematics.arm(),
            PathConfig {
                max_step_rad: six("max_step_rad", &max_step_rad)?,
                ik: IkConfig {
                    joint_weights: six("weights", &weights)?,
                },
            },
            six("velocity_rad_s", &velocity_rad_s)?,
            six("acceleration_rad_s2", &acceleration_rad_s2)?,
        )?;
        Ok(Self { path })
    }

    fn __len__(&self) -> usize {
        self.path.len()
    }

    /// (N, 4, 4) tool poses (robot base frame) of the reference displaced by `dz(s) = a_m +
    /// b·(s − s_mid)` along the optical axis.
    fn poses<'py>(
        &self,
        py: Python<'py>,
        a_m: f64,
        b: f64,
    ) -> BindResult<Bound<'py, PyArray3<f64>>> {
        let poses = py.detach(|| self.path.poses(a_m, b))?;
        Ok(pose_matrices_array(&poses).into_pyarray(py))
    }

    /// The rest of the stroke on the reference displaced by `(a_m, b)`, solved from `seed`
    /// (6,) and re-timed on the executing law (`p`, `p_dot`, `p_ddot` (K,) from the splice
    /// sample on, `p_begin`, the executing path's `length_m`): `(q, qd, qdd)` (K, 6) each, or
    /// None when a sample breaks the joint limits.
    #[allow(clippy::too_many_arguments)]
    #[pyo3(signature = (a_m, b, seed, p, p_dot, p_ddot, p_begin, length_m))]
    fn retimed<'py>(
        &self,
        py: Python<'py>,
        a_m: f64,
        b: f64,
        seed: PyReadonlyArray1<'py, f64>,
        p: PyReadonlyArray1<'py, f64>,
        p_dot: PyReadonlyArray1<'py, f64>,
        p_ddot: PyReadonlyArray1<'py, f64>,
        p_begin: f64,
        length_m: f64,
    ) -> BindResult<Option<Triple<'py>>> {
        let seed = six("seed", &seed)?;
        let law = Law {
            p: slice("p", &p)?,
            p_dot: slice("p_dot", &p_dot)?,
            p_ddot: slice("p_ddot", &p_ddot)?,
            p_begin,
            length_m,
        };
        let r = py.detach(|| self.path.retimed(a_m, b, &seed, &law))?;
        let Some(r) = r else { return Ok(None) };
        let n = r.q_rad.len() / 6;
        let to = |v: Vec<f64>| {
            ndarray::Array2::from_shape_vec((n, 6), v)
                .expect("6 values a sample")
                .into_pyarray(py)
        };
        Ok(Some((to(r.q_rad), to(r.qd_rad_s), to(r.qdd_rad_s2))))
    }
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PySurfacePath>()
}
