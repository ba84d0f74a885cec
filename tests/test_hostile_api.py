"""Hostile input to the Python API: every refusal is a typed ``InputError`` naming the
argument, never a panic from the core, a raw ValueError/TypeError/OSError, or a silently
truncated value (issue 13, parts 2, 7 and 8)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from backstroke import UR3e
from backstroke.camera import Intrinsics, deproject
from backstroke.depth_io import save_depth_png
from backstroke.errors import InputError
from backstroke.frames import check_rigid, save_transform
from backstroke.scene import Body, Capsule, SelfFilter, Sphere, ellipsoid_mesh


def _body() -> Body:
    v, f = ellipsoid_mesh((0.4, 0.0, 0.1), (0.15, 0.25, 0.1))
    return Body(v, f)


def _poses(n: int = 1, links: int = 2) -> np.ndarray:
    return np.tile(np.eye(4), (n, links, 1, 1))


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf, 1e300, 1e17, 2e3])
def test_signed_distance_refuses_non_finite_and_far_points(bad: float) -> None:
    body = _body()
    pts = np.array([[0.4, 0.0, 0.1], [bad, 0.0, 0.0]])
    with pytest.raises(InputError, match=r"points\[1\] holds the coordinate"):
        body.signed_distance(pts)
    # A point 1 km out is still answered, and outside.
    assert body.signed_distance(np.array([[999.0, 0.0, 0.0]]))[0] > 998.0


def test_a_mesh_scaled_past_the_coordinate_bound_is_refused() -> None:
    v, f = ellipsoid_mesh((0.4, 0.0, 0.1), (0.15, 0.25, 0.1))
    with pytest.raises(InputError, match=r"vertices\[\d+\] holds the coordinate"):
        Body(v * 1e160, f)
    with pytest.raises(InputError, match="finite"):
        Body(np.where(np.arange(len(v))[:, None] == 3, np.nan, v), f)


def test_check_clearance_refuses_absurd_translations_instead_of_panicking() -> None:
    body = _body()
    shapes = [Capsule(0, (0, 0, 0), (0, 0, 0.1), 0.05)]
    poses = _poses()
    poses[0, 0, 0, 3] = 1e300
    for call in (
        lambda: body.check_clearance(shapes, poses, 0.01),
        lambda: body.clearance(shapes, poses),
    ):
        with pytest.raises(InputError, match=r"link_poses\[0, 0\].*translation lies beyond"):
            call()


def test_scalar_arguments_of_shapes_and_queries_are_typed() -> None:
    with pytest.raises(InputError, match="radius_m must be a number, got NoneType"):
        Capsule(0, (0, 0, 0), (0, 0, 0.1), None)  # type: ignore[arg-type]
    with pytest.raises(InputError, match="radius_m must be a number, got complex"):
        Sphere(0, (0, 0, 0), 0.1j)  # type: ignore[arg-type]
    body = _body()
    shapes = [Capsule(0, (0, 0, 0), (0, 0, 0.1), 0.05)]
    with pytest.raises(InputError, match="clearance_m must be a number, got str"):
        body.check_clearance(shapes, _poses(), "x")  # type: ignore[arg-type]
    with pytest.raises(InputError, match="touch_allowed must be a sequence of link indices"):
        body.check_clearance(shapes, _poses(), 0.01, touch_allowed=1)  # type: ignore[arg-type]
    with pytest.raises(InputError, match="tolerance_m must be a number"):
        body.clearance(shapes, _poses(), tolerance_m=[1])  # type: ignore[arg-type]


def _filter() -> SelfFilter:
    return SelfFilter([Sphere(0, (0, 0, 0), 0.1)], np.eye(4)[None], np.eye(4))


def test_self_filter_takes_lists_and_ints_and_refuses_non_numbers() -> None:
    f = _filter()
    out = f.remove([[0, 0, 1], [0, 0, 0]])  # type: ignore[arg-type]
    assert out.dtype == np.float64
    assert np.isnan(out[1]).all() and (out[0] == [0, 0, 1]).all()
    assert f.on_robot(np.array([[0, 0, 5]], dtype=np.int32)).tolist() == [False]
    for bad in (np.array([[0, 0, 0.5j]]), [["a", "b", "c"]]):
        with pytest.raises(InputError, match="points must be numbers"):
            f.on_robot(bad)  # type: ignore[arg-type]
        with pytest.raises(InputError, match="points must be numbers"):
            f.remove(bad)  # type: ignore[arg-type]


def test_complex_inputs_are_refused_not_cut_to_their_real_part() -> None:
    arm = UR3e()
    q = np.array([0.1, -1.0, 1.0, -0.5, 0.7, 0.2])
    with pytest.raises(InputError, match="q must be joint angles.*complex"):
        arm.fk(q + 0.5j)
    T = arm.fk(q)
    with pytest.raises(InputError, match="T must be poses.*complex"):
        arm.ik(T.astype(complex))
    with pytest.raises(InputError, match="T_robot_camera must be a 4x4 matrix of numbers"):
        check_rigid("T_robot_camera", np.eye(4) * (1 + 0j))
    with pytest.raises(InputError, match="q must be joint angles.*boolean"):
        arm.fk([True] * 6)


def test_intrinsics_and_deproject_arguments_are_typed() -> None:
    with pytest.raises(InputError, match="coeffs must be a sequence of numbers"):
        Intrinsics(64, 48, 60.0, 60.0, 32.0, 24.0, coeffs=None)  # type: ignore[arg-type]
    k = Intrinsics(64, 48, 60.0, 60.0, 32.0, 24.0)
    depth = np.full(k.shape, 500, np.uint16)
    with pytest.raises(InputError, match="min_depth_m must be a number, got str"):
        deproject(depth, k, min_depth_m="a")  # type: ignore[arg-type]
    with pytest.raises(InputError, match="max_depth_m must be a number"):
        deproject(depth, k, max_depth_m=None)  # type: ignore[arg-type]


@pytest.mark.parametrize("method", ["surface", "cubic"])
@pytest.mark.parametrize("bad", [None, "D435", {"width": 64}, (64, 48, 60.0, 60.0, 32.0, 24.0)])
def test_intrinsics_that_are_not_intrinsics_are_named(method: str, bad: object) -> None:
    """A dict, a tuple, text or None for the intrinsics: one InputError naming them (they
    raised a raw AttributeError)."""
    from backstroke import plan_stroke
    from backstroke.still import plan_depth
    from backstroke.temporal import temporal_filter

    depth = np.full((48, 64), 500, np.uint16)
    for call in (
        lambda: plan_stroke(depth, bad, (10.0, 5.0), (10.0, 40.0), method=method),  # type: ignore[arg-type]
        lambda: temporal_filter([depth, depth], bad),  # type: ignore[arg-type]
        lambda: plan_depth([depth, depth], bad),  # type: ignore[arg-type]
        lambda: deproject(depth, bad),  # type: ignore[arg-type]
    ):
        with pytest.raises(InputError, match="intrinsics must be a backstroke.Intrinsics"):
            call()


def test_frames_beyond_float32_and_huge_sizes_are_named_truthfully() -> None:
    k = Intrinsics(64, 48, 60.0, 60.0, 32.0, 24.0)
    depth = np.full(k.shape, 0.5)
    depth[3, 7] = 1e300
    with pytest.raises(InputError, match=r"1e\+300 at row 3, column 7: not a depth in metres"):
        deproject(depth, k)
    with pytest.raises(InputError, match="1..65535, got an integer of about 22 digits"):
        Intrinsics(2**70, 48, 60.0, 60.0, 32.0, 24.0)
    big_endian = np.full(k.shape, 500, dtype=">u2")
    np.testing.assert_array_equal(deproject(big_endian, k), deproject(big_endian.astype("<u2"), k))


def test_saving_to_a_folder_is_an_input_error(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="cannot write"):
        save_transform(tmp_path, np.eye(4))
    with pytest.raises(InputError, match="cannot write"):
        Intrinsics(64, 48, 60.0, 60.0, 32.0, 24.0).save(tmp_path)
    with pytest.raises(InputError, match="cannot write"):
        save_depth_png(tmp_path, np.zeros((4, 4), np.uint16))


def test_ik_nearest_with_a_seed_turns_away_finds_the_turn_inside_the_limits() -> None:
    # It used to fail with "joint 0: 0.4921 rad outside [-6.28, 6.28]", a value inside them.
    arm = UR3e()
    q = np.array([0.1, -1.0, 1.0, -0.5, 0.7, 0.2])
    seed = q.copy()
    seed[0] = 20.0
    got = arm.ik_nearest(arm.fk(q), seed)
    assert (got >= arm.lower_rad).all() and (got <= arm.upper_rad).all()
    np.testing.assert_allclose(arm.fk(got), arm.fk(q), atol=1e-9)
    seed[0] = 1e300
    with pytest.raises(InputError, match=r"joint 0 = 1e300 rad is not finite or beyond"):
        arm.ik_nearest(arm.fk(q), seed)
    with pytest.raises(InputError, match=r"joint 0 = 1e300 rad is not finite or beyond"):
        arm.fk(seed)


def test_huge_values_print_short() -> None:
    with pytest.raises(InputError) as e:
        _body().clearance([Capsule(0, (0, 0, 0), (0, 0, 0.1), 1e300)], _poses())
    assert "1e300" in str(e.value), str(e.value)
    assert len(str(e.value)) < 200, str(e.value)
    with pytest.raises(InputError) as e2:
        _body().check_clearance([Capsule(0, (0, 0, 0), (0, 0, 0.1), 0.05)], _poses(), 1e300)
    assert "1e300" in str(e2.value) or "1e+300" in str(e2.value)
    assert len(str(e2.value)) < 200, str(e2.value)


def test_transforms_in_millimetres_are_refused_naming_the_units() -> None:
    """A camera 300 mm to the side given as 300 (metres) used to be taken as is: the plan then
    lay 300 m away. A tool of 150 mm given as 150 likewise."""
    import backstroke

    sample = backstroke.load_sample()
    T = sample.T_robot_camera.copy()
    T[:3, 3] *= 1000.0
    with pytest.raises(InputError, match=r"T_robot_camera: its translation is .* m long.*millim"):
        backstroke.plan_stroke(
            sample.depth, sample.intrinsics, sample.start_px, sample.end_px, T_robot_camera=T
        )
    far = np.eye(4)
    far[:3, 3] = [0.0, 0.0, 9.0]  # 9 m: far, but still metres
    assert check_rigid("T_robot_camera", far, 10.0)[2, 3] == 9.0
    tool = np.eye(4)
    tool[2, 3] = 150.0
    with pytest.raises(InputError, match=r"tcp \(T_flange_tcp\): its translation is 150 m"):
        UR3e(tcp=tool)
