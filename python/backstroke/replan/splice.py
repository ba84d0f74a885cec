"""Splicing a re-planned trajectory into the executing one (a quintic blend), and the check
of the spliced trajectory itself: the blend re-timed until it keeps the joint limits and the
TCP ceiling, or refused."""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import TypeVar

import numpy as np
from numpy.typing import NDArray

from .. import _core
from ..errors import InputError
from ..robot import UrArm
from ..sim.timing import JointLimits, JointTrajectory

__all__ = [
    "MIN_SHARE",
    "PART_AIM",
    "PART_TRIES",
    "blend_excess",
    "largest_share",
    "splice",
    "splice_part",
    "splice_within_limits",
]

F64 = NDArray[np.float64]


def _on_sample(old: JointTrajectory, t_s: float) -> int:
    i0 = int(round((t_s - old.t0_s) / old.dt_s))
    if i0 < 0 or abs(old.t0_s + i0 * old.dt_s - t_s) > 1e-9:
        raise InputError("splice: the new trajectory must start on a sample of the old one")
    return i0


_Motion = tuple[F64, F64, F64]


def _rows(tr: JointTrajectory, i0: int) -> _Motion:
    """``tr``'s (q, q̇, q̈) from sample ``i0`` on, C-contiguous (views when they are)."""
    return (
        np.ascontiguousarray(tr.q_rad[i0:]),
        np.ascontiguousarray(tr.qd_rad_s[i0:]),
        np.ascontiguousarray(tr.qdd_rad_s2[i0:]),
    )


def _operands(
    old: JointTrajectory, new: JointTrajectory, target: JointTrajectory | None
) -> tuple[_Motion, _Motion, _Motion | None]:
    """The core's operands: ``old`` (and ``target``, when the blend goes on on top of it)
    from ``new``'s first sample on."""
    if old.dt_s != new.dt_s:
        raise InputError("splice: the new trajectory must start on a sample of the old one")
    i0 = _on_sample(old, new.t0_s)
    tg: _Motion | None = None
    if target is not None and target.dt_s == new.dt_s:
        j0 = _on_sample(target, new.t0_s)
        if len(target) - j0 == len(new) == len(old) - i0:
            tg = _rows(target, j0)
    if i0 >= len(old):  # past its end the old trajectory rests at its last position
        last = len(old) - 1
        o = (old.q_rad[last:], np.zeros((1, 6)), np.zeros((1, 6)))
        return (tuple(np.ascontiguousarray(a) for a in o), _rows(new, 0), tg)  # type: ignore[return-value]
    return _rows(old, i0), _rows(new, 0), tg


def _joined(new: JointTrajectory, arrays: _Motion, tags: dict[str, float]) -> JointTrajectory:
    q, qd, qdd = arrays
    return JointTrajectory(
        new.t0_s, new.dt_s, q, qd, qdd, new.p, new.cruise, new.label, new.speed_scale, tags
    )


def splice(
    old: JointTrajectory,
    new: JointTrajectory,
    blend_s: float,
    target: JointTrajectory | None = None,
) -> JointTrajectory:
    """``old`` until ``new.t0_s``, then a quintic blend into ``new`` over ``blend_s``.

    ``new`` must start on one of ``old``'s samples. At the splice the blend weight and its
    first two derivatives are zero, so position, velocity and acceleration are continuous.

    ``target``: the plan ``old`` is still blending into (the last ``new`` spliced, before its
    blend), ending with ``old`` and ``new``. Then the change ``new − target`` is ramped in on
    top of ``old`` (``old + w·(new − target)``), so a blend still under way goes on instead
    of being restarted: restarted on every frame, a blend longer than the frame period takes
    in only part of each change and the rest piles up (a 150 ms blend at 30 fps: 7 %).
    In the core (``_core.splice_blend``)."""
    o, n, tg = _operands(old, new, target)
    return _joined(new, _core.splice_blend(o, n, tg, new.dt_s, blend_s), dict(new.tags))


def _limits(limits: JointLimits) -> tuple[F64, F64]:
    return (
        np.asarray(limits.velocity_rad_s, dtype=np.float64),
        np.asarray(limits.acceleration_rad_s2, dtype=np.float64),
    )


def blend_excess(
    tr: JointTrajectory,
    blend_s: float,
    robot: UrArm,
    limits: JointLimits,
    max_tcp_speed_mps: float,
) -> tuple[float, float, float]:
    """How far the blend window (the first ``blend_s`` of the spliced ``tr``, plus one sample)
    is over the limits: (joint velocity / limit, joint acceleration / limit, TCP speed /
    ceiling), worst sample; ≤ 1 each is within them. Velocities and accelerations are the
    blend's own (analytic); the TCP speed is from the FK at the tool, sample to sample.
    In the core (``_core.blend_excess``)."""
    v, a = _limits(limits)
    return _core.blend_excess(
        _rows(tr, 0), tr.dt_s, blend_s, robot._kin, v, a, float(max_tcp_speed_mps)
    )


def splice_within_limits(
    old: JointTrajectory,
    new: JointTrajectory,
    blend_s: float,
    max_blend_s: float,
    robot: UrArm,
    limits: JointLimits,
    max_tcp_speed_mps: float,
    target: JointTrajectory | None = None,
) -> tuple[JointTrajectory | None, str]:
    """:func:`splice` with the shortest blend from ``blend_s`` up to ``max_blend_s`` whose
    window keeps the joint velocity and acceleration limits and the TCP speed ceiling
    (:func:`blend_excess`; ``new`` itself must already keep them). → (spliced trajectory with
    ``tags["blend_s"]``, "") or (None, why not). A quintic blend's acceleration falls as
    1/T² and its speed as 1/T, so each retry lengthens the blend by the root of the excess.
    One core call (``_core.splice_within_limits``): each try evaluates only the blend
    window, the whole trajectory is built once for the blend that passes."""
    o, n, tg = _operands(old, new, target)
    vl, al = _limits(limits)
    kind, arrays, seconds, (v, a, tcp) = _core.splice_within_limits(
        o, n, tg, new.dt_s, blend_s, max_blend_s, robot._kin, vl, al, float(max_tcp_speed_mps)
    )
    if kind == "spliced" and arrays is not None:
        return _joined(new, arrays, {**new.tags, "blend_s": seconds}), ""
    if kind == "no_room":
        return None, (
            f"{seconds * 1000:.0f} ms of the stroke left: no room for a "
            f"{blend_s * 1000:.0f} ms blend"
        )
    return None, (
        f"no blend up to {seconds * 1000:.0f} ms keeps the limits: joint velocity "
        f"{v:.2f}x, joint acceleration {a:.2f}x the limit, TCP {tcp * max_tcp_speed_mps:.3f} "
        f"m/s (ceiling {max_tcp_speed_mps:g})"
    )


#: Secant steps :func:`largest_share` takes after the whole change: the excess is nearly
#: affine in the share taken (a blend's velocity and acceleration are linear in it).
PART_TRIES = 5

#: The excess :func:`largest_share` aims at: a little inside the limits, so that the
#: secant's step lands within them.
PART_AIM = 0.98

#: The smallest share :func:`largest_share` takes: less is as good as none.
MIN_SHARE = 0.1

_T = TypeVar("_T")


def largest_share(
    excess_whole: float, attempt: Callable[[float], tuple[float, _T | None]]
) -> tuple[float, _T] | None:
    """The largest share ``f`` of a change whose whole breaks the limits by ``excess_whole``
    (×, > 1) that keeps them: ``attempt(f)`` → (its excess, its result when the excess is
    ≤ 1 else None; a NaN excess gives up). Secant steps on the excess (:data:`PART_TRIES`,
    aiming at :data:`PART_AIM`), each at most 0.9 of the last share tried. → (f, result), or
    None when no share of at least :data:`MIN_SHARE` is found."""
    f_prev, e_prev = 1.0, excess_whole
    f = PART_AIM / excess_whole
    for _ in range(PART_TRIES):
        if f < MIN_SHARE:
            return None
        e, result = attempt(f)
        if result is not None:
            return f, result
        if not math.isfinite(e):
            return None
        slope = (e_prev - e) / (f_prev - f) if f_prev != f else 0.0
        f_prev, e_prev = f, e
        f = f - (e - PART_AIM) / slope if slope > 0.0 else 0.5 * f
        f = min(max(f, 0.0), 0.9 * f_prev)
    return None


def splice_part(
    old: JointTrajectory,
    new: JointTrajectory,
    blend_s: float,
    robot: UrArm,
    limits: JointLimits,
    max_tcp_speed_mps: float,
    target: JointTrajectory | None = None,
) -> tuple[JointTrajectory, JointTrajectory, float] | None:
    """When no blend up to ``blend_s`` takes in all of the change ``new − target`` (or
    ``new − old``) within the limits: the largest share ``f`` of it that one blend of
    ``blend_s`` does take in (:func:`largest_share`). → (spliced trajectory, the partial
    plan ``target + f·(new − target)`` that the next splice goes on from, ``f``), or None
    when not even :data:`MIN_SHARE` of it fits (or there is no room for the blend). The
    partial plan is a convex combination of two trajectories that keep the joint velocity
    and acceleration limits, so it keeps them too; in position it lies between them, a share
    ``f`` of the way (to first order in the change, which is millimetres).

    A share of the change, not all of it: the pad moves towards where the back is as fast as
    the limits let it, instead of staying on the old plan until a frame's change happens to
    fit; the caller decides how long it may go on lagging."""
    o, n, tg = _operands(old, new, target)
    base = tg if tg is not None else o
    if len(base[0]) != len(n[0]):
        return None
    vl, al = _limits(limits)

    def attempt(f: float) -> tuple[float, tuple[_Motion, _Motion] | None]:
        part: _Motion = (
            np.ascontiguousarray(base[0] + f * (n[0] - base[0])),
            np.ascontiguousarray(base[1] + f * (n[1] - base[1])),
            np.ascontiguousarray(base[2] + f * (n[2] - base[2])),
        )
        kind, arrays, _s, excess = _core.splice_within_limits(
            o, part, tg, new.dt_s, blend_s, blend_s, robot._kin, vl, al, float(max_tcp_speed_mps)
        )
        if kind == "no_room":
            return math.nan, None
        return max(excess), (None if arrays is None else (arrays, part))

    e1, whole = attempt(1.0)
    if whole is not None:  # after all, all of it fits in one blend
        tags = {**new.tags, "blend_s": float(blend_s), "share": 1.0}
        return _joined(new, whole[0], tags), new, 1.0
    if not math.isfinite(e1):  # no room for the blend
        return None
    got = largest_share(e1, attempt)
    if got is None:
        return None
    f, (arrays, part) = got
    tags = {**new.tags, "blend_s": float(blend_s), "share": f}
    return _joined(new, arrays, tags), _joined(new, part, dict(new.tags)), f
