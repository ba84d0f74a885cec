"""The descent and the lift following a moving body (``sim/follow.py``), and the splice that
adds a change on top of a blend still under way (``replan/splice.py``)."""

from __future__ import annotations

import numpy as np
import pytest

from backstroke import STROKE_SEED_RAD, UR3e
from backstroke.replan import ReplanConfig
from backstroke.replan.splice import splice
from backstroke.sim.follow import FollowedSegment, shifted_remainder
from backstroke.sim.timing import JointTrajectory, time_parametrise


@pytest.fixture(scope="module")
def descent() -> tuple[UR3e, JointTrajectory]:
    """A 40 mm straight descent along the tool axis at 2 cm/s, 500 Hz."""
    robot = UR3e(tcp=None)
    A = robot.fk(np.asarray(STROKE_SEED_RAD))
    f = np.linspace(0.0, 1.0, 41)
    poses = np.repeat(A[None], len(f), axis=0)
    poses[:, :3, 3] += (0.04 * f)[:, None] * A[:3, 2][None, :]
    q = robot.ik_path(poses, np.asarray(STROKE_SEED_RAD))
    return robot, time_parametrise(q, 0.04 * f, 0.02, acceleration=0.1, label="descend")


def test_a_reaim_ramps_the_shift_in_and_keeps_the_motion_continuous(descent) -> None:  # type: ignore[no-untyped-def]
    robot, old = descent
    shift = np.array([0.002, -0.001, 0.003])
    now = old.t0_s + 0.5
    new = shifted_remainder(old, shift, now, 0.12, robot)
    assert new is not None
    i0 = int(round((new.t0_s - old.t0_s) / old.dt_s))
    # where it starts, it is the old trajectory, position, velocity and acceleration
    np.testing.assert_array_equal(new.q_rad[0], old.q_rad[i0])
    np.testing.assert_allclose(new.qd_rad_s[0], old.qd_rad_s[i0], atol=1e-12)
    # after the 120 ms ramp, every pose is the old one moved by the shift (to the end)
    T_old = robot.fk(old.q_rad[i0:])
    T_new = robot.fk(new.q_rad)
    k = int(round(0.12 / old.dt_s))
    moved = T_new[k:, :3, 3] - T_old[k:, :3, 3]
    np.testing.assert_allclose(moved, np.tile(shift, (len(new) - k, 1)), atol=1e-9)
    np.testing.assert_allclose(T_new[:, :3, :3], T_old[:, :3, :3], atol=1e-9)
    # the velocities are the positions' derivative: no step anywhere
    fd = np.gradient(new.q_rad, new.dt_s, axis=0)
    np.testing.assert_allclose(fd[1:-1], new.qd_rad_s[1:-1], atol=1e-6)
    steps = np.abs(np.diff(new.q_rad, axis=0)).max()
    assert steps < 5 * np.abs(np.diff(old.q_rad, axis=0)).max() + 1e-4


def test_successive_reaims_add_up_to_the_last_target(descent) -> None:  # type: ignore[no-untyped-def]
    """Three frames 33 ms apart, each moving the target: the segment ends on the last one
    (ramps add up; none restarted), within the limits."""
    robot, old = descent
    A, B = robot.fk(old.q_rad[0]), robot.fk(old.q_rad[-1])
    seg = FollowedSegment("descend", A, B, (0.0, 0.0), last_ok_s=old.t0_s)
    cfg = ReplanConfig()
    cur = old
    for j, dz in enumerate((0.0004, 0.0009, 0.0013)):
        stroke = np.repeat(B[None], 3, axis=0)
        stroke[:, :3, 3] += dz * B[:3, 2]
        out = seg.follow(cur, (dz, 0.0), stroke, old.t0_s + 0.4 + 0.033 * j, robot, cfg)
        assert out is not None, seg.why
        cur = out
    assert seg.splices == 3 and seg.refused == 0 and seg.shape == (0.0013, 0.0)
    end = robot.fk(cur.q_rad[-1])
    np.testing.assert_allclose(end[:3, 3], B[:3, 3] + 0.0013 * B[:3, 2], atol=1e-9)
    assert cur.t_end_s == pytest.approx(old.t_end_s)
    # too near the end: the segment's end stays (refused, said why)
    assert seg.follow(cur, (0.002, 0.0), stroke, cur.t_end_s - 0.01, robot, cfg) is None
    assert "ends in" in seg.why[-1]
    assert seg.lagging_s(cur.t_end_s - 0.01, cur, cfg) == 0.0


def test_a_reaim_beyond_the_limits_is_taken_in_part(descent) -> None:  # type: ignore[no-untyped-def]
    """A 15 mm jump of the target in the middle of the descent breaks the joint limits on the
    longest ramp (150 ms): a share of it is taken within them, the segment's end moves that
    far, and the segment still counts as lagging (its stale clock is not reset)."""
    robot, old = descent
    A, B = robot.fk(old.q_rad[0]), robot.fk(old.q_rad[-1])
    seg = FollowedSegment("descend", A, B, (0.0, 0.0), last_ok_s=old.t0_s)
    cfg = ReplanConfig(max_blend_s=0.15)
    dz = 0.015
    stroke = np.repeat(B[None], 3, axis=0)
    stroke[:, :3, 3] += dz * B[:3, 2]
    now = old.t0_s + 0.4
    out = seg.follow(old, (dz, 0.0), stroke, now, robot, cfg)
    assert out is not None, seg.why
    assert seg.splices == 1 and seg.partial == 1 and seg.refused == 0
    share = seg.shape[0] / dz
    assert 0.1 <= share < 1.0
    end = robot.fk(out.q_rad[-1])
    np.testing.assert_allclose(end[:3, 3], B[:3, 3] + share * dz * B[:3, 2], atol=1e-9)
    np.testing.assert_allclose(seg.B[:3, 3], end[:3, 3], atol=1e-9)
    # within the limits, and still lagging: the stale clock was not reset
    from backstroke.replan.splice import blend_excess

    rest = _tail(out, int(np.ceil((now - out.t0_s) / out.dt_s - 1e-9)))
    assert max(blend_excess(rest, 0.15, robot, cfg.limits, cfg.max_tcp_speed_mps)) <= 1.0
    # all of it would not have been: that is why only a share was taken
    whole = shifted_remainder(old, dz * B[:3, 2], now, 0.15, robot)
    assert whole is not None
    assert max(blend_excess(whole, 0.15, robot, cfg.limits, cfg.max_tcp_speed_mps)) > 1.0
    assert seg.last_ok_s == old.t0_s
    assert seg.lagging_s(now, out, cfg) == pytest.approx(0.4)


def _traj(offset: float) -> JointTrajectory:
    s = np.linspace(0.0, 0.2, 201)
    q = np.stack([np.sin(3 * s + k) + offset * (1 + s) for k in range(6)], axis=1)
    return time_parametrise(q, s, 0.05, acceleration=0.25)


def _tail(tr: JointTrajectory, i0: int) -> JointTrajectory:
    return JointTrajectory(
        tr.t0_s + i0 * tr.dt_s,
        tr.dt_s,
        tr.q_rad[i0:],
        tr.qd_rad_s[i0:],
        tr.qdd_rad_s2[i0:],
        tr.p[i0:],
        tr.cruise[i0:],
        "stroke",
    )


def test_a_splice_on_a_blend_under_way_adds_its_change_instead_of_restarting() -> None:
    old = _traj(0.0)
    new1 = _tail(_traj(0.01), 700)
    mid = splice(old, new1, 0.15, target=old)
    # 30 ms later, mid-blend, the next frame moves the plan again
    new2 = _tail(_traj(0.02), 715)
    out = splice(mid, new2, 0.15, target=new1)
    i = 15
    np.testing.assert_allclose(out.q_rad[0], mid.q_rad[i], atol=1e-12)
    np.testing.assert_allclose(out.qd_rad_s[0], mid.qd_rad_s[i], atol=1e-12)
    np.testing.assert_allclose(out.qdd_rad_s2[0], mid.qdd_rad_s2[i], atol=1e-12)
    # once both ramps are in, it is the latest plan exactly
    np.testing.assert_allclose(out.q_rad[75:], new2.q_rad[75:], atol=1e-12)
    fd = np.gradient(out.q_rad[:90], out.dt_s, axis=0)
    np.testing.assert_allclose(fd[1:-1], out.qd_rad_s[1:89], atol=2e-3)
