"""A body mesh as the person in the simulation: the height field, normals, reach, the CLI."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from backstroke.bodies import BodyMesh, load_body
from backstroke.cli import main
from backstroke.errors import KinematicsError
from backstroke.sim.body_scene import HFIELD_SPACING_M, body_scene_config, check_reach
from backstroke.sim.mesh_back import MeshBack
from backstroke.sim.motion import CombinedDisplacement, PersonMotion
from backstroke.sim.scene import build_scene

SAMPLE = "sample:female_young_thin_seated"


@pytest.fixture(scope="module")
def body() -> BodyMesh:
    return load_body(SAMPLE)


@pytest.fixture(scope="module")
def raw() -> BodyMesh:
    """The sample as shipped: what the file tests write (the demo refines what it reads)."""
    return load_body(SAMPLE, subdivisions=0)


@pytest.fixture(scope="module")
def config(body: BodyMesh):  # type: ignore[no-untyped-def]
    return body_scene_config(body)


def test_height_field_is_resampled_from_the_mesh_at_2mm(config) -> None:  # type: ignore[no-untyped-def]
    cfg, _ = config
    back = cfg.back
    assert isinstance(back, MeshBack) and cfg.hfield_spacing_m <= 0.002
    us, vs = back.grid(cfg.hfield_spacing_m)
    uu, vv = np.meshgrid(us, vs)
    h = back.static_height_m(uu, vv)
    # well inside the covered region (2 cells from any uncovered one) the samples lie on the mesh
    cov = back.heights.covered[::2, ::2]
    assert cov.shape == uu.shape  # the 2 mm nodes are nodes of the 1 mm map
    inner = cov.copy()
    for ax in (0, 1):
        for s in (-2, -1, 1, 2):
            inner &= np.roll(cov, s, axis=ax)
    pts = back.point_m(uu, vv)[inner]
    d = back.body.closest(pts).distance_m
    assert np.abs(d).max() < 1e-9
    # MuJoCo's height field is the triangles between the samples: at the cell centres it stays
    # within a fraction of a millimetre of the mesh (its sag on the back's curvature)
    uc, vc = 0.5 * (uu[:-1, :-1] + uu[1:, 1:]), 0.5 * (vv[:-1, :-1] + vv[1:, 1:])
    corners = 0.25 * (h[:-1, :-1] + h[1:, :-1] + h[:-1, 1:] + h[1:, 1:])
    ok = inner[:-1, :-1] & inner[1:, 1:]
    err = np.abs(back.static_height_m(uc, vc) - corners)
    assert np.percentile(err[ok], 99) < 3e-4  # sharper only at the neck's and armpits' edges
    assert err[ok & (np.abs(uc) < 0.05)].max() < 3e-4  # under the stroke


def test_the_scene_uses_the_body(config) -> None:  # type: ignore[no-untyped-def]
    import mujoco

    cfg, placement = config
    scene = build_scene(cfg)
    m = scene.model
    assert float(m.hfield_size[scene.hfield_id][0]) * 2 / (m.hfield_ncol[scene.hfield_id] - 1) <= (
        HFIELD_SPACING_M + 1e-9
    )
    person = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "person")
    assert person >= 0 and m.geom_contype[person] == 0 and m.geom_conaffinity[person] == 0
    np.testing.assert_allclose(scene.markers_world_m, placement.markers_m, atol=2e-3)
    # the elevation MuJoCo holds is the resampled back
    e = scene.elevation(0.0)
    adr = m.hfield_adr[scene.hfield_id]
    np.testing.assert_allclose(m.hfield_data[adr : adr + e.size], e.ravel(), atol=1e-6)


def test_closest_uses_the_mesh_smooth_normals_and_the_motion(config) -> None:  # type: ignore[no-untyped-def]
    from dataclasses import replace

    cfg, placement = config
    back: MeshBack = cfg.back
    p = placement.markers_m + 0.01 * placement.normals
    sp = back.closest(p)
    c = back.body.closest(p)
    np.testing.assert_allclose(sp.normal, c.normal, atol=1e-12)
    np.testing.assert_allclose(sp.distance_m, 0.01, atol=2e-4)
    shift = PersonMotion(kind="shift", amplitude_m=0.02, start_s=1.0, duration_s=0.5)
    moved = replace(back, displacement=CombinedDisplacement((shift,)))
    assert moved.heights is back.heights  # replace() keeps the sampled map
    before, after = moved.closest(p, t_s=0.5), moved.closest(p, t_s=2.0)
    np.testing.assert_allclose(before.point_m, sp.point_m, atol=1e-12)
    e_n = back.rotation[:, 2]
    # a uniform shift is exact: the still mesh's answer for the query moved back, moved along
    still = back.body.closest(p - 0.02 * e_n)
    np.testing.assert_allclose(after.point_m, still.point_m + 0.02 * e_n, atol=1e-12)
    np.testing.assert_allclose(after.normal, still.normal, atol=1e-9)
    assert np.all(after.distance_m < before.distance_m - 0.015)  # the back came 2 cm closer
    np.testing.assert_allclose(
        moved.height_m(np.array(0.0), np.array(0.0), 2.0)
        - back.static_height_m(np.array(0.0), np.array(0.0)),
        0.02,
    )


def test_motions() -> None:
    sway = PersonMotion(kind="sway", amplitude_m=0.01, frequency_hz=0.2)
    t = np.linspace(0, 10, 2001)
    x = np.array([sway.offset_at(s) for s in t])
    assert abs(x.max() - 0.01) < 1e-6 and abs(x.min() + 0.01) < 1e-6
    assert abs(sway.offset_at(1.25) - 0.01) < 1e-12  # a quarter period at 0.2 Hz
    assert sway.max_speed_mps == pytest.approx(2 * np.pi * 0.2 * 0.01)
    shift = PersonMotion(kind="shift", amplitude_m=0.02, start_s=3.0, duration_s=0.5)
    assert shift.offset_at(2.99) == 0.0 and shift.offset_at(3.25) == pytest.approx(0.01)
    assert shift.offset_at(3.5) == pytest.approx(0.02) and shift.offset_at(9.0) == 0.02
    both = CombinedDisplacement((sway, shift))
    assert both.max_outward_m == pytest.approx(0.03)
    np.testing.assert_allclose(
        both.offset_m(np.zeros(3), np.zeros(3), 3.25), sway.offset_at(3.25) + 0.01
    )
    from backstroke.errors import InputError

    with pytest.raises(InputError):
        PersonMotion(kind="jump")
    with pytest.raises(InputError):
        PersonMotion(kind="sway", frequency_hz=0.0)


def test_out_of_reach_is_refused_before_anything_moves(body: BodyMesh) -> None:
    cfg, placement = body_scene_config(body, shift_m=(0.35, 0.0, 0.0))
    with pytest.raises(KinematicsError, match="out of reach"):
        check_reach(cfg, placement)


def _export(body: BodyMesh, path: Path, scale: float = 1.0) -> Path:
    import trimesh

    trimesh.Trimesh(body.vertices_m * scale, body.faces, process=False).export(path)
    return path


def test_cli_refuses_bad_bodies(tmp_path: Path, raw: BodyMesh, capsys) -> None:  # type: ignore[no-untyped-def]
    body = raw
    out = str(tmp_path / "o")
    mm = _export(body, tmp_path / "mm.obj", 1000.0)
    flipped = tmp_path / "flipped.ply"
    _export(body.yawed(np.pi), flipped)
    holed = tmp_path / "holed.stl"
    from backstroke.bodies import back_landmarks

    region = back_landmarks(body).region_faces()
    import trimesh

    trimesh.Trimesh(
        body.vertices_m, np.delete(body.faces, region[::50], axis=0), process=False
    ).export(holed)
    cases = [
        (["--body", str(mm)], "millimetres"),
        (["--body", str(flipped)], "face −y"),
        (["--body", str(holed)], "open or non-manifold"),
        (["--body", SAMPLE, "--body-shift-mm", "350,0,0"], "out of reach"),
        (["--body", "anny:age=0.4"], "not an adult"),
        (["--stroke-offset-mm", "30"], "only apply with --body"),
    ]
    for extra, message in cases:
        assert main(["demo", *extra, "--out", out]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and message in err[0], err


def test_demo_on_an_obj_made_by_another_tool(tmp_path: Path, raw: BodyMesh) -> None:
    """End to end on a mesh not made the way the samples are: the sample turned to face +x,
    moved and written to OBJ by trimesh (with its own vertex order), then turned back and
    refined by the demo's two Loop subdivisions."""
    import trimesh

    T = np.array([[0.0, -1, 0, 1.0], [1, 0, 0, 2.0], [0, 0, 1, 0.0], [0, 0, 0, 1]])
    turned = raw.transformed(T)
    path = tmp_path / "person.obj"
    trimesh.Trimesh(turned.vertices_m, turned.faces, process=True).export(path)
    out = tmp_path / "demo"
    rc = main(
        [
            "demo", "--body", str(path), "--body-yaw-deg", "-90", "--method", "cubic",
            "--strokes", "1", "--speed", "medium", "--stroke-length-mm", "80",
            "--stroke-offset-mm", "20", "--out", str(out),
        ]
    )  # fmt: skip
    assert rc == 0
    doc = json.loads((out / "report.json").read_text())
    assert doc["body"]["name"] == "person.obj" and doc["body"]["hfield_spacing_mm"] <= 2.0
    assert doc["body"]["subdivisions"] == 2 and doc["body"]["triangles"] == 16 * len(raw.faces)
    assert doc["body"]["stroke_offset_mm"] == 20.0
    cubic = doc["cubic"]
    assert 0.0 < cubic["theta_error_mean_deg"] < 6.0
    assert 0.5 < cubic["contact_force_mean_n"] < 10.0


@pytest.mark.slow
def test_demo_on_a_shipped_sample(tmp_path: Path) -> None:
    out = tmp_path / "demo"
    argv = ["demo", "--body", "sample:male_middle_average_seated", "--method", "cubic"]
    assert main([*argv, "--strokes", "2", "--out", str(out)]) == 0
    doc = json.loads((out / "report.json").read_text())
    assert doc["body"]["phenotype"]["posture"] == "seated"
    assert doc["cubic"]["theta_error_max_deg"] < 10.0 and doc["cubic"]["strokes"] == 2


@pytest.mark.slow
def test_demo_with_a_sudden_shift_follows_or_stops(tmp_path: Path) -> None:
    out = tmp_path / "demo"
    rc = main(
        ["demo", "--body", SAMPLE, "--motion", "shift", "--motion-mm", "-20", "--shift-at-s", "6",
         "--strokes", "1", "--speed", "medium",
         "--out", str(out)]
    )  # fmt: skip
    assert rc == 0
    doc = json.loads((out / "report.json").read_text())
    assert doc["motion"]["kind"] == "shift" and doc["motion"]["amplitude_mm"] == -20.0
    # a 20 mm shift (away from the robot) is beyond what the replanner follows (15 mm): it
    # stops and retreats; the static plan strokes on in the air
    assert doc["replan"]["motion_outcome"] in ("followed", "stopped_and_retreated")
    assert doc["static"]["motion_outcome"] in ("followed", "lost_contact", "stopped_and_retreated")
    for mode in ("static", "replan"):
        assert doc[mode]["contact_force_max_n"] < 15.0


def test_a_slouched_back_keeps_the_camera_out_of_the_arm() -> None:
    import math

    cfg, placement = body_scene_config(load_body("sample:male_old_heavy_slouched"))
    lift = placement.T_world_camera[2, 3] - placement.markers_m[2, 2]
    # the height a back leaning 10° (the mannequin's) would give, not 0.52 m along this normal
    assert cfg.camera_drop_m > 0.1 and abs(lift - 0.52 * math.sin(math.radians(10))) < 0.005
    assert np.all(placement.markers_px[:, 1] > 0)  # the stroke is still in view


def test_the_mannequin_and_a_seated_sample_keep_the_demo_home(config) -> None:  # type: ignore[no-untyped-def]
    from backstroke.commands.demo_body import body_home
    from backstroke.sim.session import HOME_Q_RAD

    assert body_home(None, None) == HOME_Q_RAD
    assert body_home(*body_scene_config(load_body(SAMPLE))) == HOME_Q_RAD


def test_a_slouched_body_gets_a_home_on_the_stroke_branch_out_of_view() -> None:
    """From the demo's home the approach to a slouched back changes IK branch; the derived home
    reaches hover, descent and stroke on one branch, and the self-filter finds no arm pixel
    near the stroke in the frame rendered from it (checked here again, independently)."""
    import mujoco

    from backstroke.camera import deproject
    from backstroke.robot import UR3e
    from backstroke.scene import SelfFilter
    from backstroke.sim.body_home import _continuous, body_home_q_rad
    from backstroke.sim.body_scene import stroke_poses_world
    from backstroke.sim.clearance import arm_shapes
    from backstroke.sim.depth_camera import DepthCamera
    from backstroke.sim.segments import interpolate_poses
    from backstroke.sim.session import HOME_Q_RAD

    cfg, placement = body_scene_config(load_body("sample:male_old_heavy_slouched"))
    home = np.asarray(body_home_q_rad(cfg, placement, HOME_Q_RAD))
    robot = UR3e()
    T_tf = np.linalg.inv(cfg.T_flange_tcp)
    ends = np.linalg.inv(cfg.T_world_base()) @ stroke_poses_world(placement)[[0, -1]]
    stroke = interpolate_poses(ends[0], ends[1], 0.001)
    hover = stroke[0].copy()
    hover[:3, 3] -= 0.04 * hover[:3, 2]

    def path_from(q: np.ndarray) -> np.ndarray:
        T = robot.fk(q) @ cfg.T_flange_tcp
        down = interpolate_poses(hover, stroke[0], 0.001)
        return np.concatenate([interpolate_poses(T, hover), down, stroke]) @ T_tf

    assert _continuous(robot, path_from(np.asarray(HOME_Q_RAD)), np.asarray(HOME_Q_RAD)) is None
    assert _continuous(robot, path_from(home), home) is not None
    scene = build_scene(cfg)
    data = mujoco.MjData(scene.model)
    scene.update_back(0.0)
    scene.set_joints(data, home)
    shapes = arm_shapes(scene)
    with DepthCamera.of_scene(scene, noise=None) as camera:
        frame = camera.capture(data)
    mask = SelfFilter(shapes.shapes, shapes.link_poses(home), scene.T_base_camera).on_robot(
        deproject(frame.depth, frame.intrinsics)
    )
    u0, v0 = placement.markers_px.min(axis=0) - 70
    u1, v1 = placement.markers_px.max(axis=0) + 70
    assert not mask[int(v0) : int(v1) + 1, int(u0) : int(u1) + 1].any()
    # the back is really in the frame there (not an empty render)
    assert np.count_nonzero(frame.depth[int(v0) : int(v1) + 1, int(u0) : int(u1) + 1]) > 1000


def test_clearance_allowance_is_derived_from_the_motion_and_the_follow_lag() -> None:
    from backstroke.replan import ReplanConfig
    from backstroke.sim.clearance import follow_lag_s, motion_allowance_m

    sway = PersonMotion("sway", amplitude_m=0.01, frequency_hz=0.2)
    # not followed (the static plan; every segment the replanner does not re-plan): all of it
    assert motion_allowance_m(sway) == pytest.approx(0.01)
    lag = follow_lag_s(ReplanConfig(), 30.0)
    assert lag == pytest.approx(1 / 30 + 0.1 + 0.5 + 0.5)
    # followed: what the skin moves while the plan lags, never more than all of it
    assert motion_allowance_m(sway, lag) == pytest.approx(0.01)  # 12.6 mm/s x 1.13 s > 10 mm
    quick = ReplanConfig(max_stale_s=0.1, max_blend_s=0.1)
    lag_q = follow_lag_s(quick, 30.0)
    assert motion_allowance_m(sway, lag_q) == pytest.approx(sway.max_speed_mps * lag_q)
    assert motion_allowance_m(sway, lag_q) < 0.005
    assert motion_allowance_m(None, lag) == 0.0


def test_a_10mm_sway_is_refused_naming_the_body_and_the_allowance(tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    """±10 mm sway on the thin sample's midline: the static plan takes all 10 mm (+ breathing)
    off every segment; replanned, the descent, the stroke and the lift follow the body and
    take only what the skin moves in the follow lag (16 mm/s for 323 ms), but the holder
    passes 14.5 mm from this back on the stroke, so both are refused before moving, naming
    the person's body and why. A 20 mm shift towards the robot in 0.5 s (63 mm/s) takes 20 mm
    off even followed: refused too."""
    runs = (
        (["--motion", "sway", "--no-replan"], "mm off for the skin's motion (not followed)"),
        (["--motion", "sway", "--replan"], "(followed: 16 mm/s for a 323 ms follow lag)"),
        (["--motion", "shift", "--motion-mm", "20", "--replan"], "(followed: 63 mm/s for a"),
    )
    for k, (flags, why) in enumerate(runs):
        rc = main(
            ["demo", "--body", SAMPLE, *flags, "--strokes", "1", "--speed", "medium",
             "--out", str(tmp_path / str(k))]
        )  # fmt: skip
        assert rc == 2
        err = capsys.readouterr().err.strip().splitlines()[-1]
        assert f"from the person's body ({SAMPLE})" in err, err
        assert why in err, err
        assert "mannequin" not in err


@pytest.mark.slow
def test_a_10mm_sway_is_followed_where_the_back_leaves_room(tmp_path: Path) -> None:
    """±10 mm sway on a back with room for the follow lag: the static plan is refused before
    moving, the replanner follows (descent, stroke and lift re-aimed on every frame)."""
    out = tmp_path / "sway"
    rc = main(
        ["demo", "--body", "sample:male_middle_thin_seated", "--motion", "sway", "--strokes", "1",
         "--speed", "slow", "--out", str(out)]
    )  # fmt: skip
    assert rc == 0
    doc = json.loads((out / "report.json").read_text())
    assert doc["static"]["motion_outcome"] == "refused_before_moving"
    assert "(not followed)" in doc["static"]["refused"]
    rp = doc["replan"]
    assert rp["motion_outcome"] in ("followed", "stopped_and_retreated"), rp
    assert rp["follow_splices"] > 50
    assert rp["contact_force_max_n"] < 10.0


@pytest.mark.slow
def test_every_shipped_sample_has_a_home_on_its_stroke_branch() -> None:
    from backstroke.bodies import list_samples
    from backstroke.commands.demo_body import body_home

    names = list_samples()
    assert len(names) == 8
    for name in names:
        q = body_home(*body_scene_config(load_body(f"sample:{name}")))
        assert len(q) == 6 and all(np.isfinite(q)), name


@pytest.mark.slow
def test_demo_on_a_slouched_sample(tmp_path: Path) -> None:
    out = tmp_path / "demo"
    argv = ["demo", "--body", "sample:female_old_average_slouched", "--method", "cubic"]
    assert main([*argv, "--strokes", "1", "--speed", "medium", "--out", str(out)]) == 0
    doc = json.loads((out / "report.json").read_text())
    assert doc["body"]["phenotype"]["posture"] == "slouched"
    assert doc["cubic"]["strokes"] == 1 and doc["cubic"]["theta_error_max_deg"] < 10.0


@pytest.mark.slow
def test_a_sharply_bent_back_gets_its_return_path(tmp_path: Path) -> None:
    """The extreme thin, tall, slouched man: his hover path turns so fast over the upper back
    that the thinned return path needed a wrist step past the IK bound and the session was
    refused before it moved; the whole hover path takes the arm back."""
    import importlib.util

    if importlib.util.find_spec("anny") is None:
        pytest.skip("needs ANNY's data: pip install --no-deps anny")
    spec = "anny:gender=1,age=0.667,muscle=0,weight=0,height=1,proportions=0,posture=slouched"
    out = tmp_path / "demo"
    argv = ["demo", "--body", spec, "--method", "surface", "--strokes", "2", "--speed", "medium"]
    assert main([*argv, "--out", str(out)]) == 0
    doc = json.loads((out / "report.json").read_text())
    assert doc["surface"]["strokes"] == 2
    assert doc["surface"]["theta_error_mean_deg"] < 1.0


@pytest.mark.slow
def test_a_lift_that_hides_the_back_does_not_end_the_session(tmp_path: Path) -> None:
    """On this slouched sample the lifting arm hides the back from the camera: the replanner
    went stale and the session stopped after one stroke. The lift now goes on as last aimed
    and the next descent looks afresh."""
    out = tmp_path / "demo"
    argv = ["demo", "--body", "sample:male_old_heavy_slouched", "--breathing", "--replan"]
    assert main([*argv, "--strokes", "2", "--speed", "medium", "--out", str(out)]) == 0
    doc = json.loads((out / "report.json").read_text())
    assert doc["replan"]["strokes"] == 2 and not doc["replan"]["stopped"], doc["replan"]


@pytest.mark.slow
def test_a_home_is_derived_when_the_fixed_one_hides_the_stroke(tmp_path: Path) -> None:
    """Turned 10°, this sample's stroke lay behind the arm at the fixed home ("the camera
    cannot see the stroke: upper_arm_link is in the way"); the home is now derived for it."""
    out = tmp_path / "demo"
    argv = ["demo", "--body", "sample:female_middle_heavy_seated", "--body-yaw-deg", "-10"]
    assert main([*argv, "--strokes", "1", "--speed", "medium", "--out", str(out)]) == 0
    doc = json.loads((out / "report.json").read_text())
    assert doc["surface"]["strokes"] == 1 and doc["surface"]["theta_error_max_deg"] < 2.0


def test_the_clearance_check_refuses_an_arm_through_the_camera_housing() -> None:
    """MuJoCo collides the arm with the D435's housing and the stool, so an arm path through
    one stalls there (the pad never reaches the back); the clearance check now knows them
    and refuses such a motion before anything moves, naming what is in the way."""
    from backstroke.errors import SafetyError
    from backstroke.robot import UR3e
    from backstroke.sim.clearance import (
        FIXTURE_CLEARANCE_M,
        arm_shapes,
        check_clearance,
        fixture_clearance,
        scene_fixtures,
    )
    from backstroke.sim.session import HOME_Q_RAD
    from backstroke.sim.timing import JointTrajectory

    scene = build_scene()
    fixtures = scene_fixtures(scene)
    assert {"d435_housing", "seat", "stool_leg"} <= {name for name, _ in fixtures}
    shapes = arm_shapes(scene)
    # the demo's home is well clear of them
    assert fixture_clearance(fixtures, shapes, np.asarray(HOME_Q_RAD))[2] > 0.1
    # the pad's centre 1.5 cm behind the lens: inside the housing
    T = scene.T_base_camera.copy()
    T[:3, 3] -= 0.015 * T[:3, 2]
    robot = UR3e(tcp=scene.config.T_flange_tcp)
    q = None
    for flip in (np.eye(4), np.diag([1.0, -1.0, -1.0, 1.0])):
        sols, counts = robot.ik_all((T @ flip)[None])
        if counts[0]:
            q = sols[0, 0]
            break
    assert q is not None
    shape, fixture, dist, _ = fixture_clearance(fixtures, shapes, q)
    assert fixture == "d435_housing" and dist < FIXTURE_CLEARANCE_M
    qs = np.vstack([HOME_Q_RAD, q])
    traj = JointTrajectory(
        0.0,
        0.05,
        qs,
        np.zeros_like(qs),
        np.zeros_like(qs),
        np.zeros(2),
        np.zeros(2, bool),
        "approach",
    )
    with pytest.raises(SafetyError, match="D435 camera's housing"):
        check_clearance(scene, [traj], 0.001)


def test_a_derived_home_keeps_the_arm_out_of_the_camera_housing() -> None:
    """male_middle_average_seated at +80 mm: the fixed home hides the stroke, and the home
    derived for it had the upper arm 5 mm inside the D435's housing, against which MuJoCo
    held the arm 0.54 rad off its commanded joints, the pad 10 cm short of the back when the
    stroke began ("no contact within 0.6 s of the stroke's start"). The derived home and its
    way to the stroke and back now stay clear of the camera and the stool."""
    import mujoco

    from backstroke.sim.body_home import body_home_q_rad
    from backstroke.sim.session import HOME_Q_RAD

    cfg, placement = body_scene_config(
        load_body("sample:male_middle_average_seated"), offset_m=0.08
    )
    home = body_home_q_rad(cfg, placement, HOME_Q_RAD)
    assert home != HOME_Q_RAD
    scene = build_scene(cfg)
    data = mujoco.MjData(scene.model)
    scene.set_joints(data, np.asarray(home))
    mujoco.mj_forward(scene.model, data)
    robot_geoms = {g for g in range(scene.model.ngeom) if scene.model.geom_contype[g] & 2}
    arm_contacts = [
        (int(c.geom1), int(c.geom2), float(c.dist))
        for c in data.contact[: data.ncon]
        if {int(c.geom1), int(c.geom2)} & robot_geoms
    ]
    assert arm_contacts == []


#: The home the derivation chose for male_middle_average_seated at +80 mm before it knew the
#: camera's housing (rad): the upper arm 5 mm inside it.
_HOME_IN_THE_HOUSING_RAD = (-1.0207, -1.5574, -1.2240, 2.2380, -2.5774, 2.7068)


@pytest.mark.slow
def test_an_arm_held_by_a_fixture_stops_the_session_naming_it(monkeypatch) -> None:  # type: ignore[no-untyped-def]
    """Before anything moves the clearance check refuses that home; past the check (its
    fixture clearance switched off here) the session stops at once, naming what holds the
    arm, instead of 3 s later with "no contact within 0.6 s of the stroke's start"."""
    from backstroke.errors import SafetyError
    from backstroke.sim import clearance
    from backstroke.sim.force_control import ForceControlConfig
    from backstroke.sim.session import SessionConfig, run_session

    scene_cfg, _ = body_scene_config(load_body("sample:male_middle_average_seated"), offset_m=0.08)
    cfg = SessionConfig(
        method="surface",
        strokes=1,
        home_q_rad=_HOME_IN_THE_HOUSING_RAD,
        scene=scene_cfg,
        force_control=ForceControlConfig(),
    )
    with pytest.raises(
        SafetyError,
        match=r"approach: the arm's upper_arm_link would come .* "
        r"inside the D435 camera's housing",
    ):
        run_session(cfg)
    monkeypatch.setattr(clearance, "FIXTURE_CLEARANCE_M", -1.0)
    r = run_session(cfg)
    assert (
        r.stopped
        and r.stop_reason.startswith("the arm's upper_arm_link ran")
        and "into the D435 camera's housing at t = 0.00 s (approach)" in r.stop_reason
    )
    # the replanned session's own loop stops the same way
    from backstroke.sim.replan_session import BreathingConfig, run_breathing_session

    b = run_breathing_session(BreathingConfig(session=cfg))
    assert b.result.stopped and b.result.stop_reason.startswith("the arm's upper_arm_link ran")


@pytest.mark.slow
def test_a_stroke_80_mm_beside_the_spine_strokes(tmp_path: Path) -> None:
    """male_middle_average_seated at +80 mm: refused at the stroke's start ("no contact")
    while the arm stalled against the camera's housing; now its home keeps clear of it."""
    out = tmp_path / "demo"
    argv = ["demo", "--body", "sample:male_middle_average_seated", "--stroke-offset-mm", "80"]
    assert main([*argv, "--method", "surface", "--strokes", "1", "--out", str(out)]) == 0
    doc = json.loads((out / "report.json").read_text())
    s = doc["surface"]
    assert s["strokes"] == 1 and s["theta_error_max_deg"] < 2.0 and s["contact_lost_s"] == 0.0


@pytest.mark.slow
def test_a_home_on_the_edge_of_a_branch_change_is_replaced(tmp_path: Path) -> None:
    """An ANNY woman nobody had run (tall, upright), 50 mm beside the spine: the fixed home's
    path to the mesh's stroke stayed on one IK branch, but a 1° tilt of the tool flipped the
    wrist, and the plan's own descent did ("descend: … an IK branch change … wrist_3_joint
    would turn 2.56 rad at once"; refused before moving). A home whose path keeps its branch
    with the tool tilted 2° either way is derived instead, and the stroke runs."""
    import importlib.util

    if importlib.util.find_spec("anny") is None:
        pytest.skip("needs ANNY's data: pip install --no-deps anny")
    from backstroke.sim.body_home import body_home_q_rad
    from backstroke.sim.session import HOME_Q_RAD

    spec = (
        "anny:gender=0,age=0.881,muscle=0.82,weight=0.58,height=0.99,proportions=0.83,"
        "posture=upright"
    )
    cfg, placement = body_scene_config(load_body(spec), offset_m=0.05)
    assert body_home_q_rad(cfg, placement, HOME_Q_RAD) != HOME_Q_RAD
    out = tmp_path / "demo"
    argv = ["demo", "--body", spec, "--stroke-offset-mm", "50", "--method", "surface"]
    assert main([*argv, "--strokes", "1", "--speed", "medium", "--out", str(out)]) == 0
    doc = json.loads((out / "report.json").read_text())
    assert doc["surface"]["strokes"] == 1
    assert doc["surface"]["theta_error_mean_deg"] < 0.5
    assert doc["surface"]["theta_error_max_deg"] < 2.0
