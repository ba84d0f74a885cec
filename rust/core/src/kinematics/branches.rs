//! All eight IK branches of a pose side by side: the same closed form as [`super::ik`], with
//! every inverse-trig step of the eight branches done as one batch of lanes (lane = branch), so
//! the compiler vectorises them, and the FK checks' sines likewise. Built for AVX-512 and AVX2
//! as well as baseline x86-64, picked at run time.
//!
//! The same for a single branch ([`UrParams::solve_one_branch`], what path IK calls per
//! waypoint): every sine is found algebraically, so its six `atan2`s are one batch.
//!
//! This is the fast path of a regular pose only: near a wrist, shoulder or elbow singularity,
//! or when no branch reaches the pose (the error has to name why), it answers `None` and the
//! one-branch-at-a-time solver in [`super::ik`], which handles those cases, takes over.

use nalgebra::{IsometryMatrix3, Vector3};
use std::f64::consts::PI;

use super::ik::{
    pose_error, Branch, IkSolutions, Miss, BOUNDARY_SLACK, FK_CHECK_TOLERANCE, NEAR_SINGULAR_SIN,
};
use super::trig::{atan2_lanes, sin_cos_lanes};
use super::ur::{FkTrig, UrParams};
use super::wrap_angle;
use super::Joints;

/// The fast path keeps off the shoulder singularity (`d4/r → 1`) and the elbow's (`|cos q3| → 1`)
/// by this much; the careful solver merges the coinciding branches there.
const SINGULAR_MARGIN: f64 = 1e-9;

/// `pub(super) fn $name(&self, ..) -> $ret` running `self.$lanes(..)`, compiled for AVX-512 or
/// AVX2 when the CPU has it (a wheel targets baseline x86-64), else as is.
macro_rules! dispatch_by_cpu {
    ($(#[$doc:meta])* fn $name:ident => $lanes:ident($($arg:ident: $ty:ty),*) -> $ret:ty) => {
        $(#[$doc])*
        #[inline]
        pub(super) fn $name(&self, $($arg: $ty),*) -> $ret {
            #[cfg(target_arch = "x86_64")]
            {
                #[target_feature(enable = "avx512f")]
                unsafe fn avx512(p: &UrParams, $($arg: $ty),*) -> $ret {
                    p.$lanes($($arg),*)
                }
                #[target_feature(enable = "avx2")]
                unsafe fn avx2(p: &UrParams, $($arg: $ty),*) -> $ret {
                    p.$lanes($($arg),*)
                }
                if is_x86_feature_detected!("avx512f") {
                    // SAFETY: the CPU has AVX-512F.
                    return unsafe { avx512(self, $($arg),*) };
                }
                if is_x86_feature_detected!("avx2") {
                    // SAFETY: the CPU has AVX2.
                    return unsafe { avx2(self, $($arg),*) };
                }
            }
            self.$lanes($($arg),*)
        }
    };
}

impl UrParams {
    dispatch_by_cpu! {
        /// The solutions of a regular pose, or `None` to defer to the careful solver.
        fn solve_branches => solve_branches_lanes(
            pose: &IsometryMatrix3<f64>,
            check: bool
        ) -> Option<Result<IkSolutions, Miss>>
    }

    dispatch_by_cpu! {
        /// The FK-checked solution of a regular pose on one branch, or `None` to defer to the
        /// careful solver (which also names every miss).
        fn solve_one_branch => solve_one_branch_lanes(
            pose: &IsometryMatrix3<f64>,
            branch: Branch
        ) -> Option<Joints>
    }

    /// `(sin q1, cos q1)` of both base-angle roots (`q1 = φ + o`, `φ + π − o`, `sin o = d4/r`)
    /// for wrist point `p5`, straight from its coordinates; `None` on or near the shoulder
    /// singularity.
    #[inline(always)]
    fn base_sines(&self, p5: &Vector3<f64>) -> Option<[(f64, f64); 2]> {
        let radius = (p5.x * p5.x + p5.y * p5.y).sqrt();
        if !(radius.is_finite() && radius > 1e-12) {
            return None;
        }
        let ratio = self.dh.d4 / radius;
        if ratio.abs() >= 1.0 - SINGULAR_MARGIN {
            return None;
        }
        let (c_phi, s_phi) = (p5.x / radius, p5.y / radius);
        let (s_o, c_o) = (ratio, ((1.0 - ratio) * (1.0 + ratio)).sqrt());
        Some([
            (s_phi * c_o + c_phi * s_o, c_phi * c_o - s_phi * s_o),
            (-(s_phi * c_o - c_phi * s_o), -(c_phi * c_o + s_phi * s_o)),
        ])
    }

    /// Lane layout: shoulder root `r` (0, 1), wrist sign `w`, elbow sign `e`; the pair index
    /// `j = 2r + w`, the branch index `4r + 2w + e`, as [`Branch`] numbers them.
    #[inline(always)]
    fn solve_branches_lanes(
        &self,
        pose: &IsometryMatrix3<f64>,
        check: bool,
    ) -> Option<Result<IkSolutions, Miss>> {
        let dh = &self.dh;
        let rot = pose.rotation.matrix();
        let (x6, y6, z6) = (rot.column(0), rot.column(1), rot.column(2));
        let p = pose.translation.vector;
        let p5 = p - dh.d6 * z6;

        let sc1 = self.base_sines(&p5)?;
        let x1 = sc1.map(|(s, c)| Vector3::new(c, s, 0.0));
        let z1 = sc1.map(|(s, c)| Vector3::new(s, -c, 0.0));

        // Wrist: z1 seen from the flange is (sin q5 cos q6, −sin q5 sin q6, cos q5).
        // Per root: |sin q5|, cos q5, and the (x, y) of z1 in the flange frame.
        let mut sc5_root = [(0.0, 0.0); 2];
        let mut zxy = [(0.0, 0.0); 2];
        for r in 0..2 {
            let (zx, zy) = (x6.dot(&z1[r]), y6.dot(&z1[r]));
            let s5 = (zx * zx + zy * zy).sqrt();
            if s5.is_nan() || s5 < NEAR_SINGULAR_SIN {
                return None;
            }
            sc5_root[r] = (s5, z6.dot(&z1[r]).clamp(-1.0, 1.0));
            zxy[r] = (zx, zy);
        }
        let [(s5_0, c5_0), (s5_1, c5_1)] = sc5_root;
        let a = atan2_lanes(
            [
                sc1[0].0, sc1[1].0, s5_0, s5_1, -zxy[0].1, -zxy[1].1, 0.0, 0.0,
            ],
            [sc1[0].1, sc1[1].1, c5_0, c5_1, zxy[0].0, zxy[1].0, 1.0, 1.0],
        );
        // Wrapped as the careful solver's are: atan2 gives −π where UR keeps +π.
        let q1 = [wrap_angle(a[0]), wrap_angle(a[1])];

        // Per pair j: q5, q6 and their sines (q5 → −q5 turns q6 by π).
        let mut q5 = [0.0; 4];
        let mut q6 = [0.0; 4];
        let mut s5 = [0.0; 4];
        let mut c5 = [0.0; 4];
        let mut s6 = [0.0; 4];
        let mut c6 = [0.0; 4];
        for r in 0..2 {
            let (s, c) = sc5_root[r];
            let (zx, zy) = zxy[r];
            let (sin6, cos6) = (-zy / s, zx / s);
            let q6p = wrap_angle(a[4 + r]);
            (q5[2 * r], q6[2 * r]) = (a[2 + r], q6p);
            (s5[2 * r], c5[2 * r], s6[2 * r], c6[2 * r]) = (s, c, sin6, cos6);
            (q5[2 * r + 1], q6[2 * r + 1]) = (-a[2 + r], wrap_angle(q6p + PI));
            (s5[2 * r + 1], c5[2 * r + 1]) = (-s, c);
            (s6[2 * r + 1], c6[2 * r + 1]) = (-sin6, -cos6);
        }

        // Planar two-link problem per pair.
        let mut reach_ok = [false; 4];
        let mut plane = [(0.0, 0.0); 4];
        let mut cos3 = [0.0; 4];
        let mut sin3 = [0.0; 4];
        let (mut y_b, mut x_b) = ([0.0; 8], [1.0; 8]);
        for j in 0..4 {
            let r = j / 2;
            let x4 = c5[j] * (c6[j] * x6 - s6[j] * y6) - s5[j] * z6;
            let z4 = -s6[j] * x6 - c6[j] * y6;
            let o4 = p5 - dh.d5 * z4;
            (y_b[j], x_b[j]) = (x4.z, x4.dot(&x1[r]));
            let (x, y) = (o4.dot(&x1[r]), o4.z - dh.d1);
            let c3 = (x * x + y * y - dh.a2 * dh.a2 - dh.a3 * dh.a3) / (2.0 * dh.a2 * dh.a3);
            if c3.abs() > 1.0 + BOUNDARY_SLACK {
                continue; // this pair is out of reach
            }
            if c3.abs() >= 1.0 - SINGULAR_MARGIN {
                return None;
            }
            let s3 = ((1.0 - c3) * (1.0 + c3)).sqrt();
            reach_ok[j] = true;
            plane[j] = (x, y);
            (cos3[j], sin3[j]) = (c3, s3);
            (y_b[4 + j], x_b[4 + j]) = (s3, c3);
        }
        if !reach_ok.iter().any(|&ok| ok) {
            return None; // the careful solver names why nothing reaches
        }
        let b = atan2_lanes(y_b, x_b);

        // q2 per branch: (x, y) = R(q2)·(k1, k2) of the two-link arm.
        let (mut y_c, mut x_c) = ([0.0; 8], [1.0; 8]);
        let mut q3 = [0.0; 8];
        for i in 0..8 {
            let (j, negative) = (i / 2, i % 2 == 1);
            let (x, y) = plane[j];
            let (q, s3) = if negative {
                (-b[4 + j], -sin3[j])
            } else {
                (b[4 + j], sin3[j])
            };
            let (k1, k2) = (dh.a2 + dh.a3 * cos3[j], dh.a3 * s3);
            (y_c[i], x_c[i]) = (y * k1 - x * k2, x * k1 + y * k2);
            q3[i] = q;
        }
        let q2 = atan2_lanes(y_c, x_c);

        let mut q = [[0.0; 6]; 8];
        for i in 0..8 {
            let j = i / 2;
            let q4 = b[j] - q2[i] - q3[i];
            q[i] = [
                q1[j / 2],
                wrap_angle(q2[i]),
                q3[i],
                wrap_angle(q4),
                q5[j],
                q6[j],
            ];
        }
        if q.iter().flatten().any(|v| !v.is_finite()) {
            return None;
        }

        if check {
            // Sines of the returned angles themselves, so the check is independent of the
            // sines used to derive them.
            let mut angles = [0.0; 40];
            for i in 0..8 {
                angles[i] = q[i][1];
                angles[8 + i] = q[i][1] + q[i][2];
                angles[16 + i] = q[i][1] + q[i][2] + q[i][3];
            }
            angles[24..26].copy_from_slice(&q1);
            angles[26..30].copy_from_slice(&q5);
            angles[30..34].copy_from_slice(&q6);
            let (s, c) = sin_cos_lanes(angles);
            for i in 0..8 {
                let (j, r) = (i / 2, i / 4);
                if !reach_ok[j] {
                    continue;
                }
                let trig = FkTrig {
                    sc1: (s[24 + r], c[24 + r]),
                    sc2: (s[i], c[i]),
                    sc23: (s[8 + i], c[8 + i]),
                    sc234: (s[16 + i], c[16 + i]),
                    sc5: (s[26 + j], c[26 + j]),
                    sc6: (s[30 + j], c[30 + j]),
                };
                if pose_error(&self.fk_trig(&trig), pose) > FK_CHECK_TOLERANCE {
                    return None; // let the careful solver report it
                }
            }
        }

        let mut out = IkSolutions::EMPTY;
        for (i, joints) in q.iter().enumerate() {
            if reach_ok[i / 2] {
                let branch = Branch::from_index(i).expect("eight branches");
                out.push(branch, *joints);
            }
        }
        Some(Ok(out))
    }
}

impl UrParams {
    /// One branch of [`Self::solve_branches_lanes`]: every sine is derived algebraically, so
    /// the six angles are only needed for the answer and come from one batch of `atan2`.
    #[inline(always)]
    fn solve_one_branch_lanes(
        &self,
        pose: &IsometryMatrix3<f64>,
        branch: Branch,
    ) -> Option<Joints> {
        let dh = &self.dh;
        let rot = pose.rotation.matrix();
        let (x6, y6, z6) = (rot.column(0), rot.column(1), rot.column(2));
        let p5 = pose.translation.vector - dh.d6 * z6;
        let (s1, c1) = self.base_sines(&p5)?[branch.shoulder_second_root() as usize];
        let (x1, z1) = (Vector3::new(c1, s1, 0.0), Vector3::new(s1, -c1, 0.0));

        let (zx, zy) = (x6.dot(&z1), y6.dot(&z1));
        let s5_abs = (zx * zx + zy * zy).sqrt();
        if s5_abs.is_nan() || s5_abs < NEAR_SINGULAR_SIN {
            return None;
        }
        let c5 = z6.dot(&z1).clamp(-1.0, 1.0);
        let (s6_pos, c6_pos) = (-zy / s5_abs, zx / s5_abs);
        let negative = branch.wrist_negative();
        let (s5, s6, c6) = if negative {
            (-s5_abs, -s6_pos, -c6_pos)
        } else {
            (s5_abs, s6_pos, c6_pos)
        };

        let x4 = c5 * (c6 * x6 - s6 * y6) - s5 * z6;
        let z4 = -s6 * x6 - c6 * y6;
        let o4 = p5 - dh.d5 * z4;
        let (x, y) = (o4.dot(&x1), o4.z - dh.d1);
        let c3 = (x * x + y * y - dh.a2 * dh.a2 - dh.a3 * dh.a3) / (2.0 * dh.a2 * dh.a3);
        if c3.is_nan() || c3.abs() >= 1.0 - SINGULAR_MARGIN {
            return None; // out of reach (named by the careful solver) or at the elbow singularity
        }
        let s3_abs = ((1.0 - c3) * (1.0 + c3)).sqrt();
        let s3 = if branch.elbow_negative() {
            -s3_abs
        } else {
            s3_abs
        };
        let (k1, k2) = (dh.a2 + dh.a3 * c3, dh.a3 * s3);
        let a = atan2_lanes(
            [s1, s5_abs, -zy, x4.z, s3_abs, y * k1 - x * k2, 0.0, 0.0],
            [c1, c5, zx, x4.dot(&x1), c3, x * k1 + y * k2, 1.0, 1.0],
        );
        let q6_pos = wrap_angle(a[2]);
        let (q5, q6) = if negative {
            (-a[1], wrap_angle(q6_pos + PI))
        } else {
            (a[1], q6_pos)
        };
        let q3 = if branch.elbow_negative() { -a[4] } else { a[4] };
        let q4 = a[3] - a[5] - q3;
        let q = [
            wrap_angle(a[0]),
            wrap_angle(a[5]),
            q3,
            wrap_angle(q4),
            q5,
            q6,
        ];
        if q.iter().any(|v| !v.is_finite()) {
            return None;
        }
        self.fk_check(pose, q).ok()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kinematics::ur::tests::ur3e;
    use crate::kinematics::Joints;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn the_one_branch_fast_path_agrees_with_the_careful_solver() {
        let p = ur3e();
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        let mut fast = 0;
        for _ in 0..5_000 {
            let q: Joints = std::array::from_fn(|_| rng.random_range(-PI..PI));
            let pose = p.fk(&q);
            for b in Branch::ALL {
                let careful = p.ik_branch_careful(&pose, b, q[5]);
                let Some(got) = p.solve_one_branch_lanes(&pose, b) else {
                    continue;
                };
                fast += 1;
                let careful = careful.unwrap_or_else(|m| panic!("{q:?} {b}: fast found one, {m}"));
                for k in 0..6 {
                    assert!(wrap_angle(got[k] - careful[k]).abs() < 1e-11, "{q:?} {b}");
                }
                assert_eq!(p.solve_one_branch(&pose, b), Some(got));
            }
        }
        // Most branches of random poses are regular and in reach.
        assert!(fast > 20_000, "{fast}");
    }

    #[test]
    fn the_fast_path_agrees_with_the_careful_solver() {
        let p = ur3e();
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let mut fast = 0;
        for _ in 0..20_000 {
            let q: Joints = std::array::from_fn(|_| rng.random_range(-PI..PI));
            let pose = p.fk(&q);
            for check in [true, false] {
                let careful = p.solve_careful(&pose, q[5], check);
                let Some(got) = p.solve_branches_lanes(&pose, check) else {
                    continue;
                };
                fast += 1;
                let (got, careful) = (got.unwrap(), careful.unwrap());
                assert_eq!(got.len(), careful.len(), "{q:?}");
                for ((b, s), (cb, cs)) in got.iter().zip(careful.iter()) {
                    assert_eq!(b, cb, "{q:?}");
                    for k in 0..6 {
                        assert!(
                            wrap_angle(s[k] - cs[k]).abs() < 1e-11,
                            "{q:?}: {s:?} vs {cs:?}"
                        );
                    }
                }
            }
            // Every dispatch (AVX-512, AVX2 or baseline) answers as the lanes do.
            assert_eq!(
                p.solve_branches(&pose, true).map(|r| r.ok()),
                p.solve_branches_lanes(&pose, true).map(|r| r.ok())
            );
        }
        // Almost every random pose is regular.
        assert!(fast > 39_000, "{fast}");
    }
}
