"""``backstroke population``: the demo (or its geometric part) over a drawn population of
adult bodies × methods × speeds, one row each, on local cores or a Ray cluster."""

from __future__ import annotations

import argparse
import sys
from typing import Any

from . import _args
from ._force_args import add_force_args, force_loop_config

HELP = """\
Draw N adult bodies (ANNY phenotypes: gender female/male ½ each, age uniform over the adult
range, muscle/weight/height/proportions Beta(2, 2), posture seated ½ / slouched ¼ / upright ¼)
from the seed, and measure each for every method (and speed): the full MuJoCo demo session
(holding --force-n along the normal with the demo's force loop on its 3 N/mm soft tissue;
--force-control off: the position-only stroke on the rigid skin), or with --geometric the plan
on a rendered D435 frame against the mesh's smooth normals (no physics: seconds per body). The
demo's mannequin is measured too (row "mannequin"). Writes population.csv and population.json
(one row per body × method × speed; a refused body is a row with its reason), summary.md,
summary.json, distribution plots (PNG) and runs.jsonl (bodies per minute) to --out. Rows already
in --out are skipped: rerun the same command to resume, or with a larger --bodies to grow the
sweep (body i is the same body whatever N is). Same seed, same numbers, whichever executor and
however many workers.
"""


def add_parser(sub: Any) -> None:
    p: argparse.ArgumentParser = sub.add_parser(
        "population",
        help="measure the stroke over a population of bodies (local cores or Ray)",
        description=HELP,
    )
    p.add_argument(
        "--bodies",
        type=_args.non_negative_int,
        required=True,
        metavar="N",
        help="number of drawn bodies (the mannequin comes on top)",
    )
    p.add_argument(
        "--seed",
        type=_args.non_negative_int,
        default=0,
        metavar="S",
        help="population and noise seed (default 0)",
    )
    p.add_argument(
        "--methods",
        default=None,
        metavar="M,M",
        help="comma-separated methods (default: every method of this build)",
    )
    p.add_argument(
        "--speeds",
        default="slow",
        metavar="S,S",
        help="comma-separated speeds, slow (2.8 cm/s) and/or medium (8.5 cm/s); "
        "physics only (default slow)",
    )
    p.add_argument(
        "--geometric",
        action="store_true",
        help="plan on the rendered frame and measure against the mesh, no physics",
    )
    p.add_argument(
        "--strokes",
        type=_args.positive_int,
        default=5,
        help="strokes per physics session (default 5, as the demo)",
    )
    p.add_argument(
        "--family",
        choices=("anny", "samples", "mannequin"),
        default="anny",
        help="draw ANNY bodies (default; needs body-models and anny), take the shipped sample "
        "bodies in name order, or vary the demo's mannequin (kyphosis, lordosis, lean, "
        "cross-section)",
    )
    _args.add_subdivisions(
        p,
        "--subdivisions",
        "Loop subdivisions of each body mesh, 0-3 (default 2: the smooth surface the body "
        "model stands for, as the demo's --body; 0: the raw mesh)",
    )
    p.add_argument(
        "--no-mannequin",
        dest="mannequin",
        action="store_false",
        help="leave out the demo's mannequin",
    )
    p.add_argument(
        "--no-mesh-cache",
        dest="cache_meshes",
        action="store_false",
        help="do not keep built body meshes in DIR/meshes",
    )
    p.add_argument(
        "--workers",
        type=_args.positive_int,
        default=None,
        metavar="K",
        help="local worker processes (default: one per core); with --ray local, "
        "the CPUs of the Ray instance",
    )
    p.add_argument(
        "--ray",
        default=None,
        metavar="auto|local|ADDRESS",
        help="run on Ray: auto (this node's cluster), local (start one here), or a "
        "cluster address; needs the [cluster] extra",
    )
    add_force_args(p, ceiling=False)
    p.add_argument("--out", required=True, metavar="DIR", help="output directory")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from ..population.executors import Executor, LocalExecutor, RayExecutor
    from ..population.sweep import SweepConfig, methods_arg, run_sweep, speeds_arg

    loop = force_loop_config(args)  # a refused or unused set point stops here
    cfg = SweepConfig(
        bodies=args.bodies,
        seed=args.seed,
        methods=methods_arg(args.methods),
        speeds=speeds_arg(args.speeds),
        geometric=args.geometric,
        strokes=args.strokes,
        family=args.family,
        mannequin=args.mannequin,
        cache_meshes=args.cache_meshes,
        subdivisions=args.subdivisions,
        force_n=loop.setpoint_n if args.force_control == "on" else None,
    )
    executor: Executor
    if args.ray:
        executor = RayExecutor(args.ray, workers=args.workers)
        executor.check_address()  # before --out is made or the progress bar shown
    else:
        executor = LocalExecutor(args.workers)
    result = run_sweep(cfg, args.out, executor, progress=not args.quiet)
    from ..population.aggregate import summary_markdown

    sys.stdout.write(summary_markdown(result.rows))
    print(
        f"{result.tasks_run} bodies measured in {result.elapsed_s:.1f} s "
        f"({result.bodies_per_minute:.1f} bodies/min, {result.executor}, "
        f"{result.workers} workers); rows in {args.out}/population.csv"
    )
    return 0
