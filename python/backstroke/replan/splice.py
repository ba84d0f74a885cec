"""Splicing a re-planned trajectory into the executing one (a quintic blend), and the check
of the spliced trajectory itself: the blend re-timed until it keeps the joint limits and the
TCP ceiling, or refused."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from .. import _core
from ..errors import InputError
from ..robot import UrArm
from ..sim.timing import JointLimits, JointTrajectory

__all__ = ["blend_excess", "splice", "splice_within_limits"]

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
