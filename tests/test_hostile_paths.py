"""Hostile paths and arguments to ``plan_stroke`` and ``backstroke plan`` (the outsiders'
audit of this round): a pixel is an ordered pair of real numbers, a closed loop or a path that
doubles back is refused with the reason, a masked depth array is not planned on as if its mask
were not there, ``T_robot_camera`` holds real numbers for every method, and the robot-frame
JSON a plan exports is right-handed, orthonormal and what the plan says."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from _cli import refused as _refused
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import backstroke
from backstroke import BackstrokeError, InputError, plan_stroke
from backstroke.cli import main
from backstroke.synthetic import BackShape, D435_848x480, DepthNoise, render_back

K = D435_848x480
BACK = BackShape(groove_m=0.0)
#: The core's smallest turn radius of a surface path (rust/core/src/surface_stroke.rs).
MIN_TURN_RADIUS_M = 0.01


def _px(x_m: float, y_m: float) -> tuple[float, float]:
    """The pixel that sees the back at camera-frame (x, y) (m)."""
    z = float(BACK.depth(np.array(x_m), np.array(y_m)))
    return (K.fx * x_m / z + K.ppx, K.fy * y_m / z + K.ppy)


@pytest.fixture(scope="module")
def depth() -> np.ndarray:
    return render_back(K, BACK, DepthNoise(), seed=5)


START, END = _px(0.0, -0.15), _px(0.0, 0.15)


@pytest.mark.parametrize("method", ["surface", "cubic", "linear"])
@pytest.mark.parametrize(
    "bad",
    [
        {START[0], START[1]},  # a set: no (u, v) order
        {1.0: 2.0, 3.0: 4.0},  # a dict: its keys
        (True, 200.0),  # a bool is not a pixel coordinate
        np.array([True, False]),
        "ab",
        (1j, 2.0),
        (1.0, 2.0, 3.0),
        None,
    ],
    ids=["set", "dict", "bool", "bool-array", "text", "complex", "three", "none"],
)
def test_a_pixel_is_an_ordered_pair_of_real_numbers(depth, method, bad) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(InputError, match="start must be a pixel"):
        plan_stroke(depth, K, bad, END, method=method)


@pytest.mark.parametrize("method", ["surface", "cubic", "linear"])
def test_a_huge_integer_pixel_is_outside_not_an_overflow(depth, method) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(InputError, match="start pixel .* lies outside"):
        plan_stroke(depth, K, (2**2000, 100), END, method=method)
    with pytest.raises(InputError, match="end pixel .* lies outside"):
        plan_stroke(depth, K, START, (424, -(2**2000)), method=method)


@pytest.mark.parametrize(
    ("via", "match"),
    [
        ({(424.0, 240.0): 1}, "via must be a sequence of pixels"),
        ({(424.0, 240.0)}, "via must be a sequence of pixels"),
        ("424,240", "via must be a sequence of pixels"),
        (None, "via must be a sequence of pixels"),
        ([(424.0, 240.0), (True, 1.0)], r"via\[1\] must be a pixel"),
    ],
)
def test_via_is_an_ordered_sequence_of_pixels(depth, via, match) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(InputError, match=match):
        plan_stroke(depth, K, START, END, via=via)
    if via is not None and not isinstance(via, str):
        with pytest.raises(InputError):  # cubic/linear: checked the same, then refused
            plan_stroke(depth, K, START, END, method="cubic", via=via)


def test_a_closed_loop_is_refused_not_planned_with_nan_tilts(depth) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(InputError, match="a path through via pixels must end at least 2 px"):
        plan_stroke(depth, K, START, START, via=[_px(0.05, 0.0)])
    with pytest.raises(InputError, match="start and end pixels are 0.50 px apart"):
        plan_stroke(depth, K, START, (START[0] + 0.5, START[1]), via=[_px(0.05, 0.0)])


@pytest.mark.parametrize(
    "via",
    [
        [_px(0.0, 0.1), _px(0.0, -0.1)],  # doubles back along the same line
        [_px(0.0, 0.0), _px(0.05, 0.0), _px(0.0, 0.0)],  # out to a via and back
        [_px(0.01 * (-1) ** i, -0.15 + 0.01 * i) for i in range(1, 30)],  # 1 cm zigzag
    ],
    ids=["hairpin", "out-and-back", "zigzag"],
)
def test_a_path_that_doubles_back_is_refused_with_where_and_why(depth, via) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(InputError, match=r"the path turns with a radius of .* m at .* m along it"):
        plan_stroke(depth, K, START, END, via=via)


def _turn_radii_m(plan: backstroke.StrokePlan) -> np.ndarray:
    y = plan.poses[:, :3, 1]
    angle = np.arccos(np.clip(np.sum(y[1:] * y[:-1], axis=1), -1.0, 1.0))
    assert plan.arc_m is not None
    ds = np.diff(plan.arc_m)
    keep = ds >= 0.5 * plan.step_m
    return np.asarray(ds[keep] / np.maximum(angle[keep], 1e-12))


def test_a_corner_and_an_s_curve_still_plan(depth) -> None:  # type: ignore[no-untyped-def]
    corner = plan_stroke(depth, K, START, _px(0.1, 0.0), via=[_px(0.0, 0.0)])
    s_curve = plan_stroke(depth, K, START, END, via=[_px(0.04, -0.07), _px(-0.04, 0.07)])
    for plan in (corner, s_curve):
        assert _turn_radii_m(plan).min() >= MIN_TURN_RADIUS_M


@st.composite
def _paths(draw: st.DrawFn) -> list[tuple[float, float]]:
    """Start, up to 6 vias, end: on the back, anywhere, doubling back or not."""
    n = draw(st.integers(2, 8))
    xy = [(draw(st.floats(-0.12, 0.12)), draw(st.floats(-0.2, 0.2))) for _ in range(n)]
    return [_px(x, y) for x, y in xy]


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(_paths())
def test_random_curved_paths_plan_followable_and_finite_or_refuse(depth, path) -> None:  # type: ignore[no-untyped-def]
    try:
        plan = plan_stroke(depth, K, path[0], path[-1], via=path[1:-1])
    except BackstrokeError as e:
        assert "\n" not in str(e)
        return
    for a in (plan.poses, plan.normals, plan.tilt_rad, plan.roll_rad, plan.s_m, plan.arc_m):
        assert a is not None and np.all(np.isfinite(a))
    assert _turn_radii_m(plan).min() >= MIN_TURN_RADIUS_M * (1 - 1e-9)


@pytest.mark.parametrize("method", ["surface", "cubic", "linear"])
def test_a_masked_depth_array_is_refused_not_planned_through_its_mask(depth, method) -> None:  # type: ignore[no-untyped-def]
    hand = np.ma.masked_array(depth, mask=np.zeros_like(depth, dtype=bool))
    hand.mask[300:318, 380:470] = True  # a hand on the back, masked out by the caller
    with pytest.raises(InputError, match="depth is a masked array"):
        plan_stroke(hand, K, START, END, method=method)
    plan_stroke(hand.filled(0), K, START, END, method=method)  # as the message says


@pytest.mark.parametrize("method", ["surface", "cubic", "linear"])
@pytest.mark.parametrize(
    ("T", "match"),
    [
        (np.eye(4, dtype=bool), "booleans"),
        (np.eye(4, dtype=complex), "complex"),
        (np.full((4, 4), "1"), "text"),
        ([[1, 0, 0, 0], [0, 1, 0]], "4x4 matrix of numbers"),
        (np.diag([1.001, 1.0, 1.0, 1.0]), "not orthonormal"),
        (np.diag([-1.0, 1.0, 1.0, 1.0]), "reflection"),
    ],
)
def test_t_robot_camera_is_checked_alike_by_every_method(depth, method, T, match) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(InputError, match=f"T_robot_camera.*{match}"):
        plan_stroke(depth, K, START, END, method=method, T_robot_camera=T)


def test_cli_refuses_a_closed_loop_and_a_hairpin(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    sample = backstroke.load_sample()
    sample.intrinsics.save(tmp_path / "cam.json")
    np.save(tmp_path / "depth.npy", sample.depth)
    base = ["plan", str(tmp_path / "depth.npy"), "--intrinsics", str(tmp_path / "cam.json")]
    loop = [*base, "--start", "456,111", "--end", "456,111", "--via", "456,300"]
    _refused(capsys, loop, "a closed loop has no start")
    hairpin = [*base, "--start", "456,111", "--end", "456,315", "--via", "456,250"]
    _refused(capsys, [*hairpin, "--via", "456,150"], "the path turns with a radius")


def test_robot_frame_json_poses_are_right_handed_and_match_the_plan(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "plan.json"
    argv = ["plan", "--sample", "--ik", "--via", "430,200", "--press-mm", "3", "--out", str(out)]
    assert main(argv) == 0, capsys.readouterr().err
    doc: dict[str, Any] = json.loads(out.read_text())
    assert doc["frame"] == "robot" and doc["method"] == "surface"
    poses = np.array(doc["poses"])
    R = poses[:, :3, :3]
    assert np.abs(np.einsum("nji,njk->nik", R, R) - np.eye(3)).max() < 1e-9
    assert np.abs(np.linalg.det(R) - 1.0).max() < 1e-9
    assert np.all(poses[:, 3] == [0.0, 0.0, 0.0, 1.0])
    normals, positions = np.array(doc["normals"]), np.array(doc["positions"])
    assert np.abs(R[:, :, 2] + normals).max() < 1e-12  # z inwards along the normal
    assert np.abs(poses[:, :3, 3] - positions).max() < 1e-12
    sample = backstroke.load_sample()
    T = np.asarray(sample.T_robot_camera)
    w = np.array(doc["waypoints_camera"]) @ T[:3, :3].T + T[:3, 3]
    assert np.abs(w - 0.003 * normals - positions).max() < 1e-9  # pressed 3 mm in
    chord = np.diff(positions, axis=0)
    chord /= np.linalg.norm(chord, axis=1, keepdims=True)
    assert np.sum(chord * R[1:, :, 1], axis=1).min() > 0.999  # y along the path
    fk = backstroke.UR3e(tcp=np.asarray(sample.T_flange_tcp)).fk(np.array(doc["joints"]))
    assert np.abs(fk - poses).max() < 1e-9
    assert all(math.isfinite(v) for v in doc["tilt_rad"] + doc["roll_rad"])


def test_a_path_looping_over_the_wall_is_refused_as_too_large_not_solved_for_minutes(
    depth,  # type: ignore[no-untyped-def]
) -> None:
    # start low left, right along the bottom edge, then up to the top left: the surface's
    # box covered the wall behind the person, some 1.7 m x 2.3 m (40 000 coefficients: the
    # solve ran for minutes); the wall, a metre behind the back, no longer widens it, and the
    # path is refused for what it is: most of it is not on the back
    with pytest.raises(backstroke.FitError, match=r"0.9\d+ m stretch without depth data"):
        plan_stroke(depth, K, (76.3, 467.5), (100.0, 100.0), via=[(554.3, 476.3)], band_m=0.057)
    # a path across the wall itself, 3 m long in a ±20 cm band: too large, before any solve
    with pytest.raises(InputError, match=r"B-spline coefficients at knot_m = 0.01 m, more than"):
        plan_stroke(depth, K, (20.0, 20.0), (828.0, 20.0), via=[(424.0, 60.0)], band_m=0.2)


@pytest.mark.parametrize("method", ["surface", "cubic"])
def test_a_frame_in_the_wrong_unit_is_refused_naming_the_unit(depth, method) -> None:  # type: ignore[no-untyped-def]
    start, end = _px(0.03, -0.12), _px(0.03, 0.12)
    metres = np.asarray(depth, dtype=np.float32) * np.float32(K.depth_scale)
    with pytest.raises(InputError, match="read farther .*is it in millimetres"):
        plan_stroke(metres * 1000, K, start, end, method=method)
    raw = np.asarray(depth, dtype=np.uint16) // 100  # a 10 µm scale would be right for it
    with pytest.raises(InputError, match="read nearer .*is depth_scale right"):
        plan_stroke(raw, K, start, end, method=method)
    # A back beyond the range asked for is a fit problem naming the range, not a unit one.
    with pytest.raises(backstroke.FitError, match=r"read farther than the accepted \[0.1, 0.4\] m"):
        plan_stroke(metres, K, start, end, method=method, max_depth_m=0.4)
    # In metres it plans; a frame of holes is a fit problem, not a unit one (named as a frame
    # without any depth, with what to check).
    assert len(plan_stroke(metres, K, start, end, method=method)) > 100
    with pytest.raises(backstroke.FitError, match="holds no depth at all"):
        plan_stroke(np.zeros_like(metres), K, start, end, method=method)


def test_cli_names_a_millimetre_float_frame(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    sample = backstroke.load_sample()
    sample.intrinsics.save(tmp_path / "cam.json")
    mm = np.asarray(sample.depth, dtype=np.float32) * np.float32(
        sample.intrinsics.depth_scale * 1000
    )
    np.save(tmp_path / "depth_mm.npy", mm)
    args = ["plan", str(tmp_path / "depth_mm.npy"), "--intrinsics", str(tmp_path / "cam.json")]
    _refused(capsys, [*args, "--start", "456,111", "--end", "456,315"], "millimetres")


def test_a_path_hugging_the_backs_edge_is_refused_naming_the_side(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    frame = render_back(K, seed=3)
    row = frame[240].astype(np.float64) * K.depth_scale
    edge = next(u for u in range(K.width // 2, K.width - 1) if row[u] < 1.0 < row[u + 1])
    px_per_cm = K.fx / 0.55 / 100.0

    def path(cm: float) -> tuple[tuple[float, float], tuple[float, float]]:
        u = float(edge - cm * px_per_cm)
        return (u, 120.0), (u, 360.0)

    # 2.6 cm inside the silhouette (the wall in the band): planned, within a degree or so
    plan = plan_stroke(frame, K, *path(2.6))
    assert len(plan) > 300
    # 1.3 cm inside: the pad would overhang the back on the image's right
    with pytest.raises(
        backstroke.FitError, match="back ends within 0.015 m of it on the image's right"
    ):
        plan_stroke(frame, K, *path(1.3))
    assert len(plan_stroke(frame, K, *path(1.3), edge_margin_m=0.0)) > 300
    with pytest.raises(InputError, match="edge_margin_m"):
        plan_stroke(frame, K, *path(2.6), edge_margin_m=0.2)  # beyond the ±4 cm band
    K.save(tmp_path / "cam.json")
    np.save(tmp_path / "depth.npy", frame)
    (u, v0), (_, v1) = path(1.3)
    args = ["plan", str(tmp_path / "depth.npy"), "--intrinsics", str(tmp_path / "cam.json")]
    args += ["--start", f"{u},{v0}", "--end", f"{u},{v1}"]
    _refused(capsys, args, "the pad would overhang the back's edge")
    assert main([*args, "--edge-mm", "0", "--out", str(tmp_path / "plan.json")]) == 0


@pytest.mark.parametrize("method", ["surface", "cubic"])
def test_intrinsics_and_units_a_user_could_mistype(depth, method) -> None:  # type: ignore[no-untyped-def]
    """Three inputs the outsiders found: a focal length not in pixels made the surface's band
    ±70,000 px wide and the process died asking for 400 GB; 1 cm depth units (a RealSense can
    be set so) were refused for a wrong reason or planned 8° off; a path on the wall behind
    the person was called noisy without saying where it lay."""
    start, end = _px(0.03, -0.12), _px(0.03, 0.12)
    huge = backstroke.Intrinsics(K.width, K.height, 1e6, 1e6, K.ppx, K.ppy)
    if method == "surface":
        with pytest.raises(InputError, match=r"band_m of 0.04 m is \d+ px .* fx/fy are in pixels"):
            plan_stroke(depth, huge, start, end, method=method)
    metres = np.asarray(depth, dtype=np.float64) * K.depth_scale
    coarse = backstroke.Intrinsics(K.width, K.height, K.fx, K.fy, K.ppx, K.ppy, depth_scale=0.01)
    with pytest.raises(InputError, match=r"depth_scale = 0.01 is invalid: .*coarser than 2.5 mm"):
        plan_stroke(np.round(metres / 0.01).astype(np.uint16), coarse, start, end, method=method)
    fine = backstroke.Intrinsics(K.width, K.height, K.fx, K.fy, K.ppx, K.ppy, depth_scale=0.0025)
    plan = plan_stroke(np.round(metres / 0.0025).astype(np.uint16), fine, start, end, method=method)
    assert len(plan) > 200


def test_a_path_on_the_wall_is_refused_naming_its_depth() -> None:
    sample = backstroke.load_sample()
    with pytest.raises(
        backstroke.FitError, match=r"median depth 1\.\d\d m — is the path on the back"
    ):
        plan_stroke(sample.depth, sample.intrinsics, (600.0, 111.0), (600.0, 315.0))
