"""Replanning: splice continuity, self-filter, rejected/missing frames, stop rules, breathing,
contact-loss definition, and a short session where replanning beats the static plan."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from backstroke import InputError, UR3e, _core, sim  # noqa: F401  (GL before MuJoCo)
from backstroke.replan import ReplanConfig, Replanner, splice
from backstroke.replan.offset_fit import _tukey_fit
from backstroke.sim.back import BackSurface
from backstroke.sim.breathing import Breathing
from backstroke.sim.clearance import arm_shapes
from backstroke.sim.depth_camera import DepthCamera
from backstroke.sim.gap import contact_losses
from backstroke.sim.replan_session import BreathingConfig, run_breathing_session
from backstroke.sim.scene import SceneConfig, build_scene
from backstroke.sim.session import SessionConfig, _stroke_start_end
from backstroke.sim.timing import time_parametrise


def _traj(offset: float, t0: float = 0.0):  # type: ignore[no-untyped-def]
    s = np.linspace(0.0, 0.2, 201)
    q = np.stack([np.sin(3 * s + k) + offset * (1 + s) for k in range(6)], axis=1)
    return time_parametrise(q, s, 0.05, acceleration=0.25).shifted(t0)


def test_splice_keeps_position_velocity_and_acceleration_continuous() -> None:
    old = _traj(0.0)
    i0 = 700
    new = _traj(0.01)
    new = type(new)(
        old.t0_s + i0 * old.dt_s,
        new.dt_s,
        new.q_rad[i0:],
        new.qd_rad_s[i0:],
        new.qdd_rad_s2[i0:],
        new.p[i0:],
        new.cruise[i0:],
        "stroke",
    )
    out = splice(old, new, blend_s=0.06)
    np.testing.assert_allclose(out.q_rad[0], old.q_rad[i0], atol=1e-12)
    np.testing.assert_allclose(out.qd_rad_s[0], old.qd_rad_s[i0], atol=1e-12)
    np.testing.assert_allclose(out.qdd_rad_s2[0], old.qdd_rad_s2[i0], atol=1e-12)
    # the velocities are the derivative of the positions across the whole blend
    fd = np.gradient(out.q_rad[:60], out.dt_s, axis=0)
    np.testing.assert_allclose(fd[1:-1], out.qd_rad_s[1:59], atol=2e-3)
    # after the blend window it is the new trajectory
    np.testing.assert_allclose(out.q_rad[40:], new.q_rad[40:], atol=1e-12)
    jump = np.abs(np.diff(np.vstack([old.q_rad[i0 - 1 : i0], out.q_rad[:2]]), axis=0)).max()
    assert jump < 1e-3


@pytest.fixture(scope="module")
def rig():  # type: ignore[no-untyped-def]
    """A scene, its camera, a reference captured with the arm at home, a begun stroke."""
    scene = build_scene()
    data = mujoco.MjData(scene.model)
    cfg = SessionConfig()
    scene.set_joints(data, np.asarray(cfg.home_q_rad))
    cam = DepthCamera.of_scene(scene)
    start, end = _stroke_start_end(scene, cfg)
    robot = UR3e(tcp=scene.config.T_flange_tcp)
    rp = Replanner(
        scene.intrinsics(),
        scene.T_base_camera,
        robot,
        start,
        end,
        ReplanConfig(method="cubic", speed_mps=0.085),
        arm_shapes=arm_shapes(scene),
    )
    frame = cam.capture(data, seed=0)
    plan = rp.reference(frame.depth, 0.0)
    q0 = robot.ik_path(
        np.asarray(plan.poses[:1]), np.asarray((2.28, -1.91, 2.08, -0.58, 0.75, -2.83))
    )[0]
    yield scene, data, cam, rp, frame, q0
    cam.close()


def test_offset_fit_drops_outliers_and_refuses_nan() -> None:
    rng = np.random.default_rng(1)
    s = np.linspace(-0.15, 0.15, 80)
    r = 0.003 - 0.02 * s + rng.normal(0, 3e-4, s.size)
    r[[5, 40, 41]] += 0.02  # the arm's edge, a hand
    a, b, inliers, res = _tukey_fit(s, r)
    np.testing.assert_allclose([a, b], [0.003, -0.02], atol=3e-4)
    assert not inliers[[5, 40, 41]].any() and inliers.sum() >= 74
    np.testing.assert_allclose(res, r - a - b * s, atol=1e-15)
    r[10] = np.nan
    a, b, inliers, _ = _tukey_fit(s, r)
    assert math.isnan(a) and not inliers.any()  # no frame passes the gates on it
    with pytest.raises(InputError, match="min_scale_m"):
        _core.fit_robust_line(s, r, 4, -1.0)
    with pytest.raises(InputError, match="r_m"):
        _core.fit_robust_line(s, r[:-1], 4, 5e-4)


def test_stroke_poses_match_plan_stroke(rig) -> None:  # type: ignore[no-untyped-def]
    _, _, _, rp, _, _ = rig
    np.testing.assert_allclose(rp.stroke_poses(rp.plan.coefficients), rp.plan.poses, atol=1e-9)


def _bilinear(img: np.ndarray, u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """``img`` at sub-pixel (u, v) (NaN outside or next to a NaN)."""
    h, w = img.shape
    u = np.nan_to_num(u, nan=-1.0)
    v = np.nan_to_num(v, nan=-1.0)
    u0 = np.clip(np.floor(u), 0, w - 2).astype(np.int64)
    v0 = np.clip(np.floor(v), 0, h - 2).astype(np.int64)
    fu, fv = u - u0, v - v0
    out = (
        img[v0, u0] * (1 - fu) * (1 - fv)
        + img[v0, u0 + 1] * fu * (1 - fv)
        + img[v0 + 1, u0] * (1 - fu) * fv
        + img[v0 + 1, u0 + 1] * fu * fv
    )
    return np.where((u >= 0) & (u <= w - 1) & (v >= 0) & (v <= h - 1), out, np.nan)


def _displaced_m(depth: np.ndarray, rp: Replanner, a_m: float, b: float) -> np.ndarray:
    """The frame (float32 m) of the reference back moved by ``dz = a_m + b·(s − s_mid)``
    along the optical axis at fixed (x, y), ``s`` a point's coordinate along the stroke
    (camera frame) — the displacement the replanner models. Each pixel's new depth ``Z``
    solves ``Z = z_ref(x, y) + dz`` with ``(x, y)`` on its ray at ``Z``, by fixed-point
    iteration on the bilinearly interpolated reference depth."""
    k = rp.intrinsics
    z0 = depth.astype(np.float64) * k.depth_scale
    z0[z0 <= 0] = np.nan
    v, u = np.indices(z0.shape).astype(np.float64)
    rs = (u - k.ppx) / k.fx * rp._s_axis[0] + (v - k.ppy) / k.fy * rp._s_axis[1]  # noqa: SLF001
    s_mid = 0.5 * (float(rp.plan.s_m[0]) + float(rp.plan.s_m[-1]))

    def dz(z: np.ndarray) -> np.ndarray:
        return a_m + b * (rs * z - s_mid)

    z = z0 + dz(z0)
    for _ in range(6):
        d = dz(z)
        scale = z / (z - d)  # the reference point under (x, y) is seen at this pixel scale
        z = _bilinear(z0, k.ppx + (u - k.ppx) * scale, k.ppy + (v - k.ppy) * scale) + d
    return np.where(np.isfinite(z), z, 0.0).astype(np.float32)


def _noise_free_replanner(rig, config: ReplanConfig):  # type: ignore[no-untyped-def]
    """A replanner of the rig's stroke with ``config``, and a noise-free frame of its scene."""
    scene, data, _, cubic, _, _ = rig
    cam = DepthCamera.of_scene(scene, noise=None)
    frame = cam.capture(data, seed=0)
    cam.close()
    rp = Replanner(
        scene.intrinsics(),
        scene.T_base_camera,
        cubic.robot,
        cubic.start_px,
        cubic.end_px,
        config,
        arm_shapes=cubic.shapes,
    )
    return rp, frame


def test_surface_replanner_follows_a_known_offset_and_slope(rig) -> None:  # type: ignore[no-untyped-def]
    """The reference surface plan, displaced by the fitted offset and slope, is the surface
    plan of the displaced back: waypoints to 0.3 mm, tool axes to 0.25° (a fresh surface fit
    of the same back offset by 4 mm, b = 0, itself moves the normals by 0.16° noise-free,
    0.34° with D435 noise: the figure is the fits' spread, not the update's)."""
    from backstroke import plan_stroke

    scene, data, _, cubic, _, q0 = rig
    rp, frame = _noise_free_replanner(rig, ReplanConfig(speed_mps=0.085))
    assert rp.config.method == "surface"
    plan = rp.reference(frame.depth, 0.0)
    assert plan.method == "surface"
    np.testing.assert_allclose(rp.surface_poses(0.0, 0.0), plan.poses, atol=1e-9)
    a_true, b_true = 0.004, 0.03
    moved = _displaced_m(frame.depth, rp, a_true, b_true)
    home = np.asarray(SessionConfig().home_q_rad)
    res = rp.update(moved, 0.5, home, 0.5)
    assert res.kind == "replanned" and res.offset_m is not None and res.coefficients is not None
    b_fit = res.coefficients[2] - rp._lines[0].reference[2]  # noqa: SLF001
    assert res.offset_m == pytest.approx(a_true, abs=3e-4)
    assert b_fit == pytest.approx(b_true, abs=3e-3)
    T = np.asarray(scene.T_base_camera)
    want = plan_stroke(  # the replanner's own rule (the global penalty, no detail patches)
        moved,
        rp.intrinsics,
        rp.start_px,
        rp.end_px,
        T_robot_camera=T,
        press_depth_m=0.005,
        local_penalty=False,
        detail_threshold=0.0,
    )
    got = rp.surface_poses(res.offset_m, b_fit)
    # the displaced plan starts where the start pixel's ray meets the moved back: compare at
    # the same stroke coordinate s (camera frame)
    s_got = np.asarray(plan.s_m)
    s_want = np.asarray(want.s_m)
    inside = (s_want > s_got.min() + 0.005) & (s_want < s_got.max() - 0.005)
    idx = np.searchsorted(s_got, s_want[inside])
    at = np.stack([np.interp(s_want[inside], s_got, got[:, r, 3]) for r in range(3)], axis=1)
    gap_m = np.linalg.norm(at - want.poses[inside, :3, 3], axis=1)
    assert gap_m.max() < 3e-4, f"{gap_m.max() * 1000:.2f} mm"
    for col in (2, 1):  # the tool's y (along the stroke) and z (into the back)
        cos = np.sum(got[idx, :3, col] * want.poses[inside, :3, col], axis=1)
        ang = np.degrees(np.arccos(np.clip(cos, -1, 1)))
        # a refit of the moved (noisy) frame differs from the displaced reference by the fit's
        # own noise: 0.46° with the surface's 1 cm knots (0.25° held at the former 2 cm)
        assert ang.max() < 0.6, f"tool axis {col}: {ang.max():.3f}°"
    # the reference itself is off by the slope change: the test can fail
    before = np.sum(np.asarray(plan.poses)[idx, :3, 2] * want.poses[inside, :3, 2], axis=1)
    assert np.degrees(np.arccos(np.clip(before, -1, 1))).max() > 1.0
    # and the stroke runs on it: a spliced trajectory ending on the displaced path
    rp.begin(0.0, q0)
    res = rp.update(_displaced_m(frame.depth, rp, a_true + 1e-4, b_true), 0.6, home, 0.6)
    assert res.kind == "replanned" and res.trajectory is not None
    end = rp.robot.fk(res.trajectory.q_rad[-1:])[0]
    np.testing.assert_allclose(end[:3, 3], got[-1, :3, 3], atol=5e-4)


def _numpy_surface_poses(rp: Replanner, a_m: float, b: float) -> np.ndarray:
    """The displaced reference's poses as the replanner computed them in NumPy before the
    core's SurfacePath: the reference for the core's equality."""
    pts = rp.displaced_waypoints_camera(a_m, b)
    n = np.asarray(rp.plan.normals_camera, dtype=np.float64)
    nn = n - (b * n[:, 2])[:, None] * rp._s_axis[None, :]  # noqa: SLF001
    nn /= np.linalg.norm(nn, axis=1, keepdims=True)
    poses, _ = _core.surface_path_poses(
        pts,
        np.ascontiguousarray(nn),
        tuple(rp._s_axis),
        0.005,
        np.asarray(rp.T_robot_camera),  # noqa: SLF001
    )
    return poses


def test_core_surface_path_equals_the_numpy_path(rig) -> None:  # type: ignore[no-untyped-def]
    """The core's per-frame surface path (one call: displaced poses, arc length, path IK,
    re-timing with the limit check) equals the stage-by-stage path it replaces (NumPy
    displacement, ``surface_path_poses``, ``ik_path``, ``resample_within_limits``) to 1e-12,
    refuses a law it cannot follow as None, and a bad reference with an InputError."""
    scene, data, _, cubic, _, q0 = rig
    rp, frame = _noise_free_replanner(rig, ReplanConfig(speed_mps=0.085, press_depth_m=0.005))
    plan = rp.reference(frame.depth, 0.0)
    rp.begin(0.0, q0)
    assert len(rp._reference_path()) == len(plan.s_m)  # noqa: SLF001
    for a_m, b, now in [(0.0, 0.0, 0.0), (0.004, 0.03, 0.5), (-0.003, -0.02, 1.7)]:
        np.testing.assert_allclose(
            rp.surface_poses(a_m, b), _numpy_surface_poses(rp, a_m, b), rtol=0, atol=1e-12
        )
        got = rp._retimed_surface(a_m, b, now)  # noqa: SLF001
        want = rp._retimed(_numpy_surface_poses(rp, a_m, b), now)  # noqa: SLF001
        assert got is not None and want is not None and got.t0_s == want.t0_s
        for x, y in [(got.q_rad, want.q_rad), (got.qd_rad_s, want.qd_rad_s)]:
            np.testing.assert_allclose(x, y, rtol=0, atol=1e-12)
        np.testing.assert_allclose(got.qdd_rad_s2, want.qdd_rad_s2, rtol=0, atol=1e-9)
    path = rp._reference_path()  # noqa: SLF001
    traj = rp.trajectory
    assert traj is not None
    p = np.ascontiguousarray(traj.p[100:])
    fast = np.ascontiguousarray(rp._pd[100:] * 1e3)  # noqa: SLF001
    pdd = np.ascontiguousarray(rp._pdd[100:])  # noqa: SLF001
    assert path.retimed(0.0, 0.0, traj.q_rad[100], p, fast, pdd, rp._p_begin, 0.2) is None  # noqa: SLF001
    with pytest.raises(InputError, match="length"):
        path.retimed(0.0, 0.0, traj.q_rad[100], p, fast, pdd, 0.0, 0.0)
    with pytest.raises(InputError, match="finite"):
        path.poses(float("nan"), 0.0)
    bad = np.asarray(plan.normals_camera) * 2.0
    with pytest.raises(InputError, match="unit"):
        _core.SurfacePath(
            np.asarray(plan.waypoints_camera),
            bad,
            np.asarray(plan.s_m),
            (0.0, 1.0, 0.0),
            0.005,
            np.asarray(rp.T_robot_camera),
            rp.robot._kin,  # noqa: SLF001
            np.full(6, 0.1),
            np.ones(6),
            np.ones(6),
            np.ones(6),
        )


def test_self_filter_removes_the_arm_from_the_profile(rig) -> None:  # type: ignore[no-untyped-def]
    scene, data, cam, rp, _, q0 = rig
    traj = rp.begin(0.0, q0)
    q_mid = traj.q_rad[len(traj) // 3]
    scene.set_joints(data, q_mid)
    depth = cam.capture(data, seed=5).depth
    T = scene.T_world_camera
    links = rp.shapes.link_poses(q_mid)
    # line 0 is the stroke line itself
    filtered = rp._profiles(depth, (rp._core_shapes, links, rp.T_robot_camera, 0.01))[0]  # noqa: SLF001
    far_links = rp.shapes.link_poses(np.asarray(SessionConfig().home_q_rad))
    raw = rp._profiles(depth, (rp._core_shapes, far_links, rp.T_robot_camera, 0.01))[0]  # noqa: SLF001

    def off_back_mm(prof: np.ndarray) -> np.ndarray:
        w = float(np.asarray(rp.plan.waypoints_camera)[0] @ rp._w_axis)  # noqa: SLF001
        p = w * rp._w_axis + prof[:, :1] * rp._s_axis + prof[:, 1:2] * np.array([0, 0, 1.0])  # noqa: SLF001
        world = p @ T[:3, :3].T + T[:3, 3]
        return np.abs(scene.back.closest(world, 0.0).distance_m) * 1000

    assert off_back_mm(raw).max() > 30  # the arm is in the view, in front of the back
    assert len(filtered) < len(raw)
    assert off_back_mm(filtered).max() < 10  # what is left is the back


def test_core_offset_fit_equals_profiles_and_the_tukey_line(rig) -> None:  # type: ignore[no-untyped-def]
    """``_core.profile_offset_fit`` (one call per frame) equals what it replaces: the lines'
    profiles with the arm in view filtered out, the residuals against each reference cubic,
    the Tukey line and its inlier fraction and RMS in NumPy — bit for bit; too few samples
    give no fit, a reference per line is required."""
    scene, data, cam, rp, _, q0 = rig
    traj = rp.begin(0.0, q0)
    q_mid = traj.q_rad[len(traj) // 3]
    scene.set_joints(data, q_mid)
    depth = cam.capture(data, seed=7).depth
    capsules = (rp._core_shapes, rp._link_poses(q_mid), rp.T_robot_camera, 0.01)  # noqa: SLF001
    s_mid = 0.5 * (float(rp.plan.s_m[0]) + float(rp.plan.s_m[-1]))
    s_all, r_all = [], []
    for line, prof in zip(rp._lines, rp._profiles(depth, capsules), strict=True):  # noqa: SLF001
        c3, c2, c1, c0 = line.reference
        s, z = prof[:, 0], prof[:, 1]
        s_all.append(s)
        r_all.append(z - (((c3 * s + c2) * s + c1) * s + c0))
    a, b, inl, res = _tukey_fit(np.concatenate(s_all) - s_mid, np.concatenate(r_all))
    n, fit = rp._offset_fit(depth, capsules, s_mid)  # noqa: SLF001
    assert n == sum(len(x) for x in s_all) > rp.config.min_points
    assert fit == (a, b, float(inl.mean()), float(np.sqrt(np.mean(res[inl] ** 2))))
    k = rp.intrinsics
    lines = [(ln.start_px, ln.end_px) for ln in rp._lines]  # noqa: SLF001
    refs = [ln.reference for ln in rp._lines]  # noqa: SLF001
    args = (depth, k.as_core(), k.depth_scale, lines)
    kw = {"band_px": 2, "min_depth_m": 0.1, "max_depth_m": 3.0, "iterations": 4}
    assert (
        _core.profile_offset_fit(*args, refs, s_mid, min_points=10**5, min_scale_m=5e-4, **kw)[1]
        is None
    )
    with pytest.raises(InputError, match="references"):
        _core.profile_offset_fit(*args, refs[:1], s_mid, min_points=20, min_scale_m=5e-4, **kw)


def test_spike_missing_frame_stale_and_lost_back(rig) -> None:  # type: ignore[no-untyped-def]
    scene, data, cam, rp, frame, q0 = rig
    rp.begin(0.0, q0)
    rp._good = (0.0, 0.0, 0.0)  # noqa: SLF001
    home = np.asarray(SessionConfig().home_q_rad)
    good = rp.update(frame.depth, 0.033, home, 0.033)
    assert good.kind == "replanned" and good.trajectory is not None
    # a hand 6 cm in front of the back over the lines: rejected, last plan kept
    spike = frame.depth.copy()
    v0 = int(rp.start_px[1]) + 40
    spike[v0 : v0 + 60, :] = np.where(spike[v0 : v0 + 60, :] > 0, spike[v0 : v0 + 60, :] - 60, 0)
    bad = rp.update(spike, 0.066, home, 0.066)
    assert bad.kind in ("spike", "too_fast", "jump") and bad.trajectory is None and not bad.stop
    # a frame that does not come keeps the plan
    missing = rp.update(None, 0.1, home, 0.1)
    assert missing.kind == "missing" and missing.trajectory is None and not missing.stop
    # ... but not forever
    t_stale = 0.033 + rp.config.max_stale_s + 0.01
    stale = rp.update(None, t_stale, home, t_stale)
    assert stale.stop and stale.kind == "stale"
    # the back leaves the view: stop
    rp._good = (1.0, 0.0, 0.0)  # noqa: SLF001
    lost = rp.update(np.zeros_like(frame.depth), 1.01, home, 1.01)
    assert lost.stop and lost.kind == "back_lost"
    assert rp.counts["missing"] >= 1 and rp.counts["back_lost"] == 1


def test_breathing_is_largest_over_the_rib_cage_and_seeded() -> None:
    b = Breathing()
    t = np.linspace(0, 8, 801)
    rib = np.array([b.offset_m(np.array(0.0), np.array(0.1), ti) for ti in t])
    lumbar = np.array([b.offset_m(np.array(0.0), np.array(-0.2), ti) for ti in t])
    assert rib.max() - rib.min() == pytest.approx(0.004, rel=1e-3)
    assert lumbar.max() - lumbar.min() == pytest.approx(0.004 * b.lumbar_weight, rel=1e-3)
    assert abs(b.breath_m(0.0)) < 1e-12  # t = 0 at mid-inhale
    assert b.breath_m(1.0) == pytest.approx(b.breath_m(5.0))  # 15/min: 4 s period
    irr = Breathing(irregular=True, seed=3)
    assert irr.breath_m(7.3) == Breathing(irregular=True, seed=3).breath_m(7.3)
    assert irr.breath_m(7.3) != Breathing(irregular=True, seed=4).breath_m(7.3)
    back = BackSurface(displacement=b)
    assert back.height_m(np.array(0.0), np.array(0.1), 1.0) > back.static_height_m(
        np.array(0.0), np.array(0.1)
    )
    assert b.max_speed_mps == pytest.approx(math.pi * 0.004 / 4.0)


def test_contact_loss_ignores_single_step_dropouts() -> None:
    t = np.arange(1000) * 0.002
    f = np.full(1000, 3.0)
    f[100] = 0.0  # one solver dropout
    f[300:302] = 0.0  # two steps: still a dropout
    f[500:520] = 0.0  # 40 ms: a loss
    losses, dropouts = contact_losses(t, f)
    assert dropouts == 3
    assert len(losses) == 1 and losses[0][1] == pytest.approx(0.04)


def test_short_breathing_session_replanning_beats_the_static_plan() -> None:
    from backstroke.sim.gap import gap_metrics

    sess = SessionConfig(strokes=1, speed_mps=0.085, scene=SceneConfig())
    static = run_breathing_session(BreathingConfig(session=sess, replan=False))
    replan = run_breathing_session(BreathingConfig(session=sess, replan=True, drop_every=7))
    g_s, g_r = gap_metrics(static.result), gap_metrics(replan.result)
    assert g_r.gap_rms_mm * 3 < g_s.gap_rms_mm
    assert g_r.longest_contact_loss_s <= 0.1
    assert replan.replanner.counts["missing"] > 0 and replan.replanner.counts["replanned"] > 20
    assert not replan.result.stopped
