"""Trajectory export: trajectory_msgs/JointTrajectory YAML/JSON and CSV, validated against the
URDF before writing, read back equal; and `backstroke plan --sample --ik --trajectory`."""

from __future__ import annotations

import json
import re
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import yaml

import backstroke
from backstroke.cli import main
from backstroke.export import (
    ExportedTrajectory,
    _yaml_float,
    parse_speed_mps,
    read_trajectory,
    stroke_trajectory,
    write_trajectory,
)
from backstroke.ur.validate import StreamLimits

URDF_JOINTS = (
    "shoulder_pan_joint",
    "shoulder_lift_joint",
    "elbow_joint",
    "wrist_1_joint",
    "wrist_2_joint",
    "wrist_3_joint",
)


@pytest.fixture(scope="module")
def sample_stroke() -> tuple[backstroke.StrokePlan, backstroke.UrArm]:
    s = backstroke.load_sample()
    plan = backstroke.plan_stroke(
        s.depth, s.intrinsics, s.start_px, s.end_px, T_robot_camera=s.T_robot_camera
    )
    return plan, backstroke.UR3e(tcp=s.T_flange_tcp)


def test_sample_carries_the_demos_transform_and_tcp() -> None:
    from backstroke.sim.scene import SceneConfig, build_scene

    s = backstroke.load_sample()
    np.testing.assert_allclose(s.T_robot_camera, build_scene().T_base_camera, atol=1e-12)
    np.testing.assert_allclose(s.T_flange_tcp, SceneConfig().T_flange_tcp, atol=1e-15)


@pytest.mark.parametrize("suffix", [".yaml", ".json", ".csv"])
def test_round_trip(tmp_path: Path, sample_stroke, suffix: str) -> None:  # type: ignore[no-untyped-def]
    plan, arm = sample_stroke
    traj = stroke_trajectory(plan, arm, backstroke.STROKE_SEED_RAD, 0.028)
    assert traj.joint_names == URDF_JOINTS == arm.joint_names
    path = tmp_path / f"traj{suffix}"
    write_trajectory(traj, path, arm)
    back = read_trajectory(path)
    assert back.joint_names == traj.joint_names
    np.testing.assert_array_equal(back.time_from_start_ns, traj.time_from_start_ns)
    np.testing.assert_array_equal(back.positions_rad, traj.positions_rad)
    if suffix == ".csv":
        assert back.velocities_rad_s is None and back.accelerations_rad_s2 is None
    else:
        np.testing.assert_array_equal(back.velocities_rad_s, traj.velocities_rad_s)
        np.testing.assert_array_equal(back.accelerations_rad_s2, traj.accelerations_rad_s2)
        assert back.frame_id == "base"


def test_yaml_is_the_ros2_message(tmp_path: Path, sample_stroke) -> None:  # type: ignore[no-untyped-def]
    plan, arm = sample_stroke
    traj = stroke_trajectory(plan, arm, backstroke.STROKE_SEED_RAD, 0.085, rate_hz=20)
    path = tmp_path / "t.yaml"
    write_trajectory(traj, path, arm)
    msg = yaml.safe_load(path.read_text())  # `ros2 topic pub` parses the message with it
    assert set(msg) == {"header", "joint_names", "points"}
    assert msg["header"] == {"stamp": {"sec": 0, "nanosec": 0}, "frame_id": "base"}
    assert tuple(msg["joint_names"]) == URDF_JOINTS
    pts = msg["points"]
    assert set(pts[0]) == {"positions", "velocities", "accelerations", "effort", "time_from_start"}
    for p in pts:
        assert all(
            isinstance(v, float) for k in ("positions", "velocities", "accelerations") for v in p[k]
        )
        tfs = p["time_from_start"]
        assert isinstance(tfs["sec"], int) and 0 <= tfs["nanosec"] < 10**9
    ns = [p["time_from_start"]["sec"] * 10**9 + p["time_from_start"]["nanosec"] for p in pts]
    gaps = np.diff(ns)
    assert ns[0] == 0 and (gaps[:-1] == 50_000_000).all() and 0 < gaps[-1] <= 50_000_000
    # starts and ends at rest
    assert np.allclose(pts[0]["velocities"], 0, atol=1e-9)
    assert np.allclose(pts[-1]["velocities"], 0, atol=1e-9)
    assert len(path.read_bytes()) < 128 * 1024  # fits one command-line argument at 20 Hz
    # JSON is the same message
    write_trajectory(traj, tmp_path / "t.json", arm)
    assert json.loads((tmp_path / "t.json").read_text()) == msg


def test_yaml_floats_stay_floats() -> None:
    for x in (1e-05, -3e-12, 2.5e20, 0.1, -0.0, 1.0, 123456789.0):
        s = _yaml_float(x)
        back = yaml.safe_load(s)
        assert isinstance(back, float) and back == x, s


def test_refused_before_writing(tmp_path: Path, sample_stroke) -> None:  # type: ignore[no-untyped-def]
    plan, arm = sample_stroke
    traj = stroke_trajectory(plan, arm, backstroke.STROKE_SEED_RAD, 0.028)
    path = tmp_path / "t.yaml"
    q = traj.positions_rad.copy()
    q[100, 2] = 3.5  # elbow beyond ±π
    with pytest.raises(backstroke.SafetyError, match="point 100: elbow_joint"):
        write_trajectory(replace(traj, positions_rad=q), path, arm)
    v = traj.velocities_rad_s.copy()
    v[7, 4] = 7.0  # wrist 2 over 2π rad/s
    with pytest.raises(backstroke.SafetyError, match="point 7: wrist_2_joint velocity"):
        write_trajectory(replace(traj, velocities_rad_s=v), path, arm)
    # a jump between samples is a finite-difference velocity the stream check refuses
    q = traj.positions_rad.copy()
    q[200:, 0] += 0.05
    with pytest.raises(backstroke.SafetyError, match="refusing to send the stream"):
        write_trajectory(replace(traj, positions_rad=q), path, arm)
    with pytest.raises(backstroke.InputError, match="not the URDF's"):
        write_trajectory(replace(traj, joint_names=tuple("abcdef")), path, arm)
    assert not path.exists()
    with pytest.raises(backstroke.InputError, match=r"\.yaml, \.yml, \.json or \.csv"):
        write_trajectory(traj, tmp_path / "t.txt", arm)
    # a speed the joint limits do not allow is refused by the time law, not written slower
    with pytest.raises(backstroke.SafetyError):
        stroke_trajectory(
            plan,
            arm,
            backstroke.STROKE_SEED_RAD,
            0.25,
            limits=StreamLimits(max_joint_accel_rad_s2=0.2),
        )


def test_bad_files_are_one_line_errors(tmp_path: Path) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_text("joint_names: [a]\npoints: 3\n")
    with pytest.raises(backstroke.InputError, match="not a trajectory_msgs/JointTrajectory"):
        read_trajectory(bad)
    csv = tmp_path / "bad.csv"
    csv.write_text("time_s,q1\n0,1\n")
    with pytest.raises(backstroke.InputError, match="1 joint columns, expected 6"):
        read_trajectory(csv)
    with pytest.raises(backstroke.InputError, match="does not exist|cannot read"):
        read_trajectory(tmp_path / "missing.json")
    with pytest.raises(backstroke.InputError, match="increase strictly"):
        ExportedTrajectory(URDF_JOINTS, np.array([0, 0]), np.zeros((2, 6)), None, None)
    assert parse_speed_mps("slow") == 0.028 and parse_speed_mps("0.05") == 0.05
    for text in ("fast", "0", "1", "nan"):
        with pytest.raises(backstroke.InputError, match="--speed"):
            parse_speed_mps(text)


def test_quintic_resampling_reproduces_the_time_law(sample_stroke) -> None:  # type: ignore[no-untyped-def]
    plan, arm = sample_stroke
    full = stroke_trajectory(plan, arm, backstroke.STROKE_SEED_RAD, 0.028)
    sparse = stroke_trajectory(plan, arm, backstroke.STROKE_SEED_RAD, 0.028, rate_hz=50)
    jt = sparse.to_joint_trajectory(dt_s=0.002)
    assert len(jt) == len(full)
    assert np.max(np.abs(jt.q_rad - full.positions_rad)) < 2e-5
    assert np.max(np.abs(jt.qd_rad_s - full.velocities_rad_s)) < 2e-3
    exact = full.to_joint_trajectory()
    np.testing.assert_allclose(exact.q_rad, full.positions_rad, atol=1e-12)


def run_cli(capsys, *args: str) -> tuple[int, str, str]:  # type: ignore[no-untyped-def]
    code = main(list(args))
    out, err = capsys.readouterr()
    return code, out, err


def test_cli_sample_trajectory(tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    out = tmp_path / "traj.yaml"
    code, stdout, err = run_cli(
        capsys,
        "plan",
        "--sample",
        "--ik",
        "--trajectory",
        str(out),
        "--out",
        str(tmp_path / "plan.json"),
    )
    assert code == 0, err
    assert f"wrote {out}" in err
    traj = read_trajectory(out)
    doc = json.loads((tmp_path / "plan.json").read_text())
    assert doc["frame"] == "robot"
    np.testing.assert_allclose(traj.positions_rad[0], doc["joints"][0], atol=1e-9)
    np.testing.assert_allclose(traj.positions_rad[-1], doc["joints"][-1], atol=1e-9)
    # 26 cm at the cruise speed plus the ramps. The sample's stroke ends near the UR3e's full
    # reach, where the elbow's speed per metre of path grows fast: the time law may cruise a
    # little under the asked 2.8 cm/s to stay inside the joint limits, and then says so.
    m = re.search(r"cruising at ([0-9.]+) cm/s", err)
    assert m is not None, err
    cruise = float(m.group(1)) / 100
    assert 0.9 * 0.028 <= cruise <= 0.028 + 1e-4
    assert (cruise < 0.028 - 1e-4) == ("(joint limits; 2.8 asked)" in err)
    length = float(np.linalg.norm(np.diff(np.asarray(doc["positions"]), axis=0), axis=1).sum())
    assert abs(traj.duration_s - (length / cruise + 0.3)) < 0.5
    code, _, err = run_cli(
        capsys,
        "plan",
        "--sample",
        "--ik",
        "--trajectory",
        str(tmp_path / "t.csv"),
        "--speed",
        "medium",
        "--trajectory-rate-hz",
        "100",
    )
    assert code == 0, err
    assert "(100 points/s, 10 ms apart)" in err, err
    csv_traj = read_trajectory(tmp_path / "t.csv")
    assert np.all(np.diff(csv_traj.time_from_start_ns)[:-1] == 10_000_000)
    assert csv_traj.duration_s < traj.duration_s


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--sample", "--trajectory", "t.yaml"], "--trajectory only applies with --ik"),
        (["--sample", "--ik", "--trajectory", "t.txt"], ".yaml, .yml, .json or .csv"),
        (["--sample", "--ik", "--speed", "slow"], "--speed only applies with --trajectory"),
        (["--sample", "--ik", "--trajectory", "t.yaml", "--speed", "fast"], "--speed"),
        (
            ["--sample", "--ik", "--trajectory", "t.csv", "--trajectory-rate-hz", "600"],
            "above the trajectory's servo rate (500 Hz)",
        ),
    ],
)
def test_cli_refusals(tmp_path: Path, capsys, args: list[str], message: str) -> None:  # type: ignore[no-untyped-def]
    code, _, err = run_cli(
        capsys, "plan", *[str(tmp_path / a) if a.startswith("t.") else a for a in args]
    )
    assert code == 2
    assert message in err and len(err.strip().splitlines()) == 1
