"""The contact-force loop along the back's normal, shared by the simulation and the real arm.

An admittance with pure damping, run every control period (500 Hz): the pad is moved along
the planned tool z (into the back) by an offset ``δ`` on top of the planned path,

    B · dδ/dt = F_set − F_measured,        |dδ/dt| ≤ rate_limit,   |δ| ≤ offset_limit,

so the pressing force settles at the set point with the closed-loop bandwidth ``k_contact / B``
(the contact's stiffness over the damping). Tangential motion and orientation stay the
planner's. The measured force is the sensor's wrench with the payload's weight removed and
the bias zeroed out of contact, low-pass filtered (2nd-order Butterworth).

What it refuses to do, whatever the reading says (a robot touching a person):

- push further on an invalid reading: NaN/inf, a saturated axis (≥ 99 % of the sensor's
  range) or a frozen sensor (the raw 6-vector unchanged for ``freeze_samples`` periods — a live
  strain-gauge reading with the UR3e's noise never repeats exactly) stop the loop at once;
- run with a set point above ``setpoint_ceiling_n`` (default 5 N) or with a floor, set point
  and ceiling out of order;
- zero the sensor in contact: zeroing is only accepted while the planner holds the pad clear
  of the back, from a still reading (spread within the noise) that stays within the sensor's
  accuracy band and, after the first zero, within ``rezero_tolerance_n`` of the last one;
- keep stroking without contact: after contact is made, force under ``contact_floor_n`` for
  ``contact_lost_s`` (100 ms) is a lost contact; no contact within ``contact_timeout_s`` of the
  stroke's start is one as well;
- exceed the force ceiling: any filtered force magnitude above ``force_ceiling_n`` (10 N) stops.

Every stop is a :class:`ForceFault` with a one-line reason; the caller lifts the pad off and
retreats. Units: newtons, metres, seconds.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ._arrays import float64_array, real_number
from .errors import InputError, SafetyError

__all__ = [
    "UR3E_FT",
    "ButterworthLowPass",
    "FTSpec",
    "ForceFault",
    "ForceLoop",
    "ForceLoopConfig",
    "ForceStep",
]

F64 = NDArray[np.float64]
STANDARD_GRAVITY_MPS2 = 9.80665
#: Time above the contact floor that counts as contact made (s).
CONTACT_MADE_S = 0.02


@dataclass(frozen=True)
class FTSpec:
    """Figures of a 6-axis force/torque sensor (per axis)."""

    force_range_n: float
    force_precision_n: float
    force_accuracy_n: float
    torque_range_nm: float
    torque_precision_nm: float
    torque_accuracy_nm: float


#: The UR3e's built-in flange F/T sensor, as UR's e-Series technical specifications give it
#: (force x-y-z: range 30 N, precision 1.0 N, accuracy 3.5 N; torque x-y-z: range 10 N·m,
#: precision 0.02 N·m, accuracy 0.10 N·m).
UR3E_FT = FTSpec(30.0, 1.0, 3.5, 10.0, 0.02, 0.10)


class ForceFault(SafetyError):
    """The force loop stopped the stroke (the reason is the message); lift off and retreat."""


@dataclass(frozen=True)
class ForceLoopConfig:
    """The loop's settings. Newtons, metres, seconds."""

    setpoint_n: float = 2.0
    """Pressing force along the back's normal to hold during the stroke."""
    setpoint_ceiling_n: float = 5.0
    """Set points above this are refused."""
    force_ceiling_n: float = 10.0
    """A filtered force magnitude above this stops the stroke."""
    contact_floor_n: float = 0.5
    """Pressing force under this counts as no contact."""
    contact_lost_s: float = 0.1
    """Time under the floor (after contact was made) that counts as a lost contact."""
    contact_timeout_s: float = 0.6
    """Time from the stroke's start within which contact must be made."""
    damping_n_s_per_m: float = 40.0
    """Admittance damping B: dδ/dt = (F_set − F) / B (bandwidth ≈ k_contact / B)."""
    offset_limit_m: float = 0.010
    """Bound on |δ|, the offset from the planned surface along the normal."""
    rate_limit_mps: float = 0.015
    """Bound on |dδ/dt|."""
    filter_cutoff_hz: float = 15.0
    """Cut-off of the 2nd-order Butterworth on the force reading."""
    sensor: FTSpec = UR3E_FT
    freeze_samples: int = 25
    """A raw reading unchanged this many periods in a row is a frozen sensor (50 ms)."""
    saturation_fraction: float = 0.99
    """A raw axis at this fraction of its range or more is saturated."""
    rezero_tolerance_n: float = 1.0
    """How far a new zero (force magnitude) may move from the previous one."""
    payload_mass_kg: float = 0.05
    """Mass hanging below the sensor (the pad), whose weight is removed from the reading."""
    payload_com_m: tuple[float, float, float] = (0.0, 0.0, 0.012)
    """Its centre of mass in the sensor frame."""

    def __post_init__(self) -> None:
        for name in (
            "setpoint_n",
            "setpoint_ceiling_n",
            "force_ceiling_n",
            "contact_floor_n",
            "contact_lost_s",
            "contact_timeout_s",
            "damping_n_s_per_m",
            "offset_limit_m",
            "rate_limit_mps",
            "filter_cutoff_hz",
            "rezero_tolerance_n",
        ):
            v = getattr(self, name)
            if not (isinstance(v, int | float) and math.isfinite(v) and v > 0):
                raise InputError(f"ForceLoopConfig.{name} must be finite and > 0, got {v!r}")
        if self.setpoint_n > self.setpoint_ceiling_n:
            raise InputError(
                f"force set point {self.setpoint_n:g} N is above the "
                f"{self.setpoint_ceiling_n:g} N set-point ceiling; refusing"
            )
        if self.setpoint_ceiling_n >= self.force_ceiling_n:
            raise InputError(
                f"the set-point ceiling ({self.setpoint_ceiling_n:g} N) must stay below the "
                f"force ceiling that stops the stroke ({self.force_ceiling_n:g} N)"
            )
        if self.contact_floor_n >= self.setpoint_n:
            raise InputError(
                f"the contact floor ({self.contact_floor_n:g} N) must be below the set point "
                f"({self.setpoint_n:g} N)"
            )
        if self.force_ceiling_n >= self.sensor.force_range_n:
            raise InputError(
                f"the force ceiling ({self.force_ceiling_n:g} N) must be inside the sensor's "
                f"±{self.sensor.force_range_n:g} N range"
            )
        if self.offset_limit_m > 0.02:
            raise InputError(f"offset_limit_m must be at most 20 mm, got {self.offset_limit_m}")
        if self.rate_limit_mps > 0.05:
            raise InputError(f"rate_limit_mps must be at most 50 mm/s, got {self.rate_limit_mps}")
        if self.freeze_samples < 3 or not 0.5 <= self.saturation_fraction <= 1.0:
            raise InputError("freeze_samples must be >= 3 and saturation_fraction in [0.5, 1]")
        if self.payload_mass_kg < 0 or len(self.payload_com_m) != 3:
            raise InputError("payload_mass_kg must be >= 0 and payload_com_m three numbers")


class ButterworthLowPass:
    """2nd-order Butterworth low-pass (bilinear transform), one state per channel."""

    def __init__(self, cutoff_hz: float, dt_s: float, channels: int) -> None:
        if not 0 < cutoff_hz < 0.5 / dt_s:
            raise InputError(f"filter cut-off {cutoff_hz} Hz must be in (0, {0.5 / dt_s:g}) Hz")
        k = math.tan(math.pi * cutoff_hz * dt_s)
        q = math.sqrt(2.0)
        norm = 1.0 / (1.0 + q * k + k * k)
        self.b = (k * k * norm, 2.0 * k * k * norm, k * k * norm)
        self.a = (2.0 * (k * k - 1.0) * norm, (1.0 - q * k + k * k) * norm)
        self.z1 = np.zeros(channels)
        self.z2 = np.zeros(channels)
        self.primed = False

    def reset(self, value: F64) -> None:
        """Starts the filter at steady state on ``value``."""
        v = np.asarray(value, dtype=np.float64)
        b0, b1, b2 = self.b
        a1, a2 = self.a
        self.z1 = v * (1.0 - b0)
        self.z2 = v * (b2 - a2)
        self.primed = True

    def __call__(self, x: F64) -> F64:
        if not self.primed:
            self.reset(x)
        b0, b1, b2 = self.b
        a1, a2 = self.a
        y = b0 * x + self.z1
        self.z1 = b1 * x - a1 * y + self.z2
        self.z2 = b2 * x - a2 * y
        return np.asarray(y, dtype=np.float64)


@dataclass(frozen=True)
class ForceStep:
    """One period's output of :meth:`ForceLoop.update`."""

    offset_m: float
    """δ along the planned tool z (into the back) to add to the planned pose now."""
    force_n: float
    """Filtered pressing force along tool z (N), bias and payload removed."""
    force_magnitude_n: float
    """Filtered magnitude of the force vector (N), for the ceiling."""


class ForceLoop:
    """The loop's state. ``zero`` while the pad is clear of the back, then ``update`` every
    period with the raw sensor wrench (sensor frame, tool z into the back) and the gravity
    direction in the sensor frame; raises :class:`ForceFault` when it must stop."""

    def __init__(self, config: ForceLoopConfig, dt_s: float) -> None:
        dt_s = real_number("dt_s", dt_s)
        if not (math.isfinite(dt_s) and 0 < dt_s <= 0.01):
            raise InputError(f"the force loop runs at >= 100 Hz; dt {dt_s} s")
        self.config, self.dt_s = config, dt_s
        self.bias = np.zeros(6)
        self.zeroed = False
        self.offset_m = 0.0
        self._filter = ButterworthLowPass(config.filter_cutoff_hz, dt_s, 6)
        self._last_raw: F64 | None = None
        self._same = 0
        self._low_s = 0.0
        self._above_s = 0.0
        self._contact = False
        self._phase_s = 0.0
        self.force_n = 0.0
        self.faulted: str | None = None

    # -- zeroing ----------------------------------------------------------------------------
    def payload_wrench(self, gravity_sensor: F64) -> F64:
        """(6,) what the payload's weight reads in the sensor frame, for gravity direction
        ``gravity_sensor`` (unit vector, sensor frame): force −m·g, torque c × (−m·g)."""
        c = self.config
        f = -c.payload_mass_kg * STANDARD_GRAVITY_MPS2 * np.asarray(gravity_sensor, float)
        return np.concatenate([f, np.cross(np.asarray(c.payload_com_m), f)])

    def zero(self, raw_window: F64, gravity_sensor: F64) -> None:
        """Zeroes the bias on readings taken with the pad clear of the back and still:
        ``raw_window`` (K, 6), K ≥ 10; ``gravity_sensor`` (3,) or one per reading (K, 3).
        Refuses (ForceFault) a window that is not still, a bias outside the sensor's accuracy
        band, or a zero that moved from the last one."""
        w = float64_array(raw_window, "zeroing needs (K >= 10, 6) F/T readings (numbers)")
        c, s = self.config, self.config.sensor
        if w.ndim != 2 or w.shape[1] != 6 or w.shape[0] < 10:
            raise InputError(f"zeroing needs (K >= 10, 6) readings, got {w.shape}")
        if not np.isfinite(w).all():
            raise ForceFault("the F/T sensor gave invalid readings while zeroing; stopped")
        self._check_raw(w[-1])
        spread = float(np.max(np.std(w[:, :3], axis=0)))
        if spread > 3.0 * s.force_precision_n + 0.05:
            raise ForceFault(
                f"the F/T reading is not still while zeroing (σ {spread:.2f} N); "
                "something touches the pad — not zeroing, stopped"
            )
        g = float64_array(gravity_sensor, "gravity_sensor must be numbers (unit vectors)")
        if g.ndim == 2:  # one gravity direction per reading: the arm turned while zeroing
            if g.shape != (w.shape[0], 3):
                raise InputError(f"zeroing needs one gravity direction per reading, got {g.shape}")
            payload = np.mean([self.payload_wrench(self._gravity(gi)) for gi in g], axis=0)
        else:
            payload = self.payload_wrench(self._gravity(g))
        bias = w.mean(axis=0) - payload
        if float(np.max(np.abs(bias[:3]))) > 1.5 * s.force_accuracy_n:
            raise ForceFault(
                f"the F/T bias {np.abs(bias[:3]).max():.1f} N is beyond 1.5× the sensor's "
                f"{s.force_accuracy_n:g} N accuracy out of contact; not zeroing, stopped"
            )
        if self.zeroed:
            moved = float(np.linalg.norm(bias[:3] - self.bias[:3]))
            if moved > c.rezero_tolerance_n:
                raise ForceFault(
                    f"the F/T zero moved by {moved:.2f} N since the last one while the pad "
                    "was clear of the back; not zeroing, stopped"
                )
        self.bias = bias
        self.zeroed = True
        self._filter.primed = False

    # -- every period ---------------------------------------------------------------------------
    def _check_raw(self, raw: F64) -> None:
        c, s = self.config, self.config.sensor
        if raw.shape != (6,) or not np.isfinite(raw).all():
            self._fault("the F/T sensor gave an invalid reading (NaN or inf)")
        if np.any(np.abs(raw[:3]) >= c.saturation_fraction * s.force_range_n) or np.any(
            np.abs(raw[3:]) >= c.saturation_fraction * s.torque_range_nm
        ):
            self._fault("the F/T sensor is saturated")

    def _gravity(self, gravity_sensor: object) -> F64:
        """The gravity direction (3,): a unit vector (within 5 %), sensor frame. Not one — a
        NaN from the arm's pose, a vector in m/s² — is a fault: the payload compensation
        would be wrong (NaN slipped past the force ceiling and made the offset NaN)."""
        g = float64_array(gravity_sensor, "gravity_sensor must be 3 numbers (a unit vector)")
        if g.shape != (3,):
            raise InputError(f"gravity_sensor must have shape (3,), got {g.shape}")
        norm = float(np.linalg.norm(g))
        if not abs(norm - 1.0) <= 0.05:
            self._fault(
                f"the gravity direction {g.tolist()} is not a unit vector (|g| = {norm:.3g})"
            )
        return g

    def _fault(self, reason: str) -> None:
        self.faulted = reason
        raise ForceFault(f"{reason}; stopped without pushing further")

    def begin_phase(self) -> None:
        """A new stroke starts: contact must be made within ``contact_timeout_s``."""
        self._phase_s = 0.0
        self._contact = False
        self._low_s = 0.0
        self._above_s = 0.0

    def update(
        self,
        raw: F64,
        gravity_sensor: F64,
        *,
        control: str,
        stroke_time_s: float = 0.0,
        as_received: F64 | None = None,
    ) -> ForceStep:
        """One period. ``control``: ``"stroke"`` (the loop acts and watches the contact),
        ``"descend"`` (acts while touching, no lost-contact watch), ``"release"`` (δ decays
        to 0 at the rate limit: lift-off) or ``"hold"`` (δ kept; only the checks run).
        ``as_received``: the reading as the sensor sent it (before a change of frame), for
        the frozen-sensor check; default ``raw``."""
        c = self.config
        raw = float64_array(raw, "the F/T reading must be 6 numbers (N, N·m)")
        if raw.shape != (6,):  # a malformed sensor packet: a fault, the arm stops
            self._fault(f"the F/T sensor gave an invalid reading (shape {raw.shape}, not (6,))")
        t = real_number("stroke_time_s", stroke_time_s)
        if not math.isfinite(t):
            raise InputError(f"stroke_time_s must be finite, got {stroke_time_s!r}")
        self._check_raw(raw)
        g = self._gravity(gravity_sensor)
        seen = raw if as_received is None else float64_array(as_received, "as_received: 6 numbers")
        if self._last_raw is not None and np.array_equal(seen, self._last_raw):
            self._same += 1
            if self._same + 1 >= c.freeze_samples:
                self._fault(f"the F/T sensor is frozen ({self._same + 1} identical readings)")
        else:
            self._same = 0
        self._last_raw = seen.copy()
        comp = raw - self.bias - self.payload_wrench(g)
        filt = self._filter(comp)
        self.force_n = float(filt[2])
        mag = float(np.linalg.norm(filt[:3]))
        if not (math.isfinite(self.force_n) and math.isfinite(mag)):  # NaN passes a ceiling
            self._fault("the compensated F/T force is not finite")
        if self.zeroed and mag > c.force_ceiling_n:  # before the zero the bias is unknown
            self._fault(
                f"contact force {mag:.1f} N (F/T) above the {c.force_ceiling_n:g} N ceiling"
            )
        if control in ("stroke", "descend"):
            if not self.zeroed:
                self._fault("the F/T sensor was not zeroed before contact")
            in_contact = self.force_n >= c.contact_floor_n
            if control == "stroke":
                self._watch_contact(in_contact, t)
            # in the descent only while touching: a noise spike in free air must not wind δ up
            if control == "stroke" or in_contact:
                self._move((c.setpoint_n - self.force_n) / c.damping_n_s_per_m)
        elif control == "release":
            self._move(-self.offset_m / self.dt_s)
        elif control != "hold":
            raise InputError(f"unknown force-loop control {control!r}")
        return ForceStep(self.offset_m, self.force_n, mag)

    def _watch_contact(self, in_contact: bool, stroke_time_s: float) -> None:
        c = self.config
        if in_contact:
            self._above_s += self.dt_s
            self._low_s = 0.0
            if self._above_s >= CONTACT_MADE_S - 1e-9:
                self._contact = True  # 20 ms above the floor: a noise spike is not a touch
            return
        self._above_s = 0.0
        if not self._contact:
            if stroke_time_s > c.contact_timeout_s:
                self._fault(
                    f"no contact (F/T under {c.contact_floor_n:g} N) within "
                    f"{c.contact_timeout_s:g} s of the stroke's start"
                )
            return
        self._low_s += self.dt_s
        if self._low_s >= c.contact_lost_s - 1e-9:
            self._fault(
                f"contact lost: F/T under {c.contact_floor_n:g} N for {self._low_s * 1000:.0f} ms"
            )

    def _move(self, rate_mps: float) -> None:
        c = self.config
        rate = min(max(rate_mps, -c.rate_limit_mps), c.rate_limit_mps)
        self.offset_m = min(
            max(self.offset_m + rate * self.dt_s, -c.offset_limit_m), c.offset_limit_m
        )
