"""The replanner's new path on every frame: the stroke's poses on the displaced back and their
re-timing on the executing time law (a part of :class:`~.replanner.Replanner`)."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
from numpy.typing import NDArray

from .. import _core
from ..errors import InputError
from ..plan import StrokePlan
from ..robot import DEFAULT_MAX_STEP_RAD, UrArm
from ..sim.timing import JointTrajectory
from .config import ReplanConfig
from .offset_fit import _Line

F64 = NDArray[np.float64]

_IK_MAX_STEP_RAD = np.full(6, DEFAULT_MAX_STEP_RAD)
"""(6,) the largest joint step between waypoints (rad), :meth:`UrArm.ik_path`'s default."""
_IK_WEIGHTS = np.ones(6)


#: A stroke's last step shorter than this fraction of the plan's step is merged into the one
#: before it (see :func:`merged_short_end`).
SHORT_END_FRACTION = 0.5


def merged_short_end(plan: StrokePlan) -> StrokePlan:
    """``plan`` without its second-to-last waypoint when the last step is shorter than
    :data:`SHORT_END_FRACTION` of the plan's ``step_m`` (the remainder of the stroke's length
    after whole steps; the end stays where it is).

    A planner puts its waypoints every ``step_m`` and the end where it is, so the last step
    can be any fraction of a step — 0.015 mm on the mannequin seen from a camera 15 cm to the
    side. The re-timing interpolates the joints between waypoints (Hermite, tangents from the
    neighbours): across a knot 70× shorter than the others, a 0.01° turn of the tool becomes a
    joint acceleration spike (wrist 3 at 1.2× its limit at the stroke's end), and every frame
    of the stroke was refused (``joint_limits``) until the stale stop. The merged last step is
    1–1.5 steps long."""
    n = len(plan)
    if n < 3:
        return plan
    last = float(np.linalg.norm(plan.waypoints_camera[-1] - plan.waypoints_camera[-2]))
    if not last < SHORT_END_FRACTION * plan.step_m:
        return plan
    keep = np.r_[0 : n - 2, n - 1]

    def take(a: NDArray[np.generic]) -> NDArray[np.generic]:
        out = np.array(a[keep])
        out.flags.writeable = False
        return out

    fields = ("s_m", "waypoints_camera", "tilt_rad", "roll_rad", "normals_camera")
    changed: dict[str, object] = {k: take(getattr(plan, k)) for k in fields}
    changed.update(positions=take(plan.positions), poses=take(plan.poses))
    changed["normals"] = take(plan.normals)
    if plan.arc_m is not None:
        changed["arc_m"] = take(plan.arc_m)
    return replace(plan, **changed)  # type: ignore[arg-type]


def _finite(name: str, v: object) -> float:
    if isinstance(v, bool) or not isinstance(v, int | float | np.integer | np.floating):
        raise InputError(f"{name} must be a number, got {v!r}")
    x = float(v)
    if not math.isfinite(x):
        raise InputError(f"{name} must be finite, got {v!r}")
    return x


class _PathMixin:
    """Poses and re-timing; the state is the :class:`~.replanner.Replanner`'s."""

    plan: StrokePlan | None
    config: ReplanConfig
    robot: UrArm
    T_robot_camera: NDArray[np.float64]
    trajectory: JointTrajectory | None
    _lines: list[_Line]
    _s_axis: F64
    _w_axis: F64
    _arc0: F64
    _p_begin: float
    _t0_begin: float
    _pd: F64
    _pdd: F64
    _vmax: F64
    _amax: F64
    _good: tuple[float, float, float] | None
    _surface_path: _core.SurfacePath | None
    _surface_path_of: StrokePlan | None

    def poses_for(self, shape: tuple[float, float] | None = None) -> F64:
        """(N, 4, 4) TCP poses (robot base frame) of the stroke on the reference displaced by
        ``shape`` = ``(a_m, b)`` (see :attr:`shape`) — what a frame with that fit would splice
        in; None: the reference plan's own poses."""
        if self.plan is None:
            raise InputError("poses_for: capture the reference first (Replanner.reference)")
        if shape is None:
            return np.asarray(self.plan.poses, dtype=np.float64)
        a = _finite("shape[0]", shape[0])
        b = _finite("shape[1]", shape[1])
        if self.config.method == "surface":
            return self.surface_poses(a, b)
        ref = self._lines[0].reference
        s_mid = 0.5 * (float(self.plan.s_m[0]) + float(self.plan.s_m[-1]))
        return self.stroke_poses((ref[0], ref[1], ref[2] + b, ref[3] + a - b * s_mid))

    # --- the new path, re-timed --------------------------------------------------------------

    def stroke_poses(self, coef: tuple[float, float, float, float]) -> F64:
        """(N, 4, 4) TCP poses in the robot base frame of the stroke curve z(s) = ``coef``
        (camera frame) at the reference plan's stations, as :func:`backstroke.plan_stroke`
        builds them: tool z into the back along the normal, y along the stroke, pressed
        ``press_depth_m``."""
        assert self.plan is not None
        w_m = float(np.asarray(self.plan.waypoints_camera)[0] @ self._w_axis)
        return _core.curve_poses(
            coef,
            self.config.method,
            np.asarray(self.plan.s_m, dtype=np.float64),
            tuple(self._s_axis),
            tuple(self._w_axis),
            w_m,
            self.config.press_depth_m,
            np.asarray(self.T_robot_camera, dtype=np.float64),
        )

    def displaced_waypoints_camera(self, a_m: float, b: float) -> F64:
        """(N, 3) reference waypoints (camera frame, m) moved by ``dz(s) = a_m + b·(s −
        s_mid)`` along the optical axis (see :meth:`surface_poses`)."""
        plan = self.plan
        if plan is None:
            raise InputError("no reference plan yet: call reference() first")
        s = np.asarray(plan.s_m, dtype=np.float64)
        s_mid = 0.5 * (float(s[0]) + float(s[-1]))
        pts = np.array(plan.waypoints_camera, dtype=np.float64)
        pts[:, 2] += a_m + b * (s - s_mid)
        return pts

    def waypoints_now_camera(self) -> F64 | None:
        """(N, 3) the reference waypoints (camera frame, m) where the last good frame put
        them, or None before the first."""
        if self.plan is None or self._good is None:
            return None
        _, a, b = self._good
        return self.displaced_waypoints_camera(a, b)

    def surface_poses(self, a_m: float, b: float) -> F64:
        """(N, 4, 4) TCP poses in the robot base frame of the reference surface plan displaced
        by ``dz(s) = a_m + b·(s − s_mid)`` along the camera's optical axis (camera frame, as
        the cubic's offset: ``s`` along the stroke's image direction, the across-stroke
        coordinate kept), at the reference's waypoints: each waypoint moves by ``dz(s)``, its
        outward normal ``n ∝ (∇z, −1)`` takes the slope change, ``∇z + b·ŝ``, and the poses
        are built as :func:`backstroke.plan_stroke` builds a surface plan's (tool z into the
        back along the normal, y along the path in the tangent plane, pressed
        ``press_depth_m``; one Rust function for both). In the core
        (``_core.SurfacePath.poses``, built once per reference)."""
        return self._reference_path().poses(float(a_m), float(b))

    def _reference_path(self) -> _core.SurfacePath:
        """The core's surface path of the reference plan (what the per-frame path depends on
        that does not change between frames), built on first use after :meth:`reference`."""
        plan = self.plan
        if plan is None:
            raise InputError("no reference plan yet: call reference() first")
        if self._surface_path is None or self._surface_path_of is not plan:
            c = self.config
            self._surface_path = _core.SurfacePath(
                np.ascontiguousarray(plan.waypoints_camera, dtype=np.float64),
                np.ascontiguousarray(plan.normals_camera, dtype=np.float64),
                np.ascontiguousarray(plan.s_m, dtype=np.float64),
                (float(self._s_axis[0]), float(self._s_axis[1]), float(self._s_axis[2])),
                c.press_depth_m,
                np.asarray(self.T_robot_camera, dtype=np.float64),
                self.robot._kin,
                _IK_MAX_STEP_RAD,
                _IK_WEIGHTS,
                np.asarray(c.limits.velocity_rad_s, dtype=np.float64),
                np.asarray(c.limits.acceleration_rad_s2, dtype=np.float64),
            )
            self._surface_path_of = plan
        return self._surface_path

    def _splice_sample(self, now_s: float) -> tuple[JointTrajectory, int, int]:
        """The executing trajectory, its first sample at or after ``now_s`` (``i0``) and that
        sample's index on the stroke's time law (``k0``, into ``_pd`` / ``_pdd``)."""
        old = self.trajectory
        assert old is not None
        dt = old.dt_s
        i0 = min(max(int(math.ceil((now_s - old.t0_s) / dt - 1e-9)), 0), len(old) - 1)
        k0 = int(round((old.t0_s + i0 * dt - self._t0_begin) / dt))
        return old, i0, k0

    def _rest(
        self, old: JointTrajectory, i0: int, out: tuple[F64, F64, F64] | None
    ) -> JointTrajectory | None:
        if out is None:
            return None
        qs, qd, qdd = out
        return JointTrajectory(
            old.t0_s + i0 * old.dt_s,
            old.dt_s,
            qs,
            qd,
            qdd,
            old.p[i0:],
            old.cruise[i0:],
            "stroke",
            old.speed_scale,
            dict(old.tags),
        )

    def _retimed_surface(self, a_m: float, b: float, now_s: float) -> JointTrajectory | None:
        """:meth:`_retimed` of the reference surface plan displaced by ``(a_m, b)``
        (:meth:`surface_poses`), in one core call: poses, arc length, path IK from the
        executing joints and the re-timing with the joint-limit check
        (``_core.SurfacePath.retimed``; equal to :meth:`_retimed` of :meth:`surface_poses`)."""
        old, i0, k0 = self._splice_sample(now_s)
        p = old.p[i0:]
        out = self._reference_path().retimed(
            a_m,
            b,
            old.q_rad[i0],
            p,
            self._pd[k0 : k0 + len(p)],
            self._pdd[k0 : k0 + len(p)],
            self._p_begin,
            float(self._arc0[-1]),
        )
        return self._rest(old, i0, out)

    def _retimed(self, poses: F64, now_s: float) -> JointTrajectory | None:
        """The rest of the stroke along TCP ``poses`` (robot base frame, at the reference
        plan's stations) from ``now_s`` on the executing time law; None when it would break
        the joint limits."""
        old, i0, k0 = self._splice_sample(now_s)
        pos = poses[:, :3, 3]
        arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(pos, axis=0), axis=1))])
        L0, L1 = float(self._arc0[-1]), float(arc[-1])
        scale = L1 / L0
        p = old.p[i0:]
        a0 = (float(p[0]) - self._p_begin) * scale  # arc along the new path at the splice
        j0 = max(int(np.searchsorted(arc, a0, side="right")) - 2, 0)
        # the core's path IK directly: the poses come from the core, the seed is the executing
        # trajectory's, so UrArm.ik_path's argument checks have nothing to catch
        q = self.robot._kin.ik_path(
            np.ascontiguousarray(poses[j0:]), old.q_rad[i0], _IK_MAX_STEP_RAD, _IK_WEIGHTS
        )
        # re-timed and checked against the joint limits in one core call
        out = _core.resample_within_limits(
            np.ascontiguousarray(arc[j0:]),
            q,
            p,
            self._pd[k0 : k0 + len(p)],
            self._pdd[k0 : k0 + len(p)],
            self._p_begin,
            scale,
            self._vmax,
            self._amax,
        )
        return self._rest(old, i0, out)
