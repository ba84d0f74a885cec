"""The back as a surface (``method="surface"``, the default): accuracy against the true
normal, curved paths through via pixels, robustness, refusals and property tests."""

from __future__ import annotations

import math
import os
import types

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import backstroke
from backstroke import BackstrokeError, FitError, InputError, plan_stroke
from backstroke.synthetic import BackShape, D435_848x480, DepthNoise, render_back

K = D435_848x480
#: No spine groove: its 3 mm notch is sharper than a 4 cm pad can follow.
SMOOTH = BackShape(groove_m=0.0)


def _angles_deg(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.degrees(np.arccos(np.clip(np.sum(a * b, axis=1), -1.0, 1.0)))


def _pixel(x_m: float, y_m: float, back: BackShape = SMOOTH) -> tuple[float, float]:
    """The pixel that sees the back at camera-frame (x, y) (m)."""
    z = float(back.depth(np.array(x_m), np.array(y_m)))
    return (K.fx * x_m / z + K.ppx, K.fy * y_m / z + K.ppy)


@pytest.fixture(scope="module")
def exact() -> np.ndarray:
    return render_back(K, SMOOTH, None)


@pytest.fixture(scope="module")
def noisy() -> np.ndarray:
    return render_back(K, SMOOTH, DepthNoise(), seed=3)


def test_noise_free_normals_equal_the_true_normals_to_a_tenth_of_a_degree(exact):
    # 1.5 cm knots: at the default 2 cm the lumbar hollow's 6 cm bump costs up to 0.105°
    for start, end in [
        (_pixel(0.0, -0.17), _pixel(0.0, 0.17)),  # along the spine, 34 cm
        (_pixel(0.05, -0.17), _pixel(0.05, 0.17)),  # beside it
        (_pixel(-0.12, -0.1), _pixel(0.12, -0.1)),  # across the upper back
    ]:
        plan = plan_stroke(exact, K, start, end, pad_radius_m=0.0, knot_m=0.015)
        w = plan.waypoints_camera
        err = _angles_deg(plan.normals_camera, SMOOTH.normal(w[:, 0], w[:, 1]))
        assert err.max() < 0.1, f"{err.max():.3f} deg"
        assert np.abs(w[:, 2] - SMOOTH.depth(w[:, 0], w[:, 1])).max() < 1e-4


def test_a_frame_far_noisier_than_a_d435_is_followed_or_refused_as_noise():
    """4× a D435's stereo noise with 30 % holes split the back into fragments at the fixed
    1 cm cut and was refused as "the stroke's end lies 0.04 m beyond the last valid depth
    sample" — a wrong reason: the cut now follows the frame's own noise, and the plan stays
    near the true normal. 8× is refused as too noisy, naming the residual scale."""
    start, end = _pixel(0.05, -0.15), _pixel(0.05, 0.15)
    four = render_back(K, SMOOTH, DepthNoise(subpixel=0.32, hole_fraction=0.3), seed=1)
    plan = plan_stroke(four, K, start, end)
    w = plan.waypoints_camera
    err = _angles_deg(plan.normals_camera, SMOOTH.normal(w[:, 0], w[:, 1]))
    assert err.mean() < 1.5 and err.max() < 3.0, (err.mean(), err.max())
    assert 0.003 < plan.fit_rms_m < 0.005
    eight = render_back(K, SMOOTH, DepthNoise(subpixel=0.64), seed=1)
    with pytest.raises(
        FitError, match=r"too noisy .* residual scale is [6-9]\.\d mm \(at most 5\.0"
    ):
        plan_stroke(eight, K, start, end)
    assert len(plan_stroke(eight, K, start, end, max_noise_m=0.0)) > 250  # the check off
    with pytest.raises(FitError, match="at most 3.0 mm"):
        plan_stroke(four, K, start, end, max_noise_m=0.003)
    with pytest.raises(InputError, match="max_noise_m"):
        plan_stroke(four, K, start, end, max_noise_m=-1.0)


def test_noisy_beside_the_spine_the_surface_rolls_and_beats_the_cubic(noisy):
    start, end = _pixel(0.05, -0.17), _pixel(0.05, 0.17)
    surf = plan_stroke(noisy, K, start, end)
    cubic = plan_stroke(noisy, K, start, end, method="cubic", band_px=2)
    truth = lambda p: SMOOTH.normal(p.waypoints_camera[:, 0], p.waypoints_camera[:, 1])  # noqa: E731
    e_s = _angles_deg(surf.normals_camera, truth(surf))
    e_c = _angles_deg(cubic.normals_camera, truth(cubic))
    assert e_s.mean() < 0.5 and e_s.max() < 2.0, (e_s.mean(), e_s.max())
    assert e_s.mean() < e_c.mean() / 3
    # the back slopes sideways 5 cm off the spine: the tool rolls with it (10° here)
    assert np.degrees(np.median(surf.roll_rad)) == pytest.approx(10.2, abs=1.0)
    assert np.all(cubic.roll_rad == 0.0)


def test_waypoints_every_step_of_arc_length_and_poses_are_consistent(noisy):
    start, end = _pixel(0.0, -0.15), _pixel(0.0, 0.15)
    plan = plan_stroke(noisy, K, start, end, press_depth_m=0.003, step_m=0.002)
    d = np.linalg.norm(np.diff(plan.waypoints_camera, axis=0), axis=1)
    assert d.max() <= 0.002 + 1e-5 and d[:-1].min() > 0.002 * 0.97
    assert np.allclose(np.diff(plan.arc_m)[:-1], 0.002)
    R = plan.poses[:, :3, :3]
    assert np.allclose(R @ R.transpose(0, 2, 1), np.eye(3), atol=1e-9)
    assert np.allclose(np.linalg.det(R), 1.0)
    assert np.allclose(R[:, :, 2], -plan.normals_camera, atol=1e-12)
    # y along the path, in the tangent plane
    assert np.all(np.sum(R[:, :, 1] * plan.normals_camera, axis=1) < 1e-9)
    chord = np.gradient(plan.waypoints_camera, axis=0)
    assert np.all(np.sum(R[:, :, 1] * chord, axis=1) > 0)
    pressed = plan.waypoints_camera - 0.003 * plan.normals_camera
    assert np.allclose(plan.positions, pressed, atol=1e-12)
    assert plan.method == "surface" and len(plan.tilt_rad) == len(plan) == len(plan.roll_rad)


def test_via_pixels_make_a_smooth_curve_through_them(noisy):
    start, via, end = _pixel(0.0, -0.15), _pixel(0.04, 0.0), _pixel(0.0, 0.15)
    plan = plan_stroke(noisy, K, start, end, via=[via])
    uv = plan.waypoints_camera[:, :2] / plan.waypoints_camera[:, 2:] * K.fx + [K.ppx, K.ppy]
    assert np.min(np.linalg.norm(uv - via, axis=1)) < 0.6
    assert np.linalg.norm(uv[0] - start) < 0.5 and np.linalg.norm(uv[-1] - end) < 0.5
    # smooth: the tangent turns by well under a degree per millimetre
    t = np.diff(plan.waypoints_camera, axis=0)
    t /= np.linalg.norm(t, axis=1, keepdims=True)
    assert _angles_deg(t[1:-1], t[2:]).max() < 1.0
    doc = plan.to_json()
    assert doc["method"] == "surface" and doc["via_px"] == [list(via)]
    assert len(doc["normals"]) == len(doc["roll_rad"]) == len(plan)


def test_robot_frame_poses_are_the_camera_poses_moved(noisy):
    start, end = _pixel(0.0, -0.1), _pixel(0.0, 0.1)
    T = np.eye(4)
    T[:3, :3] = [[0, 0, 1], [-1, 0, 0], [0, -1, 0]]
    T[:3, 3] = [0.4, 0.1, 0.9]
    cam = plan_stroke(noisy, K, start, end)
    rob = plan_stroke(noisy, K, start, end, T_robot_camera=T)
    assert rob.frame == "robot" and np.allclose(rob.poses, T @ cam.poses, atol=1e-12)
    assert np.allclose(rob.normals, cam.normals_camera @ T[:3, :3].T, atol=1e-12)
    with pytest.raises(InputError, match="T_robot_camera"):
        plan_stroke(noisy, K, start, end, T_robot_camera=np.diag([1.0, 1.0, -1.0, 1.0]))


def test_a_hand_on_the_back_and_the_wall_beside_it_drop_out(noisy):
    start, end = _pixel(0.12, -0.15), _pixel(0.12, 0.15)  # near the flank: the band sees wall
    clean = plan_stroke(noisy, K, start, end)
    hand = noisy.copy()
    u0, v0 = (int(round(c)) for c in _pixel(0.12, 0.0))
    hand[v0 - 8 : v0 + 8, u0 + 5 : u0 + 40] = hand[v0, u0] - 60  # 6 cm above, beside the line
    plan = plan_stroke(hand, K, start, end)
    w = plan.waypoints_camera
    err = _angles_deg(plan.normals_camera, SMOOTH.normal(w[:, 0], w[:, 1]))
    assert err.max() < 2.0 and plan.n_inliers < clean.n_inliers
    assert np.abs(w[:, 2] - SMOOTH.depth(w[:, 0], w[:, 1])).max() < 0.002


def test_gaps_paths_off_the_back_and_too_little_data_are_refused(noisy):
    start, end = _pixel(0.0, -0.15), _pixel(0.0, 0.15)
    gap = noisy.copy()
    v = int(round(_pixel(0.0, 0.0)[1]))
    gap[v - 15 : v + 15, :] = 0  # about 4 cm without depth across the whole band
    with pytest.raises(FitError, match="without depth data"):
        plan_stroke(gap, K, start, end)
    with pytest.raises(FitError, match="beyond the last valid depth"):
        plan_stroke(noisy, K, start, _pixel(0.0, 0.32))  # past the bottom of the back
    with pytest.raises(FitError, match="holds no depth at all"):
        plan_stroke(np.zeros_like(noisy), K, start, end)


def test_an_end_needs_the_back_on_past_it_for_the_pads_radius_and_a_hole_is_named(noisy):
    start, end = _pixel(0.0, -0.1), _pixel(0.0, 0.24)  # ends 1.8 cm above the back's edge
    plan_stroke(noisy, K, start, end)  # the default 5 mm pad rests on the back
    with pytest.raises(FitError, match=r"on the back's edge.*0\.02 m past each end"):
        plan_stroke(noisy, K, start, end, pad_radius_m=0.02)
    plan_stroke(noisy, K, start, _pixel(0.0, 0.2), pad_radius_m=0.02)
    # A hole across the image from 3 to 10 mm past a mid-back end, the back seen beyond it.
    end = _pixel(0.0, 0.1)
    holed = noisy.copy()
    holed[int(np.ceil(_pixel(0.0, 0.103)[1])) : int(_pixel(0.0, 0.11)[1]) + 1, :] = 0
    with pytest.raises(FitError, match=r"end lies 0\.00\d m before a hole in the depth"):
        plan_stroke(holed, K, start, end)
    plan_stroke(noisy, K, start, end)


def _groove(depth_m: float, half_width_m: float) -> np.ndarray:
    """A flat back at 0.6 m with a groove across the rows at the image centre (a skin fold
    seen from behind), float metres."""
    y = (np.arange(K.height, dtype=np.float64) - K.ppy) / K.fy
    z = np.full_like(y, 0.6)
    for _ in range(100):  # the ray's depth on z = 0.6 + depth·exp(−(y z)²/2w²)
        z = 0.6 + depth_m * np.exp(-((y * z) ** 2) / (2 * half_width_m**2))
    return np.repeat(z[:, None], K.width, axis=1).astype(np.float32)


def test_finer_detail_leaves_a_smooth_back_as_it_was_and_follows_a_narrow_groove(noisy):
    start, end = (424.0, 100.0), (424.0, 380.0)
    for via in ((), [(424.0, 240.0)]):  # the common case and the checked path
        on = plan_stroke(noisy, K, start, end, via=via)
        off = plan_stroke(noisy, K, start, end, via=via, detail_threshold=0.0)
        assert np.array_equal(on.normals, off.normals) and np.array_equal(on.poses, off.poses)
    # a groove 1 mm deep and 4 mm wide across the path (8 averaged frames' noise): the 1 cm
    # knots smooth it (measured 6.9-7.4° max over 4 draws), the detail follows it closer
    # (4.0-5.1°)
    d_m, w_m = 0.001, 0.004
    for seed in (0, 1):
        rng = np.random.default_rng(seed)
        noise = rng.normal(0.0, 0.0004, (K.height, K.width)).astype(np.float32)
        groove = _groove(d_m, w_m) + noise
        errors = []
        for threshold in (backstroke.plan.DEFAULT_DETAIL_THRESHOLD, 0.0):
            p = plan_stroke(groove, K, (424.0, 60.0), (424.0, 420.0), detail_threshold=threshold)
            y = p.waypoints_camera[:, 1]
            slope = -d_m * y / w_m**2 * np.exp(-(y**2) / (2 * w_m**2))
            truth = np.stack([np.zeros_like(y), slope, -np.ones_like(y)], axis=1)
            truth /= np.linalg.norm(truth, axis=1, keepdims=True)
            errors.append(_angles_deg(p.normals_camera, truth))
        assert errors[0].max() < 0.8 * errors[1].max(), (seed, errors[0].max(), errors[1].max())
        assert errors[0].mean() < errors[1].mean()


def test_a_fold_the_pad_cannot_follow_is_refused_and_where(tmp_path, capsys):
    from backstroke.cli import main

    start, end = (424.0, 60.0), (424.0, 420.0)
    fold = _groove(0.008, 0.004)  # 8 mm deep, 4 mm half-width: sides up to 50°
    with pytest.raises(FitError, match=r"bends too tightly for the pad 0\.2\d\d m along"):
        plan_stroke(fold, K, start, end)
    # off, or a looser limit: planned, and the normals do turn there
    plan = plan_stroke(fold, K, start, end, min_bend_radius_m=0.0)
    turn = np.degrees(np.arccos(np.clip(np.sum(plan.normals[10:] * plan.normals[:-10], 1), -1, 1)))
    assert turn.max() > 19.1
    # a limit looser than any turn the fold makes (its sides slope ±50°: 100° in all, a
    # 5.7 mm bend over 10 mm; the pixels' own planes read 57° there, the fit's normals less)
    plan_stroke(fold, K, start, end, min_bend_radius_m=0.005)
    # the same depth spread over 3 cm is an ordinary hollow of a back
    plan_stroke(_groove(0.008, 0.03), K, start, end)
    for bad in (-0.01, math.nan, 2.0):
        with pytest.raises(InputError, match="min_bend_radius_m"):
            plan_stroke(fold, K, start, end, min_bend_radius_m=bad)
    # the CLI: one line, exit 2; --min-bend-mm 0 plans it
    npy = tmp_path / "fold.npy"
    np.save(npy, fold)
    cam = tmp_path / "cam.json"
    K.save(cam)
    argv = ["plan", str(npy), "--intrinsics", str(cam)]
    argv += ["--start", "424,60", "--end", "424,420", "--out", str(tmp_path / "p.json")]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert "bends too tightly" in err and len(err.splitlines()) == 1
    assert main([*argv, "--min-bend-mm", "0"]) == 0


def test_a_skin_fold_is_refused_on_one_frame_as_on_eight():
    """A heavy, short young woman seated (an extreme ANNY phenotype) has a skin fold across
    the path 5 cm beside her spine. Eight averaged frames and the exact depth were refused;
    one frame was planned, 13° off the skin at the fold (its stiff fit smoothed the fold
    under the limit). The pixels' own normals refuse it now, at the same place."""
    from backstroke.bodies import load_body, place_body
    from backstroke.bodies.render import BodyRenderer
    from backstroke.sim.depth_camera import D435_NOISE
    from backstroke.still import plan_depth

    spec = "anny:gender=0,age=0.667,muscle=0,weight=1,height=0,proportions=0,posture=seated"
    body = load_body(spec)
    pl = place_body(body, offset_m=0.05, length_m=0.2, camera_distance_m=0.55)
    with BodyRenderer(pl.body_world(), pl.intrinsics) as r:
        frames = [r.frame(pl.T_world_camera, i, D435_NOISE).depth for i in range(8)]
    where = []
    for depth in (frames[0], plan_depth(frames, pl.intrinsics).depth):
        with pytest.raises(FitError, match="bends too tightly") as e:
            plan_stroke(depth, pl.intrinsics, pl.start_px, pl.end_px)
        where.append(float(str(e.value).split("pad ")[1].split(" m")[0]))
    assert abs(where[0] - where[1]) < 0.01, where


def test_a_skin_fold_beside_the_path_is_refused_where_the_pad_would_rest_across_it():
    """The same phenotype slouched, stroked across her upper back: a fold of skin runs
    beside the path, parallel to it, so the normals along the path hardly turn (neither bend
    check saw it), but across the path the skin folds, and a centimetre to either side it lies
    11–15° off the tool (the plan was 11° off the mesh's normal at the fold, 1.8° mean).
    Refused on 8 frames and on exact depth, naming the fold; with the fold checks off it is
    planned."""
    from backstroke.bodies import load_body, place_body
    from backstroke.bodies.render import BodyRenderer
    from backstroke.sim.depth_camera import D435_NOISE
    from backstroke.still import plan_depth

    spec = "anny:gender=0,age=0.667,muscle=0,weight=1,height=0,proportions=0,posture=slouched"
    pl = place_body(load_body(spec), length_m=0.24, direction="across", camera_distance_m=0.55)
    with BodyRenderer(pl.body_world(), pl.intrinsics) as r:
        frames = [r.frame(pl.T_world_camera, i, D435_NOISE).depth for i in range(8)]
        exact = r.render_true_m(pl.T_world_camera)
    for depth in (plan_depth(frames, pl.intrinsics).depth, exact):
        with pytest.raises(FitError, match=r"the skin beside the path folds 0\.\d+ m") as e:
            plan_stroke(depth, pl.intrinsics, pl.start_px, pl.end_px)
        assert "the pad would rest across" in str(e.value) and len(str(e.value).splitlines()) == 1
        plan_stroke(depth, pl.intrinsics, pl.start_px, pl.end_px, min_bend_radius_m=0.0)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"step_m": "x"}, "step_m must be a number"),
        ({"band_px": 2**70}, "band_px"),
        ({"min_points": -1}, "min_points"),
        ({"pad_radius_m": math.nan}, "pad_radius_m"),
        ({"band_m": 1.0}, "band_m"),
        ({"knot_m": 0.0}, "knot_m"),
        ({"penalty": -1.0}, "penalty"),
        ({"penalty": "a"}, "penalty must be a number"),
        ({"adaptive_penalty": 1}, "adaptive_penalty must be True or False"),
        ({"local_penalty": "yes"}, "local_penalty must be True or False"),
        ({"detail_threshold": -1.0}, "detail_threshold"),
        ({"detail_threshold": math.nan}, "detail_threshold"),
        ({"detail_threshold": "x"}, "detail_threshold must be a number"),
        ({"via": [(1e4, 3.0)]}, "via pixel 0"),
        ({"via": [(424.0, 100.0)]}, "path pixels 0 and 1"),
        ({"via": 5}, "via must be a sequence"),
        ({"method": "cubic", "via": [(400.0, 200.0)]}, "via pixels need method='surface'"),
        ({"method": "spline"}, "method must be one of surface, cubic, linear"),
        ({"lateral": "sideways"}, "lateral"),
    ],
)
def test_bad_arguments_are_one_line_input_errors(noisy, kwargs, match):
    with pytest.raises(InputError, match=match):
        plan_stroke(noisy, K, (424.0, 100.0), (424.0, 380.0), **kwargs)


_FRAMES: dict[int, np.ndarray] = {}


def _frame(seed: int) -> np.ndarray:
    if seed not in _FRAMES:
        _FRAMES[seed] = render_back(K, SMOOTH, DepthNoise(), seed=seed)
    return _FRAMES[seed].copy()


@st.composite
def _scenes(draw: st.DrawFn) -> tuple[np.ndarray, list[tuple[float, float]], float]:
    depth = _frame(draw(st.integers(0, 1)))
    for _ in range(draw(st.integers(0, 4))):  # holes of any size
        u, v = draw(st.integers(0, K.width - 1)), draw(st.integers(0, K.height - 1))
        du, dv = draw(st.integers(1, 300)), draw(st.integers(1, 120))
        depth[v : v + dv, u : u + du] = 0
    n = draw(st.integers(2, 4))
    px = [
        (draw(st.floats(-0.5, K.width - 0.5)), draw(st.floats(-0.5, K.height - 0.5)))
        for _ in range(n)
    ]
    return depth, px, draw(st.floats(0.005, 0.2))


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(_scenes())
def test_random_paths_bands_and_holes_plan_finite_or_refuse(scene):
    depth, px, band = scene
    try:
        plan = plan_stroke(depth, K, px[0], px[-1], via=px[1:-1], band_m=band)
    except BackstrokeError:
        return
    for a in (plan.poses, plan.normals, plan.tilt_rad, plan.roll_rad, plan.arc_m):
        assert a is not None and np.all(np.isfinite(a))
    assert np.isfinite(plan.fit_rms_m) and len(plan) >= 2


def _harness():  # type: ignore[no-untyped-def]
    import importlib.util
    from pathlib import Path

    path = Path(__file__).parent.parent / "benches" / "bench_surface_accuracy.py"
    spec = importlib.util.spec_from_file_location("bench_surface_accuracy", path)
    assert spec is not None and spec.loader is not None
    import sys

    mod = importlib.util.module_from_spec(spec)
    sys.modules.setdefault(spec.name, mod)  # dataclasses look their module up there
    spec.loader.exec_module(mod)
    return mod


def test_on_an_anny_back_beside_the_spine_the_surface_beats_pca_and_follows_the_mesh():
    # one shipped sample (two Loop subdivisions: a smooth truth), the camera level at 0.55 m
    h = _harness()
    noisy, exact = h.body_cases(
        "sample:male_middle_average_seated",
        "male_middle_average_seated",
        (0.0,),
        0.55,
        frames=1,
        strokes=(("beside 20 cm", "along", 0.05, 0.20),),
        kinds=("1 frame", "noise-free"),
    )
    e = noisy.errors_deg  # every method on the same frame
    assert e["surface"].mean() < e["pca"].mean() and e["surface"].max() < e["pca"].max()
    assert e["surface"].mean() < e["local_quadratic"].mean()
    assert e["surface"].mean() < e["cubic"].mean() / 3
    # noise-free: the surface's own normal follows the mesh's (measured 0.11° / 0.28°)
    f = exact.errors_deg["surface"]
    assert f.mean() < 0.2 and f.max() < 0.5, (f.mean(), f.max())


def test_the_accuracy_bench_keeps_the_reason_a_plan_was_refused():
    # a refused plan is NaN in the tables; its one-line reason goes with the case
    h = _harness()
    placement = types.SimpleNamespace(intrinsics=K, start_px=(424.0, 150.0), end_px=(424.0, 300.0))
    refused: dict[str, str] = {}
    errs = h.measure_frame(
        np.zeros((K.height, K.width), np.uint16),
        placement,
        None,
        np.eye(4),
        peers=True,
        max_nn=30,
        pad_radius_m=0.005,
        refused=refused,
    )
    assert np.isnan(errs["surface"]).all()
    assert "holds no depth at all" in refused["surface"], refused
    # --drop 0 measures the level camera once, not twice
    assert h.camera_drops(0.0) == (0.0,) and h.camera_drops(0.2) == (0.0, 0.2)


def test_the_accuracy_bench_caches_each_configuration_apart(tmp_path):
    # a rerun with another camera drop, roll, distance or stroke set must not reuse the
    # errors of this one (the key once held neither the drop nor the strokes)
    h = _harness()
    assert h.strokes_of() == h.STROKES  # the default strokes, as before the option
    job = {
        "spec": "sample:x",
        "name": "x",
        "drops_m": (0.0, 0.2),
        "distance_m": 0.55,
        "frames": 8,
        "seed": 0,
        "max_nn": 400,
        "subdivide": 2,
        "global_penalty": False,
        "roll_deg": 0.0,
        "strokes": h.strokes_of(),
    }
    base = h.cache_path(str(tmp_path), job)
    assert h.cache_path(str(tmp_path), dict(job)) == base
    changes = (
        {"drops_m": (0.0, 0.4)},
        {"roll_deg": 30.0},
        {"distance_m": 0.554},
        {"strokes": h.strokes_of((0.20, 0.40))},
        {"spec": "anny:weight=1"},
    )
    keys = {h.cache_path(str(tmp_path), {**job, **c}) for c in changes}
    assert base not in keys and len(keys) == len(changes)
    odd = h.cache_path(str(tmp_path), {**job, "name": "meshes/a b,c=1.obj"})
    assert os.path.dirname(odd) == str(tmp_path)  # a spec as the name stays one file


@pytest.mark.slow
def test_sweep_the_surface_beats_pca_on_one_and_on_eight_frames():
    # two shipped samples and two drawn ANNY bodies, every stroke, both cameras
    from backstroke.population.draw import draw_population

    h = _harness()
    specs = [(f"sample:{n}", n) for n in h.list_samples()[:2]]
    specs += [(d.spec, d.body_id) for d in draw_population(2, 7)]
    for spec, name in specs:
        cases = h.body_cases(spec, name, (0.0, 0.2), 0.55, frames=8)
        for c in cases:
            assert np.isfinite(c.errors_deg["surface"]).all(), (name, c.stroke, c.kind)
            if c.kind == "N frames":  # every stroke and camera
                e = c.errors_deg
                assert e["surface"].mean() < e["pca"].mean(), (name, c.stroke, c.drop_m)
            if c.kind == "noise-free":
                assert c.errors_deg["surface"].mean() < 0.4, (name, c.stroke, c.drop_m)
        one = [c.errors_deg for c in cases if c.kind == "1 frame"]  # all waypoints together
        surf = np.concatenate([e["surface"] for e in one])
        pca = np.concatenate([e["pca"] for e in one])
        assert surf.mean() < pca.mean() and surf.max() < pca.max() + 0.5, name


def test_the_local_penalty_is_deterministic_and_close_to_the_global_one(noisy):
    start, end = (424.0, 100.0), (424.0, 380.0)
    glob = plan_stroke(noisy, K, start, end, local_penalty=False)
    a = plan_stroke(noisy, K, start, end, local_penalty=True)
    b = plan_stroke(noisy, K, start, end, local_penalty=True)
    assert np.array_equal(a.normals_camera, b.normals_camera)
    assert np.isfinite(a.normals_camera).all()
    c = np.clip(np.sum(a.normals_camera * glob.normals_camera, axis=1), -1.0, 1.0)
    assert np.degrees(np.arccos(c)).max() < 1.0


def test_the_local_penalty_acts_on_averaged_frames_only():
    """One D435 frame (residual scale ~1 mm) keeps the global penalty bit for bit; the mean of
    8 frames (~0.35 mm) gets the local one, deterministic and within a degree of the global."""
    from backstroke.temporal import temporal_filter

    start, end = (424.0, 100.0), (424.0, 380.0)
    frames = [render_back(K, seed=40 + i) for i in range(8)]
    one = frames[0]
    d, g = plan_stroke(one, K, start, end), plan_stroke(one, K, start, end, local_penalty=False)
    assert d.fit_rms_m > 0.0008
    assert np.array_equal(d.normals_camera, g.normals_camera)
    assert np.array_equal(d.waypoints_camera, g.waypoints_camera)
    mean = temporal_filter(frames, K)
    d = plan_stroke(mean, K, start, end)
    g = plan_stroke(mean, K, start, end, local_penalty=False)
    assert d.fit_rms_m < 0.0006
    assert np.array_equal(d.normals_camera, plan_stroke(mean, K, start, end).normals_camera)
    c = np.clip(np.sum(d.normals_camera * g.normals_camera, axis=1), -1.0, 1.0)
    assert 0.0 < np.degrees(np.arccos(c)).max() < 1.0  # it acts, and not far
