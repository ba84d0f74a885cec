//! Bindings of `backstroke_core::link_chain`: an arm's link poses from its joint angles (the
//! self-filter's per-frame FK), built once, posed per call with the GIL released.

use backstroke_core::link_chain::{ChainStep, LinkChain};
use backstroke_core::Error;
use nalgebra::{Matrix4, Vector3};
use numpy::{PyArray3, PyArrayMethods, PyReadonlyArray1, PyReadonlyArray2, PyReadonlyArray3};
use pyo3::prelude::*;

use crate::errors::BindResult;
use crate::stroke::matrix4;

fn index(i: i64) -> Option<usize> {
    usize::try_from(i).ok()
}

/// The link chain of `backstroke.arm_shapes.ArmShapes`: steps in order (parents first), each
/// `parents[i]` (−1: the URDF's root), `origins[i]` (4, 4), `joints[i]` (arm joint 0–5, −1
/// fixed) and `records[i]` (output link, −1 none); `axes` (6, 3) each arm joint's axis in its
/// own frame; `t_base_root` (4, 4); `links` output links.
#[pyclass(frozen, module = "backstroke._core", name = "LinkChain")]
pub struct PyLinkChain {
    chain: LinkChain,
}

#[pymethods]
impl PyLinkChain {
    #[new]
    #[pyo3(signature = (parents, origins, joints, records, axes, t_base_root, links))]
    fn new(
        parents: Vec<i64>,
        origins: PyReadonlyArray3<'_, f64>,
        joints: Vec<i64>,
        records: Vec<i64>,
        axes: PyReadonlyArray2<'_, f64>,
        t_base_root: PyReadonlyArray2<'_, f64>,
        links: usize,
    ) -> BindResult<Self> {
        let (o, a) = (origins.as_array(), axes.as_array());
        let n = parents.len();
        if o.shape() != [n, 4, 4] || joints.len() != n || records.len() != n || a.shape() != [6, 3]
        {
            return Err(Error::Shape {
                what: "link chain",
                expected: "n parents, joints and records, (n, 4, 4) origins, (6, 3) axes".into(),
                got: format!(
                    "{n} / {} / {}, {:?}, {:?}",
                    joints.len(),
                    records.len(),
                    o.shape(),
                    a.shape()
                ),
            }
            .into());
        }
        let steps = (0..n)
            .map(|i| ChainStep {
                parent: index(parents[i]),
                origin: Matrix4::from_fn(|r, c| o[(i, r, c)]),
                joint: index(joints[i]),
                record: index(records[i]),
            })
            .collect();
        let axes = std::array::from_fn(|j| Vector3::new(a[(j, 0)], a[(j, 1)], a[(j, 2)]));
        let root = matrix4("t_base_root", t_base_root.as_array())?;
        Ok(Self {
            chain: LinkChain::new(steps, axes, root, links)?,
        })
    }

    /// The output links' poses (L, 4, 4) in the base frame at joint angles `q_rad` (6,).
    fn poses<'py>(
        &self,
        py: Python<'py>,
        q_rad: PyReadonlyArray1<'py, f64>,
    ) -> BindResult<Bound<'py, PyArray3<f64>>> {
        let q = q_rad.as_array();
        if q.len() != 6 || q.iter().any(|v| !v.is_finite()) {
            return Err(Error::Shape {
                what: "q_rad",
                expected: "(6,) finite joint angles".into(),
                got: format!("{:?}", q.to_vec()),
            }
            .into());
        }
        let q: [f64; 6] = std::array::from_fn(|j| q[j]);
        let out = PyArray3::<f64>::zeros(py, [self.chain.links(), 4, 4], false);
        {
            // SAFETY: the array is new, C-contiguous and not shared with anything yet.
            let buf = unsafe { out.as_slice_mut() }.expect("a new array is contiguous");
            let chain = &self.chain;
            py.detach(|| {
                for (pose, dst) in chain.poses(&q).iter().zip(buf.chunks_exact_mut(16)) {
                    for r in 0..4 {
                        for c in 0..4 {
                            dst[4 * r + c] = pose[(r, c)];
                        }
                    }
                }
            });
        }
        Ok(out)
    }
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyLinkChain>()
}
