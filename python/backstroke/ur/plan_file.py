"""Reading a plan file for the real arm, trusting nothing in it.

A plan JSON (``backstroke plan --extrinsics T.json --ik``) holds the joint path (``joints``,
N×6 rad), where the tool is along it (``positions``, N×3 m, and ``poses``, N row-major 4×4, in
the robot ``base`` frame) and, since issue 13, the TCP they were solved for (``T_flange_tcp``).
Before anything is timed or sent: every entry must be a plain JSON number (no ``true``, no
``null``, no strings, no ``NaN``/``Infinity``, no overflow to ±inf), every row the right
length, and the positions and poses must be the forward kinematics of the joints at that tool
— the speed law paces the stroke along the positions, so positions that are not the arm's
would time the arm at a speed nobody checked.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..errors import InputError
from ..frames import MAX_TCP_OFFSET_M, check_rigid
from ..robot import DEFAULT_MAX_STEP_RAD, UrArm

__all__ = ["FK_TOLERANCE_M", "FK_TOLERANCE_RAD", "JointPlan", "load_joint_plan"]

F64 = NDArray[np.float64]

#: How far a plan's position may lie from the FK of its joints (m): the IK reproduces its
#: poses to ~1e-12 m; JSON's shortest round-trip floats keep that.
FK_TOLERANCE_M = 1e-6
#: How far a plan's orientation may turn from the FK of its joints (rad).
FK_TOLERANCE_RAD = 1e-6

#: Most waypoints a plan may hold (a 1 mm step over 10 m): a cap on what a file can allocate.
MAX_WAYPOINTS = 10_000


def _refuse_constant(name: str) -> float:
    raise InputError(f"{name} is not a number JSON allows (write finite numbers)")


def _numbers(where: str, value: Any, shape: tuple[int, ...]) -> F64:
    """``value`` as a float64 array of ``shape`` (-1: any length ≥ 1), every leaf a finite
    JSON number; else InputError naming the first bad entry (``joints[3][2]``)."""
    if not shape:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise InputError(f"{where} is {json.dumps(value)}, not a number")
        x = float(value)
        if not math.isfinite(x):
            raise InputError(f"{where} is {value!r}, not a finite number")
        return np.float64(x)  # type: ignore[return-value]
    n = shape[0]
    if not isinstance(value, list):
        kind = "null" if value is None else type(value).__name__
        raise InputError(f"{where} must be a list, got {kind}")
    if (n == -1 and not 1 <= len(value) <= MAX_WAYPOINTS) or (n != -1 and len(value) != n):
        want = f"1..{MAX_WAYPOINTS}" if n == -1 else str(n)
        raise InputError(f"{where} must have {want} entries, got {len(value)}")
    rows = [_numbers(f"{where}[{i}]", v, shape[1:]) for i, v in enumerate(value)]
    return np.asarray(rows, dtype=np.float64).reshape(len(value), *shape[1:])


@dataclass(frozen=True)
class JointPlan:
    """A plan file's contents, each array checked for shape and finiteness."""

    joints_rad: F64
    """(N, 6) joint path (rad)."""
    positions_m: F64
    """(N, 3) TCP positions in the robot base frame (m)."""
    poses: F64 | None
    """(N, 4, 4) TCP poses in the robot base frame, if the file has them."""
    T_flange_tcp: F64 | None
    """(4, 4) the TCP the joints were solved for, if the file records it."""

    def check_steps(self, path: str) -> None:
        """Raises :class:`InputError` when a joint turns more than
        :data:`~backstroke.robot.DEFAULT_MAX_STEP_RAD` between consecutive waypoints — the
        bound ``ik_path`` solves every plan within: beyond it the joints are not one
        continuous branch (a thinned or spliced file), and the arm's motion between the two
        waypoints is nothing the plan describes."""
        step = np.abs(np.diff(self.joints_rad, axis=0))
        over = step > DEFAULT_MAX_STEP_RAD + 1e-9
        if over.any():
            k, j = (int(x) for x in np.argwhere(over)[0])
            raise InputError(
                f"plan {path!r}: joint {j} turns {step[k, j]:.3g} rad from joints[{k}] to "
                f"joints[{k + 1}] (at most {DEFAULT_MAX_STEP_RAD:g} rad between waypoints, as "
                "`backstroke plan --ik` solves them): the joint path is not continuous; "
                "re-plan with --ik (and the default --step-mm)"
            )

    def check_fk(self, robot: UrArm, path: str) -> None:
        """Raises :class:`InputError` unless the positions (and poses) are the FK of the joints
        at ``robot``'s TCP, naming the first waypoint that is not and by how much."""
        T = robot.fk(self.joints_rad)
        err = np.linalg.norm(T[:, :3, 3] - self.positions_m, axis=1)
        tcp_hint = (
            "; the plan names no TCP: give --tcp T_flange_tcp.json (the tool it was planned for)"
            if self.T_flange_tcp is None
            else ""
        )
        if not (err <= FK_TOLERANCE_M).all():
            k = int(np.argmax(~(err <= FK_TOLERANCE_M)))
            raise InputError(
                f"plan {path!r}: positions[{k}] is {err[k] * 1000:.3g} mm from the FK of "
                f"joints[{k}] at the tool (allowed {FK_TOLERANCE_M * 1000:g} mm): positions "
                f"and joints do not describe the same motion{tcp_hint}"
            )
        if self.poses is None:
            return
        # the angle between the rotations, from the trace of R_fk^T R_plan
        rel = np.einsum("nji,njk->nik", T[:, :3, :3], self.poses[:, :3, :3])
        cos = np.clip((np.trace(rel, axis1=1, axis2=2) - 1.0) / 2.0, -1.0, 1.0)
        ang = np.arccos(cos)
        perr = np.linalg.norm(T[:, :3, 3] - self.poses[:, :3, 3], axis=1)
        bad = ~((ang <= FK_TOLERANCE_RAD) & (perr <= FK_TOLERANCE_M))
        if bad.any():
            k = int(np.argmax(bad))
            raise InputError(
                f"plan {path!r}: poses[{k}] is {perr[k] * 1000:.3g} mm and "
                f"{math.degrees(ang[k]):.3g}° from the FK of joints[{k}] at the tool "
                f"(allowed {FK_TOLERANCE_M * 1000:g} mm, {math.degrees(FK_TOLERANCE_RAD):.2g}°)"
                f"{tcp_hint}"
            )


def load_joint_plan(path: str) -> JointPlan:
    """Reads a robot-frame plan with joints (see the module doc); :class:`InputError` naming
    the problem for anything else. The FK check needs the robot: :meth:`JointPlan.check_fk`."""
    try:
        text = Path(path).read_text()
    except OSError as e:
        raise InputError(f"plan {path!r}: {e.strerror or e}") from None
    except UnicodeDecodeError:
        raise InputError(f"plan {path!r} is not UTF-8 text") from None
    try:
        doc = json.loads(text, parse_constant=_refuse_constant)
    except json.JSONDecodeError as e:
        raise InputError(f"plan {path!r} is not valid JSON: {e}") from None
    except RecursionError:
        raise InputError(f"plan {path!r}: JSON nested too deeply") from None
    except InputError as e:
        raise InputError(f"plan {path!r}: {e}") from None
    except ValueError as e:  # e.g. an integer literal beyond Python's digit limit
        raise InputError(f"plan {path!r} is not usable JSON: {e}") from None
    if not isinstance(doc, dict):
        raise InputError(f"plan {path!r}: expected a JSON object")
    if "frame" not in doc:
        raise InputError(
            f"plan {path!r} names no 'frame'; `backstroke plan --extrinsics T.json --ik` writes "
            '"frame": "robot" with the joints'
        )
    if doc.get("frame") != "robot":
        raise InputError(
            f"plan {path!r} is in the {doc.get('frame')!r} frame; plan with "
            "--extrinsics T_robot_camera.json so poses are in the robot frame"
        )
    if "joints" not in doc:
        raise InputError(f"plan {path!r} has no 'joints'; plan with --ik to solve the joint path")
    if "positions" not in doc:
        raise InputError(f"plan {path!r} has no 'positions' (the TCP path, N×3 m)")
    try:
        joints = _numbers("joints", doc["joints"], (-1, 6))
        n = joints.shape[0]
        positions = _numbers("positions", doc["positions"], (n, 3))
        poses = None
        if "poses" in doc:
            poses = _numbers("poses", doc["poses"], (n, 4, 4))
        tcp = None
        if "T_flange_tcp" in doc:
            tcp = check_rigid(
                "T_flange_tcp",
                _numbers("T_flange_tcp", doc["T_flange_tcp"], (4, 4)),
                MAX_TCP_OFFSET_M,
            )
    except InputError as e:
        raise InputError(f"plan {path!r}: {e}") from None
    if n < 2:
        raise InputError(f"plan {path!r}: a stroke needs at least 2 waypoints, got {n}")
    return JointPlan(joints, positions, poses, tcp)
