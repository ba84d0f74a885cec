//! Kinematics of Universal Robots' arms (UR3e, UR5e, UR10e, …): the model derived from the
//! URDF's joint origins ([`ur`]), closed-form inverse kinematics with all solutions and
//! explicit singularity handling ([`ik`]), the arm with its limits and TCP ([`arm`]), and joint
//! paths that stay on one branch through a whole stroke ([`path`]).
//!
//! Frames: every pose is "in the base frame" as the UR controller reports it (`base` in UR's
//! descriptions, the DH base frame). The flange is `tool0` (z out of the flange); the TCP is
//! `T_flange_tcp` on top of it. Angles in radians, lengths in metres.
//!
//! ```
//! use backstroke_core::kinematics::{Dh, JointLimits, UrArm, UrParams};
//! // UR3e, from UR's published DH parameters.
//! let dh = Dh { d1: 0.15185, a2: -0.24355, a3: -0.2132, d4: 0.13105, d5: 0.08535, d6: 0.0921 };
//! let arm = UrArm::new(UrParams::new(dh, JointLimits::ur_e_series()).unwrap());
//! let q = [0.3, -1.9, 1.4, -1.1, -1.57, 0.2];
//! let pose = arm.fk(&q);
//! let solutions = arm.ik_all(&pose, 0, None).unwrap();
//! assert!(solutions.iter().any(|(_, s)| {
//!     s.iter().zip(&q).all(|(a, b)| (a - b).abs() < 1e-9)
//! }));
//! ```

pub mod arm;
mod branches;
pub mod ik;
pub mod path;
mod trig;
pub mod ur;

pub use arm::{pose_from_matrix, IkConfig, UrArm};
pub use ik::{Branch, IkSolutions, Miss, MAX_SOLUTIONS};
pub use path::{solve_path, PathConfig};
pub use ur::{ChainJoint, Dh, JointChain, JointLimits, UrParams};

/// One configuration of the six joints (rad), base joint first.
pub type Joints = [f64; 6];

/// Angle wrapped into (−π, π].
#[inline]
pub(crate) fn wrap_angle(a: f64) -> f64 {
    use std::f64::consts::{PI, TAU};
    if a > -PI && a <= PI {
        return a;
    }
    let w = if a.abs() < 1e15 {
        a - TAU * trig::round_to_int(a / TAU) as f64
    } else {
        (a + PI).rem_euclid(TAU) - PI // also passes NaN and ±inf through as NaN
    };
    // Rounding can land on the wrong side of ±π; UR angles conventionally keep +π.
    if w <= -PI {
        w + TAU
    } else if w > PI {
        w - TAU
    } else {
        w
    }
}

#[cfg(test)]
mod tests {
    use super::wrap_angle;
    use std::f64::consts::PI;

    #[test]
    fn wraps_into_half_open_interval() {
        for (a, want) in [
            (0.0, 0.0),
            (PI, PI),
            (-PI, PI),
            (3.0 * PI, PI),
            (-0.5, -0.5),
            (7.0, 7.0 - 2.0 * PI),
        ] {
            assert!(
                (wrap_angle(a) - want).abs() < 1e-12,
                "{a} -> {}",
                wrap_angle(a)
            );
        }
    }
}
