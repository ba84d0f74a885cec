"""The clearance check: no part of the arm but the pad near the body over a whole motion."""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from ..arm_shapes import ArmShapes, ToolGeometry
from ..errors import SafetyError
from ..scene import Body
from .scene import Scene, ur3e_urdf_path
from .timing import JointTrajectory

if TYPE_CHECKING:
    from ..replan.config import ReplanConfig

F64 = NDArray[np.float64]


def body_mesh_base(scene: Scene, t_s: float = 0.0) -> tuple[F64, NDArray[np.int64]]:
    """The mannequin's back as a closed slab mesh (skin outside) in the robot base frame:
    vertices (V, 3) m, faces (F, 3)."""
    v, f = scene.back.triangle_mesh(spacing_m=0.01, t_s=t_s)
    T = np.linalg.inv(scene.T_world_base)
    return np.asarray(v @ T[:3, :3].T + T[:3, 3], dtype=np.float64), f


def motion_allowance_m(displacement: object, follow_lag_s: float | None = None) -> float:
    """How much closer (m) a moving skin can come to a segment than the still back checked.

    ``follow_lag_s`` is None for a segment that does not follow the body (the static plan, and
    every segment the replanner does not re-plan): the skin's largest outward offset, all of
    it. For a segment the replanner re-plans on every frame, the plan moves with the skin (by
    at most ``ReplanConfig.max_offset_m`` from the checked one, beyond which frames are
    refused and the stroke stops), so the arm–body distance changes only by what the skin
    moves while the plan lags behind: at most its largest speed times ``follow_lag_s`` (the
    longest the arm can run on a plan that does not yet reflect the skin before it follows or
    stops), and never more than the full outward offset."""
    outward = max(float(getattr(displacement, "max_outward_m", 0.0)), 0.0)
    if follow_lag_s is None:
        return outward
    speed = max(float(getattr(displacement, "max_speed_mps", math.inf)), 0.0)
    return min(outward, speed * follow_lag_s)


def follow_lag_s(replan: ReplanConfig, camera_fps: float) -> float:
    """The longest the replanned stroke can run on a plan that lags the skin (s): a frame
    period, the oldest frame accepted, the longest time without a good plan before the stroke
    stops (``max_stale_s``) and the longest splice blend into the new plan."""
    return 1.0 / camera_fps + replan.max_frame_age_s + replan.max_stale_s + replan.max_blend_s


def body_label(scene: Scene) -> str:
    """What the refusal calls the body: the mannequin's back, or the person's body (its name)."""
    body = getattr(scene.back, "body", None)
    name = getattr(body, "name", None)
    return "the mannequin's back" if name is None else f"the person's body ({name})"


def check_clearance(
    scene: Scene,
    trajectories: list[JointTrajectory],
    clearance_m: float,
    every_s: float = 0.05,
    *,
    followed: Mapping[str, float] | None = None,
) -> float:
    """Smallest distance (m) between the arm (everything but the pad) and the body over the
    trajectories, sampled every ``every_s``; raises :class:`SafetyError` under ``clearance_m``.

    The arm is the URDF's collision cylinders as capsules plus the pad holder
    (:class:`backstroke.arm_shapes.ArmShapes`), the body the back's closed slab mesh
    (parry distance queries, :class:`backstroke.scene.Body`). A moving skin (breathing, sway,
    shift) is allowed for by :func:`motion_allowance_m`: the full outward offset for a segment
    that does not follow the body, its speed times the follow lag for a segment whose label is
    a key of ``followed`` (label → follow lag, s: the replanned stroke). The returned distance
    has each segment's allowance taken off."""
    shapes = arm_shapes(scene)
    body = Body(*body_mesh_base(scene))
    what = body_label(scene)
    worst = math.inf
    for traj in trajectories:
        lag = None if followed is None else followed.get(traj.label)
        bulge = motion_allowance_m(scene.back.displacement, lag)
        stride = max(1, int(round(every_s / traj.dt_s)))
        idx = np.unique(np.r_[np.arange(0, len(traj), stride), len(traj) - 1])
        report = body.clearance(
            shapes.shapes, shapes.link_poses(traj.q_rad[idx]), touch_allowed=[shapes.pad_link]
        )
        name, dist, k = report.closest
        dist -= bulge
        worst = min(worst, dist)
        if dist < clearance_m:
            moving = ""
            if bulge > 0:
                d = scene.back.displacement
                speed = float(getattr(d, "max_speed_mps", 0.0)) * 1000
                how = (
                    f"followed: {speed:.0f} mm/s for a {lag * 1000:.0f} ms follow lag"
                    if lag is not None
                    else "not followed"
                )
                moving = f", with {bulge * 1000:.0f} mm off for the skin's motion ({how})"
            raise SafetyError(
                f"{traj.label}: the arm's {name} would come {dist * 1000:.1f} mm "
                f"from {what} (clearance {clearance_m * 1000:.0f} mm{moving}) "
                f"at t = {idx[k] * traj.dt_s:.2f} s into the segment; refusing"
            )
    return worst


def arm_shapes(scene: Scene) -> ArmShapes:
    c = scene.config
    return ArmShapes.from_urdf(
        ur3e_urdf_path(),
        ToolGeometry(
            holder_radius_m=0.025,
            holder_length_m=c.pad_holder_m,
            pad_half_size_m=c.pad_half_size_m,
        ),
    )
