"""Placing a body in the demo's world: the stroke in the UR3e's workspace, facing the robot.

World frame (the simulation's): z up, metres; the UR3e's mounting plate at (0, 0.14, 0.78);
the demo's mannequin has its back at x ≈ 0.42 facing world −x. A body (its own frame: back
towards +y) is turned about z so its back faces ``heading_rad`` (π: world −x, towards the
robot) and translated so the middle of its stroke lands on ``target_m`` — by default where
the mannequin's stroke middle is, a point the arm reaches comfortably. The D435 looks at the
stroke's middle along the back's normal from ``camera_distance_m`` (optionally dropped below
that normal and looking up), upright, as in the demo — or rolled about its optical axis by
``camera_roll_rad`` (a camera mounted askew: a stroke along the spine runs diagonally across
its image).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np
from numpy.typing import NDArray

from ..camera import Intrinsics, fov_intrinsics
from ..errors import InputError
from .landmarks import StrokeLine, stroke_points
from .mesh import BodyMesh, yaw_matrix

__all__ = [
    "DEFAULT_TARGET_M",
    "Placement",
    "camera_pose",
    "d435_intrinsics",
    "place_body",
    "project",
]

F64 = NDArray[np.float64]

#: Where the stroke's middle goes by default (world, m): the mannequin's stroke middle.
DEFAULT_TARGET_M = (0.4094, -0.035, 0.9522)


def d435_intrinsics(
    width_px: int = 848, height_px: int = 480, fovy_deg: float = 58.0
) -> Intrinsics:
    """The simulated D435's intrinsics (square pixels, centred principal point)."""
    return fov_intrinsics(width_px, height_px, fovy_deg)


def camera_pose(
    look_at_m: F64,
    normal: F64,
    distance_m: float,
    drop_m: float = 0.0,
    roll_rad: float = 0.0,
) -> F64:
    """(4, 4) T_world_camera (OpenCV axes: x right, y down, z forward) of a camera at
    ``distance_m`` along ``normal`` from ``look_at_m``, ``drop_m`` lower, looking at it:
    upright, then rolled by ``roll_rad`` about its optical axis (right-handed about the
    camera's +z, so the scene turns the other way in its image; within ±π). Roll 0 is the
    upright pose exactly."""
    if not (math.isfinite(distance_m) and 0.1 <= distance_m <= 3.0):
        raise InputError(f"camera distance must be in [0.1, 3] m, got {distance_m!r}")
    if not (math.isfinite(roll_rad) and abs(roll_rad) <= math.pi):
        raise InputError(f"camera roll must be within ±π rad, got {roll_rad!r}")
    p = np.asarray(look_at_m, dtype=np.float64)
    n = np.asarray(normal, dtype=np.float64)
    n = n / np.linalg.norm(n)
    eye = p + distance_m * n - np.array([0.0, 0.0, drop_m])
    f = (p - eye) / np.linalg.norm(p - eye)
    r = np.cross(f, [0.0, 0.0, 1.0])
    if np.linalg.norm(r) < 1e-6:
        raise InputError("the camera would look straight up or down: no upright pose")
    r /= np.linalg.norm(r)
    T = np.eye(4)
    T[:3, :3] = np.stack([r, np.cross(f, r), f], axis=1)
    if roll_rad != 0.0:
        c, s = math.cos(roll_rad), math.sin(roll_rad)
        T[:3, :3] = T[:3, :3] @ np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    T[:3, 3] = eye
    return T


def project(T_world_camera: F64, intrinsics: Intrinsics, points_world_m: F64) -> F64:
    """(N, 2) pixel coordinates (u, v) of world points (OpenCV pinhole)."""
    T = np.linalg.inv(T_world_camera)
    pc = np.atleast_2d(points_world_m) @ T[:3, :3].T + T[:3, 3]
    k = intrinsics
    return np.stack([k.fx * pc[:, 0] / pc[:, 2] + k.ppx, k.fy * pc[:, 1] / pc[:, 2] + k.ppy], 1)


@dataclass(frozen=True, eq=False)
class Placement:
    """A body placed in the world, its stroke and the camera that sees it."""

    body: BodyMesh
    """The body in its own frame (back towards +y)."""
    stroke: StrokeLine
    """The stroke in the body's frame."""
    T_world_body: F64
    """(4, 4) maps body-frame points into the world."""
    T_world_camera: F64
    """(4, 4) the D435's optical frame (OpenCV axes) in the world."""
    intrinsics: Intrinsics
    start_m: F64
    """(3,) stroke start, world (m)."""
    end_m: F64
    """(3,) stroke end, world (m)."""
    markers_m: F64
    """(n, 3) markers, world (m), start first."""
    normals: F64
    """(n, 3) the body's smooth outward normals at the markers, world."""
    start_px: tuple[float, float]
    end_px: tuple[float, float]
    markers_px: F64
    """(n, 2) pixels of the markers."""

    def body_world(self) -> BodyMesh:
        """The body's mesh in the world frame (built once: its closest-point search too)."""
        return self._body_world

    @cached_property
    def _body_world(self) -> BodyMesh:
        return self.body.transformed(self.T_world_body)


def _middle(rows: F64) -> F64:
    """The middle row (odd count) or the mean of the two middle rows."""
    n = len(rows)
    return np.asarray(rows[(n - 1) // 2 : n // 2 + 1].mean(axis=0), dtype=np.float64)


def place_body(
    body: BodyMesh,
    *,
    offset_m: float = 0.0,
    length_m: float = 0.2,
    direction: str = "along",
    target_m: tuple[float, float, float] | F64 = DEFAULT_TARGET_M,
    heading_rad: float = math.pi,
    shift_m: tuple[float, float, float] | F64 = (0.0, 0.0, 0.0),
    camera_distance_m: float = 0.52,
    camera_drop_m: float = 0.0,
    camera_roll_rad: float = 0.0,
    intrinsics: Intrinsics | None = None,
    stroke: StrokeLine | None = None,
) -> Placement:
    """Places ``body`` (see the module doc); ``shift_m`` moves it further from the default
    place (world, m); ``camera_roll_rad`` rolls the camera about its optical axis
    (:func:`camera_pose`). The stroke comes from :func:`stroke_points` unless given."""
    line = stroke or stroke_points(body, offset_m, length_m, direction)
    k = intrinsics or d435_intrinsics()
    # body +y (its back's normal) → the heading in the world's horizontal plane
    T = yaw_matrix(heading_rad - math.pi / 2)
    mid_w = T[:3, :3] @ _middle(line.markers_m)
    T[:3, 3] = np.asarray(target_m, float) + np.asarray(shift_m, float) - mid_w
    R, t = T[:3, :3], T[:3, 3]
    markers = line.markers_m @ R.T + t
    normals = line.normals @ R.T
    T_wc = camera_pose(
        _middle(markers), _middle(normals), camera_distance_m, camera_drop_m, camera_roll_rad
    )
    px = project(T_wc, k, markers)
    inside = (
        (px[:, 0] >= 0) & (px[:, 0] <= k.width - 1) & (px[:, 1] >= 0) & (px[:, 1] <= k.height - 1)
    )
    if not inside.all():
        raise InputError(
            f"the stroke does not fit the camera's view at {camera_distance_m:.2f} m "
            "(move the camera back or shorten the stroke)"
        )
    return Placement(
        body=body,
        stroke=line,
        T_world_body=T,
        T_world_camera=T_wc,
        intrinsics=k,
        start_m=markers[0],
        end_m=markers[-1],
        markers_m=markers,
        normals=normals,
        start_px=(float(px[0, 0]), float(px[0, 1])),
        end_px=(float(px[-1, 0]), float(px[-1, 1])),
        markers_px=px,
    )
