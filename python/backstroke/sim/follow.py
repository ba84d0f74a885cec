"""Segments off the stroke that follow a moving body: the descent onto the stroke's start and
the lift off its end, re-aimed on every depth frame.

A replanned session (:mod:`.replan_session`) tracks the back's displacement on every frame
while the pad descends and lifts (:meth:`backstroke.replan.Replanner.track`, the same offset
fit the stroke's splices use). Each good frame moves the segment's end — the displaced
stroke's first pose for the descent (position and orientation), the lift's end with the
stroke's end — and the rest of the segment is moved by that change, brought in along a
quintic ramp (:func:`shifted_remainder`, shortened near the segment's end) and checked
against the joint limits and the TCP ceiling. Successive ramps add up instead of restarting
(a restarted 120 ms blend takes in only 14 % of a change per 33 ms frame: the rest piles up
and breaks the acceleration limit within a second of a ±10 mm sway). So the pad lands where
the back is now, not where it was when the frame at home was taken, and the stroke begins
from there (:meth:`~backstroke.replan.Replanner.begin` with the descent's shape).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation

from ..errors import BackstrokeError
from ..replan.config import ReplanConfig
from ..replan.splice import blend_excess, largest_share
from ..robot import UrArm
from .timing import JointTrajectory

__all__ = ["FollowedSegment", "follow_horizon_s", "shifted_remainder"]

F64 = NDArray[np.float64]


#: The shortest ramp a re-aim is brought in over (s): nearer a segment's end it stays fixed.
MIN_RAMP_S = 0.04


def follow_horizon_s(config: ReplanConfig) -> float:
    """How long a re-aim takes to be in full effect (s): the blend the stroke's splices start
    from, at least, and never more than the longest blend the follow lag allows for."""
    return max(config.blend_s, min(config.max_blend_s, 0.12))


def shifted_remainder(
    old: JointTrajectory,
    shift_m: F64,
    now_s: float,
    horizon_s: float,
    robot: UrArm,
    rotvec_rad: F64 | None = None,
) -> JointTrajectory | None:
    """The rest of ``old`` from the first sample at or after ``now_s``, its TCP moved by
    ``shift_m`` ((3,), robot base frame) brought in along a quintic ramp over ``horizon_s``
    (the correction's position, speed and acceleration zero at ``now_s``; in full from then
    on, to the segment's end). Ramps of successive frames add up, so a correction still
    coming in is never restarted. Joints by the analytic IK on the executing branch. None when
    too little of the segment is left for the ramp or no IK follows it."""
    dt = old.dt_s
    i0 = min(max(int(math.ceil((now_s - old.t0_s) / dt - 1e-9)), 0), len(old) - 1)
    m = len(old) - i0
    n_ramp = max(1, int(round(horizon_s / dt)))
    if m < n_ramp + 2:
        return None
    T = robot.fk(np.asarray(old.q_rad[i0:]))
    x = np.minimum(np.arange(m) / n_ramp, 1.0)
    w = x**3 * (10 - 15 * x + 6 * x**2)
    T[:, :3, 3] += w[:, None] * np.asarray(shift_m, dtype=np.float64)[None, :]
    if rotvec_rad is not None:  # the orientation change too, about the TCP, on the same ramp
        dR = Rotation.from_rotvec(w[:, None] * np.asarray(rotvec_rad)[None, :]).as_matrix()
        T[:, :3, :3] = dR @ T[:, :3, :3]
    try:
        q = robot.ik_path(T, old.q_rad[i0])
    except BackstrokeError:
        return None
    q[0] = old.q_rad[i0]  # w = 0 there: the same pose, kept bit for bit
    qd = np.gradient(q, dt, axis=0)
    qdd = np.gradient(qd, dt, axis=0)
    qd[0], qdd[0] = old.qd_rad_s[i0], old.qdd_rad_s2[i0]
    return JointTrajectory(
        old.t0_s + i0 * dt,
        dt,
        q,
        qd,
        qdd,
        np.asarray(old.p[i0:]),
        np.asarray(old.cruise[i0:]),
        old.label,
        old.speed_scale,
        dict(old.tags),
    )


def _spliced(old: JointTrajectory, new: JointTrajectory) -> JointTrajectory:
    """``old`` up to ``new``'s first sample, then ``new``."""
    i0 = int(round((new.t0_s - old.t0_s) / old.dt_s))
    return JointTrajectory(
        old.t0_s,
        old.dt_s,
        np.concatenate([old.q_rad[:i0], new.q_rad]),
        np.concatenate([old.qd_rad_s[:i0], new.qd_rad_s]),
        np.concatenate([old.qdd_rad_s2[:i0], new.qdd_rad_s2]),
        np.concatenate([old.p[:i0], new.p]),
        np.concatenate([old.cruise[:i0], new.cruise]),
        old.label,
        old.speed_scale,
        dict(old.tags),
    )


@dataclass
class FollowedSegment:
    """A descent or a lift being re-aimed at the moving back (see the module doc)."""

    label: str
    """``descend`` or ``lift``."""
    A: F64
    """(4, 4) where the segment started (TCP, robot base frame)."""
    B: F64
    """(4, 4) where it ends now."""
    shape: tuple[float, float]
    """The replanner's shape ``(a_m, b)`` the end ``B`` was aimed by."""
    ref_end_m: F64 | None = None
    """Lift: (3,) the stroke's end for ``shape`` when the lift began (m, robot base frame);
    the lift's end moves by how far that point moves with the back."""
    last_ok_s: float = 0.0
    """When the segment last followed the body: its start or its last re-aim taken (s)."""
    splices: int = 0
    partial: int = 0
    """Of the splices, those that took only a share of the change (the limits)."""
    refused: int = 0
    why: list[str] = field(default_factory=list)
    """Why each refused re-aim was refused (time-stamped)."""

    def target(self, stroke_poses: F64) -> F64:
        """The segment's end for the back whose stroke is ``stroke_poses`` ((N, 4, 4)): the
        stroke's first pose (descent), or the lift's first end moved with the stroke's end."""
        if self.label == "descend" or self.ref_end_m is None:
            return np.asarray(stroke_poses[0], dtype=np.float64).copy()
        B = self._B0.copy()
        B[:3, 3] += np.asarray(stroke_poses[-1][:3, 3]) - self.ref_end_m
        return B

    def __post_init__(self) -> None:
        self._B0 = self.B.copy()

    def follow(
        self,
        current: JointTrajectory,
        shape: tuple[float, float],
        stroke_poses: F64,
        now_s: float,
        robot: UrArm,
        config: ReplanConfig,
    ) -> JointTrajectory | None:
        """``current`` re-aimed at the back of ``shape`` (its stroke ``stroke_poses``) from
        ``now_s`` (:func:`shifted_remainder` over :func:`follow_horizon_s`); None (the segment
        kept, the refusal in :attr:`why`) when too little of it is left, no IK follows it, or
        the re-aimed rest breaks a joint velocity or acceleration limit or the TCP ceiling."""
        B = self.target(stroke_poses)
        shift = B[:3, 3] - self.B[:3, 3]
        rotvec = Rotation.from_matrix(B[:3, :3] @ self.B[:3, :3].T).as_rotvec()
        # near the segment's end the ramp shortens to what is left (the end must be reached)
        left_s = current.t_end_s - now_s - 3 * current.dt_s
        H = min(follow_horizon_s(config), left_s)
        if H < MIN_RAMP_S:
            self.refused += 1
            self.why.append(f"{now_s:.3f} s: the {self.label} ends in {left_s * 1000:.0f} ms")
            return None
        why = "too little of the segment left, or no IK"
        new = None
        over = 0.0  # the excess at the longest ramp, when the whole change breaks the limits
        for _ in range(8):  # a ramp's acceleration falls as 1/H²: lengthen it up to the limit
            new = shifted_remainder(current, shift, now_s, H, robot, rotvec)
            if new is None:
                break
            v, a, tcp = blend_excess(new, H, robot, config.limits, config.max_tcp_speed_mps)
            if max(v, a, tcp) <= 1.0:
                break
            why = (
                f"no ramp up to {config.max_blend_s * 1000:.0f} ms re-aims the {self.label} "
                f"within the limits: joint velocity {v:.2f}x, joint acceleration {a:.2f}x, "
                f"TCP {tcp:.2f}x the ceiling"
            )
            new = None
            H_max = min(config.max_blend_s, left_s)
            if H >= H_max:
                over = max(v, a, tcp)
                break
            H = min(H_max, H * max(1.1, 1.02 * math.sqrt(a), 1.02 * v, 1.02 * tcp))
        share = 1.0
        if new is None and over > 1.0:
            new, share = self._part(current, shift, rotvec, now_s, H, robot, config, over)
        if new is None:
            self.refused += 1
            self.why.append(f"{now_s:.3f} s: {why}")
            return None
        self.splices += 1
        if share < 1.0:
            # a share of the way: the end moves that far, and the shape it is aimed by with it
            self.partial += 1
            B = self.B.copy()
            B[:3, 3] += share * shift
            B[:3, :3] = Rotation.from_rotvec(share * rotvec).as_matrix() @ self.B[:3, :3]
            shape = (
                self.shape[0] + share * (shape[0] - self.shape[0]),
                self.shape[1] + share * (shape[1] - self.shape[1]),
            )
        self.B, self.shape = B, shape
        if share == 1.0:  # a share of the change still lags the body: the stale clock goes on
            self.last_ok_s = now_s
        return _spliced(current, new)

    def _part(
        self,
        current: JointTrajectory,
        shift: F64,
        rotvec: F64,
        now_s: float,
        H: float,
        robot: UrArm,
        config: ReplanConfig,
        over: float,
    ) -> tuple[JointTrajectory | None, float]:
        """The largest share of the re-aim (shift and turn) that the ramp of ``H`` brings in
        within the limits, when all of it breaks them by ``over`` (×)
        (:func:`~backstroke.replan.splice.largest_share`, as the stroke's splices do).
        → (re-aimed rest, share), or (None, 0)."""

        def attempt(f: float) -> tuple[float, JointTrajectory | None]:
            new = shifted_remainder(current, f * shift, now_s, H, robot, f * rotvec)
            if new is None:
                return math.nan, None
            e = max(blend_excess(new, H, robot, config.limits, config.max_tcp_speed_mps))
            return e, (new if e <= 1.0 else None)

        got = largest_share(over, attempt)
        return (None, 0.0) if got is None else (got[1], got[0])

    def lagging_s(
        self, now_s: float, current: JointTrajectory | None, config: ReplanConfig
    ) -> float:
        """How long the segment has gone without following the body (s): since its last
        re-aim, unless so little of it is left that no blend fits any more (its end is then
        fixed, and the stroke's or the next segment's frames take over): 0."""
        if current is None or current.t_end_s - now_s < MIN_RAMP_S + 0.01:
            return 0.0
        return now_s - self.last_ok_s
