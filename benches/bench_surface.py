"""The surface planner's cost through Python, beside what a user would pick instead, on the
same frame in one process; prints the ratios.

1. A 35 cm stroke with the default ±4 cm band (about 270 rows at 0.55 m):
   ``backstroke.plan_stroke`` (default ``method="surface"``: fit, waypoints every 1 mm, normals,
   poses) vs Open3D's ``estimate_normals`` (hybrid, 2 cm radius, 400 neighbours) on the band's
   point cloud alone (no fit, no poses) vs a NumPy local quadratic at every waypoint (2 cm,
   scipy KD-tree).
2. The Python glue of ``plan_stroke``: per call, the API call's time minus the time spent inside
   the ``_core`` call it makes (timed around that very call, so both figures come from the same
   call and the machine's other load cancels); medians over many calls, for a surface plan and
   for the paper's 300-row cubic plan. Beside it, the older estimate (API call minus a separate
   bare ``_core`` call with the same arguments, medians of batches), which a loaded machine
   swamps with noise. And the glue over the core planner itself: the API call's time minus
   the pure Rust planner's time inside it (``_core.last_call_s``: the binding times its body
   and the planner), split into the Python wrapper's share and the binding's (its checks, the
   result's arrays and dict); for the surface plan's common case and for the same call through
   every argument check (``via=[]``: the path any call off the common case takes).

Run: python benches/bench_surface.py
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable
from typing import Any

import numpy as np
from scipy.spatial import cKDTree

import backstroke
from backstroke import _core
from backstroke.synthetic import D435_848x480, render_back

from _timing import fmt_s, per_call_s

K = D435_848x480
DEPTH = render_back(K, seed=3)
START, END = (456.0, 100.0), (456.0, 371.0)  # 35 cm on the back beside the spine
CUBIC = ((456.0, 90.0), (456.0, 389.0))  # bench_core's 300-row segment


def band_cloud() -> np.ndarray:
    """The camera-frame points of the ±4 cm band (+3 cm margins) as a point cloud."""
    pts = backstroke.deproject(DEPTH, K)
    half = int(0.04 * K.fx / 0.55)
    margin = int(0.03 * K.fy / 0.55)
    u0, v0, v1 = int(START[0]), int(START[1]) - margin, int(END[1]) + margin
    box = pts[v0 : v1 + 1, u0 - half : u0 + half + 1].reshape(-1, 3)
    return np.asarray(box[np.isfinite(box[:, 2])], dtype=np.float64)


def open3d_normals(cloud: np.ndarray) -> np.ndarray:
    import open3d as o3d

    pc = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(cloud))
    pc.estimate_normals(o3d.geometry.KDTreeSearchParamHybrid(radius=0.02, max_nn=400))
    return np.asarray(pc.normals)


def local_quadratic(cloud: np.ndarray, at: np.ndarray) -> np.ndarray:
    tree = cKDTree(cloud)
    out = np.empty_like(at)
    for i, ids in enumerate(tree.query_ball_point(at, 0.02)):
        q = cloud[ids] - at[i]
        x, y = q[:, 0], q[:, 1]
        A = np.stack([np.ones_like(x), x, y, x * x, x * y, y * y], axis=1)
        c = np.linalg.lstsq(A, q[:, 2], rcond=None)[0]
        n = np.array([c[1], c[2], -1.0])
        out[i] = n / np.linalg.norm(n)
    return out


def cpu_per_call_s(fn: object, n: int = 40) -> float:
    """CPU seconds of this process per call (the machine's other load does not count)."""
    fn()  # type: ignore[operator]
    t0 = time.process_time()
    for _ in range(n):
        fn()  # type: ignore[operator]
    return (time.process_time() - t0) / n


class _TimedCore:
    """Stands in for ``backstroke.plan._core``: times each call of ``name`` it forwards."""

    def __init__(self, name: str) -> None:
        self.name = name
        self.last_s = 0.0

    def __getattr__(self, attr: str) -> Any:
        fn = getattr(_core, attr)
        if attr != self.name:
            return fn

        def timed(*a: Any, **kw: Any) -> Any:
            t0 = time.perf_counter()
            out = fn(*a, **kw)
            self.last_s = time.perf_counter() - t0
            return out

        return timed


def paired_glue_s(call: Callable[[], object], name: str, n: int = 400) -> tuple[float, float]:
    """Median (API time − time inside its own ``_core.<name>`` call) and median API time."""
    timed = _TimedCore(name)
    plan_mod = backstroke.plan
    real = plan_mod._core
    plan_mod._core = timed  # type: ignore[assignment]
    try:
        call()
        glue, total = [], []
        for _ in range(n):
            t0 = time.perf_counter()
            call()
            dt = time.perf_counter() - t0
            glue.append(dt - timed.last_s)
            total.append(dt)
    finally:
        plan_mod._core = real
    return float(np.median(glue)), float(np.median(total))


def core_glue_s(
    calls: dict[str, Callable[[], object]], rounds: int = 40, block: int = 20
) -> dict[str, dict[str, float]]:
    """Per call, medians from the binding's own timers (``_core.last_call_s``): ``api`` the
    API call; ``glue`` API − the core planner (Python, argument parsing, the binding's checks,
    the result's arrays and dict), split into ``python`` (API − the binding's body; PyO3's
    argument parsing counted here) and ``binding`` (the body − the planner). The calls take
    turns in blocks of ``block`` so the machine's drift reaches each alike; each result is
    freed outside the timed span."""
    rows: dict[str, list[tuple[float, float, float, float]]] = {k: [] for k in calls}
    for _ in range(rounds):
        for name, call in calls.items():
            call()
            for _ in range(block):
                t0 = time.perf_counter()
                out = call()
                dt = time.perf_counter() - t0
                call_s, core_s = _core.last_call_s()
                rows[name].append((dt, dt - core_s, dt - call_s, call_s - core_s))
                del out
    keys = ("api", "glue", "python", "binding")
    return {
        name: dict(zip(keys, (float(v) for v in np.median(np.asarray(r), axis=0)), strict=True))
        for name, r in rows.items()
    }


def main() -> None:
    print(f"load average {os.getloadavg()[0]:.1f} (2 cores)")
    plan = backstroke.plan_stroke(DEPTH, K, START, END)
    cloud = band_cloud()
    surface = per_call_s(lambda: backstroke.plan_stroke(DEPTH, K, START, END))
    o3d = per_call_s(lambda: open3d_normals(cloud), batches=7)
    lq = per_call_s(lambda: local_quadratic(cloud, plan.waypoints_camera), batches=5)
    print(f"35 cm stroke, ±4 cm band: {len(plan)} waypoints, {plan.n_points} samples")
    cpu = cpu_per_call_s(lambda: backstroke.plan_stroke(DEPTH, K, START, END))
    print(f"  backstroke surface plan   {fmt_s(surface)}  (CPU time {fmt_s(cpu)})")
    print(f"  Open3D normals of band    {fmt_s(o3d)}  ({o3d / surface:.1f}× the surface plan)")
    print(f"  NumPy local quadratic     {fmt_s(lq)}  ({lq / surface:.1f}× the surface plan)")

    args = (DEPTH, K.as_core(), K.depth_scale)
    kw = dict(
        step_m=0.001,
        band_m=0.04,
        margin_m=0.03,
        knot_m=backstroke.plan.DEFAULT_KNOT_M,
        pad_radius_m=backstroke.plan.DEFAULT_PAD_RADIUS_M,
        min_depth_m=0.1,
        max_depth_m=10.0,
        press_depth_m=0.0,
        min_points=50,
        max_gap_m=0.03,
        max_extrapolation_m=0.01,
        penalty=backstroke.plan.DEFAULT_PENALTY,
    )
    bare_s = per_call_s(lambda: _core.plan_surface_stroke(*args, [START, END], **kw))
    api_s = per_call_s(lambda: backstroke.plan_stroke(DEPTH, K, START, END))
    ckw = dict(
        method="cubic",
        lateral="constant",
        step_m=0.001,
        band_px=0,
        min_depth_m=0.1,
        max_depth_m=10.0,
        press_depth_m=0.0,
        min_points=20,
        max_gap_m=0.03,
        max_extrapolation_m=0.01,
    )
    bare_c = per_call_s(lambda: _core.plan_stroke(*args, *CUBIC, **ckw))
    api_c = per_call_s(lambda: backstroke.plan_stroke(DEPTH, K, *CUBIC, method="cubic"))
    print("Python glue of plan_stroke (API call − bare core call, same arguments):")
    print(f"  surface  core {fmt_s(bare_s)}  API {fmt_s(api_s)}  glue {fmt_s(api_s - bare_s)}")
    print(f"  cubic    core {fmt_s(bare_c)}  API {fmt_s(api_c)}  glue {fmt_s(api_c - bare_c)}")
    g_s, t_s = paired_glue_s(
        lambda: backstroke.plan_stroke(DEPTH, K, START, END), "plan_surface_stroke", n=200
    )
    g_c, t_c = paired_glue_s(
        lambda: backstroke.plan_stroke(DEPTH, K, *CUBIC, method="cubic"), "plan_stroke", n=2000
    )
    print("Python glue per call (API time − its own core call's time; medians):")
    print(f"  surface  API {fmt_s(t_s)}  glue {fmt_s(g_s)}")
    print(f"  cubic    API {fmt_s(t_c)}  glue {fmt_s(g_c)}")
    print("Glue per call over the core planner (from the binding's own timers; medians):")
    glue = core_glue_s(
        {
            "surface": lambda: backstroke.plan_stroke(DEPTH, K, START, END),
            # the same plan through every argument check (a list for via leaves the common case)
            "checked": lambda: backstroke.plan_stroke(DEPTH, K, START, END, via=[]),
            "cubic": lambda: backstroke.plan_stroke(DEPTH, K, *CUBIC, method="cubic"),
        }
    )
    for name, g in glue.items():
        print(
            f"  {name:8s} API {fmt_s(g['api'])}  glue {fmt_s(g['glue'])} = Python"
            f" {fmt_s(g['python'])} + binding {fmt_s(g['binding'])}"
        )


if __name__ == "__main__":
    main()
