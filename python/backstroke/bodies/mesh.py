"""A person's body as a triangle mesh: vertices in metres, smooth vertex normals, exact
closest-point queries.

Convention (the one body-models' ANNY uses): metres, z up, the person facing −y, so the back
faces +y. :func:`check_body` refuses what would make a stroke on the back meaningless.

:meth:`BodyMesh.closest` is exact (the nearest point on the triangles, not on the vertices) and
vectorised: a k-d tree over the triangles' centroids bounds the candidates (a triangle whose
centroid lies farther than ``d_vertex + r_max`` cannot hold the nearest point, where
``d_vertex`` is the distance to the nearest vertex — an upper bound of the answer — and
``r_max`` the largest centroid-to-corner distance), then one NumPy pass computes every
point–triangle distance (Ericson's regions). Normals there are the vertex normals
interpolated with the barycentric coordinates: the smooth normal every θ_error against a
mesh uses, not a facet's.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.spatial import cKDTree

from ..errors import InputError

__all__ = ["BodyMesh", "ClosestPoints", "vertex_normals", "yaw_matrix"]

F64 = NDArray[np.float64]
I64 = NDArray[np.int64]

#: Triangles with a smaller area (m²) have no normal (the clearance check refuses them too).
MIN_TRIANGLE_AREA_M2 = 1e-14


def yaw_matrix(yaw_rad: float) -> F64:
    """(4, 4) rotation about world z by ``yaw_rad``."""
    c, s = math.cos(yaw_rad), math.sin(yaw_rad)
    T = np.eye(4)
    T[:2, :2] = [[c, -s], [s, c]]
    return T


def vertex_normals(vertices_m: F64, faces: I64) -> F64:
    """(V, 3) unit vertex normals, each the angle-weighted mean of its faces' normals (faces
    wound counter-clockwise seen from outside give outward normals). A vertex on no face
    gets (0, 0, 0)."""
    tri = vertices_m[faces]  # (F, 3, 3)
    fn = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    fn /= np.maximum(np.linalg.norm(fn, axis=1, keepdims=True), 1e-300)
    out = np.zeros_like(vertices_m)
    for k in range(3):
        a = tri[:, (k + 1) % 3] - tri[:, k]
        b = tri[:, (k + 2) % 3] - tri[:, k]
        cos = np.sum(a * b, axis=1) / np.maximum(
            np.linalg.norm(a, axis=1) * np.linalg.norm(b, axis=1), 1e-300
        )
        angle = np.arccos(np.clip(cos, -1.0, 1.0))
        np.add.at(out, faces[:, k], fn * angle[:, None])
    n = np.linalg.norm(out, axis=1, keepdims=True)
    return np.asarray(np.where(n > 0, out / np.maximum(n, 1e-300), 0.0), dtype=np.float64)


@dataclass(frozen=True)
class ClosestPoints:
    """Nearest points on a mesh for a batch of query points."""

    point_m: F64
    """(N, 3) nearest surface points (m, the mesh's frame)."""
    normal: F64
    """(N, 3) unit normals there: vertex normals interpolated barycentrically (outward)."""
    face: I64
    """(N,) index of the triangle holding each nearest point."""
    barycentric: F64
    """(N, 3) barycentric coordinates of the nearest point in its triangle."""
    distance_m: F64
    """(N,) signed distance query − surface along the normal's side: > 0 outside (m)."""


@dataclass(frozen=True, eq=False)
class BodyMesh:
    """A body as a triangle mesh (metres, z up, facing −y: the back faces +y).

    The constructor validates shapes and numbers only; :func:`backstroke.bodies.check_body`
    checks that it is a usable body.
    """

    vertices_m: F64
    """(V, 3) float64 vertex positions (m)."""
    faces: I64
    """(F, 3) int64 triangles, counter-clockwise seen from outside."""
    name: str = "body"
    """Name used in messages and reports."""
    phenotype: dict[str, float | str] | None = None
    """ANNY phenotype (gender, age, muscle, weight, height, proportions, posture) if known."""
    subdivisions: int = 0
    """Loop subdivisions this mesh has had since it was read or built (0: as given;
    :func:`backstroke.bodies.smooth.smooth_body`)."""
    vertex_normals: F64 = field(init=False, repr=False)
    """(V, 3) unit outward vertex normals (angle-weighted)."""
    _normals: F64 | None = field(default=None, repr=False, kw_only=True)
    """Internal: the vertex normals when already known (a rigid transform rotates them)."""

    def __post_init__(self) -> None:
        try:
            v = np.array(self.vertices_m, dtype=np.float64)
        except (TypeError, ValueError):
            raise InputError(f"body {self.name!r}: vertices must be numbers (V, 3) in m") from None
        f = np.asarray(self.faces)
        if v.ndim != 2 or v.shape[1] != 3 or len(v) < 4:
            raise InputError(f"body {self.name!r}: vertices must be (V >= 4, 3), got {v.shape}")
        if f.ndim != 2 or f.shape[1] != 3 or len(f) < 4 or not np.issubdtype(f.dtype, np.integer):
            raise InputError(
                f"body {self.name!r}: faces must be an integer (F >= 4, 3) array of triangles, "
                f"got {f.dtype} {f.shape}"
            )
        if not np.all(np.isfinite(v)):
            raise InputError(
                f"body {self.name!r}: {int((~np.isfinite(v)).sum())} vertex "
                "coordinates are not finite"
            )
        f = f.astype(np.int64)
        if f.min() < 0 or f.max() >= len(v):
            raise InputError(f"body {self.name!r}: a face indexes past the {len(v)} vertices")
        v.flags.writeable = False
        f.flags.writeable = False
        object.__setattr__(self, "vertices_m", v)
        object.__setattr__(self, "faces", f)
        if self._normals is not None and np.shape(self._normals) == v.shape:
            vn = np.array(self._normals, dtype=np.float64)
        else:
            vn = vertex_normals(v, f)
        vn.flags.writeable = False
        object.__setattr__(self, "_normals", None)
        object.__setattr__(self, "vertex_normals", vn)
        if self.phenotype is not None:
            object.__setattr__(self, "phenotype", dict(self.phenotype))
        if isinstance(self.subdivisions, bool) or not isinstance(self.subdivisions, int):
            raise InputError(f"body {self.name!r}: subdivisions must be an int")
        if self.subdivisions < 0:
            raise InputError(f"body {self.name!r}: subdivisions must be >= 0")

    # --- geometry ---------------------------------------------------------------------------

    @cached_property
    def face_areas_m2(self) -> F64:
        """(F,) triangle areas (m²)."""
        t = self.vertices_m[self.faces]
        return np.asarray(
            0.5 * np.linalg.norm(np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]), axis=1)
        )

    @cached_property
    def face_normals(self) -> F64:
        """(F, 3) unit facet normals (zero for a triangle without area)."""
        t = self.vertices_m[self.faces]
        n = np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0])
        norm = np.linalg.norm(n, axis=1, keepdims=True)
        return np.asarray(np.where(norm > 0, n / np.maximum(norm, 1e-300), 0.0))

    @property
    def bounds_m(self) -> F64:
        """(2, 3) lower and upper corners of the bounding box (m)."""
        return np.stack([self.vertices_m.min(axis=0), self.vertices_m.max(axis=0)])

    @cached_property
    def is_closed(self) -> bool:
        """Every directed edge appears once and its reverse once: closed, manifold and
        consistently wound (what the clearance check's :class:`backstroke.scene.Body` needs)."""
        return bool(edge_defects(self.faces).size == 0)

    @cached_property
    def volume_m3(self) -> float:
        """Signed enclosed volume (m³; meaningful when closed, > 0 when wound outwards)."""
        t = self.vertices_m[self.faces]
        return float(np.sum(np.einsum("ij,ij->i", t[:, 0], np.cross(t[:, 1], t[:, 2]))) / 6.0)

    # --- transforms -------------------------------------------------------------------------

    def transformed(self, T: F64, name: str | None = None) -> BodyMesh:
        """The mesh moved by the rigid (4, 4) transform ``T`` (new frame ← this frame)."""
        M = np.asarray(T, dtype=np.float64)
        if M.shape != (4, 4) or not np.all(np.isfinite(M)):
            raise InputError(f"a body transform must be a finite 4x4 matrix, got {M.shape}")
        R = M[:3, :3]
        if not (np.allclose(R.T @ R, np.eye(3), atol=1e-9) and np.linalg.det(R) > 0):
            raise InputError("a body transform must be rigid (a rotation and a translation)")
        v = self.vertices_m @ R.T + M[:3, 3]
        return BodyMesh(
            v,
            self.faces,
            name or self.name,
            self.phenotype,
            self.subdivisions,
            _normals=self.vertex_normals @ R.T,
        )

    def yawed(self, yaw_rad: float) -> BodyMesh:
        """The mesh turned by ``yaw_rad`` about the world z axis through the origin."""
        return self.transformed(yaw_matrix(yaw_rad))

    # --- closest points ---------------------------------------------------------------------

    @cached_property
    def _search(self) -> tuple[cKDTree, list[tuple[cKDTree, float, I64]], F64]:
        """Vertex tree, and the triangles binned by size: (centroid tree, largest
        centroid-to-corner distance, triangle ids) per bin, so a few big triangles do not
        widen every point's search."""
        tri = self.vertices_m[self.faces]
        centroid = tri.mean(axis=1)
        radius = np.linalg.norm(tri - centroid[:, None, :], axis=2).max(axis=1)
        bins = []
        edges = [0.0, 0.005, 0.01, 0.02, 0.04, 0.08, 0.16, np.inf]
        for lo, hi in zip(edges[:-1], edges[1:], strict=True):
            ids = np.flatnonzero((radius >= lo) & (radius < hi))
            if len(ids):
                bins.append((cKDTree(centroid[ids]), float(radius[ids].max()), ids))
        return cKDTree(self.vertices_m), bins, tri

    def closest(self, points_m: F64, chunk: int = 4096) -> ClosestPoints:
        """The exact nearest point on the mesh for each (N, 3) query point (m), with the
        smooth normal there (see the module doc)."""
        p = np.asarray(points_m, dtype=np.float64)
        if p.ndim == 1:
            p = p[None, :]
        if p.ndim != 2 or p.shape[1] != 3 or not np.all(np.isfinite(p)):
            raise InputError(f"query points must be finite (N, 3) metres, got shape {p.shape}")
        n = len(p)
        out_p = np.empty((n, 3))
        out_b = np.empty((n, 3))
        out_f = np.empty(n, dtype=np.int64)
        for s in range(0, n, chunk):
            e = min(n, s + chunk)
            out_p[s:e], out_b[s:e], out_f[s:e] = self._closest_chunk(p[s:e])
        vn = self.vertex_normals[self.faces[out_f]]  # (N, 3, 3)
        normal = np.einsum("nk,nkj->nj", out_b, vn)
        normal /= np.maximum(np.linalg.norm(normal, axis=1, keepdims=True), 1e-300)
        d = np.linalg.norm(p - out_p, axis=1)
        side = np.sum((p - out_p) * normal, axis=1)
        return ClosestPoints(out_p, normal, out_f, out_b, np.where(side < 0, -d, d))

    def _closest_chunk(self, p: F64) -> tuple[F64, F64, I64]:
        vtree, bins, tri = self._search
        d_vertex, _ = vtree.query(p)
        owners, faces = [], []
        for tree, r_max, ids in bins:
            lists = tree.query_ball_point(p, d_vertex + r_max + 1e-12)
            counts = np.array([len(x) for x in lists], dtype=np.int64)
            if counts.sum() == 0:
                continue
            owners.append(np.repeat(np.arange(len(p)), counts))
            faces.append(ids[np.concatenate([np.asarray(x, dtype=np.int64) for x in lists])])
        owner = np.concatenate(owners)
        face = np.concatenate(faces)
        q, bary = closest_on_triangles(p[owner], tri[face])
        d2 = np.sum((p[owner] - q) ** 2, axis=1)
        order = np.lexsort((d2, owner))  # by point, nearest first
        owner_sorted = owner[order]
        first = order[np.r_[True, owner_sorted[1:] != owner_sorted[:-1]]]
        return q[first], bary[first], face[first]


def closest_on_triangles(p: F64, tri: F64) -> tuple[F64, F64]:
    """Nearest point on each triangle ``tri[i]`` (N, 3, 3) to ``p[i]`` (N, 3), and its
    barycentric coordinates (N, 3) — Ericson's Voronoi-region test, vectorised."""
    a, b, c = tri[:, 0], tri[:, 1], tri[:, 2]
    ab, ac, ap = b - a, c - a, p - a
    d1 = np.einsum("ij,ij->i", ab, ap)
    d2 = np.einsum("ij,ij->i", ac, ap)
    bp = p - b
    d3 = np.einsum("ij,ij->i", ab, bp)
    d4 = np.einsum("ij,ij->i", ac, bp)
    cp = p - c
    d5 = np.einsum("ij,ij->i", ab, cp)
    d6 = np.einsum("ij,ij->i", ac, cp)
    va = d3 * d6 - d5 * d4
    vb = d5 * d2 - d1 * d6
    vc = d1 * d4 - d3 * d2
    with np.errstate(divide="ignore", invalid="ignore"):
        denom = va + vb + vc
        v_in = vb / denom
        w_in = vc / denom
        t_ab = d1 / (d1 - d3)
        t_ac = d2 / (d2 - d6)
        t_bc = (d4 - d3) / ((d4 - d3) + (d5 - d6))
    n = len(p)
    bary = np.empty((n, 3))
    bary[:, 0] = 1 - v_in - w_in
    bary[:, 1] = v_in
    bary[:, 2] = w_in
    # regions, assigned in reverse priority so the first matching one wins
    regions: list[tuple[NDArray[np.bool_], tuple[Any, Any, Any]]] = [
        ((va <= 0) & (d4 - d3 >= 0) & (d5 - d6 >= 0), (0.0, 1 - t_bc, t_bc)),
        ((vb <= 0) & (d2 >= 0) & (d6 <= 0), (1 - t_ac, 0.0, t_ac)),
        ((d6 >= 0) & (d5 <= d6), (0.0, 0.0, 1.0)),
        ((vc <= 0) & (d1 >= 0) & (d3 <= 0), (1 - t_ab, t_ab, 0.0)),
        ((d3 >= 0) & (d4 <= d3), (0.0, 1.0, 0.0)),
        ((d1 <= 0) & (d2 <= 0), (1.0, 0.0, 0.0)),
    ]
    for mask, (wa, wb, wc) in regions:
        if not mask.any():
            continue
        for k, w in enumerate((wa, wb, wc)):
            bary[mask, k] = w[mask] if isinstance(w, np.ndarray) else w
    bad = ~np.all(np.isfinite(bary), axis=1)  # a triangle without area: its first corner
    bary[bad] = (1.0, 0.0, 0.0)
    q = bary[:, 0:1] * a + bary[:, 1:2] * b + bary[:, 2:3] * c
    return q, bary


def edge_defects(faces: I64) -> I64:
    """(K, 2) directed edges that break closedness: an edge without its reverse (open), or a
    directed edge used twice (inconsistent winding or more than two faces on an edge)."""
    e = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    n = int(faces.max()) + 1 if len(faces) else 1
    key = e[:, 0] * n + e[:, 1]
    rkey = e[:, 1] * n + e[:, 0]
    uniq, counts = np.unique(key, return_counts=True)
    dup = uniq[counts > 1]
    has_reverse = np.isin(rkey, uniq)
    bad = np.isin(key, dup) | ~has_reverse
    return np.asarray(e[bad], dtype=np.int64)
