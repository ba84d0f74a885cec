"""A sweep's rows summarised: per mode × method × speed, the distribution of θ_error over the
bodies (median, 95th percentile, worst of each body's mean and max), the demo's mannequin
beside it, and how far the geometric mode is from full physics on the same bodies."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from .run import MANNEQUIN_ID

__all__ = ["Agreement", "GroupStats", "agreement", "group_stats", "summary_markdown"]


@dataclass(frozen=True)
class GroupStats:
    """θ_error over the bodies of one (mode, method, speed); degrees."""

    mode: str
    method: str
    speed: str
    bodies: int
    """Bodies measured (status ok)."""
    refused: int
    errors: int
    theta_mean_median: float
    theta_mean_p95: float
    theta_mean_worst: float
    theta_max_median: float
    theta_max_p95: float
    theta_max_worst: float
    force_mean_median_n: float
    """Median over the bodies of the session's mean contact force (N; NaN in geometric mode)."""
    force_max_median_n: float
    stopped: int
    mannequin_theta_mean: float
    mannequin_theta_max: float


@dataclass(frozen=True)
class Agreement:
    """Physics minus geometric θ_error on the same bodies (degrees)."""

    method: str
    speed: str
    pairs: int
    mean_diff_median: float
    """Median over bodies of (physics θ mean − geometric θ mean)."""
    mean_absdiff_median: float
    mean_absdiff_max: float
    max_diff_median: float
    """Median over bodies of (physics θ max − geometric θ max)."""
    max_absdiff_max: float
    correlation: float
    """Pearson r of the per-body θ means (NaN with fewer than 3 pairs)."""


def _stat(values: list[float], q: float) -> float:
    return float(np.percentile(values, q)) if values else math.nan


def _order(rows: list[dict[str, Any]]) -> list[tuple[str, str, str]]:
    seen: dict[tuple[str, str, str], None] = {}
    for r in rows:
        seen[(str(r["mode"]), str(r["method"]), str(r["speed"]))] = None
    return list(seen)


def group_stats(rows: list[dict[str, Any]]) -> list[GroupStats]:
    """One :class:`GroupStats` per (mode, method, speed) present in ``rows``."""
    out = []
    for mode, method, speed in _order(rows):
        sel = [r for r in rows if (r["mode"], r["method"], r["speed"]) == (mode, method, speed)]
        bodies = [r for r in sel if r["body_id"] != MANNEQUIN_ID]
        ok = [r for r in bodies if r["status"] == "ok"]
        means = [float(r["theta_mean_deg"]) for r in ok]
        maxes = [float(r["theta_max_deg"]) for r in ok]
        forces = [float(r["force_max_n"]) for r in ok if not math.isnan(float(r["force_max_n"]))]
        f_means = [float(r["force_mean_n"]) for r in ok if not math.isnan(float(r["force_mean_n"]))]
        man = [r for r in sel if r["body_id"] == MANNEQUIN_ID and r["status"] == "ok"]
        out.append(
            GroupStats(
                mode=mode,
                method=method,
                speed=speed,
                bodies=len(ok),
                refused=sum(r["status"] == "refused" for r in bodies),
                errors=sum(r["status"] == "error" for r in bodies),
                theta_mean_median=_stat(means, 50),
                theta_mean_p95=_stat(means, 95),
                theta_mean_worst=max(means, default=math.nan),
                theta_max_median=_stat(maxes, 50),
                theta_max_p95=_stat(maxes, 95),
                theta_max_worst=max(maxes, default=math.nan),
                force_mean_median_n=_stat(f_means, 50),
                force_max_median_n=_stat(forces, 50),
                stopped=sum(bool(r["stopped"]) for r in ok),
                mannequin_theta_mean=float(man[0]["theta_mean_deg"]) if man else math.nan,
                mannequin_theta_max=float(man[0]["theta_max_deg"]) if man else math.nan,
            )
        )
    return out


def agreement(rows: list[dict[str, Any]]) -> list[Agreement]:
    """Geometric vs physics on the bodies (mannequin included) measured both ways."""
    geo = {
        (r["body_id"], r["method"]): r
        for r in rows
        if r["mode"] == "geometric" and r["status"] == "ok"
    }
    out = []
    for mode, method, speed in _order(rows):
        if mode != "physics":
            continue
        pairs = [
            (geo[(r["body_id"], method)], r)
            for r in rows
            if (r["mode"], r["method"], r["speed"]) == (mode, method, speed)
            and r["status"] == "ok"
            and (r["body_id"], method) in geo
        ]
        if not pairs:
            continue
        g_mean = np.array([float(g["theta_mean_deg"]) for g, _ in pairs])
        p_mean = np.array([float(p["theta_mean_deg"]) for _, p in pairs])
        g_max = np.array([float(g["theta_max_deg"]) for g, _ in pairs])
        p_max = np.array([float(p["theta_max_deg"]) for _, p in pairs])
        d_mean, d_max = p_mean - g_mean, p_max - g_max
        r = (
            float(np.corrcoef(g_mean, p_mean)[0, 1])
            if len(pairs) >= 3 and g_mean.std() > 0 and p_mean.std() > 0
            else math.nan
        )
        out.append(
            Agreement(
                method=method,
                speed=speed,
                pairs=len(pairs),
                mean_diff_median=float(np.median(d_mean)),
                mean_absdiff_median=float(np.median(np.abs(d_mean))),
                mean_absdiff_max=float(np.abs(d_mean).max()),
                max_diff_median=float(np.median(d_max)),
                max_absdiff_max=float(np.abs(d_max).max()),
                correlation=r,
            )
        )
    return out


def _f(x: float, digits: int = 2) -> str:
    return "—" if math.isnan(x) else f"{x:.{digits}f}"


def summary_markdown(rows: list[dict[str, Any]]) -> str:
    """The population table and the agreement table, as Markdown."""
    lines = [
        "| mode | method | speed | bodies (refused) | θ mean: median / p95 / worst (°) "
        "| θ max: median / p95 / worst (°) | mannequin θ mean / max (°) "
        "| force mean / max: medians (N) |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for g in group_stats(rows):
        refused = f" ({g.refused})" if g.refused else ""
        err = f", {g.errors} errors" if g.errors else ""
        lines.append(
            f"| {g.mode} | {g.method} | {g.speed or '—'} | {g.bodies}{refused}{err} "
            f"| {_f(g.theta_mean_median)} / {_f(g.theta_mean_p95)} / {_f(g.theta_mean_worst)} "
            f"| {_f(g.theta_max_median)} / {_f(g.theta_max_p95)} / {_f(g.theta_max_worst)} "
            f"| {_f(g.mannequin_theta_mean)} / {_f(g.mannequin_theta_max)} "
            f"| {_f(g.force_mean_median_n)} / {_f(g.force_max_median_n)} |"
        )
    agree = agreement(rows)
    if agree:
        lines += [
            "",
            "Geometric vs full physics on the same bodies (physics − geometric, °):",
            "",
            "| method | speed | bodies | θ mean: median diff / median abs / worst abs "
            "| θ max: median diff / worst abs | r (θ mean) |",
            "|---|---|---|---|---|---|",
        ]
        for a in agree:
            lines.append(
                f"| {a.method} | {a.speed} | {a.pairs} | {_f(a.mean_diff_median)} / "
                f"{_f(a.mean_absdiff_median)} / {_f(a.mean_absdiff_max)} | "
                f"{_f(a.max_diff_median)} / {_f(a.max_absdiff_max)} | {_f(a.correlation)} |"
            )
    return "\n".join(lines) + "\n"


def summary_json(rows: list[dict[str, Any]]) -> dict[str, Any]:
    def clean(d: dict[str, Any]) -> dict[str, Any]:
        return {k: (None if isinstance(v, float) and math.isnan(v) else v) for k, v in d.items()}

    return {
        "groups": [clean(asdict(g)) for g in group_stats(rows)],
        "agreement": [clean(asdict(a)) for a in agreement(rows)],
    }
