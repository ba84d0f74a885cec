"""Why one D435 frame does not give θ_error mean ≤ 0.5° / max ≤ 2° on ANNY backs: the noise
floor of a normal, the surface's bias and variance, and the penalty an oracle would pick.

On the tuning bodies only (``female_young_thin_seated``, ``female_middle_heavy_seated``,
``male_middle_average_seated``), the frames of ``bench_surface_accuracy.py`` (Loop-subdivided
meshes, D435 artefacts at ``--distance``, camera level and 20 cm below, the five strokes),
``--seeds`` noise draws per case:

1. **Physics.** A plane fitted over a disc of radius R to pixels of pitch p = z/f with noise σ
   has slope standard deviation σ_s = 2σp / (√π R²) per axis; its angle error has mean
   σ_s·√(π/2) (Rayleigh). A quadratic over a symmetric disc has the same slope variance (the
   slope is uncorrelated with the even terms). The R for a 0.5° mean from noise alone.
2. **Local polynomials** (NumPy least squares on the cloud, degree 2 and 3, R = 1–2.5 cm):
   θ_error noise-free (the bias of that footprint) and on one frame.
3. **The surface's penalty** (``penalty`` from 0.005 to 1, noise-scaled as the default): one
   frame's θ_error per body (worst stroke × camera mean, worst waypoint), the bias at the same
   penalty (the exact depth fitted with the penalty the noisy frame's residual scale gives,
   ``adaptive_penalty=False``) and the rest, √(total² − bias²) (RMS over waypoints); then an
   **oracle**: per case and seed the best of all penalties after the fact — an upper bound on
   what any per-frame choice (GCV, REML) could reach.
4. **The pad radius** as the smoothing scale (0–20 mm; the truth stays the mesh's normal at
   the contact point).

    python benches/bench_surface_one_frame.py                # about 3 min on 2 cores
    python benches/bench_surface_one_frame.py --seeds 2 --skip-local
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.spatial import cKDTree

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_surface_accuracy import STROKES, _cloud, _errors, placed_views  # noqa: E402

import backstroke  # noqa: E402
from backstroke.bodies import load_body  # noqa: E402

F64 = NDArray[np.float64]
TUNING = ("female_young_thin_seated", "female_middle_heavy_seated", "male_middle_average_seated")
PENALTIES = (0.005, 0.01, 0.02, 0.05, 0.1, 0.2, 0.4, 1.0)
PADS_M = (0.0, 0.005, 0.01, 0.02)


def body_frames(name: str, distance_m: float, seeds: int) -> tuple[Any, list[dict[str, Any]]]:
    """The world mesh and, per stroke × camera, the placement, exact depth and noisy frames."""
    from backstroke.sim.depth_camera import D435_NOISE

    body = load_body(f"sample:{name}")  # refined to its smooth surface (Loop ×2)
    world: Any = None
    cases: list[dict[str, Any]] = []
    for sname, drop, pl, view_world, renderer, T in placed_views(
        body, STROKES, (0.0, 0.2), distance_m
    ):
        world = view_world  # the same world for every view
        cases.append(
            {
                "stroke": sname,
                "drop": drop,
                "k": pl.intrinsics,
                "start": pl.start_px,
                "end": pl.end_px,
                "T": T,
                "exact": renderer.render_true_m(T),
                "noisy": [renderer.frame(T, s, D435_NOISE).depth for s in range(seeds)],
            }
        )
    return world, cases


def _plan(c: dict[str, Any], depth: NDArray[Any], **kw: Any) -> Any:
    try:
        return backstroke.plan_stroke(depth, c["k"], c["start"], c["end"], **kw)
    except backstroke.FitError:
        return None


def surface_errors(world: Any, c: dict[str, Any], depth: NDArray[Any], **kw: Any) -> F64 | None:
    p = _plan(c, depth, **kw)
    return None if p is None else _errors(world, c["T"], p.waypoints_camera, p.normals_camera)


def local_normals(cloud: F64, at: F64, radius_m: float, degree: int) -> F64:
    tree = cKDTree(cloud)
    out = np.empty_like(at)
    for i, ids in enumerate(tree.query_ball_point(at, radius_m)):
        q = cloud[ids] - at[i]
        x, y = q[:, 0], q[:, 1]
        cols = [np.ones_like(x), x, y, x * x, x * y, y * y]
        if degree == 3:
            cols += [x**3, x * x * y, x * y * y, y**3]
        c = np.linalg.lstsq(np.stack(cols, 1), q[:, 2], rcond=None)[0]
        n = np.array([c[1], c[2], -1.0])
        out[i] = n / np.linalg.norm(n)
    return out


def physics(distance_m: float) -> None:
    from backstroke.bodies.placement import d435_intrinsics
    from backstroke.sim.depth_camera import D435_NOISE

    k = d435_intrinsics()
    z = distance_m
    sigma = z * z * D435_NOISE.subpixel / (k.fx * D435_NOISE.baseline_m)
    p = z / k.fx
    print(f"physics at {z:.2f} m: σ = {sigma * 1000:.2f} mm a pixel, pitch {p * 1000:.2f} mm")
    for r in (0.01, 0.015, 0.02, 0.025):
        s = 2 * sigma * p / (math.sqrt(math.pi) * r * r)
        print(
            f"  plane/quadratic over R = {r * 100:.1f} cm ({math.pi * r * r / p / p:.0f} px): "
            f"σ_slope {math.degrees(s):.2f}° per axis, mean angle {math.degrees(s) * 1.2533:.2f}°"
        )
    need = math.sqrt(2 * sigma * p * 1.2533 / (math.sqrt(math.pi) * math.radians(0.5)))
    print(f"  noise alone reaches a 0.5° mean from R = {need * 100:.2f} cm (uniform weights)")


def _rms(es: list[F64]) -> float:
    return float(np.sqrt(np.mean(np.concatenate(es) ** 2)))


def penalty_sweep(data: dict[str, Any], seeds: int) -> None:
    print(
        "\nsurface, 1 frame: penalty (noise-scaled) → per body worst-cell mean / max (seed range)"
    )
    best: dict[tuple[str, int, int], list[tuple[float, float]]] = {}
    for pen in PENALTIES:
        print(f" penalty {pen:g}")
        for name, (world, cases) in data.items():
            means, maxes, tot, bias = [], [], [], []
            for s in range(seeds):
                cm, cx = [], []
                for ci, c in enumerate(cases):
                    p = _plan(c, c["noisy"][s], penalty=pen)
                    if p is None:
                        cm.append(math.inf)
                        cx.append(math.inf)
                        continue
                    e = _errors(world, c["T"], p.waypoints_camera, p.normals_camera)
                    cm.append(float(e.mean()))
                    cx.append(float(e.max()))
                    best.setdefault((name, ci, s), []).append((cm[-1], cx[-1]))
                    tot.append(e)
                    if s == 0:  # bias: the exact depth at this frame's penalty
                        lam = pen * (max(p.fit_rms_m, 1e-4) / 1e-3) ** 2
                        eb = surface_errors(
                            world,
                            c,
                            c["exact"],
                            penalty=lam,
                            adaptive_penalty=False,
                            pad_radius_m=0.0,
                        )
                        if eb is not None:
                            bias.append(eb)
                means.append(max(cm))
                maxes.append(max(cx))
            rt, rb = _rms(tot), _rms(bias)
            print(
                f"  {name:28s} mean {np.mean(means):.3f} ({min(means):.2f}–{max(means):.2f}) "
                f"max {np.mean(maxes):.2f} ({min(maxes):.2f}–{max(maxes):.2f}) | RMS total "
                f"{rt:.3f} = bias {rb:.3f} ⊕ noise {math.sqrt(max(rt * rt - rb * rb, 0)):.3f}"
            )
    print(" oracle (best penalty per case and seed, after the fact): worst-cell mean / max")
    for name, (_, cases) in data.items():
        wm = [
            max(min(m for m, _ in best[(name, ci, s)]) for ci in range(len(cases)))
            for s in range(seeds)
        ]
        wx = [
            max(min(x for _, x in best[(name, ci, s)]) for ci in range(len(cases)))
            for s in range(seeds)
        ]
        print(f"  {name:28s} mean {np.round(wm, 3).tolist()}  max {np.round(wx, 2).tolist()}")


def pad_sweep(data: dict[str, Any], seeds: int) -> None:
    print("\nsurface, 1 frame: pad radius → per body worst-cell mean / max (mean over seeds)")
    for pad in PADS_M:
        row = []
        for name, (world, cases) in data.items():
            m, x = [], []
            for s in range(seeds):
                es = [surface_errors(world, c, c["noisy"][s], pad_radius_m=pad) for c in cases]
                m.append(max(float(e.mean()) if e is not None else math.inf for e in es))
                x.append(max(float(e.max()) if e is not None else math.inf for e in es))
            row.append(f"{name[:14]} {np.mean(m):.3f} / {np.mean(x):.2f}")
        print(f"  pad {pad * 1000:4.0f} mm: " + "   ".join(row))


def local_sweep(data: dict[str, Any]) -> None:
    print("\nlocal polynomial on the cloud (every 3rd surface waypoint), seed 0: worst-cell mean")
    for name, (world, cases) in data.items():
        res: dict[tuple[int, float], list[tuple[F64, F64]]] = {}
        for c in cases:
            ref = _plan(c, c["exact"], pad_radius_m=0.0)
            if ref is None:
                continue
            w = ref.waypoints_camera[::3]
            centre = 0.5 * (np.asarray(c["start"]) + np.asarray(c["end"]))
            half = np.abs(np.asarray(c["end"]) - np.asarray(c["start"])) / 2 + 60
            ce = _cloud(c["exact"], c["k"], centre, half)
            cn = _cloud(c["noisy"][0], c["k"], centre, half)
            for deg in (2, 3):
                for r in (0.01, 0.015, 0.02, 0.025):
                    e0 = _errors(world, c["T"], w, local_normals(ce, w, r, deg))
                    e1 = _errors(world, c["T"], w, local_normals(cn, w, r, deg))
                    res.setdefault((deg, r), []).append((e0, e1))
        for (deg, r), v in sorted(res.items()):
            free = max(float(a.mean()) for a, _ in v)
            one = max(float(b.mean()) for _, b in v)
            top = max(float(b.max()) for _, b in v)
            print(
                f"  {name[:14]} degree {deg} R {r * 100:.1f} cm: noise-free {free:.3f}, "
                f"1 frame {one:.3f} (max {top:.2f})"
            )


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--distance", type=float, default=0.55, help="camera distance (m)")
    ap.add_argument("--seeds", type=int, default=4, help="noise draws per case")
    ap.add_argument("--skip-local", action="store_true", help="skip the local polynomials")
    args = ap.parse_args()
    t0 = time.perf_counter()
    physics(args.distance)
    data = {name: body_frames(name, args.distance, args.seeds) for name in TUNING}
    penalty_sweep(data, args.seeds)
    pad_sweep(data, args.seeds)
    if not args.skip_local:
        local_sweep(data)
    print(f"\n{time.perf_counter() - t0:.0f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
