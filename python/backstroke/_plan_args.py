"""The checks of ``plan_stroke``'s arguments: each returns the value the core takes or raises
an :class:`~backstroke.errors.InputError` naming the argument (the core checks the ranges)."""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence, Set
from typing import Any

import numpy as np

from ._arrays import _is_real, real_number, short
from .errors import InputError
from .scene import SelfFilter


def pixel(name: str, value: object) -> tuple[float, float]:
    """A pixel (u, v): an ordered pair of real numbers (a tuple, list or array of 2) — not a
    set or a dict, whose order is not (u, v), nor booleans or text; out-of-range values pass
    as ±inf for the core to refuse as outside the image."""
    bad = InputError(f"{name} must be a pixel (u, v) of two numbers, got {short(value)}")
    if isinstance(value, str | bytes | Mapping | Set) or not isinstance(
        value, Sequence | np.ndarray
    ):
        raise bad
    try:
        a, b = value
    except (TypeError, ValueError):
        raise bad from None
    if not (_is_real(a) and _is_real(b)):
        raise bad
    return (real_number(name, a), real_number(name, b))


def via_pixels(via: object) -> tuple[tuple[float, float], ...]:
    """The via pixels: an ordered sequence (list, tuple, (N, 2) array, or an iterator) of
    pixels; a set, a dict or text is refused (no order, or not pixels)."""
    if isinstance(via, str | bytes | Mapping | Set) or not isinstance(via, Iterable):
        raise InputError(f"via must be a sequence of pixels (u, v), got {short(via)}")
    return tuple(pixel(f"via[{i}]", p) for i, p in enumerate(via))


def number(name: str, value: object) -> float:
    """A float argument, or an InputError naming it (the core checks the range)."""
    if isinstance(value, float):
        return value
    if isinstance(value, bool) or not isinstance(value, int | float | np.integer | np.floating):
        raise InputError(f"{name} must be a number, got {value!r}")
    try:
        return float(value)
    except OverflowError:
        raise InputError(f"{name} = {value!r} is out of range") from None


def count(name: str, value: object, low: int, high: int) -> int:
    """An integer argument in [low, high], or an InputError naming it."""
    if isinstance(value, bool) or not isinstance(value, int | np.integer):
        raise InputError(f"{name} must be an integer, got {value!r}")
    if not low <= value <= high:
        raise InputError(f"{name} = {value!r} is out of range [{low}, {high}]")
    return int(value)


def flag(name: str, value: object) -> bool:
    """A bool argument, or an InputError naming it."""
    if not isinstance(value, bool | np.bool_):
        raise InputError(f"{name} must be True or False, got {value!r}")
    return bool(value)


def filter_args(f: object) -> Any:
    if not isinstance(f, SelfFilter):
        raise InputError(f"self_filter must be a backstroke.SelfFilter, got {type(f).__name__}")
    return f.as_core()
