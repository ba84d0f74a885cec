"""Numbers from the caller as C-contiguous float64 arrays or floats, or a one-line
``InputError``: the one place a caller's numbers are converted.

Real numbers only. Complex values are refused (numpy would silently keep the real part), so
are strings (numpy would parse ``"1.5"``), booleans (``True`` is not 1 m or 1 rad), ``None``
and other objects.
"""

from __future__ import annotations

import math
import numbers
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .errors import InputError

__all__ = ["float64_array", "real_number", "short"]

_REAL_KINDS = "iuf"  # signed, unsigned integers and floats


def _why_not_real(kind: str) -> str:
    return {
        "c": "complex numbers are not accepted",
        "b": "booleans are not numbers here",
        "U": "text is not a number",
        "S": "text is not a number",
    }.get(kind, "not numbers")


def float64_array(value: object, refusal: str) -> NDArray[np.float64]:
    """``value`` as a C-contiguous float64 array (itself when it already is one, and at least
    1-D); ``InputError(refusal)`` when it is not real numbers."""
    if isinstance(value, np.ndarray) and value.dtype == np.float64:
        return np.ascontiguousarray(value)
    try:
        raw = np.asarray(value)
    except (TypeError, ValueError, OverflowError):
        raise InputError(refusal) from None
    if raw.dtype.kind == "O":
        flat = raw.ravel()
        bad = next((x for x in flat if not _is_real(x)), None)
        if bad is not None:
            raise InputError(f"{refusal}; got {type(bad).__name__} {short(bad)}") from None
    elif raw.dtype.kind not in _REAL_KINDS:
        raise InputError(f"{refusal} ({_why_not_real(raw.dtype.kind)}, got dtype {raw.dtype})")
    try:
        return np.ascontiguousarray(raw, dtype=np.float64)
    except (TypeError, ValueError, OverflowError):
        raise InputError(refusal) from None


def _is_real(x: object) -> bool:
    return isinstance(x, numbers.Real | np.integer | np.floating) and not isinstance(
        x, bool | np.bool_
    )


def real_number(name: str, value: object) -> float:
    """``value`` as a float if it is a real number (int, float, numpy scalar; NaN and inf
    pass, for the caller's range check to name); else ``InputError`` naming ``name``."""
    if not _is_real(value):
        raise InputError(f"{name} must be a number, got {type(value).__name__} {short(value)}")
    try:
        return float(value)  # type: ignore[arg-type]
    except OverflowError:  # an int beyond float's range
        return math.inf if value > 0 else -math.inf  # type: ignore[operator]


def short(value: Any, limit: int = 40) -> str:
    """``repr(value)`` cut to ``limit`` characters, numbers in scientific notation when huge:
    a message never prints 300 digits."""
    if isinstance(value, int | np.integer) and not isinstance(value, bool):
        n = int(value)
        if abs(n) >= 10**15:
            digits = int(n.bit_length() * math.log10(2)) + 1
            return f"{'-' if n < 0 else ''}an integer of about {digits} digits"
    if isinstance(value, float | np.floating):
        v = float(value)
        if math.isfinite(v) and abs(v) >= 1e15:
            return f"{v:.6g}"
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 1] + "…"
