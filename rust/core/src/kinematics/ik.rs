//! Closed-form inverse kinematics of a UR arm for a flange pose: up to eight solutions, one per
//! [`Branch`], each re-checked by forward kinematics.
//!
//! The derivation (own, from the DH structure in [`super::ur`]): joints 2–4 turn about one
//! horizontal axis `z1 = (sin q1, −cos q1, 0)`, so the wrist point `p5 = p − d6·z6` keeps a
//! constant offset `d4` along it: `p5 · z1 = d4` gives two base angles `q1`. Then
//! `z6 · z1 = cos q5` gives `±q5`, and the flange axes seen along `z1`
//! (`x6·z1 = sin q5 cos q6`, `y6·z1 = −sin q5 sin q6`) give `q6`. What remains is a planar
//! two-link arm (`a2`, `a3`) reaching wrist 1, with `±q3` and the orientation sum
//! `q2 + q3 + q4`.
//!
//! Singularities, handled explicitly (no NaN ever leaves this module):
//! - wrist (`|sin q5| <` [`WRIST_SINGULAR_SIN`]): `q6` and `q2+q3+q4` turn about the same
//!   axis, a one-parameter family; we take `q6` = the caller's hint (the seed's or previous
//!   waypoint's `q6`, 0 without one) and return that family member; both wrist branches
//!   coincide and one is returned.
//! - shoulder (wrist point on the cylinder of radius `d4` about the base axis): the two `q1`
//!   coincide; inside it (or on the axis) the pose is unreachable.
//! - elbow (arm stretched or folded, `|cos q3| = 1`): the two elbow branches coincide; beyond
//!   it the pose is out of reach.
//! - both at once, nearly: with `|sin q5|` small, `q6` is known only to `ε/|sin q5|`, which
//!   moves wrist 1 by `d5` times that and can push a stretched (or folded) arm just out of
//!   reach. There `q6` is nudged to the nearest value that keeps wrist 1 in reach (below
//!   [`NEAR_SINGULAR_SIN`]); the FK check then decides, as for every solution.

use nalgebra::{IsometryMatrix3, Vector3};
use std::f64::consts::{FRAC_PI_2, PI, TAU};
use std::fmt;

use super::trig::{atan2, round_nearest, sin_cos};
use super::ur::UrParams;
use super::{wrap_angle, Joints};

/// Most solutions a UR pose has (2 shoulder × 2 wrist × 2 elbow).
pub const MAX_SOLUTIONS: usize = 8;

/// Below this `|sin q5|` the wrist is treated as singular (q6 taken from the hint).
pub const WRIST_SINGULAR_SIN: f64 = 1e-10;

/// Below this `|sin q5|` a wrist-1 point just out of reach is tried again with `q6` nudged
/// back into reach (see the module notes).
pub const NEAR_SINGULAR_SIN: f64 = 1e-4;

/// How far inside the reach (relative) a nudged wrist 1 is aimed.
const NUDGE_INSIDE: f64 = 1e-9;

/// Relative slack accepted on `|cos q3| ≤ 1` and `d4/r ≤ 1` before a pose counts as out of
/// reach (rounding at the workspace boundary).
pub const BOUNDARY_SLACK: f64 = 1e-10;

/// A solution is kept only if its FK reproduces the pose within this (metres, and rotation
/// matrix entries).
pub const FK_CHECK_TOLERANCE: f64 = 1e-8;

/// Two solutions closer than this in every joint (rad, modulo 2π) are one.
const DUPLICATE_RAD: f64 = 1e-9;

/// One of the eight solution branches: which base-angle root, the sign of `q5` (wrist) and the
/// sign of `q3` (elbow). A joint path on one branch never flips wrist or elbow.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct Branch(u8);

impl Branch {
    /// All eight, in index order.
    pub const ALL: [Branch; 8] = [
        Branch(0),
        Branch(1),
        Branch(2),
        Branch(3),
        Branch(4),
        Branch(5),
        Branch(6),
        Branch(7),
    ];

    /// The branch from its three choices.
    pub fn new(shoulder_second_root: bool, wrist_negative: bool, elbow_negative: bool) -> Self {
        Branch(
            ((shoulder_second_root as u8) << 2)
                | ((wrist_negative as u8) << 1)
                | elbow_negative as u8,
        )
    }

    /// Index 0..8 (bit 2 shoulder root, bit 1 wrist sign, bit 0 elbow sign).
    pub fn index(self) -> usize {
        self.0 as usize
    }

    /// From an index 0..8.
    pub fn from_index(i: usize) -> Option<Self> {
        (i < 8).then_some(Branch(i as u8))
    }

    /// The second root of the base-angle equation (`q1 = φ + π − asin(d4/r)`).
    pub fn shoulder_second_root(self) -> bool {
        self.0 & 4 != 0
    }

    /// `q5 ≤ 0` (the wrist flipped).
    pub fn wrist_negative(self) -> bool {
        self.0 & 2 != 0
    }

    /// `q3 ≤ 0`.
    pub fn elbow_negative(self) -> bool {
        self.0 & 1 != 0
    }
}

impl fmt::Display for Branch {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "branch {} (shoulder root {}, q5 {} 0, q3 {} 0)",
            self.0,
            if self.shoulder_second_root() { 2 } else { 1 },
            if self.wrist_negative() { "<=" } else { ">=" },
            if self.elbow_negative() { "<=" } else { ">=" }
        )
    }
}

/// Why a pose has no solution on a branch.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Miss {
    /// The pose holds a non-finite number.
    NonFinite,
    /// The wrist point lies on the base axis.
    WristOnBaseAxis {
        /// Its distance from the axis (m).
        r_m: f64,
    },
    /// The wrist point lies inside the cylinder of radius `d4` about the base axis.
    InsideShoulderCylinder {
        /// Its distance from the axis (m).
        r_m: f64,
        /// The cylinder's radius `|d4|` (m).
        d4_m: f64,
    },
    /// The shoulder-to-wrist distance is outside what upper arm and forearm span.
    ElbowReach {
        /// Shoulder to wrist-1 distance needed (m).
        distance_m: f64,
        /// Shortest the arm spans (m).
        min_m: f64,
        /// Longest the arm spans (m).
        max_m: f64,
    },
    /// The closed form produced a configuration whose FK misses the pose (numerics).
    FkCheck {
        /// Largest error found (m or rotation-matrix entry).
        error: f64,
    },
}

impl fmt::Display for Miss {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Miss::NonFinite => write!(f, "the pose holds a non-finite number"),
            Miss::WristOnBaseAxis { r_m } => {
                write!(f, "the wrist point lies on the base axis ({r_m:.2e} m from it)")
            }
            Miss::InsideShoulderCylinder { r_m, d4_m } => write!(
                f,
                "the wrist point is {r_m:.4} m from the base axis, closer than the shoulder offset d4 = {d4_m:.4} m"
            ),
            Miss::ElbowReach { distance_m, min_m, max_m } => write!(
                f,
                "shoulder to wrist is {distance_m:.4} m; the upper arm and forearm span only {min_m:.4}..{max_m:.4} m"
            ),
            Miss::FkCheck { error } => {
                write!(f, "the closed-form solution misses the pose by {error:.2e} (numerics)")
            }
        }
    }
}

/// The solutions of one pose: joint vectors with angles in (−π, π], and their branches.
/// Fixed-size storage, no heap.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IkSolutions {
    q: [Joints; MAX_SOLUTIONS],
    branch: [Branch; MAX_SOLUTIONS],
    len: usize,
}

impl IkSolutions {
    /// No solutions.
    pub const EMPTY: IkSolutions = IkSolutions {
        q: [[0.0; 6]; MAX_SOLUTIONS],
        branch: [Branch(0); MAX_SOLUTIONS],
        len: 0,
    };

    /// Number of solutions.
    pub fn len(&self) -> usize {
        self.len
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// The joint vectors.
    pub fn joints(&self) -> &[Joints] {
        &self.q[..self.len]
    }

    /// The joint vectors, to adjust in place (branches stay).
    pub(crate) fn joints_mut(&mut self) -> &mut [Joints] {
        &mut self.q[..self.len]
    }

    /// `(branch, joints)` pairs.
    pub fn iter(&self) -> impl Iterator<Item = (Branch, &Joints)> + '_ {
        self.branch[..self.len]
            .iter()
            .copied()
            .zip(self.q[..self.len].iter())
    }

    /// The solution on `branch`, if any.
    pub fn on_branch(&self, branch: Branch) -> Option<&Joints> {
        self.iter().find(|(b, _)| *b == branch).map(|(_, q)| q)
    }

    pub(crate) fn push(&mut self, branch: Branch, q: Joints) {
        if self.len < MAX_SOLUTIONS {
            self.q[self.len] = q;
            self.branch[self.len] = branch;
            self.len += 1;
        }
    }

    /// Keeps the solutions for which `keep` holds.
    pub(crate) fn retain(&mut self, mut keep: impl FnMut(Branch, &mut Joints) -> bool) {
        let mut n = 0;
        for i in 0..self.len {
            let b = self.branch[i];
            // In place: copying each solution out and back stalls on store forwarding.
            if keep(b, &mut self.q[i]) {
                if n != i {
                    self.q[n] = self.q[i];
                    self.branch[n] = b;
                }
                n += 1;
            }
        }
        self.len = n;
    }
}

/// Largest difference between two poses: position (m) and rotation-matrix entries.
#[inline(always)]
pub fn pose_error(a: &IsometryMatrix3<f64>, b: &IsometryMatrix3<f64>) -> f64 {
    let (ra, rb) = (a.rotation.matrix(), b.rotation.matrix());
    let (pa, pb) = (&a.translation.vector, &b.translation.vector);
    let (mut worst, mut sum): (f64, f64) = (0.0, 0.0);
    for k in 0..3 {
        let d = (pa[k] - pb[k]).abs();
        (worst, sum) = (worst.max(d), sum + d);
    }
    for k in 0..9 {
        let d = (ra[k] - rb[k]).abs();
        (worst, sum) = (worst.max(d), sum + d);
    }
    // max() drops a NaN operand, a sum keeps it: a NaN pose must not pass as exact.
    if sum.is_finite() {
        worst
    } else {
        f64::INFINITY
    }
}

/// `cos` of an angle known up to rounding, clamped into [−1, 1]; `None` beyond the slack.
#[inline]
fn clamp_unit(c: f64) -> Option<f64> {
    if c.abs() <= 1.0 {
        Some(c)
    } else if c.abs() <= 1.0 + BOUNDARY_SLACK {
        Some(c.signum())
    } else {
        None
    }
}

/// The shoulder frame of one base angle: `x1` along the arm plane, `z1` the axis of joints 2–4.
struct Shoulder {
    q1: f64,
    x1: Vector3<f64>,
    z1: Vector3<f64>,
}

/// One wrist branch: `q5`, `q6` and their sines and cosines.
#[derive(Clone, Copy)]
struct Wrist {
    q5: f64,
    s5: f64,
    c5: f64,
    q6: f64,
    s6: f64,
    c6: f64,
}

/// The planar two-link problem: orientation sum, wrist 1 in the arm plane, and `|q3|`.
struct Planar {
    q234: f64,
    x: f64,
    y: f64,
    c3: f64,
    q3: f64,
    s3: f64,
}

impl UrParams {
    /// The two base angles (rad) for a flange pose, or why there are none.
    #[inline]
    fn base_angles(&self, pose: &IsometryMatrix3<f64>) -> Result<[f64; 2], Miss> {
        let r = pose.rotation.matrix();
        let p = pose.translation.vector;
        let z6 = r.column(2);
        let p5 = p - self.dh.d6 * z6;
        let radius = (p5.x * p5.x + p5.y * p5.y).sqrt();
        if !radius.is_finite() {
            return Err(Miss::NonFinite);
        }
        if radius < 1e-12 {
            return Err(Miss::WristOnBaseAxis { r_m: radius });
        }
        let ratio = clamp_unit(self.dh.d4 / radius).ok_or(Miss::InsideShoulderCylinder {
            r_m: radius,
            d4_m: self.dh.d4.abs(),
        })?;
        let phi = atan2(p5.y, p5.x);
        let offset = atan2(ratio, ((1.0 - ratio) * (1.0 + ratio)).sqrt());
        Ok([wrap_angle(phi + offset), wrap_angle(phi + PI - offset)])
    }

    /// The shoulder frame of one base angle.
    #[inline]
    fn shoulder(q1: f64) -> Shoulder {
        let (s1, c1) = sin_cos(q1);
        Shoulder {
            q1,
            x1: Vector3::new(c1, s1, 0.0),
            z1: Vector3::new(s1, -c1, 0.0),
        }
    }

    /// `q5` and `q6` of both wrist branches for one base angle; `q6` from the hint (see
    /// [`Self::singular_q6`]) when the wrist is singular.
    #[inline]
    fn wrists(
        &self,
        pose: &IsometryMatrix3<f64>,
        sh: &Shoulder,
        q6_hint: f64,
    ) -> Result<[Wrist; 2], Miss> {
        let r = pose.rotation.matrix();
        // z1 seen from the flange: (sin q5 cos q6, −sin q5 sin q6, cos q5). |sin q5| from the
        // first two keeps full precision near the singularity (sqrt(1 − cos²) would not).
        let (zx, zy) = (r.column(0).dot(&sh.z1), r.column(1).dot(&sh.z1));
        let c5_raw = r.column(2).dot(&sh.z1).clamp(-1.0, 1.0);
        let s5 = (zx * zx + zy * zy).sqrt();
        let q5 = atan2(s5, c5_raw);
        let c5 = if s5 < WRIST_SINGULAR_SIN {
            c5_raw.signum()
        } else {
            c5_raw
        };
        if s5 < WRIST_SINGULAR_SIN {
            // Both wrist branches coincide; one family member, q6 from the hint.
            let q6 = self.singular_q6(pose, &sh.x1, c5, q6_hint)?;
            let (s6, c6) = sin_cos(q6);
            let w = Wrist {
                q5,
                s5: 0.0,
                c5,
                q6,
                s6,
                c6,
            };
            return Ok([w, Wrist { q5: -q5, ..w }]);
        }
        let q6 = wrap_angle(atan2(-zy, zx));
        let (s6, c6) = sin_cos(q6);
        let positive = Wrist {
            q5,
            s5,
            c5,
            q6,
            s6,
            c6,
        };
        // q5 → −q5 turns q6 by π.
        let negative = Wrist {
            q5: -q5,
            s5: -s5,
            c5,
            q6: wrap_angle(q6 + PI),
            s6: -s6,
            c6: -c6,
        };
        Ok([positive, negative])
    }

    /// The planar two-link problem of one (base, wrist) pair: everything but the elbow sign.
    #[inline]
    fn planar(
        &self,
        pose: &IsometryMatrix3<f64>,
        sh: &Shoulder,
        w: &Wrist,
    ) -> Result<Planar, Miss> {
        let dh = &self.dh;
        let r = pose.rotation.matrix();
        let (x6, y6, z6) = (r.column(0), r.column(1), r.column(2));
        // Axes of the wrist-1 frame recovered from the flange axes.
        let x4 = w.c5 * (w.c6 * x6 - w.s6 * y6) - w.s5 * z6;
        let z4 = -w.s6 * x6 - w.c6 * y6;
        let o4 = pose.translation.vector - dh.d6 * z6 - dh.d5 * z4;
        let q234 = atan2(x4.z, x4.dot(&sh.x1));
        // The planar two-link arm in the (x1, z) plane.
        let (x, y) = (o4.dot(&sh.x1), o4.z - dh.d1);
        let dist_sq = x * x + y * y;
        let c3 = (dist_sq - dh.a2 * dh.a2 - dh.a3 * dh.a3) / (2.0 * dh.a2 * dh.a3);
        let c3 = clamp_unit(c3).ok_or_else(|| Miss::ElbowReach {
            distance_m: dist_sq.sqrt(),
            min_m: (dh.a2.abs() - dh.a3.abs()).abs(),
            max_m: dh.a2.abs() + dh.a3.abs(),
        })?;
        let s3 = ((1.0 - c3) * (1.0 + c3)).max(0.0).sqrt();
        Ok(Planar {
            q234,
            x,
            y,
            c3,
            q3: atan2(s3, c3),
            s3,
        })
    }

    /// [`Self::planar`], and near the wrist singularity, when wrist 1 is just out of reach,
    /// again with `q6` nudged to the nearest value that brings it to the edge of the reach.
    #[inline]
    fn planar_in_reach(
        &self,
        pose: &IsometryMatrix3<f64>,
        sh: &Shoulder,
        w: Wrist,
    ) -> Result<(Wrist, Planar), Miss> {
        match self.planar(pose, sh, &w) {
            Ok(pl) => Ok((w, pl)),
            Err(miss) => self.planar_nudged(pose, sh, w, miss),
        }
    }

    /// The retry of [`Self::planar_in_reach`]; `miss` is returned when it does not apply or fails.
    #[cold]
    #[inline(never)]
    fn planar_nudged(
        &self,
        pose: &IsometryMatrix3<f64>,
        sh: &Shoulder,
        w: Wrist,
        miss: Miss,
    ) -> Result<(Wrist, Planar), Miss> {
        let Miss::ElbowReach {
            distance_m,
            min_m,
            max_m,
        } = miss
        else {
            return Err(miss);
        };
        if w.s5.abs() >= NEAR_SINGULAR_SIN || w.s5 == 0.0 {
            return Err(miss);
        }
        // Aim a hair inside the edge: the plane model leaves out an O(sin² q5) term.
        let edge_m = if distance_m > max_m {
            max_m * (1.0 - NUDGE_INSIDE)
        } else {
            min_m * (1.0 + NUDGE_INSIDE)
        };
        let Some(q6) = self.q6_at_reach(pose, sh, edge_m, w.q6) else {
            return Err(miss);
        };
        // Turning q6 by Δ tilts the flange by about |sin q5|·Δ: a nudge the FK check would
        // refuse means the pose is simply out of reach, and is reported as such.
        if wrap_angle(q6 - w.q6).abs() * w.s5.abs() > FK_CHECK_TOLERANCE {
            return Err(miss);
        }
        let (s6, c6) = sin_cos(q6);
        let nudged = Wrist { q6, s6, c6, ..w };
        self.planar(pose, sh, &nudged)
            .map(|pl| (nudged, pl))
            .map_err(|_| miss)
    }

    /// The `q6` nearest `near` (rad) that puts wrist 1 at `edge_m` from the shoulder. Wrist 1
    /// is `o4 = p5 + d5·(sin q6·x6 + cos q6·y6)`; in the arm plane its squared distance from
    /// the shoulder is `|c|² + d5² + 2·d5·(A sin q6 + B cos q6)` (z4 lies in that plane).
    fn q6_at_reach(
        &self,
        pose: &IsometryMatrix3<f64>,
        sh: &Shoulder,
        edge_m: f64,
        near: f64,
    ) -> Option<f64> {
        let dh = &self.dh;
        let r = pose.rotation.matrix();
        let (x6, y6) = (r.column(0), r.column(1));
        let p5 = pose.translation.vector - dh.d6 * r.column(2);
        let in_plane = |v: Vector3<f64>| (v.dot(&sh.x1), v.z);
        let c = (p5.dot(&sh.x1), p5.z - dh.d1);
        let (x6p, y6p) = (in_plane(x6.into_owned()), in_plane(y6.into_owned()));
        let a = c.0 * x6p.0 + c.1 * x6p.1;
        let b = c.0 * y6p.0 + c.1 * y6p.1;
        let k = (edge_m * edge_m - c.0 * c.0 - c.1 * c.1 - dh.d5 * dh.d5) / (2.0 * dh.d5);
        // A sin q6 + B cos q6 = R cos(q6 − φ).
        let (radius, phi) = (a.hypot(b), atan2(a, b));
        let ratio = clamp_unit(k / radius)?;
        let spread = ratio.acos();
        let candidates = [wrap_angle(phi + spread), wrap_angle(phi - spread)];
        candidates.into_iter().min_by(|u, v| {
            let du = wrap_angle(u - near).abs();
            let dv = wrap_angle(v - near).abs();
            du.total_cmp(&dv)
        })
    }

    /// The full solution of one branch from its parts, angles in (−π, π].
    #[inline]
    fn assemble(
        &self,
        sh: &Shoulder,
        w: &Wrist,
        pl: &Planar,
        elbow_negative: bool,
    ) -> Result<Joints, Miss> {
        let dh = &self.dh;
        let (q3, s3) = if elbow_negative {
            (-pl.q3, -pl.s3)
        } else {
            (pl.q3, pl.s3)
        };
        // (x, y) = R(q2)·(k1, k2) for the two-link arm: one atan2 for q2.
        let (k1, k2) = (dh.a2 + dh.a3 * pl.c3, dh.a3 * s3);
        let q2 = atan2(pl.y * k1 - pl.x * k2, pl.x * k1 + pl.y * k2);
        let q4 = pl.q234 - q2 - q3;
        let q = [
            sh.q1,
            wrap_angle(q2),
            q3,
            wrap_angle(q4),
            w.q5,
            wrap_angle(w.q6),
        ];
        if q.iter().all(|v| v.is_finite()) {
            Ok(q)
        } else {
            Err(Miss::NonFinite)
        }
    }

    /// The solution on one branch, FK-checked, angles in (−π, π]. `q6_hint` (rad) is used only
    /// at the wrist singularity.
    #[inline]
    pub fn ik_branch(
        &self,
        pose: &IsometryMatrix3<f64>,
        branch: Branch,
        q6_hint: f64,
    ) -> Result<Joints, Miss> {
        match self.solve_one_branch(pose, branch) {
            Some(q) => Ok(q),
            None => self.ik_branch_careful(pose, branch, q6_hint),
        }
    }

    /// [`Self::ik_branch`] one step at a time, every singularity and miss handled.
    pub(super) fn ik_branch_careful(
        &self,
        pose: &IsometryMatrix3<f64>,
        branch: Branch,
        q6_hint: f64,
    ) -> Result<Joints, Miss> {
        let q1 = self.base_angles(pose)?[branch.shoulder_second_root() as usize];
        let sh = Self::shoulder(q1);
        let w = self.wrists(pose, &sh, q6_hint)?[branch.wrist_negative() as usize];
        let (w, pl) = self.planar_in_reach(pose, &sh, w)?;
        let q = self.assemble(&sh, &w, &pl, branch.elbow_negative())?;
        self.fk_check(pose, q)
    }

    /// `q6` at the wrist singularity (`z6 = ±z1`), where `q6` and `q2+q3+q4` turn about one
    /// axis and only the wrist-1 point moves with `q6`, on a circle of radius `d5` about the
    /// wrist point. The convention: `q6 = hint` if the arm reaches that wrist-1 point, else
    /// the reachable `q6` nearest to the hint (the edge of the reachable arc).
    fn singular_q6(
        &self,
        pose: &IsometryMatrix3<f64>,
        x1: &Vector3<f64>,
        c5: f64,
        hint: f64,
    ) -> Result<f64, Miss> {
        let dh = &self.dh;
        let r = pose.rotation.matrix();
        let x6 = r.column(0);
        // Angles in the arm plane, measured in the (x1, z) basis.
        let alpha = atan2(x6.z, x6.dot(x1));
        let p5 = pose.translation.vector - dh.d6 * r.column(2);
        let (cx, cy) = (p5.dot(x1), p5.z - dh.d1);
        let c_norm = (cx * cx + cy * cy).sqrt();
        let up = c5 > 0.0;
        let z4_angle = |q6: f64| {
            if up {
                alpha - q6 - FRAC_PI_2
            } else {
                alpha + q6 + FRAC_PI_2
            }
        };
        let q6_of = |a: f64| {
            if up {
                alpha - FRAC_PI_2 - a
            } else {
                a - alpha - FRAC_PI_2
            }
        };
        // Shoulder-to-wrist-1 distance² = |c|² + d5² − 2·d5·|c|·cos β, β = angle(z4) − angle(c).
        let denom = 2.0 * dh.d5 * c_norm;
        if denom.abs() < 1e-12 {
            return Ok(wrap_angle(hint)); // the distance does not depend on q6
        }
        let (dmin, dmax) = ((dh.a2.abs() - dh.a3.abs()).abs(), dh.a2.abs() + dh.a3.abs());
        let base = c_norm * c_norm + dh.d5 * dh.d5;
        let (b1, b2) = ((base - dmax * dmax) / denom, (base - dmin * dmin) / denom);
        let (lo, hi) = (b1.min(b2), b1.max(b2));
        if lo > 1.0 + BOUNDARY_SLACK || hi < -1.0 - BOUNDARY_SLACK {
            let distance_m = if lo > 1.0 {
                (c_norm - dh.d5.abs()).abs()
            } else {
                c_norm + dh.d5.abs()
            };
            return Err(Miss::ElbowReach {
                distance_m,
                min_m: dmin,
                max_m: dmax,
            });
        }
        let gamma = atan2(cy, cx);
        let beta = wrap_angle(z4_angle(hint) - gamma);
        let (beta_min, beta_max) = (hi.min(1.0).acos(), lo.max(-1.0).acos());
        if (beta_min..=beta_max).contains(&beta.abs()) {
            return Ok(wrap_angle(hint));
        }
        let magnitude = beta.abs().clamp(beta_min, beta_max);
        let beta = if beta < 0.0 { -magnitude } else { magnitude };
        Ok(wrap_angle(q6_of(beta + gamma)))
    }

    /// Every solution of a flange pose (angles in (−π, π], before joint limits), each
    /// FK-checked, duplicates at singularities merged. `Err` names why there is none: the
    /// first reason met, in branch order.
    pub fn ik(&self, pose: &IsometryMatrix3<f64>, q6_hint: f64) -> Result<IkSolutions, Miss> {
        self.solve(pose, q6_hint, true)
    }

    /// [`Self::ik`] without the FK checks, for callers that check the one solution they pick
    /// ([`Self::fk_check`]).
    pub(crate) fn ik_unchecked(
        &self,
        pose: &IsometryMatrix3<f64>,
        q6_hint: f64,
    ) -> Result<IkSolutions, Miss> {
        self.solve(pose, q6_hint, false)
    }

    /// `Ok(q)` if the FK of `q` reproduces the flange pose.
    #[inline]
    pub(crate) fn fk_check(&self, pose: &IsometryMatrix3<f64>, q: Joints) -> Result<Joints, Miss> {
        let error = pose_error(&self.fk(&q), pose);
        if error <= FK_CHECK_TOLERANCE {
            Ok(q)
        } else {
            Err(Miss::FkCheck { error })
        }
    }

    /// The eight-lane fast path ([`super::branches`]) for a regular pose, else
    /// [`Self::solve_careful`].
    #[inline]
    fn solve(
        &self,
        pose: &IsometryMatrix3<f64>,
        q6_hint: f64,
        check: bool,
    ) -> Result<IkSolutions, Miss> {
        match self.solve_branches(pose, check) {
            Some(result) => result,
            None => self.solve_careful(pose, q6_hint, check),
        }
    }

    /// One branch at a time, every singularity and miss handled (see the module notes).
    pub(super) fn solve_careful(
        &self,
        pose: &IsometryMatrix3<f64>,
        q6_hint: f64,
        check: bool,
    ) -> Result<IkSolutions, Miss> {
        let roots = self.base_angles(pose)?;
        let mut out = IkSolutions::EMPTY;
        let mut first_miss = None;
        // Siblings coincide only at a singularity; skip them there instead of comparing
        // every pair of solutions.
        let roots_merge = wrap_angle(roots[0] - roots[1]).abs() < DUPLICATE_RAD;
        for (root, &q1) in roots.iter().enumerate() {
            if root == 1 && roots_merge {
                break;
            }
            let sh = Self::shoulder(q1);
            let wrists = match self.wrists(pose, &sh, q6_hint) {
                Ok(w) => w,
                Err(m) => {
                    first_miss.get_or_insert(m);
                    continue;
                }
            };
            // Only the singular treatment makes the two wrist branches one; a tiny but nonzero
            // q5 still has two (q6 apart by π).
            let wrists_merge = wrists[0].s5 == 0.0;
            for (wi, w) in wrists.iter().enumerate() {
                if wi == 1 && wrists_merge {
                    break;
                }
                let (w, pl) = match self.planar_in_reach(pose, &sh, *w) {
                    Ok(wp) => wp,
                    Err(m) => {
                        first_miss.get_or_insert(m);
                        continue;
                    }
                };
                let elbows_merge = pl.q3 < DUPLICATE_RAD || PI - pl.q3 < DUPLICATE_RAD;
                for elbow_negative in [false, true] {
                    if elbow_negative && elbows_merge {
                        break;
                    }
                    let branch = Branch::new(root == 1, wi == 1, elbow_negative);
                    let q = self.assemble(&sh, &w, &pl, elbow_negative);
                    match q.and_then(|q| if check { self.fk_check(pose, q) } else { Ok(q) }) {
                        Ok(q) => out.push(branch, q),
                        Err(m) => {
                            first_miss.get_or_insert(m);
                        }
                    }
                }
            }
        }
        match (out.is_empty(), first_miss) {
            (true, Some(m)) => Err(m),
            _ => Ok(out),
        }
    }
}

/// `q + 2πk` nearest to `near` (rad), ignoring limits.
#[inline]
pub fn unwrap_near(q: f64, near: f64) -> f64 {
    q + TAU * round_nearest((near - q) * (1.0 / TAU))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kinematics::ur::tests::ur3e;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn dist(a: &Joints, b: &Joints) -> f64 {
        a.iter()
            .zip(b)
            .map(|(x, y)| wrap_angle(x - y).abs())
            .fold(0.0, f64::max)
    }

    #[test]
    fn round_trip_on_random_configurations() {
        let p = ur3e();
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let mut total = 0;
        for _ in 0..10_000 {
            let q: Joints = std::array::from_fn(|_| rng.random_range(-PI..PI));
            let pose = p.fk(&q);
            let sols = p.ik(&pose, q[5]).unwrap();
            total += sols.len();
            for s in sols.joints() {
                assert!(pose_error(&p.fk(s), &pose) < 1e-9, "{q:?} -> {s:?}");
            }
            let best = sols
                .joints()
                .iter()
                .map(|s| dist(s, &q))
                .fold(f64::MAX, f64::min);
            assert!(best < 1e-7, "{q:?}: nearest solution {best} rad away");
        }
        // Every pose has its generating solution; many have all eight.
        assert!(total > 60_000, "{total}");
    }

    #[test]
    fn a_nearly_singular_wrist_on_a_stretched_or_folded_arm_is_still_solved() {
        let p = ur3e();
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        for s5 in [-1e-5, 1e-6, 1e-8, 1e-9, -3e-10, 2e-10] {
            for q3 in [0.0, 1e-9, PI] {
                let mut q: Joints = std::array::from_fn(|_| rng.random_range(-PI..PI));
                (q[2], q[4]) = (q3, s5);
                let pose = p.fk(&q);
                let sols = p.ik(&pose, q[5]).unwrap_or_else(|m| panic!("{q:?}: {m}"));
                // The contract's tolerance: on the reach boundary q3 moves as the square root
                // of the pose error, so these are less exact than the 1e-9 seen elsewhere.
                for s in sols.joints() {
                    assert!(
                        pose_error(&p.fk(s), &pose) <= FK_CHECK_TOLERANCE,
                        "{q:?} -> {s:?}"
                    );
                }
                let b = sols
                    .iter()
                    .map(|(b, s)| (dist(s, &q), b))
                    .min_by(|a, b| a.0.total_cmp(&b.0));
                let (d, branch) = b.unwrap();
                // The pose pins q6 only to about ε/|sin q5|; that moves wrist 1 by d5 times as
                // much, and a stretched elbow answers a 1e-7 m move with q3 ≈ 1.5e-3 rad.
                assert!(d < 1e-2, "{q:?}: nearest solution {d} rad away");
                assert!(p.ik_branch(&pose, branch, q[5]).is_ok(), "{q:?}: {branch}");
            }
        }
    }

    #[test]
    fn solutions_are_on_their_branch() {
        let p = ur3e();
        let q = [0.4, -1.3, 1.1, -1.4, -1.2, 0.3];
        let sols = p.ik(&p.fk(&q), 0.0).unwrap();
        assert!(sols.len() >= 4, "{}", sols.len());
        for (b, s) in sols.iter() {
            assert_eq!(b.wrist_negative(), s[4] < 0.0, "{b}: {s:?}");
            assert_eq!(b.elbow_negative(), s[2] < 0.0, "{b}: {s:?}");
            // ik_branch solves one branch the careful way; ik took the eight-lane fast path.
            assert!(
                dist(&p.ik_branch(&p.fk(&q), b, 0.0).unwrap(), s) < 1e-12,
                "{b}"
            );
        }
    }

    #[test]
    fn wrist_singularity_takes_q6_from_the_hint() {
        let p = ur3e();
        for q5 in [0.0, PI] {
            let q = [0.2, -1.4, 1.2, -0.9, q5, 0.8];
            let pose = p.fk(&q);
            for hint in [0.8, -2.0, 0.0, 2.5] {
                let sols = p.ik(&pose, hint).unwrap();
                // On the generating shoulder root both wrist branches coincide (the other
                // root sees a regular wrist): one solution per elbow sign, or a single one when
                // the hint's q6 is out of reach and the nearest reachable q6 stretches the arm.
                let singular: Vec<_> = sols
                    .joints()
                    .iter()
                    .filter(|s| s[4].sin().abs() < 1e-9)
                    .collect();
                assert!(
                    (1..=2).contains(&singular.len()),
                    "q5 = {q5}, hint {hint}: {:?}",
                    sols.joints()
                );
                if hint == 0.8 {
                    // The generating q6 is reachable: taken as is.
                    assert!(
                        singular.iter().all(|s| (s[5] - hint).abs() < 1e-12),
                        "{singular:?}"
                    );
                }
                for s in sols.joints() {
                    assert!(s.iter().all(|v| v.is_finite()));
                    assert!(pose_error(&p.fk(s), &pose) < 1e-9, "{s:?}");
                }
            }
        }
    }

    #[test]
    fn wrist_singular_q6_is_the_hint_or_the_nearest_reachable() {
        let p = ur3e();
        let pose = p.fk(&[0.2, -1.4, 1.2, -0.9, 0.0, 0.8]);
        let mut q6s = Vec::new();
        for i in 0..64 {
            let hint = -PI + TAU * i as f64 / 64.0;
            let sols = p.ik(&pose, hint).unwrap();
            let s = sols
                .joints()
                .iter()
                .find(|s| s[4].sin().abs() < 1e-9)
                .copied()
                .unwrap();
            // Reachable hints are kept; the others move to one reachable edge.
            q6s.push((hint, s[5]));
        }
        let kept = q6s
            .iter()
            .filter(|(h, q)| wrap_angle(h - q).abs() < 1e-12)
            .count();
        assert!(kept > 10 && kept < 64, "{kept}");
        // Moved hints land on at most two edge values.
        let mut edges: Vec<f64> = q6s
            .iter()
            .filter(|(h, q)| wrap_angle(h - q).abs() >= 1e-12)
            .map(|x| x.1)
            .collect();
        edges.sort_by(f64::total_cmp);
        edges.dedup_by(|a, b| (*a - *b).abs() < 1e-9);
        assert!(edges.len() <= 2, "{edges:?}");
    }

    #[test]
    fn elbow_and_shoulder_singularities_merge_solutions() {
        let p = ur3e();
        // Elbow stretched: q3 = 0.
        let q = [0.3, -1.0, 0.0, -1.0, 1.0, 0.5];
        let pose = p.fk(&q);
        let sols = p.ik(&pose, 0.0).unwrap();
        assert!(sols.joints().iter().any(|s| dist(s, &q) < 1e-6));
        for s in sols.joints() {
            assert!(pose_error(&p.fk(s), &pose) < 1e-9);
        }
        // Wrist point on the shoulder cylinder (r = d4): both base roots coincide.
        let mut pose = p.fk(&[0.0, -1.2, 1.0, -1.0, 1.2, 0.0]);
        let z6 = pose.rotation.matrix().column(2).into_owned();
        let p5 = pose.translation.vector - p.dh.d6 * z6;
        let scale = p.dh.d4 / p5.xy().norm();
        pose.translation.vector.x = p5.x * scale + p.dh.d6 * z6.x;
        pose.translation.vector.y = p5.y * scale + p.dh.d6 * z6.y;
        let sols = p.ik(&pose, 0.0).unwrap();
        assert!(!sols.is_empty());
        for s in sols.joints() {
            assert!(pose_error(&p.fk(s), &pose) < 1e-9);
        }
    }

    #[test]
    fn out_of_reach_poses_say_why() {
        let p = ur3e();
        let mut far = p.fk(&[0.0, -0.5, 0.3, 0.0, 1.0, 0.0]);
        far.translation.vector *= 3.0;
        assert!(matches!(p.ik(&far, 0.0), Err(Miss::ElbowReach { .. })));
        // Flange straight down with the wrist point on the base axis.
        let mut on_axis = IsometryMatrix3::identity();
        on_axis.translation.vector = Vector3::new(0.0, 0.0, 0.3 + p.dh.d6);
        assert!(matches!(
            p.ik(&on_axis, 0.0),
            Err(Miss::WristOnBaseAxis { .. })
        ));
        on_axis.translation.vector.x = 0.05;
        let e = p.ik(&on_axis, 0.0).unwrap_err();
        assert!(matches!(e, Miss::InsideShoulderCylinder { .. }));
        assert!(e.to_string().contains("d4"));
    }

    #[test]
    fn unwraps_to_the_nearest_turn() {
        assert!((unwrap_near(3.0, -3.0) - (3.0 - TAU)).abs() < 1e-12);
        assert!((unwrap_near(0.1, 6.0) - (0.1 + TAU)).abs() < 1e-12);
        assert_eq!(unwrap_near(0.5, 0.4), 0.5);
    }

    #[test]
    fn random_poses_never_produce_nan() {
        let p = ur3e();
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        for _ in 0..5_000 {
            let q: Joints = std::array::from_fn(|_| rng.random_range(-PI..PI));
            let mut pose = p.fk(&q);
            pose.translation.vector *= rng.random_range(0.0..2.0);
            if let Ok(sols) = p.ik(&pose, 0.0) {
                for s in sols.joints() {
                    assert!(s.iter().all(|v| v.is_finite()));
                    assert!(pose_error(&p.fk(s), &pose) <= FK_CHECK_TOLERANCE);
                }
            }
        }
    }
}
