"""Outputs of ``backstroke demo --breathing``: report.json sections and PNG plots."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from .evaluate import evaluate_session
from .gap import gap_metrics, gap_samples
from .replan_session import BreathingResult

__all__ = ["breathing_section", "breathing_table", "write_breathing_plots"]

_REJECTED = ("too_fast", "jump", "spike", "joint_limits", "kinematics")


def breathing_section(b: BreathingResult) -> dict[str, Any]:
    """One mode's report object (``replan`` or ``static``); stable keys first."""
    g = gap_metrics(b.result)
    e = evaluate_session(b.result)
    out: dict[str, Any] = {
        "gap_rms_mm": g.gap_rms_mm,
        "gap_max_mm": g.gap_max_mm,
        "theta_error_mean_deg": e.theta_error_mean_deg,
        "theta_error_max_deg": e.theta_error_max_deg,
        "contact_force_mean_n": g.contact_force_mean_n,
        "contact_force_max_n": g.contact_force_max_n,
        "contact_lost_s": g.contact_lost_s,
        "longest_contact_loss_s": g.longest_contact_loss_s,
        "contact_dropout_steps": g.contact_dropout_steps,
        "gap_mean_mm": g.gap_mean_mm,
        "strokes": e.strokes,
        "stopped": b.result.stopped,
        "stop_reason": b.result.stop_reason,
        "sim_time_s": float(b.result.log.t_s[-1]),
        "wall_time_s": b.result.wall_time_s,
    }
    if b.result.plan_depth is not None:
        out["plan_frames"] = b.result.plan_depth.to_json()
    if b.config.replan:
        lat = np.asarray([f.latency_s for f in b.frames if f.kind != "missing"]) * 1000
        counts = dict(b.replanner.counts)
        out.update(
            replan_latency_p50_ms=float(np.percentile(lat, 50)) if lat.size else None,
            replan_latency_p99_ms=float(np.percentile(lat, 99)) if lat.size else None,
            replan_latency_max_ms=float(lat.max()) if lat.size else None,
            frames=len(b.frames),
            frames_rejected=int(sum(counts.get(k, 0) for k in _REJECTED)),
            events=counts,
            camera_fps=b.config.camera_fps,
            real_time_factor=float(b.result.log.t_s[-1] / b.result.wall_time_s),
        )
    return out


def breathing_table(doc: dict[str, Any]) -> str:
    rows = [
        "mode    gap RMS/max (mm)  θ mean/max (°)  force max (N)  contact lost (s)  "
        "latency p50/p99 (ms)"
    ]
    for mode in ("static", "replan"):
        if mode not in doc:
            continue
        d = doc[mode]
        if "refused" in d:
            rows.append(f"{mode:<7} refused before moving: {d['refused']}")
            continue
        if d.get("measured") is False:
            rows.append(
                f"{mode:<7} {d['motion_outcome']} before the markers: {d['motion_stop_reason']}"
            )
            continue
        lat = (
            f"{d['replan_latency_p50_ms']:.2f} / {d['replan_latency_p99_ms']:.2f}"
            if d.get("replan_latency_p50_ms") is not None
            else "-"
        )
        rows.append(
            f"{mode:<7} {d['gap_rms_mm']:6.2f} / {d['gap_max_mm']:5.2f}    "
            f"{d['theta_error_mean_deg']:5.2f} / {d['theta_error_max_deg']:5.2f}   "
            f"{d['contact_force_max_n']:8.2f}      {d['contact_lost_s']:8.3f}        {lat}"
        )
    measured = [m for m in ("static", "replan") if m in doc and "gap_rms_mm" in doc[m]]
    if len(measured) == 2 and doc["replan"]["gap_rms_mm"] > 0:
        ratio = doc["static"]["gap_rms_mm"] / doc["replan"]["gap_rms_mm"]
        rows.append(f"gap RMS static / replan: {ratio:.1f}×")
    return "\n".join(rows)


def write_breathing_plots(out: Path, results: dict[str, BreathingResult]) -> list[Path]:
    """gap.png (both modes), replan_latency.png, replan_fit.png (fit vs true surface)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    paths: list[Path] = []
    fig, ax = plt.subplots(figsize=(9, 3.5))
    for mode, b in results.items():
        t, gap, _ = gap_samples(b.result)
        ax.plot(t, gap * 1000, ".", ms=2, label=mode)
    ax.axhline(0, color="k", lw=0.5)
    ax.set(
        xlabel="sim time (s)",
        ylabel="gap error (mm)",
        title="commanded pad vs. true skin along its normal, minus the press depth",
    )
    ax.legend()
    paths.append(_save(fig, out / "gap.png"))
    replanned = results.get("replan")
    if replanned is not None and replanned.frames:
        b = replanned
        lat = np.asarray([f.latency_s for f in b.frames if f.kind != "missing"]) * 1000
        fig, ax = plt.subplots(figsize=(6, 3.5))
        ax.hist(lat, bins=50)
        for q, ls in ((50, "-"), (99, "--")):
            ax.axvline(float(np.percentile(lat, q)), color="k", ls=ls, label=f"p{q}")
        ax.set(xlabel="replanning latency (ms), depth array → spliced joint path", ylabel="frames")
        ax.legend()
        paths.append(_save(fig, out / "replan_latency.png"))
        paths.append(_fit_plot(out / "replan_fit.png", b, plt))
    return paths


def _fit_plot(path: Path, b: BreathingResult, plt: Any) -> Path:
    """The fitted stroke curve against the true skin at three stations, over time: how far
    each has moved from the reference shape along the normal (mm)."""
    r, rp = b.result, b.replanner
    scene = r.scene
    assert rp.plan is not None
    s = np.asarray(rp.plan.s_m)
    stations = [s[0] + 0.1 * (s[-1] - s[0]), s[len(s) // 2], s[0] + 0.9 * (s[-1] - s[0])]
    ref = rp.plan.coefficients
    T = scene.T_world_camera
    w_m = float(np.asarray(rp.plan.waypoints_camera)[0] @ rp._w_axis)  # noqa: SLF001

    def world(si: float, coef: tuple[float, ...]) -> np.ndarray:
        p = w_m * rp._w_axis + si * rp._s_axis + np.array([0.0, 0.0, np.polyval(coef, si)])  # noqa: SLF001
        return np.asarray(T[:3, :3] @ p + T[:3, 3])

    fr = [f for f in b.frames if f.coefficients is not None]
    fig, axes = plt.subplots(len(stations), 1, figsize=(9, 6), sharex=True)
    for ax, si in zip(axes, stations, strict=True):
        p_ref = world(si, ref)
        n_ref = scene.back.closest(p_ref[None], 0.0).normal[0]
        t = np.array([f.t_s for f in fr])
        fit = np.array([(world(si, f.coefficients) - p_ref) @ n_ref for f in fr])  # type: ignore[arg-type]
        d0 = scene.back.closest(p_ref[None], 0.0).distance_m[0]
        true = np.array([d0 - scene.back.closest(p_ref[None], f.t_s).distance_m[0] for f in fr])
        ax.plot(t, true * 1000, "-", label="true skin")
        ax.plot(t, fit * 1000, ".", ms=3, label="fitted curve")
        ax.set_ylabel(f"s = {si * 100:.0f} cm\n(mm)")
    axes[0].legend(loc="upper right")
    axes[0].set_title("displacement from the reference shape along the normal")
    axes[-1].set_xlabel("sim time (s)")
    return _save(fig, path)


def _save(fig: Any, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    import matplotlib.pyplot as plt

    plt.close(fig)
    return path
