//! The surface replanner's new path on each camera frame, in one pass: the reference surface
//! plan displaced by the frame's offset fit, its tool poses, and the rest of the stroke solved
//! (analytic IK on the executing branch) and re-timed on the executing time law with the
//! joint-limit check — no round trip through arrays of poses between the stages.
//!
//! What depends only on the reference plan (its waypoints, normals and stations, the stroke
//! axis, the press depth, the camera's pose, the arm and the limits) is held by a
//! [`SurfacePath`] built once; each frame passes the displacement and the law.
//!
//! The displacement is `dz(s) = a + b·(s − s_mid)` along the camera's optical axis, `s_mid`
//! the middle of the reference's stations: each waypoint moves by `dz(s)`, its outward normal
//! `n ∝ (∇z, −1)` takes the slope change (`n − b·n_z·ŝ`, normalised), and the poses are
//! [`path_tool_poses`]'s, mapped into the robot frame.

use nalgebra::{IsometryMatrix3, Vector3};

use crate::error::{Error, Result};
use crate::kinematics::{pose_from_matrix, solve_path, Joints, PathConfig, UrArm};
use crate::resample::{resample_scaled_within, Resampled};
use crate::surface_stroke::path_tool_poses;

/// The executing trajectory's time law from the splice sample on: its path parameter `p`
/// (metres along the executing path), rate and acceleration per controller sample, where
/// that path began (`p_begin`) and how long it was (`length_m`): the new path is followed at
/// the same arc-length fraction at the same instant.
#[derive(Debug, Clone, Copy)]
pub struct Law<'a> {
    /// Path parameter per sample (m).
    pub p: &'a [f64],
    /// Its rate (m/s).
    pub p_dot: &'a [f64],
    /// Its acceleration (m/s²).
    pub p_ddot: &'a [f64],
    /// The path parameter at the executing path's start (m).
    pub p_begin: f64,
    /// The executing path's length (m, > 0).
    pub length_m: f64,
}

/// A reference surface plan, ready to be displaced and re-timed per frame.
#[derive(Debug, Clone)]
pub struct SurfacePath {
    points: Vec<Vector3<f64>>,
    normals: Vec<Vector3<f64>>,
    s_m: Vec<f64>,
    s_mid: f64,
    s_axis: Vector3<f64>,
    press_m: f64,
    t_robot_camera: IsometryMatrix3<f64>,
    arm: UrArm,
    path: PathConfig,
    velocity_rad_s: Joints,
    acceleration_rad_s2: Joints,
}

impl SurfacePath {
    /// The plan's waypoints and outward unit normals (camera frame), its stations `s_m` (m
    /// along `s_axis`, the stroke's unit axis in the image plane), its press depth, the
    /// camera's pose `t_robot_camera`, the arm, the path IK's bounds and the joint limits.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        points_camera: Vec<Vector3<f64>>,
        normals_camera: Vec<Vector3<f64>>,
        s_m: Vec<f64>,
        s_axis: Vector3<f64>,
        press_m: f64,
        t_robot_camera: IsometryMatrix3<f64>,
        arm: UrArm,
        path: PathConfig,
        velocity_rad_s: Joints,
        acceleration_rad_s2: Joints,
    ) -> Result<Self> {
        let n = points_camera.len();
        if n < 2 || normals_camera.len() != n || s_m.len() != n {
            return Err(Error::Shape {
                what: "surface path",
                expected: "N ≥ 2 waypoints, one normal and one station each".into(),
                got: format!(
                    "{n} waypoints, {} normals, {} stations",
                    normals_camera.len(),
                    s_m.len()
                ),
            });
        }
        let finite = |v: &Vector3<f64>| v.iter().all(|x| x.is_finite());
        if !(points_camera.iter().all(finite)
            && s_m.iter().all(|x| x.is_finite())
            && finite(&s_axis)
            && press_m.is_finite())
        {
            return Err(Error::InvalidParameter {
                name: "surface path",
                value: f64::NAN,
                reason: "waypoints, stations, axis and press depth must be finite",
            });
        }
        if normals_camera
            .iter()
            .any(|v| (v.norm() - 1.0).abs().partial_cmp(&1e-6) != Some(std::cmp::Ordering::Less))
        {
            return Err(Error::InvalidParameter {
                name: "normals_camera",
                value: f64::NAN,
                reason: "must be unit vectors",
            });
        }
        let limits_ok = velocity_rad_s
            .iter()
            .chain(&acceleration_rad_s2)
            .all(|v| *v > 0.0);
        if !limits_ok {
            return Err(Error::InvalidParameter {
                name: "velocity_rad_s/acceleration_rad_s2",
                value: f64::NAN,
                reason: "joint limits must be positive",
            });
        }
        let path = path.validated()?;
        let s_mid = 0.5 * (s_m[0] + s_m[n - 1]);
        Ok(Self {
            points: points_camera,
            normals: normals_camera,
            s_m,
            s_mid,
            s_axis,
            press_m,
            t_robot_camera,
            arm,
            path,
            velocity_rad_s,
            acceleration_rad_s2,
        })
    }

    /// Number of waypoints.
    pub fn len(&self) -> usize {
        self.points.len()
    }

    /// Whether there are no waypoints (never, for a built path).
    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }

    /// The waypoints (camera frame) displaced by `dz(s) = a_m + b·(s − s_mid)` along the
    /// optical axis.
    pub fn displaced_points(&self, a_m: f64, b: f64) -> Vec<Vector3<f64>> {
        self.points
            .iter()
            .zip(&self.s_m)
            .map(|(p, &s)| Vector3::new(p.x, p.y, p.z + (a_m + b * (s - self.s_mid))))
            .collect()
    }

    /// The tool poses (robot base frame) of the reference displaced by `(a_m, b)` (see the
    /// module doc); `a_m`, `b` finite.
    pub fn poses(&self, a_m: f64, b: f64) -> Result<Vec<IsometryMatrix3<f64>>> {
        for (name, value) in [("a_m", a_m), ("b", b)] {
            if !value.is_finite() {
                return Err(Error::InvalidParameter {
                    name,
                    value,
                    reason: "must be finite",
                });
            }
        }
        let points = self.displaced_points(a_m, b);
        let ax = self.s_axis;
        let normals: Vec<Vector3<f64>> = self
            .normals
            .iter()
            .map(|n| {
                // n = (∇z, −1)/L with L > 0, so n − b·n_z·ŝ = (∇z + b·ŝ, −1)/L
                let k = b * n.z;
                let m = Vector3::new(n.x - k * ax.x, n.y - k * ax.y, n.z - k * ax.z);
                let l = (m.x * m.x + m.y * m.y + m.z * m.z).sqrt();
                Vector3::new(m.x / l, m.y / l, m.z / l)
            })
            .collect();
        let (poses, _roll) = path_tool_poses(&points, &normals, &ax, self.press_m);
        Ok(poses.iter().map(|p| self.t_robot_camera * p).collect())
    }

    /// The rest of the stroke along the reference displaced by `(a_m, b)`, solved from
    /// `seed` (the executing trajectory's joints at the splice sample) and re-timed on `law`:
    /// the path's arc length from its first pose, the waypoint just before the point at the
    /// executing arc-length fraction (less one) as the first solved, the path IK on the
    /// executing branch, then the Hermite re-timing with the joint-limit check. `None` when a
    /// sample breaks the joint velocity or acceleration limits; IK failures are errors.
    pub fn retimed(
        &self,
        a_m: f64,
        b: f64,
        seed: &Joints,
        law: &Law<'_>,
    ) -> Result<Option<Resampled>> {
        if !(law.length_m.is_finite() && law.length_m > 0.0) {
            return Err(Error::InvalidParameter {
                name: "length_m",
                value: law.length_m,
                reason: "the executing path's length must be positive",
            });
        }
        let Some(&p0) = law.p.first() else {
            return Err(Error::InvalidParameter {
                name: "p",
                value: 0.0,
                reason: "the law needs at least one sample",
            });
        };
        let poses = self.poses(a_m, b)?;
        let mut arc = Vec::with_capacity(poses.len());
        arc.push(0.0);
        let mut total = 0.0;
        for w in poses.windows(2) {
            let d = w[1].translation.vector - w[0].translation.vector;
            total += (d.x * d.x + d.y * d.y + d.z * d.z).sqrt();
            arc.push(total);
        }
        let scale = total / law.length_m;
        let a0 = (p0 - law.p_begin) * scale;
        // numpy's searchsorted(arc, a0, side="right") on the nondecreasing arc; NaN sorts last
        let right = if a0.is_nan() {
            arc.len()
        } else {
            arc.partition_point(|&x| x <= a0)
        };
        let j0 = right.saturating_sub(2);
        // the poses as the path IK reads a pose matrix (re-orthonormalised)
        let rest = poses[j0..]
            .iter()
            .enumerate()
            .map(|(i, p)| pose_from_matrix(i, &p.to_homogeneous()))
            .collect::<Result<Vec<_>>>()?;
        let q = solve_path(&self.arm, &rest, seed, &self.path)?;
        resample_scaled_within(
            &arc[j0..],
            &q,
            law.p,
            law.p_dot,
            law.p_ddot,
            law.p_begin,
            scale,
            &self.velocity_rad_s,
            &self.acceleration_rad_s2,
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kinematics::IkConfig;
    use nalgebra::{Matrix3, Rotation3, Translation3};

    /// A straight 12 cm stroke on a flat back 0.5 m in front of a camera looking down at the
    /// table from above the arm's base.
    fn flat_path() -> (SurfacePath, UrArm) {
        let n = 121;
        let points: Vec<Vector3<f64>> = (0..n)
            .map(|i| Vector3::new(0.0, -0.06 + 0.001 * i as f64, 0.5))
            .collect();
        let normals = vec![Vector3::new(0.0, 0.0, -1.0); n];
        let s: Vec<f64> = points.iter().map(|p| p.y).collect();
        // camera 0.8 m above the base, looking down (camera z = −base z), 0.3 m out along x
        let r = Rotation3::from_matrix_unchecked(Matrix3::new(
            1.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, -1.0,
        ));
        let t = IsometryMatrix3::from_parts(Translation3::new(0.3, 0.0, 0.8), r);
        let arm = UrArm::new(crate::kinematics::ur::tests::ur3e());
        let path = SurfacePath::new(
            points,
            normals,
            s,
            Vector3::new(0.0, 1.0, 0.0),
            0.005,
            t,
            arm,
            PathConfig {
                max_step_rad: [0.1; 6],
                ik: IkConfig::default(),
            },
            [3.0; 6],
            [10.0; 6],
        )
        .unwrap();
        (path, arm)
    }

    #[test]
    fn displacement_moves_the_poses_along_the_optical_axis_and_tilts_them() {
        let (path, _) = flat_path();
        let p0 = path.poses(0.0, 0.0).unwrap();
        let p1 = path.poses(0.004, 0.0).unwrap();
        for (a, b) in p0.iter().zip(&p1) {
            // the camera looks down the base's −z: 4 mm farther is 4 mm lower
            let d = b.translation.vector - a.translation.vector;
            assert!((d.z + 0.004).abs() < 1e-12 && d.x.abs() < 1e-12 && d.y.abs() < 1e-12);
        }
        // a slope b tilts the normal by atan(b) about the across axis
        let tilted = path.poses(0.0, 0.05).unwrap();
        let z0 = p0[60].rotation.matrix().column(2).into_owned();
        let z1 = tilted[60].rotation.matrix().column(2).into_owned();
        assert!((z0.angle(&z1) - 0.05_f64.atan()).abs() < 1e-9);
        assert!(path.poses(f64::NAN, 0.0).is_err());
    }

    #[test]
    fn retimed_follows_the_law_and_checks_the_limits() {
        let (path, arm) = flat_path();
        let poses = path.poses(0.0, 0.0).unwrap();
        let seed = arm.ik_all(&poses[0], 0, None).unwrap().joints()[0];
        let length = 0.12;
        // halfway along at 0.02 m/s, 50 samples of 2 ms
        let p: Vec<f64> = (0..50).map(|k| 0.06 + 0.02 * 0.002 * k as f64).collect();
        let (pd, pdd) = (vec![0.02; 50], vec![0.0; 50]);
        let law = Law {
            p: &p,
            p_dot: &pd,
            p_ddot: &pdd,
            p_begin: 0.0,
            length_m: length,
        };
        let r = path.retimed(0.0, 0.0, &seed, &law).unwrap().unwrap();
        assert_eq!(r.q_rad.len(), 6 * 50);
        // the first sample is the TCP at 6 cm along the path
        let q0: Joints = std::array::from_fn(|j| r.q_rad[j]);
        let tcp = arm.fk(&q0).translation.vector;
        assert!((tcp - poses[60].translation.vector).norm() < 1e-6);
        // a law a thousand times faster breaks the velocity limits
        let fast = vec![20.0; 50];
        let law = Law {
            p_dot: &fast,
            ..law
        };
        assert!(path.retimed(0.0, 0.0, &seed, &law).unwrap().is_none());
        let law = Law {
            length_m: 0.0,
            ..law
        };
        assert!(path.retimed(0.0, 0.0, &seed, &law).is_err());
    }

    #[test]
    fn bad_references_are_refused() {
        let (path, arm) = flat_path();
        let pts = path.points.clone();
        let mut nrm = path.normals.clone();
        nrm[3] *= 2.0;
        let build = |n: Vec<Vector3<f64>>, s: Vec<f64>| {
            SurfacePath::new(
                pts.clone(),
                n,
                s,
                Vector3::y(),
                0.005,
                IsometryMatrix3::identity(),
                arm,
                PathConfig::default(),
                [1.0; 6],
                [1.0; 6],
            )
        };
        assert!(build(nrm, path.s_m.clone()).is_err());
        assert!(build(path.normals.clone(), path.s_m[..3].to_vec()).is_err());
        let mut s = path.s_m.clone();
        s[0] = f64::NAN;
        assert!(build(path.normals.clone(), s).is_err());
    }
}
