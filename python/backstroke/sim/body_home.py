"""A body's home pose: where the arm waits (and the camera captures) before a stroke.

The demo's fixed home (:data:`backstroke.sim.session.HOME_Q_RAD`) suits the mannequin and the
seated and upright samples. On a slouched back (its normal points 30–40° up) the straight
approach from it to the stroke needs an IK branch change, which the session refuses; for a
stroke well beside the spine the arm at the fixed home stands between the camera and the
stroke. Then the home is derived from the stroke instead: the IK solutions of the hovering
start pose (the stroke's first pose lifted ``lift_m`` off the back) give the candidate
branches; on each, the
pose is pulled back along the tool axis (away from the back) and raised, and the first
candidate is kept whose straight path down to the hover, the descent and the stroke's chord
stay on one IK branch, and which leaves the stroke's region of the camera image free of the
arm: a depth frame is rendered with the arm there and the arm's shapes (the self-filter,
inflated 1 cm) must cover none of its pixels within ``view_margin_px`` of the markers.
"""

from __future__ import annotations

import mujoco
import numpy as np
from numpy.typing import NDArray

from ..bodies.placement import Placement
from ..camera import deproject
from ..errors import InputError, KinematicsError
from ..robot import UR3e, UrArm
from ..scene import SelfFilter
from .body_scene import stroke_poses_world
from .clearance import arm_shapes
from .depth_camera import DepthCamera
from .plan_frames import check_view
from .scene import SceneConfig, build_scene
from .segments import interpolate_poses

__all__ = ["body_home_q_rad"]

F64 = NDArray[np.float64]

#: Largest joint step (rad) between neighbouring waypoints 2 mm / 0.01 rad apart on one branch.
MAX_STEP_RAD = 0.1
#: Pull-backs along the tool axis (m) and rises (m, world z) tried, nearest first.
PULL_BACK_M = (0.12, 0.16, 0.20, 0.25)
RISE_M = (0.0, 0.05, 0.10)


def _continuous(robot: UrArm, poses_flange: F64, seed: F64) -> F64 | None:
    """Joints along the poses on the branch of ``seed`` (None on a branch change)."""
    try:
        q = robot.ik_path(poses_flange, seed)
    except KinematicsError:
        return None
    steps = np.abs(np.diff(np.vstack([seed, q]), axis=0))
    return q if float(steps.max()) <= MAX_STEP_RAD else None


def body_home_q_rad(
    config: SceneConfig,
    placement: Placement,
    default_q_rad: tuple[float, ...],
    *,
    lift_m: float = 0.04,
    view_margin_px: float = 90.0,
) -> tuple[float, ...]:
    """``default_q_rad`` if the approach from it to the stroke stays on one IK branch and the
    arm there leaves the camera's view of the markers clear, else a home derived from the
    stroke (module doc). Joints (rad). Raises :class:`KinematicsError`
    when no candidate passes."""
    robot = UR3e()
    T_tcp_flange = np.linalg.inv(config.T_flange_tcp)
    T_bw = np.linalg.inv(config.T_world_base())
    mesh_stroke = T_bw @ stroke_poses_world(placement)  # TCP poses, base frame
    # the stroke's chord (start to end, slerped): the planned stroke is a smooth fit near it,
    # the mesh's own normals along it are not (they jump between facets' fans)
    stroke = interpolate_poses(mesh_stroke[0], mesh_stroke[-1], 0.001)
    hover = stroke[0].copy()
    hover[:3, 3] -= lift_m * hover[:3, 2]  # tool z points into the back
    default = np.asarray(default_q_rad, dtype=np.float64)

    def on_branch(T_from: F64, q_from: F64) -> F64 | None:
        """Joints at the stroke's end if from ``q_from`` (at ``T_from``) down to the hover,
        the descent and the stroke stay on one branch."""
        path = np.concatenate(
            [interpolate_poses(T_from, hover), interpolate_poses(hover, stroke[0], 0.001), stroke]
        )
        q = _continuous(robot, path @ T_tcp_flange, q_from)
        return None if q is None else q[-1]

    T_default = robot.fk(default) @ config.T_flange_tcp
    scene = build_scene(config)
    data = mujoco.MjData(scene.model)
    scene.update_back(0.0)
    why_not_default = "from the demo's home the approach needs an IK branch change"
    if on_branch(T_default, default) is not None:
        scene.set_joints(data, default)
        try:
            check_view(scene, data)
        except InputError:
            # a stroke well beside the spine: the arm at the fixed home hides it
            why_not_default = "at the demo's home the arm stands between the camera and the stroke"
        else:
            return tuple(float(x) for x in default_q_rad)

    sols, counts = robot.ik_all((hover @ T_tcp_flange)[None])
    branches = sorted(
        (sols[0, k] for k in range(int(counts[0]))),
        key=lambda q: float(np.abs(q - default).sum()),
    )
    shapes = arm_shapes(scene)
    px = np.asarray(placement.markers_px)
    lo, hi = px.min(axis=0) - view_margin_px, px.max(axis=0) + view_margin_px
    with DepthCamera.of_scene(scene, noise=None) as camera:
        for q_hover in branches:
            for rise in RISE_M:
                for back in PULL_BACK_M:
                    T = hover.copy()
                    T[:3, 3] -= back * hover[:3, 2]
                    T[2, 3] += rise
                    up = _continuous(
                        robot, interpolate_poses(hover, T) @ T_tcp_flange, np.asarray(q_hover)
                    )
                    if up is None:
                        continue
                    q_home = up[-1]
                    T_home = robot.fk(q_home) @ config.T_flange_tcp
                    if on_branch(T_home, q_home) is None:
                        continue
                    scene.set_joints(data, q_home)
                    mujoco.mj_forward(scene.model, data)
                    frame = camera.capture(data)
                    pts = deproject(frame.depth, frame.intrinsics)
                    mask = SelfFilter(
                        shapes.shapes, shapes.link_poses(q_home[None])[0], scene.T_base_camera
                    ).on_robot(pts)
                    v, u = np.nonzero(mask)
                    inside = (u >= lo[0]) & (u <= hi[0]) & (v >= lo[1]) & (v <= hi[1])
                    if inside.any():
                        continue
                    try:
                        # a link nearer the lens than the D435 reads leaves no pixel to mask
                        check_view(scene, data)
                    except InputError:
                        continue
                    return tuple(float(x) for x in q_home)
    raise KinematicsError(
        f"no home pose for this body: {why_not_default}, and no pose pulled back from the "
        "stroke's start on its branch keeps the arm out of the camera's view of the stroke"
    )
