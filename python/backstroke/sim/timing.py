"""Time laws: a joint path becomes a trajectory sampled at the controller rate.

Along a path parametrised by ``p`` (arc length of the TCP in metres for strokes, or the largest
joint displacement in radians for joint moves) the speed rises from rest to the cruise speed,
holds it, and falls back to rest. The ramps are quintic (smoothstep on the speed), so the
acceleration is continuous and starts and ends at zero. The joint trajectory
q(t) = q(p(t)) is checked against the UR3e's joint velocity and acceleration limits; when a
limit would be exceeded, the cruise speed is lowered until it is not, and when that would mean
crawling below ``min_speed_fraction`` of the request, the segment is refused.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray
from scipy.interpolate import CubicSpline

from ..errors import InputError, SafetyError

__all__ = [
    "SERVO_RATE_HZ",
    "SPEEDS_MPS",
    "STROKE_ACCELERATION_MPS2",
    "UR3E_ACCELERATION_LIMITS_RAD_S2",
    "UR3E_VELOCITY_LIMITS_RAD_S",
    "JointLimits",
    "JointTrajectory",
    "SpeedProfile",
    "time_parametrise",
]

F64 = NDArray[np.float64]

#: The UR e-series controller's rate (Hz): servoJ takes one sample per 2 ms period, the
#: ``dt_s`` a trajectory for the real arm must have (and the MuJoCo scene's default timestep).
SERVO_RATE_HZ = 500.0
#: Largest TCP acceleration along a stroke (m/s²): reaches 8.5 cm/s within about 0.6 s.
STROKE_ACCELERATION_MPS2 = 0.25
#: The paper's two stroke speeds (m/s): slow 2.8 cm/s and medium 8.5 cm/s.
SPEEDS_MPS = {"slow": 0.028, "medium": 0.085}
#: UR3e datasheet: 180°/s on base, shoulder and elbow, 360°/s on the wrists.
UR3E_VELOCITY_LIMITS_RAD_S = (math.pi, math.pi, math.pi, 2 * math.pi, 2 * math.pi, 2 * math.pi)
#: UR publishes no joint acceleration limit; we allow each joint to reach its full speed in
#: no less than one second (π rad/s² on the large joints, 2π on the wrists): conservative.
UR3E_ACCELERATION_LIMITS_RAD_S2 = UR3E_VELOCITY_LIMITS_RAD_S


@dataclass(frozen=True)
class JointLimits:
    """Per-joint limits the trajectories must respect."""

    velocity_rad_s: tuple[float, ...] = UR3E_VELOCITY_LIMITS_RAD_S
    acceleration_rad_s2: tuple[float, ...] = UR3E_ACCELERATION_LIMITS_RAD_S2

    def __post_init__(self) -> None:
        for name in ("velocity_rad_s", "acceleration_rad_s2"):
            values = getattr(self, name)
            if len(values) != 6 or not all(math.isfinite(v) and v > 0 for v in values):
                raise InputError(f"JointLimits.{name} must be 6 positive numbers, got {values!r}")


@dataclass(frozen=True)
class SpeedProfile:
    """The scalar time law p(t) along a path: quintic ramps around a cruise phase."""

    length: float
    """Path length (m or rad)."""
    cruise_speed: float
    """Speed of the cruise phase (m/s or rad/s)."""
    ramp_s: float
    """Duration of each ramp (s)."""

    @property
    def duration_s(self) -> float:
        if self.cruise_speed <= 0:
            return 0.0
        return self.length / self.cruise_speed + self.ramp_s

    @property
    def cruise_start_s(self) -> float:
        return self.ramp_s

    @property
    def cruise_end_s(self) -> float:
        return self.duration_s - self.ramp_s

    def evaluate(self, t_s: F64) -> tuple[F64, F64, F64]:
        """(p, ṗ, p̈) at times ``t_s`` (clamped to [0, duration])."""
        T, V, tr = self.duration_s, self.cruise_speed, self.ramp_s
        t = np.clip(np.asarray(t_s, dtype=np.float64), 0.0, T)
        p, pd, pdd = np.zeros_like(t), np.zeros_like(t), np.zeros_like(t)
        if T == 0.0:
            return p, pd, pdd
        # ramp up on [0, tr]: ṗ = V·σ(t/tr), σ = 10x³ − 15x⁴ + 6x⁵
        x = np.clip(t / tr, 0.0, 1.0)
        up_p = V * tr * (2.5 * x**4 - 3 * x**5 + x**6)
        up_v = V * (10 * x**3 - 15 * x**4 + 6 * x**5)
        up_a = V / tr * (30 * x**2 - 60 * x**3 + 30 * x**4)
        # ramp down, mirrored in time
        y = np.clip((T - t) / tr, 0.0, 1.0)
        dn_p = self.length - V * tr * (2.5 * y**4 - 3 * y**5 + y**6)
        dn_v = V * (10 * y**3 - 15 * y**4 + 6 * y**5)
        dn_a = -V / tr * (30 * y**2 - 60 * y**3 + 30 * y**4)
        cruise = V * (t - tr / 2)
        first, last = t < tr, t > T - tr
        p = np.where(first, up_p, np.where(last, dn_p, cruise))
        pd = np.where(first, up_v, np.where(last, dn_v, V))
        pdd = np.where(first, up_a, np.where(last, dn_a, 0.0))
        return p, pd, pdd


def _profile(length: float, speed: float, accel: float, min_ramp_s: float) -> SpeedProfile:
    ramp = max(min_ramp_s, 1.875 * speed / accel)  # peak of the quintic ramp's acceleration
    if length < speed * ramp:  # too short to cruise: lower the speed so the ramps meet
        speed = math.sqrt(length * accel / 1.875)
        ramp = max(min_ramp_s, 1.875 * speed / accel)
        speed = min(speed, length / ramp)
    return SpeedProfile(length=length, cruise_speed=speed, ramp_s=ramp)


@dataclass(frozen=True)
class JointTrajectory:
    """Joint positions, velocities and accelerations sampled every ``dt_s`` from ``t0_s``.

    After its end the trajectory holds its last position at rest; before its start, its first.
    ``replace``-able mid-motion: a controller follows whichever trajectory it was last given.
    """

    t0_s: float
    """Sim time of the first sample (s)."""
    dt_s: float
    q_rad: F64
    """(M, 6) joint positions (rad)."""
    qd_rad_s: F64
    """(M, 6) joint velocities (rad/s)."""
    qdd_rad_s2: F64
    """(M, 6) joint accelerations (rad/s²)."""
    p: F64
    """(M,) path parameter (m along the TCP path, or rad for joint moves)."""
    cruise: NDArray[np.bool_]
    """(M,) samples in the constant-speed phase."""
    label: str = ""
    """What the segment is ("approach", "stroke", ...)."""
    speed_scale: float = 1.0
    """Cruise speed achieved / requested (< 1 when a joint limit forced a slower segment)."""
    tags: dict[str, float] = field(default_factory=dict)

    def __len__(self) -> int:
        return int(self.q_rad.shape[0])

    @property
    def duration_s(self) -> float:
        return (len(self) - 1) * self.dt_s

    @property
    def t_end_s(self) -> float:
        return self.t0_s + self.duration_s

    def index(self, t_s: float) -> int:
        """The sample at (or just before) sim time ``t_s``, clamped."""
        i = int(math.floor((t_s - self.t0_s) / self.dt_s + 1e-9))
        return min(max(i, 0), len(self) - 1)

    def state(self, t_s: float) -> tuple[F64, F64, F64]:
        """(q, q̇, q̈) to follow at sim time ``t_s``; at rest outside the trajectory."""
        i = self.index(t_s)
        if t_s > self.t_end_s or t_s < self.t0_s:
            return self.q_rad[i], np.zeros(6), np.zeros(6)
        return self.q_rad[i], self.qd_rad_s[i], self.qdd_rad_s2[i]

    def shifted(self, t0_s: float) -> JointTrajectory:
        """The same trajectory starting at sim time ``t0_s``."""
        return JointTrajectory(
            t0_s,
            self.dt_s,
            self.q_rad,
            self.qd_rad_s,
            self.qdd_rad_s2,
            self.p,
            self.cruise,
            self.label,
            self.speed_scale,
            dict(self.tags),
        )


def time_parametrise(
    q_path: F64,
    p_path: F64,
    speed: float,
    *,
    acceleration: float,
    dt_s: float = 0.002,
    limits: JointLimits | None = None,
    min_ramp_s: float = 0.3,
    min_speed_fraction: float = 0.2,
    margin: float = 0.95,
    label: str = "",
) -> JointTrajectory:
    """Times a joint path ``q_path`` (N, 6) given at path parameters ``p_path`` (N,).

    ``speed``/``acceleration``: the cruise speed and the largest path acceleration wanted
    (m/s, m/s² along the TCP path, or rad/s, rad/s² for joint moves). The joint path is a
    C² cubic spline through the samples. Raises :class:`SafetyError` when the limits would
    need a speed under ``min_speed_fraction`` × ``speed``.
    """
    lim = limits or JointLimits()
    q_path = np.asarray(q_path, dtype=np.float64)
    p_path = np.asarray(p_path, dtype=np.float64)
    if q_path.ndim != 2 or q_path.shape[1] != 6 or q_path.shape[0] != p_path.shape[0]:
        raise InputError(
            f"time_parametrise: need q (N, 6) and p (N,), got {q_path.shape}, {p_path.shape}"
        )
    if not (speed > 0 and acceleration > 0 and dt_s > 0):
        raise InputError("time_parametrise: speed, acceleration and dt_s must be > 0")
    if q_path.shape[0] < 2 or np.any(np.diff(p_path) <= 0):
        raise InputError("time_parametrise: the path parameter must increase strictly (N ≥ 2)")
    length = float(p_path[-1] - p_path[0])
    spline = CubicSpline(p_path - p_path[0], q_path, bc_type="natural")
    d1, d2 = spline.derivative(1), spline.derivative(2)
    vmax = np.asarray(lim.velocity_rad_s) * margin
    amax = np.asarray(lim.acceleration_rad_s2) * margin
    scale = 1.0
    for _ in range(12):
        prof = _profile(length, speed * scale, acceleration * scale**2, min_ramp_s)
        n = int(math.ceil(prof.duration_s / dt_s)) + 1
        t = np.arange(n, dtype=np.float64) * dt_s
        p, pd, pdd = prof.evaluate(t)
        dq, ddq = d1(p), d2(p)
        qd = dq * pd[:, None]
        qdd = ddq * (pd**2)[:, None] + dq * pdd[:, None]
        over_v = float(np.max(np.abs(qd) / vmax))
        over_a = float(np.max(np.abs(qdd) / amax))
        if over_v <= 1.0 and over_a <= 1.0:
            q = spline(p)
            q[-1] = q_path[-1]
            cruise = (t >= prof.cruise_start_s) & (t <= prof.cruise_end_s)
            return JointTrajectory(
                0.0,
                dt_s,
                q,
                qd,
                qdd,
                p + p_path[0],
                cruise,
                label,
                scale,
                {"cruise_speed": prof.cruise_speed, "ramp_s": prof.ramp_s},
            )
        scale *= 0.98 * min(1.0, 1.0 / over_v, 1.0 / math.sqrt(over_a))
        if scale < min_speed_fraction:
            break
    raise SafetyError(
        f"{label or 'segment'}: the UR3e's joint limits allow under {min_speed_fraction:.0%} "
        f"of the requested {speed:g} m/s along the path; refusing (the path likely passes near a "
        "singularity)"
    )
