"""``backstroke run`` trusts nothing in the plan file (issue 13, part 5): positions and poses
must be the FK of the joints at the tool, JSON that is not plain numbers is refused with exit 2
and one line, and the TCP speed ceiling is checked at the tool (TCP from the plan or --tcp)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from _cli import refused as _refused

from backstroke import UR3e
from backstroke.cli import main

Q0 = np.array([0.0, -1.2, 1.2, -1.5, -1.57, 0.0])
#: A tool 0.2 m out along the flange's z.
T_TOOL = np.array([[1.0, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0.2], [0, 0, 0, 1]])


def _joints(n: int = 200, wrist: float = 0.0) -> np.ndarray:
    s = np.linspace(0.0, 1.0, n)[:, None]
    return Q0 + s * np.array([0.05, 0.04, -0.06, 0.02 + wrist, wrist, 0.03])


def _doc(joints: np.ndarray, tcp: np.ndarray | None = None, **extra: Any) -> dict[str, Any]:
    """A plan as `backstroke plan --ik` writes it: positions and poses the FK at the tool."""
    T = UR3e(tcp=tcp).fk(joints)
    doc: dict[str, Any] = {
        "frame": "robot",
        "joints": joints.tolist(),
        "positions": T[:, :3, 3].tolist(),
        "poses": T.tolist(),
    }
    if tcp is not None:
        doc["T_flange_tcp"] = tcp.tolist()
    doc.update(extra)
    return doc


def _write(tmp_path: Path, doc: dict[str, Any] | str, name: str = "plan.json") -> str:
    p = tmp_path / name
    p.write_text(doc if isinstance(doc, str) else json.dumps(doc))
    return str(p)


def test_a_consistent_plan_dry_runs(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["run", _write(tmp_path, _doc(_joints())), "--dry-run"]) == 0
    assert "within all limits" in capsys.readouterr().out
    assert main(["run", _write(tmp_path, _doc(_joints(), T_TOOL)), "--dry-run"]) == 0


def test_positions_that_are_not_the_fk_of_the_joints_are_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    good = _doc(_joints())
    pos = np.asarray(good["positions"])
    scaled = dict(good, positions=(pos[0] + 0.1 * (pos - pos[0])).tolist())
    _refused(capsys, ["run", _write(tmp_path, scaled), "--dry-run"], "positions", "FK")
    reversed_ = dict(good, positions=pos[::-1].tolist())
    _refused(capsys, ["run", _write(tmp_path, reversed_), "--dry-run"], "positions")
    poses = np.asarray(good["poses"]).reshape(-1, 4, 4)
    turned = poses.copy()
    turned[:, :3, :3] = turned[:, :3, :3] @ np.array([[0.0, -1, 0], [1, 0, 0], [0, 0, 1]])
    bad_poses = dict(good, poses=turned.tolist())
    _refused(capsys, ["run", _write(tmp_path, bad_poses), "--dry-run"], "poses", "FK")


@pytest.mark.parametrize(
    ("text", "needle"),
    [
        ('"joints": [[true, 0, 0, 0, 0, 0], [0.1, 0, 0, 0, 0, 0]]', "joints[0][0]"),
        ('"joints": [[NaN, 0, 0, 0, 0, 0], [0.1, 0, 0, 0, 0, 0]]', "NaN"),
        ('"joints": [[Infinity, 0, 0, 0, 0, 0], [0.1, 0, 0, 0, 0, 0]]', "Infinity"),
        ('"joints": [[null, 0, 0, 0, 0, 0], [0.1, 0, 0, 0, 0, 0]]', "joints[0][0]"),
        ('"joints": [["0.1", 0, 0, 0, 0, 0], [0.1, 0, 0, 0, 0, 0]]', "joints[0][0]"),
        ('"joints": [[0, 0, 0, 0, 0, 0], [0.1, 0, 0, 0, 0]]', "joints[1]"),
        ('"joints": [0, 0, 0, 0, 0, 0]', "joints[0]"),
        ('"joints": {"a": 1}', "joints"),
        ('"joints": [[1e400, 0, 0, 0, 0, 0], [0.1, 0, 0, 0, 0, 0]]', "joints[0][0]"),
        ('"joints": [[' + "9" * 5000 + ", 0, 0, 0, 0, 0], [0.1, 0, 0, 0, 0, 0]]", "JSON"),
    ],
)
def test_joints_that_are_not_plain_numbers_are_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], text: str, needle: str
) -> None:
    body = '{"frame": "robot", ' + text + ', "positions": [[0, 0, 0], [0.1, 0, 0]]}'
    _refused(capsys, ["run", _write(tmp_path, body), "--dry-run"], needle)


def test_positions_and_poses_that_are_not_plain_numbers_are_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    good = _doc(_joints(5))
    for key, value, needle in [
        ("positions", [[True, 0, 0]] * 5, "positions[0][0]"),
        ("positions", [[0, 0]] * 5, "positions[0]"),
        ("positions", None, "positions"),
        ("poses", [[[0.0] * 4] * 3] * 5, "poses[0]"),
        ("poses", "x", "poses"),
        ("T_flange_tcp", [[1, 0, 0, 0]] * 4, "T_flange_tcp"),
    ]:
        _refused(capsys, ["run", _write(tmp_path, dict(good, **{key: value})), "--dry-run"], needle)


def test_the_tcp_ceiling_is_checked_at_the_tool(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    joints = _joints(200, wrist=0.6)  # the wrist swings the tool far more than the flange
    plan = _write(tmp_path, _doc(joints, T_TOOL))
    assert main(["run", plan, "--dry-run", "--speed", "medium"]) == 0
    out = capsys.readouterr().out
    peak = float(out.split("peak TCP speed ")[1].split(" m/s")[0])
    # the time law runs the tool at the requested speed: the report is the tool's
    assert peak == pytest.approx(0.085, rel=0.05)
    # the flange moves at well under half that: a ceiling between the two must refuse
    assert main(["run", plan, "--dry-run", "--speed", "medium", "--max-tcp-speed", "0.06"]) == 2
    assert "tcp_speed" in capsys.readouterr().out
    # the same file with the TCP given on the command line instead
    bare = _doc(joints, T_TOOL)
    del bare["T_flange_tcp"]
    tcp_file = _write(tmp_path, {"T_flange_tcp": T_TOOL.tolist()}, "tcp.json")
    plan2 = _write(tmp_path, bare, "bare.json")
    assert main(["run", plan2, "--dry-run", "--speed", "medium", "--tcp", tcp_file]) == 0
    # without any TCP the poses are not the flange's: refused, saying how to fix it
    _refused(capsys, ["run", plan2, "--dry-run"], "--tcp")
    # a TCP on the command line that contradicts the plan's
    other = _write(tmp_path, {"T_flange_tcp": np.eye(4).tolist()}, "other.json")
    _refused(capsys, ["run", plan, "--dry-run", "--tcp", other], "T_flange_tcp")


def test_plan_ik_records_the_tcp_and_run_uses_it(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from test_kinematics import END_PX, START_PX, T_ROBOT_CAMERA

    from backstroke.frames import save_transform
    from backstroke.synthetic import D435_848x480, render_back

    np.save(tmp_path / "depth.npy", render_back(D435_848x480, seed=0))
    D435_848x480.save(tmp_path / "cam.json")
    save_transform(tmp_path / "T.json", T_ROBOT_CAMERA)
    tcp = np.eye(4)
    tcp[2, 3] = 0.02
    save_transform(tmp_path / "tcp.json", tcp, name="T_flange_tcp")
    out = tmp_path / "plan.json"
    argv = ["plan", str(tmp_path / "depth.npy"), "--intrinsics", str(tmp_path / "cam.json")]
    argv += ["--start", f"{START_PX[0]},{START_PX[1]}", "--end", f"{END_PX[0]},{END_PX[1]}"]
    argv += ["--extrinsics", str(tmp_path / "T.json"), "--ik", "--tcp", str(tmp_path / "tcp.json")]
    assert main([*argv, "--out", str(out)]) == 0
    doc = json.loads(out.read_text())
    np.testing.assert_allclose(doc["T_flange_tcp"], tcp)
    capsys.readouterr()
    assert main(["run", str(out), "--dry-run"]) == 0, capsys.readouterr().err
    del doc["T_flange_tcp"]  # the poses are the tool's, 2 cm past the flange: not trusted
    _refused(capsys, ["run", _write(tmp_path, doc, "bare.json"), "--dry-run"], "--tcp")
