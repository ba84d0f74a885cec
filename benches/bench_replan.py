"""Replanning latency and the breathing loop's real-time factor on this machine.

1. A breathing session at slow speed (5 strokes, 30 Hz camera, arm in view) with replanning:
   its real-time factor against the same session with the static plan (the cost of rendering
   frames and replanning), and the latency of every ``Replanner.update`` inside the loop.
2. The long run: every frame of that session recorded (depth, timestamp, measured joints,
   the executing trajectory) and replayed through the Python API ``Replanner.update`` in a
   tight loop ``--repeat`` times (time.perf_counter around each call: depth array in, spliced
   joint path out), p50/p99/max — next to the time of one bare ``backstroke.plan_stroke`` on
   the same frames, the alternative that fits but neither filters, splices nor solves IK
   (for ``--method surface``: the full surface refit per frame the replanner avoids by
   displacing the reference surface plan).

Every latency is given as wall time and as this thread's CPU time in the same calls
(``time.thread_time``): on a loaded machine the difference is the time the OS ran something
else. ``--realtime`` runs each ``update`` and ``track`` (inside the loop and in the replay;
not the simulation) under ``SCHED_FIFO`` priority 10, as a real-time controller host runs
its planning thread, where the OS allows it (say so when not).

    python benches/bench_replan.py [--strokes 5] [--repeat 5] [--method surface|cubic|linear]
        [--realtime] [--stages]

``--stages``: after the replay, one more pass over the recorded frames with each stage of the
update timed in this thread's CPU time (p50 / p99 per stage; the rest is the Python between
them).
"""

from __future__ import annotations

import argparse
import contextlib
import gc
import os
import time
from collections.abc import Iterator

import numpy as np

import backstroke.sim  # noqa: F401  (headless GL before mujoco)
from backstroke import plan_stroke
from backstroke.errors import BackstrokeError
from backstroke.plan import METHODS
from backstroke.replan import Replanner
from backstroke.sim.replan_session import BreathingConfig, run_breathing_session
from backstroke.sim.session import SessionConfig
from backstroke.sim.timing import SPEEDS_MPS


def _pct(x: list[float]) -> str:
    a = np.asarray(x) * 1000
    return (
        f"p50 {np.percentile(a, 50):.3f} ms  p99 {np.percentile(a, 99):.3f} ms  "
        f"max {a.max():.3f} ms  (n = {a.size})"
    )


@contextlib.contextmanager
def _priority(realtime: bool) -> Iterator[None]:
    """SCHED_FIFO priority 10 inside (when ``realtime`` and the OS allows it), then back."""
    if not realtime:
        yield
        return
    before = os.sched_getscheduler(0), os.sched_getparam(0)
    os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(10))
    try:
        yield
    finally:
        os.sched_setscheduler(0, before[0], before[1])


def _realtime_allowed() -> bool:
    try:
        with _priority(True):
            return True
    except (OSError, AttributeError):
        return False


_STATE = (
    "trajectory",
    "_t0_begin",
    "_p_begin",
    "_pd",
    "_pdd",
    "_arc0",
    "_good",
    "_recent",
    "_good_now_s",
    "_last_frame_s",
    "_last_line_px",
    "_target",
    "_tracking",
)


def _state(rp: Replanner) -> dict[str, object]:
    return {k: rp.__dict__[k] for k in _STATE if k in rp.__dict__}


_STAGES = (
    ("link poses", "backstroke.replan.replanner", "Replanner", "_link_poses"),
    ("profiles + offset fit", "backstroke.replan.replanner", "Replanner", "_offset_fit"),
    ("poses + IK + re-timing", "backstroke.replan.path", "_PathMixin", "_retimed_surface"),
    ("poses + IK + re-timing", "backstroke.replan.path", "_PathMixin", "_retimed"),
    ("cubic poses", "backstroke.replan.path", "_PathMixin", "stroke_poses"),
    ("splice", "backstroke.replan.replanner", None, "splice_within_limits"),
)


def _stage_profile(rp: Replanner, recorded: list[tuple[object, float, np.ndarray, object]]) -> None:
    """Each stage of ``Replanner.update`` timed (thread CPU time) over the recorded frames."""
    import importlib

    spent: dict[str, float] = {}
    undo = []
    for label, mod_name, cls_name, attr in _STAGES:
        owner: object = importlib.import_module(mod_name)
        if cls_name is not None:
            owner = getattr(owner, cls_name)
        f = getattr(owner, attr)

        def timed(*a: object, _f: object = f, _label: str = label, **k: object) -> object:
            c0 = time.thread_time_ns()
            try:
                return _f(*a, **k)  # type: ignore[operator]
            finally:
                spent[_label] = spent.get(_label, 0.0) + (time.thread_time_ns() - c0) * 1e-9

        setattr(owner, attr, timed)
        undo.append((owner, attr, f))
    rows: list[dict[str, float]] = []
    try:
        for depth, t, q, state in recorded:
            rp.__dict__.update(state)
            spent.clear()
            c0 = time.thread_time_ns()
            rp.update(depth, t, q, t)  # type: ignore[arg-type]
            total = (time.thread_time_ns() - c0) * 1e-9
            rows.append(
                {**spent, "rest (Python glue)": total - sum(spent.values()), "total": total}
            )
    finally:
        for owner, attr, f in undo:
            setattr(owner, attr, f)
    print(f"per stage, thread CPU time over {len(rows)} frames (p50 / p99):")
    labels = dict.fromkeys([lb for lb, *_ in _STAGES] + ["rest (Python glue)", "total"])
    for lb in labels:
        x = np.array([r.get(lb, 0.0) for r in rows]) * 1000
        if x.any():
            print(f"  {lb:24s} {np.percentile(x, 50):.3f} / {np.percentile(x, 99):.3f} ms")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--strokes", type=int, default=5)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--method", choices=METHODS, default="surface")
    ap.add_argument("--realtime", action="store_true", help="each update under SCHED_FIFO")
    ap.add_argument("--stages", action="store_true", help="time each stage of the update too")
    args = ap.parse_args()
    rt = args.realtime and _realtime_allowed()
    if args.realtime and not rt:
        print("--realtime: SCHED_FIFO not allowed here; normal priority")
    print(
        f"load average {' / '.join(f'{x:.2f}' for x in os.getloadavg())}; priority: "
        f"{'SCHED_FIFO 10 around each update' if rt else 'normal'}"
    )
    sess = SessionConfig(strokes=args.strokes, speed_mps=SPEEDS_MPS["slow"], method=args.method)

    recorded: list[tuple[object, float, np.ndarray, object]] = []
    original = Replanner.update

    def recording(self, depth, t, q, now_s):  # type: ignore[no-untyped-def]
        recorded.append((depth, t, np.array(q), _state(self)))
        with _priority(rt):
            return original(self, depth, t, q, now_s)

    original_track = Replanner.track

    def tracking(self, depth, t, q, now_s):  # type: ignore[no-untyped-def]
        with _priority(rt):
            return original_track(self, depth, t, q, now_s)

    static = run_breathing_session(BreathingConfig(session=sess, replan=False))
    Replanner.update = recording  # type: ignore[method-assign]
    Replanner.track = tracking  # type: ignore[method-assign]
    try:
        replan = run_breathing_session(BreathingConfig(session=sess, replan=True))
    finally:
        Replanner.update = original  # type: ignore[method-assign]
        Replanner.track = original_track  # type: ignore[method-assign]
    sim_s = float(replan.result.log.t_s[-1])
    rtf_r = sim_s / replan.result.wall_time_s
    rtf_s = float(static.result.log.t_s[-1]) / static.result.wall_time_s
    print(
        f"method {args.method}, session, slow, {args.strokes} strokes, 30 Hz camera: "
        f"{sim_s:.1f} s simulated"
    )
    print(
        f"  real-time factor: replanning {rtf_r:.2f}×, static plan {rtf_s:.2f}× "
        f"(ratio {rtf_s / rtf_r:.1f}); camera {replan.camera_s:.1f} s wall for "
        f"{len(replan.frames)} frames "
        f"({replan.camera_s / len(replan.frames) * 1000:.1f} ms/frame)"
    )
    print(f"  update() inside the loop: {_pct(replan.replanner.latencies_s)}")
    print(f"    its CPU time:            {_pct(replan.replanner.cpu_latencies_s)}")

    rp = replan.replanner
    lat: list[float] = []
    cpu: list[float] = []
    bare: list[float] = []
    gc.collect()
    for _ in range(args.repeat):
        for depth, t, q, state in recorded:
            rp.__dict__.update(state)  # the executing stroke as it was at that frame
            with _priority(rt):
                c0 = time.thread_time()
                t0 = time.perf_counter()
                res = rp.update(depth, t, q, t)  # type: ignore[arg-type]
                lat.append(time.perf_counter() - t0)
                cpu.append(time.thread_time() - c0)
            assert res.kind in ("replanned", "too_fast", "spike", "occluded", "joint_limits"), (
                res.kind
            )
    for depth, _, _, _ in recorded[: len(recorded) // 2]:
        with _priority(rt):
            t0 = time.perf_counter()
            # Lenient on gaps and on how far an end lies past the data (the arm hides much of
            # the line, which is why the replanner exists); the surface's edge checks stay on,
            # as in the replanner, so an end on the back's edge is still refused and skipped.
            try:
                plan_stroke(
                    depth,
                    rp.intrinsics,
                    rp.start_px,
                    rp.end_px,
                    method=args.method,
                    band_px=2,  # type: ignore[arg-type]
                    T_robot_camera=rp.T_robot_camera,
                    press_depth_m=0.005,
                    min_points=10 if args.method == "surface" else 5,  # the fewest each allows
                    max_gap_m=10.0,
                    max_extrapolation_m=10.0,
                )
            except BackstrokeError:
                continue
            bare.append(time.perf_counter() - t0)
    print(f"replay through Replanner.update, {args.repeat} × {len(recorded)} frames: {_pct(lat)}")
    print(f"  its CPU time: {_pct(cpu)}")
    if args.stages:
        with _priority(rt):
            _stage_profile(rp, recorded)
    if not bare:
        print(f"  no bare plan_stroke({args.method!r}) succeeded on these frames")
        return
    print(
        f"  one bare plan_stroke({args.method!r}; no filter, no IK, no splice): {_pct(bare)}; "
        f"update / plan_stroke at p50: {np.median(lat) / np.median(bare):.2f}×"
    )
    print(f"load average {' / '.join(f'{x:.2f}' for x in os.getloadavg())} at the end")


if __name__ == "__main__":
    main()
