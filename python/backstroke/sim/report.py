"""The demo's outputs: report.json (stable keys), PNG plots, a video, the summary table."""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from .._outfile import write_text
from .evaluate import StrokeMetrics, stroke_samples
from .session import SEGMENTS, SessionResult

__all__ = ["PAPER_REFERENCE", "summary_table", "write_plots", "write_report", "write_video"]

#: The paper's figures (θ_error, degrees): the robot and the two human performers.
PAPER_REFERENCE = {
    "robot": {"theta_error_mean_deg": 5.97, "theta_error_max_deg": 8.26},
    "human_1": {"theta_error_mean_deg": 4.78, "theta_error_max_deg": 7.30},
    "human_2": {"theta_error_mean_deg": 5.52, "theta_error_max_deg": 8.13},
}


#: Line style per method in the plots (the colour is the first letter).
_STYLE = {"surface": "g-", "cubic": "r-", "linear": "b--"}


def report_json(
    results: dict[str, SessionResult],
    metrics: dict[str, StrokeMetrics],
    seed: int,
    speed_mps: float,
) -> dict[str, Any]:
    """The report's document: one object per method plus run-wide keys."""
    first = next(iter(results.values()))
    doc: dict[str, Any] = {
        "speed_mps": speed_mps,
        "seed": seed,
        "intrinsics": first.frame.intrinsics.to_dict(),
        "paper_reference": PAPER_REFERENCE,
    }
    for name, r in results.items():
        m = metrics[name]
        doc[name] = {
            **m.to_json(),
            "strokes_planned": r.strokes_planned,
            "stopped": r.stopped,
            "stop_reason": r.stop_reason,
            "min_clearance_m": r.min_clearance_m,
            "fit_rms_m": r.plan.fit_rms_m,
            "coefficients": list(r.plan.coefficients),
            "sim_time_s": float(r.log.t_s[-1]) if len(r.log.t_s) else 0.0,
            "wall_time_s": r.wall_time_s,
            "kinematics": r.kinematics_backend,
        }
        if r.plan_depth is not None:
            doc[name]["plan_frames"] = r.plan_depth.to_json()
    return doc


def write_report(path: Path, doc: dict[str, Any]) -> None:
    """``doc`` as JSON to ``path``, whole or not at all."""
    write_text(path, json.dumps(doc, indent=2) + "\n", "report")


def summary_table(metrics: dict[str, StrokeMetrics], speed_mps: float) -> str:
    """The methods side by side, with the paper's figures."""
    names = list(metrics)
    rows: list[tuple[str, Callable[[StrokeMetrics], str]]] = [
        ("θ_error mean (deg)", lambda m: f"{m.theta_error_mean_deg:.2f}"),
        ("θ_error max (deg)", lambda m: f"{m.theta_error_max_deg:.2f}"),
        ("θ at markers (deg)", lambda m: " ".join(f"{x:.1f}" for x in m.markers_theta_error_deg)),
        ("contact force mean (N)", lambda m: f"{m.contact_force_mean_n:.2f}"),
        ("contact force max (N)", lambda m: f"{m.contact_force_max_n:.2f}"),
        ("TCP speed (cm/s)", lambda m: f"{m.tcp_speed_mean_mps * 100:.2f}"),
        (
            "tracking RMS/max (mm)",
            lambda m: f"{m.tracking_error_rms_mm:.2f}/{m.tracking_error_max_mm:.2f}",
        ),
        ("strokes", lambda m: str(m.strokes)),
    ]
    w0 = max(len(r[0]) for r in rows) + 2
    cols = [max(24, len(n) + 2) for n in names]
    lines = [
        f"speed {speed_mps * 100:.1f} cm/s".ljust(w0)
        + "".join(n.rjust(c) for n, c in zip(names, cols, strict=True))
    ]
    for label, f in rows:
        lines.append(
            label.ljust(w0)
            + "".join(f(metrics[n]).rjust(c) for n, c in zip(names, cols, strict=True))
        )
    robot, h1, h2 = (PAPER_REFERENCE[k] for k in ("robot", "human_1", "human_2"))
    mean, mx = "theta_error_mean_deg", "theta_error_max_deg"
    lines.append(
        f"paper: robot {robot[mean]}° mean / {robot[mx]}° max; "
        f"humans {h1[mean]} and {h2[mean]}° mean, {h1[mx]} and {h2[mx]}° max"
    )
    return "\n".join(lines)


def write_plots(out: Path, results: dict[str, SessionResult]) -> list[Path]:
    """The PNG plots; returns their paths."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    paths: list[Path] = []
    first = next(iter(results.values()))
    plan0 = first.plan
    k = first.frame.intrinsics

    fig, ax = plt.subplots(figsize=(8.5, 5))
    d = first.frame.depth_m.astype(float)
    im = ax.imshow(np.where(d > 0, d, np.nan), cmap="viridis")
    fig.colorbar(im, ax=ax, label="depth (m)")
    (u0, v0), (u1, v1) = plan0.start_px, plan0.end_px
    ax.plot([u0, u1], [v0, v1], "r-", lw=1.5, label="stroke segment")
    T = np.linalg.inv(first.scene.T_world_camera)
    mk = first.scene.markers_world_m @ T[:3, :3].T + T[:3, 3]
    ax.plot(
        k.fx * mk[:, 0] / mk[:, 2] + k.ppx,
        k.fy * mk[:, 1] / mk[:, 2] + k.ppy,
        "wo",
        ms=4,
        mfc="none",
        label="markers",
    )
    ax.set_title("Simulated D435 depth (848×480) with the stroke segment")
    ax.legend(loc="lower right")
    paths.append(_save(fig, out / "depth.png"))

    fig, ax = plt.subplots(figsize=(7, 4.5))
    sz = np.asarray(plan0.profile_sz_m)
    ax.plot(sz[:, 0] * 100, sz[:, 1] * 100, ".", ms=2, color="0.6", label="depth samples")
    s_grid = np.linspace(sz[:, 0].min(), sz[:, 0].max(), 200)
    for name, r in results.items():
        if name == "cubic":
            ax.plot(s_grid * 100, r.plan.fitted_z(s_grid) * 100, "r-", label="fitted cubic")
        else:
            w = np.asarray(r.plan.waypoints_camera)
            label = "surface path" if name == "surface" else f"{name} chord"
            ax.plot(np.asarray(r.plan.s_m) * 100, w[:, 2] * 100, _STYLE[name], label=label)
    true = _true_profile(first)
    ax.plot(true[:, 0] * 100, true[:, 1] * 100, "k-", lw=1, label="true surface")
    ax.invert_yaxis()
    ax.set_xlabel("s along the stroke (cm)")
    ax.set_ylabel("depth z (cm)")
    ax.set_title("Depth profile along the segment")
    ax.legend()
    paths.append(_save(fig, out / "profile.png"))

    fig, ax = plt.subplots(figsize=(7, 4.5))
    for name, r in results.items():
        s = stroke_samples(r)
        for kk in sorted(set(int(x) for x in s.stroke)):
            sel = s.stroke == kk
            ax.plot(
                s.v_m[sel] * 100,
                np.degrees(s.theta_rad[sel]),
                lw=0.8,
                color=_STYLE.get(name, "b")[0],
                alpha=0.7,
                label=name if kk == 0 else None,
            )
    for v in first.scene.config.marker_v_m:
        ax.axvline(v * 100, color="0.8", lw=0.8)
    ax.axhline(5.97, color="k", ls=":", lw=1, label="paper robot mean 5.97°")
    ax.invert_xaxis()
    ax.set_xlabel("height on the back v (cm; markers as grey lines, stroke goes right)")
    ax.set_ylabel("θ_error (deg)")
    ax.set_title("θ_error along the stroke")
    ax.legend()
    paths.append(_save(fig, out / "theta_error.png"))

    fig, ax = plt.subplots(figsize=(8, 4))
    for name, r in results.items():
        ax.plot(r.log.t_s, r.log.force_n, lw=0.7, label=name)
    ax.axhline(first.config.force_limit_n, color="k", ls="--", lw=1, label="ceiling")
    ax.set_xlabel("sim time (s)")
    ax.set_ylabel("pad–back normal force (N)")
    ax.set_title("Contact force")
    ax.legend()
    paths.append(_save(fig, out / "force.png"))

    fig, axes = plt.subplots(len(results), 1, figsize=(8, 3.2 * len(results)), squeeze=False)
    for ax, (name, r) in zip(axes[:, 0], results.items(), strict=True):
        for j in range(6):
            ax.plot(r.log.t_s, np.degrees(r.log.q_rad[:, j]), lw=0.8, label=f"q{j + 1}")
        ax.set_title(f"Joint trajectories ({name})")
        ax.set_ylabel("deg")
        ax.legend(ncol=6, fontsize=7)
    axes[-1, 0].set_xlabel("sim time (s)")
    paths.append(_save(fig, out / "joints.png"))
    return paths


def _true_profile(r: SessionResult) -> np.ndarray:
    """(s, z) of the true surface along the camera rays through the plan's waypoints."""
    back = r.scene.back
    T = r.scene.T_world_camera
    w = np.asarray(r.plan.waypoints_camera)
    ray = w / np.linalg.norm(w, axis=1, keepdims=True)
    ray_w = ray @ T[:3, :3].T
    t = np.linalg.norm(w, axis=1)
    for _ in range(6):  # Newton on the signed distance along each ray
        sp = back.closest((ray * t[:, None]) @ T[:3, :3].T + T[:3, 3])
        t = t - sp.distance_m / np.sum(ray_w * sp.normal, axis=1)
    return np.stack([np.asarray(r.plan.s_m), t * ray[:, 2]], axis=1)


def _save(fig: Any, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    import matplotlib.pyplot as plt

    plt.close(fig)
    return path


class VideoRecorder:
    """Renders the overview camera every 1/fps s of sim time (an ``on_step`` callback)."""

    def __init__(self, fps: int = 15, width: int = 480, height: int = 272) -> None:
        self.fps, self.width, self.height = fps, width, height
        self.frames: list[np.ndarray] = []
        self._renderer: Any = None
        self._next_t = 0.0

    def __call__(self, scene: Any, data: Any) -> None:
        import mujoco

        if data.time + 1e-9 < self._next_t:
            return
        if self._renderer is None:
            self._renderer = mujoco.Renderer(scene.model, self.height, self.width)
        self._renderer.update_scene(data, camera="overview")
        # shadows and reflections quadruple the cost under software (llvmpipe) rendering
        self._renderer.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = False
        self._renderer.scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = False
        self.frames.append(self._renderer.render().copy())
        self._next_t += 1.0 / self.fps

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None


def write_video(path: Path, frames: list[np.ndarray], fps: int) -> Path:
    """MP4 through imageio's ffmpeg plugin when installed, else an animated GIF."""
    import imageio.v2 as imageio

    try:
        import imageio_ffmpeg  # noqa: F401

        imageio.mimwrite(path.with_suffix(".mp4"), list[Any](frames), fps=fps, macro_block_size=8)
        return path.with_suffix(".mp4")
    except ImportError:
        gif = path.with_suffix(".gif")
        imageio.mimwrite(gif, list[Any](frames[::2]), duration=2.0 / fps, loop=0)
        return gif


__all__ += ["SEGMENTS", "VideoRecorder", "report_json"]
