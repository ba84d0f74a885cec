//! Bindings of `backstroke_core::splice`: a re-planned joint trajectory spliced into the
//! executing one, and the check of the blend window, the GIL released.

use backstroke_core::splice::{
    blend_excess as core_excess, splice as core_splice, splice_within_limits as core_within,
    BlendLimits, Motion, SpliceOutcome, Spliced,
};
use backstroke_core::Error;
use ndarray::Array2;
use numpy::{IntoPyArray, PyArray2, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::prelude::*;

use crate::errors::BindResult;
use crate::joints::six;
use crate::kinematics::PyUrKinematics;

/// `(q, q̇, q̈)`, each (M, 6), from the splice sample on.
type In<'py> = (
    PyReadonlyArray2<'py, f64>,
    PyReadonlyArray2<'py, f64>,
    PyReadonlyArray2<'py, f64>,
);
type Out<'py> = (
    Bound<'py, PyArray2<f64>>,
    Bound<'py, PyArray2<f64>>,
    Bound<'py, PyArray2<f64>>,
);

fn flat<'a>(what: &'static str, a: &'a PyReadonlyArray2<'_, f64>) -> Result<&'a [f64], Error> {
    let shape = a.as_array().shape().to_vec();
    if shape.len() != 2 || shape[1] != 6 {
        return Err(Error::Shape {
            what,
            expected: "(M, 6)".into(),
            got: format!("{shape:?}"),
        });
    }
    a.as_slice().map_err(|_| Error::Shape {
        what,
        expected: "a C-contiguous (M, 6) array".into(),
        got: "a strided view".into(),
    })
}

fn motion<'a>(what: &'static str, m: &'a In<'_>) -> Result<Motion<'a>, Error> {
    Motion::new(
        what,
        flat(what, &m.0)?,
        flat(what, &m.1)?,
        flat(what, &m.2)?,
    )
}

fn limits(
    velocity_rad_s: &PyReadonlyArray1<'_, f64>,
    acceleration_rad_s2: &PyReadonlyArray1<'_, f64>,
    max_tcp_speed_mps: f64,
) -> Result<BlendLimits, Error> {
    Ok(BlendLimits {
        velocity_rad_s: six("velocity_rad_s", velocity_rad_s)?,
        acceleration_rad_s2: six("acceleration_rad_s2", acceleration_rad_s2)?,
        max_tcp_speed_mps,
    })
}

fn arrays<'py>(py: Python<'py>, s: Spliced) -> Out<'py> {
    let m = s.q_rad.len() / 6;
    let to = |v: Vec<f64>| {
        Array2::from_shape_vec((m, 6), v)
            .expect("6 values a sample")
            .into_pyarray(py)
    };
    (to(s.q_rad), to(s.qd_rad_s), to(s.qdd_rad_s2))
}

/// `new` (M, 6) ×3 spliced into `old` (from the splice sample on) with a quintic blend of
/// `blend_s`; with `target` (the plan `old` is blending into, as long as `new` and `old`)
/// the change `new − target` is ramped in on top of `old`.
#[pyfunction]
#[pyo3(signature = (old, new, target, dt_s, blend_s))]
fn splice_blend<'py>(
    py: Python<'py>,
    old: In<'py>,
    new: In<'py>,
    target: Option<In<'py>>,
    dt_s: f64,
    blend_s: f64,
) -> BindResult<Out<'py>> {
    let (o, n) = (motion("old", &old)?, motion("new", &new)?);
    let t = target.as_ref().map(|t| motion("target", t)).transpose()?;
    let s = py.detach(|| core_splice(o, n, t, dt_s, blend_s))?;
    Ok(arrays(py, s))
}

/// The blend window's excess (joint velocity / limit, joint acceleration / limit, TCP speed
/// / ceiling) of a spliced trajectory (M, 6) ×3: the first `blend_s` plus one sample.
#[pyfunction]
#[allow(clippy::too_many_arguments)]
#[pyo3(signature = (spliced, dt_s, blend_s, kinematics, velocity_rad_s, acceleration_rad_s2, max_tcp_speed_mps))]
fn blend_excess<'py>(
    py: Python<'py>,
    spliced: In<'py>,
    dt_s: f64,
    blend_s: f64,
    kinematics: PyRef<'py, PyUrKinematics>,
    velocity_rad_s: PyReadonlyArray1<'py, f64>,
    acceleration_rad_s2: PyReadonlyArray1<'py, f64>,
    max_tcp_speed_mps: f64,
) -> BindResult<(f64, f64, f64)> {
    let s = motion("spliced", &spliced)?;
    let lim = limits(&velocity_rad_s, &acceleration_rad_s2, max_tcp_speed_mps)?;
    let arm = kinematics.arm();
    let [v, a, tcp] = py.detach(|| core_excess(s, dt_s, blend_s, &arm, &lim));
    Ok((v, a, tcp))
}

/// `(outcome, arrays, seconds, excess)` of splicing `new` into `old` with the shortest blend
/// from `blend_s` up to `max_blend_s` that keeps the limits: `"spliced"` with the (M, 6) ×3
/// arrays and the blend used; `"no_room"` (None, the time left); `"over_limits"` (None, the
/// longest blend tried, its excess).
#[pyfunction]
#[allow(clippy::too_many_arguments, clippy::type_complexity)]
#[pyo3(signature = (old, new, target, dt_s, blend_s, max_blend_s, kinematics, velocity_rad_s, acceleration_rad_s2, max_tcp_speed_mps))]
fn splice_within_limits<'py>(
    py: Python<'py>,
    old: In<'py>,
    new: In<'py>,
    target: Option<In<'py>>,
    dt_s: f64,
    blend_s: f64,
    max_blend_s: f64,
    kinematics: PyRef<'py, PyUrKinematics>,
    velocity_rad_s: PyReadonlyArray1<'py, f64>,
    acceleration_rad_s2: PyReadonlyArray1<'py, f64>,
    max_tcp_speed_mps: f64,
) -> BindResult<(&'static str, Option<Out<'py>>, f64, (f64, f64, f64))> {
    let (o, n) = (motion("old", &old)?, motion("new", &new)?);
    let t = target.as_ref().map(|t| motion("target", t)).transpose()?;
    let lim = limits(&velocity_rad_s, &acceleration_rad_s2, max_tcp_speed_mps)?;
    let arm = kinematics.arm();
    let outcome = py.detach(|| core_within(o, n, t, dt_s, blend_s, max_blend_s, &arm, &lim))?;
    Ok(match outcome {
        SpliceOutcome::Spliced(s) => {
            let b = s.blend_s;
            ("spliced", Some(arrays(py, s)), b, (0.0, 0.0, 0.0))
        }
        SpliceOutcome::NoRoom { left_s } => ("no_room", None, left_s, (0.0, 0.0, 0.0)),
        SpliceOutcome::OverLimits {
            max_blend_s,
            excess: [v, a, tcp],
        } => ("over_limits", None, max_blend_s, (v, a, tcp)),
    })
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(splice_blend, m)?)?;
    m.add_function(wrap_pyfunction!(blend_excess, m)?)?;
    m.add_function(wrap_pyfunction!(splice_within_limits, m)?)
}
