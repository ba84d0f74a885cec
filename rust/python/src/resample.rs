//! Bindings of `backstroke_core::resample`: a joint path re-timed on a time law.

use backstroke_core::resample::{resample_path as core_resample, resample_scaled_within};
use backstroke_core::Error;
use ndarray::Array2;
use numpy::{IntoPyArray, PyArray2, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::prelude::*;

use crate::errors::BindResult;
use crate::joints::{joint_rows, six};

type Triple<'py> = (
    Bound<'py, PyArray2<f64>>,
    Bound<'py, PyArray2<f64>>,
    Bound<'py, PyArray2<f64>>,
);

/// `(q, qd, qdd)`, each (K, 6), of the joint path `q` (M, 6) at path parameters `knots` (M,)
/// evaluated at `a` (K,) with rates `a_dot` (K,) and accelerations `a_ddot` (K,).
#[pyfunction]
fn resample_path<'py>(
    py: Python<'py>,
    knots: PyReadonlyArray1<'py, f64>,
    q: PyReadonlyArray2<'py, f64>,
    a: PyReadonlyArray1<'py, f64>,
    a_dot: PyReadonlyArray1<'py, f64>,
    a_ddot: PyReadonlyArray1<'py, f64>,
) -> BindResult<Triple<'py>> {
    let rows = joint_rows("q", &q)?;
    let (knots, a, ad, add) = (
        knots.as_array().to_vec(),
        a.as_array().to_vec(),
        a_dot.as_array().to_vec(),
        a_ddot.as_array().to_vec(),
    );
    let r = py.detach(|| core_resample(&knots, &rows, &a, &ad, &add))?;
    let k = a.len();
    let to = |v: Vec<f64>| Array2::from_shape_vec((k, 6), v).expect("6 values a sample");
    Ok((
        to(r.q_rad).into_pyarray(py),
        to(r.qd_rad_s).into_pyarray(py),
        to(r.qdd_rad_s2).into_pyarray(py),
    ))
}

/// The joint path `q` (M, 6) at path parameters `knots` (M,) re-timed on the executing
/// trajectory's law scaled onto it (`a = (p − p_begin)·scale`, `ȧ = ṗ·scale`, `ä = p̈·scale`,
/// each (K,)): `(q, qd, qdd)`, each (K, 6), or None when a sample breaks the joint velocity
/// or acceleration limits (6,) each.
#[pyfunction]
#[allow(clippy::too_many_arguments)]
#[pyo3(signature = (knots, q, p, p_dot, p_ddot, p_begin, scale, velocity_rad_s, acceleration_rad_s2))]
fn resample_within_limits<'py>(
    py: Python<'py>,
    knots: PyReadonlyArray1<'py, f64>,
    q: PyReadonlyArray2<'py, f64>,
    p: PyReadonlyArray1<'py, f64>,
    p_dot: PyReadonlyArray1<'py, f64>,
    p_ddot: PyReadonlyArray1<'py, f64>,
    p_begin: f64,
    scale: f64,
    velocity_rad_s: PyReadonlyArray1<'py, f64>,
    acceleration_rad_s2: PyReadonlyArray1<'py, f64>,
) -> BindResult<Option<Triple<'py>>> {
    let (vmax, amax) = (
        six("velocity_rad_s", &velocity_rad_s)?,
        six("acceleration_rad_s2", &acceleration_rad_s2)?,
    );
    let rows = joint_rows("q", &q)?;
    let (knots, p, pd, pdd) = (
        knots.as_array(),
        p.as_array(),
        p_dot.as_array(),
        p_ddot.as_array(),
    );
    let owned;
    let slices = match (
        knots.as_slice(),
        p.as_slice(),
        pd.as_slice(),
        pdd.as_slice(),
    ) {
        (Some(k), Some(a), Some(b), Some(c)) => (k, a, b, c),
        _ => {
            owned = (knots.to_vec(), p.to_vec(), pd.to_vec(), pdd.to_vec());
            (&owned.0[..], &owned.1[..], &owned.2[..], &owned.3[..])
        }
    };
    let (k, a, b, c) = slices;
    let r = py.detach(|| -> Result<_, Error> {
        resample_scaled_within(k, &rows, a, b, c, p_begin, scale, &vmax, &amax)
    })?;
    let Some(r) = r else { return Ok(None) };
    let n = r.q_rad.len() / 6;
    let to = |v: Vec<f64>| Array2::from_shape_vec((n, 6), v).expect("6 values a sample");
    Ok(Some((
        to(r.q_rad).into_pyarray(py),
        to(r.qd_rad_s).into_pyarray(py),
        to(r.qdd_rad_s2).into_pyarray(py),
    )))
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(resample_path, m)?)?;
    m.add_function(wrap_pyfunction!(resample_within_limits, m)?)
}
