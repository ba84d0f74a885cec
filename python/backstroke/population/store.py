"""A sweep's directory: rows written as they finish, read back to resume.

``population.csv`` gets one line per row the moment its task finishes (flushed and fsynced), so
a killed sweep loses at most the tasks that were running; ``population.json`` is rewritten
(atomically) after every task; ``sweep.json`` records the seed, the stroke count, the body
family and the bodies' Loop subdivisions the rows were measured with, and — written with the
first physics rows, never by a geometric run — the physics sessions' contact force (``force_n``,
null: position only); a directory from before these were recorded measured raw meshes (0) and
position-only physics rows (null). A resume with other values is refused. At the end of a
run both files are rewritten sorted (bodies in index order, the mannequin first), so the same
sweep gives the same files whichever executor ran it and in which order tasks finished. Floats
are written with full precision (``repr``): a resumed sweep's numbers equal a fresh one's exactly.
"""

from __future__ import annotations

import csv
import json
import math
import os
from pathlib import Path
from typing import Any

from ..bodies.smooth import SUBDIVISIONS
from ..errors import InputError
from .run import ROW_FIELDS, row_key

__all__ = ["SweepStore"]

_INT_FIELDS = frozenset({"index", "seed", "strokes_done", "samples"})
_BOOL_FIELDS = frozenset({"stopped"})
_STR_FIELDS = frozenset(
    {
        "body_id",
        "body",
        "family",
        "mode",
        "method",
        "speed",
        "status",
        "error",
        "posture",
        "stop_reason",
    }
)
#: Rows with these statuses are final; ``error`` rows (a crash, not a refusal) are retried.
FINAL_STATUSES = frozenset({"ok", "refused"})


def _cell(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return "" if math.isnan(value) else repr(value)
    return str(value)


def _parse(field: str, text: str) -> Any:
    if field in _STR_FIELDS:
        return text
    if field in _BOOL_FIELDS:
        return text == "true"
    if field in _INT_FIELDS:
        return int(text) if text else 0
    return float(text) if text else math.nan


def _json_value(value: Any) -> Any:
    return None if isinstance(value, float) and math.isnan(value) else value


def sort_key(row: dict[str, Any]) -> tuple[int, str, str, str]:
    return (int(row["index"]), str(row["mode"]), str(row["method"]), str(row["speed"]))


class SweepStore:
    """The rows of one sweep directory (see the module doc)."""

    def __init__(
        self,
        out_dir: str | os.PathLike[str],
        seed: int,
        strokes: int,
        family: str = "anny",
        subdivisions: int = SUBDIVISIONS,
        force_n: float | None = None,
        physics: bool = False,
    ) -> None:
        """The sweep directory ``out_dir`` of these settings; ``force_n`` is the physics
        sessions' contact force (None: position only), checked and recorded on a ``physics``
        run only (geometric rows hold no force)."""
        self.dir = Path(out_dir)
        self.csv_path = self.dir / "population.csv"
        self.json_path = self.dir / "population.json"
        self.meta_path = self.dir / "sweep.json"
        try:
            self.dir.mkdir(parents=True, exist_ok=True)
        except OSError as e:
            raise InputError(f"cannot create the output directory {self.dir}: {e}") from None
        meta: dict[str, Any] = {
            "seed": seed,
            "strokes": strokes,
            "family": family,
            "subdivisions": subdivisions,
        }
        old: dict[str, Any] = {}
        if self.meta_path.exists():
            try:
                old = json.loads(self.meta_path.read_text())
            except (OSError, ValueError) as e:
                raise InputError(
                    f"{self.meta_path} is unreadable ({e}); use another --out"
                ) from None
            # a sweep from before the bodies were smoothed measured the raw meshes
            old.setdefault("subdivisions", 0)
            for k, v in meta.items():
                if old.get(k) != v:
                    raise InputError(
                        f"{self.dir} holds a sweep with {k} = {old.get(k)!r}, not {v!r}; "
                        "use the same value to resume it or another --out"
                    )
        else:
            self.meta_path.write_text(json.dumps(meta, indent=2) + "\n")
        self.rows: dict[tuple[str, str, str, str], dict[str, Any]] = {}
        if self.csv_path.exists():
            self._read()
        if physics:
            self._check_force(old, meta, force_n)

    def _check_force(
        self, old: dict[str, Any], meta: dict[str, Any], force_n: float | None
    ) -> None:
        """Refuses physics rows at another force than the directory's, and records the force
        with the first physics rows (physics rows from before it was recorded held none)."""
        if "force_n" in old:
            recorded = old["force_n"]
        elif any(r["mode"] == "physics" for r in self.rows.values()):
            recorded = None
        else:
            self.meta_path.write_text(
                json.dumps(old | meta | {"force_n": force_n}, indent=2) + "\n"
            )
            return
        if recorded != force_n:
            raise InputError(
                f"{self.dir} holds physics rows with force_n = {recorded!r}, not {force_n!r}; "
                "use the same --force-n/--force-control to resume it or another --out"
            )

    def _read(self) -> None:
        data = self.csv_path.read_bytes()
        if data and not data.endswith(b"\n"):  # a line cut short by a kill: drop it
            with self.csv_path.open("r+b") as f:
                f.truncate(data.rfind(b"\n") + 1)
        with self.csv_path.open(newline="") as f:
            reader = csv.DictReader(f)
            if reader.fieldnames is None:
                return
            missing = [c for c in ROW_FIELDS if c not in reader.fieldnames]
            if missing:
                raise InputError(
                    f"{self.csv_path} is not a population table (no column {missing[0]!r})"
                )
            for line in reader:
                if any(line.get(c) is None for c in ROW_FIELDS):
                    continue  # a line cut short by a kill
                try:
                    row = {c: _parse(c, line[c]) for c in ROW_FIELDS}
                except ValueError:
                    continue
                self.rows[row_key(row)] = row

    def done(self, key: tuple[str, str, str, str]) -> bool:
        """Whether a row for ``key`` is already final (skipped on resume)."""
        row = self.rows.get(key)
        return row is not None and row["status"] in FINAL_STATUSES

    def add(self, rows: list[dict[str, Any]]) -> None:
        """Records finished rows: appended to the CSV at once, the JSON rewritten."""
        new_file = not self.csv_path.exists() or self.csv_path.stat().st_size == 0
        with self.csv_path.open("a", newline="") as f:
            writer = csv.writer(f)
            if new_file:
                writer.writerow(ROW_FIELDS)
            for row in rows:
                writer.writerow([_cell(row[c]) for c in ROW_FIELDS])
                self.rows[row_key(row)] = dict(row)
            f.flush()
            os.fsync(f.fileno())
        self._write_json()

    def sorted_rows(self) -> list[dict[str, Any]]:
        return sorted(self.rows.values(), key=sort_key)

    def _write_json(self) -> None:
        doc = [{k: _json_value(v) for k, v in r.items()} for r in self.sorted_rows()]
        tmp = self.json_path.with_suffix(".json.tmp")
        tmp.write_text(json.dumps(doc, indent=1) + "\n")
        os.replace(tmp, self.json_path)

    def finish(self) -> None:
        """Rewrites both files sorted, one row per key (a retried row replaces its error)."""
        tmp = self.csv_path.with_suffix(".csv.tmp")
        with tmp.open("w", newline="") as f:
            writer = csv.writer(f)
            writer.writerow(ROW_FIELDS)
            for row in self.sorted_rows():
                writer.writerow([_cell(row[c]) for c in ROW_FIELDS])
        os.replace(tmp, self.csv_path)
        self._write_json()
