"""The force-control flags shared by ``demo``, ``run`` and ``study``: one definition, one
validation (:class:`~backstroke.force_loop.ForceLoopConfig` refuses a bad set point)."""

from __future__ import annotations

import argparse
import math
from typing import Any

from ..errors import InputError
from ..force_loop import ForceLoopConfig
from . import _args

#: ``--force-n``'s default (N).
FORCE_N_DEFAULT = 2.0


def add_force_args(
    p: argparse.ArgumentParser, *, tissue: bool = False, default: str = "on", ceiling: bool = True
) -> None:
    """Adds ``--force-control`` (default ``default``), ``--force-n``,
    ``--force-setpoint-ceiling-n`` (unless not ``ceiling``: the loop's default then) and, for
    the simulation, ``--tissue-n-per-mm``."""
    g = p.add_argument_group("contact-force control along the back's normal")
    g.add_argument(
        "--force-control",
        choices=("on", "off"),
        default=default,
        help=f"hold --force-n with the F/T sensor (on) or the position-only stroke (off); "
        f"default {default}",
    )
    g.add_argument(
        "--force-n",
        type=_args.positive_float,
        default=FORCE_N_DEFAULT,
        metavar="F",
        help=f"pressing force to hold along the normal (N, default {FORCE_N_DEFAULT:g})",
    )
    ceiling_n = ForceLoopConfig.setpoint_ceiling_n
    if not ceiling:
        p.set_defaults(force_setpoint_ceiling_n=None)
    else:
        g.add_argument(
            "--force-setpoint-ceiling-n",
            type=_args.positive_float,
            default=None,
            metavar="F",
            help=f"refuse a set point above this (N, default {ceiling_n:g}, or "
            f"{_CEILING_RATIO:g} × a stop ceiling below {ForceLoopConfig.force_ceiling_n:g} N)",
        )
    if tissue:
        g.add_argument(
            "--tissue-n-per-mm",
            type=_args.non_negative_float,
            default=None,
            metavar="K",
            help="stiffness of the soft tissue under the skin (N/mm; default 3, with "
            "--breathing 0: the tissue model moves the whole skin, which a replanner would "
            "follow; 0: rigid)",
        )


#: The default set-point ceiling over the default stop ceiling (5 N of 10 N): the headroom a
#: lowered stop ceiling keeps when the set-point ceiling is not given.
_CEILING_RATIO = ForceLoopConfig.setpoint_ceiling_n / ForceLoopConfig.force_ceiling_n


def default_setpoint_ceiling_n(force_ceiling_n: float) -> float:
    """The set-point ceiling when ``--force-setpoint-ceiling-n`` is not given (N): the loop's
    5 N, or the same share of a stop ceiling lowered below 10 N (``demo --force-limit-n 4``
    gives 2 N), so that lowering the stop ceiling alone is never refused for the set-point
    ceiling's default."""
    return min(ForceLoopConfig.setpoint_ceiling_n, _CEILING_RATIO * force_ceiling_n)


def force_loop_config(
    args: argparse.Namespace, *, force_ceiling_n: float = 10.0
) -> ForceLoopConfig:
    """The loop's settings from the flags; a refused set point is an InputError (exit 2)
    naming the ceiling it is above and where that ceiling came from, and so is a set point
    changed with ``--force-control off`` (no loop reads it: the stroke ran position-only and
    nothing said the 3 N asked for was not held). With force control off the loop is not run,
    and its default settings are returned (a lowered stop ceiling is then the session's own)."""
    if getattr(args, "force_control", "on") == "off":
        changed = [
            flag
            for flag, dest, default in (
                ("--force-n", "force_n", FORCE_N_DEFAULT),
                ("--force-setpoint-ceiling-n", "force_setpoint_ceiling_n", None),
            )
            if getattr(args, dest, default) != default
        ]
        if changed:
            raise InputError(
                f"{'/'.join(changed)} applies with --force-control on only; drop it or turn "
                "force control on"
            )
        return ForceLoopConfig(setpoint_n=args.force_n)
    ceiling_n = args.force_setpoint_ceiling_n
    if ceiling_n is None:
        ceiling_n = default_setpoint_ceiling_n(force_ceiling_n)
        if args.force_n > ceiling_n:
            derived = (
                f" ({_CEILING_RATIO:g} × the {force_ceiling_n:g} N stop ceiling, "
                "--force-limit-n; --force-setpoint-ceiling-n sets it)"
                if ceiling_n < ForceLoopConfig.setpoint_ceiling_n
                else ""
            )
            raise InputError(
                f"force set point {args.force_n:g} N is above the {ceiling_n:g} N set-point "
                f"ceiling{derived}; refusing"
            )
    return ForceLoopConfig(
        setpoint_n=args.force_n,
        setpoint_ceiling_n=ceiling_n,
        force_ceiling_n=force_ceiling_n,
    )


def force_settings_lines(cfg: ForceLoopConfig, on: bool) -> list[str]:
    """What a dry run prints about the force loop."""
    if not on:
        return ["force control: off (position-only stroke)"]
    s = cfg.sensor
    return [
        f"force control: on, set point {cfg.setpoint_n:g} N along the tool z "
        f"(refused above {cfg.setpoint_ceiling_n:g} N)",
        f"  admittance: damping {cfg.damping_n_s_per_m:g} N·s/m, offset ≤ ±"
        f"{cfg.offset_limit_m * 1000:g} mm, rate ≤ {cfg.rate_limit_mps * 1000:g} mm/s, "
        f"filter {cfg.filter_cutoff_hz:g} Hz (2nd-order Butterworth)",
        f"  stops: force > {cfg.force_ceiling_n:g} N; under {cfg.contact_floor_n:g} N for "
        f"{cfg.contact_lost_s * 1000:.0f} ms after contact, or no contact "
        f"{cfg.contact_timeout_s:g} s into a stroke; frozen ({cfg.freeze_samples} identical "
        f"readings), saturated (≥ {cfg.saturation_fraction * 100:.0f} % of ±"
        f"{s.force_range_n:g} N / ±{s.torque_range_nm:g} N·m) or invalid readings",
        f"  zeroing: zeroFtSensor with the pad clear of the back before every descent; "
        f"payload {cfg.payload_mass_kg * 1000:g} g compensated",
    ]


def describe(args: Any) -> str:
    return f"force {args.force_control}" + (
        f" {args.force_n:g} N" if args.force_control == "on" else ""
    )


def forces_list(text: str) -> tuple[float, ...]:
    """``1,3`` → (1.0, 3.0): force levels of a study (N), each finite and > 0."""
    try:
        values = tuple(float(p) for p in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected forces in N as F1,F2,..., got {text!r}"
        ) from None
    if not values or not all(math.isfinite(v) and v > 0 for v in values):
        raise argparse.ArgumentTypeError(f"forces must be finite and > 0 N, got {text!r}")
    return values
