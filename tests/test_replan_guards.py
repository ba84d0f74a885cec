"""The replanner's guards (issue 13, part 1): timestamps judged against the local clock, the
stale stop on the local clock, the spliced trajectory itself checked against the joint limits
and the TCP speed ceiling (re-timed or refused), an all-NaN frame as a lost back, every
ReplanConfig field validated, every error a BackstrokeError."""

from __future__ import annotations

import math
from typing import Any

import mujoco
import numpy as np
import pytest

from backstroke import BackstrokeError, InputError, UR3e, sim  # noqa: F401  (GL before MuJoCo)
from backstroke.replan import ReplanConfig, Replanner, ReplanResult
from backstroke.sim.clearance import arm_shapes
from backstroke.sim.depth_camera import DepthCamera
from backstroke.sim.scene import build_scene
from backstroke.sim.session import SessionConfig, _stroke_start_end
from backstroke.sim.timing import JointTrajectory

SEED_Q = np.asarray((2.28, -1.91, 2.08, -0.58, 0.75, -2.83))


@pytest.fixture(scope="module", params=["surface", "cubic"])
def parts(request):  # type: ignore[no-untyped-def]
    """The scene's camera frame (arm at home), intrinsics, extrinsics, robot and shapes, and
    the replanning method (every guard holds for both)."""
    scene = build_scene()
    data = mujoco.MjData(scene.model)
    cfg = SessionConfig()
    scene.set_joints(data, np.asarray(cfg.home_q_rad))
    cam = DepthCamera.of_scene(scene)
    start, end = _stroke_start_end(scene, cfg)
    frame = cam.capture(data, seed=0)
    cam.close()
    robot = UR3e(tcp=scene.config.T_flange_tcp)
    return {
        "k": scene.intrinsics(),
        "T": scene.T_base_camera,
        "robot": robot,
        "start": start,
        "end": end,
        "shapes": arm_shapes(scene),
        "depth": frame.depth,
        "home": np.asarray(cfg.home_q_rad),
        "method": request.param,
    }


def _replanner(parts: dict[str, Any], **cfg: Any) -> Replanner:
    rp = Replanner(
        parts["k"],
        parts["T"],
        parts["robot"],
        parts["start"],
        parts["end"],
        ReplanConfig(**{"speed_mps": 0.085, "method": parts["method"], **cfg}),
        arm_shapes=parts["shapes"],
    )
    plan = rp.reference(parts["depth"], 0.0)
    q0 = parts["robot"].ik_path(np.asarray(plan.poses[:1]), SEED_Q)[0]
    rp.begin(0.0, q0)
    return rp


def _shifted(depth: np.ndarray, mm: int) -> np.ndarray:
    """The frame with the whole surface ``mm`` further from the camera (uint16 mm units)."""
    return np.where(depth > 0, depth.astype(np.int32) + mm, 0).astype(np.uint16)


def _peaks(rp: Replanner, tr: JointTrajectory, from_s: float) -> tuple[float, float, float]:
    """(joint velocity / limit, joint acceleration / limit, TCP speed m/s), worst over the
    trajectory from ``from_s``; the TCP speed by finite differences of the FK at the tool."""
    i = tr.index(from_s)
    v = np.max(np.abs(tr.qd_rad_s[i:]) / np.asarray(rp.config.limits.velocity_rad_s))
    a = np.max(np.abs(tr.qdd_rad_s2[i:]) / np.asarray(rp.config.limits.acceleration_rad_s2))
    p = rp.robot.fk(tr.q_rad[i:])[:, :3, 3]
    tcp = float(np.max(np.linalg.norm(np.diff(p, axis=0), axis=1)) / tr.dt_s)
    return float(v), float(a), tcp


def _assert_safe(rp: Replanner, res: ReplanResult, from_s: float) -> None:
    if res.trajectory is None:
        return
    v, a, tcp = _peaks(rp, res.trajectory, from_s)
    assert v <= 1.0 + 1e-9, f"joint velocity {v:.2f}x the limit"
    assert a <= 1.0 + 1e-9, f"joint acceleration {a:.2f}x the limit"
    assert tcp <= rp.config.max_tcp_speed_mps + 1e-9, f"TCP {tcp:.3f} m/s"


def test_an_older_frame_does_not_reset_the_speed_check(parts) -> None:  # type: ignore[no-untyped-def]
    rp = _replanner(parts)
    depth, home = parts["depth"], parts["home"]
    assert rp.update(depth, 0.5, home, now_s=0.5).kind == "replanned"
    old = rp.update(depth, 0.2, home, now_s=0.533)  # taken before the last good frame
    assert old.kind == "timestamp" and old.trajectory is None and not old.stop
    jump = rp.update(_shifted(depth, 12), 0.566, home, now_s=0.566)  # 12 mm in 66 ms
    assert jump.kind == "too_fast" and jump.trajectory is None


@pytest.mark.parametrize(
    ("timestamp", "now", "why"),
    [
        (math.nan, 0.6, "finite"),
        (math.inf, 0.6, "finite"),
        (0.5, 0.6, "after"),  # the last frame's own timestamp, again
        (0.2, 0.6, "after"),  # before it
        (10.6, 0.6, "future"),  # 10 s ahead of the local clock
        (0.52, 0.7, "old"),  # 180 ms behind it
    ],
)
def test_bad_timestamps_are_refused_and_keep_the_plan(parts, timestamp, now, why) -> None:  # type: ignore[no-untyped-def]
    rp = _replanner(parts)
    depth, home = parts["depth"], parts["home"]
    assert rp.update(depth, 0.5, home, now_s=0.5).kind == "replanned"
    res = rp.update(_shifted(depth, 1), timestamp, home, now_s=now)
    assert res.kind == "timestamp" and why in res.reason
    assert res.trajectory is None and not res.stop
    # the speed check still measures from the last good frame
    assert rp.update(_shifted(depth, 12), 0.633, home, now_s=0.633).kind == "too_fast"


def test_a_future_timestamp_does_not_disable_the_stale_stop(parts) -> None:  # type: ignore[no-untyped-def]
    rp = _replanner(parts)
    depth, home = parts["depth"], parts["home"]
    assert rp.update(depth, 0.5, home, now_s=0.5).kind == "replanned"
    assert rp.update(_shifted(depth, 1), 100.0, home, now_s=0.533).kind == "timestamp"
    kinds = [rp.update(None, t, home, now_s=t).kind for t in (0.7, 0.9, 1.01)]
    assert kinds == ["missing", "missing", "stale"]


def test_a_legitimate_small_change_is_spliced_within_the_limits(parts) -> None:  # type: ignore[no-untyped-def]
    rp = _replanner(parts)
    depth, home = parts["depth"], parts["home"]
    t = 1.0  # mid-stroke, at cruise speed
    assert rp.update(depth, t, home, now_s=t).kind == "replanned"
    res = rp.update(_shifted(depth, 1), t + 0.033, home, now_s=t + 0.033)
    assert res.kind == "replanned" and res.trajectory is not None
    _assert_safe(rp, res, t + 0.033)


def test_a_jump_after_a_gap_is_re_timed_or_refused(parts) -> None:  # type: ignore[no-untyped-def]
    rp = _replanner(parts)
    depth, home = parts["depth"], parts["home"]
    t = 1.0
    assert rp.update(depth, t, home, now_s=t).kind == "replanned"
    res = rp.update(_shifted(depth, 12), t + 0.45, home, now_s=t + 0.45)  # allowed by speed
    assert res.kind in ("replanned", "joint_limits")
    _assert_safe(rp, res, t + 0.45)
    if res.trajectory is not None:  # re-timed: a longer blend than the default
        assert res.trajectory.tags["blend_s"] > rp.config.blend_s


def test_every_spliced_trajectory_of_a_frame_sequence_is_within_the_limits(parts) -> None:  # type: ignore[no-untyped-def]
    rp = _replanner(parts, refuse_repeated_frames=False)  # one frame, shifted: it repeats
    depth, home = parts["depth"], parts["home"]
    rng = np.random.default_rng(3)
    t, mm, n_replanned = 0.3, 0, 0
    while t < 2.0:
        mm = int(np.clip(mm + rng.integers(-1, 2), -3, 3))
        res = rp.update(_shifted(depth, mm), t, home, now_s=t)
        _assert_safe(rp, res, t)
        n_replanned += res.kind == "replanned"
        t += 1 / 30
    assert n_replanned > 30, rp.counts


def test_a_steady_drift_faster_than_breathing_is_refused_not_followed(parts) -> None:  # type: ignore[no-untyped-def]
    # 2 mm per frame at 30 Hz (60 mm/s, twice max_surface_speed_mps): each step alone fits
    # in speed x dt + the noise allowance (1 + 1.5 mm), so a check against the last frame
    # only followed it frame by frame until the offset bound; over the window it is refused.
    rp = _replanner(parts)
    depth, home = parts["depth"], parts["home"]
    t = 0.3
    assert rp.update(depth, t, home, now_s=t).kind == "replanned"
    kinds = []
    for i in range(1, 7):
        t = 0.3 + i / 30
        kinds.append(rp.update(_shifted(depth, 2 * i), t, home, now_s=t).kind)
    assert kinds[0] == "replanned" and set(kinds[1:]) == {"too_fast"}, kinds
    assert rp.shape[0] < 0.0025  # the plan stayed where the first step put it
    # a slow drift (1 mm every other frame, 15 mm/s) is still followed
    rp = _replanner(parts, refuse_repeated_frames=False)
    kinds = [rp.update(depth, 0.3, home, now_s=0.3).kind]
    for i in range(1, 13):
        t = 0.3 + i / 30
        kinds.append(rp.update(_shifted(depth, i // 2 + 1), t, home, now_s=t).kind)
    assert set(kinds) == {"replanned"}, kinds


def test_an_all_nan_float_frame_is_a_lost_back(parts) -> None:  # type: ignore[no-untyped-def]
    rp = _replanner(parts)
    nan = np.full(parts["depth"].shape, np.nan, dtype=np.float32)
    res = rp.update(nan, 0.1, parts["home"], now_s=0.1)
    assert res.kind == "back_lost" and res.stop


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("noise_allowance_m", math.nan),
        ("noise_allowance_m", -0.001),
        ("self_filter_margin_m", -0.01),
        ("self_filter_margin_m", math.nan),
        ("band_px", -1),
        ("band_px", 2.5),
        ("band_px", True),
        ("min_inlier_fraction", 2.0),
        ("min_inlier_fraction", 0.0),
        ("min_inlier_fraction", math.nan),
        ("min_points", 3.5),
        ("press_depth_m", math.nan),
        ("guide_offsets_px", (math.nan,)),
        ("guide_offsets_px", "70"),
        ("speed_mps", "0.03"),
        ("speed_mps", 0.3),  # above the TCP ceiling
        ("max_tcp_speed_mps", -1.0),
        ("max_frame_age_s", 0.0),
        ("max_clock_skew_s", -0.001),
        ("max_blend_s", 0.01),  # shorter than blend_s
        ("blend_s", 0.001),  # under one sample
        ("limits", (3.0,) * 6),
        ("method", None),
        ("speed_window_s", 0.0),
        ("speed_window_s", math.inf),
    ],
)
def test_replan_config_validates_every_field(field: str, value: object) -> None:
    with pytest.raises(InputError, match=field):
        ReplanConfig(**{field: value})  # type: ignore[arg-type]


def test_every_replanner_error_is_a_backstroke_error(parts) -> None:  # type: ignore[no-untyped-def]
    rp = _replanner(parts)
    depth, home = parts["depth"], parts["home"]
    bad_calls: list[tuple[Any, ...]] = [
        (depth, "x", home, 0.1),
        (depth, 0.1, home, "x"),
        (depth, 0.1, home, None),
        (depth, True, home, 0.1),
        (depth, 0.1, home[:5], 0.1),
        (depth, 0.1, np.full(6, np.nan), 0.1),
        (depth, 0.1, ["a"] * 6, 0.1),
        (depth, 0.1, None, 0.1),
        ("depth", 0.1, home, 0.1),
        (depth[:10], 0.1, home, 0.1),
        (depth.astype(np.int8), 0.1, home, 0.1),
    ]
    for args in bad_calls:
        with pytest.raises(BackstrokeError):
            rp.update(*args)
    with pytest.raises(BackstrokeError):
        rp.begin(math.nan, home)
    with pytest.raises(BackstrokeError):
        rp.begin(0.0, home[:3])
    with pytest.raises(BackstrokeError):
        rp.reference(depth, math.nan)
    with pytest.raises(BackstrokeError):
        rp.reference(depth, 0.0, q_measured=["x"] * 6)  # type: ignore[arg-type]
    with pytest.raises(BackstrokeError):
        rp.reference("depth", 0.0)  # type: ignore[arg-type]
    with pytest.raises(BackstrokeError):
        rp.revert(1.0, "nothing to take back")
    k, T, robot = parts["k"], parts["T"], parts["robot"]
    for start, end in [
        ((math.nan, 0), (1, 1)),
        ((0, 0), (0, 0)),
        (("a", 0), (1, 1)),
        ((0,), (1, 1)),
    ]:
        with pytest.raises(BackstrokeError):
            Replanner(k, T, robot, start, end)  # type: ignore[arg-type]
    with pytest.raises(BackstrokeError):
        Replanner(k, T, robot, parts["start"], parts["end"], config="cubic")  # type: ignore[arg-type]
    with pytest.raises(BackstrokeError):
        Replanner(None, T, robot, parts["start"], parts["end"])  # type: ignore[arg-type]


def test_revert_takes_back_a_result_the_caller_could_not_follow(parts) -> None:  # type: ignore[no-untyped-def]
    rp = _replanner(parts)
    depth, home = parts["depth"], parts["home"]
    assert rp.update(depth, 0.5, home, now_s=0.5).kind == "replanned"
    before = rp.trajectory
    res = rp.update(_shifted(depth, 1), 0.533, home, now_s=0.533)
    assert res.kind == "replanned" and rp.trajectory is res.trajectory
    late = rp.revert(0.6, "came after its start")
    assert late.kind == "late" and not late.stop and rp.trajectory is before
    with pytest.raises(InputError, match="nothing|no trajectory"):
        rp.revert(0.6, "twice")
    # the stale stop counts from the last plan that was followed (0.5 s), not the reverted one
    assert rp.update(None, 0.99, home, now_s=0.99).kind == "missing"
    assert rp.update(None, 1.01, home, now_s=1.01).kind == "stale"
