//! The UR arm model: DH parameters derived from (and checked against) a URDF's joint origins,
//! joint limits, and closed-form forward kinematics.
//!
//! UR's DH convention, per joint `i`: `A_i = Rz(q_i) · Tz(d_i) · Tx(a_i) · Rx(α_i)` with
//! `α = (π/2, 0, 0, π/2, −π/2, 0)`, `a = (0, a2, a3, 0, 0, 0)`, `d = (d1, 0, 0, d4, d5, d6)`.
//! Since `Rz` and `Tz` commute, the URDF joint origins that reproduce it are
//! `Tz(d1)`, `Rx(π/2)`, `Tx(a2)`, `T(a3, 0, d4)`, `Rx(π/2)·T(0, −d5, 0)`-shaped,
//! `Rx(−π/2)·T(0, d6, 0)`-shaped, each followed by a rotation about its +z axis: exactly the
//! layout of UR's own descriptions. [`UrParams::from_chain`] reads the six numbers off those
//! origins and refuses any chain that deviates from that shape.

use nalgebra::{IsometryMatrix3, Matrix3, Matrix4, Rotation3, Translation3, Vector3};
use std::f64::consts::{FRAC_PI_2, PI, TAU};

use super::trig::sin_cos_lanes;
use super::Joints;
use crate::error::{Error, Result};

/// Largest deviation accepted between a URDF joint origin and the UR shape it must have
/// (metres for translations, matrix entries for rotations).
pub const STRUCTURE_TOLERANCE: f64 = 1e-7;

/// UR's six DH lengths (metres); the twists α are fixed by the UR design.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Dh {
    /// Height of the shoulder above the base (m).
    pub d1: f64,
    /// Upper-arm length (m; negative in UR's convention).
    pub a2: f64,
    /// Forearm length (m; negative in UR's convention).
    pub a3: f64,
    /// Lateral offset from the shoulder plane to wrist 1 (m).
    pub d4: f64,
    /// Wrist 1 to wrist 2 (m).
    pub d5: f64,
    /// Wrist 2 to the flange (m).
    pub d6: f64,
}

/// Joint limits of the six joints.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointLimits {
    /// Lower position limit per joint (rad).
    pub lower_rad: Joints,
    /// Upper position limit per joint (rad).
    pub upper_rad: Joints,
    /// Speed limit per joint (rad/s).
    pub velocity_rad_s: Joints,
}

impl JointLimits {
    /// Checks that every lower limit is below its upper limit and speeds are positive.
    pub fn new(lower_rad: Joints, upper_rad: Joints, velocity_rad_s: Joints) -> Result<Self> {
        for j in 0..6 {
            let (lo, hi) = (lower_rad[j], upper_rad[j]);
            if !(lo.is_finite() && hi.is_finite() && lo < hi) {
                return Err(Error::RobotModel {
                    reason: format!(
                        "joint {j}: limits [{lo}, {hi}] rad are not a finite interval with lower < upper"
                    ),
                });
            }
            let v = velocity_rad_s[j];
            if !(v.is_finite() && v > 0.0) {
                return Err(Error::RobotModel {
                    reason: format!("joint {j}: velocity limit {v} rad/s must be finite and > 0"),
                });
            }
        }
        Ok(Self {
            lower_rad,
            upper_rad,
            velocity_rad_s,
        })
    }

    /// The e-Series defaults: ±2π on every joint but the elbow (±π); 180°/s on base, shoulder
    /// and elbow, 360°/s on the wrists (the UR3e's; UR5e/UR10e are slower, load their URDF).
    pub fn ur_e_series() -> Self {
        Self {
            lower_rad: [-TAU, -TAU, -PI, -TAU, -TAU, -TAU],
            upper_rad: [TAU, TAU, PI, TAU, TAU, TAU],
            velocity_rad_s: [PI, PI, PI, TAU, TAU, TAU],
        }
    }
}

/// One revolute joint of the chain, as the URDF gives it.
#[derive(Debug, Clone, PartialEq)]
pub struct ChainJoint {
    /// The URDF joint name (for error messages).
    pub name: String,
    /// Pose of the joint frame in the previous joint's child link (for the first joint: in
    /// the `base` frame), fixed joints in between folded in.
    pub origin: Matrix4<f64>,
    /// Rotation axis in the joint frame.
    pub axis: Vector3<f64>,
}

/// The six revolute joints from `base` to the flange, as read from a URDF.
#[derive(Debug, Clone, PartialEq)]
pub struct JointChain {
    /// Base joint first.
    pub joints: Vec<ChainJoint>,
    /// Pose of the flange (`tool0`) in the last joint's child link.
    pub t_last_flange: Matrix4<f64>,
}

/// A UR arm's geometry and limits: what FK and IK need.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct UrParams {
    /// The DH lengths.
    pub dh: Dh,
    /// Joint limits.
    pub limits: JointLimits,
}

fn rot_x(angle: f64) -> Matrix3<f64> {
    *Rotation3::from_axis_angle(&Vector3::x_axis(), angle).matrix()
}

/// What a UR joint origin must look like: its rotation, and which translation components
/// must be zero (the others are DH lengths).
struct Shape {
    rotation: Matrix3<f64>,
    rotation_text: &'static str,
    zero: [bool; 3],
}

fn shapes() -> [Shape; 6] {
    let id = Matrix3::identity();
    [
        Shape {
            rotation: id,
            rotation_text: "none",
            zero: [true, true, false],
        },
        Shape {
            rotation: rot_x(FRAC_PI_2),
            rotation_text: "+90° about x",
            zero: [true, true, true],
        },
        Shape {
            rotation: id,
            rotation_text: "none",
            zero: [false, true, true],
        },
        Shape {
            rotation: id,
            rotation_text: "none",
            zero: [false, true, false],
        },
        Shape {
            rotation: rot_x(FRAC_PI_2),
            rotation_text: "+90° about x",
            zero: [true, false, true],
        },
        Shape {
            rotation: rot_x(-FRAC_PI_2),
            rotation_text: "−90° about x",
            zero: [true, false, true],
        },
    ]
}

/// `(sin, cos)` of what the flange pose depends on: `q1`, `q2`, `q2+q3`, `q2+q3+q4`, `q5`, `q6`.
#[derive(Debug, Clone, Copy)]
pub(crate) struct FkTrig {
    pub sc1: (f64, f64),
    pub sc2: (f64, f64),
    pub sc23: (f64, f64),
    pub sc234: (f64, f64),
    pub sc5: (f64, f64),
    pub sc6: (f64, f64),
}

impl UrParams {
    /// The model from DH lengths; refuses non-finite lengths and zero arm links (`a2`, `a3`).
    pub fn new(dh: Dh, limits: JointLimits) -> Result<Self> {
        let all = [dh.d1, dh.a2, dh.a3, dh.d4, dh.d5, dh.d6];
        if all.iter().any(|v| !v.is_finite()) {
            return Err(Error::RobotModel {
                reason: format!("DH lengths must be finite, got {all:?}"),
            });
        }
        if dh.a2.abs() < 1e-6 || dh.a3.abs() < 1e-6 {
            return Err(Error::RobotModel {
                reason: format!(
                    "upper arm (a2 = {}) and forearm (a3 = {}) must both have length",
                    dh.a2, dh.a3
                ),
            });
        }
        let limits = JointLimits::new(limits.lower_rad, limits.upper_rad, limits.velocity_rad_s)?;
        Ok(Self { dh, limits })
    }

    /// Derives the DH lengths from a URDF's joint chain, after checking that every joint is
    /// revolute about +z and every origin has the UR shape (see the module docs).
    pub fn from_chain(chain: &JointChain, limits: JointLimits) -> Result<Self> {
        if chain.joints.len() != 6 {
            return Err(Error::RobotModel {
                reason: format!(
                    "a UR arm has 6 revolute joints from base to flange, this chain has {}",
                    chain.joints.len()
                ),
            });
        }
        let mut t = [[0.0; 3]; 6];
        for (j, (joint, shape)) in chain.joints.iter().zip(shapes()).enumerate() {
            let name = &joint.name;
            let m = &joint.origin;
            if m.iter().any(|v| !v.is_finite()) {
                return Err(Error::RobotModel {
                    reason: format!("joint {j} ({name}): origin holds non-finite numbers"),
                });
            }
            let n = joint.axis.norm();
            if n.is_nan()
                || n <= 0.0
                || (joint.axis / n - Vector3::z()).amax() > STRUCTURE_TOLERANCE
            {
                return Err(Error::RobotModel {
                    reason: format!(
                        "joint {j} ({name}): axis {:?} must be +z (0 0 1) as in a UR arm",
                        joint.axis.as_slice()
                    ),
                });
            }
            let r: Matrix3<f64> = m.fixed_view::<3, 3>(0, 0).into_owned();
            let dev = (r - shape.rotation).amax();
            if dev > STRUCTURE_TOLERANCE {
                return Err(Error::RobotModel {
                    reason: format!(
                        "joint {j} ({name}): origin rotation must be {} in a UR arm (off by {dev:.3e}); not a UR-shaped chain",
                        shape.rotation_text
                    ),
                });
            }
            for c in 0..3 {
                t[j][c] = m[(c, 3)];
                if shape.zero[c] && m[(c, 3)].abs() > STRUCTURE_TOLERANCE {
                    return Err(Error::RobotModel {
                        reason: format!(
                            "joint {j} ({name}): origin {} = {:.6} m must be 0 in a UR arm; not a UR-shaped chain",
                            ["x", "y", "z"][c],
                            m[(c, 3)]
                        ),
                    });
                }
            }
        }
        let f = &chain.t_last_flange;
        let dev = (f - Matrix4::identity()).amax();
        if dev > STRUCTURE_TOLERANCE || f.iter().any(|v| !v.is_finite()) {
            return Err(Error::RobotModel {
                reason: format!(
                    "the flange frame must coincide with the last joint's link (off by {dev:.3e})"
                ),
            });
        }
        let dh = Dh {
            d1: t[0][2],
            a2: t[2][0],
            a3: t[3][0],
            d4: t[3][2],
            d5: -t[4][1],
            d6: t[5][1],
        };
        Self::new(dh, limits)
    }

    /// The flange (`tool0`) pose in the base frame at joint angles `q` (rad).
    #[inline]
    pub fn fk(&self, q: &Joints) -> IsometryMatrix3<f64> {
        // The six sines in one batch: the compiler pairs them in vector registers.
        let (s, c) = sin_cos_lanes([q[0], q[1], q[1] + q[2], q[1] + q[2] + q[3], q[4], q[5]]);
        self.fk_trig(&FkTrig {
            sc1: (s[0], c[0]),
            sc2: (s[1], c[1]),
            sc23: (s[2], c[2]),
            sc234: (s[3], c[3]),
            sc5: (s[4], c[4]),
            sc6: (s[5], c[5]),
        })
    }

    /// The flange pose from the sines and cosines of the angles it depends on.
    #[inline(always)]
    pub(crate) fn fk_trig(&self, trig: &FkTrig) -> IsometryMatrix3<f64> {
        let Dh {
            d1,
            a2,
            a3,
            d4,
            d5,
            d6,
        } = self.dh;
        let FkTrig {
            sc1: (s1, c1),
            sc2: (s2, c2),
            sc23: (s23, c23),
            sc234: (s234, c234),
            sc5: (s5, c5),
            sc6: (s6, c6),
        } = *trig;
        // Joints 2–4 turn about the common axis z1 in the plane spanned by x1 and y1 = z.
        let x1 = Vector3::new(c1, s1, 0.0);
        let z1 = Vector3::new(s1, -c1, 0.0);
        let x4 = Vector3::new(c234 * c1, c234 * s1, s234);
        let z4 = Vector3::new(s234 * c1, s234 * s1, -c234);
        let x5 = c5 * x4 + s5 * z1;
        let y5 = -z4;
        let z6 = c5 * z1 - s5 * x4;
        let x6 = c6 * x5 + s6 * y5;
        let y6 = c6 * y5 - s6 * x5;
        let reach = a2 * c2 + a3 * c23;
        let height = d1 + a2 * s2 + a3 * s23;
        let p = reach * x1 + Vector3::new(0.0, 0.0, height) + d4 * z1 + d5 * z4 + d6 * z6;
        let r = Matrix3::from_columns(&[x6, y6, z6]);
        IsometryMatrix3::from_parts(Translation3::from(p), Rotation3::from_matrix_unchecked(r))
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    pub fn ur3e_dh() -> Dh {
        Dh {
            d1: 0.15185,
            a2: -0.24355,
            a3: -0.2132,
            d4: 0.13105,
            d5: 0.08535,
            d6: 0.0921,
        }
    }

    pub fn ur3e() -> UrParams {
        UrParams::new(ur3e_dh(), JointLimits::ur_e_series()).unwrap()
    }

    /// UR's DH product, written out matrix by matrix: the reference for the closed form.
    pub fn dh_product(dh: &Dh, q: &Joints) -> Matrix4<f64> {
        let a = [0.0, dh.a2, dh.a3, 0.0, 0.0, 0.0];
        let d = [dh.d1, 0.0, 0.0, dh.d4, dh.d5, dh.d6];
        let alpha = [FRAC_PI_2, 0.0, 0.0, FRAC_PI_2, -FRAC_PI_2, 0.0];
        let mut t = Matrix4::identity();
        for i in 0..6 {
            let (s, c) = q[i].sin_cos();
            let (sa, ca) = alpha[i].sin_cos();
            #[rustfmt::skip]
            let step = Matrix4::new(
                c, -s * ca, s * sa, a[i] * c,
                s, c * ca, -c * sa, a[i] * s,
                0.0, sa, ca, d[i],
                0.0, 0.0, 0.0, 1.0,
            );
            t *= step;
        }
        t
    }

    /// The URDF origins of a UR arm built from its DH lengths (the layout of UR's files).
    pub fn ur_chain(dh: &Dh) -> JointChain {
        let iso = |r: Matrix3<f64>, t: [f64; 3]| {
            let mut m = Matrix4::identity();
            m.fixed_view_mut::<3, 3>(0, 0).copy_from(&r);
            m[(0, 3)] = t[0];
            m[(1, 3)] = t[1];
            m[(2, 3)] = t[2];
            m
        };
        let id = Matrix3::identity();
        let origins = [
            iso(id, [0.0, 0.0, dh.d1]),
            iso(rot_x(FRAC_PI_2), [0.0; 3]),
            iso(id, [dh.a2, 0.0, 0.0]),
            iso(id, [dh.a3, 0.0, dh.d4]),
            iso(rot_x(FRAC_PI_2), [0.0, -dh.d5, 0.0]),
            iso(rot_x(-FRAC_PI_2), [0.0, dh.d6, 0.0]),
        ];
        JointChain {
            joints: origins
                .iter()
                .enumerate()
                .map(|(i, o)| ChainJoint {
                    name: format!("joint{i}"),
                    origin: *o,
                    axis: Vector3::z(),
                })
                .collect(),
            t_last_flange: Matrix4::identity(),
        }
    }

    #[test]
    fn closed_form_fk_equals_the_dh_product() {
        let p = ur3e();
        let qs = [
            [0.0; 6],
            [0.3, -1.2, 2.0, -0.4, 1.1, -2.9],
            [-3.0, 0.5, -2.5, 3.1, -0.2, 0.7],
        ];
        for q in qs {
            let err = (p.fk(&q).to_homogeneous() - dh_product(&p.dh, &q)).amax();
            assert!(err < 1e-14, "{q:?}: {err}");
        }
        // UR's zero pose: arm stretched along −x, flange pointing along −y.
        let t = p.fk(&[0.0; 6]);
        let want = Vector3::new(-0.24355 - 0.2132, -0.13105 - 0.0921, 0.15185 - 0.08535);
        assert!((t.translation.vector - want).amax() < 1e-15);
    }

    #[test]
    fn derives_dh_from_ur_shaped_origins() {
        let dh = ur3e_dh();
        let got = UrParams::from_chain(&ur_chain(&dh), JointLimits::ur_e_series()).unwrap();
        assert_eq!(got.dh, dh);
    }

    #[test]
    fn refuses_chains_that_are_not_ur_shaped() {
        let dh = ur3e_dh();
        let lim = JointLimits::ur_e_series();
        let mut c = ur_chain(&dh);
        c.joints[2].origin[(1, 3)] = 0.01;
        let e = UrParams::from_chain(&c, lim).unwrap_err().to_string();
        assert!(e.contains("joint 2") && e.contains("y"), "{e}");

        let mut c = ur_chain(&dh);
        c.joints[4].axis = Vector3::x();
        assert!(UrParams::from_chain(&c, lim)
            .unwrap_err()
            .to_string()
            .contains("axis"));

        let mut c = ur_chain(&dh);
        c.joints[1].origin = Matrix4::identity();
        assert!(UrParams::from_chain(&c, lim)
            .unwrap_err()
            .to_string()
            .contains("rotation"));

        let mut c = ur_chain(&dh);
        c.joints.pop();
        assert!(UrParams::from_chain(&c, lim)
            .unwrap_err()
            .to_string()
            .contains("6 revolute"));

        let mut c = ur_chain(&dh);
        c.t_last_flange[(2, 3)] = 0.05;
        assert!(UrParams::from_chain(&c, lim)
            .unwrap_err()
            .to_string()
            .contains("flange"));
    }

    #[test]
    fn refuses_bad_limits_and_lengths() {
        let lim = JointLimits::ur_e_series();
        let mut bad = lim;
        bad.lower_rad[3] = 1.0;
        bad.upper_rad[3] = 0.0;
        assert!(UrParams::new(ur3e_dh(), bad).is_err());
        let mut dh = ur3e_dh();
        dh.a3 = 0.0;
        assert!(UrParams::new(dh, lim).is_err());
    }
}
