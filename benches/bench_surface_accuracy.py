"""θ_error of the tool normal on realistic backs: surface vs PCA normals, a local quadratic and
the paper's cubic, on the same D435 frames in the same run.

Bodies: the shipped ANNY samples (``backstroke.bodies``) and ``--anny`` bodies drawn by the
population code (``backstroke.population.draw``, seed ``--anny-seed``), each refined by
``--subdivide`` Loop subdivisions (``load_body``'s, see below) and placed in the demo's
world; geometric D435 frames (the simulation's artefact model: stereo noise, holes, grazing
holes, flying pixels, 1 mm quanta; an independent draw per frame) from ``--distance`` metres,
the camera level with the stroke's middle (drop 0) or ``--drop`` metres below it looking up,
upright or rolled ``--roll-deg`` about its optical axis (a camera mounted askew: the strokes
along the spine run diagonally across its image; their pixels are the rolled camera's).
Strokes: along the spine, 5 cm beside it, across the upper back; 20 and 35 cm (``--lengths``),
across 24 cm (``--across``). ``--body SPEC`` adds any body ``load_body`` reads (an ANNY
phenotype and posture, a mesh file).

Three kinds of frame per case, every method on the same one:

- ``1 frame``: one noisy frame (seed ``--seed``);
- ``N frames``: :func:`backstroke.still.plan_depth` of ``--frames`` noisy frames (seeds
  ``--seed`` …): their :func:`~backstroke.temporal.temporal_filter` mean, a still person (what
  the planner does before a contact stroke);
- ``noise-free``: the exact rendered depth (the surface only, ``pad_radius_m=0``: the
  surface's own normal, its bias).

The shipped meshes have ~1 cm median edges (15–26 mm on the torso), and their smooth
(interpolated vertex) normals depart from their own flat facets — which is what a depth camera
sees — by 1–3°. ``--subdivide 2`` (the default, as every loaded body:
:mod:`backstroke.bodies.smooth`) refines each body by two Loop subdivisions, a smooth surface
whose vertex normals agree with its geometry; ``--subdivide 0`` measures on the raw meshes.

θ_error at a waypoint: the angle between the method's outward normal and the mesh's smooth
normal at the closest point of the body to the waypoint (paper eq. 2). PCA: Open3D
``estimate_normals`` (hybrid search, 2 cm radius, ``--max-nn`` neighbours) on the frame's
point cloud, the normal of the cloud point nearest each surface waypoint. Local quadratic:
NumPy least squares of z = quadratic(x, y) over the cloud points within 2 cm of each surface
waypoint. Cubic: ``plan_stroke(method="cubic", band_px=2)`` at its own waypoints.

Each body runs in its own process (``--jobs`` at a time): a crash (Open3D, the renderer, out
of memory) is reported with its exit code for that body and the sweep goes on.

    python benches/bench_surface_accuracy.py                  # 8 samples + 10 ANNY bodies
    python benches/bench_surface_accuracy.py --anny 0 --only female_young_thin_seated
"""

from __future__ import annotations

import argparse
import concurrent.futures as cf
import hashlib
import json
import multiprocessing as mp
import os
import re
import sys
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.spatial import cKDTree

import backstroke
from backstroke.bodies import SUBDIVISIONS, BodyMesh, list_samples, load_body, place_body
from backstroke.bodies.placement import Placement
from backstroke.bodies.render import BodyRenderer
from backstroke.camera import deproject
from backstroke.still import plan_depth

F64 = NDArray[np.float64]


#: (name, direction, offset from the midline (m), length (m)).
def strokes_of(
    lengths_m: tuple[float, ...] = (0.20, 0.35), across_m: tuple[float, ...] = (0.24,)
) -> tuple[tuple[str, str, float, float], ...]:
    """The bench's strokes: along the spine and 5 cm beside it at each of ``lengths_m``, across
    the upper back at each of ``across_m`` (the defaults give :data:`STROKES`)."""
    out = [(f"along {x * 100:.0f} cm", "along", 0.0, x) for x in lengths_m]
    out += [(f"beside {x * 100:.0f} cm", "along", 0.05, x) for x in lengths_m]
    out += [(f"across {x * 100:.0f} cm", "across", 0.0, x) for x in across_m]
    return tuple(out)


STROKES = strokes_of()
"""Along 20 and 35 cm, beside 20 and 35 cm, across 24 cm: the bench's default strokes."""
METHODS = ("surface", "surface_global", "pca", "local_quadratic", "cubic")
#: Frame kinds, in table order ("N frames" is labelled with the count).
KINDS = ("1 frame", "N frames", "noise-free")


@dataclass(frozen=True)
class Case:
    body: str
    stroke: str
    drop_m: float
    kind: str
    errors_deg: dict[str, F64]
    """Per method: (N,) θ_error at each waypoint (degrees); NaN (1,) for a refused plan."""
    worst_at: dict[str, float] = field(default_factory=dict)
    """Per method: where along the stroke (0 start … 1 end) its largest error lies."""
    refused: dict[str, str] = field(default_factory=dict)
    """Per method whose plan was refused: the one-line reason."""


def _angle_deg(a: F64, b: F64) -> F64:
    c = np.sum(a * b, axis=1) / (np.linalg.norm(a, axis=1) * np.linalg.norm(b, axis=1))
    return np.asarray(np.degrees(np.arccos(np.clip(c, -1.0, 1.0))), dtype=np.float64)


def _to_world(T: F64, v: F64, points: bool) -> F64:
    out = v @ T[:3, :3].T
    return np.asarray(out + T[:3, 3] if points else out, dtype=np.float64)


def _cloud(depth: NDArray[Any], k: backstroke.Intrinsics, centre_px: F64, half_px: F64) -> F64:
    """Camera-frame points of the valid pixels in a window around the stroke (m)."""
    pts = deproject(depth, k).reshape(-1, 3)
    u = np.tile(np.arange(k.width), k.height)
    v = np.repeat(np.arange(k.height), k.width)
    near = (np.abs(u - centre_px[0]) <= half_px[0]) & (np.abs(v - centre_px[1]) <= half_px[1])
    keep = near & np.isfinite(pts[:, 2])
    return np.asarray(pts[keep], dtype=np.float64)


def pca_normals(cloud: F64, at: F64, radius_m: float, max_nn: int) -> F64:
    """Open3D's PCA normals of ``cloud`` (oriented to the camera) at the cloud points nearest
    the query points ``at`` (camera frame)."""
    import open3d as o3d

    pc = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(cloud))
    pc.estimate_normals(o3d.geometry.KDTreeSearchParamHybrid(radius=radius_m, max_nn=max_nn))
    pc.orient_normals_towards_camera_location(np.zeros(3))
    n = np.asarray(pc.normals)
    _, idx = cKDTree(cloud).query(at)
    return np.asarray(n[idx], dtype=np.float64)


def local_quadratic_normals(cloud: F64, at: F64, radius_m: float) -> F64:
    """Outward normals of z = quadratic(x, y) fitted (least squares) to the cloud within
    ``radius_m`` of each query point (camera frame)."""
    tree = cKDTree(cloud)
    out = np.empty_like(at)
    for i, (p, ids) in enumerate(zip(at, tree.query_ball_point(at, radius_m), strict=True)):
        q = cloud[ids] - p
        x, y = q[:, 0], q[:, 1]
        A = np.stack([np.ones_like(x), x, y, x * x, x * y, y * y], axis=1)
        c = np.linalg.lstsq(A, q[:, 2], rcond=None)[0]
        n = np.array([c[1], c[2], -1.0])
        out[i] = n / np.linalg.norm(n)
    return out


def _errors(body: BodyMesh, T: F64, waypoints: F64, normals: F64) -> F64:
    truth = body.closest(_to_world(T, waypoints, True)).normal
    return _angle_deg(_to_world(T, normals, False), truth)


def measure_frame(
    depth: NDArray[Any],
    placement: Any,
    body: BodyMesh,
    T: F64,
    *,
    peers: bool,
    max_nn: int,
    pad_radius_m: float,
    global_penalty: bool = False,
    refused: dict[str, str] | None = None,
) -> dict[str, F64]:
    """θ_error (deg) per waypoint of the surface plan on ``depth`` and, with ``peers``, of PCA
    normals, the local quadratic (both at the surface's waypoints) and the cubic; with
    ``global_penalty`` also of the surface with ``local_penalty=False`` (``surface_global``,
    the rule before the local penalty). A refused plan reads NaN (1,), and its reason goes
    into ``refused`` (per method) when given."""
    why = refused if refused is not None else {}
    k = placement.intrinsics
    start, end = placement.start_px, placement.end_px
    out: dict[str, F64] = {}
    try:
        surf = backstroke.plan_stroke(depth, k, start, end, pad_radius_m=pad_radius_m)
    except backstroke.FitError as e:
        why["surface"] = str(e)
        return {"surface": np.full(1, np.nan)}
    out["surface"] = _errors(body, T, surf.waypoints_camera, surf.normals_camera)
    if global_penalty:
        try:
            glo = backstroke.plan_stroke(
                depth, k, start, end, pad_radius_m=pad_radius_m, local_penalty=False
            )
        except backstroke.FitError as e:
            why["surface_global"] = str(e)
            out["surface_global"] = np.full(1, np.nan)
        else:
            out["surface_global"] = _errors(body, T, glo.waypoints_camera, glo.normals_camera)
    if not peers:
        return out
    try:
        cubic = backstroke.plan_stroke(
            depth, k, start, end, method="cubic", band_px=2, max_extrapolation_m=0.03
        )
    except backstroke.FitError as e:
        why["cubic"] = str(e)
        out["cubic"] = np.full(1, np.nan)  # refused: counted, not hidden
    else:
        out["cubic"] = _errors(body, T, cubic.waypoints_camera, cubic.normals_camera)
    centre = 0.5 * (np.asarray(start) + np.asarray(end))
    half = np.abs(np.asarray(end) - np.asarray(start)) / 2 + 60
    cloud = _cloud(depth, k, centre, half)
    w = surf.waypoints_camera
    out["pca"] = _errors(body, T, w, pca_normals(cloud, w, 0.02, max_nn))
    out["local_quadratic"] = _errors(body, T, w, local_quadratic_normals(cloud, w, 0.02))
    return out


def placed_views(
    body: BodyMesh,
    strokes: tuple[tuple[str, str, float, float], ...],
    drops_m: tuple[float, ...],
    distance_m: float,
    roll_rad: float = 0.0,
) -> Iterator[tuple[str, float, Placement, BodyMesh, BodyRenderer, F64]]:
    """Per stroke × camera drop: ``(stroke, drop_m, placement, world, renderer,
    T_world_camera)``, the camera rolled ``roll_rad`` about its optical axis. One world (the
    first placement's) and one renderer serve every view: each placement moves the body and
    its camera together, so its camera (4, 4) is re-expressed in that world. The renderer is
    closed when the views are done."""
    world: BodyMesh | None = None
    renderer: BodyRenderer | None = None
    T_world0_body = np.eye(4)
    try:
        for sname, direction, offset, length in strokes:
            for drop in drops_m:
                placement = place_body(
                    body,
                    offset_m=offset,
                    length_m=length,
                    direction=direction,
                    camera_distance_m=distance_m,
                    camera_drop_m=drop,
                    camera_roll_rad=roll_rad,
                )
                if world is None or renderer is None:
                    world = placement.body_world()
                    T_world0_body = placement.T_world_body
                    renderer = BodyRenderer(world, placement.intrinsics)
                T = T_world0_body @ np.linalg.inv(placement.T_world_body)
                yield sname, drop, placement, world, renderer, T @ placement.T_world_camera
    finally:
        if renderer is not None:
            renderer.close()


def body_cases(
    spec: str,
    name: str,
    drops_m: tuple[float, ...],
    distance_m: float,
    *,
    frames: int = 8,
    seed: int = 0,
    max_nn: int = 400,
    strokes: tuple[tuple[str, str, float, float], ...] = STROKES,
    kinds: tuple[str, ...] = KINDS,
    subdivide: int = SUBDIVISIONS,
    pad_radius_m: float = backstroke.plan.DEFAULT_PAD_RADIUS_M,
    global_penalty: bool = False,
    roll_deg: float = 0.0,
) -> list[Case]:
    """Every stroke × camera × frame kind of one body (``spec`` as ``load_body`` reads it),
    the camera rolled ``roll_deg`` about its optical axis."""
    from backstroke.sim.depth_camera import D435_NOISE

    body = load_body(spec, subdivisions=subdivide)
    cases: list[Case] = []
    for sname, drop, placement, world, renderer, T in placed_views(
        body, strokes, drops_m, distance_m, float(np.radians(roll_deg))
    ):
        exact = renderer.render_true_m(T)
        noisy = [renderer.frame(T, seed + i, D435_NOISE).depth for i in range(max(frames, 1))]
        # the planner's own path: the frames' mean unless the back moved (still here)
        averaged = plan_depth(noisy, placement.intrinsics)
        if averaged.frames_used != len(noisy):
            raise RuntimeError(f"{name}: {averaged.note}")
        depth_of = {
            "1 frame": noisy[0],
            "N frames": averaged.depth,
            "noise-free": exact,
        }
        for kind in kinds:
            refused: dict[str, str] = {}
            errs = measure_frame(
                depth_of[kind],
                placement,
                world,
                T,
                peers=kind != "noise-free",
                max_nn=max_nn,
                pad_radius_m=0.0 if kind == "noise-free" else pad_radius_m,
                global_penalty=global_penalty,
                refused=refused,
            )
            worst = {
                m: float(np.argmax(e) / max(len(e) - 1, 1))
                for m, e in errs.items()
                if np.isfinite(e).all()
            }
            cases.append(Case(name, sname, drop, kind, errs, worst, refused))
    return cases


def _worker(job: dict[str, Any]) -> list[dict[str, Any]]:
    # one OpenMP thread for Open3D: --jobs processes share the cores
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    save = job.pop("save", None)
    if save and os.path.exists(save):
        with open(save) as f:
            rows: list[dict[str, Any]] = json.load(f)
        return rows
    cases = body_cases(**job)
    rows = [
        {
            "body": c.body,
            "stroke": c.stroke,
            "drop_m": c.drop_m,
            "kind": c.kind,
            "errors_deg": {m: e.tolist() for m, e in c.errors_deg.items()},
            "worst_at": c.worst_at,
            "refused": c.refused,
        }
        for c in cases
    ]
    if save:
        with open(save + ".tmp", "w") as f:
            json.dump(rows, f)
        os.replace(save + ".tmp", save)
    return rows


def run_isolated(
    jobs: list[dict[str, Any]], workers: int, verbose: bool
) -> tuple[list[Case], dict[str, str]]:
    """Runs each body's job in a fresh process; returns the cases and, per failed body, why."""
    ctx = mp.get_context("spawn")
    cases: list[Case] = []
    failed: dict[str, str] = {}
    pending = list(jobs)
    running: dict[cf.Future[list[dict[str, Any]]], tuple[str, cf.ProcessPoolExecutor, float]] = {}
    while pending or running:
        while pending and len(running) < workers:
            job = pending.pop(0)
            ex = cf.ProcessPoolExecutor(max_workers=1, mp_context=ctx)
            running[ex.submit(_worker, job)] = (job["name"], ex, time.perf_counter())
        done, _ = cf.wait(running, return_when=cf.FIRST_COMPLETED)
        for fut in done:
            name, ex, t0 = running.pop(fut)
            try:
                rows = fut.result()
            except cf.process.BrokenProcessPool:
                codes = [p.exitcode for p in getattr(ex, "_processes", {}).values()]
                failed[name] = f"worker process died (exit codes {codes})"
                rows = []
            except Exception as e:  # one body's failure is reported, the sweep goes on
                failed[name] = f"{type(e).__name__}: {e}"
                rows = []
            ex.shutdown(wait=True)
            for r in rows:
                errs = {m: np.asarray(v, dtype=np.float64) for m, v in r["errors_deg"].items()}
                cases.append(
                    Case(
                        r["body"],
                        r["stroke"],
                        r["drop_m"],
                        r["kind"],
                        errs,
                        r["worst_at"],
                        r.get("refused", {}),
                    )
                )
            if verbose:
                took = time.perf_counter() - t0
                state = failed.get(name, f"{len(rows)} cases")
                print(f"  {name}: {state} ({took:.0f} s)", file=sys.stderr, flush=True)
    return cases, failed


def camera_drops(drop_m: float) -> tuple[float, ...]:
    """The cameras measured: level with the stroke's middle and ``drop_m`` below it, each
    once (``--drop 0``: the level camera alone)."""
    return (0.0,) if drop_m == 0.0 else (0.0, drop_m)


def table(cases: list[Case]) -> list[dict[str, Any]]:
    """Per frame kind × stroke × camera: mean and max θ_error over all waypoints of all
    bodies, per method; the worst body's mean; the share of waypoints refused."""
    rows = []
    keys = sorted(
        {(c.kind, c.stroke, c.drop_m) for c in cases},
        key=lambda k: (KINDS.index(k[0]), k[2], k[1]),
    )
    for kind, stroke, drop in keys:
        sel = [c for c in cases if c.kind == kind and c.stroke == stroke and c.drop_m == drop]
        row: dict[str, Any] = {"kind": kind, "stroke": stroke, "drop_m": drop, "bodies": len(sel)}
        for m in METHODS:
            have = [c for c in sel if m in c.errors_deg]
            if not have:
                continue
            refused = sum(int(np.isnan(c.errors_deg[m]).any()) for c in have)
            ok = [c.errors_deg[m] for c in have if np.isfinite(c.errors_deg[m]).all()]
            cell: dict[str, Any] = {"refused": refused}
            if ok:
                allv = np.concatenate(ok)
                cell.update(
                    mean_deg=float(allv.mean()),
                    worst_body_mean_deg=float(max(e.mean() for e in ok)),
                    max_deg=float(allv.max()),
                )
            row[m] = cell
        rows.append(row)
    return rows


def per_body(cases: list[Case]) -> list[dict[str, Any]]:
    """Per body × frame kind: the worst case mean and the max over every case, per method."""
    out = []
    for body in sorted({c.body for c in cases}):
        for kind in KINDS:
            sel = [c for c in cases if c.body == body and c.kind == kind]
            if not sel:
                continue
            row: dict[str, Any] = {"body": body, "kind": kind}
            for m in METHODS:
                ok = [c.errors_deg[m] for c in sel if m in c.errors_deg]
                ok = [e for e in ok if np.isfinite(e).all()]
                if ok:
                    row[m] = {
                        "worst_case_mean_deg": float(max(e.mean() for e in ok)),
                        "max_deg": float(max(e.max() for e in ok)),
                    }
            out.append(row)
    return out


def _cell(x: dict[str, Any]) -> str:
    if "mean_deg" not in x:
        return f"refused {x['refused']}"
    s = f"{x['mean_deg']:.2f}/{x['worst_body_mean_deg']:.2f}/{x['max_deg']:.2f}"
    return s + (f" ({x['refused']} refused)" if x["refused"] else "")


def cache_path(cache_dir: str, job: dict[str, Any]) -> str:
    """The file keeping one body's errors: its name and a digest of every argument of its job
    (``body_cases``'s keywords), so a rerun reuses it only for the same body, cameras, strokes,
    frames and noise. The code is not in the key: clear the folder after changing it."""
    blob = json.dumps({k: v for k, v in job.items() if k != "save"}, sort_keys=True)
    digest = hashlib.sha256(blob.encode()).hexdigest()[:16]
    name = re.sub(r"[^A-Za-z0-9_.-]+", "_", str(job["name"]))[:80]
    return os.path.join(cache_dir, f"{name}_{digest}.json")


def _lengths(text: str) -> tuple[float, ...]:
    """A comma-separated list of stroke lengths (m), each in [0.02, 0.5]."""
    try:
        out = tuple(float(x) for x in text.split(",") if x.strip())
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a list of lengths in metres: {text!r}") from None
    if not out or not all(0.02 <= x <= 0.5 for x in out):
        raise argparse.ArgumentTypeError(f"stroke lengths must be in [0.02, 0.5] m: {text!r}")
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=" ".join((__doc__ or "").split("\n\n")[0].split()))
    ap.add_argument("--samples", type=int, default=-1, help="first N sample bodies (-1: all)")
    ap.add_argument("--only", action="append", default=[], help="this sample body (repeat)")
    ap.add_argument("--anny", type=int, default=10, help="ANNY bodies drawn by the population")
    ap.add_argument("--anny-seed", type=int, default=7, help="population seed of those bodies")
    ap.add_argument("--distance", type=float, default=0.55, help="camera distance (m)")
    ap.add_argument("--drop", type=float, default=0.2, help="camera drop below (m)")
    ap.add_argument(
        "--roll-deg",
        type=float,
        default=0.0,
        help="camera roll about its optical axis (deg, within ±180): strokes along the spine "
        "run diagonally across the image",
    )
    ap.add_argument(
        "--lengths",
        type=_lengths,
        default=(0.20, 0.35),
        help="lengths (m, comma-separated) of the strokes along and beside the spine",
    )
    ap.add_argument(
        "--across", type=_lengths, default=(0.24,), help="lengths (m) of the strokes across"
    )
    ap.add_argument(
        "--body",
        action="append",
        default=[],
        help="also this body, as load_body reads it (anny:…,posture=…; a mesh file; repeat)",
    )
    ap.add_argument("--frames", type=int, default=8, help="frames for the temporal filter")
    ap.add_argument("--max-nn", type=int, default=400, help="Open3D hybrid max_nn")
    ap.add_argument(
        "--subdivide", type=int, default=SUBDIVISIONS, help="Loop subdivisions (0: raw)"
    )
    ap.add_argument("--seed", type=int, default=0, help="depth-noise seed of the first frame")
    ap.add_argument("--jobs", type=int, default=1, help="bodies measured at once")
    ap.add_argument("--json", help="write the tables here")
    ap.add_argument(
        "--global-penalty",
        action="store_true",
        help="also the surface with local_penalty=False (surface_global: the rule before the "
        "local penalty), on the same frames",
    )
    ap.add_argument(
        "--cache-dir",
        help="keep each body's errors here (a rerun with the same arguments reuses them; clear "
        "it after changing the code)",
    )
    args = ap.parse_args()
    if not (np.isfinite(args.roll_deg) and abs(args.roll_deg) <= 180.0):
        ap.error(f"--roll-deg must be within ±180, got {args.roll_deg}")
    strokes = strokes_of(args.lengths, args.across)
    names = list_samples() if args.samples < 0 else list_samples()[: args.samples]
    if args.only:
        names = args.only
    specs = [(f"sample:{n}", n) for n in names]
    if args.anny:
        from backstroke.population.draw import draw_population

        for d in draw_population(args.anny, args.anny_seed):
            specs.append((d.spec, f"anny{args.anny_seed}_{d.body_id}_{d.posture}"))
    specs += [(spec, spec) for spec in args.body]
    drops_m = camera_drops(args.drop)
    print(
        f"{len(specs)} bodies; load {os.getloadavg()[0]:.1f}; camera {args.distance:.2f} m, "
        f"drop {' and '.join(f'{d:.2f}' for d in drops_m)} m; roll {args.roll_deg:g}°; "
        f"subdivide {args.subdivide}; "
        f"N frames = {args.frames}",
        file=sys.stderr,
    )
    jobs = [
        {
            "spec": spec,
            "name": name,
            "drops_m": drops_m,
            "distance_m": args.distance,
            "frames": args.frames,
            "seed": args.seed,
            "max_nn": args.max_nn,
            "subdivide": args.subdivide,
            "global_penalty": args.global_penalty,
            "roll_deg": args.roll_deg,
            "strokes": strokes,
        }
        for spec, name in specs
    ]
    if args.cache_dir:
        os.makedirs(args.cache_dir, exist_ok=True)
        for job in jobs:
            job["save"] = cache_path(args.cache_dir, job)
    t0 = time.perf_counter()
    cases, failed = run_isolated(jobs, args.jobs, verbose=True)
    rows = table(cases)
    bodies = per_body(cases)
    print(
        f"camera {args.distance:.2f} m, roll {args.roll_deg:g}°; "
        f"{len(specs) - len(failed)}/{len(specs)} bodies; "
        f"cells: mean / worst body's mean / max (deg); {time.perf_counter() - t0:.0f} s, "
        f"load {os.getloadavg()[0]:.1f}"
    )
    for r in rows:
        cells = [f"{m} {_cell(r[m])}" for m in METHODS if m in r]
        label = f"{args.frames} frames" if r["kind"] == "N frames" else r["kind"]
        print(f"{label:>10} {r['stroke']:>13} drop {r['drop_m']:.2f}: " + " | ".join(cells))
    for b in bodies:
        cells = [
            f"{m} {b[m]['worst_case_mean_deg']:.2f}/{b[m]['max_deg']:.2f}"
            for m in METHODS
            if m in b
        ]
        print(f"  {b['body']:>44} {b['kind']:>10}: " + " | ".join(cells))
    refusals = [
        {
            "body": c.body,
            "stroke": c.stroke,
            "drop_m": c.drop_m,
            "kind": c.kind,
            "method": m,
            "reason": why,
        }
        for c in cases
        for m, why in sorted(c.refused.items())
    ]
    for r in refusals:
        print(
            f"  refused: {r['body']} {r['stroke']} drop {r['drop_m']:.2f} {r['kind']} "
            f"{r['method']}: {r['reason']}"
        )
    for name, why in failed.items():
        print(f"FAILED {name}: {why}")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(
                {"cells": rows, "bodies": bodies, "refusals": refusals, "failed": failed},
                f,
                indent=1,
            )
    return 1 if failed else 0


if __name__ == "__main__":
    raise SystemExit(main())
