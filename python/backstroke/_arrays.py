"""Numbers from the caller as C-contiguous float64 arrays, or a one-line ``InputError``."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from .errors import InputError


def float64_array(value: object, refusal: str) -> NDArray[np.float64]:
    """``value`` as a C-contiguous float64 array (itself when it already is one, and at least
    1-D); ``InputError(refusal)`` when it is not numbers."""
    try:
        return np.ascontiguousarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise InputError(refusal) from None
