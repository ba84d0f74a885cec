//! Checks of values handed to the core: coordinates and joint angles finite and of a
//! plausible size, parameters positive or not negative — each failing with the
//! [`Error`] that names the value (re-exported from [`crate::error`]).

use crate::error::{Error, Result};

/// Largest coordinate magnitude (m) accepted for points, mesh vertices and pose translations
/// in the robot's world: a work cell is metres across; 1 km is far beyond any of it.
pub const MAX_COORDINATE_M: f64 = 1.0e3;

/// Checks that every coordinate of a point is finite and within [`MAX_COORDINATE_M`].
pub fn coordinates(what: &'static str, index: usize, link: Option<usize>, p: &[f64]) -> Result<()> {
    match p.iter().find(|v| !within(**v, MAX_COORDINATE_M)) {
        Some(&value) => Err(Error::Coordinate {
            what,
            index,
            link,
            value,
        }),
        None => Ok(()),
    }
}

/// Whether `v` is finite and `|v| ≤ limit` (false for NaN).
pub fn within(v: f64, limit: f64) -> bool {
    v.is_finite() && v.abs() <= limit
}

/// Largest joint angle magnitude (rad) accepted: beyond it an angle is a unit mistake or
/// garbage, and its turns are lost to rounding.
pub const MAX_ANGLE_RAD: f64 = 1.0e3;

/// Checks that every joint angle of configuration `index` is finite and within
/// [`MAX_ANGLE_RAD`].
pub fn joint_angles(index: usize, q: &[f64]) -> Result<()> {
    match q.iter().position(|v| !within(*v, MAX_ANGLE_RAD)) {
        Some(joint) => Err(Error::NonFiniteJoint {
            index,
            joint,
            value: q[joint],
        }),
        None => Ok(()),
    }
}

/// Checks that `value` is finite and strictly positive.
pub(crate) fn positive(name: &'static str, value: f64) -> Result<f64> {
    if value.is_finite() && value > 0.0 {
        Ok(value)
    } else {
        Err(Error::InvalidParameter {
            name,
            value,
            reason: "must be finite and > 0",
        })
    }
}

/// Checks that `value` is finite and not negative.
pub(crate) fn non_negative(name: &'static str, value: f64) -> Result<f64> {
    if value.is_finite() && value >= 0.0 {
        Ok(value)
    } else {
        Err(Error::InvalidParameter {
            name,
            value,
            reason: "must be finite and >= 0",
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::error::ErrorKind;

    #[test]
    fn coordinates_refuse_non_finite_and_absurd() {
        assert!(coordinates("p", 0, None, &[0.0, -999.0, 1000.0]).is_ok());
        for bad in [f64::NAN, f64::INFINITY, 1e17, -1e300] {
            let e = coordinates("points", 4, None, &[0.0, bad, 0.0]).unwrap_err();
            assert_eq!(e.kind(), ErrorKind::Input);
            assert!(
                e.to_string().starts_with("points[4] holds the coordinate"),
                "{e}"
            );
        }
    }
}
