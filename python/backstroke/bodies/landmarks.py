"""Landmarks of the back, found on the mesh: the midline, the upper back (C7 level), strokes.

Everything works on the back as seen from behind: the orthographic height map ``y(x, z)`` of
the outermost surface towards +y (:func:`backstroke.bodies.raster.height_map`, 2 mm cells).

- **Midline** (the spine line): in each row the torso's silhouette is the run of covered cells
  that contains the body's median x; the midline is that run's centre, smoothed along z — the
  symmetry plane of the trunk row by row (a turned or leaning trunk keeps it).
- **C7 level**: going down from the top of the head, the silhouette stays narrow over the head
  and neck (under half the trunk's widest row) and widens abruptly at the shoulders; the first
  wide row is the base of the neck, where C7 sits.
- **Strokes**: :func:`stroke_points` follows the skin from a start ``start_below_c7_m`` under C7
  down the back (``along``, at ``offset_m`` lateral from the midline) or across it
  (``across``, centred ``offset_m`` from the midline at the height of the along stroke's
  middle), with equal arc-length spacing of the markers, snapped onto the mesh.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from numpy.typing import NDArray

from ..errors import InputError
from .mesh import BodyMesh
from .raster import height_map

__all__ = ["BackLandmarks", "StrokeLine", "back_landmarks", "stroke_points"]

F64 = NDArray[np.float64]
I64 = NDArray[np.int64]

#: Cell size of the back's height map for landmarks (m).
CELL_M = 0.002


@dataclass(frozen=True)
class BackLandmarks:
    """The back of a body in its own frame (m, z up, back towards +y)."""

    us_m: F64
    """(nx,) x of the height map's columns."""
    zs_m: F64
    """(nz,) z of its rows."""
    back_y_m: F64
    """(nz, nx) y of the outermost surface towards +y (NaN: nothing there)."""
    face: I64
    """(nz, nx) triangle seen in each cell (−1: none)."""
    midline_x_m: F64
    """(nz,) x of the midline in each row (NaN where the trunk is not seen)."""
    c7_z_m: float
    """Height of the base of the neck (the C7 level)."""
    trunk_width_m: float
    """Width of the trunk's widest row below C7 (m)."""

    def midline_at(self, z_m: F64) -> F64:
        """x of the midline at heights ``z_m`` (interpolated)."""
        ok = np.isfinite(self.midline_x_m)
        return np.asarray(np.interp(z_m, self.zs_m[ok], self.midline_x_m[ok]), dtype=np.float64)

    def back_y_at(self, x_m: F64, z_m: F64) -> F64:
        """Bilinear y of the back surface at (x, z) points (NaN outside it)."""
        x, z = np.asarray(x_m, float), np.asarray(z_m, float)
        fx = (x - self.us_m[0]) / (self.us_m[1] - self.us_m[0])
        fz = (z - self.zs_m[0]) / (self.zs_m[1] - self.zs_m[0])
        j = np.clip(np.floor(fx).astype(int), 0, len(self.us_m) - 2)
        i = np.clip(np.floor(fz).astype(int), 0, len(self.zs_m) - 2)
        a, b = fx - j, fz - i
        Y = self.back_y_m
        y = (
            (1 - a) * (1 - b) * Y[i, j]
            + a * (1 - b) * Y[i, j + 1]
            + (1 - a) * b * Y[i + 1, j]
            + a * b * Y[i + 1, j + 1]
        )
        inside = (fx >= 0) & (fx <= len(self.us_m) - 1) & (fz >= 0) & (fz <= len(self.zs_m) - 1)
        return np.asarray(np.where(inside, y, np.nan), dtype=np.float64)

    def region_faces(self, below_c7_m: float = 0.45, half_width_m: float = 0.15) -> I64:
        """Triangles of the back region: seen from behind within ``half_width_m`` of the
        midline, from C7 down ``below_c7_m``."""
        rows = (self.zs_m <= self.c7_z_m) & (self.zs_m >= self.c7_z_m - below_c7_m)
        mid = np.where(np.isfinite(self.midline_x_m), self.midline_x_m, np.inf)
        near = np.abs(self.us_m[None, :] - mid[:, None]) <= half_width_m
        f = self.face[rows[:, None] & near]
        return np.unique(f[f >= 0])


def _runs_width(covered: NDArray[np.bool_], j: int) -> tuple[int, int]:
    """Columns [l, r] of the run of True in ``covered`` containing column ``j``."""
    if not covered[j]:
        return (-1, -1)
    left = np.flatnonzero(~covered[:j])
    right = np.flatnonzero(~covered[j:])
    lo = int(left[-1]) + 1 if len(left) else 0
    hi = j + int(right[0]) - 1 if len(right) else len(covered) - 1
    return lo, hi


def back_landmarks(body: BodyMesh, cell_m: float = CELL_M) -> BackLandmarks:
    """The height map, midline and C7 level of ``body`` (see the module doc). Raises
    :class:`InputError` when no trunk is found."""
    return _landmarks_cached(body, cell_m)


# a few bodies only: the cache holds each body (a smooth ANNY body with its search trees is
# ~100 MB), and a body's checks, stroke and placement ask for it in a row
@lru_cache(maxsize=4)
def _landmarks_cached(body: BodyMesh, cell_m: float) -> BackLandmarks:
    v = body.vertices_m
    lo, hi = body.bounds_m
    us = np.arange(lo[0], hi[0] + cell_m, cell_m)
    zs = np.arange(lo[2], hi[2] + cell_m, cell_m)
    Y, F = height_map(v[:, [0, 2, 1]], body.faces, us, zs)
    covered = np.isfinite(Y)
    x0 = float(np.median(v[:, 0]))
    j0 = int(np.clip(np.searchsorted(us, x0), 0, len(us) - 1))
    mid = np.full(len(zs), np.nan)
    width = np.zeros(len(zs))
    for i in range(len(zs)):
        a, b = _runs_width(covered[i], j0)
        if a >= 0:
            mid[i] = 0.5 * (us[a] + us[b])
            width[i] = us[b] - us[a]
    if not np.any(width > 0):
        raise InputError(f"body {body.name!r}: no trunk seen from behind at its median x")
    w_max = float(width.max())
    top = int(np.flatnonzero(width > 0)[-1])
    i = top
    while i >= 0 and width[i] < 0.5 * w_max:
        i -= 1
    if i < 0 or i == top:
        raise InputError(
            f"body {body.name!r}: no neck and shoulders found seen from behind (is the back "
            "facing +y, z up?)"
        )
    c7 = float(zs[i])
    # smooth the midline over ±2 cm where the trunk is seen
    k = max(1, int(round(0.02 / cell_m)))
    ok = np.isfinite(mid)
    filled = np.where(ok, mid, 0.0)
    num = np.convolve(filled, np.ones(2 * k + 1), mode="same")
    den = np.convolve(ok.astype(float), np.ones(2 * k + 1), mode="same")
    smooth = np.where(ok & (den > 0), num / np.maximum(den, 1), np.nan)
    below = zs < c7
    trunk = float(width[below].max()) if below.any() else w_max
    return BackLandmarks(us, zs, Y, F, smooth, c7, trunk)


@dataclass(frozen=True)
class StrokeLine:
    """A stroke on the skin (the body's frame, m): start, end, markers, the dense path."""

    start_m: F64
    """(3,) first point of the stroke."""
    end_m: F64
    """(3,) last point."""
    markers_m: F64
    """(n, 3) markers at equal arc-length spacing, start first, end last."""
    normals: F64
    """(n, 3) the mesh's smooth outward normals at the markers."""
    path_m: F64
    """(K, 3) the path on the skin at about 2 mm spacing."""
    direction: str
    """``along`` (down the back) or ``across``."""
    offset_m: float
    length_m: float
    """Arc length on the skin (m)."""


def stroke_points(
    body: BodyMesh,
    offset_m: float = 0.0,
    length_m: float = 0.2,
    direction: str = "along",
    *,
    start_below_c7_m: float = 0.05,
    n_markers: int = 5,
) -> StrokeLine:
    """A stroke line on ``body``'s back (see the module doc); raises :class:`InputError` when
    it leaves the back (too long, too far from the midline)."""
    if direction not in ("along", "across"):
        raise InputError(f"stroke direction must be 'along' or 'across', got {direction!r}")
    if not (0.02 <= length_m <= 0.5):
        raise InputError(f"stroke length must be in [20, 500] mm, got {length_m * 1000:.0f} mm")
    if not abs(offset_m) <= 0.15:
        raise InputError(f"stroke offset must be within ±150 mm, got {offset_m * 1000:.0f} mm")
    if n_markers < 2:
        raise InputError(f"a stroke needs at least 2 markers, got {n_markers}")
    lm = back_landmarks(body)
    step = 0.001
    z_start = lm.c7_z_m - start_below_c7_m
    if direction == "along":
        # walk down in z, x on the (offset) midline; up to 2.5× the length in z to be safe
        z = z_start - np.arange(0.0, 2.5 * length_m, step)
        x = lm.midline_at(z) + offset_m
    else:
        zc = _along_middle_z(lm, z_start, length_m, offset_m=0.0)
        xc = float(lm.midline_at(np.array(zc))) + offset_m
        half = np.arange(0.0, 1.5 * length_m, step)
        x = np.r_[xc - half[::-1], xc + half[1:]]
        z = np.full_like(x, zc)
    y = lm.back_y_at(x, z)
    pts = np.stack([x, y, z], axis=1)
    gone = ~np.isfinite(y)
    if direction == "along":
        if gone.any():
            pts = pts[: int(np.argmax(gone))]
        s = _arc(pts)
        if len(pts) < 2 or s[-1] < length_m:
            raise InputError(
                f"body {body.name!r}: a {length_m * 1000:.0f} mm stroke at "
                f"{offset_m * 1000:+.0f} mm from the midline leaves the back"
            )
        s0 = 0.0
    else:
        # The skin's unbroken run through the middle of the line: the stroke must lie in it
        # (an end interpolated towards a point past the back's edge would be no point at all).
        mid_i = len(pts) // 2
        left = np.flatnonzero(gone[:mid_i])
        right = np.flatnonzero(gone[mid_i:])
        lo = int(left[-1]) + 1 if left.size else 0
        hi = mid_i + int(right[0]) if right.size else len(pts)
        pts = pts[lo:hi]
        s = _arc(pts) if len(pts) else np.zeros(0)
        s0 = s[mid_i - lo] - length_m / 2 if hi > mid_i else -1.0
        if s0 < 0 or s0 + length_m > s[-1]:
            raise InputError(
                f"body {body.name!r}: a {length_m * 1000:.0f} mm stroke across the back "
                "leaves the back"
            )
    targets = s0 + np.linspace(0.0, length_m, n_markers)
    dense_s = np.arange(s0, s0 + length_m + 1e-9, 0.002)
    markers = np.stack([np.interp(targets, s, pts[:, k]) for k in range(3)], axis=1)
    dense = np.stack([np.interp(dense_s, s, pts[:, k]) for k in range(3)], axis=1)
    on = body.closest(markers)
    path = body.closest(dense).point_m
    return StrokeLine(
        start_m=on.point_m[0].copy(),
        end_m=on.point_m[-1].copy(),
        markers_m=on.point_m,
        normals=on.normal,
        path_m=path,
        direction=direction,
        offset_m=float(offset_m),
        length_m=float(length_m),
    )


def _arc(pts: F64) -> F64:
    return np.asarray(np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))])


def _along_middle_z(lm: BackLandmarks, z_start: float, length_m: float, offset_m: float) -> float:
    z = z_start - np.arange(0.0, 2.5 * length_m, 0.001)
    x = lm.midline_at(z) + offset_m
    y = lm.back_y_at(x, z)
    ok = np.isfinite(y)
    pts = np.stack([x, y, z], axis=1)[ok] if ok.all() else np.stack([x, y, z], 1)[: np.argmin(ok)]
    s = _arc(pts)
    return float(np.interp(min(length_m / 2, s[-1]), s, pts[:, 2]))
