//! The frame the surface is fitted in: the back's principal plane, from the main region's
//! moments (its centroid the origin, its least-variance axis the outward normal `n0`), `e1`
//! along the path in that plane and `e2 = n0 × e1` across it.

use nalgebra::{Matrix3, SymmetricEigen, Vector3};

use crate::camera::Intrinsics;

use super::band::Moments;
use super::curve::ImageCurve;

/// The surface frame (camera frame, metres): heights `h(a, b)` are measured along `n0` from
/// the point `origin + a·e1 + b·e2`.
pub(super) struct PlaneFrame {
    /// The back's centroid.
    pub origin: Vector3<f64>,
    /// Along the path: the path's chord on the plane, projected into it.
    pub e1: Vector3<f64>,
    /// Across the path, `n0 × e1`.
    pub e2: Vector3<f64>,
    /// Outward plane normal (towards the camera).
    pub n0: Vector3<f64>,
}

impl PlaneFrame {
    /// The frame of a region whose points' moments about `reference` (camera frame) are
    /// `moments` (at least one point), for the path `curve` between arc lengths `l0` and `l1`
    /// (pixels). A path whose chord is normal to the plane (or a point) takes the region's
    /// widest axis as `e1`.
    pub(super) fn of_region(
        moments: &Moments,
        reference: [f64; 3],
        intrinsics: &Intrinsics,
        curve: &ImageCurve,
        l0: f64,
        l1: f64,
    ) -> Self {
        let nm = moments.n as f64;
        let mean = Vector3::from(moments.s) / nm;
        let origin = Vector3::from(reference) + mean;
        let ss = moments.ss;
        let cov = Matrix3::new(
            ss[0], ss[1], ss[2], ss[1], ss[3], ss[4], ss[2], ss[4], ss[5],
        ) - mean * mean.transpose() * nm;
        let eig = SymmetricEigen::new(cov);
        let order = {
            let mut o = [0usize, 1, 2];
            o.sort_by(|&a, &b| eig.eigenvalues[a].total_cmp(&eig.eigenvalues[b]));
            o
        };
        let mut n0: Vector3<f64> = eig.eigenvectors.column(order[0]).into_owned();
        if n0.dot(&origin) > 0.0 {
            n0 = -n0;
        }
        // e1: the path's direction (first to last station's ray at the plane), in the plane.
        let on_plane = |px: [f64; 2]| -> Vector3<f64> {
            let r = Vector3::from(intrinsics.deproject(px[0], px[1], 1.0));
            r * (origin.dot(&n0) / r.dot(&n0))
        };
        let (ps, _) = curve.at(l0);
        let (pe, _) = curve.at(l1);
        let chord = on_plane(pe) - on_plane(ps);
        let mut e1 = chord - n0 * chord.dot(&n0);
        if e1.norm().is_nan() || e1.norm() <= 1e-9 {
            e1 = eig.eigenvectors.column(order[2]).into_owned();
            e1 -= n0 * e1.dot(&n0);
        }
        let e1 = e1.normalize();
        let e2 = n0.cross(&e1);
        Self { origin, e1, e2, n0 }
    }

    /// A camera point's coordinates in the frame: `[a, b, h]` (metres; NaN stays NaN).
    #[inline]
    pub(super) fn local(&self, q: &[f64; 3]) -> [f64; 3] {
        let o = &self.origin;
        let d = [q[0] - o.x, q[1] - o.y, q[2] - o.z];
        let dot = |e: &Vector3<f64>| d[0] * e.x + d[1] * e.y + d[2] * e.z;
        [dot(&self.e1), dot(&self.e2), dot(&self.n0)]
    }
}
