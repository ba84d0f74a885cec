//! Clearance between the arm and the person's body along a whole motion.
//!
//! The body is a closed, outward-oriented triangle mesh in the robot base frame, held as a
//! parry [`TriMesh`] (its BVH accelerates every query). Distances are *signed*: positive
//! outside the body, negative when a shape reaches inside it.
//!
//! How inside-ness is decided. A triangle soup has no inside, so [`Body::from_mesh`] first
//! welds exact duplicate vertices (parry's `MERGE_DUPLICATE_VERTICES`), then refuses a mesh
//! that is not closed and consistently wound (every directed edge must appear once and its
//! reverse once) or whose faces point inwards (negative volume). The mesh is built with
//! `TriMeshFlags::ORIENTED`, so parry computes angle-weighted pseudo-normals of its vertices
//! and edges; the side of a point is then the sign of (point − closest surface point) ·
//! pseudo-normal, which is exact for closed manifold meshes (Bærentzen & Aanæs, 2005).
//! `FIX_INTERNAL_EDGES` only changes contact manifolds of physics engines and is not used.
//!
//! Signed distance of a shape (core ⊕ ball of radius r: a capsule is a segment ⊕ r, a
//! sphere a point ⊕ r, a box itself with r = 0):
//! - core disjoint from the surface (parry's `distance` > 0) and outside: `d − r`, exact;
//! - core disjoint and inside (the whole core is in the body): `−d − r`, negative;
//! - core touching or crossing the surface: `min(0, sdf at samples of the core) − r`, which
//!   is ≤ −r, i.e. never positive.
//!
//! The two penetration values are upper bounds of the true (more negative) depth: enough to
//! refuse, which is all a clearance check must do with them.
//!
//! Speed along a motion. The signed distance is 1-Lipschitz in the shape's displacement: if
//! every point of a shape moved at most δ since a sample where its exact distance was `d`,
//! its distance now is at least `d − δ`. A sample whose bound cannot beat the current
//! minimum (or, for [`check_clearance`], cannot go below the clearance) is skipped without a
//! mesh query. [`check_clearance`] is exact at its threshold; [`clearance`] reports minima
//! exact or within a tolerance the caller picks.

use std::collections::HashMap;

use nalgebra::{Isometry3, Point3, Vector3};
use parry3d_f64::partitioning::BvhNode;
use parry3d_f64::query::{self, PointQuery, PointQueryWithLocation};
use parry3d_f64::shape::{Cuboid, TriMesh, TriMeshFlags, Triangle};

use crate::error::{coordinates, non_negative, positive, Error, Result, MAX_COORDINATE_M};
use crate::scene::shapes::{validate_shapes, LinkPoses, LinkShape, Placed};

/// Triangles with a smaller area (m²) are refused: they have no normal.
pub const MIN_TRIANGLE_AREA_M2: f64 = 1e-14;

/// A person's body (the torso) as a closed triangle mesh in the robot base frame.
#[derive(Clone)]
pub struct Body {
    mesh: TriMesh,
}

impl std::fmt::Debug for Body {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Body")
            .field("vertices", &self.mesh.vertices().len())
            .field("triangles", &self.mesh.num_triangles())
            .finish()
    }
}

impl Body {
    /// Builds the body from vertices (m, base frame) and faces (vertex indices,
    /// counter-clockwise seen from outside). Refuses meshes that have no inside: see the
    /// module docs.
    pub fn from_mesh(vertices: Vec<Point3<f64>>, faces: Vec<[u32; 3]>) -> Result<Body> {
        let bad = |reason: String| Error::BodyMesh { reason };
        if vertices.is_empty() || faces.is_empty() {
            return Err(bad(format!(
                "needs vertices and faces, got {} vertices and {} faces",
                vertices.len(),
                faces.len()
            )));
        }
        for (i, p) in vertices.iter().enumerate() {
            coordinates("vertices", i, None, p.coords.as_slice())?;
        }
        let n = vertices.len();
        if let Some((i, f)) = faces
            .iter()
            .enumerate()
            .find(|(_, f)| f.iter().any(|&k| k as usize >= n))
        {
            return Err(bad(format!(
                "face {i} = {f:?} indexes past the {n} vertices"
            )));
        }
        for (i, f) in faces.iter().enumerate() {
            let [a, b, c] = f.map(|k| vertices[k as usize]);
            if 0.5 * (b - a).cross(&(c - a)).norm() < MIN_TRIANGLE_AREA_M2 {
                return Err(bad(format!("face {i} = {f:?} has no area")));
            }
        }
        let flags = TriMeshFlags::ORIENTED | TriMeshFlags::MERGE_DUPLICATE_VERTICES;
        let mesh = TriMesh::with_flags(vertices, faces, flags)
            .map_err(|e| bad(format!("parry refused it: {e:?}")))?;
        check_closed(mesh.indices())?;
        let volume: f64 = mesh
            .triangles()
            .map(|t| t.a.coords.dot(&t.b.coords.cross(&t.c.coords)) / 6.0)
            .sum();
        if !volume.is_finite() {
            return Err(bad(format!("its enclosed volume is {volume}")));
        }
        if volume <= 0.0 {
            return Err(bad(format!(
                "its faces are wound inwards (enclosed volume {volume:.3e} m³ ≤ 0); \
                 reverse each face's vertex order"
            )));
        }
        Ok(Body { mesh })
    }

    /// The parry mesh (after welding duplicate vertices).
    pub fn mesh(&self) -> &TriMesh {
        &self.mesh
    }

    /// Enclosed volume (m³).
    pub fn volume_m3(&self) -> f64 {
        self.mesh
            .triangles()
            .map(|t| t.a.coords.dot(&t.b.coords.cross(&t.c.coords)) / 6.0)
            .sum()
    }

    /// Signed distance of a point to the body's surface (m): negative inside. The point must
    /// be finite and within [`MAX_COORDINATE_M`] of the base
    /// (`index` names it in the error).
    pub fn signed_distance(&self, index: usize, p: &Point3<f64>) -> Result<f64> {
        coordinates("points", index, None, p.coords.as_slice())?;
        Ok(self.signed_distance_of(p))
    }

    /// [`Body::signed_distance`] of a point already known to be in range.
    fn signed_distance_of(&self, p: &Point3<f64>) -> f64 {
        let (proj, _) = self.mesh.project_local_point_and_get_location(p, false);
        let d = (p - proj.point).norm();
        if proj.is_inside {
            -d
        } else {
            d
        }
    }

    /// Whether a point is inside the body.
    pub fn contains(&self, p: &Point3<f64>) -> bool {
        self.mesh.contains_local_point(p)
    }

    /// Signed distance of a placed shape to the body (m), and whether the value is exact (the
    /// shape is outside) or an upper bound of a penetration (≤ 0). See the module docs.
    pub fn shape_signed_distance(&self, shape: &Placed) -> (f64, bool) {
        self.shape_signed_distance_warm(shape, &mut None, 0.0)
    }

    /// [`Body::shape_signed_distance`], starting the mesh search at the triangle in `warm`
    /// and leaving the closest triangle there for the next call; a capsule's distance may
    /// come out up to `slack_m` too large (see [`Body::segment_distance`]).
    pub fn shape_signed_distance_warm(
        &self,
        shape: &Placed,
        warm: &mut Option<u32>,
        slack_m: f64,
    ) -> (f64, bool) {
        let id = Isometry3::identity();
        let (core_d, radius, probe, samples): (f64, f64, Point3<f64>, Vec<Point3<f64>>) =
            match *shape {
                Placed::Sphere { c, r } => return self.sphere(c, r),
                Placed::Capsule { a, b, r } => {
                    if (b - a).norm() < 1e-12 {
                        return self.sphere(a, r);
                    }
                    let (d, tri) = self.segment_distance(&a, &b, *warm, slack_m);
                    *warm = Some(tri);
                    let samples = (0..=CORE_SAMPLES)
                        .map(|k| a + (b - a) * (k as f64 / CORE_SAMPLES as f64))
                        .collect();
                    (d, r, a, samples)
                }
                Placed::Box { pose, half } => {
                    let iso = pose.isometry();
                    let d = query::distance(&id, &self.mesh, &iso, &Cuboid::new(half))
                        .expect("parry supports box–mesh distance");
                    let (corners, _) = shape.control_points();
                    let mut samples = corners.to_vec();
                    samples.push(Point3::from(pose.t));
                    (d, 0.0, Point3::from(pose.t), samples)
                }
            };
        if core_d > 0.0 {
            if self.contains(&probe) {
                (-core_d - radius, false)
            } else {
                (core_d - radius, true)
            }
        } else {
            let deepest = samples
                .iter()
                .map(|p| self.signed_distance_of(p))
                .fold(0.0, f64::min);
            (deepest - radius, false)
        }
    }

    /// Unsigned distance from the segment `a`–`b` to the surface (m) and the closest
    /// triangle, walking the mesh's BVH. `warm` (a triangle that was closest a moment ago)
    /// gives the search a tight first bound. With `slack_m > 0` the search stops looking for
    /// triangles less than `slack_m` closer than the best found, so the distance returned is
    /// at most `slack_m` above the exact one: far from a curved body, many triangles lie
    /// within a hair of the minimum and an exact search must visit them all.
    pub fn segment_distance(
        &self,
        a: &Point3<f64>,
        b: &Point3<f64>,
        warm: Option<u32>,
        slack_m: f64,
    ) -> (f64, u32) {
        let tri = |i: u32| self.mesh.triangle(i);
        let (warm_d, warm_id) = match warm {
            Some(i) if (i as usize) < self.mesh.num_triangles() => {
                (segment_triangle_distance(a, b, &tri(i)), i)
            }
            _ => (f64::MAX, u32::MAX),
        };
        // Lower bound of a node: the segment is covered by balls of radius `reach` around
        // `k` evenly spaced points, so min over them of (point–box distance) − reach bounds
        // the segment–box distance. Much tighter than the segment's bounding box for a
        // tilted link.
        let k = ((b - a).norm() / BOUND_SPACING_M).ceil().clamp(1.0, 8.0) as usize;
        let reach = 0.5 * (b - a).norm() / k as f64;
        let mut probes = [Point3::origin(); 8];
        for (j, p) in probes.iter_mut().enumerate().take(k) {
            *p = a + (b - a) * ((j as f64 + 0.5) / k as f64);
        }
        let found = self.mesh.bvh().find_best(
            warm_d,
            |node: &BvhNode, _| {
                let (lo, hi) = (node.mins(), node.maxs());
                let mut d2 = f64::INFINITY;
                for p in &probes[..k] {
                    let gap = Vector3::new(
                        (lo.x - p.x).max(p.x - hi.x).max(0.0),
                        (lo.y - p.y).max(p.y - hi.y).max(0.0),
                        (lo.z - p.z).max(p.z - hi.z).max(0.0),
                    );
                    d2 = d2.min(gap.norm_squared());
                }
                d2.sqrt() - reach + slack_m
            },
            |i, _| Some(segment_triangle_distance(a, b, &tri(i))),
        );
        match found {
            Some((i, d)) => (d, i),
            None => (warm_d, warm_id),
        }
    }

    fn sphere(&self, c: Point3<f64>, r: f64) -> (f64, bool) {
        let d = self.signed_distance_of(&c);
        (d - r, d > 0.0)
    }
}

/// Spacing of the points whose balls cover a segment in the BVH's node bound (m).
const BOUND_SPACING_M: f64 = 0.02;

/// Exact distance between the segment `p`–`q` and a triangle: zero when the segment
/// pierces it, else the least of its end points to the triangle and the segment to the
/// triangle's edges (where the minimum of two disjoint convex sets must lie).
pub fn segment_triangle_distance(p: &Point3<f64>, q: &Point3<f64>, t: &Triangle) -> f64 {
    if segment_pierces(p, q, t) {
        return 0.0;
    }
    let mut d2 = f64::INFINITY;
    for e in [(t.a, t.b), (t.b, t.c), (t.c, t.a)] {
        d2 = d2.min(segment_segment_distance2(p, q, &e.0, &e.1));
    }
    for x in [p, q] {
        let proj = t.project_local_point(x, false);
        d2 = d2.min((x - proj.point).norm_squared());
    }
    d2.sqrt()
}

/// Whether the segment crosses the triangle's interior (Möller–Trumbore on [0, 1]).
fn segment_pierces(p: &Point3<f64>, q: &Point3<f64>, t: &Triangle) -> bool {
    let dir = q - p;
    let (e1, e2) = (t.b - t.a, t.c - t.a);
    let h = dir.cross(&e2);
    let det = e1.dot(&h);
    if det.abs() < 1e-18 {
        return false; // parallel: the edge and end-point terms cover it
    }
    let inv = 1.0 / det;
    let s = p - t.a;
    let u = s.dot(&h) * inv;
    if !(0.0..=1.0).contains(&u) {
        return false;
    }
    let qv = s.cross(&e1);
    let v = dir.dot(&qv) * inv;
    if v < 0.0 || u + v > 1.0 {
        return false;
    }
    let along = e2.dot(&qv) * inv;
    (0.0..=1.0).contains(&along)
}

/// Squared distance between segments `p1`–`q1` and `p2`–`q2` (Ericson, *Real-Time Collision
/// Detection*, 5.1.9).
fn segment_segment_distance2(
    p1: &Point3<f64>,
    q1: &Point3<f64>,
    p2: &Point3<f64>,
    q2: &Point3<f64>,
) -> f64 {
    let (d1, d2, r) = (q1 - p1, q2 - p2, p1 - p2);
    let (a, e, f) = (d1.norm_squared(), d2.norm_squared(), d2.dot(&r));
    let eps = 1e-24;
    let (s, t) = if a <= eps && e <= eps {
        (0.0, 0.0)
    } else if a <= eps {
        (0.0, (f / e).clamp(0.0, 1.0))
    } else {
        let c = d1.dot(&r);
        if e <= eps {
            ((-c / a).clamp(0.0, 1.0), 0.0)
        } else {
            let b = d1.dot(&d2);
            let denom = a * e - b * b;
            let mut s = if denom > eps * a * e {
                ((b * f - c * e) / denom).clamp(0.0, 1.0)
            } else {
                0.0
            };
            let mut t = (b * s + f) / e;
            if t < 0.0 {
                t = 0.0;
                s = (-c / a).clamp(0.0, 1.0);
            } else if t > 1.0 {
                t = 1.0;
                s = ((b - c) / a).clamp(0.0, 1.0);
            }
            (s, t)
        }
    };
    (r + d1 * s - d2 * t).norm_squared()
}

/// Samples along a capsule's core used to estimate a penetration's depth.
const CORE_SAMPLES: usize = 16;

/// Closed and consistently wound: each directed edge once, and its reverse once.
fn check_closed(faces: &[[u32; 3]]) -> Result<()> {
    let mut directed: HashMap<(u32, u32), usize> = HashMap::with_capacity(3 * faces.len());
    for (i, f) in faces.iter().enumerate() {
        for k in 0..3 {
            let e = (f[k], f[(k + 1) % 3]);
            if let Some(first) = directed.insert(e, i) {
                return Err(Error::BodyMesh {
                    reason: format!(
                        "faces {first} and {i} both run along edge {} → {}: the winding is \
                         inconsistent or the edge is shared by more than two faces",
                        e.0, e.1
                    ),
                });
            }
        }
    }
    for (&(a, b), &face) in &directed {
        if !directed.contains_key(&(b, a)) {
            return Err(Error::BodyMesh {
                reason: format!(
                    "it is not closed: edge {a} → {b} of face {face} has no neighbour \
                     (inside and outside are undefined for an open mesh)"
                ),
            });
        }
    }
    Ok(())
}

/// The closest approach of one arm shape to the body along a motion.
#[derive(Debug, Clone, PartialEq)]
pub struct ShapeClearance {
    /// Index of the shape in the list passed.
    pub shape: usize,
    /// Its name.
    pub name: String,
    /// Its link.
    pub link: usize,
    /// Smallest signed distance to the body over the motion (m; ≤ 0 means touching or
    /// inside).
    pub min_distance_m: f64,
    /// Configuration index where it occurs (the first one, on ties).
    pub sample: usize,
}

/// Closest approach of every checked shape (those on links not allowed to touch).
#[derive(Debug, Clone, PartialEq)]
pub struct ClearanceReport {
    /// One entry per checked shape, in the order given.
    pub shapes: Vec<ShapeClearance>,
    /// Configurations in the motion.
    pub samples: usize,
    /// Mesh queries actually run (the rest were bounded away by motion coherence).
    pub mesh_queries: usize,
}

impl ClearanceReport {
    /// The checked shape that comes closest, if any shape was checked.
    pub fn closest(&self) -> Option<&ShapeClearance> {
        self.shapes
            .iter()
            .min_by(|a, b| a.min_distance_m.total_cmp(&b.min_distance_m))
    }
}

/// Closest approach of every shape not on a `touch_allowed` link, over every configuration
/// of `poses` (base frame).
///
/// Each minimum is at most `tolerance_m` (≥ 0) above the true minimum over the motion, and
/// never below it: samples that motion coherence bounds above `best − tolerance_m` are
/// skipped, and the mesh search stops once no triangle can be `tolerance_m` closer.
/// `tolerance_m = 0` gives the exact minimum; 1 mm makes a long motion many times cheaper. [`check_clearance`] needs no
/// tolerance: it is exact at its threshold.
pub fn clearance(
    body: &Body,
    shapes: &[LinkShape],
    poses: &LinkPoses<'_>,
    touch_allowed: &[usize],
    tolerance_m: f64,
) -> Result<ClearanceReport> {
    non_negative("tolerance_m", tolerance_m)?;
    if tolerance_m > MAX_COORDINATE_M {
        return Err(Error::InvalidParameter {
            name: "tolerance_m",
            value: tolerance_m,
            reason: "must be at most 1000 m",
        });
    }
    scan_all(
        body,
        shapes,
        poses,
        touch_allowed,
        f64::INFINITY,
        tolerance_m,
    )
}

/// Refuses a motion in which any shape not on a `touch_allowed` link comes closer to the
/// body than `clearance_m` (> 0; touching and penetration are always refused). The error
/// names the shape that comes closest, with its exact distance and configuration index.
pub fn check_clearance(
    body: &Body,
    shapes: &[LinkShape],
    poses: &LinkPoses<'_>,
    touch_allowed: &[usize],
    clearance_m: f64,
) -> Result<()> {
    positive("clearance_m", clearance_m)?;
    if clearance_m > MAX_COORDINATE_M {
        return Err(Error::InvalidParameter {
            name: "clearance_m",
            value: clearance_m,
            reason: "must be at most 1000 m",
        });
    }
    let report = scan_all(body, shapes, poses, touch_allowed, clearance_m, 0.0)?;
    match report.closest() {
        Some(c) if c.min_distance_m < clearance_m => Err(Error::Clearance {
            what: c.name.clone(),
            index: c.sample,
            distance_m: c.min_distance_m,
            clearance_m,
        }),
        _ => Ok(()),
    }
}

fn scan_all(
    body: &Body,
    shapes: &[LinkShape],
    poses: &LinkPoses<'_>,
    touch_allowed: &[usize],
    skip_at_or_above: f64,
    tolerance_m: f64,
) -> Result<ClearanceReport> {
    let n_links = poses.n_links();
    validate_shapes(shapes, n_links)?;
    if let Some(&l) = touch_allowed.iter().find(|&&l| l >= n_links) {
        return Err(Error::InvalidParameter {
            name: "touch_allowed",
            value: l as f64,
            reason: "names a link index past the link poses' link count",
        });
    }
    let mut report = ClearanceReport {
        shapes: Vec::new(),
        samples: poses.n_configs(),
        mesh_queries: 0,
    };
    for (index, shape) in shapes.iter().enumerate() {
        if touch_allowed.contains(&shape.link) {
            continue;
        }
        let (min_distance_m, sample, queries) =
            scan(body, shape, poses, skip_at_or_above, tolerance_m);
        report.mesh_queries += queries;
        report.shapes.push(ShapeClearance {
            shape: index,
            name: shape.name.clone(),
            link: shape.link,
            min_distance_m,
            sample,
        });
    }
    Ok(report)
}

/// Minimum signed distance of one shape over the motion; samples whose lower bound is at or
/// above `min(best so far − tolerance, skip_at_or_above)` are not queried. Returns (min,
/// sample, queries).
fn scan(
    body: &Body,
    shape: &LinkShape,
    poses: &LinkPoses<'_>,
    skip_at_or_above: f64,
    tolerance_m: f64,
) -> (f64, usize, usize) {
    let mut best = (f64::INFINITY, 0usize);
    let mut reference: Option<(Placed, f64)> = None;
    let mut queries = 0;
    let mut warm = None;
    // A skipped sample's distance is at least `best − tolerance`, an early-stopped mesh
    // search at most `slack` above the truth: the minimum stays within the tolerance. The
    // search's slack weakens the lower bounds, so it takes only half.
    let slack = 0.5 * tolerance_m;
    for i in 0..poses.n_configs() {
        let placed = Placed::new(&shape.geometry, &poses.pose(i, shape.link));
        if let Some((ref_shape, ref_d)) = &reference {
            let lower_bound = ref_d - ref_shape.max_displacement(&placed);
            if lower_bound >= (best.0 - tolerance_m).min(skip_at_or_above) {
                continue;
            }
        }
        let (d, exact) = body.shape_signed_distance_warm(&placed, &mut warm, slack);
        queries += 1;
        if d < best.0 {
            best = (d, i);
        }
        // The exact distance here is at least d − slack: a valid base for lower bounds.
        reference = exact.then_some((placed, d - slack));
    }
    (best.0, best.1, queries)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::shapes::{Geometry, Rigid};
    use ndarray::Array4;

    /// The box [−hx, hx] × [−hy, hy] × [−hz, hz], outward winding.
    pub(crate) fn box_mesh(h: [f64; 3]) -> (Vec<Point3<f64>>, Vec<[u32; 3]>) {
        let v: Vec<Point3<f64>> = (0..8)
            .map(|k| {
                let s = |bit: usize| if k & (1 << bit) == 0 { -1.0 } else { 1.0 };
                Point3::new(s(0) * h[0], s(1) * h[1], s(2) * h[2])
            })
            .collect();
        // Corners by bits (x, y, z); each face as two triangles, counter-clockwise outside.
        let quads = [
            [0, 2, 3, 1], // z = −h
            [4, 5, 7, 6], // z = +h
            [0, 1, 5, 4], // y = −h
            [2, 6, 7, 3], // y = +h
            [0, 4, 6, 2], // x = −h
            [1, 3, 7, 5], // x = +h
        ];
        let f = quads
            .iter()
            .flat_map(|q| [[q[0], q[1], q[2]], [q[0], q[2], q[3]]])
            .collect();
        (v, f)
    }

    fn body() -> Body {
        let (v, f) = box_mesh([0.2, 0.15, 0.1]);
        Body::from_mesh(v, f).unwrap()
    }

    fn capsule(name: &str, link: usize, a: [f64; 3], b: [f64; 3], r: f64) -> LinkShape {
        LinkShape {
            name: name.into(),
            link,
            geometry: Geometry::Capsule {
                a_m: a,
                b_m: b,
                radius_m: r,
            },
        }
    }

    fn translations(ts: &[[[f64; 3]; 2]]) -> Array4<f64> {
        let mut a = Array4::<f64>::zeros((ts.len(), 2, 4, 4));
        for (c, pair) in ts.iter().enumerate() {
            for (l, t) in pair.iter().enumerate() {
                for i in 0..4 {
                    a[(c, l, i, i)] = 1.0;
                }
                for i in 0..3 {
                    a[(c, l, i, 3)] = t[i];
                }
            }
        }
        a
    }

    #[test]
    fn point_distance_to_a_box_is_analytic_and_signed() {
        let b = body();
        assert!((b.volume_m3() - 0.4 * 0.3 * 0.2).abs() < 1e-12);
        // Outside a face, an edge and a corner; inside.
        let cases = [
            ([0.0, 0.0, 0.25], 0.15),
            ([0.3, 0.25, 0.0], (0.1f64).hypot(0.1)),
            ([0.3, 0.25, 0.2], (0.01f64 + 0.01 + 0.01).sqrt()),
            ([0.0, 0.0, 0.05], -0.05),
            ([0.15, 0.0, 0.0], -0.05),
        ];
        for (p, want) in cases {
            let d = b.signed_distance(0, &Point3::from(p)).unwrap();
            assert!((d - want).abs() < 1e-12, "{p:?}: {d} vs {want}");
        }
    }

    #[test]
    fn capsule_distance_is_analytic_outside_and_negative_inside() {
        let b = body();
        let id = Rigid::from_isometry(&Isometry3::identity());
        // Horizontal capsule 5 cm above the top face.
        let over = Placed::new(
            &Geometry::Capsule {
                a_m: [-0.5, 0.0, 0.17],
                b_m: [0.5, 0.0, 0.17],
                radius_m: 0.02,
            },
            &id,
        );
        let (d, exact) = b.shape_signed_distance(&over);
        assert!(exact && (d - 0.05).abs() < 1e-9, "{d}");
        // Crossing the top face: 3 cm of the core inside.
        let crossing = Placed::new(
            &Geometry::Capsule {
                a_m: [0.0, 0.0, 0.07],
                b_m: [0.0, 0.0, 0.3],
                radius_m: 0.01,
            },
            &id,
        );
        let (d, exact) = b.shape_signed_distance(&crossing);
        assert!(!exact && d <= -0.01 && (d + 0.04).abs() < 1e-9, "{d}");
        // Entirely inside, its core 10 cm from the nearest face.
        let buried = Placed::new(
            &Geometry::Capsule {
                a_m: [-0.05, 0.0, 0.0],
                b_m: [0.05, 0.0, 0.0],
                radius_m: 0.01,
            },
            &id,
        );
        let (d, exact) = b.shape_signed_distance(&buried);
        assert!(!exact && (d + 0.11).abs() < 1e-9, "{d}");
        // A box 3 cm beside the +x face, and one overlapping it.
        let beside = Placed::new(
            &Geometry::Box {
                centre_m: [0.28, 0.0, 0.0],
                half_extents_m: [0.05, 0.05, 0.05],
            },
            &id,
        );
        let (d, exact) = b.shape_signed_distance(&beside);
        assert!(exact && (d - 0.03).abs() < 1e-9, "{d}");
        let overlapping = Placed::new(
            &Geometry::Box {
                centre_m: [0.2, 0.0, 0.0],
                half_extents_m: [0.05, 0.05, 0.05],
            },
            &id,
        );
        assert!(b.shape_signed_distance(&overlapping).0 <= 0.0);
    }

    #[test]
    fn motion_minimum_is_exact_and_allowed_links_are_ignored() {
        let b = body();
        // Link 0 sinks from 10 cm above the top face to 2 cm and back; link 1 (the pad)
        // presses 1 cm into the body throughout.
        let n = 401;
        let ts: Vec<[[f64; 3]; 2]> = (0..n)
            .map(|i| {
                let t = i as f64 / (n - 1) as f64;
                let h = 0.1 + 0.02 + 0.08 * (2.0 * std::f64::consts::PI * t).cos();
                [[0.1 * t, 0.0, 0.1 + h], [0.0, 0.0, 0.1]]
            })
            .collect();
        let poses_arr = translations(&ts);
        let poses = LinkPoses::new("link_poses", poses_arr.view()).unwrap();
        let shapes = [
            capsule("wrist", 0, [-0.05, 0.0, 0.0], [0.05, 0.0, 0.0], 0.01),
            capsule("pad", 1, [0.0, 0.0, 0.0], [0.0, 0.0, 0.02], 0.02),
        ];
        let r = clearance(&b, &shapes, &poses, &[1], 0.0).unwrap();
        assert_eq!(r.shapes.len(), 1);
        let wrist = &r.shapes[0];
        // Lowest at t = 0.5 (sample 200): core 4 cm above the face, radius 1 cm.
        assert_eq!(wrist.sample, 200);
        assert!((wrist.min_distance_m - 0.03).abs() < 1e-9, "{wrist:?}");
        assert!(
            r.mesh_queries < n,
            "coherence skipped nothing: {}",
            r.mesh_queries
        );

        let coarse = clearance(&b, &shapes, &poses, &[1], 0.005).unwrap();
        let c = &coarse.shapes[0];
        assert!(
            c.min_distance_m >= wrist.min_distance_m
                && c.min_distance_m - 0.005 <= wrist.min_distance_m
        );
        assert!(coarse.mesh_queries < r.mesh_queries);

        // Brute force over every sample agrees.
        let brute = (0..n)
            .map(|i| {
                b.shape_signed_distance(&Placed::new(&shapes[0].geometry, &poses.pose(i, 0)))
                    .0
            })
            .fold(f64::INFINITY, f64::min);
        assert!((brute - wrist.min_distance_m).abs() < 1e-12);

        assert!(check_clearance(&b, &shapes, &poses, &[1], 0.02).is_ok());
        let e = check_clearance(&b, &shapes, &poses, &[1], 0.05).unwrap_err();
        assert!(matches!(
            &e,
            Error::Clearance { what, index: 200, distance_m, .. }
                if what == "wrist" && (distance_m - 0.03).abs() < 1e-9
        ));
        // Without the allowance, the pad's penetration is refused with a negative distance.
        let e = check_clearance(&b, &shapes, &poses, &[], 0.001).unwrap_err();
        match e {
            Error::Clearance {
                what, distance_m, ..
            } => assert!(what == "pad" && distance_m < 0.0),
            other => panic!("{other}"),
        }
        assert!(check_clearance(&b, &shapes, &poses, &[1], 0.0).is_err());
    }

    #[test]
    fn closed_form_segment_triangle_distance_matches_parry() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let mut pt = || {
            Point3::new(
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
            )
        };
        let id = Isometry3::identity();
        for _ in 0..2000 {
            let t = Triangle::new(pt(), pt(), pt());
            let (p, q) = (pt(), pt());
            let ours = segment_triangle_distance(&p, &q, &t);
            let theirs =
                query::distance(&id, &t, &id, &parry3d_f64::shape::Segment::new(p, q)).unwrap();
            assert!((ours - theirs).abs() < 1e-9, "{ours} vs {theirs}");
        }
    }

    #[test]
    fn open_inverted_or_inconsistent_meshes_are_refused() {
        let (v, mut f) = box_mesh([0.1, 0.1, 0.1]);
        let open: Vec<[u32; 3]> = f[1..].to_vec();
        assert!(Body::from_mesh(v.clone(), open)
            .unwrap_err()
            .to_string()
            .contains("not closed"));
        let inverted: Vec<[u32; 3]> = f.iter().map(|t| [t[0], t[2], t[1]]).collect();
        assert!(Body::from_mesh(v.clone(), inverted)
            .unwrap_err()
            .to_string()
            .contains("inwards"));
        f[0] = [f[0][0], f[0][2], f[0][1]];
        assert!(Body::from_mesh(v.clone(), f).is_err());
        assert!(Body::from_mesh(v, vec![[0, 1, 9]])
            .unwrap_err()
            .to_string()
            .contains("indexes past"));
    }

    #[test]
    fn a_triangle_soup_is_welded() {
        let (v, f) = box_mesh([0.1, 0.2, 0.3]);
        let soup_v: Vec<Point3<f64>> = f.iter().flat_map(|t| t.map(|k| v[k as usize])).collect();
        let soup_f: Vec<[u32; 3]> = (0..f.len() as u32)
            .map(|i| [3 * i, 3 * i + 1, 3 * i + 2])
            .collect();
        let b = Body::from_mesh(soup_v, soup_f).unwrap();
        assert!((b.signed_distance(0, &Point3::new(0.0, 0.0, 0.0)).unwrap() + 0.1).abs() < 1e-12);
    }

    #[test]
    fn hostile_points_meshes_and_poses_are_refused_not_panicked() {
        let b = body();
        for bad in [f64::NAN, f64::INFINITY, 1e300, 1e17, -1e4] {
            let e = b
                .signed_distance(3, &Point3::new(bad, 0.0, 0.0))
                .unwrap_err();
            assert!(matches!(e, Error::Coordinate { index: 3, .. }), "{e}");
        }
        let (v, f) = box_mesh([0.1, 0.1, 0.1]);
        let huge: Vec<Point3<f64>> = v.iter().map(|p| p * 1e160).collect();
        assert!(matches!(
            Body::from_mesh(huge, f).unwrap_err(),
            Error::Coordinate {
                what: "vertices",
                ..
            }
        ));
        let mut far = translations(&[[[0.0, 0.0, 0.5], [0.0; 3]]]);
        far[(0, 1, 0, 3)] = 1e300;
        let e = LinkPoses::new("link_poses", far.view()).unwrap_err();
        assert!(
            matches!(
                e,
                Error::NotRigid {
                    index: 0,
                    link: Some(1),
                    ..
                }
            ),
            "{e}"
        );
        let far_shape = capsule("forearm", 0, [0.0; 3], [0.0, 0.0, 2e3], 0.05);
        assert!(far_shape.validate(0, 1).is_err());
    }
}
