//! Argument checks shared by the joint-space bindings (re-timing, splicing).

use backstroke_core::Error;
use numpy::{PyReadonlyArray1, PyReadonlyArray2};

/// The six values of a per-joint array (6,), or a shape error naming `what`.
pub(crate) fn six(what: &'static str, a: &PyReadonlyArray1<'_, f64>) -> Result<[f64; 6], Error> {
    let v = a.as_array();
    if v.len() != 6 {
        return Err(Error::Shape {
            what,
            expected: "(6,)".into(),
            got: format!("{:?}", v.shape()),
        });
    }
    Ok(std::array::from_fn(|j| v[j]))
}

/// The rows of a joint path (M, 6), or a shape error naming `what`.
pub(crate) fn joint_rows(
    what: &'static str,
    q: &PyReadonlyArray2<'_, f64>,
) -> Result<Vec<[f64; 6]>, Error> {
    let qv = q.as_array();
    if qv.ncols() != 6 {
        return Err(Error::Shape {
            what,
            expected: "(M, 6)".into(),
            got: format!("{:?}", qv.shape()),
        });
    }
    Ok(qv
        .rows()
        .into_iter()
        .map(|r| [r[0], r[1], r[2], r[3], r[4], r[5]])
        .collect())
}
