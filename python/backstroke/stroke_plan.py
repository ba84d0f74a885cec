"""``StrokePlan``: a planned stroke — waypoints, normals, tool poses and the fit behind them —
as ``plan_stroke`` returns it and ``backstroke plan`` writes it."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

__all__ = ["StrokePlan"]


@dataclass(frozen=True)
class StrokePlan:
    """A planned stroke. Attribute names match the keys of ``backstroke plan``'s JSON.

    The stroke axis ``s`` is the image direction start → end in the camera's x–y plane
    (``s = y`` for the paper's image-vertical strokes); the fit is ``z(s)`` in the camera frame.
    Arrays are read-only.
    """

    method: str
    """``"surface"`` (the default), ``"cubic"`` (the paper's) or ``"linear"`` (baseline)."""
    frame: str
    """Frame of ``positions``/``poses``/``normals``: ``"camera"`` or ``"robot"``."""
    coefficients: tuple[float, float, float, float]
    """[a, b, c, d] of the camera-frame fit z = a·s³ + b·s² + c·s + d (metres); for
    ``surface``, the least-squares cubic through its waypoints (a summary for plots)."""
    fit_rms_m: float
    """RMS residual of the fit's inliers (m)."""
    n_points: int
    """Valid depth samples on the segment (holes dropped); for ``surface``, the band's pixels
    with valid depth, each counted once."""
    n_inliers: int
    """Samples the robust fit kept."""
    max_gap_m: float
    """Longest stretch along the stroke without an inlier (m)."""
    start_px: tuple[float, float]
    """Start pixel (u, v)."""
    end_px: tuple[float, float]
    """End pixel (u, v)."""
    s_m: NDArray[np.float64]
    """(N,) stroke coordinate of each waypoint (m)."""
    waypoints_camera: NDArray[np.float64]
    """(N, 3) surface waypoints, camera frame (m)."""
    tilt_rad: NDArray[np.float64]
    """(N,) tilt per waypoint, paper eq. 1: atan(Δz/Δs) (rad); the first from the fit's slope."""
    roll_rad: NDArray[np.float64]
    """(N,) lateral tilt (rad): the outward normal's rotation about the path tangent,
    atan2(n·b, −n·z) with b = unit(t × z), camera frame (0 for cubic/linear with
    ``lateral="constant"``: their normals never leave the stroke plane)."""
    normals_camera: NDArray[np.float64]
    """(N, 3) outward unit surface normals, camera frame."""
    positions: NDArray[np.float64]
    """(N, 3) tool positions in ``frame`` (m): waypoints pressed ``press_depth_m`` inwards."""
    poses: NDArray[np.float64]
    """(N, 4, 4) tool poses in ``frame``: z inwards along the normal, y along the stroke."""
    normals: NDArray[np.float64]
    """(N, 3) outward unit normals in ``frame``."""
    press_depth_m: float
    """Press depth along the inward normal (m)."""
    step_m: float
    """Waypoint spacing along ``s`` (m)."""
    profile_sz_m: NDArray[np.float64]
    """(M, 2) the profile samples (s, z) the fit saw (m)."""
    inlier_mask: NDArray[np.bool_]
    """(M,) which profile samples the robust fit kept."""
    T_frame_camera: NDArray[np.float64]
    """(4, 4) transform from the camera frame into ``frame`` (identity for ``"camera"``)."""
    via_px: tuple[tuple[float, float], ...] = ()
    """Pixels (u, v) the path passes between start and end (``surface`` only)."""
    arc_m: NDArray[np.float64] | None = None
    """(N,) arc length along the path on the back at each waypoint (m; ``surface`` only)."""
    pad_radius_m: float = 0.0
    """Radius over which the tool's normal was averaged (m; ``surface`` only)."""

    def __len__(self) -> int:
        return int(self.s_m.shape[0])

    def fitted_z(self, s_m: NDArray[np.float64] | float) -> NDArray[np.float64]:
        """The fitted depth z(s) (m), camera frame."""
        return np.asarray(np.polyval(self.coefficients, s_m), dtype=np.float64)

    def to_json(self) -> dict[str, Any]:
        """The stable JSON of ``backstroke plan`` (``coefficients`` only for ``cubic``)."""
        out: dict[str, Any] = {"method": self.method, "frame": self.frame}
        if self.method == "cubic":
            out["coefficients"] = list(self.coefficients)
        out.update(
            fit_rms_m=self.fit_rms_m,
            n_points=self.n_points,
            n_inliers=self.n_inliers,
            step_m=self.step_m,
            press_depth_m=self.press_depth_m,
            start_px=list(self.start_px),
            end_px=list(self.end_px),
            waypoints_camera=self.waypoints_camera.tolist(),
            tilt_rad=self.tilt_rad.tolist(),
            roll_rad=self.roll_rad.tolist(),
            positions=self.positions.tolist(),
            normals=self.normals.tolist(),
            poses=self.poses.tolist(),
        )
        if self.method == "surface":
            out["via_px"] = [list(p) for p in self.via_px]
            out["pad_radius_m"] = self.pad_radius_m
        return out
