"""Core pipeline through the Python API vs a straightforward NumPy implementation of the same
steps, on the same inputs, in one process; prints the ratios.

1. Full 848×480 back-projection: backstroke.deproject vs vectorised NumPy vs a plain copy of
   the output's bytes (the floor for anything that writes an (H, W, 3) float32 image).
2. Start pixel → tool poses for a 300-row segment: backstroke.plan_stroke vs NumPy (segment
   pixels, deprojection, numpy.polyfit, waypoints every 1 mm, eq. 1 tilt, normals, poses).

Run: python benches/bench_core.py
"""

from __future__ import annotations

import numpy as np

import backstroke
from backstroke.synthetic import D435_848x480, render_back

from _timing import fmt_s, per_call_s

K = D435_848x480
DEPTH = render_back(K, seed=3)
START, END = (456, 90), (456, 389)  # 300 rows beside the spine


def numpy_deproject(depth_raw: np.ndarray) -> np.ndarray:
    z = depth_raw.astype(np.float32) * np.float32(K.depth_scale)
    z[(depth_raw == 0) | (z < 0.1) | (z > 10.0)] = np.nan
    u = (np.arange(K.width, dtype=np.float32) - K.ppx) / K.fx
    v = (np.arange(K.height, dtype=np.float32) - K.ppy) / K.fy
    return np.stack([u[None, :] * z, v[:, None] * z, z], axis=-1)


def numpy_plan(depth_raw: np.ndarray, step_m: float = 0.001, full_frame: bool = True) -> np.ndarray:
    """The paper's method in plain NumPy: deproject (the whole frame, vectorised, as a point
    cloud is usually made; or only the segment's pixels), take column u from the start row to
    the end row, polyfit z(y), waypoints every 1 mm, eq. 1 tilt, normals and poses."""
    u = START[0]
    rows = np.arange(START[1], END[1] + 1)
    if full_frame:
        pts = numpy_deproject(depth_raw)[rows, u].astype(np.float64)
        ok = np.isfinite(pts[:, 2])
        x, y, z = pts[ok].T
    else:
        z = depth_raw[rows, u].astype(np.float64) * K.depth_scale
        ok = z > 0
        z, rows = z[ok], rows[ok]
        y = (rows - K.ppy) / K.fy * z
        x = (u - K.ppx) / K.fx * z
    a, b, c, d = np.polyfit(y, z, 3)
    ys = np.arange(y[0], y[-1], step_m)
    zs = ((a * ys + b) * ys + c) * ys + d
    tilt = np.arctan(np.diff(zs) / np.diff(ys))
    slope = (3 * a * ys + 2 * b) * ys + c
    n = np.stack([np.zeros_like(ys), slope, -np.ones_like(ys)], axis=1)
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    t = np.stack([np.zeros_like(ys), np.ones_like(ys), slope], axis=1)
    t /= np.linalg.norm(t, axis=1, keepdims=True)
    poses = np.zeros((len(ys), 4, 4))
    poses[:, :3, 2] = -n
    poses[:, :3, 1] = t
    poses[:, :3, 0] = np.cross(t, -n)
    poses[:, :3, 3] = np.stack([np.full_like(ys, np.median(x)), ys, zs], axis=1)
    poses[:, 3, 3] = 1.0
    del tilt
    return poses


def simd_level() -> str:
    """The widest vector kernel the core's run-time detection will pick on this CPU (Linux)."""
    try:
        with open("/proc/cpuinfo") as f:
            flags = next((line.split() for line in f if line.startswith("flags")), [])
    except OSError:
        return "unknown"
    return next((k for k in ("avx512f", "avx2") if k in flags), "scalar")


def main() -> None:
    print(
        f"backstroke {backstroke.__version__}; numpy {np.__version__}; CPU kernel: {simd_level()}"
    )
    pts = backstroke.deproject(DEPTH, K)
    out_bytes = np.empty_like(pts)
    depth_m = (DEPTH * np.float32(K.depth_scale)).astype(np.float32)  # raw 0 stays 0: a hole
    np.testing.assert_array_equal(backstroke.deproject(depth_m, K), pts)
    t_bs = per_call_s(lambda: backstroke.deproject(DEPTH, K))
    t_bs_m = per_call_s(lambda: backstroke.deproject(depth_m, K))
    t_np = per_call_s(lambda: numpy_deproject(DEPTH))
    t_copy = per_call_s(lambda: np.copyto(out_bytes, pts))
    t_copy_new = per_call_s(lambda: pts.copy())
    print(f"\n1. back-projection of an {K.width}x{K.height} frame ({pts.nbytes / 1e6:.1f} MB out)")
    print(f"   backstroke.deproject        {fmt_s(t_bs)}")
    print(f"   ... from float32 metres     {fmt_s(t_bs_m)}")
    print(f"   numpy (vectorised)          {fmt_s(t_np)}")
    print(f"   memory copy, into a buffer  {fmt_s(t_copy)}")
    print(f"   memory copy, new array      {fmt_s(t_copy_new)}")
    print(f"   ratio backstroke / new-array copy: {t_bs / t_copy_new:.2f}x  (target <= 2x)")
    print(f"   ratio backstroke / buffer copy:    {t_bs / t_copy:.2f}x")
    print(f"   ratio from metres / new-array copy: {t_bs_m / t_copy_new:.2f}x")
    print(f"   speed-up over numpy:               {t_np / t_bs:.1f}x")

    plan = backstroke.plan_stroke(DEPTH, K, START, END)
    ref = numpy_plan(DEPTH)
    t_plan = per_call_s(lambda: backstroke.plan_stroke(DEPTH, K, START, END))
    t_plan_np = per_call_s(lambda: numpy_plan(DEPTH))
    t_plan_lean = per_call_s(lambda: numpy_plan(DEPTH, full_frame=False))
    print(
        f"\n2. start pixel -> poses, {END[1] - START[1] + 1}-row segment "
        f"({len(plan)} waypoints; numpy: {len(ref)})"
    )
    print(f"   backstroke.plan_stroke (robust fit)            {fmt_s(t_plan)}")
    print(f"   numpy, vectorised frame deprojection + polyfit {fmt_s(t_plan_np)}")
    print(f"   numpy, segment pixels only + polyfit           {fmt_s(t_plan_lean)}")
    print(f"   speed-up over the straightforward numpy: {t_plan_np / t_plan:.1f}x  (target >= 10x)")
    print(
        f"   speed-up over the segment-only numpy:    {t_plan_lean / t_plan:.1f}x "
        "(numpy's fit is plain least squares; backstroke's is robust)"
    )


if __name__ == "__main__":
    main()
