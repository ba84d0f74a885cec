"""Rigid transforms between frames, named ``T_<to>_<from>``, and their JSON files."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from . import _core
from ._arrays import float64_array
from ._jsonfile import read_json
from ._outfile import write_text
from .errors import InputError

__all__ = [
    "MAX_CAMERA_DISTANCE_M",
    "MAX_TCP_OFFSET_M",
    "check_offset",
    "check_rigid",
    "load_transform",
    "save_transform",
]


#: The farthest a camera can plausibly be from the robot's base (m): a D435 reads to 10 m, so a
#: camera farther away sees nothing a UR3e reaches. A translation beyond it is taken for
#: millimetres and refused.
MAX_CAMERA_DISTANCE_M = 10.0
#: The longest plausible tool, flange to TCP (m); a longer one is taken for millimetres.
MAX_TCP_OFFSET_M = 1.0


def check_rigid(name: str, T: object, max_offset_m: float | None = None) -> NDArray[np.float64]:
    """``T`` as a float64 (4, 4) array, after checking it is a proper rigid transform whose
    translation (m) is at most ``max_offset_m`` long when that is given."""
    arr = float64_array(T, f"{name} must be a 4x4 matrix of numbers").copy()
    if arr.shape != (4, 4):
        raise InputError(f"{name} must be a 4x4 matrix, got shape {arr.shape}")
    try:
        _core.check_rigid(arr)
    except InputError as e:
        raise InputError(f"{name}: {e}") from None
    if max_offset_m is not None:
        check_offset(name, arr, max_offset_m)
    return arr


def check_offset(name: str, T: NDArray[np.float64], max_offset_m: float) -> None:
    """Refuses a (4, 4) transform whose translation is longer than ``max_offset_m`` (m), as
    given in millimetres."""
    offset_m = float(np.linalg.norm(T[:3, 3]))
    if not offset_m <= max_offset_m:
        raise InputError(
            f"{name}: its translation is {offset_m:.4g} m long, more than the {max_offset_m:g} m "
            "that is plausible here (translations are in metres: was it given in millimetres?)"
        )


def _inverse_name(name: str) -> str | None:
    """``T_b_a`` for a transform named ``T_a_b`` (maps frame-b points into frame a), else None."""
    parts = name.split("_")
    if len(parts) == 3 and parts[0] == "T" and all(parts[1:]):
        return f"T_{parts[2]}_{parts[1]}"
    return None


def load_transform(
    path: str | Path, name: str = "T_robot_camera", max_offset_m: float | None = None
) -> NDArray[np.float64]:
    """Reads a 4×4 transform from JSON: a bare 4×4 list, or an object holding it under
    ``name`` (or ``"matrix"``), row-major, metres (translation at most ``max_offset_m``)."""
    p = Path(path)
    data: Any = read_json(p, "transform file")
    if isinstance(data, dict):
        for key in (name, "matrix"):
            if key in data:
                data = data[key]
                break
        else:
            inverse = _inverse_name(name)
            if inverse is not None and inverse in data:
                raise InputError(
                    f"transform file {str(p)!r} holds {inverse!r}, the inverse of the "
                    f"{name!r} needed here (the other direction between the two frames): "
                    f"invert it, or save it as {name!r} if it is that one"
                )
            raise InputError(
                f"transform file {str(p)!r}: expected a 4x4 list or an object with key "
                f"{name!r} or 'matrix', got keys {sorted(data)}"
            )
    return check_rigid(f"{name} in {str(p)!r}", data, max_offset_m)


def save_transform(
    path: str | Path, T: NDArray[np.float64], name: str = "T_robot_camera", **extra: Any
) -> None:
    """Writes a 4×4 transform as JSON (``{name: [[...]*4], **extra}``)."""
    arr = check_rigid(name, T)
    text = json.dumps({name: arr.tolist(), **extra}, indent=2) + "\n"
    write_text(path, text, "transform file")
