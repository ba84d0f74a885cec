from __future__ import annotations

import numpy as np
import pytest

from backstroke import FitError, InputError, plan_stroke
from backstroke.synthetic import BackShape, DepthNoise, render_back, true_depth

from conftest import stroke_pixels


def best_cubic_of_true_profile(k, back, start, end):  # type: ignore[no-untyped-def]
    """polyfit of the exact surface points on the same pixel column."""
    z, _ = true_depth(k, back)
    u = int(start[0])
    rows = np.arange(int(start[1]), int(end[1]) + 1)
    zc = z[rows, u]
    y = (rows - k.ppy) / k.fy * zc
    return np.polyfit(y, zc, 3)


@pytest.mark.parametrize("seed", [1, 2, 3])
@pytest.mark.parametrize("band", [0, 2])
@pytest.mark.parametrize(
    "back",
    [
        BackShape(),
        BackShape(distance_m=0.7, lean=0.25, kyphosis_m=0.025, centre_x_m=0.05),
        BackShape(distance_m=0.45, lean=-0.05, lordosis_m=0.02, cross_radius_m=0.2),
    ],
    ids=["default", "far-leaning", "near-hollow"],
)
def test_noisy_back_waypoints_within_1p5_mm_of_best_true_cubic(intrinsics, back, band, seed):
    depth = render_back(intrinsics, back, DepthNoise(), seed=seed)
    start, end = stroke_pixels(intrinsics, back)
    plan = plan_stroke(depth, intrinsics, start, end, band_px=band, method="cubic")
    ref = best_cubic_of_true_profile(intrinsics, back, start, end)
    w = plan.waypoints_camera
    err = np.abs(w[:, 2] - np.polyval(ref, w[:, 1]))
    assert err.max() < 0.0015, f"max {err.max() * 1e3:.2f} mm"
    # Waypoints every 1 mm of y, x held constant (the paper's p_way(x, y_i, z_i)).
    assert np.all(np.diff(w[:, 1]) <= 0.001 + 1e-12) and np.ptp(w[:, 0]) == 0.0
    assert 0.99 < (w[-1, 1] - w[0, 1]) / (len(w) - 1) / 0.001 < 1.01


def test_flying_pixels_and_background_do_not_bend_the_curve(intrinsics, back):
    # The stroke starts a few pixels above the top of the back: the wall behind (1.6 m) and
    # flying pixels at the silhouette are in the profile and must not bend the curve.
    depth = render_back(
        intrinsics, back, DepthNoise(flying_fraction=1.0, hole_fraction=0.05), seed=4
    )
    start, end = stroke_pixels(intrinsics, back, y0_m=-0.28, y1_m=0.1)
    plan = plan_stroke(depth, intrinsics, start, end, method="cubic")
    assert plan.n_inliers < plan.n_points
    on_data = plan.profile_sz_m[plan.inlier_mask]
    assert on_data[:, 1].max() < 1.0, "the wall is not part of the fit"
    w = plan.waypoints_camera
    covered = w[:, 1] >= on_data[:, 0].min()
    assert covered.sum() < len(w), "the start lies above the data: extrapolated a little"
    first_row = int(np.ceil(on_data[:, 0].min() * intrinsics.fy / 0.52 + intrinsics.ppy))
    ref = best_cubic_of_true_profile(intrinsics, back, (start[0], first_row), end)
    assert np.abs(w[covered, 2] - np.polyval(ref, w[covered, 1])).max() < 0.0015
    far_start, _ = stroke_pixels(intrinsics, back, y0_m=-0.31)
    with pytest.raises(FitError, match="start lies .* beyond"):
        plan_stroke(depth, intrinsics, far_start, end, method="cubic")


def test_tilt_is_paper_eq1_and_poses_are_consistent(intrinsics, exact_depth, back):
    start, end = stroke_pixels(intrinsics, back)
    plan = plan_stroke(exact_depth, intrinsics, start, end, method="cubic")
    w = plan.waypoints_camera
    eq1 = np.arctan(np.diff(w[:, 2]) / np.diff(w[:, 1]))
    np.testing.assert_allclose(plan.tilt_rad[1:], eq1, atol=1e-12)
    R = plan.poses[:, :3, :3]
    np.testing.assert_allclose(
        R @ R.transpose(0, 2, 1), np.broadcast_to(np.eye(3), R.shape), atol=1e-12
    )
    np.testing.assert_allclose(np.linalg.det(R), 1.0, atol=1e-12)
    # tool z = inward normal, tool y = stroke tangent, tool x = camera x for a vertical stroke
    np.testing.assert_allclose(R[:, :, 2], -plan.normals_camera, atol=1e-12)
    assert np.all(R[:, 1, 1] > 0.9) and np.allclose(R[:, :, 0], [1, 0, 0], atol=1e-12)
    # Normals follow the fitted curve's slope at each waypoint; eq. 1's chord is the slope
    # half a step back.
    slope = np.polyder(plan.coefficients)
    normal_angle = np.arctan2(plan.normals_camera[:, 1], -plan.normals_camera[:, 2])
    np.testing.assert_allclose(normal_angle, np.arctan(np.polyval(slope, w[:, 1])), atol=1e-9)
    mid = 0.5 * (w[1:, 1] + w[:-1, 1])
    np.testing.assert_allclose(plan.tilt_rad[1:], np.arctan(np.polyval(slope, mid)), atol=5e-6)


def test_linear_baseline_same_ends_same_step_one_orientation(intrinsics, noisy_depth, back):
    start, end = stroke_pixels(intrinsics, back)
    cubic = plan_stroke(noisy_depth, intrinsics, start, end, method="cubic")
    linear = plan_stroke(noisy_depth, intrinsics, start, end, method="linear")
    assert len(cubic) == len(linear)
    np.testing.assert_allclose(
        cubic.waypoints_camera[[0, -1]], linear.waypoints_camera[[0, -1]], atol=1e-12
    )
    assert np.allclose(linear.poses[:, :3, :3], linear.poses[0, :3, :3])
    w = linear.waypoints_camera
    chord = (w[-1] - w[0]) / np.linalg.norm(w[-1] - w[0])
    assert np.allclose(np.cross(w - w[0], chord), 0, atol=1e-12)
    assert "coefficients" not in linear.to_json() and "coefficients" in cubic.to_json()


def test_any_direction_reduces_to_paper_and_handles_diagonals(intrinsics, exact_depth, back):
    start, end = stroke_pixels(intrinsics, back)
    paper = plan_stroke(exact_depth, intrinsics, start, end, method="cubic")
    # The same vertical stroke: y-axis stroke frame, coefficients in y.
    z_of_y = np.polyval(paper.coefficients, paper.waypoints_camera[:, 1])
    np.testing.assert_allclose(z_of_y, paper.waypoints_camera[:, 2], atol=1e-12)
    # A diagonal stroke beside the spine: the fit is z(s) along the image direction, the
    # waypoints follow the best cubic of the true profile on that line, 2 mm apart along s.
    start, end = (445, 150), (530, 300)
    diag = plan_stroke(exact_depth, intrinsics, start, end, step_m=0.002, method="cubic")
    n = max(abs(end[0] - start[0]), abs(end[1] - start[1])) + 1  # one sample per pixel step
    u = np.round(np.linspace(start[0], end[0], n)).astype(int)
    v = np.round(np.linspace(start[1], end[1], n)).astype(int)
    z = exact_depth[v, u].astype(float)
    pts = np.stack(
        [(u - intrinsics.ppx) / intrinsics.fx * z, (v - intrinsics.ppy) / intrinsics.fy * z, z], 1
    )
    s_axis = np.array(
        [(end[0] - start[0]) / intrinsics.fx, (end[1] - start[1]) / intrinsics.fy, 0.0]
    )
    s_axis /= np.linalg.norm(s_axis)
    ref = np.polyfit(pts @ s_axis, z, 3)
    np.testing.assert_allclose(diag.s_m, diag.waypoints_camera @ s_axis, atol=1e-12)
    # (the robust weights differ a little from least squares where the back is not a cubic)
    np.testing.assert_allclose(diag.waypoints_camera[:, 2], np.polyval(ref, diag.s_m), atol=5e-4)
    assert np.all(np.diff(diag.s_m) <= 0.002 + 1e-12)
    w_axis = np.array([s_axis[1], -s_axis[0], 0.0])
    assert np.ptp(diag.waypoints_camera @ w_axis) < 1e-12


def test_robot_frame_transform_and_press_depth(intrinsics, noisy_depth, back):
    start, end = stroke_pixels(intrinsics, back)
    c, s = np.cos(0.7), np.sin(0.7)
    T = np.array([[c, -s, 0, 0.3], [s, c, 0, -0.1], [0, 0, 1, 0.5], [0, 0, 0, 1.0]])
    cam = plan_stroke(noisy_depth, intrinsics, start, end, press_depth_m=0.004)
    rob = plan_stroke(noisy_depth, intrinsics, start, end, press_depth_m=0.004, T_robot_camera=T)
    assert rob.frame == "robot" and cam.frame == "camera"
    np.testing.assert_allclose(rob.poses, T @ cam.poses, atol=1e-12)
    np.testing.assert_allclose(rob.positions, cam.positions @ T[:3, :3].T + T[:3, 3], atol=1e-12)
    depth_along_normal = np.sum(
        (cam.positions - cam.waypoints_camera) * -cam.normals_camera, axis=1
    )
    np.testing.assert_allclose(depth_along_normal, 0.004, atol=1e-12)
    with pytest.raises(InputError, match="T_robot_camera"):
        plan_stroke(noisy_depth, intrinsics, start, end, T_robot_camera=np.diag([1, 1, -1, 1.0]))


@pytest.mark.parametrize(
    ("start", "end", "error", "match"),
    [
        ((900, 100), (456, 300), InputError, "start pixel"),
        ((456, 100), (456, 100.5), InputError, "apart"),
        ((456, 100), (456, -3), InputError, "end pixel"),
        ((10, 5), (10, 60), FitError, "valid depth samples"),  # the wall is out of range
    ],
)
def test_bad_segments_are_named(intrinsics, noisy_depth, start, end, error, match):
    with pytest.raises(error, match=match):
        plan_stroke(noisy_depth, intrinsics, start, end, max_depth_m=1.2)


def test_all_hole_profile_and_options_are_refused(intrinsics, back):
    start, end = stroke_pixels(intrinsics, back)
    holes = np.zeros(intrinsics.shape, np.uint16)
    with pytest.raises(FitError, match="holds no depth at all"):
        plan_stroke(holes, intrinsics, start, end, method="cubic")
    depth = render_back(intrinsics, back, seed=1)
    holes[0, 0] = depth[0, 0] or 500  # depth elsewhere, holes along the whole profile
    with pytest.raises(FitError, match="only 0 valid"):
        plan_stroke(holes, intrinsics, start, end, method="cubic")
    with pytest.raises(InputError, match="method must be one of surface, cubic, linear"):
        plan_stroke(depth, intrinsics, start, end, method="spline")
    with pytest.raises(InputError, match="step_m"):
        plan_stroke(depth, intrinsics, start, end, step_m=0.0)
    with pytest.raises(InputError, match="press_depth_m"):
        plan_stroke(depth, intrinsics, start, end, press_depth_m=-0.001)


def test_same_input_same_numbers(intrinsics, back):
    start, end = stroke_pixels(intrinsics, back)
    a = plan_stroke(render_back(intrinsics, back, seed=11), intrinsics, start, end, method="cubic")
    b = plan_stroke(render_back(intrinsics, back, seed=11), intrinsics, start, end, method="cubic")
    np.testing.assert_array_equal(a.poses, b.poses)


@pytest.mark.parametrize("method", ["surface", "cubic", "linear"])
def test_plan_holds_every_field_and_stays_frozen(intrinsics, noisy_depth, back, method):
    """plan_stroke builds its StrokePlan without the dataclass __init__ (for speed): every
    field is still on the instance, the arrays are read-only, and it is still frozen."""
    import dataclasses

    from backstroke.plan import StrokePlan

    start, end = stroke_pixels(intrinsics, back)
    plan = plan_stroke(noisy_depth, intrinsics, start, end, method=method)
    assert set(vars(plan)) == {f.name for f in dataclasses.fields(StrokePlan)}
    assert isinstance(plan, StrokePlan)
    for f in dataclasses.fields(StrokePlan):
        v = getattr(plan, f.name)
        if isinstance(v, np.ndarray):
            assert not v.flags.writeable, f.name
    with pytest.raises(dataclasses.FrozenInstanceError):
        plan.method = "x"  # type: ignore[misc]
    again = dataclasses.replace(plan)  # the real __init__ accepts every field as given
    assert again.to_json() == plan.to_json()


@pytest.mark.parametrize("method", ["surface", "cubic", "linear"])
@pytest.mark.parametrize("dtype", ["uint16", "float32"])
def test_the_fast_path_equals_the_checked_path(intrinsics, back, dtype, method):
    """plan_stroke's common case (native frame, float tuples and settings) skips the checks
    and calls the core by position; any other spelling of the same arguments goes through
    every check and keywords. Both give the same plan, bit for bit."""
    import dataclasses

    depth = render_back(intrinsics, back, seed=5)  # raw uint16
    assert depth.dtype == np.uint16
    if dtype == "float32":
        depth = (depth * intrinsics.depth_scale).astype(np.float32)  # metres, 0 still a hole
    start, end = stroke_pixels(intrinsics, back)
    start, end = (float(start[0]), float(start[1])), (float(end[0]), float(end[1]))
    kw = {"method": method, "press_depth_m": 0.002, "step_m": 0.002}
    fast = plan_stroke(depth, intrinsics, start, end, **kw)  # type: ignore[arg-type]
    kw["press_depth_m"] = np.float64(0.002)
    checked = plan_stroke(
        depth,
        intrinsics,
        list(start),
        np.asarray(end),
        via=[],
        min_points=50 if method == "surface" else 20,
        **kw,  # type: ignore[arg-type]
    )
    for f in dataclasses.fields(fast):
        a, b = getattr(fast, f.name), getattr(checked, f.name)
        if isinstance(a, np.ndarray):
            np.testing.assert_array_equal(a, b, err_msg=f.name)
        else:
            assert a == b, f.name
    with pytest.raises(InputError, match="step_m must be a number"):
        plan_stroke(depth, intrinsics, start, end, method=method, step_m=True)
    with pytest.raises(InputError, match="band_px = 51 is out of range"):
        plan_stroke(depth, intrinsics, start, end, method=method, band_px=51)
    if method == "surface":
        with pytest.raises(InputError, match="local_penalty must be True or False"):
            plan_stroke(depth, intrinsics, start, end, local_penalty=1)
