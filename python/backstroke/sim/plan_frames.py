"""The frames a simulated session plans on: N D435 frames of the person before the plan.

The camera watches the back for ``frames`` frames at ``fps`` ending at the plan's time (the
back moving as the session's displacement has it: breathing, a sway), each with its own noise
draw; :func:`backstroke.still.plan_depth` averages them when the back kept still and falls
back to the latest frame when it moved. The latest frame's noise is drawn from the session's
seed, so one frame is exactly the single capture sessions made before.
"""

from __future__ import annotations

import mujoco
import numpy as np
from numpy.typing import NDArray

from ..errors import InputError
from ..still import DEFAULT_MAX_MOTION_M, PlanDepth, earlier_frame_seed, plan_depth
from .depth_camera import DepthCamera, DepthFrame
from .scene import Scene

__all__ = ["MAX_PLAN_FRAMES", "capture_plan_frames", "check_view", "validate_plan_frames"]

#: Most frames a plan may average (4 s at 30 Hz).
MAX_PLAN_FRAMES = 120


def validate_plan_frames(frames: object, fps: object, max_motion_m: object) -> None:
    """Raises :class:`InputError` unless ``frames`` is an integer in [1, 120], ``fps`` a frame
    rate in (0, 1000] Hz and ``max_motion_m`` a positive length (m)."""
    if (
        isinstance(frames, bool)
        or not isinstance(frames, int)
        or not 1 <= frames <= MAX_PLAN_FRAMES
    ):
        raise InputError(
            f"plan_frames must be an integer in [1, {MAX_PLAN_FRAMES}], got {frames!r}"
        )
    if isinstance(fps, bool) or not isinstance(fps, int | float) or not 0 < fps <= 1000:
        raise InputError(f"plan_fps must lie in (0, 1000] Hz, got {fps!r}")
    if (
        isinstance(max_motion_m, bool)
        or not isinstance(max_motion_m, int | float)
        or not 0 < max_motion_m < 0.1
    ):
        raise InputError(f"plan_max_motion_m must lie in (0, 0.1) m, got {max_motion_m!r}")


#: The ray's start in front of the lens (m): the camera's own housing is not in the way.
_LENS_CLEARANCE_M = 0.03
#: How far in front of a marker a hit still counts as the body seen there (m).
_MARKER_TOLERANCE_M = 0.01


def _first_hit(
    scene: Scene, data: mujoco.MjData, eye: NDArray[np.float64], ray: NDArray[np.float64]
) -> tuple[int, float]:
    """The geom a ray from the lens at ``eye`` along the unit world direction ``ray`` meets
    first (-1: none) and how far from the lens (m), the ray starting just past the lens."""
    gid = np.zeros(1, np.int32)
    hit = mujoco.mj_ray(scene.model, data, eye + _LENS_CLEARANCE_M * ray, ray, None, 1, -1, gid)
    return int(gid[0]), float(hit) + _LENS_CLEARANCE_M


def check_view(scene: Scene, data: mujoco.MjData) -> None:
    """Raises :class:`InputError` (one line) unless the D435 sees every marker of the stroke,
    with the arm where ``data`` has it: a ray from the lens to each marker must meet the back
    (or the person's mesh) first. A layout that puts the camera inside the robot (a stroke far
    to the side faces the robot, so the camera along its normal lands in the robot's base), or
    the arm at home in front of the lens, is refused naming what is in the way, instead of
    planning on the robot's inside ("0 valid samples", "beyond the last valid sample")."""
    m = scene.model
    mujoco.mj_forward(m, data)
    eye = np.asarray(scene.T_world_camera[:3, 3], dtype=np.float64)
    body = {scene.back_geom, scene.person_geom}
    for i, p in enumerate(scene.markers_world_m):
        ray = np.asarray(p, dtype=np.float64) - eye
        dist = float(np.linalg.norm(ray))
        ray /= dist
        g, hit = _first_hit(scene, data, eye, ray)
        if g < 0 or g in body or hit >= dist - _MARKER_TOLERANCE_M:
            continue
        name = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, g) or mujoco.mj_id2name(
            m, mujoco.mjtObj.mjOBJ_BODY, int(m.geom_bodyid[g])
        )
        raise InputError(
            f"the camera cannot see the stroke: {name or f'geom {g}'} is in the way of marker "
            f"{i + 1} ({hit:.3f} m from the lens, the marker "
            f"{dist:.3f} m; camera at ({eye[0]:.3f}, {eye[1]:.3f}, {eye[2]:.3f}) m in the "
            "world); move the camera, the body or the stroke"
        )


def arm_in_band(
    scene: Scene,
    data: mujoco.MjData,
    start_px: tuple[float, float],
    end_px: tuple[float, float],
    half_px: float,
    step_px: float = 4.0,
) -> tuple[str, float] | None:
    """Whether the arm, where ``data`` has it, stands between the D435 and the band of pixels
    within ``half_px`` of the image segment ``start_px``–``end_px``: rays through a grid of
    those pixels (``step_px`` apart) from the lens; the arm link hit first most often and the
    share of the rays it hides, or None when no ray meets the arm first. A link nearer the
    lens than the D435 reads leaves holes, not depth, so the planner alone cannot tell the
    arm from the back's edge."""
    m = scene.model
    mujoco.mj_forward(m, data)
    k = scene.intrinsics()
    T = np.asarray(scene.T_world_camera, dtype=np.float64)
    eye = T[:3, 3]
    body = {scene.back_geom, scene.person_geom}
    a, b = np.asarray(start_px, dtype=np.float64), np.asarray(end_px, dtype=np.float64)
    length = float(np.linalg.norm(b - a))
    along = (b - a) / max(length, 1e-9)
    across = np.array([-along[1], along[0]])
    hits: dict[str, int] = {}
    total = 0
    for s in np.arange(0.0, length + 1e-9, step_px):
        for t in np.arange(-half_px, half_px + 1e-9, step_px):
            u, v = a + s * along + t * across
            ray = T[:3, :3] @ np.array([(u - k.ppx) / k.fx, (v - k.ppy) / k.fy, 1.0])
            ray /= np.linalg.norm(ray)
            total += 1
            g, _ = _first_hit(scene, data, eye, ray)
            if g < 0 or g in body or int(m.geom_bodyid[g]) == 0:
                continue
            bid = int(m.geom_bodyid[g])
            key = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, bid) or f"body {bid}"
            hits[key] = hits.get(key, 0) + 1
    if not hits:
        return None
    name = max(hits, key=lambda n: hits[n])
    return name, sum(hits.values()) / max(total, 1)


def capture_plan_frames(
    scene: Scene,
    camera: DepthCamera,
    data: mujoco.MjData,
    frames: int,
    seed: int,
    *,
    t_s: float = 0.0,
    fps: float = 30.0,
    max_motion_m: float = DEFAULT_MAX_MOTION_M,
) -> tuple[DepthFrame, PlanDepth]:
    """``frames`` frames ending at sim time ``t_s``, ``1/fps`` apart, oldest first: the latest
    frame (noise from ``seed``) and the depth to plan on (see the module doc). The back is left
    at ``t_s``'s shape."""
    validate_plan_frames(frames, fps, max_motion_m)
    check_view(scene, data)
    moving = scene.back.displacement is not None
    shots: list[DepthFrame] = []
    for k in range(frames - 1, -1, -1):  # k frames before the latest
        if moving:
            scene.update_back(t_s - k / fps, camera.context)
        shots.append(camera.capture(data, seed=seed if k == 0 else earlier_frame_seed(seed, k)))
    latest = shots[-1]
    depth = plan_depth([f.depth for f in shots], latest.intrinsics, max_motion_m=max_motion_m)
    return latest, depth
