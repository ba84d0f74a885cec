"""Drawn ANNY bodies as sweep subjects: built once per task (or loaded from the sweep's mesh
cache), placed in front of the robot as the demo places a ``--body``, measured in both modes."""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..bodies import BodyMesh, Placement, load_body, place_body
from ..bodies.render import BodyRenderer
from ..plan import plan_stroke
from ..still import DEFAULT_PLAN_FRAMES, PlanDepth, earlier_frame_seed, plan_depth
from .draw import BodyDraw
from .measure import Measurement, plan_theta_error_rad

F64 = NDArray[np.float64]
#: The demo session's plan settings (``SessionConfig``'s defaults).
STEP_M, BAND_PX, PRESS_DEPTH_M = 0.001, 2, 0.005

__all__ = ["BodySubject", "cached_body"]


def _cache_path(cache_dir: str, body_id: str, subdivisions: int) -> Path:
    """``<body_id>.npz`` for the mesh as built, ``<body_id>.loop<N>.npz`` refined N times."""
    tail = "" if subdivisions == 0 else f".loop{subdivisions}"
    return Path(cache_dir) / f"{body_id}{tail}.npz"


def _read_cached(path: Path, spec: str, subdivisions: int) -> BodyMesh | None:
    if not path.exists():
        return None
    try:
        with np.load(path, allow_pickle=False) as z:
            meta = json.loads(str(z["meta"]))
            if meta.get("spec") != spec or int(meta.get("subdivisions", 0)) != subdivisions:
                return None
            return BodyMesh(
                z["vertices_m"],
                z["faces"].astype(np.int64),
                meta["name"],
                meta["phenotype"],
                subdivisions,
            )
    except (OSError, ValueError, KeyError):
        return None  # unreadable or another body: rebuilt


def _write_cached(path: Path, spec: str, body: BodyMesh) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(f".{os.getpid()}.tmp.npz")
    meta = {
        "spec": spec,
        "name": body.name,
        "phenotype": body.phenotype,
        "subdivisions": body.subdivisions,
    }
    # faces as int32 (a refined ANNY body has 438,720): half the file, read back exactly
    np.savez_compressed(
        tmp,
        vertices_m=body.vertices_m,
        faces=body.faces.astype(np.int32),
        meta=np.array(json.dumps(meta)),
    )
    os.replace(tmp, path)


def cached_body(draw: BodyDraw, cache_dir: str | None, subdivisions: int | None = None) -> BodyMesh:
    """The checked mesh of ``draw`` refined by ``subdivisions`` Loop subdivisions
    (:func:`backstroke.bodies.smooth_body`): from ``cache_dir`` when it holds this body at
    that level (float64 vertices: bit-identical to a fresh build), else refined from the
    cached mesh as built (``<body_id>.npz``) or built, and cached at both levels (None:
    :data:`backstroke.bodies.SUBDIVISIONS`, every loaded body's)."""
    from ..bodies.smooth import SUBDIVISIONS, smooth_body

    if subdivisions is None:
        subdivisions = SUBDIVISIONS
    if cache_dir is None:
        return load_body(draw.spec, subdivisions=subdivisions)
    path = _cache_path(cache_dir, draw.body_id, subdivisions)
    body = _read_cached(path, draw.spec, subdivisions)
    if body is not None:
        return body
    raw_path = _cache_path(cache_dir, draw.body_id, 0)
    raw = _read_cached(raw_path, draw.spec, 0)
    if raw is None:
        raw = load_body(draw.spec, subdivisions=0)
        _write_cached(raw_path, draw.spec, raw)
    if subdivisions == 0:
        return raw
    body = smooth_body(raw, subdivisions)
    _write_cached(path, draw.spec, body)
    return body


class BodySubject:
    """A drawn body placed as the demo places a ``--body`` (stroke down the back from below C7
    on the midline, 200 mm, the D435 0.52 m along the back's normal)."""

    def __init__(self, body: BodyMesh, plan_frames: int = DEFAULT_PLAN_FRAMES) -> None:
        self.body = body
        self.plan_frames = plan_frames
        self._placement: Placement | None = None
        self._frames: dict[int, PlanDepth] = {}
        self._scene: Any = None
        self._home: tuple[float, ...] = ()

    @classmethod
    def build(cls, draw: BodyDraw, cache_dir: str | None = None) -> BodySubject:
        return cls(cached_body(draw, cache_dir))

    @property
    def placement(self) -> Placement:
        if self._placement is None:
            self._placement = place_body(self.body)
        return self._placement

    def _frame(self, seed: int) -> PlanDepth:
        """The depth a plan of ``seed`` uses: the demo's plan frames (the latest from ``seed``)."""
        if seed not in self._frames:
            pl = self.placement
            with BodyRenderer(pl.body_world(), pl.intrinsics) as r:
                shots = [
                    r.frame(pl.T_world_camera, seed if k == 0 else earlier_frame_seed(seed, k))
                    for k in range(self.plan_frames - 1, -1, -1)
                ]
            self._frames[seed] = plan_depth([f.depth for f in shots], pl.intrinsics)
        return self._frames[seed]

    def geometric(self, method: str, seed: int) -> Measurement:
        pl = self.placement
        plan = plan_stroke(
            self._frame(seed).depth,
            pl.intrinsics,
            pl.start_px,
            pl.end_px,
            method=method,
            step_m=STEP_M,
            band_px=BAND_PX,
            press_depth_m=PRESS_DEPTH_M,
        )
        T_body_world = np.linalg.inv(pl.T_world_body)
        R_wb = pl.T_world_body[:3, :3]

        def closest_normal(p_world: F64) -> tuple[F64, NDArray[np.bool_]]:
            p_body = p_world @ T_body_world[:3, :3].T + T_body_world[:3, 3]
            cp = self.body.closest(p_body)
            return cp.normal @ R_wb.T, np.ones(len(p_world), dtype=bool)

        theta = plan_theta_error_rad(plan, pl.T_world_camera, closest_normal)
        return Measurement.of_plan(theta, plan.fit_rms_m)

    def physics(
        self, method: str, speed_mps: float, seed: int, strokes: int, force_n: float | None = None
    ) -> Measurement:
        from ..sim.body_home import body_home_q_rad
        from ..sim.body_scene import body_scene_config, check_reach
        from ..sim.session import HOME_Q_RAD, SessionConfig, run_session
        from .subjects import force_session, session_measurement

        if self._scene is None:
            scene_cfg, placement = body_scene_config(self.body)
            check_reach(scene_cfg, placement)  # KinematicsError: refused before anything moves
            # the demo's home, or one on the stroke's IK branch where the body needs it
            self._home = body_home_q_rad(scene_cfg, placement, HOME_Q_RAD)
            self._scene = scene_cfg
        cfg = SessionConfig(
            method=method,
            speed_mps=speed_mps,
            strokes=strokes,
            seed=seed,
            home_q_rad=self._home,
            plan_frames=self.plan_frames,
            **force_session(self._scene, force_n),
        )
        return session_measurement(run_session(cfg))
