//! `backstroke._core`: the PyO3 bindings of `backstroke-core`.
//!
//! Thin by design: each wrapper takes numpy arrays without copying, releases the GIL around
//! the core call, and returns new arrays. Errors go through [`errors::BindError`], so every
//! wrapper can use `?` on both core and Python errors. One file a pipeline stage.

use pyo3::prelude::*;

mod camera;
mod errors;
mod joints;
mod kinematics;
mod link_chain;
mod replan_path;
mod resample;
mod scene;
mod splice;
mod stroke;
mod surface;
mod timing;

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    camera::register(m)?;
    stroke::register(m)?;
    surface::register(m)?;
    scene::register(m)?;
    kinematics::register(m)?;
    link_chain::register(m)?;
    replan_path::register(m)?;
    resample::register(m)?;
    splice::register(m)?;
    timing::register(m)?;
    Ok(())
}
