"""Averaging depth frames of a still scene before planning (a temporal filter).

A depth camera's stereo noise is drawn afresh every frame; on a person sitting still, the
per-pixel mean of N frames has 1/√N of one frame's noise, and the surface planner's penalty
follows the lower noise (``rust/core/src/surface``: it scales with the residuals' variance), so
the planned normals follow the back's shoulder-blade edges and spine groove more closely
(measured: README, "The back as a surface"). librealsense's own temporal filter is an
exponential moving average of the same kind.

The mean is robust per pixel: samples farther from the pixel's median than ``reject_at_1m_m``
scaled with the squared depth (stereo noise grows with z²) are left out (a flying pixel, a
hand passing through), holes (0 or NaN) never count, and a pixel
valid in fewer than ``min_valid_fraction`` of the frames is a hole. What moves between frames
(breathing, a shifting person) is averaged too: use frames a fraction of a second apart.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .camera import Intrinsics, as_depth_array, check_intrinsics
from .errors import InputError

__all__ = [
    "DEFAULT_REJECT_AT_1M_M",
    "depth_stack_m",
    "frame_list",
    "pixel_median",
    "reject_outliers",
    "robust_mean",
    "temporal_filter",
]

#: Samples farther than this from their pixel's median at 1 m depth (m; × (z / 1 m)²
#: elsewhere) are left out of its mean: about five times a D435's stereo noise at 848×480
#: at any depth (6 mm at 0.55 m), far below a flying pixel's or a hand's step. Lower
#: resolutions (smaller fx) have proportionally more noise: scale it with 848 px / width.
DEFAULT_REJECT_AT_1M_M = 0.02


def temporal_filter(
    frames: Sequence[NDArray[Any]] | NDArray[Any],
    intrinsics: Intrinsics,
    *,
    min_valid_fraction: float = 0.5,
    reject_at_1m_m: float = DEFAULT_REJECT_AT_1M_M,
) -> NDArray[np.float32]:
    """The per-pixel robust mean of ``frames`` (each (H, W): uint16 raw units ×
    ``intrinsics.depth_scale``, or float metres; 0 and NaN are holes) as one (H, W) float32
    frame in metres (0 = hole), for :func:`backstroke.plan_stroke` (see the module doc).

    Raises :class:`InputError` for no frames, frames of another shape than the intrinsics',
    or parameters out of range.
    """
    items = frame_list(frames)
    if isinstance(min_valid_fraction, bool) or not (
        isinstance(min_valid_fraction, int | float) and 0.0 < min_valid_fraction <= 1.0
    ):
        raise InputError(f"min_valid_fraction must lie in (0, 1], got {min_valid_fraction!r}")
    if isinstance(reject_at_1m_m, bool) or not (
        isinstance(reject_at_1m_m, int | float)
        and math.isfinite(reject_at_1m_m)
        and reject_at_1m_m > 0
    ):
        raise InputError(
            f"reject_at_1m_m must be a positive number of metres, got {reject_at_1m_m!r}"
        )
    stack = depth_stack_m(items, intrinsics)
    reject_outliers(stack, reject_at_1m_m)
    return robust_mean(stack, min_valid_fraction)


def frame_list(frames: Sequence[NDArray[Any]] | NDArray[Any]) -> list[Any]:
    """``frames`` ((N, H, W) or a sequence of (H, W)) as a non-empty list; InputError else."""
    if isinstance(frames, np.ndarray) and frames.ndim == 3:
        items: list[Any] = list(frames)
    elif isinstance(frames, np.ndarray):
        raise InputError(f"frames must be (N, H, W) or a list of (H, W), got {frames.shape}")
    else:
        items = list(frames)
    if not items:
        raise InputError("averaging depth frames needs at least one frame")
    return items


def depth_stack_m(items: Sequence[NDArray[Any]], intrinsics: Intrinsics) -> NDArray[np.float32]:
    """(N, H, W) float32 depths (m) of the frames, holes (0, negative, NaN) as NaN; raises
    :class:`InputError` naming the frame that is malformed."""
    check_intrinsics(intrinsics)
    stack = np.empty((len(items), intrinsics.height, intrinsics.width), dtype=np.float32)
    for i, f in enumerate(items):
        try:
            arr = as_depth_array(f, intrinsics)
        except InputError as e:
            raise InputError(f"frame {i}: {e}") from None
        if arr.dtype == np.uint16:
            stack[i] = arr.astype(np.float32) * np.float32(intrinsics.depth_scale)
        else:
            if np.isinf(arr).any():
                raise InputError(f"frame {i} holds an infinite depth")
            stack[i] = arr
    stack[~(stack > 0)] = np.nan  # holes: 0, negative, NaN
    return stack


def robust_mean(stack: NDArray[np.float32], min_valid_fraction: float) -> NDArray[np.float32]:
    """(H, W) float32 mean (m, 0 = hole) over the finite samples of the (N, H, W) ``stack``
    (outliers already NaN), a hole where fewer than ``min_valid_fraction`` of them are."""
    need = max(1, math.ceil(min_valid_fraction * len(stack) - 1e-9))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # all-NaN pixels are holes
        count = np.sum(np.isfinite(stack), axis=0)
        mean = np.nanmean(stack, axis=0)
    out = np.where(count >= need, mean, np.float32(0.0))
    return np.asarray(np.nan_to_num(out, nan=0.0), dtype=np.float32)


def pixel_median(stack: NDArray[np.float32]) -> NDArray[np.float32]:
    """(H, W) per-pixel median of the finite samples of an (N, H, W) stack (NaN where none):
    ``np.nanmedian(stack, axis=0)``'s values, by one sort (several times faster)."""
    n = len(stack)
    ordered = np.sort(stack, axis=0)  # NaN last
    count = np.sum(np.isfinite(stack), axis=0)
    lo = np.clip((count - 1) // 2, 0, n - 1)[None]
    hi = np.clip(count // 2, 0, n - 1)[None]
    a = np.take_along_axis(ordered, lo, axis=0)[0]
    b = np.take_along_axis(ordered, hi, axis=0)[0]
    med = np.where(lo[0] == hi[0], a, (a + b) / np.float32(2.0))
    return np.asarray(np.where(count > 0, med, np.float32(np.nan)), dtype=np.float32)


def reject_outliers(
    stack: NDArray[np.float32], reject_at_1m_m: float, med: NDArray[np.float32] | None = None
) -> None:
    """Sets to NaN, in place, every sample of the (N, H, W) ``stack`` (m) farther from its
    pixel's median (``med``, computed when not given) than ``reject_at_1m_m·(z / 1 m)²``."""
    if med is None:
        med = pixel_median(stack)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # NaN medians: holes
        cut = np.float32(reject_at_1m_m) * med * med
        stack[np.abs(stack - med) > cut] = np.nan
