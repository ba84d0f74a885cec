"""Planned strokes as ``trajectory_msgs/JointTrajectory``: ROS 2 YAML, JSON, and CSV.

A stroke plan's joint path is timed at a TCP speed with the time law the MuJoCo execution and
``backstroke run`` use (:func:`backstroke.sim.timing.time_parametrise`: quintic speed ramps,
inside the URDF's joint velocity limits and the stream's acceleration ceiling), validated
against the URDF's limits (:func:`backstroke.ur.validate.validate_stream`) and written as

* ``.yaml``/``.yml``: the message as ``ros2 topic pub <topic> trajectory_msgs/msg/JointTrajectory
  "$(cat traj.yaml)"`` takes it (``header``, ``joint_names``, ``points`` with ``positions``
  (rad), ``velocities`` (rad/s), ``accelerations`` (rad/s²), ``effort`` (empty) and
  ``time_from_start`` as ``{sec, nanosec}``). Linux limits one command-line argument to
  128 KiB: export at a lower ``rate_hz`` (e.g. 20–50 Hz; a ROS joint trajectory controller
  interpolates positions, velocities and accelerations between points) for ``ros2 topic pub``;
* ``.json``: the same message as JSON;
* ``.csv``: ``time_s,q1,…,q6`` (positions only, rad; q1…q6 are the URDF's joints in order).

Joint names are the URDF's (``shoulder_pan_joint`` … ``wrist_3_joint``), times are from the
start of the stroke, and the header's ``frame_id`` is the robot's ``base`` frame.
"""

from __future__ import annotations

import csv
import io
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ._arrays import short
from ._outfile import write_text
from .errors import InputError, SafetyError
from .plan import StrokePlan
from .robot import UrArm

__all__ = [
    "FORMATS",
    "ExportedTrajectory",
    "parse_speed_mps",
    "read_trajectory",
    "stroke_trajectory",
    "time_stroke",
    "trajectory_text",
    "write_trajectory",
]

F64 = NDArray[np.float64]

#: File suffix → format.
FORMATS = {".yaml": "yaml", ".yml": "yaml", ".json": "json", ".csv": "csv"}
_NS_PER_S = 1_000_000_000


#: The slowest stroke speed accepted (m/s): 1 mm/s, a 35 cm stroke in six minutes.
MIN_SPEED_MPS = 0.001


def parse_speed_mps(text: str) -> float:
    """``slow`` (0.028 m/s), ``medium`` (0.085 m/s) or a TCP speed in m/s in
    [:data:`MIN_SPEED_MPS`, 0.25]."""
    from .sim.timing import SPEEDS_MPS

    if text in SPEEDS_MPS:
        return SPEEDS_MPS[text]
    try:
        value = float(text)
    except ValueError:
        raise InputError(f"--speed must be slow, medium or a speed in m/s, got {text!r}") from None
    if not (math.isfinite(value) and MIN_SPEED_MPS <= value <= 0.25):
        raise InputError(
            f"--speed {text} m/s is outside [{MIN_SPEED_MPS:g}, 0.25] m/s (a slower stroke is "
            "a hold; at 500 Hz its trajectory would run to millions of points)"
        )
    return value


@dataclass(frozen=True)
class ExportedTrajectory:
    """A joint trajectory in the shape of ``trajectory_msgs/JointTrajectory``."""

    joint_names: tuple[str, ...]
    """The URDF's joint names, in the order of the columns below."""
    time_from_start_ns: NDArray[np.int64]
    """(N,) time of each point from the start of the trajectory (ns), strictly increasing."""
    positions_rad: F64
    """(N, J) joint positions (rad)."""
    velocities_rad_s: F64 | None
    """(N, J) joint velocities (rad/s), or None (CSV carries positions only)."""
    accelerations_rad_s2: F64 | None
    """(N, J) joint accelerations (rad/s²), or None."""
    frame_id: str = "base"
    """The header's frame: the robot frame the plan was made in."""
    cruise_speed_mps: float | None = None
    """The time law's cruise TCP speed (m/s), when known (below the request where a joint
    limit lowered it)."""

    def __post_init__(self) -> None:
        t = np.asarray(self.time_from_start_ns)
        q = np.asarray(self.positions_rad)
        n, j = len(t), len(self.joint_names)
        if t.ndim != 1 or n < 2 or q.shape != (n, j):
            raise InputError(
                f"a trajectory needs N >= 2 times and (N, {j}) positions, got {t.shape} "
                f"and {q.shape}"
            )
        if np.any(np.diff(t) <= 0) or t[0] < 0:
            raise InputError("trajectory times must start at >= 0 and increase strictly")
        for name in ("positions_rad", "velocities_rad_s", "accelerations_rad_s2"):
            a = getattr(self, name)
            if a is None:
                continue
            if np.shape(a) != (n, j):
                raise InputError(f"{name} must be ({n}, {j}), got {np.shape(a)}")
            if not np.isfinite(a).all():
                raise InputError(f"{name} has non-finite values")

    def __len__(self) -> int:
        return int(len(self.time_from_start_ns))

    @property
    def time_s(self) -> F64:
        """(N,) point times (s)."""
        return np.asarray(self.time_from_start_ns, dtype=np.float64) / _NS_PER_S

    @property
    def duration_s(self) -> float:
        return float(self.time_s[-1])

    @classmethod
    def from_joint_trajectory(
        cls, traj: Any, joint_names: tuple[str, ...], rate_hz: float | None = None
    ) -> ExportedTrajectory:
        """From a :class:`~backstroke.sim.timing.JointTrajectory` (times from its start),
        every sample or, with ``rate_hz``, every k-th (k = round(1 / (rate_hz · dt)): the
        points are the servo's own samples, so the rate is 1 / (k · dt), the nearest such to
        ``rate_hz``; above the servo rate 1 / dt it is refused), the last sample always kept."""
        n = len(traj)
        step = 1
        if rate_hz is not None:
            if not (math.isfinite(rate_hz) and rate_hz > 0):
                raise InputError(f"rate_hz must be > 0, got {rate_hz!r}")
            servo_hz = 1.0 / traj.dt_s
            if rate_hz > servo_hz * (1.0 + 1e-9):
                raise InputError(
                    f"rate_hz = {rate_hz:g} is above the trajectory's servo rate "
                    f"({servo_hz:g} Hz): the export takes the servo's samples, it does not "
                    "invent points between them"
                )
            step = max(1, int(round(1.0 / (rate_hz * traj.dt_s))))
        idx = np.arange(0, n, step)
        if idx[-1] != n - 1:
            idx = np.append(idx, n - 1)
        dt_ns = int(round(traj.dt_s * _NS_PER_S))
        return cls(
            joint_names=tuple(joint_names),
            time_from_start_ns=idx.astype(np.int64) * dt_ns,
            positions_rad=np.array(traj.q_rad[idx], dtype=np.float64),
            velocities_rad_s=np.array(traj.qd_rad_s[idx], dtype=np.float64),
            accelerations_rad_s2=np.array(traj.qdd_rad_s2[idx], dtype=np.float64),
            cruise_speed_mps=traj.tags.get("cruise_speed"),
        )

    def to_message(self) -> dict[str, Any]:
        """The ``trajectory_msgs/JointTrajectory`` message as nested dicts and lists."""
        points = []
        for k, ns in enumerate(self.time_from_start_ns.tolist()):
            points.append(
                {
                    "positions": self.positions_rad[k].tolist(),
                    "velocities": []
                    if self.velocities_rad_s is None
                    else self.velocities_rad_s[k].tolist(),
                    "accelerations": []
                    if self.accelerations_rad_s2 is None
                    else self.accelerations_rad_s2[k].tolist(),
                    "effort": [],
                    "time_from_start": {"sec": ns // _NS_PER_S, "nanosec": ns % _NS_PER_S},
                }
            )
        return {
            "header": {"stamp": {"sec": 0, "nanosec": 0}, "frame_id": self.frame_id},
            "joint_names": list(self.joint_names),
            "points": points,
        }

    @classmethod
    def from_message(cls, msg: Any, source: str = "message") -> ExportedTrajectory:
        """Back from :meth:`to_message`'s shape (as YAML or JSON reads it)."""
        try:
            names = tuple(str(n) for n in msg["joint_names"])
            pts = msg["points"]
            ns = [_stamp_ns(p["time_from_start"], k) for k, p in enumerate(pts)]
            q = _rows("positions", [p["positions"] for p in pts])
            fields = []
            for key in ("velocities", "accelerations"):
                rows = [p.get(key) or [] for p in pts]
                fields.append(None if all(len(r) == 0 for r in rows) else _rows(key, rows))
            frame = str((msg.get("header") or {}).get("frame_id", "base"))
        except InputError as e:
            raise InputError(f"{source}: {e}") from None
        except (KeyError, TypeError, ValueError) as e:
            raise InputError(
                f"{source}: not a trajectory_msgs/JointTrajectory ({type(e).__name__}: {e})"
            ) from None
        return cls(names, np.asarray(ns, dtype=np.int64), q, fields[0], fields[1], frame)

    def to_joint_trajectory(self, t0_s: float = 0.0, dt_s: float | None = None) -> Any:
        """A :class:`~backstroke.sim.timing.JointTrajectory` from sim time ``t0_s``, sampled
        every ``dt_s`` (default: the points' own spacing, which must then be uniform). Between
        points each joint follows the quintic that matches position, velocity and
        acceleration at both ends — what a ROS joint trajectory controller does with such
        points; without velocities/accelerations, a cubic spline through the positions."""
        from scipy.interpolate import CubicSpline

        from .sim.timing import JointTrajectory

        t = self.time_s
        gaps = np.diff(self.time_from_start_ns)
        if dt_s is None:
            if np.any(gaps != gaps[0]):
                raise InputError("the points are not evenly spaced in time; give dt_s")
            dt_s = float(gaps[0]) / _NS_PER_S
        n = int(round(self.duration_s / dt_s)) + 1
        ts = np.minimum(np.arange(n) * dt_s, t[-1])
        if self.velocities_rad_s is None or self.accelerations_rad_s2 is None:
            sp = CubicSpline(t, self.positions_rad, bc_type="clamped")
            q, qd, qdd = sp(ts), sp(ts, 1), sp(ts, 2)
        else:
            q, qd, qdd = _quintic_hermite(
                t, self.positions_rad, self.velocities_rad_s, self.accelerations_rad_s2, ts
            )
        return JointTrajectory(
            float(t0_s),
            float(dt_s),
            q,
            qd,
            qdd,
            ts.copy(),
            np.zeros(n, bool),
            "stroke",
        )


#: Latest point a read trajectory may hold (s): a day; a stroke takes seconds.
MAX_TIME_FROM_START_S = 86_400


def _stamp_ns(stamp: Any, k: int) -> int:
    """A ``builtin_interfaces/Duration`` (``sec``, ``nanosec``: whole numbers, 0 <= nanosec <
    1e9, 0 <= sec <= a day) in ns. ``sec: 0.5`` was cut to 0 and ``sec: 1e30`` raised an
    OverflowError."""
    parts = []
    for key, hi in (("sec", MAX_TIME_FROM_START_S), ("nanosec", _NS_PER_S - 1)):
        v = stamp[key]
        if isinstance(v, bool) or not isinstance(v, int) or not 0 <= v <= hi:
            raise InputError(
                f"points[{k}].time_from_start.{key} must be a whole number in 0..{hi}, "
                f"got {short(v)}"
            )
        parts.append(v)
    return parts[0] * _NS_PER_S + parts[1]


def _rows(key: str, rows: list[Any]) -> F64:
    """Each point's ``key`` as a row of plain numbers (no booleans, no text): ``positions:
    [true, …]`` was read as 1 rad."""
    for k, r in enumerate(rows):
        if not isinstance(r, list | tuple) or not all(
            isinstance(x, int | float) and not isinstance(x, bool) for x in r
        ):
            raise InputError(f"points[{k}].{key} must be a list of numbers, got {short(r)}")
    return np.array(rows, dtype=np.float64)


def _quintic_hermite(t: F64, q: F64, v: F64, a: F64, ts: F64) -> tuple[F64, F64, F64]:
    """(q, q̇, q̈) at ``ts`` of the piecewise quintic through (t, q, v, a)."""
    i = np.clip(np.searchsorted(t, ts, side="right") - 1, 0, len(t) - 2)
    h = (t[i + 1] - t[i])[:, None]
    s = ((ts - t[i])[:, None]) / h
    q0, q1, v0, v1, a0, a1 = q[i], q[i + 1], v[i] * h, v[i + 1] * h, a[i] * h**2, a[i + 1] * h**2
    # coefficients in s ∈ [0, 1] of c0 + c1 s + … + c5 s^5
    c0, c1, c2 = q0, v0, a0 / 2
    d = q1 - q0 - v0 - a0 / 2
    e = v1 - v0 - a0
    f = a1 - a0
    c3 = 10 * d - 4 * e + f / 2
    c4 = -15 * d + 7 * e - f
    c5 = 6 * d - 3 * e + f / 2
    pos = c0 + s * (c1 + s * (c2 + s * (c3 + s * (c4 + s * c5))))
    vel = c1 + s * (2 * c2 + s * (3 * c3 + s * (4 * c4 + s * 5 * c5)))
    acc = 2 * c2 + s * (6 * c3 + s * (12 * c4 + s * 20 * c5))
    return pos, vel / h, acc / h**2


def time_stroke(
    plan: StrokePlan,
    robot: UrArm,
    seed_rad: Any,
    speed_mps: float,
    *,
    acceleration_mps2: float | None = None,
    limits: Any = None,
    dt_s: float | None = None,
) -> Any:
    """The plan's joint path (IK on the branch nearest ``seed_rad``, ``robot``'s TCP) timed at
    ``speed_mps`` along the TCP path by the execution's time law, inside the joint limits a
    validated stream needs (``limits``: :class:`~backstroke.ur.validate.StreamLimits`).
    Returns a :class:`~backstroke.sim.timing.JointTrajectory` at the servo rate (500 Hz)."""
    from .sim.timing import SERVO_RATE_HZ, STROKE_ACCELERATION_MPS2, time_parametrise
    from .ur.validate import StreamLimits

    if plan.frame != "robot":
        raise InputError("the plan is in the camera frame; plan with T_robot_camera to time joints")
    lim = limits or StreamLimits()
    q = robot.ik_path(plan.poses, seed_rad)
    pos = np.asarray(plan.positions)
    step = np.linalg.norm(np.diff(pos, axis=0), axis=1)
    if not (step > 0).all():
        raise InputError("the plan repeats a waypoint; the path must advance along the stroke")
    arc = np.concatenate([[0.0], np.cumsum(step)])
    return time_parametrise(
        q,
        arc,
        speed_mps,
        acceleration=STROKE_ACCELERATION_MPS2 if acceleration_mps2 is None else acceleration_mps2,
        dt_s=dt_s or 1.0 / SERVO_RATE_HZ,
        limits=lim.joint_limits(robot),
        label="stroke",
    )


def stroke_trajectory(
    plan: StrokePlan,
    robot: UrArm,
    seed_rad: Any,
    speed_mps: float,
    *,
    rate_hz: float | None = None,
    limits: Any = None,
) -> ExportedTrajectory:
    """:func:`time_stroke`, validated at the servo rate, as an :class:`ExportedTrajectory`
    (every 2 ms sample, or ``rate_hz`` points per second)."""
    from .ur.path_check import check_follows_path
    from .ur.validate import StreamLimits, validate_stream

    lim = limits or StreamLimits()
    traj = time_stroke(plan, robot, seed_rad, speed_mps, limits=lim)
    validate_stream(traj.q_rad, traj.dt_s, robot, lim).raise_if_violated()
    positions = np.asarray(plan.positions)
    check_follows_path(
        robot,
        traj.q_rad,
        traj.p,
        positions,
        "between the plan's waypoints",
        "they lie too far apart; plan with a finer step_m",
    )
    out = ExportedTrajectory.from_joint_trajectory(traj, robot.joint_names, rate_hz)
    if len(out) < len(traj):
        # what a controller makes of the thinned points: 0.1 points/s left 3 points that
        # swung the TCP 44 mm off the stroke between them
        back = out.to_joint_trajectory(dt_s=traj.dt_s)
        n = min(len(back), len(traj))
        rate = 1.0 / (float(out.time_s[1] - out.time_s[0]))
        check_follows_path(
            robot,
            back.q_rad[:n],
            traj.p[:n],
            positions,
            f"between the export's points ({rate:.3g} per second, interpolated as a joint "
            "trajectory controller does)",
            "give a higher rate (--trajectory-rate-hz)",
        )
    return out


def validate_export(traj: ExportedTrajectory, robot: UrArm, limits: Any = None) -> None:
    """Refuses (:class:`SafetyError`) a trajectory that breaks ``robot``'s URDF limits: joint
    names, positions, the velocity and acceleration fields, and — for evenly spaced points —
    the stream itself by :func:`~backstroke.ur.validate.validate_stream`."""
    from .ur.validate import StreamLimits, validate_stream

    lim = limits or StreamLimits()
    if tuple(traj.joint_names) != tuple(robot.joint_names):
        raise InputError(
            f"joint names {list(traj.joint_names)} are not the URDF's {list(robot.joint_names)}"
        )
    q = traj.positions_rad
    lo, hi = robot.lower_rad, robot.upper_rad
    bad = np.nonzero(((q < lo) | (q > hi)).any(axis=1))[0]
    if len(bad):
        k = int(bad[0])
        j = int(np.argmax(np.maximum(q[k] - hi, lo - q[k])))
        raise SafetyError(
            f"point {k}: {robot.joint_names[j]} at {q[k, j]:.4f} rad is outside the URDF's "
            f"[{lo[j]:.4f}, {hi[j]:.4f}] rad",
            waypoint=k,
        )
    checks = (
        (
            "velocity",
            traj.velocities_rad_s,
            robot.velocity_limits_rad_s * lim.velocity_fraction,
            "rad/s",
        ),
        (
            "acceleration",
            traj.accelerations_rad_s2,
            np.full(6, lim.max_joint_accel_rad_s2),
            "rad/s^2",
        ),
    )
    for kind, values, ceiling, unit in checks:
        if values is None:
            continue
        over = np.abs(values) > ceiling + 1e-9
        if over.any():
            k, j = (int(x) for x in np.argwhere(over)[0])
            raise SafetyError(
                f"point {k}: {robot.joint_names[j]} {kind} {abs(values[k, j]):.4g} {unit} "
                f"exceeds the limit {ceiling[j]:.4g} {unit}",
                waypoint=k,
            )
    gaps = np.diff(traj.time_from_start_ns)
    if np.all(gaps == gaps[0]):
        validate_stream(q, float(gaps[0]) / _NS_PER_S, robot, lim).raise_if_violated()


def _format_of(path: str | Path) -> str:
    suffix = Path(path).suffix.lower()
    if suffix not in FORMATS:
        raise InputError(f"trajectory file {str(path)!r}: give a .yaml, .yml, .json or .csv name")
    return FORMATS[suffix]


def _yaml_float(x: float) -> str:
    """A float YAML 1.1 loaders (PyYAML, so ``ros2 topic pub``) read back as the same float:
    ``repr`` with a decimal point in the mantissa (``1e-05`` would be read as a string)."""
    s = repr(float(x))
    if "e" in s and "." not in s.split("e")[0]:
        m, e = s.split("e")
        s = f"{m}.0e{e}"
    return s


def _yaml(msg: dict[str, Any]) -> str:
    def row(values: list[float]) -> str:
        return "[" + ", ".join(_yaml_float(v) for v in values) + "]"

    out = io.StringIO()
    h = msg["header"]
    out.write("header:\n")
    out.write(f"  stamp: {{sec: {h['stamp']['sec']}, nanosec: {h['stamp']['nanosec']}}}\n")
    out.write(f"  frame_id: {json.dumps(h['frame_id'])}\n")
    out.write("joint_names: [" + ", ".join(msg["joint_names"]) + "]\n")
    out.write("points:\n")
    for p in msg["points"]:
        out.write(f"- positions: {row(p['positions'])}\n")
        out.write(f"  velocities: {row(p['velocities'])}\n")
        out.write(f"  accelerations: {row(p['accelerations'])}\n")
        out.write("  effort: []\n")
        tfs = p["time_from_start"]
        out.write(f"  time_from_start: {{sec: {tfs['sec']}, nanosec: {tfs['nanosec']}}}\n")
    return out.getvalue()


def _csv(traj: ExportedTrajectory) -> str:
    out = io.StringIO()
    w = csv.writer(out, lineterminator="\n")
    w.writerow(["time_s", *[f"q{j + 1}" for j in range(len(traj.joint_names))]])
    for t, q in zip(traj.time_s.tolist(), traj.positions_rad.tolist(), strict=True):
        w.writerow([repr(t), *(repr(v) for v in q)])
    return out.getvalue()


def trajectory_text(
    traj: ExportedTrajectory, path: str | Path, robot: UrArm, limits: Any = None
) -> tuple[str, str]:
    """Validates ``traj`` against ``robot``'s URDF limits (:func:`validate_export`), then
    formats it as the suffix of ``path`` names: (format, text)."""
    fmt = _format_of(path)
    validate_export(traj, robot, limits)
    if fmt == "csv":
        return fmt, _csv(traj)
    if fmt == "json":
        return fmt, json.dumps(traj.to_message()) + "\n"
    return fmt, _yaml(traj.to_message())


def write_trajectory(
    traj: ExportedTrajectory, path: str | Path, robot: UrArm, limits: Any = None
) -> str:
    """Validates ``traj`` against ``robot``'s URDF limits (:func:`validate_export`), then
    writes it to ``path`` in the format its suffix names, whole or not at all (through a
    file beside it, renamed). Returns the format."""
    fmt, text = trajectory_text(traj, path, robot, limits)
    write_text(path, text, "trajectory")
    return fmt


def read_trajectory(
    path: str | Path, joint_names: tuple[str, ...] | None = None
) -> ExportedTrajectory:
    """Reads a trajectory :func:`write_trajectory` wrote (or any JointTrajectory YAML/JSON).
    A CSV has no joint names: ``joint_names`` (default: the shipped UR3e's) names its columns."""
    fmt = _format_of(path)
    try:
        text = Path(path).read_text()
    except OSError as e:
        raise InputError(f"cannot read {str(path)!r}: {e.strerror or e}") from None
    if fmt == "csv":
        return _read_csv(text, str(path), joint_names)
    try:
        if fmt == "json":
            msg = json.loads(text)
        else:
            import yaml

            # libyaml's safe loader where PyYAML has it (50x faster on a 500 Hz stroke)
            loader = getattr(yaml, "CSafeLoader", yaml.SafeLoader)
            msg = yaml.load(text, Loader=loader)  # noqa: S506 (a safe loader)
    except Exception as e:  # noqa: BLE001 (any parser error is a malformed file)
        raise InputError(f"{str(path)!r} is not valid {fmt.upper()}: {e}") from None
    return ExportedTrajectory.from_message(msg, str(path))


def _read_csv(text: str, source: str, joint_names: tuple[str, ...] | None) -> ExportedTrajectory:
    rows = list(csv.reader(io.StringIO(text)))
    if not rows or rows[0][:1] != ["time_s"]:
        raise InputError(f"{source}: expected a CSV with a 'time_s,q1,...' header")
    if joint_names is None:
        from .robot import UR3e

        joint_names = UR3e().joint_names
    if len(rows[0]) != 1 + len(joint_names):
        raise InputError(f"{source}: {len(rows[0]) - 1} joint columns, expected {len(joint_names)}")
    try:
        data = np.array([[float(x) for x in r] for r in rows[1:]], dtype=np.float64)
    except ValueError as e:
        raise InputError(f"{source}: a value is not a number ({e})") from None
    if data.ndim != 2 or data.shape[1] != len(rows[0]):
        raise InputError(f"{source}: rows of unequal length")
    ns = np.round(data[:, 0] * _NS_PER_S).astype(np.int64)
    return ExportedTrajectory(tuple(joint_names), ns, data[:, 1:].copy(), None, None)
