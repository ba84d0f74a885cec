"""The frames a simulated session plans on: N D435 frames of the person before the plan.

The camera watches the back for ``frames`` frames at ``fps`` ending at the plan's time (the
back moving as the session's displacement has it: breathing, a sway), each with its own noise
draw; :func:`backstroke.still.plan_depth` averages them when the back kept still and falls
back to the latest frame when it moved. The latest frame's noise is drawn from the session's
seed, so one frame is exactly the single capture sessions made before.
"""

from __future__ import annotations

import mujoco

from ..errors import InputError
from ..still import DEFAULT_MAX_MOTION_M, PlanDepth, earlier_frame_seed, plan_depth
from .depth_camera import DepthCamera, DepthFrame
from .scene import Scene

__all__ = ["MAX_PLAN_FRAMES", "capture_plan_frames", "validate_plan_frames"]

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
    moving = scene.back.displacement is not None
    shots: list[DepthFrame] = []
    for k in range(frames - 1, -1, -1):  # k frames before the latest
        if moving:
            scene.update_back(t_s - k / fps, camera.context)
        shots.append(camera.capture(data, seed=seed if k == 0 else earlier_frame_seed(seed, k)))
    latest = shots[-1]
    depth = plan_depth([f.depth for f in shots], latest.intrinsics, max_motion_m=max_motion_m)
    return latest, depth
