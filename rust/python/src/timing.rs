//! How long the last planning call spent in the binding and in the core planner, for the
//! benches' glue figures.
//!
//! `plan_stroke` / `plan_surface_stroke` time their whole body (after PyO3 has parsed the
//! arguments: the checks, the core call, the result's arrays and dict) and, inside it, the
//! pure Rust planner (GIL released), and keep both here. `benches/bench_surface.py` subtracts
//! them from one API call's time: API − call is the Python wrapper's glue (argument parsing
//! counted there), call − core the binding's.

use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Instant;

use pyo3::prelude::*;

/// Nanoseconds of the last timed binding body (any thread).
static LAST_CALL_NS: AtomicU64 = AtomicU64::new(0);
/// Nanoseconds of the last timed core planner call (any thread).
static LAST_CORE_NS: AtomicU64 = AtomicU64::new(0);

fn timed_into<T>(slot: &AtomicU64, f: impl FnOnce() -> T) -> T {
    let t0 = Instant::now();
    let out = f();
    let ns = u64::try_from(t0.elapsed().as_nanos()).unwrap_or(u64::MAX);
    slot.store(ns, Ordering::Relaxed);
    out
}

/// Runs the core planner `f`, keeping its wall time.
pub fn core<T>(f: impl FnOnce() -> T) -> T {
    timed_into(&LAST_CORE_NS, f)
}

/// Times a binding's body from its creation to its drop (the end of the body, on any path).
pub struct CallTimer(Instant);

impl CallTimer {
    pub fn start() -> Self {
        Self(Instant::now())
    }
}

impl Drop for CallTimer {
    fn drop(&mut self) {
        let ns = u64::try_from(self.0.elapsed().as_nanos()).unwrap_or(u64::MAX);
        LAST_CALL_NS.store(ns, Ordering::Relaxed);
    }
}

/// `(call_s, core_s)` of the last `plan_stroke` / `plan_surface_stroke`: seconds in the
/// binding's body (after argument parsing) and, inside it, in the core planner (0.0 before the
/// first call).
#[pyfunction(name = "last_call_s")]
fn py_last_call_s() -> (f64, f64) {
    let s = |a: &AtomicU64| a.load(Ordering::Relaxed) as f64 * 1e-9;
    (s(&LAST_CALL_NS), s(&LAST_CORE_NS))
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(py_last_call_s, m)?)?;
    Ok(())
}
