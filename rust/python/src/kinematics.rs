//! Bindings of `backstroke_core::kinematics`: a UR arm built from URDF joint origins, with FK,
//! IK, nearest-to-seed IK and path IK vectorised over numpy arrays, the GIL released.

use backstroke_core::kinematics::{
    pose_from_matrix, solve_path, ChainJoint, IkConfig, JointChain, JointLimits, Joints,
    PathConfig, UrArm, UrParams, MAX_SOLUTIONS,
};
use backstroke_core::{Error, Result as CoreResult};
use nalgebra::{IsometryMatrix3, Matrix4, Vector3};
use ndarray::{Array2, Array3, ArrayView1, ArrayView2, ArrayView3};
use numpy::{
    IntoPyArray, PyArray1, PyArray2, PyArray3, PyArrayMethods, PyReadonlyArray1, PyReadonlyArray2,
    PyReadonlyArray3,
};
use pyo3::prelude::*;

use crate::errors::BindResult;
use crate::stroke::matrix4;

fn shape_error(what: &'static str, expected: &str, got: &[usize]) -> Error {
    Error::Shape {
        what,
        expected: expected.into(),
        got: format!("{got:?}"),
    }
}

fn joints6(what: &'static str, a: ArrayView1<'_, f64>) -> CoreResult<Joints> {
    if a.len() != 6 {
        return Err(shape_error(what, "(6,)", a.shape()));
    }
    Ok(std::array::from_fn(|j| a[j]))
}

fn pose_at(poses: &ArrayView3<'_, f64>, i: usize) -> CoreResult<IsometryMatrix3<f64>> {
    pose_from_matrix(i, &Matrix4::from_fn(|r, c| poses[(i, r, c)]))
}

fn check_poses(what: &'static str, a: &ArrayView3<'_, f64>) -> CoreResult<()> {
    if a.shape()[1..] != [4, 4] {
        return Err(shape_error(what, "(N, 4, 4)", a.shape()));
    }
    Ok(())
}

fn check_joints(what: &'static str, a: &ArrayView2<'_, f64>) -> CoreResult<()> {
    if a.shape()[1] != 6 {
        return Err(shape_error(what, "(N, 6)", a.shape()));
    }
    for (index, row) in a.rows().into_iter().enumerate() {
        let q: Vec<f64> = row.iter().copied().collect();
        backstroke_core::error::joint_angles(index, &q)?;
    }
    Ok(())
}

fn row(a: &ArrayView2<'_, f64>, i: usize) -> Joints {
    std::array::from_fn(|j| a[(i, j)])
}

/// Batches at least this long are split across the CPU's cores.
const PARALLEL_MIN: usize = 512;

/// Calls `f(i, slot)` for every item `i < n`, where `slot` is item i's `width` values of `out`,
/// on all cores for long batches. Items are independent; the error returned is the one of the
/// lowest index, as a serial loop would give.
fn par_fill<F>(n: usize, width: usize, out: &mut [f64], f: F) -> CoreResult<()>
where
    F: Fn(usize, &mut [f64]) -> CoreResult<()> + Sync,
{
    let threads = std::thread::available_parallelism().map_or(1, |t| t.get());
    if n < PARALLEL_MIN || threads < 2 {
        return out
            .chunks_exact_mut(width)
            .enumerate()
            .try_for_each(|(i, slot)| f(i, slot));
    }
    let per_thread = n.div_ceil(threads);
    let fill = |t: usize, block: &mut [f64]| {
        block
            .chunks_exact_mut(width)
            .enumerate()
            .try_for_each(|(k, slot)| f(t * per_thread + k, slot))
    };
    let mut blocks = out.chunks_mut(per_thread * width);
    let first = blocks.next().expect("n > 0 items");
    std::thread::scope(|scope| {
        // The calling thread takes the first block itself: one thread fewer to start and
        // schedule.
        let others: Vec<_> = blocks
            .enumerate()
            .map(|(t, block)| scope.spawn(move || fill(t + 1, block)))
            .collect();
        let first = fill(0, first);
        let others = others
            .into_iter()
            .map(|h| h.join().expect("IK worker panicked"))
            .collect::<CoreResult<Vec<()>>>();
        // The lowest index's error, as a serial loop would give.
        first.and(others).map(|_| ())
    })
}

fn write_pose(out: &mut Array3<f64>, i: usize, pose: &IsometryMatrix3<f64>) {
    let m = pose.to_homogeneous();
    for r in 0..4 {
        for c in 0..4 {
            out[(i, r, c)] = m[(r, c)];
        }
    }
}

/// All IK solutions of N poses: (N, 8, 6) joints padded with NaN and (N,) counts.
type Solutions<'py> = (Bound<'py, PyArray3<f64>>, Bound<'py, PyArray1<i64>>);

/// A UR arm (`backstroke.robot.UrArm` wraps it): the DH model derived from the URDF's joint
/// origins, its joint limits and TCP.
#[pyclass(frozen, module = "backstroke._core", name = "UrKinematics")]
pub struct PyUrKinematics {
    arm: UrArm,
}

impl PyUrKinematics {
    /// The core arm (for the other bindings that need its FK).
    pub(crate) fn arm(&self) -> UrArm {
        self.arm
    }
}

#[pymethods]
impl PyUrKinematics {
    /// `origins` (6, 4, 4): each revolute joint's pose in the previous joint's child link
    /// (the first in `base`); `axes` (6, 3); `t_last_flange` (4, 4): the flange in the last
    /// joint's child link; limits (6,) each; `t_flange_tcp` (4, 4).
    #[new]
    #[pyo3(signature = (names, origins, axes, t_last_flange, lower_rad, upper_rad, velocity_rad_s, t_flange_tcp))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        names: Vec<String>,
        origins: PyReadonlyArray3<'_, f64>,
        axes: PyReadonlyArray2<'_, f64>,
        t_last_flange: PyReadonlyArray2<'_, f64>,
        lower_rad: PyReadonlyArray1<'_, f64>,
        upper_rad: PyReadonlyArray1<'_, f64>,
        velocity_rad_s: PyReadonlyArray1<'_, f64>,
        t_flange_tcp: PyReadonlyArray2<'_, f64>,
    ) -> BindResult<Self> {
        let (origins, axes) = (origins.as_array(), axes.as_array());
        if origins.shape() != [names.len(), 4, 4] || axes.shape() != [names.len(), 3] {
            return Err(shape_error(
                "origins/axes",
                "(n, 4, 4) origins and (n, 3) axes for n joint names",
                &[names.len(), origins.shape()[0], axes.shape()[0]],
            )
            .into());
        }
        let joints = names
            .into_iter()
            .enumerate()
            .map(|(i, name)| ChainJoint {
                name,
                origin: Matrix4::from_fn(|r, c| origins[(i, r, c)]),
                axis: Vector3::new(axes[(i, 0)], axes[(i, 1)], axes[(i, 2)]),
            })
            .collect();
        let chain = JointChain {
            joints,
            t_last_flange: matrix4("t_last_flange", t_last_flange.as_array())?,
        };
        let limits = JointLimits::new(
            joints6("lower_rad", lower_rad.as_array())?,
            joints6("upper_rad", upper_rad.as_array())?,
            joints6("velocity_rad_s", velocity_rad_s.as_array())?,
        )?;
        let params = UrParams::from_chain(&chain, limits)?;
        let tcp = pose_from_matrix(0, &matrix4("t_flange_tcp", t_flange_tcp.as_array())?).map_err(
            |e| Error::RobotModel {
                reason: format!("t_flange_tcp: {e}"),
            },
        )?;
        Ok(Self {
            arm: UrArm::with_tcp(params, tcp),
        })
    }

    /// `(d1, a2, a3, d4, d5, d6)` in metres, as derived from the URDF.
    #[getter]
    fn dh(&self) -> (f64, f64, f64, f64, f64, f64) {
        let d = self.arm.params.dh;
        (d.d1, d.a2, d.a3, d.d4, d.d5, d.d6)
    }

    /// TCP poses in the base frame (N, 4, 4) of configurations (N, 6) (rad).
    fn fk<'py>(
        &self,
        py: Python<'py>,
        q: PyReadonlyArray2<'py, f64>,
    ) -> BindResult<Bound<'py, PyArray3<f64>>> {
        let q = q.as_array();
        check_joints("q", &q)?;
        let arm = self.arm;
        let out = py.detach(|| {
            let mut out = Array3::<f64>::zeros((q.shape()[0], 4, 4));
            for i in 0..q.shape()[0] {
                write_pose(&mut out, i, &arm.fk(&row(&q, i)));
            }
            out
        });
        Ok(out.into_pyarray(py))
    }

    /// All solutions inside the limits per pose: (N, 8, 6) padded with NaN, and (N,) counts.
    /// `strict`: raise for the first pose without solutions instead of counting 0.
    #[pyo3(signature = (poses, strict))]
    fn ik<'py>(
        &self,
        py: Python<'py>,
        poses: PyReadonlyArray3<'py, f64>,
        strict: bool,
    ) -> BindResult<Solutions<'py>> {
        let poses = poses.as_array();
        check_poses("poses", &poses)?;
        let arm = self.arm;
        let n = poses.shape()[0];
        // Written in place into numpy's arrays: no intermediate buffer, no copy.
        let q = PyArray3::<f64>::zeros(py, [n, MAX_SOLUTIONS, 6], false);
        let counts = PyArray1::<i64>::zeros(py, [n], false);
        {
            // SAFETY: both arrays are new, C-contiguous and not shared with anything yet.
            let q_buf = unsafe { q.as_slice_mut() }.expect("a new array is contiguous");
            let counts_buf = unsafe { counts.as_slice_mut() }.expect("a new array is contiguous");
            py.detach(|| -> CoreResult<()> {
                let width = MAX_SOLUTIONS * 6;
                par_fill(n, width, q_buf, |i, slot| {
                    slot.fill(f64::NAN);
                    match arm.ik_all(&pose_at(&poses, i)?, i, None) {
                        Ok(sols) => {
                            for (k, s) in sols.joints().iter().enumerate() {
                                slot[k * 6..k * 6 + 6].copy_from_slice(s);
                            }
                            Ok(())
                        }
                        Err(e) if strict => Err(e),
                        Err(_) => Ok(()),
                    }
                })?;
                // Solutions are packed first and always finite: the count is the first NaN row.
                for (count, sols) in counts_buf.iter_mut().zip(q_buf.chunks_exact(width)) {
                    *count = sols.chunks_exact(6).take_while(|s| !s[0].is_nan()).count() as i64;
                }
                Ok(())
            })?;
        }
        Ok((q, counts))
    }

    /// Per pose (N, 4, 4), the solution nearest its seed ((N, 6), or (1, 6) for all) in
    /// weighted joint distance: (N, 6). Raises for the first pose without one.
    fn ik_nearest<'py>(
        &self,
        py: Python<'py>,
        poses: PyReadonlyArray3<'py, f64>,
        seeds: PyReadonlyArray2<'py, f64>,
        weights: PyReadonlyArray1<'py, f64>,
    ) -> BindResult<Bound<'py, PyArray2<f64>>> {
        let (poses, seeds) = (poses.as_array(), seeds.as_array());
        check_poses("poses", &poses)?;
        check_joints("seed", &seeds)?;
        let n = poses.shape()[0];
        if seeds.shape()[0] != n && seeds.shape()[0] != 1 {
            return Err(
                shape_error("seed", "(6,), (1, 6) or (N, 6) for N poses", seeds.shape()).into(),
            );
        }
        let config = IkConfig {
            joint_weights: joints6("weights", weights.as_array())?,
        }
        .validated()?;
        let arm = self.arm;
        let out = py.detach(|| -> CoreResult<Array2<f64>> {
            let mut flat = vec![0.0; n * 6];
            par_fill(n, 6, &mut flat, |i, slot| {
                let seed = row(&seeds, if seeds.shape()[0] == 1 { 0 } else { i });
                slot.copy_from_slice(&arm.ik_nearest(&pose_at(&poses, i)?, i, &seed, &config)?);
                Ok(())
            })?;
            Ok(Array2::from_shape_vec((n, 6), flat).expect("6 joints a pose"))
        })?;
        Ok(out.into_pyarray(py))
    }

    /// A joint path (N, 6) through TCP poses (N, 4, 4) on one IK branch, from `seed` (6,),
    /// no joint moving more than `max_step_rad` (6,) between waypoints.
    fn ik_path<'py>(
        &self,
        py: Python<'py>,
        poses: PyReadonlyArray3<'py, f64>,
        seed: PyReadonlyArray1<'py, f64>,
        max_step_rad: PyReadonlyArray1<'py, f64>,
        weights: PyReadonlyArray1<'py, f64>,
    ) -> BindResult<Bound<'py, PyArray2<f64>>> {
        let poses = poses.as_array();
        check_poses("poses", &poses)?;
        let seed = joints6("seed", seed.as_array())?;
        let config = PathConfig {
            max_step_rad: joints6("max_step_rad", max_step_rad.as_array())?,
            ik: IkConfig {
                joint_weights: joints6("weights", weights.as_array())?,
            },
        };
        let arm = self.arm;
        let out = py.detach(|| -> CoreResult<Array2<f64>> {
            let poses = (0..poses.shape()[0])
                .map(|i| pose_at(&poses, i))
                .collect::<CoreResult<Vec<_>>>()?;
            let path = solve_path(&arm, &poses, &seed, &config)?;
            Ok(Array2::from_shape_fn((path.len(), 6), |(i, j)| path[i][j]))
        })?;
        Ok(out.into_pyarray(py))
    }
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyUrKinematics>()
}
