"""The bodies a sweep measures: the demo's mannequin and the drawn population.

A subject is built once per task and measured for every method (and speed) the task asks:
:meth:`geometric` plans on the frames the physics session of the same seed captures too (the
session's ``plan_frames``, averaged when the back kept still), :meth:`physics` runs the demo's
MuJoCo session.
"""

from __future__ import annotations

from dataclasses import replace
from typing import Any, Protocol

import mujoco
import numpy as np

from ..plan import StrokePlan, plan_stroke
from ..sim.depth_camera import D435_NOISE, DepthCamera
from ..sim.evaluate import evaluate_session
from ..sim.gap import gap_metrics
from ..sim.plan_frames import capture_plan_frames
from ..sim.scene import TISSUE_N_PER_M, Scene, SceneConfig, build_scene
from ..sim.session import HOME_Q_RAD, SessionConfig, _stroke_start_end, run_session
from ..still import DEFAULT_PLAN_FRAMES, PlanDepth
from .measure import Measurement, plan_theta_error_rad

__all__ = ["MannequinSubject", "Subject", "force_session", "session_measurement"]

#: Plan settings shared by both modes (those of the demo's session).
STEP_M = 0.001


class Subject(Protocol):
    """A body a sweep can measure."""

    def geometric(self, method: str, seed: int) -> Measurement: ...

    def physics(
        self, method: str, speed_mps: float, seed: int, strokes: int, force_n: float | None = None
    ) -> Measurement: ...


def force_session(scene: SceneConfig, force_n: float | None) -> dict[str, Any]:
    """``SessionConfig`` fields of a physics session holding ``force_n`` newtons along the
    tool's z with the demo's contact-force loop, on the demo's soft tissue (3 N/mm); None: the
    position-only stroke on the rigid skin (the paper's)."""
    if force_n is None:
        return {"force_control": None, "scene": scene}
    from ..force_loop import ForceLoopConfig
    from ..sim.force_control import ForceControlConfig

    return {
        "force_control": ForceControlConfig(loop=ForceLoopConfig(setpoint_n=force_n)),
        "scene": replace(scene, tissue_stiffness_n_per_m=TISSUE_N_PER_M),
    }


def session_measurement(result: object) -> Measurement:
    """The figures of a finished :func:`run_session` (a ``SessionResult``)."""
    m = evaluate_session(result)  # type: ignore[arg-type]
    g = gap_metrics(result)  # type: ignore[arg-type]
    plan: StrokePlan = result.plan  # type: ignore[attr-defined]
    return Measurement(
        theta_mean_deg=m.theta_error_mean_deg,
        theta_max_deg=m.theta_error_max_deg,
        force_mean_n=m.contact_force_mean_n,
        force_max_n=m.contact_force_max_n,
        gap_rms_mm=g.gap_rms_mm,
        gap_max_mm=g.gap_max_mm,
        stopped=bool(result.stopped),  # type: ignore[attr-defined]
        stop_reason=str(result.stop_reason),  # type: ignore[attr-defined]
        strokes_done=int(result.strokes_done),  # type: ignore[attr-defined]
        fit_rms_mm=plan.fit_rms_m * 1000.0,
        samples=m.samples,
    )


class MannequinSubject:
    """The demo's seated mannequin (``sim.back.BackSurface``), optionally reshaped."""

    def __init__(
        self, scene_config: SceneConfig | None = None, plan_frames: int = DEFAULT_PLAN_FRAMES
    ) -> None:
        self.scene_config = scene_config or SceneConfig()
        self.plan_frames = plan_frames
        self._frames: dict[int, tuple[Scene, PlanDepth]] = {}

    def _frame(self, seed: int) -> tuple[Scene, PlanDepth]:
        """The scene and the depth a session of ``seed`` plans on (arm at home)."""
        if seed not in self._frames:
            scene = build_scene(self.scene_config)
            data = mujoco.MjData(scene.model)
            scene.update_back(0.0)
            scene.set_joints(data, np.asarray(HOME_Q_RAD))
            with DepthCamera.of_scene(scene, noise=D435_NOISE) as camera:
                _, seen = capture_plan_frames(scene, camera, data, self.plan_frames, seed)
                self._frames[seed] = (scene, seen)
        return self._frames[seed]

    def geometric(self, method: str, seed: int) -> Measurement:
        scene, seen = self._frame(seed)
        cfg = SessionConfig(method=method, seed=seed, scene=self.scene_config)
        start_px, end_px = _stroke_start_end(scene, cfg)
        plan = plan_stroke(
            seen.depth,
            scene.intrinsics(),
            start_px,
            end_px,
            method=method,
            step_m=STEP_M,
            band_px=cfg.band_px,
            T_robot_camera=scene.T_base_camera,
            press_depth_m=cfg.press_depth_m,
        )
        v_markers = scene.config.marker_v_m

        def closest_normal(p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            sp = scene.back.closest(p)
            v = sp.uv_m[:, 1]
            keep = (v <= v_markers.max() + 1e-4) & (v >= v_markers.min() - 1e-4)
            return sp.normal, keep

        theta = plan_theta_error_rad(plan, scene.T_world_base, closest_normal)
        return Measurement.of_plan(theta, plan.fit_rms_m)

    def physics(
        self, method: str, speed_mps: float, seed: int, strokes: int, force_n: float | None = None
    ) -> Measurement:
        cfg = SessionConfig(
            method=method,
            speed_mps=speed_mps,
            strokes=strokes,
            seed=seed,
            plan_frames=self.plan_frames,
            **force_session(self.scene_config, force_n),
        )
        return session_measurement(run_session(cfg))
