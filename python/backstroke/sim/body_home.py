"""A body's home pose: where the arm waits (and the camera captures) before a stroke.

The demo's fixed home (:data:`backstroke.sim.session.HOME_Q_RAD`) suits the mannequin and the
seated and upright samples. On a slouched back (its normal points 30–40° up) the straight
approach from it to the stroke needs an IK branch change, which the session refuses; for a
stroke well beside the spine the arm at the fixed home stands between the camera and the
stroke. Then the home is derived from the stroke instead: the IK solutions of the hovering
start pose (the stroke's first pose lifted ``lift_m`` off the back) give the candidate
branches; on each, the
pose is pulled back along the tool axis (away from the back) and raised, and the first
candidate is kept whose straight path down to the hover, the descent, the stroke's chord,
the lift and the straight retreat home stay on one IK branch, along which no part of the arm
(pad included) comes within ``FIXTURE_CLEARANCE_M`` (5 mm) of the D435's housing or the stool
(MuJoCo collides the arm with them: an arm sent through the housing stalls against it and
the pad never reaches the back), and which leaves the stroke's region of the camera image
free of the arm: a depth frame is rendered with the arm there and the arm's shapes (the
self-filter, inflated 1 cm) must cover none of its pixels within ``view_margin_px`` of the
markers. The fixed home must pass the same branch and fixture tests.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation

from ..bodies.placement import Placement
from ..camera import deproject
from ..errors import InputError, KinematicsError
from ..robot import UR3e, UrArm
from ..scene import SelfFilter
from .body_scene import stroke_poses_world
from .clearance import (
    FIXTURE_CLEARANCE_M,
    arm_shapes,
    fixture_clearance,
    fixture_label,
    near,
    scene_fixtures,
)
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
#: Pull-backs tried (at each rise) when none of those passes: nearer and farther (m). A stroke
#: well beside the spine (male_middle_average_seated at +80 mm) has the arm, pulled back
#: 12–25 cm, through the D435's housing wherever it leaves the camera's view clear.
EXTRA_PULL_BACK_M = (0.08, 0.30)
#: The tool tilt (rad) a home's path must also stay on one IK branch under: the plan's tool
#: normal lies up to some 2° from the mesh's that this module tests with, and a path on the
#: edge of a branch change passed here and was refused at the session (an unseen ANNY woman,
#: upright, 50 mm beside the spine: a 1° tilt flipped the descent's wrist).
TILT_MARGIN_RAD = math.radians(2.0)


def _candidates() -> tuple[list[tuple[float, float]], list[tuple[float, float]]]:
    """The (rise m, pull-back m) grids in the order tried (each on every branch before the
    next): the main grid, then the extra pull-backs."""
    return (
        [(r, b) for r in RISE_M for b in PULL_BACK_M],
        [(r, b) for r in RISE_M for b in EXTRA_PULL_BACK_M],
    )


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

    hover_end = stroke[-1].copy()
    hover_end[:3, 3] -= lift_m * hover_end[:3, 2]

    def on_branch(T_from: F64, q_from: F64, tilt: F64 | None = None) -> F64 | None:
        """Joints from ``q_from`` (at ``T_from``) down to the hover, the descent, the stroke,
        the lift and the retreat back to ``T_from``, (N, 6), if they stay on one branch (the
        session refuses a retreat that would need a branch change); ``tilt``: (3, 3) the
        stroke's tool turned by it (about the tool's own axes)."""
        line, up, up_end = stroke, hover, hover_end
        if tilt is not None:
            line = stroke.copy()
            line[:, :3, :3] = stroke[:, :3, :3] @ tilt
            up, up_end = line[0].copy(), line[-1].copy()
            up[:3, 3] -= lift_m * up[:3, 2]
            up_end[:3, 3] -= lift_m * up_end[:3, 2]
        path = np.concatenate(
            [
                interpolate_poses(T_from, up),
                interpolate_poses(up, line[0], 0.001),
                line,
                interpolate_poses(line[-1], up_end, 0.001),
                interpolate_poses(up_end, T_from),
            ]
        )
        return _continuous(robot, path @ T_tcp_flange, q_from)

    tilts = [
        Rotation.from_rotvec(TILT_MARGIN_RAD * np.asarray(axis, dtype=np.float64)).as_matrix()
        for axis in ((1, 0, 0), (-1, 0, 0), (0, 1, 0), (0, -1, 0))
    ]

    def with_margin(T_from: F64, q_from: F64) -> bool:
        """On one branch with the stroke's tool tilted ±TILT_MARGIN_RAD about x and y too."""
        return all(on_branch(T_from, q_from, R) is not None for R in tilts)

    T_default = robot.fk(default) @ config.T_flange_tcp
    scene = build_scene(config)
    data = mujoco.MjData(scene.model)
    scene.update_back(0.0)
    shapes = arm_shapes(scene)
    fixtures = scene_fixtures(scene)
    blocked: list[tuple[float, str]] = []  # (distance m, what comes near what)

    def stalls(q_path: F64) -> bool:
        """True (and why, in ``blocked``) if the arm along ``q_path`` (N, 6) would come within
        FIXTURE_CLEARANCE_M of the camera's housing or the stool: MuJoCo collides it there, so
        it would stall against it short of the stroke."""
        every = q_path[:: max(1, len(q_path) // 200)]
        name, fixture, dist, _ = fixture_clearance(
            fixtures, shapes, np.vstack([every, q_path[-1:]])
        )
        if dist >= FIXTURE_CLEARANCE_M:
            return False
        blocked.append((dist, f"its {name} {near(dist)} {fixture_label(fixture)}"))
        return True

    why_not_default = "from the demo's home the approach needs an IK branch change"
    fallback: tuple[float, ...] | None = None
    q_default = on_branch(T_default, default)
    if q_default is not None and stalls(np.vstack([default, q_default])):
        why_not_default = (
            f"from the demo's home the arm's path to the stroke brings {blocked[-1][1]}"
        )
    elif q_default is not None:
        scene.set_joints(data, default)
        try:
            check_view(scene, data)
        except InputError:
            # a stroke well beside the spine: the arm at the fixed home hides it
            why_not_default = "at the demo's home the arm stands between the camera and the stroke"
        else:
            if with_margin(T_default, default):
                return tuple(float(x) for x in default_q_rad)
            # on the edge of a branch change: a home with margin is looked for, and this
            # one kept if there is none (the session then tests the plan's own path)
            fallback = tuple(float(x) for x in default_q_rad)
            why_not_default = (
                f"from the demo's home the approach is within {math.degrees(TILT_MARGIN_RAD):g}° "
                "of tool tilt of an IK branch change"
            )

    n_default = len(blocked)  # the fixed home's own stall, if it had one, comes first
    sols, counts = robot.ik_all((hover @ T_tcp_flange)[None])
    branches = sorted(
        (sols[0, k] for k in range(int(counts[0]))),
        key=lambda q: float(np.abs(q - default).sum()),
    )
    px = np.asarray(placement.markers_px)
    lo, hi = px.min(axis=0) - view_margin_px, px.max(axis=0) + view_margin_px
    with DepthCamera.of_scene(scene, noise=None) as camera:

        def passes(q_hover: F64, rise_m: float, back_m: float) -> F64 | None:
            """The home pulled back ``back_m`` and raised ``rise_m`` from the hover on the
            branch of ``q_hover`` (joints, rad), if it passes every test (module doc)."""
            T = hover.copy()
            T[:3, 3] -= back_m * hover[:3, 2]
            T[2, 3] += rise_m
            up = _continuous(robot, interpolate_poses(hover, T) @ T_tcp_flange, q_hover)
            if up is None:
                return None
            q_home = up[-1]
            T_home = robot.fk(q_home) @ config.T_flange_tcp
            q_path = on_branch(T_home, q_home)
            if q_path is None or (fallback is not None and not with_margin(T_home, q_home)):
                return None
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
                return None
            try:
                # a link nearer the lens than the D435 reads leaves no pixel to mask
                check_view(scene, data)
            except InputError:
                return None
            if stalls(np.vstack([q_home[None], q_path])):
                return None
            return np.asarray(q_home, dtype=np.float64)

        for grid in _candidates():
            for q_hover in branches:
                for rise_m, back_m in grid:
                    q_home = passes(np.asarray(q_hover), rise_m, back_m)
                    if q_home is not None:
                        return tuple(float(x) for x in q_home)
    if fallback is not None:
        return fallback
    stalled = blocked[n_default:]
    if stalled:
        # the view and the branch allow a home, the camera's housing or the stool do not
        raise KinematicsError(
            f"no home pose for this body: {why_not_default}, and each of the {len(stalled)} "
            "poses pulled back from the stroke's start that keep the arm out of the camera's "
            "view of the stroke would bring the arm within "
            f"{FIXTURE_CLEARANCE_M * 1000:.0f} mm of the camera or the stool on the way "
            f"(closest: {min(stalled)[1]}), where it would stall short of the stroke"
        )
    raise KinematicsError(
        f"no home pose for this body: {why_not_default}, and no pose pulled back from the "
        "stroke's start on its branch keeps the arm out of the camera's view of the stroke"
    )
