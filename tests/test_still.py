"""Planning on averaged frames of a still person, the latest frame of a moving one."""

from __future__ import annotations

import numpy as np
import pytest

from backstroke import InputError, Intrinsics
from backstroke.still import DEFAULT_MAX_MOTION_M, frame_motion_m, plan_depth
from backstroke.synthetic import BackShape, DepthNoise, render_back
from backstroke.temporal import depth_stack_m, temporal_filter

#: Half the D435's resolution (a quarter of the pixels to render).
K = Intrinsics(width=424, height=240, fx=213.0, fy=213.0, ppx=212.0, ppy=120.0)
SIGMA_M = 0.0011  # a D435 at 0.55 m


def _moving(step_m: float, n: int = 8, tilt: bool = False, seed: int = 0) -> list[np.ndarray]:
    """n float frames (m) of the exact back moved by step_m per frame along the view (or, with
    ``tilt``, turning: one side forward, the other back), with Gaussian noise and holes."""
    exact = render_back(K, BackShape(), None)
    on = exact > 0
    rng = np.random.default_rng(seed)
    x = (np.arange(K.width) - K.ppx)[None, :] / (K.width / 2)
    out = []
    for k in range(n):
        shift = step_m * k * (x if tilt else 1.0)
        z = exact + shift + rng.normal(size=exact.shape) * SIGMA_M
        z[~on | (rng.random(exact.shape) < 0.03)] = 0.0
        out.append(z.astype(np.float32))
    return out


def test_one_frame_is_planned_on_as_it_is() -> None:
    frame = render_back(K, BackShape(), DepthNoise(), seed=3)
    got = plan_depth([frame], K)
    assert got.frames_taken == got.frames_used == 1 and not got.moved
    assert got.depth is frame or np.array_equal(got.depth, frame)
    assert got.to_json()["frames_used"] == 1 and got.note == "planned on 1 frame"


def test_still_frames_are_averaged_as_the_temporal_filter_averages_them() -> None:
    frames = [render_back(K, BackShape(), DepthNoise(), seed=s) for s in range(8)]
    got = plan_depth(frames, K)
    assert got.frames_used == 8 and not got.moved
    assert got.motion_m < 0.3 * DEFAULT_MAX_MOTION_M
    assert np.array_equal(got.depth, temporal_filter(frames, K))
    assert got.to_json()["frames_taken"] == 8 and "8 frames averaged" in got.note


@pytest.mark.parametrize("tilt", [False, True])
def test_a_moving_back_falls_back_to_the_latest_frame_and_says_how_far_it_moved(
    tilt: bool,
) -> None:
    frames = _moving(0.0005, tilt=tilt)  # 3.5 mm over 8 frames (at the image's sides: tilt)
    got = plan_depth(frames, K)
    assert got.moved and got.frames_used == 1 and got.frames_taken == 8
    assert got.depth is frames[-1]
    # the largest block: noise lifts the max over the blocks a little; the tilt is largest
    # at the image's sides
    assert (1.5e-3 if tilt else 3.0e-3) < got.motion_m < 4.5e-3, got.motion_m
    doc = got.to_json()
    assert doc["moved"] is True and doc["frames_used"] == 1
    assert "latest frame" in got.note and "mm" in got.note


def test_breathing_slow_motion_is_still_and_the_measure_sees_it() -> None:
    # 0.1 mm a frame: 0.7 mm over 8 frames (quiet breathing at 30 Hz: up to about that)
    frames = _moving(0.0001)
    got = plan_depth(frames, K)
    assert not got.moved and got.frames_used == 8
    assert 0.55e-3 < got.motion_m < 0.95e-3, got.motion_m
    # and a stricter threshold turns the same frames into "moved"
    assert plan_depth(frames, K, max_motion_m=0.0003).moved


def test_flying_pixels_and_a_hand_in_one_frame_are_not_motion() -> None:
    frames = _moving(0.0)
    spoiled = [f.copy() for f in frames]
    spoiled[3][100:140, 180:240] -= 0.15  # a hand passing through one frame
    rng = np.random.default_rng(1)
    mask = rng.random(K.shape) < 0.02
    spoiled[5][mask] = 2.0  # flying pixels towards the wall
    stack = depth_stack_m(spoiled, K)
    motion, se = frame_motion_m(stack)
    assert motion == 0.0 and 0 < se < 2e-4
    assert not plan_depth(spoiled, K).moved


def test_bad_parameters_are_refused_with_one_line() -> None:
    frames = _moving(0.0, n=2)
    with pytest.raises(InputError, match="at least one frame"):
        plan_depth([], K)
    with pytest.raises(InputError, match="max_motion_m"):
        plan_depth(frames, K, max_motion_m=-1.0)
    with pytest.raises(InputError, match="block_px"):
        plan_depth(frames, K, block_px=1)
    with pytest.raises(InputError, match="shape"):
        plan_depth([frames[0], frames[1][:10]], K)
