"""The surface plan does not depend on how the camera is rolled about its optical axis or on
which end the stroke starts from: the same back and the same pixels give the same poses."""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np
import pytest

import backstroke
from backstroke.synthetic import D435_848x480, render_back

START_PX, END_PX = (430.0, 110.0), (445.0, 370.0)


def _angles_deg(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.degrees(np.arccos(np.clip((a * b).sum(axis=1), -1.0, 1.0)))


def _rolled(depth: np.ndarray, k: backstroke.Intrinsics, quarter_turns: int) -> tuple[Any, ...]:
    """The frame, intrinsics and pixel map of the same camera rolled by 90° steps, and the map
    of its camera-frame vectors back into the unrolled camera's frame."""
    w, h = k.width, k.height
    if quarter_turns == 2:
        k2 = dataclasses.replace(k, ppx=w - 1 - k.ppx, ppy=h - 1 - k.ppy)

        def px(p: tuple[float, float]) -> tuple[float, float]:
            return (w - 1 - p[0], h - 1 - p[1])

        return depth[::-1, ::-1].copy(), k2, px, lambda v: v * np.array([-1.0, -1.0, 1.0])
    assert quarter_turns == 1
    k2 = dataclasses.replace(k, width=h, height=w, fx=k.fy, fy=k.fx, ppx=h - 1 - k.ppy, ppy=k.ppx)

    def px1(p: tuple[float, float]) -> tuple[float, float]:
        return (h - 1 - p[1], p[0])

    return (
        np.ascontiguousarray(depth[::-1, :].T),
        k2,
        px1,
        lambda v: np.stack([v[:, 1], -v[:, 0], v[:, 2]], axis=1),
    )


@pytest.mark.parametrize("quarter_turns", [1, 2])
def test_a_rolled_camera_plans_the_same_stroke(quarter_turns: int) -> None:
    k = D435_848x480
    depth = render_back(k, seed=3)
    plan = backstroke.plan_stroke(depth, k, START_PX, END_PX)
    d2, k2, px, back = _rolled(depth, k, quarter_turns)
    rolled = backstroke.plan_stroke(d2, k2, px(START_PX), px(END_PX))
    assert len(rolled.normals_camera) == len(plan.normals_camera)
    assert rolled.n_points == plan.n_points
    # The same pixels: the lattice's, and those it passed over (the band's footprint), which
    # the fit takes in the image's row order. A rolled image orders them otherwise, and the
    # robust scale's subsample and the sums' rounding follow: 0.003–0.005° (the lattice's own
    # samples alone agreed to 1e-6°), a hundredth of one frame's noise error.
    assert _angles_deg(back(rolled.normals_camera), plan.normals_camera).max() < 0.02
    np.testing.assert_allclose(back(rolled.waypoints_camera), plan.waypoints_camera, atol=2e-6)


def _at_arc(plan: backstroke.StrokePlan, arc_m: np.ndarray, values: np.ndarray) -> np.ndarray:
    """``values`` of the reversed ``plan`` (one row per waypoint) at the forward arc lengths."""
    back_arc = plan.arc_m[-1] - plan.arc_m
    order = np.argsort(back_arc)
    return np.stack([np.interp(arc_m, back_arc[order], values[order, i]) for i in range(3)], axis=1)


@pytest.mark.parametrize(("noise", "max_deg"), [(None, 0.05), ("d435", 0.5)])
def test_a_reversed_stroke_runs_the_same_path_back(noise: str | None, max_deg: float) -> None:
    # Exact depth: the same surface both ways (the bins' grid follows the path's direction,
    # so the two fits bin the samples differently: 0.016° apart at most). One D435 frame: the
    # two fits of the same noise differ by about a quarter of its own error (0.1° mean).
    k = D435_848x480
    depth = render_back(k, noise=None) if noise is None else render_back(k, seed=4)
    forward = backstroke.plan_stroke(depth, k, START_PX, END_PX)
    backward = backstroke.plan_stroke(depth, k, END_PX, START_PX)
    assert abs(forward.arc_m[-1] - backward.arc_m[-1]) < 1e-4
    normals = _at_arc(backward, forward.arc_m, backward.normals_camera)
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    positions = _at_arc(backward, forward.arc_m, backward.waypoints_camera)
    inner = slice(2, -2)
    assert np.linalg.norm(forward.waypoints_camera - positions, axis=1)[inner].max() < 1e-4
    assert _angles_deg(forward.normals_camera, normals)[inner].max() < max_deg
