"""A body mesh as the person in the simulated experiment: placement, scene layout, reach.

:func:`body_scene_config` places a :class:`~backstroke.bodies.BodyMesh` so its stroke lies in
the UR3e's workspace facing the robot (:func:`backstroke.bodies.place_body`), builds its
:class:`~backstroke.sim.mesh_back.MeshBack` (height field at ≤ 2 mm cells for contact, the
mesh for normals and clearance), and lays the scene out around it: the five markers on the
stroke, the D435 along the back's normal at the stroke's middle. :func:`check_reach` refuses
a stroke the arm cannot follow before anything moves.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
from numpy.typing import NDArray

from ..bodies.landmarks import stroke_points
from ..bodies.mesh import BodyMesh
from ..bodies.placement import Placement, place_body
from ..errors import InputError, KinematicsError
from ..robot import UR3e
from .back import NormalDisplacement
from .mesh_back import MeshBack
from .scene import SceneConfig

__all__ = ["HFIELD_SPACING_M", "body_scene_config", "check_reach", "stroke_poses_world"]

F64 = NDArray[np.float64]

#: Height-field cell of a body's back (m): ≤ 2 mm, as the issue asks.
HFIELD_SPACING_M = 0.002
#: The mannequin's forward lean: the camera's elevation along the back's normal (rad).
MANNEQUIN_LEAN_RAD = math.radians(10.0)


def body_scene_config(
    body: BodyMesh,
    *,
    offset_m: float = 0.0,
    length_m: float = 0.2,
    direction: str = "along",
    shift_m: tuple[float, float, float] = (0.0, 0.0, 0.0),
    camera_distance_m: float | None = None,
    camera_drop_m: float | None = None,
    displacement: NormalDisplacement | None = None,
    headroom_m: float | None = None,
    base: SceneConfig | None = None,
) -> tuple[SceneConfig, Placement]:
    """The scene layout with ``body`` as the person (see the module doc) and its placement.
    ``headroom_m``: elevation range kept free for motion (default: the base's).
    ``camera_drop_m`` None: for a back leaning further forward than the mannequin's (10°),
    the camera is dropped to the height the mannequin's lean would give (else it would sit in
    the arm's home pose), looking down at the stroke's middle."""
    if direction != "along":
        # the scene's markers (and the evaluation between them) run down the torso at one
        # lateral offset: an across stroke's would collapse onto one point
        raise InputError(
            f"a {direction!r} stroke cannot be simulated: the session's markers run down the "
            "back (direction='along'); plan an across stroke on the frame with start/end "
            "pixels, or measure it geometrically (population --geometric)"
        )
    cfg = base or SceneConfig()
    dist = cfg.camera_distance_m if camera_distance_m is None else camera_distance_m
    line = stroke_points(body, offset_m, length_m, direction)
    if camera_drop_m is None:
        # a back leaning further forward than the mannequin's would lift the camera along its
        # normal into the arm's home pose: keep it at the mannequin's elevation, looking down
        n = line.normals[len(line.normals) // 2]
        drop = cfg.camera_drop_m + max(0.0, dist * (float(n[2]) - math.sin(MANNEQUIN_LEAN_RAD)))
    else:
        drop = camera_drop_m
    placement = place_body(
        body,
        stroke=line,
        shift_m=shift_m,
        camera_distance_m=dist,
        camera_drop_m=drop,
        intrinsics=cfg.intrinsics(),
    )
    back = MeshBack.from_placement(placement, displacement=displacement)
    local = back.to_torso(placement.markers_m)
    n = len(local)
    spacing = float(local[0, 1] - local[-1, 1]) / (n - 1)
    if not spacing > 0:
        raise InputError("the stroke must run downwards along the torso (start above the end)")
    out = replace(
        cfg,
        back=back,
        marker_u_m=float(local[:, 0].mean()),
        marker_top_v_m=float(local[0, 1]),
        marker_spacing_m=spacing,
        n_markers=n,
        camera_distance_m=dist,
        camera_drop_m=drop,
        hfield_spacing_m=min(cfg.hfield_spacing_m, HFIELD_SPACING_M),
        hfield_headroom_m=cfg.hfield_headroom_m if headroom_m is None else headroom_m,
    )
    return out, placement


def stroke_poses_world(placement: Placement, press_m: float = 0.0) -> F64:
    """(N, 4, 4) TCP poses along the stroke's dense path (world): z into the back along the
    mesh's smooth normal, y along the stroke, ``press_m`` inside the skin."""
    body = placement.body_world()
    path = (
        placement.stroke.path_m @ placement.T_world_body[:3, :3].T + placement.T_world_body[:3, 3]
    )
    on = body.closest(path)
    z = -on.normal
    t = np.gradient(on.point_m, axis=0)
    y = t - np.sum(t * z, axis=1, keepdims=True) * z
    y /= np.linalg.norm(y, axis=1, keepdims=True)
    x = np.cross(y, z)
    T = np.tile(np.eye(4), (len(path), 1, 1))
    T[:, :3, 0], T[:, :3, 1], T[:, :3, 2] = x, y, z
    T[:, :3, 3] = on.point_m + press_m * z
    return T


def check_reach(config: SceneConfig, placement: Placement, lift_m: float = 0.05) -> None:
    """Raises :class:`KinematicsError` (one line) unless the UR3e reaches every pose of the
    stroke and of the stroke lifted ``lift_m`` off the back (the approach), with the pad's TCP,
    inside its joint limits."""
    robot = UR3e(tcp=config.T_flange_tcp)
    T_bw = np.linalg.inv(config.T_world_base())
    poses = stroke_poses_world(placement)
    lifted = poses.copy()
    lifted[:, :3, 3] -= lift_m * poses[:, :3, 2]
    every = np.concatenate([poses, lifted])
    _, counts = robot.ik_all(T_bw @ every)
    missing = np.flatnonzero(np.asarray(counts) == 0)
    if len(missing):
        k = int(missing[0])
        p = every[k, :3, 3]
        base = np.asarray(config.base_pos_m)
        raise KinematicsError(
            f"the body is out of reach: the UR3e cannot reach the stroke at world "
            f"({p[0]:.3f}, {p[1]:.3f}, {p[2]:.3f}) m, {math.dist(p, base):.2f} m from its base "
            f"({len(missing)} of {len(every)} stroke poses unreachable); move the body closer",
            waypoint=k % len(poses),
        )
