"""Planning on several frames of a still person, and refusing to average a moving one.

A robot that plans a contact stroke watches the person for a fraction of a second first:
averaged over N frames of a still back (:func:`backstroke.temporal.temporal_filter`), a
simulated D435's noise drops by √N, and the surface plan's normals with it (README, "The back
as a surface": 8 frames halve one frame's θ_error). Averaging a back that moves between the
frames would plan on a back that was never there, so :func:`plan_depth` first measures the
motion: per pixel, the mean depth of the later half of the frames minus that of the earlier
half gives its displacement from the first frame to the last (samples farther than 3 cm·(z/0.55
m)² from the pixel's median left out — a hand in one frame, a flying pixel — a cut five times
the temporal filter's, which would hide a motion of centimetres); the image is cut into blocks
of ``block_px``² pixels, each block's median displacement is its motion, and the block's own
noise (the spread of its pixels' displacements, a standard error from their MAD) says whether
that motion is real. The frames are still when no block moved significantly (5 standard errors)
by more than ``max_motion_m``; otherwise the plan uses the latest frame alone and says so.
Self-calibrating: no noise model is assumed, only that the noise is independent from frame to
frame (a real D435's is partly fixed per pixel: averaging removes less there, and the motion
test still holds).

Defaults: 8 frames (0.27 s at 30 Hz), 2 mm of motion over them, so that the mean lies within
1 mm of the latest frame's back: quiet breathing (the simulation's 4 mm peak to peak at 15
breaths a minute) moves the simulated mannequin's back up to 1.15 mm over 8 frames at
mid-inhale (averaged), a postural sway (±1 cm at 0.2 Hz) 4.4 mm (the latest frame alone).
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .camera import Intrinsics, as_depth_array
from .errors import InputError
from .temporal import (
    DEFAULT_REJECT_AT_1M_M,
    depth_stack_m,
    frame_list,
    pixel_median,
    reject_outliers,
    robust_mean,
)

__all__ = [
    "DEFAULT_MAX_MOTION_M",
    "DEFAULT_PLAN_FRAMES",
    "PlanDepth",
    "earlier_frame_seed",
    "frame_motion_m",
    "plan_depth",
]

#: Frames averaged for a plan by default (0.27 s at 30 Hz).
DEFAULT_PLAN_FRAMES = 8
#: Largest motion of the back over the frames (m) that still counts as still.
DEFAULT_MAX_MOTION_M = 0.002
#: Side of the blocks the motion is measured over (pixels).
DEFAULT_BLOCK_PX = 32
#: A block's median displacement is motion when it exceeds this many standard errors.
_SIGNIFICANT = 5.0
#: Samples farther than this from their pixel's median at 1 m (m; × (z / 1 m)²: 3 cm at
#: 0.55 m) are left out of the motion measure.
_MOTION_REJECT_AT_1M_M = 0.1
#: A block needs this share of its pixels with samples in both halves of the frames.
_BLOCK_FILL = 0.5


@dataclass(frozen=True)
class PlanDepth:
    """The depth a plan uses and how it came about."""

    depth: NDArray[Any]
    """(H, W) the frame to plan on: float32 metres (0 = hole) when averaged, else the latest
    frame as given (uint16 raw units or float metres)."""
    frames_taken: int
    """Frames captured for the plan."""
    frames_used: int
    """Frames the plan's depth averages: ``frames_taken`` when still, 1 when not."""
    motion_m: float
    """Largest significant block displacement over the frames (m); 0 when none, or one frame."""
    max_motion_m: float
    """The threshold it was held against (m)."""

    def __post_init__(self) -> None:
        if not isinstance(self.depth, np.ndarray) or self.depth.ndim != 2:
            raise InputError("PlanDepth.depth must be an (H, W) array")
        if self.frames_taken < 1 or self.frames_used not in (1, self.frames_taken):
            raise InputError(
                f"PlanDepth uses 1 or all of its frames_taken ({self.frames_taken}), "
                f"got frames_used {self.frames_used}"
            )
        if not (math.isfinite(self.motion_m) and self.motion_m >= 0 and self.max_motion_m > 0):
            raise InputError("PlanDepth.motion_m must be >= 0 and max_motion_m > 0")

    @property
    def moved(self) -> bool:
        """The person moved between the frames (the plan fell back to the latest frame)."""
        return self.frames_taken > 1 and self.frames_used == 1

    @property
    def note(self) -> str:
        """One line for people: what the plan's depth is."""
        if self.frames_taken == 1:
            return "planned on 1 frame"
        if self.moved:
            return (
                f"the back moved {self.motion_m * 1000:.1f} mm over {self.frames_taken} frames "
                f"(more than {self.max_motion_m * 1000:g} mm): planned on the latest frame alone"
            )
        return f"planned on {self.frames_used} frames averaged (the back still)"

    def to_json(self) -> dict[str, Any]:
        """The report's ``plan_frames`` block (mm where people read it)."""
        return {
            "frames_taken": self.frames_taken,
            "frames_used": self.frames_used,
            "moved": self.moved,
            "motion_mm": round(self.motion_m * 1000.0, 3),
            "max_motion_mm": self.max_motion_m * 1000.0,
            "note": self.note,
        }


def earlier_frame_seed(seed: int, k: int) -> int:
    """The noise seed of the simulated frame ``k`` frames before the latest (``k`` ≥ 1) when
    the latest is drawn from ``seed``: apart from the seeds the sessions draw otherwise."""
    return 1_000_000_000 + 1000 * seed + k


def _positive(name: str, value: object) -> float:
    if (
        isinstance(value, bool)
        or not isinstance(value, int | float)
        or not math.isfinite(value)
        or value <= 0
    ):
        raise InputError(f"{name} must be a positive finite number, got {value!r}")
    return float(value)


def frame_motion_m(
    stack_m: NDArray[np.float32],
    block_px: int = DEFAULT_BLOCK_PX,
    med: NDArray[np.float32] | None = None,
) -> tuple[float, float]:
    """``(largest block displacement, its standard error)`` of an (N, H, W) stack of depths
    (m, NaN holes), oldest first: the largest |median displacement| (m, first frame to last)
    over the blocks where it is significant, and 0 where none is (see the module doc);
    the standard error (m) is that block's, or the largest one when none moved. A block
    counts where half its pixels have samples in both halves of the frames. ``med``: the
    stack's :func:`~backstroke.temporal.pixel_median`, computed when not given."""
    n, h, w = stack_m.shape
    if n < 2:
        return 0.0, 0.0
    # per pixel: the mean depth of the later half of the frames minus that of the earlier half,
    # scaled to the whole window (a steady motion of v a frame gives v·(n − 1)); samples far
    # from the pixel's median (a hand in one frame, a flying pixel) are left out, at a cut five
    # times the temporal filter's so that a motion of centimetres stays visible
    half = n // 2
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        if med is None:
            med = pixel_median(stack_m)
        kept = np.abs(stack_m - med) <= np.float32(_MOTION_REJECT_AT_1M_M) * med * med
        z = np.where(kept, stack_m, np.float32(np.nan))
        early = np.nanmean(z[:half], axis=0)
        late = np.nanmean(z[n - half :], axis=0)
    disp = (late - early) * np.float32((n - 1) / (n - half))
    bh, bw = h // block_px, w // block_px
    if bh == 0 or bw == 0:
        return 0.0, 0.0
    blocks = (
        disp[: bh * block_px, : bw * block_px]
        .reshape(bh, block_px, bw, block_px)
        .transpose(0, 2, 1, 3)
        .reshape(bh * bw, block_px * block_px)
    )
    count = np.sum(np.isfinite(blocks), axis=1)
    full = count >= _BLOCK_FILL * block_px * block_px
    if not full.any():
        return 0.0, 0.0
    b = blocks[full]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        med = np.nanmedian(b, axis=1)
        mad = np.nanmedian(np.abs(b - med[:, None]), axis=1)
    # standard error of a median of Gaussian values: 1.2533 σ/√n, σ = 1.4826 MAD
    se = 1.2533 * 1.4826 * mad / np.sqrt(count[full])
    significant = np.abs(med) > _SIGNIFICANT * se
    if not significant.any():
        return 0.0, float(se.max())
    i = int(np.argmax(np.where(significant, np.abs(med), -1.0)))
    return float(abs(med[i])), float(se[i])


def plan_depth(
    frames: Sequence[NDArray[Any]] | NDArray[Any],
    intrinsics: Intrinsics,
    *,
    max_motion_m: float = DEFAULT_MAX_MOTION_M,
    block_px: int = DEFAULT_BLOCK_PX,
    reject_at_1m_m: float = DEFAULT_REJECT_AT_1M_M,
) -> PlanDepth:
    """The depth to plan on from ``frames`` of one view, oldest first (each (H, W): uint16 raw
    units or float metres; 0 and NaN are holes): their robust per-pixel mean
    (:func:`~backstroke.temporal.temporal_filter`) when the back kept still over them, else
    the latest frame as given (see the module doc). One frame is returned as it is.

    Raises :class:`InputError` for no frames, frames of another shape than the intrinsics'
    or parameters out of range.
    """
    items = frame_list(frames)
    max_motion_m = _positive("max_motion_m", max_motion_m)
    if isinstance(block_px, bool) or not isinstance(block_px, int) or not 2 <= block_px <= 256:
        raise InputError(f"block_px must be an integer in [2, 256], got {block_px!r}")
    _positive("reject_at_1m_m", reject_at_1m_m)
    if len(items) == 1:
        return PlanDepth(as_depth_array(items[0], intrinsics), 1, 1, 0.0, max_motion_m)
    stack = depth_stack_m(items, intrinsics)
    med = pixel_median(stack)
    # the motion before the outliers go: a large motion would be rejected as outliers
    motion, _ = frame_motion_m(stack, block_px, med)
    reject_outliers(stack, reject_at_1m_m, med)
    if motion > max_motion_m:
        latest = as_depth_array(items[-1], intrinsics)
        return PlanDepth(latest, len(items), 1, motion, max_motion_m)
    return PlanDepth(robust_mean(stack, 0.5), len(items), len(items), motion, max_motion_m)
