"""The clearance check: no part of the arm but the pad near the body over a whole motion,
no part of it near the scene's fixtures (the camera's housing, the stool)."""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import TYPE_CHECKING

import mujoco
import numpy as np
from numpy.typing import NDArray

from ..arm_shapes import ArmShapes, ToolGeometry
from ..errors import SafetyError
from ..scene import Body, ellipsoid_mesh
from .scene import _ARM_BIT, Scene, ur3e_urdf_path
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


#: Clearance of the arm (pad included) from the scene's fixed things: the D435's housing, the
#: stool (and the mannequin's thighs), m. MuJoCo collides the arm with them, so an arm path
#: through one stops there (the arm stalls against it) instead of reaching the stroke.
FIXTURE_CLEARANCE_M = 0.005

_BOX_CORNERS = np.array(
    [[x, y, z] for x in (-1.0, 1.0) for y in (-1.0, 1.0) for z in (-1.0, 1.0)], dtype=np.float64
)
# outward-wound faces of the corners above (index = 4·[x>0] + 2·[y>0] + [z>0])
_BOX_FACES = np.array(
    [
        [0, 1, 3], [0, 3, 2], [4, 6, 7], [4, 7, 5],  # -x, +x
        [0, 4, 5], [0, 5, 1], [2, 3, 7], [2, 7, 6],  # -y, +y
        [0, 2, 6], [0, 6, 4], [1, 5, 7], [1, 7, 3],  # -z, +z
    ],
    dtype=np.int64,
)  # fmt: skip


def fixture_geoms(scene: Scene) -> dict[int, str]:
    """The fixed things in the world the arm collides with in MuJoCo besides the person's
    body: geom id → name of its geoms on the world body whose contact bits take the arm's
    (the D435's housing, the stool, the mannequin's thighs)."""
    m = scene.model
    return {
        g: mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, g) or f"geom {g}"
        for g in range(m.ngeom)
        if m.geom_bodyid[g] == 0 and int(m.geom_conaffinity[g]) & _ARM_BIT and g != scene.back_geom
    }


def scene_fixtures(scene: Scene) -> list[tuple[str, Body]]:
    """:func:`fixture_geoms` each as (geom name, closed mesh in the robot base frame). Boxes
    are exact, spheres 24×32 facets, any other shape its bounding sphere."""
    m = scene.model
    data = mujoco.MjData(m)
    mujoco.mj_kinematics(m, data)
    T_bw = np.linalg.inv(scene.T_world_base)
    out: list[tuple[str, Body]] = []
    for g, name in fixture_geoms(scene).items():
        centre = np.asarray(data.geom_xpos[g], dtype=np.float64)
        R = np.asarray(data.geom_xmat[g], dtype=np.float64).reshape(3, 3)
        if m.geom_type[g] == mujoco.mjtGeom.mjGEOM_BOX:
            v = (_BOX_CORNERS * m.geom_size[g]) @ R.T + centre
            f = _BOX_FACES
        else:
            r = float(
                m.geom_size[g][0]
                if m.geom_type[g] == mujoco.mjtGeom.mjGEOM_SPHERE
                else m.geom_rbound[g]
            )
            v, f = ellipsoid_mesh(centre, (r, r, r))
        out.append((name, Body(v @ T_bw[:3, :3].T + T_bw[:3, 3], f)))
    return out


def fixture_contact(scene: Scene, data: mujoco.MjData, fixtures: Mapping[int, str]) -> str | None:
    """``"<link> … <fixture>"`` if an arm geom penetrates one of ``fixtures`` (geom id →
    name, :func:`fixture_geoms`) now, else None."""
    m = scene.model
    for i in range(data.ncon):
        c = data.contact[i]
        g1, g2 = int(c.geom1), int(c.geom2)
        if c.dist >= 0 or (g1 not in fixtures and g2 not in fixtures):
            continue
        arm = g2 if g1 in fixtures else g1
        link = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, m.geom_bodyid[arm]) or "arm"
        fixture = fixtures[g1] if g1 in fixtures else fixtures[g2]
        return f"{link} ran {-c.dist * 1000:.1f} mm into {fixture_label(fixture)}"
    return None


def fixture_clearance(
    fixtures: list[tuple[str, Body]], shapes: ArmShapes, q_rad: F64
) -> tuple[str, str, float, int]:
    """(arm shape, fixture, distance m, configuration index) of the closest approach of any
    moving arm shape (the pad included; not the base, which is fixed to the world like the
    fixtures and never collides with them in MuJoCo) to any fixture over the (N, 6) joint
    configurations (distance +inf without fixtures)."""
    poses = shapes.link_poses(np.atleast_2d(q_rad))
    best = ("", "", math.inf, 0)
    for fname, body in fixtures:
        name, dist, k = body.clearance(shapes.shapes, poses, touch_allowed=[0]).closest
        if dist < best[2]:
            best = (name, fname, dist, k)
    return best


def check_clearance(
    scene: Scene,
    trajectories: list[JointTrajectory],
    clearance_m: float,
    every_s: float = 0.05,
    *,
    followed: Mapping[str, float] | None = None,
) -> float:
    """Smallest distance (m) between the arm (everything but the pad) and the body over the
    trajectories, sampled every ``every_s``; raises :class:`SafetyError` under ``clearance_m``,
    and when any moving part of the arm, pad included, comes within
    :data:`FIXTURE_CLEARANCE_M` of a fixture (:func:`scene_fixtures`: the camera's housing,
    the stool), against which MuJoCo would hold it.

    The arm is the URDF's collision cylinders as capsules plus the pad holder
    (:class:`backstroke.arm_shapes.ArmShapes`), the body the back's closed slab mesh
    (parry distance queries, :class:`backstroke.scene.Body`). A moving skin (breathing, sway,
    shift) is allowed for by :func:`motion_allowance_m`: the full outward offset for a segment
    that does not follow the body, its speed times the follow lag for a segment whose label is
    a key of ``followed`` (label → follow lag, s: the replanned stroke). The returned distance
    has each segment's allowance taken off."""
    shapes = arm_shapes(scene)
    body = Body(*body_mesh_base(scene))
    fixtures = scene_fixtures(scene)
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
        name, fixture, d_fix, k_fix = fixture_clearance(fixtures, shapes, traj.q_rad[idx])
        if d_fix < FIXTURE_CLEARANCE_M:
            raise SafetyError(
                f"{traj.label}: the arm's {name} would come {near(d_fix)} "
                f"{fixture_label(fixture)} (clearance {FIXTURE_CLEARANCE_M * 1000:.0f} mm) at "
                f"t = {idx[k_fix] * traj.dt_s:.2f} s into the segment; it would stall against "
                "it short of the stroke; refusing"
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


def near(dist_m: float) -> str:
    """``"3.0 mm from"`` or, for a negative distance, ``"5.0 mm inside"``."""
    return f"{-dist_m * 1000:.1f} mm inside" if dist_m < 0 else f"{dist_m * 1000:.1f} mm from"


def fixture_label(geom: str) -> str:
    """What a refusal calls a fixture's geom."""
    return {
        "d435_housing": "the D435 camera's housing",
        "seat": "the stool's seat",
        "stool_leg": "the stool's leg",
        "thighs": "the mannequin's thighs",
    }.get(geom, f"the scene's {geom!r}")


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
