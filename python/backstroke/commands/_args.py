"""Argument types shared by the subcommands: each turns bad text into a one-line error.

Every number on the command line goes through :func:`_number`: finite, in range, whole
numbers at most :data:`INT_MAX` (they end in int64 and usize fields), text quoted short.
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable
from typing import Any

from .._arrays import short

#: Largest whole number accepted (int64's maximum; seeds and counts are stored as int64).
INT_MAX = 2**63 - 1


def pixel(text: str) -> tuple[float, float]:
    """``U,V`` → (u, v) pixel."""
    parts = text.split(",")
    if len(parts) != 2:
        raise argparse.ArgumentTypeError(f"expected a pixel as U,V, got {short(text)}")
    try:
        u, v = (float(p) for p in parts)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected numbers in U,V, got {short(text)}") from None
    if not (math.isfinite(u) and math.isfinite(v)):
        raise argparse.ArgumentTypeError(f"pixel must be finite, got {short(text)}")
    return (u, v)


def floats(n: int, what: str):  # type: ignore[no-untyped-def]
    """``a,b,…`` → n floats."""

    def parse(text: str) -> tuple[float, ...]:
        try:
            values = tuple(float(p) for p in text.split(","))
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"expected {n} numbers for {what}, got {short(text)}"
            ) from None
        if len(values) != n or not all(math.isfinite(v) for v in values):
            raise argparse.ArgumentTypeError(
                f"expected {n} finite numbers for {what}, got {short(text)}"
            )
        return values

    return parse


def _number(text: str, cast: type, ok: Callable[[float], bool], kind: str, wanted: str) -> Any:
    """``cast(text)``, refused with one line unless finite and ``ok``."""
    try:
        value = cast(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected {kind}, got {short(text)}") from None
    if cast is int and abs(value) > INT_MAX:
        raise argparse.ArgumentTypeError(
            f"expected {wanted} (at most 2**63 - 1), got {short(text)}"
        )
    if not (math.isfinite(value) and ok(value)):
        raise argparse.ArgumentTypeError(f"expected {wanted}, got {short(text)}")
    return value


def positive_float(text: str) -> float:
    return float(_number(text, float, lambda v: v > 0, "a number", "a positive number"))


def non_negative_float(text: str) -> float:
    return float(_number(text, float, lambda v: v >= 0, "a number", "a number >= 0"))


def non_negative_int(text: str) -> int:
    return int(_number(text, int, lambda v: v >= 0, "a whole number", "a whole number >= 0"))


def positive_int(text: str) -> int:
    return int(_number(text, int, lambda v: v >= 1, "a whole number", "a whole number >= 1"))


def float_in(lo: float, hi: float, unit: str, *, open_low: bool = False) -> Callable[[str], float]:
    """A number in [lo, hi] (or (lo, hi] with ``open_low``) in ``unit``, the flag's own unit,
    as the message quotes it."""

    def parse(text: str) -> float:
        wanted = f"a number in {'(' if open_low else '['}{lo:g}, {hi:g}] {unit}"
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected {wanted}, got {short(text)}") from None
        low_ok = value > lo if open_low else value >= lo
        if not (math.isfinite(value) and low_ok and value <= hi):
            raise argparse.ArgumentTypeError(f"expected {wanted}, got {value:.6g} {unit}")
        return value

    return parse


def seed(text: str) -> int:
    """A random seed: a whole number in [0, 2**63 - 1] (stored as SQLite's int64)."""
    return non_negative_int(text)


def port(text: str) -> int:
    """A TCP port: 1..65535, or 0 for any free port."""
    return int(_number(text, int, lambda v: 0 <= v <= 65535, "a port number", "a port in 0..65535"))


def int_in(lo: int, hi: int) -> Callable[[str], int]:
    """A whole number in [lo, hi]."""

    def parse(text: str) -> int:
        return int(
            _number(
                text,
                int,
                lambda v: lo <= v <= hi,
                "a whole number",
                f"a whole number in [{lo}, {hi}]",
            )
        )

    return parse


#: Loop levels of a body mesh on the command line, and their most: the values of
#: ``backstroke.bodies.smooth`` (``SUBDIVISIONS``, ``MAX_SUBDIVISIONS``), kept here so the
#: CLI starts without importing the body code (tests/test_bodies_smooth.py checks they agree).
BODY_SUBDIVISIONS = 2
MAX_BODY_SUBDIVISIONS = 3


def add_subdivisions(g: Any, flag: str, help_text: str) -> None:
    """The option ``flag`` taking a body mesh's Loop subdivisions, 0 to the most (default
    :data:`BODY_SUBDIVISIONS`); ``g`` a parser or argument group."""
    g.add_argument(
        flag,
        type=int,
        choices=range(0, MAX_BODY_SUBDIVISIONS + 1),
        default=BODY_SUBDIVISIONS,
        metavar="N",
        help=help_text,
    )
