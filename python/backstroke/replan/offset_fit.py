"""The replanner's per-line geometry and its robust offset fit: the pixels of a profile line
(for the raw valid-pixel count) and the Tukey line ``dz = a + b·s`` fitted to the residuals
against the reference cubics (metres, camera frame)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from .. import _core
from ..camera import Intrinsics

F64 = NDArray[np.float64]


@dataclass(frozen=True)
class _Line:
    start_px: tuple[float, float]
    end_px: tuple[float, float]
    reference: tuple[float, float, float, float]
    """Reference cubic z(s) of the line (camera frame)."""
    pixels: tuple[NDArray[np.int64], NDArray[np.int64]]
    """Rows and columns of the line's pixels (for the raw valid count)."""


def _line_pixels(
    start: tuple[float, float], end: tuple[float, float], k: Intrinsics
) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    n = int(max(abs(end[0] - start[0]), abs(end[1] - start[1]))) + 1
    t = np.linspace(0.0, 1.0, n)
    u = np.clip(np.round(start[0] + t * (end[0] - start[0])), 0, k.width - 1).astype(np.int64)
    v = np.clip(np.round(start[1] + t * (end[1] - start[1])), 0, k.height - 1).astype(np.int64)
    return v, u


TUKEY_ITERATIONS = 4
"""Reweighting rounds of the offset fit."""
TUKEY_MIN_SCALE_M = 5e-4
"""Floor of the offset fit's residual scale (m)."""


def _tukey_fit(
    s: F64, r: F64, iterations: int = TUKEY_ITERATIONS
) -> tuple[float, float, NDArray[np.bool_], F64]:
    """Robust line r ≈ a + b·s (metres): Tukey biweight (c = 4.685) on the scale of the
    least-squares residuals' MAD (floor 0.5 mm), in the core. → (a, b, inliers, residuals)."""
    return _core.fit_robust_line(
        np.ascontiguousarray(s, dtype=np.float64),
        np.ascontiguousarray(r, dtype=np.float64),
        iterations,
        TUKEY_MIN_SCALE_M,
    )
