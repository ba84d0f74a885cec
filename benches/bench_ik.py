"""UR3e IK: backstroke (Rust, batched through Python) against ur-analytic-ik (C++ analytic UR
IK, called per pose from Python as its users do), on the same 10,000 poses in one run.

Poses: a smooth random joint-space trajectory (10,000 configurations), so the same poses serve
all-solution IK, nearest-to-seed IK, and path IK. Prints per-pose times and ratios; both wall
time and process CPU time (CPU time is the fairer figure on a loaded machine).

    python benches/bench_ik.py [--n 10000] [--repeat 15]
"""

from __future__ import annotations

import os

# numpy's and scipy's OpenBLAS pools (yourdfpy pulls in scipy) spin on the second core after
# every BLAS call, which slows whatever else runs there, both libraries' calls alike. One BLAS
# thread keeps the two cores for the code under test. Set before numpy is imported.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse  # noqa: E402
import time  # noqa: E402
from collections.abc import Callable  # noqa: E402

import numpy as np  # noqa: E402
import ur_analytic_ik  # noqa: E402

import backstroke  # noqa: E402


def smooth_trajectory(n: int, seed: int = 0) -> np.ndarray:
    """(n, 6) joint angles: sums of slow sinusoids around the stroking configuration, 2 mrad-ish
    steps, away from the wrist singularity."""
    rng = np.random.default_rng(seed)
    t = np.linspace(0.0, 1.0, n)[:, None]
    freq = rng.uniform(0.5, 2.0, size=(3, 6))
    phase = rng.uniform(0, 2 * np.pi, size=(3, 6))
    amp = np.array([0.8, 0.4, 0.5, 0.8, 0.5, 1.5])
    wave = sum(np.sin(2 * np.pi * freq[k] * t + phase[k]) for k in range(3)) / 3.0
    q = np.array(backstroke.STROKE_SEED_RAD) + amp * wave
    return np.asarray(q)


def best_of(repeat: int, fn: Callable[[], object]) -> tuple[float, float]:
    """Best wall and CPU seconds over ``repeat`` runs."""
    wall, cpu = np.inf, np.inf
    for _ in range(repeat):
        w0, c0 = time.perf_counter(), time.process_time()
        fn()
        w1, c1 = time.perf_counter(), time.process_time()
        wall, cpu = min(wall, w1 - w0), min(cpu, c1 - c0)
    return wall, cpu


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=10_000)
    ap.add_argument("--repeat", type=int, default=15)
    args = ap.parse_args()
    arm = backstroke.UR3e()
    qs = smooth_trajectory(args.n)
    poses = np.ascontiguousarray(arm.fk(qs))
    seed = qs[0]
    ur3e = ur_analytic_ik.ur3e

    # Same answers first: every ur-analytic-ik solution is among ours and vice versa (counts).
    ours, counts = arm.ik_all(poses)
    theirs = [ur3e.inverse_kinematics(p) for p in poses[:200]]
    agree = sum(int(counts[i]) == len(theirs[i]) for i in range(200))
    near = arm.ik_path(poses, seed)
    err = np.abs((near - qs + np.pi) % (2 * np.pi) - np.pi).max()

    rows: list[tuple[str, float, float]] = []

    def add(name: str, fn: Callable[[], object]) -> None:
        wall, cpu = best_of(args.repeat, fn)
        rows.append((name, wall / args.n * 1e6, cpu / args.n * 1e6))

    add("backstroke fk (batched)", lambda: arm.fk(qs))
    add(
        "ur-analytic-ik forward_kinematics (per pose)",
        lambda: [ur3e.forward_kinematics(*q) for q in qs],
    )
    add("backstroke ik_all (batched, all solutions)", lambda: arm.ik_all(poses))
    add(
        "ur-analytic-ik inverse_kinematics (per pose)",
        lambda: [ur3e.inverse_kinematics(p) for p in poses],
    )
    add("backstroke ik_nearest (batched)", lambda: arm.ik_nearest(poses, qs))
    add(
        "ur-analytic-ik inverse_kinematics_closest (per pose)",
        lambda: [ur3e.inverse_kinematics_closest(p, *q) for p, q in zip(poses, qs, strict=True)],
    )
    add("backstroke ik_path (one call)", lambda: arm.ik_path(poses, seed))

    print(
        f"{args.n} poses; ik solution counts agree with ur-analytic-ik on {agree}/200;"
        f" ik_path recovers the trajectory to {err:.1e} rad"
    )
    print(f"{'':55s} {'wall µs/pose':>13s} {'CPU µs/pose':>12s}")
    for name, wall, cpu in rows:
        print(f"{name:55s} {wall:13.3f} {cpu:12.3f}")
    d = {name: (wall, cpu) for name, wall, cpu in rows}

    def ratio(a: str, b: str) -> str:
        return f"{d[b][0] / d[a][0]:6.1f}x wall, {d[b][1] / d[a][1]:6.1f}x CPU"

    print("speed-up of backstroke over ur-analytic-ik:")
    pairs = [
        (
            "all solutions",
            "backstroke ik_all (batched, all solutions)",
            "ur-analytic-ik inverse_kinematics (per pose)",
        ),
        (
            "nearest",
            "backstroke ik_nearest (batched)",
            "ur-analytic-ik inverse_kinematics_closest (per pose)",
        ),
        (
            "path vs nearest",
            "backstroke ik_path (one call)",
            "ur-analytic-ik inverse_kinematics_closest (per pose)",
        ),
    ]
    for label, a, b in pairs:
        print(f"  {label:16s}: {ratio(a, b)}")


if __name__ == "__main__":
    main()
