//! How long the last planning call spent in the core itself, for the benches' glue figure.
//!
//! `plan_stroke` / `plan_surface_stroke` time their core call (the pure Rust planner, GIL
//! released) and keep it here, so `benches/bench_surface.py` can subtract exactly the core's
//! share of one API call: the rest — argument parsing, checks, the result's arrays and dict,
//! the Python wrapper — is the glue.

use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Instant;

use pyo3::prelude::*;

/// Nanoseconds of the last timed core call (any thread).
static LAST_CORE_NS: AtomicU64 = AtomicU64::new(0);

/// Runs `f`, keeping its wall time as the last core call's.
pub fn timed<T>(f: impl FnOnce() -> T) -> T {
    let t0 = Instant::now();
    let out = f();
    let ns = u64::try_from(t0.elapsed().as_nanos()).unwrap_or(u64::MAX);
    LAST_CORE_NS.store(ns, Ordering::Relaxed);
    out
}

/// Seconds the last `plan_stroke` / `plan_surface_stroke` call spent in the core planner
/// (inside the binding, GIL released; 0.0 before the first call).
#[pyfunction(name = "last_core_call_s")]
fn py_last_core_call_s() -> f64 {
    LAST_CORE_NS.load(Ordering::Relaxed) as f64 * 1e-9
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(py_last_core_call_s, m)?)?;
    Ok(())
}
