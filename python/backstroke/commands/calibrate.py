"""``backstroke calibrate``: hand-eye calibration (camera fixed, ChArUco board on the flange),
in simulation (``--sim``) or on the real arm and camera; writes T_robot_camera JSON."""

from __future__ import annotations

import argparse
import json
import sys
import time
from typing import Any

import numpy as np

from .._arrays import float64_array
from .._jsonfile import read_json
from .._outfile import StagedOutputs, check_writable
from ..errors import InputError
from . import _args


def add_parser(sub: Any) -> None:
    p: argparse.ArgumentParser = sub.add_parser(
        "calibrate",
        help="hand-eye calibration: T_robot_camera from a ChArUco board on the flange",
        description="Move a ChArUco board on the flange through a pose set, detect it in the "
        "colour image, and solve the eye-to-hand calibration (needs the calibration "
        "extra; on hardware also realsense and ur).",
    )
    p.add_argument(
        "--sim",
        action="store_true",
        help="simulate: MuJoCo renders the board at the D435 colour intrinsics and the "
        "result is checked against the scene's true transform",
    )
    p.add_argument("--out", metavar="T.json", help="write T_robot_camera and residuals here")
    p.add_argument(
        "--poses",
        type=_args.positive_int,
        default=15,
        metavar="N",
        help="--sim: poses to plan, default 15",
    )
    p.add_argument("--seed", type=int, default=0, help="--sim: seed of the pose set and noise")
    p.add_argument("--save-poses", metavar="JOINTS.json", help="--sim: write the joint pose set")
    p.add_argument(
        "--joints",
        metavar="JOINTS.json",
        help="the pose set as a JSON list of 6-joint configurations (rad); required "
        "on hardware, optional with --sim",
    )
    p.add_argument("--robot-ip", metavar="IP", help="hardware: the UR controller's address")
    p.add_argument(
        "--squares",
        type=_args.floats(2, "board squares"),
        default=(7.0, 5.0),
        metavar="NX,NY",
        help="board squares (columns, rows), default 7,5",
    )
    p.add_argument("--square-mm", type=_args.positive_float, default=30.0)
    p.add_argument("--marker-mm", type=_args.positive_float, default=22.0)
    p.add_argument("--dictionary", default="DICT_5X5_100", help="ArUco dictionary name")
    p.set_defaults(run=run)


def _load_joints(path: str) -> np.ndarray:
    q = float64_array(
        read_json(path, "joint pose set"),
        f"joint pose set {path!r} must be a JSON list of 6-number lists",
    )
    if q.ndim != 2 or q.shape[1] != 6 or not np.isfinite(q).all():
        raise InputError(f"joint pose set {path!r} must be (N, 6) finite radians, got {q.shape}")
    return q


def _print_result(
    result: Any, out: str | None, extra: dict[str, Any], staged: StagedOutputs
) -> None:
    rows = ", ".join(
        f"{mm:.2f} mm/{deg:.3f} deg"
        for mm, deg in zip(result.residual_mm, result.residual_deg, strict=True)
    )
    print(f"per-pose residuals: {rows}", file=sys.stderr)
    t = result.T_robot_camera[:3, 3]
    print(f"T_robot_camera translation (m): [{t[0]:.4f}, {t[1]:.4f}, {t[2]:.4f}]", file=sys.stderr)
    if out:
        result.save(staged.path(out, "--out"), **extra)
        print(f"wrote {out}", file=sys.stderr)


def run(args: argparse.Namespace) -> int:
    # --out and --save-poses are written beside their targets and renamed when the whole
    # command succeeded; a name that cannot be written is refused before anything moves
    for flag, name in (("--out", args.out), ("--save-poses", args.save_poses)):
        if name:
            check_writable(name, flag)
    with StagedOutputs() as staged:
        return _run(args, staged)


def _run(args: argparse.Namespace, staged: StagedOutputs) -> int:
    from ..calibration import BoardSpec

    board = BoardSpec(
        squares=(int(args.squares[0]), int(args.squares[1])),
        square_m=args.square_mm / 1000.0,
        marker_m=args.marker_mm / 1000.0,
        dictionary=args.dictionary,
    )
    if args.sim:
        return _run_sim(args, board, staged)
    return _run_hardware(args, board, staged)


def _run_sim(args: argparse.Namespace, board: Any, staged: StagedOutputs) -> int:
    from ..calibration import BoardCameraScene, simulate_calibration

    if args.robot_ip:
        raise InputError("--sim connects to no robot; drop --robot-ip")
    joints = _load_joints(args.joints) if args.joints else None
    sim = simulate_calibration(
        BoardCameraScene(board=board), n_poses=args.poses, seed=args.seed, joints_rad=joints
    )
    if args.save_poses:
        poses = json.dumps(sim.joints_rad.tolist()) + "\n"
        staged.write_text(args.save_poses, poses, "--save-poses")
    _print_result(
        sim.result,
        args.out,
        {
            "simulated": True,
            "T_robot_camera_true": sim.T_robot_camera_true.tolist(),
            "error_mm": sim.translation_error_mm,
            "error_deg": sim.rotation_error_deg,
        },
        staged,
    )
    print(
        f"simulated calibration: {sim.n_detected}/{len(sim.joints_rad)} poses detected, "
        f"error against the true T_robot_camera {sim.translation_error_mm:.3f} mm, "
        f"{sim.rotation_error_deg:.4f} deg (target < 2 mm, < 0.2 deg)"
    )
    return 0


def _run_hardware(args: argparse.Namespace, board: Any, staged: StagedOutputs) -> int:
    from ..calibration import check_pose_set, detect_board_pose, solve_eye_to_hand
    from ..realsense import RealSenseSource
    from ..robot import UR3e
    from ..ur import URDriver

    if not args.robot_ip or not args.joints:
        raise InputError("on hardware give --robot-ip and --joints JOINTS.json (or use --sim)")
    robot = UR3e()  # no TCP: fk gives flange (tool0) poses in base
    joints = _load_joints(args.joints)
    check_pose_set(robot.fk(joints))  # refuse a degenerate set before anything moves
    flange, seen = [], []
    with RealSenseSource.live(color=True) as camera, URDriver(args.robot_ip) as arm:
        for i, q in enumerate(joints):
            arm.move_to(q)
            time.sleep(0.5)  # let the arm settle; then skip frames exposed during the move
            for _ in range(5):
                frame = camera.read()
            q_actual = arm.actual_q()
            if frame is None or frame.color is None or frame.color_intrinsics is None:
                raise InputError("the camera delivered no colour frame")
            obs = detect_board_pose(frame.color, frame.color_intrinsics, board)
            if obs is None:
                print(f"pose {i}: board not detected, skipped", file=sys.stderr)
                continue
            flange.append(robot.fk(q_actual))
            seen.append(obs.T_camera_board)
            print(
                f"pose {i}: {obs.n_corners} corners, {obs.reprojection_rms_px:.2f} px",
                file=sys.stderr,
            )
    result = solve_eye_to_hand(
        np.array(flange).reshape(-1, 4, 4),
        np.array(seen).reshape(-1, 4, 4),
        board_centre=board.centre_board,
    )
    _print_result(result, args.out, {"simulated": False}, staged)
    return 0
