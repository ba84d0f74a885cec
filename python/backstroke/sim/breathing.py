"""Breathing: the back's skin moves along its normal, most over the rib cage, less lower down.

A :class:`Breathing` is a :class:`~backstroke.sim.back.NormalDisplacement` for
``BackSurface(displacement=...)``: outward offset = spatial weight(v) × breath(t).

- Breath(t): each breath rises from its floor by its own depth and falls back,
  ``depth_i · ½(1 − cos 2π τ/T_i)`` minus half the mean depth, so the offset swings around
  zero and is continuous in position and velocity from breath to breath. Regular breathing
  has one period ``60/rate_bpm`` and one depth ``amplitude_m`` (peak to peak); irregular
  breathing draws each breath's period and depth from normal distributions (coefficients of
  variation ``rate_cv``, ``depth_cv``), seeded.
- Weight(v): 1 over the rib cage (torso height ``v`` above ``rib_cage_v_m``), falling smoothly
  to ``lumbar_weight`` below ``lumbar_v_m`` (quiet breathing moves the lower back less).

``phase_s`` shifts the waveform; the default puts t = 0 at mid-inhale (offset 0), so a shape
captured at t = 0 is the mean shape, the fairest case for a plan captured once.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from ..errors import InputError

__all__ = ["Breathing"]

F64 = NDArray[np.float64]

_BREATHS = 4096
"""Breaths drawn ahead for irregular breathing (at 12/min: over five hours)."""


@dataclass(frozen=True)
class Breathing:
    """Breathing as a normal displacement of the back (SI units; see the module doc)."""

    amplitude_m: float = 0.004
    """Peak-to-peak displacement over the rib cage (m); quiet breathing: about 3–5 mm."""
    rate_bpm: float = 15.0
    """Breaths per minute (adults: 12–20)."""
    lumbar_weight: float = 0.35
    """Share of the rib cage's displacement left at the lumbar region."""
    rib_cage_v_m: float = 0.0
    """Torso height above which the full displacement applies (m)."""
    lumbar_v_m: float = -0.15
    """Torso height below which only ``lumbar_weight`` of it applies (m)."""
    irregular: bool = False
    """Vary rate and depth from breath to breath."""
    rate_cv: float = 0.15
    """Coefficient of variation of the breath period when irregular."""
    depth_cv: float = 0.2
    """Coefficient of variation of the breath depth when irregular."""
    seed: int = 0
    """Seeds the irregular breaths."""
    phase_s: float | None = None
    """Time shift of the waveform (s); None: a quarter period (t = 0 at mid-inhale)."""
    _starts_s: F64 = field(init=False, repr=False, compare=False)
    _periods_s: F64 = field(init=False, repr=False, compare=False)
    _depths_m: F64 = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if not (math.isfinite(self.amplitude_m) and 0 <= self.amplitude_m <= 0.03):
            raise InputError(
                f"breathing amplitude must be in [0, 30] mm, got {self.amplitude_m * 1e3:.6g} mm"
            )
        if not (math.isfinite(self.rate_bpm) and 2 <= self.rate_bpm <= 60):
            raise InputError(f"breathing rate must be in [2, 60] breaths/min, got {self.rate_bpm}")
        if not 0 <= self.lumbar_weight <= 1:
            raise InputError(f"lumbar_weight must be in [0, 1], got {self.lumbar_weight}")
        if not self.lumbar_v_m < self.rib_cage_v_m:
            raise InputError("lumbar_v_m must lie below rib_cage_v_m")
        if not (0 <= self.rate_cv < 0.5 and 0 <= self.depth_cv < 0.5):
            raise InputError("rate_cv and depth_cv must be in [0, 0.5)")
        period = 60.0 / self.rate_bpm
        if self.irregular:
            rng = np.random.default_rng(self.seed)
            periods = period * np.clip(1 + self.rate_cv * rng.standard_normal(_BREATHS), 0.5, 1.5)
            depths = self.amplitude_m * np.clip(
                1 + self.depth_cv * rng.standard_normal(_BREATHS), 0.3, 1.7
            )
        else:
            periods = np.full(1, period)
            depths = np.full(1, self.amplitude_m)
        starts = np.concatenate([[0.0], np.cumsum(periods)[:-1]])
        object.__setattr__(self, "_starts_s", starts)
        object.__setattr__(self, "_periods_s", periods)
        object.__setattr__(self, "_depths_m", depths)

    @property
    def period_s(self) -> float:
        """Mean breath period (s)."""
        return 60.0 / self.rate_bpm

    @property
    def max_outward_m(self) -> float:
        """Largest outward offset anywhere, ever (m): for clearance margins."""
        return float(self._depths_m.max() - self.amplitude_m / 2)

    @property
    def max_inward_m(self) -> float:
        """Largest inward offset anywhere, ever (m): every breath starts from −amplitude/2."""
        return float(self.amplitude_m / 2)

    @property
    def max_speed_mps(self) -> float:
        """Largest skin speed along the normal (m/s)."""
        return float(np.max(math.pi * self._depths_m / self._periods_s))

    def breath_m(self, t_s: float) -> float:
        """Offset (m) over the rib cage at sim time ``t_s``."""
        t = t_s + (self.period_s / 4 if self.phase_s is None else self.phase_s)
        if not self.irregular:
            i, tau = 0, t % self.period_s
        else:
            total = self._starts_s[-1] + self._periods_s[-1]
            t = t % total
            i = int(np.searchsorted(self._starts_s, t, side="right") - 1)
            tau = t - self._starts_s[i]
        rise = 0.5 * (1 - math.cos(2 * math.pi * tau / self._periods_s[i]))
        return float(self._depths_m[i] * rise - self.amplitude_m / 2)

    def weight(self, v_m: F64) -> F64:
        """Spatial weight (0…1] at torso height ``v_m``: smoothstep lumbar → rib cage."""
        x = np.clip(
            (np.asarray(v_m, float) - self.lumbar_v_m) / (self.rib_cage_v_m - self.lumbar_v_m),
            0.0,
            1.0,
        )
        s = x * x * (3 - 2 * x)
        return np.asarray(self.lumbar_weight + (1 - self.lumbar_weight) * s, dtype=np.float64)

    def offset_m(self, u_m: F64, v_m: F64, t_s: float) -> F64:
        """Outward offset (m) at torso coordinates ``(u_m, v_m)`` and sim time ``t_s``."""
        w = self.weight(v_m)
        return np.asarray(
            np.broadcast_to(w, np.broadcast_shapes(np.shape(u_m), np.shape(w)))
            * self.breath_m(t_s),
            dtype=np.float64,
        )
