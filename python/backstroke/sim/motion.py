"""Person motion beyond breathing: a slow sway and a sudden shift of the whole back.

Both move the back along its normal (towards or away from the robot), uniformly over the back
— a rigid anteroposterior motion of the trunk, which is what matters for a stroke that follows
the surface and what the D435 and the replanner can see: the profile under the stroke moves
along the camera's view. (A sideways sway along the back's surface changes neither the depth
profile nor the normal under the pad.) They add to breathing through
:class:`CombinedDisplacement`.

- ``sway``: ``amplitude_m · sin(2π f t)``, ±1 cm at 0.1–0.3 Hz (postural sway of a seated
  person);
- ``shift``: ``amplitude_m · smoothstep((t − start_s) / duration_s)``, 2 cm in 0.5 s (the
  person settles back or leans), positive towards the robot.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ..errors import InputError
from .back import NormalDisplacement

__all__ = ["MOTIONS", "CombinedDisplacement", "PersonMotion"]

F64 = NDArray[np.float64]

MOTIONS = ("sway", "shift")


@dataclass(frozen=True)
class PersonMotion:
    """A rigid motion of the back along its normal (see the module doc). SI units."""

    kind: str = "sway"
    amplitude_m: float = 0.01
    """Sway: half the peak-to-peak (m); shift: the total displacement (m, > 0 towards the
    robot)."""
    frequency_hz: float = 0.2
    """Sway frequency (Hz, 0.1–0.3 for postural sway)."""
    start_s: float = 5.0
    """Shift: when it begins (sim time, s)."""
    duration_s: float = 0.5
    """Shift: how long it takes (s)."""

    def __post_init__(self) -> None:
        if self.kind not in MOTIONS:
            raise InputError(f"motion must be one of {', '.join(MOTIONS)}, got {self.kind!r}")
        if not (math.isfinite(self.amplitude_m) and abs(self.amplitude_m) <= 0.05):
            raise InputError(f"motion amplitude must be within ±50 mm, got {self.amplitude_m}")
        if not (math.isfinite(self.frequency_hz) and 0.01 <= self.frequency_hz <= 2.0):
            raise InputError(f"sway frequency must be in [0.01, 2] Hz, got {self.frequency_hz}")
        if not (math.isfinite(self.duration_s) and self.duration_s > 0):
            raise InputError(f"shift duration must be > 0 s, got {self.duration_s}")
        if not (math.isfinite(self.start_s) and self.start_s >= 0):
            raise InputError(f"shift start must be >= 0 s, got {self.start_s}")

    def offset_at(self, t_s: float) -> float:
        """Outward offset (m) at sim time ``t_s``."""
        if self.kind == "sway":
            return self.amplitude_m * math.sin(2 * math.pi * self.frequency_hz * t_s)
        x = min(max((t_s - self.start_s) / self.duration_s, 0.0), 1.0)
        return self.amplitude_m * x * x * (3 - 2 * x)

    def offset_m(self, u_m: F64, v_m: F64, t_s: float) -> F64:
        """Outward offset (m) at torso coordinates ``(u_m, v_m)`` and sim time ``t_s``."""
        shape = np.broadcast_shapes(np.shape(u_m), np.shape(v_m))
        return np.full(shape, self.offset_at(t_s))

    @property
    def max_outward_m(self) -> float:
        """Largest outward offset ever (m): for clearance margins."""
        return max(abs(self.amplitude_m) if self.kind == "sway" else self.amplitude_m, 0.0)

    @property
    def max_inward_m(self) -> float:
        """Largest inward offset ever (m, away from the robot): for the height field's room."""
        return max(abs(self.amplitude_m) if self.kind == "sway" else -self.amplitude_m, 0.0)

    @property
    def max_speed_mps(self) -> float:
        """Largest speed along the normal (m/s)."""
        if self.kind == "sway":
            return 2 * math.pi * self.frequency_hz * abs(self.amplitude_m)
        return 1.5 * abs(self.amplitude_m) / self.duration_s

    def as_dict(self) -> dict[str, float | str]:
        out: dict[str, float | str] = {"kind": self.kind, "amplitude_mm": self.amplitude_m * 1000}
        if self.kind == "sway":
            out["frequency_hz"] = self.frequency_hz
        else:
            out.update(start_s=self.start_s, duration_s=self.duration_s)
        out["max_speed_mm_s"] = self.max_speed_mps * 1000
        return out


@dataclass(frozen=True)
class CombinedDisplacement:
    """The sum of several normal displacements (breathing + a person's motion)."""

    parts: Sequence[NormalDisplacement]

    def offset_m(self, u_m: F64, v_m: F64, t_s: float) -> F64:
        total = np.zeros(np.broadcast_shapes(np.shape(u_m), np.shape(v_m)))
        for p in self.parts:
            total = total + p.offset_m(u_m, v_m, t_s)
        return np.asarray(total, dtype=np.float64)

    @property
    def max_outward_m(self) -> float:
        return float(sum(float(getattr(p, "max_outward_m", 0.0)) for p in self.parts))

    @property
    def max_inward_m(self) -> float:
        return float(sum(float(getattr(p, "max_inward_m", 0.0)) for p in self.parts))

    @property
    def max_speed_mps(self) -> float:
        return float(sum(float(getattr(p, "max_speed_mps", 0.0)) for p in self.parts))
