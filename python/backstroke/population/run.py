"""One task of a sweep: build one body, measure it for every (method, speed) asked, one row
each. A body the pipeline refuses (a :class:`BackstrokeError`: a bad mesh, out of reach, no
trustworthy fit, a clearance violation) becomes rows with ``status = "refused"`` and the reason;
an unexpected exception becomes ``status = "error"`` rows (retried on resume). Never raises."""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any

from ..bodies.smooth import SUBDIVISIONS
from ..errors import BackstrokeError
from ..sim.timing import SPEEDS_MPS
from .draw import PHENOTYPE_KEYS, BodyDraw
from .measure import Measurement

__all__ = ["MANNEQUIN_ID", "ROW_FIELDS", "Task", "row_key", "run_task"]

#: The demo's mannequin's id in a sweep's rows.
MANNEQUIN_ID = "mannequin"

#: Columns of ``population.csv``, in order.
ROW_FIELDS: tuple[str, ...] = (
    "body_id",
    "index",
    "body",
    "family",
    "mode",
    "method",
    "speed",
    "status",
    "error",
    *PHENOTYPE_KEYS,
    "posture",
    "seed",
    "theta_mean_deg",
    "theta_max_deg",
    "force_mean_n",
    "force_max_n",
    "gap_rms_mm",
    "gap_max_mm",
    "stopped",
    "stop_reason",
    "strokes_done",
    "fit_rms_mm",
    "samples",
    "wall_s",
)
#: Columns that depend on the machine, not on the seed (left out when runs are compared).
TIMING_FIELDS: tuple[str, ...] = ("wall_s",)


def row_key(row: dict[str, Any]) -> tuple[str, str, str, str]:
    """What identifies a row: (body_id, mode, method, speed)."""
    return (str(row["body_id"]), str(row["mode"]), str(row["method"]), str(row["speed"]))


@dataclass(frozen=True)
class Task:
    """Measure one body: ``draw`` (None: the demo's mannequin) for every (method, speed)."""

    draw: BodyDraw | None
    mode: str
    """``geometric`` or ``physics``."""
    runs: tuple[tuple[str, str], ...]
    """(method, speed name) pairs; the speed is ``""`` in geometric mode."""
    seed: int
    """The sweep's seed (the mannequin's noise seed; a drawn body carries its own)."""
    strokes: int = 5
    cache_dir: str | None = None
    """Where built body meshes are cached (None: no cache)."""
    subdivisions: int = SUBDIVISIONS
    """Loop subdivisions of a drawn ANNY body's mesh (:func:`backstroke.bodies.smooth_body`)."""
    force_n: float | None = None
    """Contact force the physics sessions hold (N, the demo's force loop); None: position only."""
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def body_id(self) -> str:
        return MANNEQUIN_ID if self.draw is None else self.draw.body_id

    @property
    def noise_seed(self) -> int:
        return self.seed if self.draw is None else self.draw.seed

    def base_row(self) -> dict[str, Any]:
        d = self.draw
        row: dict[str, Any] = {
            "body_id": self.body_id,
            "index": -1 if d is None else d.index,
            "body": MANNEQUIN_ID if d is None else d.spec,
            "family": "mannequin" if d is None else d.family,
            "mode": self.mode,
            "posture": "seated" if d is None else d.posture,
            "seed": self.noise_seed,
        }
        for k in PHENOTYPE_KEYS:
            row[k] = math.nan if d is None else d.phenotype.get(k, math.nan)
        return row


def _subject(task: Task) -> Any:
    if task.draw is None:
        from .subjects import MannequinSubject

        return MannequinSubject()
    if task.draw.family == "mannequin":
        from ..sim.back import BackSurface
        from ..sim.scene import SceneConfig
        from .subjects import MannequinSubject

        shape: dict[str, Any] = dict(task.draw.shape)
        return MannequinSubject(SceneConfig(back=BackSurface(**shape)))
    from .bodies import BodySubject, cached_body

    return BodySubject(cached_body(task.draw, task.cache_dir, task.subdivisions))


def _one_line(e: BaseException) -> str:
    return " ".join(str(e).split()) or type(e).__name__


def run_task(task: Task) -> list[dict[str, Any]]:
    """The rows of one task (see the module doc), in ``task.runs`` order."""
    rows: list[dict[str, Any]] = []
    t0 = time.perf_counter()
    try:
        subject = _subject(task)
        build_error: tuple[str, str] | None = None
    except BackstrokeError as e:
        build_error = ("refused", _one_line(e))
    except Exception as e:  # a bug or a missing dependency: recorded, retried on resume
        build_error = ("error", f"{type(e).__name__}: {_one_line(e)}")
    build_s = time.perf_counter() - t0
    for method, speed in task.runs:
        row = task.base_row() | {"method": method, "speed": speed}
        t1 = time.perf_counter()
        status, error, measured = "ok", "", None
        if build_error is not None:
            status, error = build_error
        else:
            try:
                if task.mode == "geometric":
                    measured = subject.geometric(method, task.noise_seed)
                else:
                    measured = subject.physics(
                        method, SPEEDS_MPS[speed], task.noise_seed, task.strokes, task.force_n
                    )
            except BackstrokeError as e:
                status, error = "refused", _one_line(e)
            except Exception as e:
                status, error = "error", f"{type(e).__name__}: {_one_line(e)}"
        row |= (measured or Measurement(math.nan, math.nan)).to_row()
        row |= {"status": status, "error": error}
        row["wall_s"] = time.perf_counter() - t1 + build_s / max(len(task.runs), 1)
        rows.append({k: row.get(k, "") for k in ROW_FIELDS})
    return rows
