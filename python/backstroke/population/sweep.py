"""A population sweep end to end: draw the bodies, skip the rows already written, run the rest
on an executor with a progress bar, store rows as they finish, then the summary and plots."""

from __future__ import annotations

import json
import os
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from .._items import comma_items
from ..bodies.smooth import SUBDIVISIONS, check_subdivisions
from ..errors import InputError
from ..force_loop import ForceLoopConfig
from ..plan import METHODS
from ..sim.timing import SPEEDS_MPS
from .aggregate import summary_json, summary_markdown
from .draw import FAMILIES, draw_population
from .executors import Executor, LocalExecutor
from .plots import write_plots
from .run import Task, row_key
from .store import SweepStore

__all__ = ["SweepConfig", "SweepRun", "run_sweep"]


#: Most bodies one sweep draws: drawing takes 0.12 ms a body, and --bodies 10**11 ran for
#: ever before the first body was measured.
MAX_BODIES = 100_000


@dataclass(frozen=True)
class SweepConfig:
    """What a sweep measures."""

    bodies: int
    seed: int = 0
    methods: tuple[str, ...] = METHODS
    speeds: tuple[str, ...] = ("slow",)
    """Speed names (``slow``, ``medium``); unused in geometric mode."""
    geometric: bool = False
    strokes: int = 5
    """Strokes per physics session (the demo's 5)."""
    family: str = "anny"
    """What is drawn: ``anny`` bodies or ``mannequin`` variations (see ``draw``)."""
    mannequin: bool = True
    """Also measure the demo's mannequin (row ``body_id = mannequin``)."""
    cache_meshes: bool = True
    """Keep each built body mesh in ``DIR/meshes`` (rebuilt bodies load from there)."""
    subdivisions: int = SUBDIVISIONS
    """Loop subdivisions of each ANNY body (:func:`backstroke.bodies.smooth_body`; 0: the
    raw mesh)."""
    force_n: float | None = ForceLoopConfig.setpoint_n
    """Contact force every physics session holds along the tool's z (N), with the demo's
    force loop on its 3 N/mm soft tissue; None: the position-only stroke on the rigid skin.
    Unused in geometric mode."""

    def __post_init__(self) -> None:
        if not 0 <= self.bodies <= MAX_BODIES:
            raise InputError(
                f"--bodies must be in 0..{MAX_BODIES:,}, got {self.bodies:,} (a sweep draws "
                "every body up front; grow it in steps, the rows already run are kept)"
            )
        if not self.methods:
            raise InputError("no method to run")
        for what, names in (("method", self.methods), ("speed", self.speeds)):
            twice = sorted({n for n in names if list(names).count(n) > 1})
            if twice:
                raise InputError(f"{what} {twice[0]!r} is listed twice; list each once")
        for m in self.methods:
            if m not in METHODS:
                raise InputError(f"unknown method {m!r}; this build has {', '.join(METHODS)}")
        for s in self.speeds:
            if s not in SPEEDS_MPS:
                raise InputError(f"unknown speed {s!r}; choose from {', '.join(SPEEDS_MPS)}")
        if not self.geometric and not self.speeds:
            raise InputError("no speed to run")
        if self.family not in FAMILIES:
            raise InputError(
                f"unknown body family {self.family!r}; choose from {', '.join(FAMILIES)}"
            )
        if self.strokes < 1:
            raise InputError(f"strokes must be >= 1, got {self.strokes}")
        check_subdivisions(self.subdivisions)
        if self.force_n is not None:
            ForceLoopConfig(setpoint_n=self.force_n)  # InputError: a set point it refuses

    @property
    def session_force_n(self) -> float | None:
        """The force the sessions hold: ``force_n`` in physics mode, None in geometric."""
        return None if self.geometric else self.force_n

    @property
    def mode(self) -> str:
        return "geometric" if self.geometric else "physics"

    def runs(self) -> list[tuple[str, str]]:
        speeds = ("",) if self.geometric else self.speeds
        return [(m, s) for m in self.methods for s in speeds]


@dataclass(frozen=True)
class SweepRun:
    """What one invocation did."""

    rows: list[dict[str, Any]]
    """Every row of the directory, sorted."""
    tasks_run: int
    """Bodies measured in this invocation (the rest were already written)."""
    elapsed_s: float
    executor: str
    workers: int

    @property
    def bodies_per_minute(self) -> float:
        return 60.0 * self.tasks_run / self.elapsed_s if self.elapsed_s > 0 else 0.0


def plan_tasks(cfg: SweepConfig, store: SweepStore) -> list[Task]:
    """The tasks still to run (rows already final are skipped)."""
    cache = str(store.dir / "meshes") if cfg.cache_meshes else None
    draws: list[Any] = ([None] if cfg.mannequin else []) + list(
        draw_population(cfg.bodies, cfg.seed, cfg.family)
    )
    tasks = []
    for d in draws:
        probe = Task(draw=d, mode=cfg.mode, runs=(), seed=cfg.seed, strokes=cfg.strokes)
        todo = tuple(
            (m, s)
            for m, s in cfg.runs()
            if not store.done(
                row_key({"body_id": probe.body_id, "mode": cfg.mode, "method": m, "speed": s})
            )
        )
        if todo:
            tasks.append(
                Task(
                    draw=d,
                    mode=cfg.mode,
                    runs=todo,
                    seed=cfg.seed,
                    strokes=cfg.strokes,
                    cache_dir=cache,
                    subdivisions=cfg.subdivisions,
                    force_n=cfg.session_force_n,
                )
            )
    return tasks


def run_sweep(
    cfg: SweepConfig,
    out_dir: str | os.PathLike[str],
    executor: Executor | None = None,
    progress: bool = False,
) -> SweepRun:
    """Runs (or resumes) the sweep ``cfg`` in ``out_dir`` and writes its summary and plots."""
    executor = executor or LocalExecutor()
    store = SweepStore(
        out_dir,
        cfg.seed,
        cfg.strokes,
        cfg.family,
        cfg.subdivisions,
        cfg.session_force_n,
        physics=not cfg.geometric,
    )
    tasks = plan_tasks(cfg, store)
    if cfg.family == "anny" and any(t.draw is not None for t in tasks):
        _require_anny()
    from tqdm import tqdm

    bar = tqdm(total=len(tasks), unit="body", desc=f"population ({cfg.mode})", disable=not progress)
    refused = 0

    def on_done(rows: list[dict[str, Any]]) -> None:
        nonlocal refused
        store.add(rows)
        refused += sum(r["status"] != "ok" for r in rows)
        bar.update(1)
        bar.set_postfix(refused=refused, refresh=False)

    t0 = time.perf_counter()
    try:
        executor.run(tasks, on_done)
    finally:
        bar.close()
        elapsed = time.perf_counter() - t0
        store.finish()
    rows = store.sorted_rows()
    out = Path(out_dir)
    (out / "summary.md").write_text(summary_markdown(rows))
    (out / "summary.json").write_text(json.dumps(summary_json(rows), indent=2) + "\n")
    write_plots(rows, out)
    run = SweepRun(rows, len(tasks), elapsed, executor.name, executor.workers)
    _log_run(out, cfg, run)
    return run


def _require_anny() -> None:
    """A missing body model is one refusal for the whole sweep, not a refused row per body."""
    from ..bodies.anny import model_path

    model_path()  # InputError naming the install command when the anny data is missing
    try:
        import body_models.anny.numpy  # noqa: F401
    except ImportError as e:
        raise InputError(
            f"ANNY bodies need body-models ({e}); install it with: pip install "
            "'backstroke[anny]' && pip install --no-deps anny (or draw --family mannequin)"
        ) from None


def _log_run(out: Path, cfg: SweepConfig, run: SweepRun) -> None:
    """Appends this invocation's speed to ``runs.jsonl`` (with the machine's load)."""
    try:
        load = list(os.getloadavg())
    except OSError:
        load = []
    entry = {
        "mode": cfg.mode,
        "methods": list(cfg.methods),
        "speeds": [] if cfg.geometric else list(cfg.speeds),
        "executor": run.executor,
        "workers": run.workers,
        "bodies_run": run.tasks_run,
        "elapsed_s": round(run.elapsed_s, 3),
        "bodies_per_minute": round(run.bodies_per_minute, 3),
        "loadavg": load,
        "finished_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
    }
    with (out / "runs.jsonl").open("a") as f:
        f.write(json.dumps(entry) + "\n")


def methods_arg(text: str | None) -> tuple[str, ...]:
    """``--methods a,b`` → names (default: every method of this build)."""
    return METHODS if not text else tuple(comma_items(text, "--methods"))


def speeds_arg(text: str) -> tuple[str, ...]:
    """``--speeds slow,medium`` → names (an empty item refused)."""
    return tuple(comma_items(text, "--speeds"))
