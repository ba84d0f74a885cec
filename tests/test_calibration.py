"""Hand-eye calibration: simulated end to end in MuJoCo (board texture from OpenCV, colour at
the D435's intrinsics), conditioning refusals, and the CLI's JSON."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from backstroke import InputError, load_transform
from backstroke.calibration import (
    BoardCameraScene,
    BoardSpec,
    check_pose_set,
    detect_board_pose,
    look_at,
    simulate_calibration,
    solve_eye_to_hand,
)
from backstroke.calibration.sim import _Renderer
from backstroke.cli import main

pytest.importorskip("cv2")


@pytest.fixture(scope="module")
def sim() -> object:
    return simulate_calibration(n_poses=15, seed=0)


def test_simulated_calibration_recovers_the_true_transform(sim: object) -> None:
    s = sim
    assert s.n_detected == 15  # type: ignore[attr-defined]
    assert s.translation_error_mm < 2.0  # type: ignore[attr-defined]
    assert s.rotation_error_deg < 0.2  # type: ignore[attr-defined]
    assert s.mount_translation_error_mm < 2.0  # type: ignore[attr-defined]
    r = s.result  # type: ignore[attr-defined]
    assert r.residual_mm.shape == (15,) and np.all(r.residual_mm < 2.0)
    assert np.all(r.residual_deg < 0.2)
    assert r.quality.axis_spread > 0.25


def test_same_seed_same_numbers() -> None:
    a, b = (simulate_calibration(n_poses=6, seed=3) for _ in range(2))
    np.testing.assert_array_equal(a.joints_rad, b.joints_rad)
    np.testing.assert_array_equal(a.result.T_robot_camera, b.result.T_robot_camera)


def test_board_pose_from_a_rendered_view() -> None:
    """The detected board pose equals the scene's, for a board straight in front of the camera."""
    scene = BoardCameraScene(
        T_robot_camera=look_at(np.array([0, 0, 1.0]), np.zeros(3), up=(0.0, 1.0, 0.0))
    )
    T_base_flange = np.eye(4)
    T_base_flange[:3, 3] = [0.01, -0.02, 0.5]
    T_base_flange[:3, :3] = look_at(np.zeros(3), np.array([0.3, 0.2, 1.0]))[:3, :3].T
    r = _Renderer(scene)
    try:
        img = r.render(T_base_flange)
    finally:
        r.close()
    obs = detect_board_pose(img, scene.color, scene.board)
    assert obs is not None and obs.n_corners == 24 and obs.reprojection_rms_px < 0.3
    truth = np.linalg.inv(scene.T_robot_camera) @ T_base_flange @ scene.T_flange_board
    assert np.linalg.norm(obs.T_camera_board[:3, 3] - truth[:3, 3]) < 2e-3
    np.testing.assert_allclose(obs.T_camera_board[:3, :3], truth[:3, :3], atol=5e-3)


def _rot(axis: np.ndarray, deg: float) -> np.ndarray:
    import cv2

    return cv2.Rodrigues(np.asarray(axis, float) * np.radians(deg))[0]


def test_degenerate_pose_sets_are_refused() -> None:
    def poses(axes_deg: list[tuple[np.ndarray, float]]) -> np.ndarray:
        T = np.tile(np.eye(4), (len(axes_deg), 1, 1))
        for i, (axis, deg) in enumerate(axes_deg):
            T[i, :3, :3] = _rot(axis, deg)
            T[i, :3, 3] = [0.3 + 0.01 * i, 0.0, 0.3]
        return T

    z = np.array([0, 0, 1.0])
    one_axis = poses([(z, d) for d in range(-40, 41, 10)])
    with pytest.raises(InputError, match="all about nearly one axis"):
        check_pose_set(one_axis)
    with pytest.raises(InputError, match="at least 6 poses, got 4"):
        check_pose_set(poses([(z, 0), (np.array([1.0, 0, 0]), 20), (z, 20), (z, -20)]))
    with pytest.raises(InputError, match="barely rotate"):
        check_pose_set(poses([(np.array([1.0, 0.3 * i, 0.1]), 2.0) for i in range(8)]))
    rng = np.random.default_rng(1)
    good = poses([(a / np.linalg.norm(a), 30.0) for a in rng.normal(size=(8, 3))])
    assert check_pose_set(good).axis_spread > 0.5
    # The solver refuses the one-axis set too, before calling OpenCV.
    with pytest.raises(InputError, match="degenerate"):
        solve_eye_to_hand(one_axis, one_axis)


def test_cli_calibrate_sim_writes_a_transform_plan_reads(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "T.json"
    joints = tmp_path / "joints.json"
    assert (
        main(["calibrate", "--sim", "--poses", "8", "--out", str(out), "--save-poses", str(joints)])
        == 0
    )
    text = capsys.readouterr()
    assert "simulated calibration: 8/8 poses detected" in text.out
    T = load_transform(out)
    doc = json.loads(out.read_text())
    assert len(doc["residual_mm"]) == 8 and len(doc["residual_deg"]) == 8
    assert doc["error_mm"] < 2.0 and doc["error_deg"] < 0.2
    np.testing.assert_allclose(T, doc["T_robot_camera_true"], atol=3e-3)
    assert np.asarray(json.loads(joints.read_text())).shape == (8, 6)


def test_cli_calibrate_refusals(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["calibrate"]) == 2
    assert "give --robot-ip and --joints" in capsys.readouterr().err
    few = tmp_path / "few.json"
    few.write_text(json.dumps([[0, -1.2, 1.2, -1.5, -1.57, 0.1 * i] for i in range(8)]))
    assert main(["calibrate", "--robot-ip", "10.0.0.2", "--joints", str(few)]) == 2
    err = capsys.readouterr().err  # refused on the pose set, before any camera or robot
    assert "degenerate" in err or "barely rotate" in err
    assert main(["calibrate", "--sim", "--dictionary", "NOPE"]) == 2
    assert "unknown ArUco dictionary" in capsys.readouterr().err


def test_board_spec_validation() -> None:
    with pytest.raises(InputError, match="marker side"):
        BoardSpec(square_m=0.02, marker_m=0.03)
    assert BoardSpec().image(4000).shape == (round(0.18 * 4000), round(0.24 * 4000))


def test_a_transform_saved_the_other_way_round_is_named_as_such(tmp_path: Path) -> None:
    f = tmp_path / "T.json"
    f.write_text(json.dumps({"T_camera_robot": np.eye(4).tolist()}))
    with pytest.raises(
        InputError, match="holds 'T_camera_robot', the inverse of the 'T_robot_camera'"
    ):
        load_transform(f)
    # under its own name, or as a bare matrix, it is read
    f.write_text(json.dumps({"T_robot_camera": np.eye(4).tolist()}))
    np.testing.assert_array_equal(load_transform(f), np.eye(4))
