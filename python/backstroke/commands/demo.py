"""``backstroke demo``: the paper's experiment in MuJoCo — capture, plan, stroke, measure."""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path
from typing import Any

from .._outfile import StagedOutputs
from ..errors import BackstrokeError, InputError, KinematicsError, SafetyError
from ..still import DEFAULT_PLAN_FRAMES
from . import _args
from ._force_args import add_force_args, force_loop_config
from .demo_body import add_body_args, body_doc, body_home, body_scene

#: The demo's method groups: ``both`` (the default) puts the surface beside the paper's cubic;
#: ``all`` adds the linear baseline (a third session: about half as long again).
_DEMO_METHODS = {"both": ("surface", "cubic"), "all": ("surface", "cubic", "linear")}


def add_parser(sub: Any) -> None:
    p: argparse.ArgumentParser = sub.add_parser(
        "demo",
        help="simulate the stroke on a mannequin in MuJoCo and measure it",
        description=(
            "Build the simulated setup (UR3e, soft pad, seated mannequin, D435), capture depth "
            "frames (--plan-frames), plan the stroke, execute a session of strokes at 500 Hz and "
            "measure θ_error as in the paper. Writes report.json and plots to --out."
        ),
    )
    p.add_argument(
        "--speed",
        choices=("slow", "medium"),
        default="slow",
        help="TCP speed: slow 2.8 cm/s or medium 8.5 cm/s (default slow)",
    )
    p.add_argument(
        "--method",
        choices=("surface", "cubic", "linear", "both", "all"),
        default="both",
        help="surface (the back as a surface), the paper's cubic, the linear baseline; both: "
        "surface and cubic side by side (default); all: the three",
    )
    p.add_argument(
        "--strokes",
        type=_args.int_in(0, 1000),
        default=5,
        help="strokes per method (default 5, as the paper measured); 0: fill --duration",
    )
    p.add_argument(
        "--duration",
        type=_args.float_in(0.0, 3600.0, "s", open_low=True),
        default=20.0,
        metavar="S",
        help="stroking time to fill when --strokes 0 (s, default 20)",
    )
    p.add_argument("--seed", type=_args.non_negative_int, default=0, help="noise seed (default 0)")
    p.add_argument(
        "--plan-frames",
        type=_args.int_in(1, 120),
        default=DEFAULT_PLAN_FRAMES,
        metavar="N",
        help=f"plan on the mean of N depth frames of the still person (default "
        f"{DEFAULT_PLAN_FRAMES}, 0.27 s at 30 Hz); if the back moved more than 2 mm over them, "
        "the latest frame alone (report.json: plan_frames); 1: one frame",
    )
    p.add_argument(
        "--out",
        default="backstroke-demo",
        metavar="DIR",
        help="output directory (default ./backstroke-demo)",
    )
    p.add_argument("--viewer", action="store_true", help="open MuJoCo's viewer (needs a display)")
    p.add_argument("--video", action="store_true", help="also write an MP4 (or GIF) of the run")
    p.add_argument(
        "--calibration-error-mm",
        type=_args.float_in(0.0, 100.0, "mm"),
        default=0.0,
        metavar="X",
        help="perturb the camera→robot transform by X mm",
    )
    p.add_argument(
        "--calibration-error-deg",
        type=_args.float_in(0.0, 20.0, "deg"),
        default=0.0,
        metavar="Y",
        help="perturb the camera→robot transform by Y degrees",
    )
    p.add_argument(
        "--force-limit-n",
        type=_args.positive_float,
        default=10.0,
        metavar="F",
        help="contact force ceiling that stops the motion (N, default 10)",
    )
    p.add_argument(
        "--start", type=_args.pixel, metavar="U,V", help="stroke start pixel (default: top marker)"
    )
    p.add_argument(
        "--end", type=_args.pixel, metavar="U,V", help="stroke end pixel (default: lowest marker)"
    )
    add_force_args(p, tissue=True)
    g = p.add_argument_group("breathing (issue 5): the back moves; static plan vs. replanning")
    g.add_argument(
        "--breathing",
        action="store_true",
        help="the back breathes; compares the static plan with replanning, one method "
        "(default surface; --method cubic or linear)",
    )
    mode = g.add_mutually_exclusive_group()
    mode.add_argument(
        "--replan", dest="breath_mode", action="store_const", const="replan", help="replanning only"
    )
    mode.add_argument(
        "--no-replan",
        dest="breath_mode",
        action="store_const",
        const="static",
        help="the static plan only",
    )
    mode.add_argument(
        "--compare",
        dest="breath_mode",
        action="store_const",
        const="compare",
        help="both, same seed (default)",
    )
    g.add_argument(
        "--breath-amplitude-mm",
        type=_args.float_in(0.0, 30.0, "mm"),
        default=4.0,
        metavar="A",
        help="peak-to-peak over the rib cage (mm, default 4)",
    )
    g.add_argument(
        "--breath-rate-bpm",
        type=_args.positive_float,
        default=15.0,
        metavar="R",
        help="breaths per minute (default 15)",
    )
    g.add_argument(
        "--breath-irregular",
        action="store_true",
        help="vary rate and depth from breath to breath (seeded)",
    )
    g.add_argument(
        "--camera-fps",
        type=float,
        choices=(30.0, 60.0, 90.0),
        default=30.0,
        metavar="F",
        help="depth frame rate, 30, 60 or 90 (default 30)",
    )
    add_body_args(p)
    from . import _viz_args

    _viz_args.add(p)
    p.set_defaults(run=run, breath_mode=None)


def _force_session(args: argparse.Namespace, scene_cfg: Any = None) -> dict[str, Any]:
    """SessionConfig fields for the force flags (validated before anything runs), on the
    body's scene when ``--body`` gave one."""
    from dataclasses import replace

    from ..sim.force_control import ForceControlConfig
    from ..sim.scene import TISSUE_N_PER_M, SceneConfig

    # with force control off the loop's ceilings are not checked (--force-limit-n is then the
    # session's own contact-force stop alone); force flags it would not read are refused
    loop = force_loop_config(args, force_ceiling_n=args.force_limit_n)
    tissue = args.tissue_n_per_mm
    if tissue is None:
        tissue = 0.0 if args.breathing else TISSUE_N_PER_M / 1000.0
    scene = replace(scene_cfg or SceneConfig(), tissue_stiffness_n_per_m=tissue * 1000.0)
    fc = ForceControlConfig(loop=loop) if args.force_control == "on" else None
    return {"force_control": fc, "scene": scene}


def _measured(method: str, result: Any, measure: Any) -> Any:
    """``measure(result)``; when the session stopped before the pad had anything to measure
    (e.g. a calibration error far enough that the pad never met the back: the force loop's
    no-contact stop), the one-line refusal says why it stopped, not only that nothing was
    measured."""
    try:
        return measure(result)
    except InputError as e:
        if not result.stopped:
            raise
        raise InputError(f"{method}: {result.stop_reason}; nothing to measure ({e})") from None


def _force_report(
    section: dict[str, Any], result: Any, args: argparse.Namespace, label: str = ""
) -> None:
    """Adds the force error against --force-n to a method's report.json section; when the
    loop's offset sat at its bound (the set point out of its reach) says so on stderr."""
    from ..sim.force_metrics import force_metrics, offset_bound_note

    m = force_metrics(result, args.force_n)
    f = m.to_json()
    section["force_control"] = args.force_control
    section["force_setpoint_n"] = args.force_n
    for k in ("force_error_rms_n", "force_error_max_n", "force_error_mean_n", "contact_lost_s"):
        section.setdefault(k, f[k])
    section["force_dropout_steps"] = f["dropout_steps"]
    if f["offset_at_bound_s"] is None:
        return
    section["force_offset_at_bound_s"] = f["offset_at_bound_s"]
    note = offset_bound_note(result, m)
    if note:
        print(f"{label or 'stroke'}: {note}", file=sys.stderr)


def _viewer_available() -> bool:
    import os

    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


class _PassiveViewer:
    """MuJoCo's interactive viewer following the simulation (an ``on_step`` hook)."""

    def __init__(self) -> None:
        self._viewer: Any = None

    def __call__(self, scene: Any, data: Any) -> None:
        if self._viewer is None:
            import mujoco.viewer

            self._viewer = mujoco.viewer.launch_passive(scene.model, data)
        if int(round(data.time / scene.config.timestep_s)) % 10 == 0:
            self._viewer.sync()

    def close(self) -> None:
        if self._viewer is not None:
            self._viewer.close()


def run(args: argparse.Namespace) -> int:
    # --rerun-save is written beside its target and renamed on success (a refused demo leaves
    # an existing recording as it was)
    with StagedOutputs() as staged:
        return _run(args, staged)


def _run(args: argparse.Namespace, staged: StagedOutputs) -> int:
    if args.motion is not None:
        args.breathing = True  # a person's motion comes on top of breathing
    if not args.breathing:
        breath_flags = [
            f
            for f, on in (
                ("--replan/--no-replan/--compare", args.breath_mode is not None),
                ("--breath-irregular", args.breath_irregular),
                ("--camera-fps", args.camera_fps != 30.0),
                ("--breath-amplitude-mm", args.breath_amplitude_mm != 4.0),
                ("--breath-rate-bpm", args.breath_rate_bpm != 15.0),
            )
            if on
        ]
        if breath_flags:
            raise InputError(f"{', '.join(breath_flags)} only apply with --breathing")
    else:
        return _run_breathing(args, staged)
    if (args.start is None) != (args.end is None):
        raise InputError("give both --start and --end, or neither (default: the markers)")
    if args.viewer and not _viewer_available():
        raise InputError(
            "--viewer needs a display (DISPLAY is not set); run without --viewer, "
            "or use --video to record the run"
        )
    from . import _viz_args

    viz = _viz_args.open_view(args, "demo", staged)
    from .. import sim  # noqa: F401  (picks a headless OpenGL backend before MuJoCo loads)
    from ..sim.evaluate import evaluate_session
    from ..sim.report import (
        VideoRecorder,
        report_json,
        summary_table,
        write_plots,
        write_report,
        write_video,
    )
    from ..sim.session import SessionConfig, run_session
    from ..sim.timing import SPEEDS_MPS

    scene_cfg, placement, _ = body_scene(args)
    home = body_home(scene_cfg, placement)
    out = Path(args.out)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise InputError(f"cannot create --out {str(out)!r}: {e.strerror or e}") from None
    methods = _DEMO_METHODS.get(args.method, (args.method,))
    speed = SPEEDS_MPS[args.speed]
    from tqdm import tqdm

    results, metrics = {}, {}
    t0 = time.perf_counter()
    for method in methods:
        cfg = SessionConfig(
            method=method,
            speed_mps=speed,
            strokes=args.strokes or None,
            duration_s=args.duration,
            seed=args.seed,
            force_limit_n=args.force_limit_n,
            calibration_error_m=args.calibration_error_mm / 1000.0,
            calibration_error_rad=math.radians(args.calibration_error_deg),
            start_px=args.start,
            end_px=args.end,
            home_q_rad=home,
            plan_frames=args.plan_frames,
            **_force_session(args, scene_cfg),
        )
        bar = tqdm(
            total=1,
            desc=f"{method:>6} @ {speed * 100:.1f} cm/s",
            unit="step",
            file=sys.stderr,
            leave=True,
            mininterval=0.5,
        )

        def progress(done: int, total: int, bar: Any = bar) -> None:
            bar.total = total
            bar.n = done
            bar.refresh()

        hooks: list[Any] = []
        recorder = VideoRecorder() if args.video else None
        if recorder is not None:
            hooks.append(recorder)
        viewer = _PassiveViewer() if args.viewer else None
        if viewer is not None:
            hooks.append(viewer)
        if viz is not None:
            hooks.append(viz.step_hook(method))

        def on_step(scene: Any, data: Any, hooks: list[Any] = hooks) -> None:
            for h in hooks:
                h(scene, data)

        try:
            r = run_session(cfg, progress=progress, on_step=on_step if hooks else None)
        finally:
            bar.close()
            if viewer is not None:
                viewer.close()
        results[method] = r
        metrics[method] = _measured(method, r, evaluate_session)
        if viz is not None:
            viz.log_session(method, r)
        if r.plan_depth is not None and r.plan_depth.moved:
            print(f"{method}: {r.plan_depth.note}", file=sys.stderr)
        if r.stopped:
            print(f"{method}: {r.stop_reason}", file=sys.stderr)
        if recorder is not None:
            video = write_video(out / f"demo_{method}", recorder.frames, recorder.fps)
            recorder.close()
            print(f"wrote {video}", file=sys.stderr)
    doc = report_json(results, metrics, args.seed, speed)
    for method, r in results.items():
        _measured(method, r, lambda r, d=doc[method], m=method: _force_report(d, r, args, m))
    doc.update(body_doc(placement, scene_cfg, None))
    if viz is not None:
        viz.close()
    doc["wall_time_s"] = time.perf_counter() - t0
    write_report(out / "report.json", doc)
    plots = write_plots(out, results)
    print(summary_table(metrics, speed))
    for method in results:
        d = doc[method]
        print(
            f"{method}: force control {args.force_control}, error vs {args.force_n:g} N "
            f"RMS {d['force_error_rms_n']:.2f} N, max {d['force_error_max_n']:.2f} N, "
            f"contact lost {d['contact_lost_s']:.2f} s"
        )
    print(
        f"wrote {out / 'report.json'} and {len(plots)} plots to {out}/ "
        f"in {doc['wall_time_s']:.1f} s",
        file=sys.stderr,
    )
    return 0


class _PlanViewer:
    """The passive viewer at wall-clock pace, drawing the current plan (commanded TCP path)."""

    def __init__(self) -> None:
        self._viewer: Any = None
        self._path: Any = None
        self._wall0 = 0.0

    def frame(self, result: Any, replanner: Any) -> None:
        if result.trajectory is not None:
            import numpy as np

            q = result.trajectory.q_rad[::50]
            T = replanner.robot.fk(q)
            self._path = np.asarray(T[:, :3, 3])

    def __call__(self, scene: Any, data: Any) -> None:
        import mujoco
        import numpy as np

        if self._viewer is None:
            import mujoco.viewer

            self._viewer = mujoco.viewer.launch_passive(scene.model, data)
            self._wall0 = time.perf_counter() - data.time
        if int(round(data.time / scene.config.timestep_s)) % 10:
            return
        lag = data.time - (time.perf_counter() - self._wall0)
        if lag > 0:
            time.sleep(lag)
        if self._path is not None:
            scn = self._viewer.user_scn
            pts = self._path @ scene.T_world_base[:3, :3].T + scene.T_world_base[:3, 3]
            scn.ngeom = 0
            for p in pts[: scn.maxgeom]:
                mujoco.mjv_initGeom(
                    scn.geoms[scn.ngeom],
                    mujoco.mjtGeom.mjGEOM_SPHERE,
                    np.array([0.003, 0, 0]),
                    p,
                    np.eye(3).ravel(),
                    np.array([0.1, 0.9, 0.2, 1.0], dtype=np.float32),
                )
                scn.ngeom += 1
        self._viewer.sync()

    def close(self) -> None:
        if self._viewer is not None:
            self._viewer.close()


def _run_breathing(args: argparse.Namespace, staged: StagedOutputs) -> int:
    if args.viewer and not _viewer_available():
        raise InputError("--viewer needs a display (DISPLAY is not set); run without --viewer")
    if args.video:
        raise InputError("--video is not supported with --breathing; use --viewer")
    from . import _viz_args

    viz = _viz_args.open_view(args, "demo", staged)
    from .. import sim  # noqa: F401  (picks a headless OpenGL backend before MuJoCo loads)
    from ..sim.breathing import Breathing
    from ..sim.breathing_report import breathing_section, breathing_table, write_breathing_plots
    from ..sim.motion_report import motion_outcome
    from ..sim.replan_session import BreathingConfig
    from ..sim.report import write_report
    from ..sim.session import SessionConfig
    from ..sim.timing import SPEEDS_MPS

    scene_cfg, placement, motion = body_scene(args)
    out = Path(args.out)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise InputError(f"cannot create --out {str(out)!r}: {e.strerror or e}") from None
    if args.method in _DEMO_METHODS:  # one method per breathing run: the default, surface
        method = "surface"
    else:
        method = args.method
    mode = args.breath_mode or "compare"
    modes = {"compare": ("static", "replan"), "static": ("static",), "replan": ("replan",)}[mode]
    speed = SPEEDS_MPS[args.speed]
    breathing = Breathing(
        amplitude_m=args.breath_amplitude_mm / 1000.0,
        rate_bpm=args.breath_rate_bpm,
        irregular=args.breath_irregular,
        seed=args.seed,
    )
    session = SessionConfig(
        method=method,
        speed_mps=speed,
        strokes=args.strokes or None,
        duration_s=args.duration,
        seed=args.seed,
        force_limit_n=args.force_limit_n,
        calibration_error_m=args.calibration_error_mm / 1000.0,
        calibration_error_rad=math.radians(args.calibration_error_deg),
        start_px=args.start,
        end_px=args.end,
        home_q_rad=body_home(scene_cfg, placement),
        plan_frames=args.plan_frames,
        **_force_session(args, scene_cfg),
    )
    from tqdm import tqdm

    t0 = time.perf_counter()
    results = {}
    doc: dict[str, Any] = {
        "speed_mps": speed,
        "seed": args.seed,
        "method": method,
        "breathing": {
            "amplitude_mm": args.breath_amplitude_mm,
            "rate_bpm": args.breath_rate_bpm,
            "irregular": args.breath_irregular,
        },
        "camera_fps": args.camera_fps,
    }
    doc.update(body_doc(placement, scene_cfg, motion))
    refusals: list[BackstrokeError] = []
    for m in modes:
        bar = tqdm(
            total=1,
            desc=f"{m:>6} @ {speed * 100:.1f} cm/s",
            unit="step",
            file=sys.stderr,
            leave=True,
            mininterval=0.5,
        )

        def progress(done: int, total: int, bar: Any = bar) -> None:
            bar.total, bar.n = total, done
            bar.refresh()

        viewer = _PlanViewer() if args.viewer else None
        on_step, on_frame = _breathing_hooks(viewer, viz, m)
        try:
            b = _motion_session(
                m,
                motion,
                doc,
                refusals,
                BreathingConfig(
                    session=session,
                    breathing=breathing,
                    replan=m == "replan",
                    camera_fps=args.camera_fps,
                    motion=motion,
                ),
                progress=progress,
                on_step=on_step,
                on_frame=on_frame,
                on_capture=viz.capture_hook() if viz is not None else None,
            )
        finally:
            bar.close()
            if viewer is not None:
                viewer.close()
        if b is None:  # refused before moving (a person's motion): recorded, the next mode runs
            continue
        if b.result.plan_depth is not None and b.result.plan_depth.moved:
            print(f"{m}: {b.result.plan_depth.note}", file=sys.stderr)
        if b.result.stopped:
            print(f"{m}: {b.result.stop_reason}", file=sys.stderr)
        try:
            doc[m] = breathing_section(b)
        except InputError:
            if motion is None or not b.result.stopped:
                raise
            # a person's motion stopped it before the pad reached the markers: the outcome,
            # with nothing along the stroke to measure
            doc[m] = {"measured": False}
            doc[m].update(motion_outcome(b))
            continue
        results[m] = b
        _force_report(doc[m], b.result, args, m)
        if motion is not None:
            doc[m].update(motion_outcome(b))
        if viz is not None:
            viz.log_session(m, b.result, replanner=b.replanner)
    if viz is not None:
        viz.close()
    if len(refusals) == len(modes):
        raise refusals[-1]
    doc["wall_time_s"] = time.perf_counter() - t0
    write_report(out / "report.json", doc)
    plots = write_breathing_plots(out, results)
    print(breathing_table(doc))
    print(
        f"wrote {out / 'report.json'} and {len(plots)} plots to {out}/ "
        f"in {doc['wall_time_s']:.1f} s",
        file=sys.stderr,
    )
    return 0


def _motion_session(
    mode: str,
    motion: Any,
    doc: dict[str, Any],
    refusals: list[BackstrokeError],
    config: Any,
    **kw: Any,
) -> Any:
    """One mode's breathing session; with a person's motion a refusal before anything moves
    (the clearance or reach check) is that mode's outcome (``refused_before_moving`` and the
    reason in report.json), not the end of the run: the other mode still runs."""
    from ..sim.replan_session import run_breathing_session

    if motion is None:
        return run_breathing_session(config, **kw)
    try:
        return run_breathing_session(config, **kw)
    except (SafetyError, KinematicsError) as e:
        refusals.append(e)
        doc[mode] = {"motion_outcome": "refused_before_moving", "refused": str(e)}
        print(f"{mode}: refused before moving: {e}", file=sys.stderr)
        return None


def _breathing_hooks(viewer: Any, viz: Any, label: str) -> tuple[Any, Any]:
    """``on_step``/``on_frame`` for the MuJoCo viewer and the rerun view, either or both."""
    steps = [h for h in (viewer, viz.step_hook(label) if viz is not None else None) if h]
    frames = [
        h for h in (viewer.frame if viewer else None, viz.frame_hook(label) if viz else None) if h
    ]

    def on_step(scene: Any, data: Any) -> None:
        for h in steps:
            h(scene, data)

    def on_frame(res: Any, replanner: Any) -> None:
        for h in frames:
            h(res, replanner)

    return (on_step if steps else None), (on_frame if frames else None)
