//! Poses of an arm's links in its base frame from its six joint angles: the chain the
//! self-filter poses its shapes by (`backstroke.arm_shapes.ArmShapes` reads it from a URDF).
//!
//! The chain is a tree of steps in order, parents first. Each step poses one link:
//! `T = T_parent · origin`, then, for a revolute joint, `T · R(axis, q_j)` with the axis in
//! the joint's own frame (Rodrigues: `I + sin q · K + (1 − cos q) · K²`). A step without a
//! parent hangs from the URDF's root, posed in the base frame by `t_base_root`.

use nalgebra::{Matrix3, Matrix4, Vector3};

use crate::error::{Error, Result};

/// One step of the chain.
#[derive(Debug, Clone, PartialEq)]
pub struct ChainStep {
    /// Index of the step posing the parent link; `None`: the URDF's root.
    pub parent: Option<usize>,
    /// The joint's origin in the parent link (4 × 4, metres).
    pub origin: Matrix4<f64>,
    /// The arm joint (0–5) turning the link, `None` for a fixed joint.
    pub joint: Option<usize>,
    /// Which output link this step's pose is, if any.
    pub record: Option<usize>,
}

/// A checked chain (see the module doc).
#[derive(Debug, Clone, PartialEq)]
pub struct LinkChain {
    steps: Vec<ChainStep>,
    /// `K` and `K²` of each arm joint's unit axis (4 × 4, zero translation row and column).
    rodrigues: [(Matrix4<f64>, Matrix4<f64>); 6],
    t_base_root: Matrix4<f64>,
    links: usize,
}

fn skew4(u: &Vector3<f64>) -> Matrix4<f64> {
    let k3 = Matrix3::new(0.0, -u.z, u.y, u.z, 0.0, -u.x, -u.y, u.x, 0.0);
    let mut k = Matrix4::zeros();
    k.fixed_view_mut::<3, 3>(0, 0).copy_from(&k3);
    k
}

impl LinkChain {
    /// The chain of `steps` with the arm joints' `axes` (each joint's own frame), the root's
    /// pose in the base frame and the number of output links. Refuses a step whose parent
    /// is not an earlier step, a joint index past 5, an output link past `links`, a zero or
    /// non-finite axis and non-finite matrices.
    pub fn new(
        steps: Vec<ChainStep>,
        axes: [Vector3<f64>; 6],
        t_base_root: Matrix4<f64>,
        links: usize,
    ) -> Result<Self> {
        let bad = |reason: String| Err(Error::RobotModel { reason });
        for (i, s) in steps.iter().enumerate() {
            if s.parent.is_some_and(|p| p >= i) {
                return bad(format!(
                    "link chain step {i}: its parent is not an earlier step"
                ));
            }
            if s.joint.is_some_and(|j| j >= 6) || s.record.is_some_and(|r| r >= links) {
                return bad(format!(
                    "link chain step {i}: joint or link index out of range"
                ));
            }
            if s.origin.iter().any(|v| !v.is_finite()) {
                return bad(format!("link chain step {i}: its origin is not finite"));
            }
        }
        if t_base_root.iter().any(|v| !v.is_finite()) {
            return bad("link chain: the root's pose is not finite".into());
        }
        let mut rodrigues = [(Matrix4::zeros(), Matrix4::zeros()); 6];
        for (j, axis) in axes.iter().enumerate() {
            let n = axis.norm();
            if !(n.is_finite() && n > 0.0) {
                return bad(format!(
                    "link chain: joint {j}'s axis is zero or not finite"
                ));
            }
            let k = skew4(&(axis / n));
            rodrigues[j] = (k, k * k);
        }
        Ok(Self {
            steps,
            rodrigues,
            t_base_root,
            links,
        })
    }

    /// Number of output links.
    pub fn links(&self) -> usize {
        self.links
    }

    /// The output links' poses in the base frame at joint angles `q_rad` (links not posed by
    /// any step stay the identity).
    pub fn poses(&self, q_rad: &[f64; 6]) -> Vec<Matrix4<f64>> {
        let mut at: Vec<Matrix4<f64>> = Vec::with_capacity(self.steps.len());
        let mut out = vec![Matrix4::identity(); self.links];
        for s in &self.steps {
            let parent = s.parent.map_or(&self.t_base_root, |p| &at[p]);
            let mut t = parent * s.origin;
            if let Some(j) = s.joint {
                let (k, kk) = &self.rodrigues[j];
                let (sin, cos) = q_rad[j].sin_cos();
                t *= Matrix4::identity() + k * sin + kk * (1.0 - cos);
            }
            if let Some(r) = s.record {
                out[r] = t;
            }
            at.push(t);
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn two_link() -> LinkChain {
        let mut o = Matrix4::identity();
        o[(2, 3)] = 0.1;
        let steps = vec![
            ChainStep {
                parent: None,
                origin: o,
                joint: Some(0),
                record: Some(0),
            },
            ChainStep {
                parent: Some(0),
                origin: o,
                joint: Some(1),
                record: Some(1),
            },
        ];
        let axes = [
            Vector3::z(),
            Vector3::y(),
            Vector3::z(),
            Vector3::z(),
            Vector3::z(),
            Vector3::z(),
        ];
        LinkChain::new(steps, axes, Matrix4::identity(), 2).unwrap()
    }

    #[test]
    fn poses_a_planar_chain() {
        let c = two_link();
        let p = c.poses(&[0.3, std::f64::consts::FRAC_PI_2, 0.0, 0.0, 0.0, 0.0]);
        assert!((p[0][(2, 3)] - 0.1).abs() < 1e-15);
        assert!((p[1][(2, 3)] - 0.2).abs() < 1e-15);
        // the second joint turns about y by 90°: its z axis lies along the first link's x
        let z1 = p[1].fixed_view::<3, 1>(0, 2).into_owned();
        assert!((z1 - Vector3::new(0.3_f64.cos(), 0.3_f64.sin(), 0.0)).norm() < 1e-12);
    }

    #[test]
    fn refuses_a_forward_parent_and_a_zero_axis() {
        let step = ChainStep {
            parent: Some(0),
            origin: Matrix4::identity(),
            joint: None,
            record: None,
        };
        let axes = [Vector3::z(); 6];
        assert!(LinkChain::new(vec![step], axes, Matrix4::identity(), 1).is_err());
        let mut axes = axes;
        axes[3] = Vector3::zeros();
        assert!(LinkChain::new(vec![], axes, Matrix4::identity(), 1).is_err());
    }
}
