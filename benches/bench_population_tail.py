"""Why a drawn body misses the accuracy target at the population's placement: bias, noise or
the truth, waypoint by waypoint.

The population's geometric measurement (``backstroke population --geometric``) plans the
surface on ``plan_frames`` (8) averaged D435 frames of a body placed as ``backstroke demo
--body`` places it (200 mm down the midline from 5 cm below C7, the camera 0.52 m along the
back's normal) and measures θ_error against the mesh's smooth normal. This bench rebuilds
exactly that measurement for the bodies asked (``--index`` of the population ``--seed``, the
mesh from a sweep's ``DIR/meshes`` cache when ``--cache`` is given; or ``--body SPEC``) and
decomposes it on the same frames:

- ``surface``: the default plan on the 8 averaged frames (the sweep's figure, bit for bit);
- ``global``: the same with ``local_penalty=False``;
- ``no detail``: the same with ``detail_threshold=0`` (no finer patch where a bump narrower
  than a knot leaves residuals beyond the noise: the plan before that rule);
- ``exact@8f``: the exact rendered depth (noise-free) at the 8-frame fit's penalty, fixed
  (``adaptive_penalty=False``, ``penalty = 0.05·(σ̂/1 mm)²``, σ̂ the MAD of the averaged frame
  minus the exact depth in the band): the penalty's bias;
- ``exact``: the exact depth with the default rule (σ̂ at its floor: the model's own bias);
- ``pca``: Open3D's normals (2 cm radius) of the averaged frame at the surface's waypoints;
- ``quad``: a 2 cm local quadratic of the averaged frame there;
- ``truth6mm``: a 6 mm local quadratic of the *exact* depth at the waypoints against the mesh's
  normal (how far the rendered geometry itself departs from the truth there);
- ``loop3``: with ``--loop3``, the default plan's normals against the body refined once more
  (a third Loop subdivision) — is the smooth normal the truth?
- ``padR``: with ``--pad-truth R`` (mm, repeatable), the default plan's normals against the
  mesh's normal averaged over a disc of radius R around each waypoint (centre and three rings
  of 12 points, area-weighted, in the tangent plane, each projected to the closest mesh point)
  — what a pad of that size meets rather than the normal at its centre.

Per method: θ mean / max (degrees) and where along the stroke (cm from its start) the max
lies; with ``--profile`` the per-centimetre maxima of every method along the stroke, and the
mesh normal's turn per cm there.

    python benches/bench_population_tail.py --cache geo50/meshes --index 1
    python benches/bench_population_tail.py --profile --body \
        anny:gender=0,age=0.667,muscle=0,weight=0,height=0,proportions=0,posture=upright
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from typing import Any

import numpy as np
from numpy.typing import NDArray

import backstroke
from backstroke.bodies import BodyMesh, load_body
from backstroke.bodies.render import BodyRenderer
from backstroke.population.bodies import BAND_PX, PRESS_DEPTH_M, STEP_M, cached_body
from backstroke.population.draw import draw_body
from backstroke.still import DEFAULT_PLAN_FRAMES, earlier_frame_seed, plan_depth

sys.path.insert(0, os.path.dirname(__file__))
from bench_surface_accuracy import (  # noqa: E402
    _angle_deg,
    _cloud,
    _to_world,
    local_quadratic_normals,
    pca_normals,
)

F64 = NDArray[np.float64]
DEFAULT_PENALTY = 0.05
PENALTY_REF_SCALE_M = 1e-3


def _plan(depth: NDArray[Any], pl: Any, **kw: Any) -> Any:
    return backstroke.plan_stroke(
        depth,
        pl.intrinsics,
        pl.start_px,
        pl.end_px,
        step_m=STEP_M,
        band_px=BAND_PX,
        press_depth_m=PRESS_DEPTH_M,
        **kw,
    )


def _theta(world: BodyMesh, T_wc: F64, waypoints: F64, normals: F64) -> F64:
    truth = world.closest(_to_world(T_wc, waypoints, True)).normal
    return _angle_deg(_to_world(T_wc, normals, False), truth)


def _band_mad_m(avg: NDArray[Any], exact: NDArray[Any], k: Any, plan: Any) -> float:
    """MAD scale (m) of the averaged frame minus the exact depth on the pixels within ±4 cm
    of the stroke (the band the fit sees, approximately: a box around the path)."""
    a = np.asarray(avg, dtype=np.float64)
    if a.dtype.kind != "f" or np.nanmax(a) > 100:
        a = a * k.depth_scale
    a = np.where(a > 0, a, np.nan)
    e = np.where(exact > 0, exact.astype(np.float64), np.nan)
    px = plan.waypoints_camera
    u = k.fx * px[:, 0] / px[:, 2] + k.ppx
    v = k.fy * px[:, 1] / px[:, 2] + k.ppy
    half = 0.04 * k.fx / float(np.median(px[:, 2]))
    uu, vv = np.meshgrid(np.arange(k.width), np.arange(k.height))
    box = (
        (uu >= u.min() - half)
        & (uu <= u.max() + half)
        & (vv >= v.min() - half)
        & (vv <= v.max() + half)
    )
    d = (a - e)[box]
    d = d[np.isfinite(d)]
    return float(1.4826 * np.median(np.abs(d - np.median(d))))


def disc_normals(world: BodyMesh, points_w: F64, normals_w: F64, radius_m: float) -> F64:
    """The mesh's smooth normal averaged over a disc of ``radius_m`` (tangent plane of
    ``normals_w``) around each world point: the centre and rings at R/3, 2R/3 and R of 12
    points each, weighted by the area each stands for."""
    n = normals_w / np.linalg.norm(normals_w, axis=1, keepdims=True)
    helper = np.where(np.abs(n[:, :1]) < 0.9, [[1.0, 0.0, 0.0]], [[0.0, 1.0, 0.0]])
    e1 = np.cross(n, helper)
    e1 /= np.linalg.norm(e1, axis=1, keepdims=True)
    e2 = np.cross(n, e1)
    offsets, weights = [(0.0, 0.0)], [1.0]
    for ring in (1, 2, 3):
        r = radius_m * ring / 3.0
        for a in np.linspace(0.0, 2.0 * np.pi, 12, endpoint=False):
            offsets.append((r * np.cos(a), r * np.sin(a)))
            weights.append(float(ring))  # area of the annulus a ring point stands for ∝ r
    total = np.zeros_like(points_w)
    for (x, y), wt in zip(offsets, weights, strict=True):
        q = points_w + x * e1 + y * e2
        total += wt * world.closest(q).normal
    return np.asarray(total / np.linalg.norm(total, axis=1, keepdims=True), dtype=np.float64)


def measure(
    body: BodyMesh,
    name: str,
    seed: int,
    frames: int,
    loop3: bool,
    pad_truth_mm: tuple[float, ...] = (),
) -> dict[str, Any]:
    pl = backstroke.bodies.place_body(body)
    world = pl.body_world()
    T = pl.T_world_camera
    k = pl.intrinsics
    with BodyRenderer(world, k) as r:
        shots = [
            r.frame(T, seed if i == 0 else earlier_frame_seed(seed, i))
            for i in range(frames - 1, -1, -1)
        ]
        exact = r.render_true_m(T)
    avg = plan_depth([f.depth for f in shots], k).depth
    surf = _plan(avg, pl)
    w = surf.waypoints_camera
    s_cm = 100.0 * np.asarray(surf.s_m)
    out: dict[str, F64] = {"surface": _theta(world, T, w, surf.normals_camera)}
    glo = _plan(avg, pl, local_penalty=False)
    out["global"] = _theta(world, T, glo.waypoints_camera, glo.normals_camera)
    flat = _plan(avg, pl, detail_threshold=0.0)
    out["no detail"] = _theta(world, T, flat.waypoints_camera, flat.normals_camera)
    mad = _band_mad_m(avg, exact, k, surf)
    p8 = DEFAULT_PENALTY * (mad / PENALTY_REF_SCALE_M) ** 2
    for label, kw in (
        ("exact@8f", {"adaptive_penalty": False, "penalty": p8}),
        ("exact", {}),
    ):
        try:
            ex = _plan(exact, pl, pad_radius_m=0.0, **kw)
        except backstroke.FitError as e:  # a bend the pad cannot follow, seen on exact depth
            print(f"  {label}: refused: {e}")
            out[label] = np.full(1, np.nan)
        else:
            out[label] = _theta(world, T, ex.waypoints_camera, ex.normals_camera)
    centre = 0.5 * (np.asarray(pl.start_px) + np.asarray(pl.end_px))
    half = np.abs(np.asarray(pl.end_px) - np.asarray(pl.start_px)) / 2 + 60
    cloud = _cloud(avg, k, centre, half)
    out["pca"] = _theta(world, T, w, pca_normals(cloud, w, 0.02, 400))
    out["quad"] = _theta(world, T, w, local_quadratic_normals(cloud, w, 0.02))
    exact_cloud = _cloud(exact, k, centre, half)
    out["truth6mm"] = _theta(world, T, w, local_quadratic_normals(exact_cloud, w, 0.006))
    if loop3:
        from backstroke.bodies.smooth import smooth_body

        finer = smooth_body(body, 1)
        T_wb = pl.T_world_body
        pw = _to_world(T, w, True)
        T_bw = np.linalg.inv(T_wb)
        cp = finer.closest(pw @ T_bw[:3, :3].T + T_bw[:3, 3])
        nw = _to_world(T, surf.normals_camera, False)
        out["loop3"] = _angle_deg(nw, cp.normal @ T_wb[:3, :3].T)
    for r_mm in pad_truth_mm:
        pw = _to_world(T, w, True)
        nw = _to_world(T, surf.normals_camera, False)
        truth_disc = disc_normals(world, pw, world.closest(pw).normal, 1e-3 * r_mm)
        out[f"pad{r_mm:g}"] = _angle_deg(nw, truth_disc)
    # the truth's own turn per cm along the stroke
    truth_n = world.closest(_to_world(T, w, True)).normal
    per_cm = int(round(0.01 / STEP_M))
    turn = _angle_deg(truth_n[per_cm:], truth_n[:-per_cm])
    plan_n = _to_world(T, surf.normals_camera, False)
    plan_turn = _angle_deg(plan_n[per_cm:], plan_n[:-per_cm])
    return {
        "name": name,
        "sigma_mm": 1e3 * mad,
        "penalty_8f": p8,
        "s_cm": s_cm,
        "theta": out,
        "truth_turn_deg_per_cm": turn,
        "plan_turn_deg_per_cm": plan_turn,
    }


def report(res: dict[str, Any], profile: bool) -> dict[str, Any]:
    s = res["s_cm"]
    print(f"\n{res['name']}: σ̂ {res['sigma_mm']:.3f} mm, 8-frame penalty {res['penalty_8f']:.4f}")
    summary: dict[str, Any] = {"name": res["name"], "sigma_mm": res["sigma_mm"]}
    for m, e in res["theta"].items():
        i = int(np.argmax(e))
        print(f"  {m:>9}: mean {e.mean():.3f}°  max {e.max():.2f}° at {s[i]:.1f} cm")
        summary[m] = {"mean": float(e.mean()), "max": float(e.max()), "at_cm": float(s[i])}
    tt, pt = res["truth_turn_deg_per_cm"], res["plan_turn_deg_per_cm"]
    j = int(np.argmax(tt))
    print(f"  mesh normal turns at most {tt[j]:.1f}°/cm (from {s[j]:.1f} cm), plan {pt[j]:.1f}°/cm")
    if profile:
        names = list(res["theta"])
        print("   cm  " + " ".join(f"{m:>9}" for m in names) + "  turn°/cm  plan°/cm")
        for c in range(int(np.floor(s.min())), int(np.ceil(s.max()))):
            sel = (s >= c) & (s < c + 1)
            if not sel.any():
                continue
            row = " ".join(f"{res['theta'][m][sel].max():9.2f}" for m in names)
            tsel = sel[: len(tt)]
            t = f"{tt[tsel].max():8.1f}  {pt[tsel].max():8.1f}" if tsel.any() else ""
            print(f"  {c:3d}  {row}  {t}")
    return summary


def main() -> int:
    ap = argparse.ArgumentParser(description=(__doc__ or "").split("\n")[0])
    ap.add_argument("--seed", type=int, default=0, help="population seed (default 0)")
    ap.add_argument("--index", type=int, action="append", default=[], help="drawn body index")
    ap.add_argument("--body", action="append", default=[], help="a body spec (load_body)")
    ap.add_argument("--cache", help="a sweep's DIR/meshes (cached smooth meshes)")
    ap.add_argument("--noise-seed", type=int, default=0, help="noise seed for --body")
    ap.add_argument("--frames", type=int, default=DEFAULT_PLAN_FRAMES)
    ap.add_argument("--loop3", action="store_true", help="also against a third subdivision")
    ap.add_argument("--profile", action="store_true", help="per-cm maxima along the stroke")
    ap.add_argument(
        "--pad-truth", type=float, action="append", default=[], help="disc truth radius (mm)"
    )
    ap.add_argument("--json", help="write the summaries here")
    args = ap.parse_args()
    jobs: list[tuple[BodyMesh, str, int]] = []
    for i in args.index:
        d = draw_body(args.seed, i)
        jobs.append((cached_body(d, args.cache), f"{d.body_id} ({d.spec})", d.seed))
    for spec in args.body:
        jobs.append((load_body(spec), spec, args.noise_seed))
    if not jobs:
        ap.error("give --index or --body")
    out = [
        report(measure(b, n, s, args.frames, args.loop3, tuple(args.pad_truth)), args.profile)
        for b, n, s in jobs
    ]
    if args.json:
        with open(args.json, "w") as f:
            json.dump(out, f, indent=1)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
