"""backstroke.bodies: meshes, closest points and smooth normals, checks, landmarks, samples."""

from __future__ import annotations

import math

import numpy as np
import pytest

from backstroke.bodies import (
    SUBDIVISIONS,
    BodyMesh,
    back_landmarks,
    check_body,
    list_samples,
    load_body,
    parse_anny_spec,
    place_body,
    stroke_points,
)
from backstroke.bodies.mesh import closest_on_triangles
from backstroke.bodies.raster import height_map
from backstroke.errors import InputError
from backstroke.scene import ellipsoid_mesh

SAMPLE = "sample:male_middle_average_seated"


@pytest.fixture(scope="module")
def body() -> BodyMesh:
    # the mesh as shipped (the checks, landmarks and queries are the mesh's; the smooth body
    # every load gives by default is tested in test_bodies_smooth.py)
    return load_body(SAMPLE, subdivisions=0)


def sphere(r: float = 0.2, n_lat: int = 48, n_lon: int = 64) -> BodyMesh:
    v, f = ellipsoid_mesh((0.0, 0.0, 0.0), (r, r, r), n_lat=n_lat, n_lon=n_lon)
    return BodyMesh(v, f, "sphere")


def test_sphere_closest_points_and_smooth_normals_match_the_true_sphere() -> None:
    r = 0.2
    s = sphere(r)
    rng = np.random.default_rng(0)
    d = rng.normal(size=(5000, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    p = d * rng.uniform(0.15, 0.3, size=(5000, 1))
    c = s.closest(p)
    # the polyhedron's nearest point lies within its sagitta of the sphere
    assert np.all(np.abs(np.linalg.norm(c.point_m, axis=1) - r) < 1e-3)
    # interpolated vertex normals follow the true radial normal (worst at the poles' fans)
    ang = np.degrees(np.arccos(np.clip(np.sum(c.normal * d, axis=1), -1, 1)))
    assert np.median(ang) < 0.3 and ang.max() < 1.2
    # facet normals are far worse: the smooth normal is what θ_error must use
    facet = s.face_normals[c.face]
    facet_ang = np.degrees(np.arccos(np.clip(np.sum(facet * d, axis=1), -1, 1)))
    assert np.median(facet_ang) > 3 * np.median(ang)
    outside = np.linalg.norm(p, axis=1) > r + 2e-3
    inside = np.linalg.norm(p, axis=1) < r - 2e-3
    assert np.all(c.distance_m[outside] > 0) and np.all(c.distance_m[inside] < 0)
    np.testing.assert_allclose(c.barycentric.sum(axis=1), 1.0, atol=1e-12)


def test_cylinder_normals_are_radial() -> None:
    n, rings, r = 64, 20, 0.15
    th = 2 * np.pi * np.arange(n) / n
    z = np.linspace(-0.3, 0.3, rings)
    ring = np.stack([np.cos(th) * r, np.sin(th) * r], 1)
    v = np.concatenate([np.c_[ring, np.full(n, zz)] for zz in z])
    faces = []
    for i in range(rings - 1):
        for j in range(n):
            a, b = i * n + j, i * n + (j + 1) % n
            faces += [(a, b, b + n), (a, b + n, a + n)]
    cyl = BodyMesh(v, np.array(faces), "cylinder")
    rng = np.random.default_rng(1)
    phi = rng.uniform(0, 2 * np.pi, 2000)
    p = np.c_[np.cos(phi) * 0.2, np.sin(phi) * 0.2, rng.uniform(-0.2, 0.2, 2000)]
    c = cyl.closest(p)
    radial = np.c_[np.cos(phi), np.sin(phi), np.zeros_like(phi)]
    assert np.degrees(np.arccos(np.clip(np.sum(c.normal * radial, 1), -1, 1))).max() < 1.0


def test_closest_equals_brute_force(body: BodyMesh) -> None:
    rng = np.random.default_rng(2)
    p = body.vertices_m[rng.integers(0, len(body.vertices_m), 40)] + rng.normal(0, 0.03, (40, 3))
    c = body.closest(p)
    tri = body.vertices_m[body.faces]
    for i in range(len(p)):
        q, _ = closest_on_triangles(np.repeat(p[i : i + 1], len(tri), 0), tri)
        best = np.linalg.norm(q - p[i], axis=1).min()
        assert abs(np.linalg.norm(c.point_m[i] - p[i]) - best) < 1e-12


def test_height_map_is_exact_on_the_mesh() -> None:
    s = sphere(0.2, 64, 96)
    us = np.arange(-0.1, 0.1, 0.002)
    H, F = height_map(s.vertices_m, s.faces, us, us)
    uu, vv = np.meshgrid(us, us)
    true = np.sqrt(0.2**2 - uu**2 - vv**2)
    assert np.all(F >= 0)
    # the faceted sphere lies within its sagitta (< 0.5 mm here) below the true one
    assert np.abs(H - true).max() < 5e-4
    # and exactly on its own triangles: the covering facet's plane
    pts = np.stack([uu, vv, H], -1).reshape(-1, 3)
    n = s.face_normals[F.ravel()]
    a = s.vertices_m[s.faces[F.ravel(), 0]]
    assert np.abs(np.sum((pts - a) * n, 1)).max() < 1e-12


def test_samples_load_without_the_optional_model() -> None:
    names = list_samples()
    assert 6 <= len(names) <= 10
    postures = set()
    for name in names:
        b = load_body(f"sample:{name}", subdivisions=0)  # as shipped (and checked)
        assert b.is_closed and b.volume_m3 > 0.03
        assert b.phenotype is not None and b.phenotype["age"] >= 2 / 3
        postures.add(b.phenotype["posture"])
    assert postures == {"seated", "upright", "slouched"}


def test_unknown_sample_is_refused() -> None:
    with pytest.raises(InputError, match="no shipped body sample"):
        load_body("sample:nobody")


def test_landmarks_midline_and_c7(body: BodyMesh) -> None:
    lm = back_landmarks(body)
    lo, hi = body.bounds_m
    # seated: C7 is the base of the neck, 15–25 cm below the top of the head
    assert 0.2 < hi[2] - lm.c7_z_m < 0.35
    z = np.linspace(lm.c7_z_m - 0.4, lm.c7_z_m - 0.05, 20)
    assert np.abs(lm.midline_at(z)).max() < 0.005  # ANNY is symmetric about x = 0
    turned = body.transformed(
        np.array([[1, 0, 0, 0.1], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1.0]])
    )
    assert abs(float(back_landmarks(turned).midline_at(np.array(z[5]))) - 0.1) < 0.005


def test_stroke_points_follow_the_skin(body: BodyMesh) -> None:
    s = stroke_points(body)
    assert s.markers_m.shape == (5, 3)
    seg = np.linalg.norm(np.diff(s.path_m, axis=0), axis=1).sum()
    assert abs(seg - 0.2) < 0.004  # arc length on the skin
    chords = np.linalg.norm(np.diff(s.markers_m, axis=0), axis=1)
    assert np.all(np.abs(chords - 0.05) < 0.003)
    assert np.abs(body.closest(s.markers_m).distance_m).max() < 1e-9
    assert np.all(s.normals[:, 1] > 0.8)  # the back faces +y
    assert s.start_m[2] > s.end_m[2]  # downwards
    beside = stroke_points(body, offset_m=0.04)
    np.testing.assert_allclose(beside.markers_m[:, 0], 0.04, atol=0.004)
    across = stroke_points(body, length_m=0.16, direction="across")
    assert np.ptp(across.markers_m[:, 2]) < 0.002
    assert abs(across.markers_m[2, 0]) < 0.005
    with pytest.raises(InputError, match="leaves the back"):
        stroke_points(body, length_m=0.5, direction="across")


def test_an_across_stroke_as_wide_as_the_back_is_placed_or_said_to_leave_it(
    body: BodyMesh,
) -> None:
    # Lengths up to past the back's width, 2 mm apart: an end landing at the back's very edge
    # took the skin's missing point beyond it into the markers (a NaN marker, and a misleading
    # "query points must be finite" from the mesh) instead of saying the stroke leaves the back.
    # Off the midline the nearer edge is reached first.
    for offset_m in (-0.06, 0.0, 0.06):
        placed, refused = 0, 0
        for length_mm in range(200, 501, 2):
            try:
                s = stroke_points(
                    body, offset_m=offset_m, length_m=length_mm / 1000, direction="across"
                )
            except InputError as e:
                assert "leaves the back" in str(e), (offset_m, length_mm, str(e))
                refused += 1
                continue
            assert np.isfinite(s.markers_m).all(), (offset_m, length_mm)
            assert np.isfinite(s.path_m).all(), (offset_m, length_mm)
            placed += 1
        assert placed > 0 and refused > 0, offset_m


def _with(body: BodyMesh, v: np.ndarray | None = None, f: np.ndarray | None = None) -> BodyMesh:
    return BodyMesh(body.vertices_m if v is None else v, body.faces if f is None else f, "bad")


def test_bad_bodies_are_refused(body: BodyMesh) -> None:
    with pytest.raises(InputError, match="millimetres"):
        check_body(_with(body, body.vertices_m * 1000))
    with pytest.raises(InputError, match="too small"):
        check_body(_with(body, body.vertices_m * 0.1))
    y_up = body.vertices_m[:, [0, 2, 1]] * [1, 1, -1]
    with pytest.raises(InputError, match="z up"):
        check_body(_with(body, y_up))
    with pytest.raises(InputError, match="face −y"):
        check_body(body.yawed(math.pi))
    with pytest.raises(InputError, match="faces ±x"):
        check_body(body.yawed(math.pi / 2))
    with pytest.raises(InputError, match="normals point inwards|not \\+y"):
        check_body(_with(body, f=body.faces[:, ::-1]))
    region = back_landmarks(body).region_faces()
    holed = np.delete(body.faces, region[len(region) // 2], axis=0)
    with pytest.raises(InputError, match="open or non-manifold"):
        check_body(_with(body, f=holed))
    extra = np.vstack([body.faces, body.faces[region[10]][None, ::-1]])  # a third face on edges
    with pytest.raises(InputError, match="open or non-manifold"):
        check_body(_with(body, f=extra))
    v = body.vertices_m.copy()
    a, b, _ = body.faces[region[20]]
    v[b] = v[a]  # collapse one back triangle
    with pytest.raises(InputError, match="no area|degenerate"):
        check_body(_with(body, v))
    with pytest.raises(InputError, match="not finite"):
        BodyMesh(np.where(np.arange(len(v))[:, None] == 3, np.nan, v), body.faces)


def test_a_mesh_open_away_from_the_back_is_accepted(body: BodyMesh) -> None:
    low = np.flatnonzero(body.vertices_m[body.faces].mean(axis=1)[:, 2] < 0.05)  # the soles
    assert len(low) > 0
    opened = _with(body, f=np.delete(body.faces, low, axis=0))
    assert not opened.is_closed
    check_body(opened)


def test_obj_made_by_another_tool_loads(tmp_path, body: BodyMesh) -> None:  # type: ignore[no-untyped-def]
    import trimesh

    turned = body.transformed(
        np.array([[0.0, -1, 0, 0.3], [1, 0, 0, -0.2], [0, 0, 1, 0.05], [0, 0, 0, 1]])
    )  # faces +x now, moved
    path = tmp_path / "person.obj"
    trimesh.Trimesh(turned.vertices_m, turned.faces, process=True).export(path)
    with pytest.raises(InputError):
        load_body(str(path))  # facing +x: refused
    b = load_body(str(path), yaw_deg=-90.0, subdivisions=0)
    s0, s1 = stroke_points(body), stroke_points(b)
    np.testing.assert_allclose(
        s1.markers_m - s1.markers_m[0], s0.markers_m - s0.markers_m[0], atol=2e-3
    )


def test_bad_files_and_specs_are_refused(tmp_path) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(InputError, match="does not exist"):
        load_body(str(tmp_path / "none.obj"))
    bad = tmp_path / "x.txt"
    bad.write_text("hello")
    with pytest.raises(InputError, match="unsupported format"):
        load_body(str(bad))
    with pytest.raises(InputError, match="not an adult"):
        parse_anny_spec("age=0.5")
    with pytest.raises(InputError, match="unknown anny key"):
        parse_anny_spec("gender=1,shoe=3")
    with pytest.raises(InputError, match="posture"):
        parse_anny_spec("posture=lying")
    with pytest.raises(InputError, match="must be in"):
        parse_anny_spec("weight=1.5")
    p = parse_anny_spec("gender=1, age=0.8,posture=slouched")
    assert p.gender == 1.0 and p.posture == "slouched" and p.muscle == 0.5


def test_placement_faces_the_robot(body: BodyMesh) -> None:
    pl = place_body(body)
    assert np.all(pl.normals[:, 0] < -0.8)  # the back faces world −x, towards the robot
    mid = pl.markers_m[2]
    np.testing.assert_allclose(mid, (0.4094, -0.035, 0.9522), atol=1e-6)
    assert abs(pl.start_px[0] - pl.end_px[0]) < 3 and pl.start_px[1] < pl.end_px[1]
    world = pl.body_world()
    np.testing.assert_allclose(world.closest(pl.markers_m).distance_m, 0.0, atol=1e-9)


def test_a_rolled_camera_turns_about_its_optical_axis(body: BodyMesh) -> None:
    from backstroke.bodies.render import render_depth

    up = place_body(body)
    assert np.array_equal(place_body(body, camera_roll_rad=0.0).T_world_camera, up.T_world_camera)
    roll = math.radians(30.0)
    pl = place_body(body, camera_roll_rad=roll)
    R0, R = up.T_world_camera[:3, :3], pl.T_world_camera[:3, :3]
    # same eye and optical axis, a proper rotation, the image axes turned by the roll
    np.testing.assert_array_equal(pl.T_world_camera[:3, 3], up.T_world_camera[:3, 3])
    np.testing.assert_allclose(R[:, 2], R0[:, 2], atol=1e-12)
    np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-12)
    assert math.isclose(float(R[:, 0] @ R0[:, 0]), math.cos(roll), abs_tol=1e-12)
    assert float(R[:, 0] @ R0[:, 1]) > 0  # right-handed about +z: x turns towards y
    # the stroke's pixels: the upright ones turned by −roll about the principal point
    k = up.intrinsics
    c = np.array([k.ppx, k.ppy])
    rot = np.array([[math.cos(roll), math.sin(roll)], [-math.sin(roll), math.cos(roll)]])
    np.testing.assert_allclose(pl.markers_px, (up.markers_px - c) @ rot.T + c, atol=1e-9)
    du, dv = np.subtract(pl.end_px, pl.start_px)
    assert math.isclose(math.degrees(math.atan2(du, dv)), 30.0, abs_tol=3.0)  # diagonal
    # the rendered frame is the rolled camera's: the markers' depth at their rolled pixels
    f = render_depth(pl, seed=3)
    T = np.linalg.inv(pl.T_world_camera)
    z_true = (pl.markers_m @ T[:3, :3].T + T[:3, 3])[:, 2]
    u = np.round(pl.markers_px).astype(int)
    assert np.abs(f.true_depth_m[u[:, 1], u[:, 0]] - z_true).max() < 2e-3
    with pytest.raises(InputError, match="camera roll"):
        place_body(body, camera_roll_rad=float("nan"))
    with pytest.raises(InputError, match="camera roll"):
        place_body(body, camera_roll_rad=4.0)


def test_geometric_frame_matches_the_mesh(body: BodyMesh) -> None:
    from backstroke.bodies.render import render_depth

    pl = place_body(body)
    f = render_depth(pl, seed=3)
    T = np.linalg.inv(pl.T_world_camera)
    pc = pl.markers_m @ T[:3, :3].T + T[:3, 3]
    u = np.round(pl.markers_px).astype(int)
    z = f.true_depth_m[u[:, 1], u[:, 0]]
    assert np.abs(z - pc[:, 2]).max() < 2e-3  # pixel rounding on a gentle slope
    assert f.depth.dtype == np.uint16 and (f.depth > 0).mean() > 0.2
    assert np.abs(f.depth.astype(float) * 1e-3 - f.true_depth_m)[f.depth > 0].mean() < 0.01


@pytest.mark.slow
def test_anny_body_is_generated_and_checked() -> None:
    import importlib.util

    if importlib.util.find_spec("anny") is None or importlib.util.find_spec("body_models") is None:
        pytest.skip(
            "ANNY's data needs: pip install 'backstroke[anny]' && pip install --no-deps anny"
        )
    b = load_body("anny:gender=0,age=0.9,weight=0.8,posture=slouched")
    assert b.is_closed and b.phenotype and b.phenotype["posture"] == "slouched"
    # ANNY's 13,710 quads as 27,420 triangles, each split into four by every Loop level
    assert b.subdivisions == SUBDIVISIONS and len(b.faces) == 27420 * 4**SUBDIVISIONS
