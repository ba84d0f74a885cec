//! Bindings of `backstroke_core::camera`: depth frames in, point images out.

use backstroke_core::camera::{deproject_frame_into, DepthRange, DepthView, Intrinsics};
use backstroke_core::Error;
use numpy::{PyArray3, PyArrayMethods, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::prelude::*;

use crate::errors::BindResult;

/// `(width, height, fx, fy, ppx, ppy)` as the Python `Intrinsics` passes them.
pub type IntrinsicsTuple = (usize, usize, f64, f64, f64, f64);

pub fn intrinsics(t: IntrinsicsTuple) -> BindResult<Intrinsics> {
    Ok(Intrinsics::new(t.0, t.1, t.2, t.3, t.4, t.5)?)
}

/// A borrowed depth frame of either dtype the core reads.
pub enum DepthArray<'py> {
    Raw(PyReadonlyArray2<'py, u16>),
    Metres(PyReadonlyArray2<'py, f32>),
}

impl<'py> DepthArray<'py> {
    pub fn extract(obj: &Bound<'py, PyAny>) -> BindResult<Self> {
        if let Ok(a) = obj.extract::<PyReadonlyArray2<'py, u16>>() {
            return Ok(DepthArray::Raw(a));
        }
        if let Ok(a) = obj.extract::<PyReadonlyArray2<'py, f32>>() {
            return Ok(DepthArray::Metres(a));
        }
        Err(Error::Shape {
            what: "depth",
            expected: "a 2-D numpy array of uint16 (raw units) or float32 (metres)".into(),
            got: describe(obj),
        }
        .into())
    }

    pub fn view(&self, depth_scale: f64) -> DepthView<'_> {
        match self {
            DepthArray::Raw(a) => DepthView::Raw {
                data: a.as_array(),
                depth_scale,
            },
            DepthArray::Metres(a) => DepthView::Metres(a.as_array()),
        }
    }
}

fn describe(obj: &Bound<'_, PyAny>) -> String {
    match obj.cast::<numpy::PyUntypedArray>() {
        Ok(a) => format!("{}-D array of {}", a.ndim(), a.dtype()),
        Err(_) => "an object that is not a numpy array".into(),
    }
}

/// Back-projects a depth frame to an (H, W, 3) float32 image of camera-frame points (m).
#[pyfunction(name = "deproject")]
#[pyo3(signature = (depth, intrinsics, depth_scale, min_depth_m, max_depth_m))]
fn py_deproject<'py>(
    py: Python<'py>,
    depth: &Bound<'py, PyAny>,
    intrinsics: IntrinsicsTuple,
    depth_scale: f64,
    min_depth_m: f64,
    max_depth_m: f64,
) -> BindResult<Bound<'py, PyArray3<f32>>> {
    let k = self::intrinsics(intrinsics)?;
    let depth = DepthArray::extract(depth)?;
    let view = depth.view(depth_scale);
    let range = DepthRange {
        min_m: min_depth_m,
        max_m: max_depth_m,
    };
    // numpy owns the output: its allocator backs large arrays with huge pages, so the fresh
    // 4.9 MB of an 848×480 frame costs a handful of page faults instead of ~1,200.
    let out = unsafe { PyArray3::<f32>::new(py, [k.height, k.width, 3], false) };
    {
        // SAFETY: `out` is new, C-contiguous (`new(.., false)`) and not shared with anything
        // yet, so its `h·w·3` floats may be viewed as one exclusive slice; the slice is of
        // MaybeUninit (never a reference to uninitialised f32), and every element is written
        // before Python can read it.
        let buf = unsafe {
            std::slice::from_raw_parts_mut(
                out.data().cast::<std::mem::MaybeUninit<f32>>(),
                k.height * k.width * 3,
            )
        };
        py.detach(|| deproject_frame_into(view, &k, range, buf))?;
    }
    Ok(out)
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(py_deproject, m)?)
}
