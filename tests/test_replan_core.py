"""The replanner's per-frame work in the core: the link poses of the self-filter, the splice
with its blend check and the re-timing with its limit check, against NumPy references of the
same formulas."""

from __future__ import annotations

import numpy as np
import pytest

from backstroke import _core
from backstroke.arm_shapes import ArmShapes
from backstroke.camera import Intrinsics
from backstroke.errors import BackstrokeError
from backstroke.replan import ReplanConfig, Replanner
from backstroke.replan.splice import blend_excess, splice, splice_part, splice_within_limits
from backstroke.robot import UR3e
from backstroke.sim.timing import JointLimits, JointTrajectory

DT = 0.002


def _traj(t0: float, q: np.ndarray) -> JointTrajectory:
    qd = np.gradient(q, DT, axis=0)
    qdd = np.gradient(qd, DT, axis=0)
    m = len(q)
    return JointTrajectory(t0, DT, q, qd, qdd, np.arange(m) * 1e-3, np.ones(m, bool), "stroke")


def _numpy_splice(old, new, target, blend_s):  # type: ignore[no-untyped-def]
    """The quintic blend written out in NumPy (the formula of ``splice``'s docstring)."""
    i0 = int(round((new.t0_s - old.t0_s) / DT))
    m = len(new)
    nb = min(max(1, int(round(blend_s / DT))), m)
    x = np.minimum(np.arange(m) / nb, 1.0)[:, None]
    T = nb * DT
    w = x**3 * (10 - 15 * x + 6 * x**2)
    wd = np.where(x < 1, 30 * x**2 * (1 - x) ** 2 / T, 0.0)
    wdd = np.where(x < 1, 60 * x * (1 - x) * (1 - 2 * x) / T**2, 0.0)
    if target is None:
        base = (old.q_rad[i0:], old.qd_rad_s[i0:], old.qdd_rad_s2[i0:])
        dq, dqd = new.q_rad - base[0], new.qd_rad_s - base[1]
        return (
            base[0] + w * dq,
            base[1] + w * dqd + wd * dq,
            base[2] + w * (new.qdd_rad_s2 - base[2]) + 2 * wd * dqd + wdd * dq,
        )
    j0 = int(round((new.t0_s - target.t0_s) / DT))
    dq = new.q_rad - target.q_rad[j0:]
    dqd = new.qd_rad_s - target.qd_rad_s[j0:]
    dqdd = new.qdd_rad_s2 - target.qdd_rad_s2[j0:]
    return (
        old.q_rad[i0:] + w * dq,
        old.qd_rad_s[i0:] + w * dqd + wd * dq,
        old.qdd_rad_s2[i0:] + w * dqdd + 2 * wd * dqd + wdd * dq,
    )


@pytest.mark.parametrize("superposed", [False, True])
def test_core_splice_equals_the_formula_and_its_check_the_fk(superposed: bool) -> None:
    rng = np.random.default_rng(3)
    robot, limits = UR3e(), JointLimits()
    base = np.array([0.0, -1.2, 1.2, -1.5, -1.57, 0.0])
    t = np.arange(400)[:, None] * DT
    old = _traj(0.0, base + 0.2 * np.sin(t * rng.uniform(0.5, 2, 6)))
    new = _traj(
        50 * DT, base + rng.normal(0, 2e-3, 6) + 0.2 * np.sin((t[50:]) * rng.uniform(0.5, 2, 6))
    )
    target = _traj(0.0, old.q_rad + 1e-3) if superposed else None
    for blend_s in (0.01, 0.06, 0.2):
        got = splice(old, new, blend_s, target)
        want = _numpy_splice(old, new, target, blend_s)
        for a, b in zip((got.q_rad, got.qd_rad_s, got.qdd_rad_s2), want, strict=True):
            np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-12)
        # the excess: joint rates over the limits, TCP speed from the FK, window + 1 sample
        nb = int(round(blend_s / DT)) + 2
        p = robot.fk(got.q_rad[:nb])[:, :3, 3]
        tcp = np.max(np.linalg.norm(np.diff(p, axis=0), axis=1)) / DT / 0.25
        v = np.max(np.abs(got.qd_rad_s[:nb]) / np.asarray(limits.velocity_rad_s))
        a = np.max(np.abs(got.qdd_rad_s2[:nb]) / np.asarray(limits.acceleration_rad_s2))
        np.testing.assert_allclose(blend_excess(got, blend_s, robot, limits, 0.25), (v, a, tcp))
    # the search returns the shortest blend that passes, checked as blend_excess checks it
    tr, why = splice_within_limits(old, new, 0.06, 0.5, robot, limits, 0.25, target)
    if tr is None:
        assert "no blend up to 500 ms" in why
    else:
        assert max(blend_excess(tr, tr.tags["blend_s"], robot, limits, 0.25)) <= 1.0
    short = _traj(old.t_end_s - 5 * DT, old.q_rad[-6:])
    tr, why = splice_within_limits(old, short, 0.06, 0.5, robot, limits, 0.25)
    assert tr is None and why == "10 ms of the stroke left: no room for a 60 ms blend"


@pytest.mark.parametrize("superposed", [False, True])
def test_a_change_too_large_for_the_blend_is_taken_in_part(superposed: bool) -> None:
    """A 20 mrad elbow change in a 150 ms quintic blend needs 5.1 rad/s², past the elbow's
    3.14: the whole change is refused, the largest share that keeps the limits is taken, and
    the partial plan lies that share of the way from the old plan to the new one."""
    robot, limits = UR3e(), JointLimits()
    base = np.array([0.0, -1.2, 1.2, -1.5, -1.57, 0.0])
    t = np.arange(400)[:, None] * DT
    old = _traj(0.0, base + 0.01 * np.sin(t))
    dq = np.array([0.0, 0.0, 0.02, 0.0, 0.0, 0.0])
    target = _traj(0.0, old.q_rad + 1e-4) if superposed else None
    ref = target if target is not None else old
    new = _traj(50 * DT, ref.q_rad[50:] + dq)
    whole, why = splice_within_limits(old, new, 0.06, 0.15, robot, limits, 0.25, target)
    assert whole is None and "joint acceleration" in why
    got = splice_part(old, new, 0.15, robot, limits, 0.25, target)
    assert got is not None
    tr, part, share = got
    assert 0.3 < share < 0.75  # the blend's own acceleration: 3.14 / 5.1 = 0.61 of the change
    assert max(blend_excess(tr, 0.15, robot, limits, 0.25)) <= 1.0
    assert tr.tags["share"] == share and tr.tags["blend_s"] == 0.15
    np.testing.assert_allclose(part.q_rad, ref.q_rad[50:] + share * dq, atol=1e-12)
    # continuous at the splice, and past the blend the old plan moved by the share taken
    np.testing.assert_allclose(tr.q_rad[0], old.q_rad[50], atol=1e-12)
    np.testing.assert_allclose(tr.q_rad[-1], old.q_rad[-1] + share * dq, atol=1e-9)
    # more would break the limit: the share is within a few per cent of the largest
    more = _traj(50 * DT, ref.q_rad[50:] + 1.06 * share * dq)
    assert splice_within_limits(old, more, 0.15, 0.15, robot, limits, 0.25, target)[0] is None
    # a change so large that not a tenth of it fits, and no room for the blend: None
    huge = _traj(50 * DT, ref.q_rad[50:] + 20 * dq)
    assert splice_part(old, huge, 0.15, robot, limits, 0.25, target) is None
    late = _traj(old.t_end_s - 5 * DT, ref.q_rad[-6:] + dq)
    assert splice_part(old, late, 0.15, robot, limits, 0.25, target) is None


def test_core_retiming_keeps_the_limits_or_refuses() -> None:
    knots = np.linspace(0.0, 0.2, 50)
    q = np.cumsum(np.full((50, 6), 2e-3), axis=0)
    p = np.linspace(0.01, 0.19, 300)
    pd, pdd = np.full(300, 0.03), np.zeros(300)
    out = _core.resample_within_limits(knots, q, p, pd, pdd, 0.0, 1.0, np.full(6, 3.0), np.ones(6))
    assert out is not None
    ref = _core.resample_path(knots, q, p, pd, pdd)
    for a, b in zip(out, ref, strict=True):
        np.testing.assert_allclose(a, b, rtol=1e-13, atol=1e-15)
    # dq/da = 0.1 rad/m at 0.03 m/s: 3 mrad/s; a limit just below refuses the whole path
    slow = np.full(6, 0.0029)
    assert _core.resample_within_limits(knots, q, p, pd, pdd, 0.0, 1.0, slow, np.ones(6)) is None
    with pytest.raises(BackstrokeError):
        _core.resample_within_limits(knots, q, p, pd, pdd, np.nan, 1.0, np.full(6, 3.0), np.ones(6))


def test_core_link_poses_equal_arm_shapes() -> None:
    shapes = ArmShapes.from_urdf()
    k = Intrinsics(width=848, height=480, fx=430.0, fy=430.0, ppx=424.0, ppy=240.0)
    rp = Replanner(
        k, np.eye(4), UR3e(), (100.0, 100.0), (100.0, 300.0), ReplanConfig(), arm_shapes=shapes
    )
    rng = np.random.default_rng(0)
    for q in rng.uniform(-3.0, 3.0, (50, 6)):
        np.testing.assert_allclose(rp._link_poses(q), shapes.link_poses(q), atol=1e-14)
