"""The fourth outsiders' pass on the command line, the plan file and the exports: each case
here failed before its fix (a traceback-free but wrong exit 3, a flag silently dropped or
overridden, or a robot motion off the planned path) and is now one line, exit 2."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from _cli import refused as _refused

import backstroke
from backstroke import STROKE_SEED_RAD, UR3e
from backstroke.cli import main
from backstroke.errors import SafetyError
from backstroke.export import stroke_trajectory
from backstroke.ur.path_check import MAX_PATH_DEVIATION_M, path_deviation_m


@pytest.fixture(scope="module")
def sample() -> backstroke.Sample:
    return backstroke.load_sample()


def _robot_plan(sample: backstroke.Sample) -> tuple[UR3e, backstroke.StrokePlan]:
    """The sample's arm and its robot-frame plan."""
    arm = UR3e(tcp=sample.T_flange_tcp)
    plan = backstroke.plan_stroke(
        sample.depth,
        sample.intrinsics,
        sample.start_px,
        sample.end_px,
        T_robot_camera=sample.T_robot_camera,
    )
    return arm, plan


@pytest.fixture(scope="module")
def plan_doc(sample: backstroke.Sample) -> dict[str, Any]:
    """A robot-frame plan with joints, as `backstroke plan --sample --ik` writes it."""
    arm, plan = _robot_plan(sample)
    doc = plan.to_json()
    doc["joints"] = arm.ik_path(plan.poses, STROKE_SEED_RAD).tolist()
    doc["T_flange_tcp"] = arm.T_flange_tcp.tolist()
    return doc


def _write_joints(tmp_path: Path, doc: dict[str, Any], joints: np.ndarray, name: str) -> str:
    """``doc`` with ``joints`` and positions/poses their FK: consistent at every waypoint."""
    T = UR3e(tcp=np.asarray(doc["T_flange_tcp"])).fk(joints)
    out = dict(doc, joints=joints.tolist(), positions=T[:, :3, 3].tolist(), poses=T.tolist())
    p = tmp_path / name
    p.write_text(json.dumps(out))
    return str(p)


@pytest.mark.parametrize(
    ("argv", "match"),
    [
        # argparse kept the last of a repeated option: planned from (400, 100), not (456, 111)
        (["plan", "--sample", "--start", "456,111", "--start", "400,100"], "--start: given more"),
        (["plan", "--sample", "--method", "cubic", "--method", "linear"], "--method: given"),
        (["run", "p.json", "--dry-run", "--speed", "slow", "--speed", "0.2"], "--speed: given"),
        # an empty value read as "not given": camera frame, stdout, the shipped arm, no file
        (["plan", "--sample", "--extrinsics", ""], "--extrinsics: expected a value, got an"),
        (["plan", "--sample", "--out", ""], "--out: expected a value"),
        (["plan", "--sample", "--ik", "--trajectory", ""], "--trajectory: expected a value"),
        (["plan", "--sample", "--ik", "--tcp", ""], "--tcp: expected a value"),
        (["run", "p.json", "--dry-run", "--urdf", ""], "--urdf: expected a value"),
        (["run", ""], "PLAN.json: expected a value"),
        # one method's settings with another method: no effect, nothing said
        (["plan", "--sample", "--band", "3"], "--band applies to --method cubic/linear only"),
        (["plan", "--sample", "--lateral", "in_plane"], "--lateral applies to --method cubic"),
        (["plan", "--sample", "--method", "cubic", "--pad-mm", "20"], "--pad-mm applies to"),
        (["plan", "--sample", "--method", "linear", "--edge-mm", "0"], "--edge-mm applies to"),
        (["plan", "--sample", "--method", "cubic", "--max-noise-mm", "0"], "--max-noise-mm"),
        (["plan", "--sample", "--method", "cubic", "--min-bend-mm", "0"], "--min-bend-mm"),
        # exit 3 before: rerun's file sink raised a RuntimeError
        (["plan", "--sample", "--rerun-save", "/nonexistent/dir/x.rrd"], "does not exist"),
        # exit 3 before: MemoryError allocating a 1e9 s ramp at 500 Hz
        (["run", "p.json", "--dry-run", "--ramp-s", "1e9"], "--ramp-s: expected a number in"),
    ],
)
def test_flags_that_were_dropped_overridden_or_crashed(
    argv: list[str], match: str, capsys: pytest.CaptureFixture[str]
) -> None:
    _refused(capsys, argv, match)


def test_the_method_flags_at_their_defaults_or_for_their_method_still_plan(
    capsys: pytest.CaptureFixture[str],
) -> None:
    for argv in (
        ["plan", "--sample", "--method", "cubic", "--band", "3", "--lateral", "in_plane"],
        ["plan", "--sample", "--pad-mm", "8", "--band", "0", "--lateral", "constant"],
    ):
        assert main(argv) == 0, capsys.readouterr().err
        assert json.loads(capsys.readouterr().out)["n_points"] > 0


def test_an_unparsable_urdf_is_one_line(
    tmp_path: Path, plan_doc: dict[str, Any], capsys: pytest.CaptureFixture[str]
) -> None:
    # yourdfpy logged two lines of its own above the refusal (seen by a process's stderr, not
    # by pytest, whose log capture takes them)
    import subprocess
    import sys

    plan = _write_joints(tmp_path, plan_doc, np.asarray(plan_doc["joints"]), "plan.json")
    (tmp_path / "robot.urdf").write_text('{"not": "xml"}')
    argv = ["run", plan, "--dry-run", "--urdf", str(tmp_path / "robot.urdf")]
    out = subprocess.run(
        [sys.executable, "-m", "backstroke", *argv], capture_output=True, text=True, timeout=60
    )
    assert out.returncode == 2, out
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and "cannot parse URDF" in lines[0], out.stderr


def test_a_multi_line_refusal_is_printed_on_one_line(capsys: pytest.CaptureFixture[str]) -> None:
    from backstroke.cli import one_line

    assert one_line("first\n  second\n\nthird") == "first / second / third"


def test_a_thinned_plan_is_refused_before_the_arm_leaves_its_path(
    tmp_path: Path, plan_doc: dict[str, Any], capsys: pytest.CaptureFixture[str]
) -> None:
    joints = np.asarray(plan_doc["joints"])
    full = _write_joints(tmp_path, plan_doc, joints, "full.json")
    assert main(["run", full, "--dry-run"]) == 0, capsys.readouterr().err
    capsys.readouterr()
    # both ends FK-consistent, nothing between: the stream swung the TCP 65 mm off the stroke
    two = _write_joints(tmp_path, plan_doc, joints[[0, -1]], "two.json")
    _refused(capsys, ["run", two, "--dry-run"], "the joint path is not continuous")
    # these two were refused before, for a reason that hid the cause ("the joint limits allow
    # under 20% of the requested speed … near a singularity"); now they name it.
    # The same poses on another IK branch from waypoint 100 on (FK-consistent everywhere):
    arm = UR3e(tcp=np.asarray(plan_doc["T_flange_tcp"]))
    poses = np.asarray(plan_doc["poses"]).reshape(-1, 4, 4)
    alts = arm.ik_all(poses[100:])[0]
    other = int(np.nanargmax(np.abs(alts[0] - joints[100]).max(axis=1)))
    assert np.isfinite(alts[:, other]).all()
    spliced = np.vstack([joints[:100], alts[:, other]])
    flip = _write_joints(tmp_path, plan_doc, spliced, "flip.json")
    _refused(capsys, ["run", flip, "--dry-run"], "from joints[99] to joints[100]")
    # a full wrist turn between two waypoints: the same poses, the tool spun once on the back
    turned = joints.copy()
    turned[100:, 5] += 2 * np.pi
    spun = _write_joints(tmp_path, plan_doc, turned, "spun.json")
    _refused(capsys, ["run", spun, "--dry-run"], "joint 5 turns 6.2")


def test_the_path_between_waypoints_is_measured(plan_doc: dict[str, Any]) -> None:
    arm = UR3e(tcp=np.asarray(plan_doc["T_flange_tcp"]))
    joints = np.asarray(plan_doc["joints"])
    pos = arm.fk(joints)[:, :3, 3]
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(pos, axis=0), axis=1))])
    # joint-space midpoints of the full path: on it to within a micrometre
    mid = (joints[:-1] + joints[1:]) / 2
    dev, _ = path_deviation_m(arm, mid, (arc[:-1] + arc[1:]) / 2, pos)
    assert dev < 1e-5
    # the joint midpoint of the two ends, against the chord between them: far off
    dev2, _ = path_deviation_m(arm, (joints[:1] + joints[-1:]) / 2, arc[-1:] / 2, pos[[0, -1]])
    assert dev2 > 20 * MAX_PATH_DEVIATION_M


@pytest.mark.parametrize(("rate_hz", "ok"), [(1e-9, False), (0.5, False), (2.0, True)])
def test_an_export_too_sparse_for_a_controller_to_follow_is_refused(
    sample: backstroke.Sample, rate_hz: float, ok: bool
) -> None:
    # 1e-9 points/s wrote 2 points 10.8 s apart "within the URDF's limits": a controller
    # interpolating them swung the TCP 67 mm off the stroke
    arm, plan = _robot_plan(sample)
    if ok:
        traj = stroke_trajectory(plan, arm, STROKE_SEED_RAD, 0.028, rate_hz=rate_hz)
        assert len(traj) > 10
    else:
        with pytest.raises(SafetyError, match="between the export's points .* give a higher"):
            stroke_trajectory(plan, arm, STROKE_SEED_RAD, 0.028, rate_hz=rate_hz)


def test_cli_export_at_a_tenth_of_a_point_per_second_is_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "t.yaml"
    argv = ["plan", "--sample", "--ik", "--trajectory", str(out), "--trajectory-rate-hz", "0.1"]
    _refused(capsys, argv, "the TCP would leave the planned path by")
    assert not out.exists()


@pytest.mark.parametrize(("field", "value"), [("ppx", -10.0), ("ppx", 5000.0), ("ppy", 481.0)])
def test_a_principal_point_outside_the_image_is_refused(
    sample: backstroke.Sample, field: str, value: float
) -> None:
    # ppx = -10 planned a stroke (every viewing ray askew); 5000 was refused for a wrong reason
    d = dict(sample.intrinsics.to_dict(), **{field: value})
    with pytest.raises(backstroke.InputError, match=f"{field} = {value:g} px lies outside"):
        backstroke.Intrinsics.from_dict(d)
    edge = dict(sample.intrinsics.to_dict(), ppx=0.0, ppy=float(sample.intrinsics.height))
    assert backstroke.Intrinsics.from_dict(edge).ppy == sample.intrinsics.height


@pytest.mark.parametrize(
    "argv",
    [
        ["run", "p.json", "--dry-run", "--force-n", "3"],  # run's force control is off
        ["run", "p.json", "--force-control", "off", "--force-setpoint-ceiling-n", "4"],
        ["demo", "--force-control", "off", "--force-n", "3"],
        ["population", "--bodies", "1", "--out", "o", "--force-control", "off", "--force-n", "3"],
    ],
)
def test_a_force_set_point_without_force_control_is_refused(
    argv: list[str], capsys: pytest.CaptureFixture[str]
) -> None:
    # the stroke ran position-only and nothing said the 3 N asked for was not held
    _refused(capsys, argv, "applies with --force-control on only")


@pytest.mark.parametrize(
    ("edit", "match"),
    [
        ({"time_from_start": {"sec": 10**30, "nanosec": 0}}, "sec must be a whole number in"),
        ({"time_from_start": {"sec": 0.5, "nanosec": 0}}, "got 0.5"),  # was cut to 0
        ({"time_from_start": {"sec": 1, "nanosec": 10**9}}, "nanosec must be"),
        ({"positions": [True] * 6}, "positions must be a list of numbers"),  # was 1 rad
        ({"positions": ["1e-05"] * 6}, "positions must be a list of numbers"),  # YAML 1.1 text
    ],
)
def test_a_read_trajectory_holds_plain_whole_stamps_and_numbers(
    tmp_path: Path, edit: dict[str, Any], match: str
) -> None:
    from backstroke.export import read_trajectory

    names = list(UR3e().joint_names)
    points = [
        {"positions": [0.1 * k] * 6, "time_from_start": {"sec": k, "nanosec": 0}} for k in range(5)
    ]
    msg = {"joint_names": names, "points": points}
    (tmp_path / "ok.json").write_text(json.dumps(msg))
    assert len(read_trajectory(tmp_path / "ok.json")) == 5
    points[3] = dict(points[3], **edit)
    (tmp_path / "bad.json").write_text(json.dumps(msg))
    with pytest.raises(backstroke.InputError, match=match):
        read_trajectory(tmp_path / "bad.json")


def test_a_refused_plan_leaves_no_recording_behind(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    pytest.importorskip("rerun")
    rrd = tmp_path / "refused.rrd"
    argv = ["plan", "--sample", "--end", "456,460", "--rerun-save", str(rrd)]
    _refused(capsys, argv, "beyond the last valid depth sample")
    assert not rrd.exists()  # a 3 kB recording of nothing was left, as if written


@pytest.mark.parametrize(
    ("extra", "match"),
    [
        (["--bodies", str(10**11)], "--bodies must be in 0..100,000"),  # ran for ever
        (["--bodies", "2", "--methods", "surface,cubic,surface"], "'surface' is listed twice"),
        (["--bodies", "2", "--speeds", "slow,slow"], "speed 'slow' is listed twice"),
    ],
)
def test_a_population_sweep_is_bounded_and_lists_each_method_once(
    tmp_path: Path, extra: list[str], match: str, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "o"
    _refused(capsys, ["population", *extra, "--geometric", "--out", str(out)], match)
    assert not out.exists()


def test_a_plan_file_without_a_frame_says_so(
    tmp_path: Path, plan_doc: dict[str, Any], capsys: pytest.CaptureFixture[str]
) -> None:
    doc = dict(plan_doc)
    doc.pop("frame")
    (tmp_path / "p.json").write_text(json.dumps(doc))
    # it read "is in the None frame"
    _refused(capsys, ["run", str(tmp_path / "p.json"), "--dry-run"], "names no 'frame'")


@pytest.mark.parametrize(("fx", "fy"), [(400.0, 4000.0), (4000.0, 400.0), (400.0, 190.0)])
def test_focal_lengths_of_far_from_square_pixels_are_refused(fx: float, fy: float) -> None:
    # fy = 10·fx had been refused as "the back bends too tightly" (the band sized with one f)
    with pytest.raises(backstroke.InputError, match=r"fy / fx = .*pixels are near square"):
        backstroke.Intrinsics(848, 480, fx, fy, 424.0, 240.0)
    backstroke.Intrinsics(848, 480, fx, fx * 1.01, 424.0, 240.0)  # a real camera's 1 %
