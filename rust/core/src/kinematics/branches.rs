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
use super::ur::{Dh, FkTrig, UrParams};
use super::wrap_angle;
use super::Joints;

/// The fast path keeps off the shoulder singularity (`d4/r → 1`) and the elbow's (`|cos q3| → 1`)
/// by this much; the careful solver merges the coinciding branches there.
const SINGULAR_MARGIN: f64 = 1e-9;

/// The flange axes of a pose and its wrist point `p5 = p − d6·z6` (base frame).
struct Flange {
    x6: Vector3<f64>,
    y6: Vector3<f64>,
    z6: Vector3<f64>,
    p5: Vector3<f64>,
}

impl Flange {
    #[inline(always)]
    fn of(pose: &IsometryMatrix3<f64>, d6: f64) -> Self {
        let rot = pose.rotation.matrix();
        let (x6, y6, z6) = (
            rot.column(0).into_owned(),
            rot.column(1).into_owned(),
            rot.column(2).into_owned(),
        );
        Self {
            x6,
            y6,
            z6,
            p5: pose.translation.vector - d6 * z6,
        }
    }
}

/// The joint-2 axis `z1` of one base root seen from the flange: `(zx, zy, c5)` =
/// `(sin q5 cos q6, −sin q5 sin q6, cos q5)` of the positive wrist, and `s5 = |sin q5|`.
#[derive(Clone, Copy)]
struct WristView {
    zx: f64,
    zy: f64,
    s5: f64,
    c5: f64,
}

impl WristView {
    /// `None` on or near the wrist singularity.
    #[inline(always)]
    fn of(f: &Flange, z1: &Vector3<f64>) -> Option<Self> {
        let (zx, zy) = (f.x6.dot(z1), f.y6.dot(z1));
        let s5 = (zx * zx + zy * zy).sqrt();
        if s5.is_nan() || s5 < NEAR_SINGULAR_SIN {
            return None;
        }
        let c5 = f.z6.dot(z1).clamp(-1.0, 1.0);
        Some(Self { zx, zy, s5, c5 })
    }

    /// `(sin q5, sin q6, cos q6)` of the positive or negative wrist (q5 → −q5 turns q6 by π).
    #[inline(always)]
    fn sines(&self, negative: bool) -> (f64, f64, f64) {
        let (s6, c6) = (-self.zy / self.s5, self.zx / self.s5);
        if negative {
            (-self.s5, -s6, -c6)
        } else {
            (self.s5, s6, c6)
        }
    }
}

/// `(q5, q6)` from `atan2(|sin q5|, cos q5)` and `atan2(−zy, zx)` for the positive or
/// negative wrist.
#[inline(always)]
fn wrist_angles(q5_positive: f64, q6_atan2: f64, negative: bool) -> (f64, f64) {
    let q6 = wrap_angle(q6_atan2);
    if negative {
        (-q5_positive, wrap_angle(q6 + PI))
    } else {
        (q5_positive, q6)
    }
}

/// The planar two-link problem of one (base root, wrist sign) pair: the wrist-1 x axis in the
/// arm plane (`x4_z`, `x4_x1`, for `q2+q3+q4`), wrist 1 in the arm plane (`x`, `y`) and
/// `cos q3`.
#[derive(Clone, Copy, Default)]
struct PairPlanar {
    x4_z: f64,
    x4_x1: f64,
    x: f64,
    y: f64,
    c3: f64,
}

impl PairPlanar {
    #[inline(always)]
    fn s3_abs(&self) -> f64 {
        ((1.0 - self.c3) * (1.0 + self.c3)).sqrt()
    }

    /// `(y, x)` of `atan2` for `q2`: `(x, y) = R(q2)·(k1, k2)` of the two-link arm, given
    /// `sin q3` with its elbow sign.
    #[inline(always)]
    fn q2_atan2_args(&self, dh: &Dh, s3: f64) -> (f64, f64) {
        let (k1, k2) = (dh.a2 + dh.a3 * self.c3, dh.a3 * s3);
        (self.y * k1 - self.x * k2, self.x * k1 + self.y * k2)
    }
}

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

    /// [`PairPlanar`] of one base root (`x1`) and wrist sign.
    #[inline(always)]
    fn pair_planar(
        &self,
        f: &Flange,
        x1: &Vector3<f64>,
        wrist: &WristView,
        negative: bool,
    ) -> PairPlanar {
        let dh = &self.dh;
        let (s5, s6, c6) = wrist.sines(negative);
        let x4 = wrist.c5 * (c6 * f.x6 - s6 * f.y6) - s5 * f.z6;
        let z4 = -s6 * f.x6 - c6 * f.y6;
        let o4 = f.p5 - dh.d5 * z4;
        let (x, y) = (o4.dot(x1), o4.z - dh.d1);
        PairPlanar {
            x4_z: x4.z,
            x4_x1: x4.dot(x1),
            x,
            y,
            c3: (x * x + y * y - dh.a2 * dh.a2 - dh.a3 * dh.a3) / (2.0 * dh.a2 * dh.a3),
        }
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
        let f = Flange::of(pose, dh.d6);
        let sc1 = self.base_sines(&f.p5)?;
        let x1 = sc1.map(|(s, c)| Vector3::new(c, s, 0.0));
        let z1 = sc1.map(|(s, c)| Vector3::new(s, -c, 0.0));
        let wrist = [WristView::of(&f, &z1[0])?, WristView::of(&f, &z1[1])?];
        let a = atan2_lanes(
            [
                sc1[0].0,
                sc1[1].0,
                wrist[0].s5,
                wrist[1].s5,
                -wrist[0].zy,
                -wrist[1].zy,
                0.0,
                0.0,
            ],
            [
                sc1[0].1,
                sc1[1].1,
                wrist[0].c5,
                wrist[1].c5,
                wrist[0].zx,
                wrist[1].zx,
                1.0,
                1.0,
            ],
        );
        // Wrapped as the careful solver's are: atan2 gives −π where UR keeps +π.
        let q1 = [wrap_angle(a[0]), wrap_angle(a[1])];

        // Per pair j = 2·root + (wrist negative): q5, q6, and the planar two-link problem.
        let mut q5 = [0.0; 4];
        let mut q6 = [0.0; 4];
        let mut reach_ok = [false; 4];
        let mut pairs = [PairPlanar::default(); 4];
        let (mut y_b, mut x_b) = ([0.0; 8], [1.0; 8]);
        for j in 0..4 {
            let (r, negative) = (j / 2, j % 2 == 1);
            (q5[j], q6[j]) = wrist_angles(a[2 + r], a[4 + r], negative);
            let pl = self.pair_planar(&f, &x1[r], &wrist[r], negative);
            (y_b[j], x_b[j]) = (pl.x4_z, pl.x4_x1);
            if pl.c3.abs() > 1.0 + BOUNDARY_SLACK {
                continue; // this pair is out of reach
            }
            if pl.c3.abs() >= 1.0 - SINGULAR_MARGIN {
                return None;
            }
            reach_ok[j] = true;
            pairs[j] = pl;
            (y_b[4 + j], x_b[4 + j]) = (pl.s3_abs(), pl.c3);
        }
        if !reach_ok.iter().any(|&ok| ok) {
            return None; // the careful solver names why nothing reaches
        }
        let b = atan2_lanes(y_b, x_b);

        // q2 per branch, from the two-link arm's elbow sign.
        let (mut y_c, mut x_c) = ([0.0; 8], [1.0; 8]);
        let mut q3 = [0.0; 8];
        for i in 0..8 {
            let (j, elbow_negative) = (i / 2, i % 2 == 1);
            let s3 = pairs[j].s3_abs();
            (y_c[i], x_c[i]) = pairs[j].q2_atan2_args(dh, if elbow_negative { -s3 } else { s3 });
            q3[i] = if elbow_negative { -b[4 + j] } else { b[4 + j] };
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

    /// One branch of [`Self::solve_branches_lanes`]: every sine is derived algebraically, so
    /// the six angles are only needed for the answer and come from one batch of `atan2`.
    #[inline(always)]
    fn solve_one_branch_lanes(
        &self,
        pose: &IsometryMatrix3<f64>,
        branch: Branch,
    ) -> Option<Joints> {
        let dh = &self.dh;
        let f = Flange::of(pose, dh.d6);
        let (s1, c1) = self.base_sines(&f.p5)?[branch.shoulder_second_root() as usize];
        let (x1, z1) = (Vector3::new(c1, s1, 0.0), Vector3::new(s1, -c1, 0.0));
        let wrist = WristView::of(&f, &z1)?;
        let pl = self.pair_planar(&f, &x1, &wrist, branch.wrist_negative());
        if pl.c3.is_nan() || pl.c3.abs() >= 1.0 - SINGULAR_MARGIN {
            return None; // out of reach (named by the careful solver) or at the elbow singularity
        }
        let s3_abs = pl.s3_abs();
        let s3 = if branch.elbow_negative() {
            -s3_abs
        } else {
            s3_abs
        };
        let (y2, x2) = pl.q2_atan2_args(dh, s3);
        let a = atan2_lanes(
            [s1, wrist.s5, -wrist.zy, pl.x4_z, s3_abs, y2, 0.0, 0.0],
            [c1, wrist.c5, wrist.zx, pl.x4_x1, pl.c3, x2, 1.0, 1.0],
        );
        let (q5, q6) = wrist_angles(a[1], a[2], branch.wrist_negative());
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
