"""Does the arm, as it will move, stay on the planned path *between* the waypoints?

A plan's positions are checked against the FK of its joints at the waypoints
(:meth:`~backstroke.ur.plan_file.JointPlan.check_fk`); what the arm does between two of them
is the joint interpolation of the stream (``time_parametrise``, 500 Hz), or of a controller
given an exported trajectory's points. Waypoints 1 mm apart keep it on the path to about a
micrometre; a hand-thinned plan does not: a two-waypoint plan of the sample's 27 cm stroke,
FK-consistent at both ends, swung the TCP 65 mm off the stroke in between, and an export at
0.1 points/s left it 44 mm off — through the person, for a tool that presses on the back.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from ..errors import SafetyError
from ..robot import UrArm

__all__ = ["MAX_PATH_DEVIATION_M", "path_deviation_m", "check_follows_path"]

F64 = NDArray[np.float64]

#: Farthest the streamed TCP may leave the polyline through the plan's positions (m): a tenth
#: of the default 5 mm press. Plans at the default 1 mm step stay within 1 µm, at 5 mm within
#: 0.02 mm; exports down to 2 points/s within 0.003 mm on the sample's stroke.
MAX_PATH_DEVIATION_M = 0.5e-3


def path_deviation_m(robot: UrArm, q_rad: F64, p_m: F64, positions_m: F64) -> tuple[float, int]:
    """(largest distance (m), its sample) from the TCP of ``robot`` at each (M, 6) joint sample
    ``q_rad`` to the polyline through ``positions_m`` (N, 3), near arc length ``p_m`` (M,)
    along it (the samples' path parameter: the segment it names and its two neighbours)."""
    pos = np.asarray(positions_m, dtype=np.float64)
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(pos, axis=0), axis=1))])
    X = robot.fk(np.asarray(q_rad, dtype=np.float64))[:, :3, 3]
    seg = np.clip(np.searchsorted(arc, np.asarray(p_m), side="right") - 1, 0, len(pos) - 2)
    best = np.full(len(X), np.inf)
    for shift in (-1, 0, 1):
        j = np.clip(seg + shift, 0, len(pos) - 2)
        a, ab = pos[j], pos[j + 1] - pos[j]
        t = np.einsum("ij,ij->i", X - a, ab) / np.maximum(np.einsum("ij,ij->i", ab, ab), 1e-30)
        d = np.linalg.norm(X - (a + np.clip(t, 0.0, 1.0)[:, None] * ab), axis=1)
        best = np.minimum(best, d)
    k = int(np.argmax(best))
    return float(best[k]), k


def check_follows_path(
    robot: UrArm, q_rad: F64, p_m: F64, positions_m: F64, what: str, fix: str
) -> None:
    """Raises :class:`SafetyError` when the TCP along ``q_rad`` leaves the plan's path by more
    than :data:`MAX_PATH_DEVIATION_M` (see :func:`path_deviation_m`), naming where, by how
    much, and ``fix`` (what to change)."""
    dev, k = path_deviation_m(robot, q_rad, p_m, positions_m)
    if not dev <= MAX_PATH_DEVIATION_M:
        raise SafetyError(
            f"{what}, the TCP would leave the planned path by "
            f"{dev * 1000:.3g} mm ({float(p_m[k]) * 1000:.0f} mm along it; allowed "
            f"{MAX_PATH_DEVIATION_M * 1000:g} mm): {fix}"
        )
