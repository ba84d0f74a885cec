"""The temporal filter: the robust per-pixel mean of a still scene's depth frames."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.ndimage import binary_erosion

from backstroke import InputError, Intrinsics, plan_stroke
from backstroke.synthetic import BackShape, D435_848x480, DepthNoise, render_back
from backstroke.temporal import temporal_filter

K = D435_848x480
#: Half the D435's resolution: the same optics, a quarter of the pixels to render.
HALF = Intrinsics(width=424, height=240, fx=213.0, fy=213.0, ppx=212.0, ppy=120.0)


def test_the_mean_of_frames_has_a_root_n_of_the_noise_and_keeps_holes_out() -> None:
    k = HALF
    exact = render_back(k, BackShape(), None)
    frames = [render_back(k, BackShape(), DepthNoise(hole_fraction=0.1), seed=s) for s in range(9)]
    one = frames[0].astype(np.float64) * k.depth_scale
    out = temporal_filter(frames, k, reject_at_1m_m=0.04)  # half the resolution: twice the noise
    assert out.dtype == np.float32 and out.shape == k.shape
    seen = (exact > 0) & (one > 0) & (out > 0)
    e1 = np.std((one - exact)[seen])
    e9 = np.std((out - exact)[seen])
    assert e9 < 0.45 * e1, (e1, e9)  # 1/3 expected; quantisation and holes cost a little
    # a pixel seen by at least half the frames has a depth; holes never pull it towards 0
    count = np.sum(np.stack(frames) > 0, axis=0)
    assert np.all(out[count < 5] == 0)
    # inside the silhouette (its edge has flying pixels in half the frames)
    inner = binary_erosion(exact < 1.0, iterations=2)
    assert np.all(out[(count >= 5) & inner] > 0)
    assert np.abs((out - exact)[seen & inner]).max() < 0.006


def test_outliers_are_rejected_and_rarely_seen_pixels_are_holes() -> None:
    base = np.full(K.shape, 600, dtype=np.uint16)
    frames = [base.copy() for _ in range(5)]
    frames[0][10, 10] = 900  # a flying pixel in one frame
    for f in frames[:3]:
        f[20, 20] = 0  # seen in 2 of 5 frames: below half
    frames[4][30, 30] = 0  # one hole
    out = temporal_filter(np.stack(frames), K)
    assert out[10, 10] == pytest.approx(0.6, abs=1e-6)
    assert out[20, 20] == 0.0
    assert out[30, 30] == pytest.approx(0.6, abs=1e-6)
    assert temporal_filter(frames, K, min_valid_fraction=0.4)[20, 20] == pytest.approx(0.6)
    # metres in, metres out; one frame is itself
    m = base.astype(np.float32) * np.float32(K.depth_scale)
    assert np.array_equal(temporal_filter([m], K), m)


def test_the_filtered_frame_plans_a_closer_surface() -> None:
    back = BackShape(groove_m=0.0)
    frames = [render_back(K, back, DepthNoise(), seed=s) for s in range(8)]
    z = float(back.depth(np.array(0.05), np.array(-0.15)))
    start = (K.fx * 0.05 / z + K.ppx, K.fy * -0.15 / z + K.ppy)
    z = float(back.depth(np.array(0.05), np.array(0.15)))
    end = (K.fx * 0.05 / z + K.ppx, K.fy * 0.15 / z + K.ppy)

    def err(depth: np.ndarray) -> float:
        p = plan_stroke(depth, K, start, end)
        w = p.waypoints_camera
        c = np.sum(p.normals_camera * back.normal(w[:, 0], w[:, 1]), axis=1)
        return float(np.degrees(np.arccos(np.clip(c, -1, 1))).mean())

    assert err(temporal_filter(frames, K)) < 0.7 * err(frames[0])


@pytest.mark.parametrize(
    ("frames", "kwargs", "match"),
    [
        ([], {}, "at least one"),
        (np.zeros((4, 4)), {}, "frames must be"),
        ([np.zeros((4, 4), np.uint16)], {}, "frame 0: depth has shape"),
        ([np.zeros(K.shape, np.int32)], {}, "frame 0: depth dtype"),
        ([np.full(K.shape, np.inf, np.float32)], {}, "infinite"),
        ([np.zeros(K.shape, np.uint16)], {"min_valid_fraction": 0.0}, "min_valid_fraction"),
        ([np.zeros(K.shape, np.uint16)], {"reject_at_1m_m": -1.0}, "reject_at_1m_m"),
    ],
)
def test_bad_input_is_one_line_input_error(frames: object, kwargs: dict, match: str) -> None:
    with pytest.raises(InputError, match=match):
        temporal_filter(frames, K, **kwargs)  # type: ignore[arg-type]
