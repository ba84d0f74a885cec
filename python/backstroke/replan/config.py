"""The replanner's settings (:class:`ReplanConfig`) and what it reports per frame
(:data:`EVENT_KINDS`, :class:`ReplanEvent`, :class:`ReplanResult`). SI units."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from ..errors import InputError
from ..plan import METHODS
from ..sim.timing import JointLimits, JointTrajectory

#: Methods the per-frame replanner can update (every planning method).
REPLAN_METHODS: tuple[str, ...] = METHODS

__all__ = ["EVENT_KINDS", "ReplanConfig", "ReplanEvent", "ReplanResult"]

#: What :meth:`Replanner.update` can report.
EVENT_KINDS = (
    "replanned",  # a new trajectory for the rest of the stroke
    "partial",  # the limits let in only a share of the change: taken, the stale clock runs on
    "missing",  # no frame: the last plan stays
    "timestamp",  # the frame's timestamp is not finite, not after the last, or implausible
    "frozen",  # the same pixels as the last frame (a stuck camera): the last plan stays
    "occluded",  # the arm hides the lines: the last plan stays
    "too_fast",  # the surface would move faster than breathing can: rejected
    "jump",  # the surface left the reference's neighbourhood: rejected
    "spike",  # the profile does not fit (a hand, an object): rejected
    "joint_limits",  # the new or spliced path breaks a joint limit or the TCP ceiling: rejected
    "kinematics",  # no IK for the new path: rejected
    "back_lost",  # too few valid pixels the arm does not explain: stop
    "stale",  # no good plan for too long (local clock): stop
    "late",  # the caller took back a result that came after its start (Replanner.revert)
    "finished",  # the stroke is over: nothing to do
)


def _real(name: str, v: object) -> float:
    """``v`` as a float if it is a real number (not a bool, not a string), else InputError."""
    if isinstance(v, bool) or not isinstance(v, int | float):
        raise InputError(f"ReplanConfig.{name} must be a number, got {v!r}")
    return float(v)


def _in(
    name: str, v: object, lo: float, hi: float, *, lo_open: bool, hi_open: bool = False
) -> None:
    x = _real(name, v)
    ok = math.isfinite(x) and (x > lo if lo_open else x >= lo) and (x < hi if hi_open else x <= hi)
    if not ok:
        lo_b, hi_b = "(" if lo_open else "[", ")" if hi_open else "]"
        raise InputError(f"ReplanConfig.{name} must be in {lo_b}{lo:g}, {hi:g}{hi_b}, got {v!r}")


def _integer(name: str, v: object, lo: int, hi: int) -> None:
    if isinstance(v, bool) or not isinstance(v, int) or not lo <= v <= hi:
        raise InputError(f"ReplanConfig.{name} must be an integer in [{lo}, {hi}], got {v!r}")


@dataclass(frozen=True)
class ReplanConfig:
    """How the replanner plans, checks and splices. SI units; every field is validated."""

    method: str = "surface"
    """``surface`` (the default: the reference surface plan displaced per frame), ``cubic``
    (the paper's, its curve refitted per frame) or ``linear``."""
    speed_mps: float = 0.028
    """TCP speed along the stroke (m/s), at most ``max_tcp_speed_mps``."""
    acceleration_mps2: float = 0.25
    """Path acceleration of the stroke's start and stop (m/s²)."""
    press_depth_m: float = 0.005
    """Press depth of the pad into the measured surface (m)."""
    step_m: float = 0.001
    """Waypoint spacing along the stroke (m)."""
    band_px: int = 2
    """Median over ±band_px pixels across each profile line."""
    guide_offsets_px: tuple[float, ...] = (70.0, -70.0)
    """Lateral offsets (pixels, along image u) of the guide lines beside the stroke."""
    self_filter_margin_m: float = 0.01
    """Inflation of the arm's shapes for the self-filter (m)."""
    max_surface_speed_mps: float = 0.03
    """Fastest the fitted surface may move between good frames (m/s)."""
    noise_allowance_m: float = 0.0015
    """Change between frames that depth noise alone can cause (m), added to the speed bound."""
    speed_window_s: float = 0.5
    """The speed check compares a fit with every good fit of this last stretch of time (s),
    not only the last one: the noise allowance is granted once over the window, so a steady
    motion faster than ``max_surface_speed_mps`` is refused within a few frames instead of
    being followed at up to ``noise_allowance_m`` per frame."""
    max_offset_m: float = 0.015
    """Largest offset from the reference shape accepted (m): beyond it, not breathing."""
    spike_rms_m: float = 0.004
    """Largest inlier RMS residual of a good fit (m)."""
    min_inlier_fraction: float = 0.6
    """Smallest share of the profile samples a good fit keeps, in (0, 1]."""
    min_points: int = 20
    """Fewest valid profile samples (all lines) to fit."""
    max_stale_s: float = 0.5
    """Longest time without a good plan before the stroke stops (s, local clock)."""
    blend_s: float = 0.06
    """Shortest blend of the splice from the executing to the new trajectory (s)."""
    max_blend_s: float = 0.5
    """Longest blend (s): a splice is re-timed with longer blends, up to this, until it keeps
    the joint limits and the TCP ceiling; beyond it the frame is refused."""
    max_tcp_speed_mps: float = 0.25
    """TCP speed ceiling of every trajectory the replanner returns (m/s)."""
    max_frame_age_s: float = 0.1
    """Oldest a frame may be on arrival, local clock (s): older ones are refused."""
    max_clock_skew_s: float = 0.005
    """How far a frame's timestamp may lie ahead of the local clock (s): more is refused."""
    refuse_repeated_frames: bool = True
    """Refuse a frame whose profile-line pixels equal the last frame's bit for bit (a stuck
    camera repeating its buffer: a real sensor's noise never repeats). Off only for
    noise-free simulated depth."""
    dt_s: float = 0.002
    """Sample period of the trajectories (s): the controller's."""
    limits: JointLimits = field(default_factory=JointLimits)

    def __post_init__(self) -> None:  # noqa: PLR0912 (one check per field)
        if not isinstance(self.method, str) or self.method not in REPLAN_METHODS:
            raise InputError(
                f"ReplanConfig.method must be one of {', '.join(REPLAN_METHODS)}, got "
                f"{self.method!r}"
            )
        for name, hi in (
            ("speed_mps", 1.0),
            ("acceleration_mps2", 10.0),
            ("step_m", 0.05),
            ("max_surface_speed_mps", 1.0),
            ("max_offset_m", 0.1),
            ("spike_rms_m", 0.1),
            ("max_stale_s", 10.0),
            ("speed_window_s", 10.0),
            ("blend_s", 2.0),
            ("max_blend_s", 5.0),
            ("max_tcp_speed_mps", 1.0),
            ("max_frame_age_s", 10.0),
            ("dt_s", 0.1),
        ):
            _in(name, getattr(self, name), 0.0, hi, lo_open=True)
        _in("press_depth_m", self.press_depth_m, 0.0, 0.02, lo_open=False, hi_open=True)
        _in("self_filter_margin_m", self.self_filter_margin_m, 0.0, 0.1, lo_open=False)
        _in("noise_allowance_m", self.noise_allowance_m, 0.0, 0.05, lo_open=False)
        _in("max_clock_skew_s", self.max_clock_skew_s, 0.0, 1.0, lo_open=False)
        _in("min_inlier_fraction", self.min_inlier_fraction, 0.0, 1.0, lo_open=True)
        _integer("band_px", self.band_px, 0, 50)
        _integer("min_points", self.min_points, 5, 100_000)
        if not isinstance(self.guide_offsets_px, tuple) or len(self.guide_offsets_px) > 16:
            raise InputError(
                "ReplanConfig.guide_offsets_px must be a tuple of at most 16 offsets (px), "
                f"got {self.guide_offsets_px!r}"
            )
        for v in self.guide_offsets_px:
            if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
                raise InputError(
                    f"ReplanConfig.guide_offsets_px must hold finite numbers, got {v!r}"
                )
        if not isinstance(self.refuse_repeated_frames, bool):
            raise InputError(
                "ReplanConfig.refuse_repeated_frames must be True or False, "
                f"got {self.refuse_repeated_frames!r}"
            )
        if not isinstance(self.limits, JointLimits):
            raise InputError(
                f"ReplanConfig.limits must be a JointLimits, got {type(self.limits).__name__}"
            )
        if self.speed_mps > self.max_tcp_speed_mps:
            raise InputError(
                f"ReplanConfig.speed_mps {self.speed_mps:g} m/s is above the TCP ceiling "
                f"max_tcp_speed_mps {self.max_tcp_speed_mps:g} m/s"
            )
        if self.blend_s < self.dt_s:
            raise InputError(
                f"ReplanConfig.blend_s {self.blend_s:g} s is shorter than one sample "
                f"(dt_s {self.dt_s:g} s)"
            )
        if self.max_blend_s < self.blend_s:
            raise InputError(
                f"ReplanConfig.max_blend_s {self.max_blend_s:g} s is shorter than blend_s "
                f"{self.blend_s:g} s"
            )


@dataclass(frozen=True)
class ReplanEvent:
    """One thing the replanner did with one frame."""

    t_s: float
    """Local time (the update's ``now_s``) the frame was handled (s)."""
    kind: str
    """One of :data:`EVENT_KINDS`."""
    detail: str = ""


@dataclass(frozen=True)
class ReplanResult:
    """What :meth:`Replanner.update` decided for one frame."""

    kind: str
    """One of :data:`EVENT_KINDS`."""
    trajectory: JointTrajectory | None
    """The trajectory to follow from now on (``replanned``), else None: keep the last one."""
    stop: bool
    """True: stop the stroke and retreat (``back_lost``, ``stale``)."""
    reason: str
    latency_s: float
    """Wall time of the update (s)."""
    offset_m: float | None = None
    """Fitted depth offset of the surface at mid-stroke vs. the reference (m), if fitted."""
    coefficients: tuple[float, float, float, float] | None = None
    """The stroke curve z(s) (camera frame) this frame fitted, if it fitted."""
