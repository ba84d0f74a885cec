"""Population sweeps: drawing, rows, resume, executors (local processes and a real local Ray)."""

from __future__ import annotations

import csv
import json
import math
from dataclasses import replace
from pathlib import Path
from typing import Any

import pytest

from backstroke.cli import main
from backstroke.errors import InputError
from backstroke.plan import METHODS
from backstroke.population import (
    LocalExecutor,
    RayExecutor,
    SweepConfig,
    Task,
    draw_body,
    draw_population,
    run_sweep,
    run_task,
)
from backstroke.population.draw import ADULT_AGE, PHENOTYPE_KEYS, POSTURES, BodyDraw
from backstroke.population.run import ROW_FIELDS, TIMING_FIELDS
from backstroke.population.store import SweepStore

#: A small geometric sweep of mannequin variations (no body model needed; ~1 s per body).
SMALL = SweepConfig(
    bodies=2, seed=5, geometric=True, family="mannequin", methods=("cubic", "linear")
)


def numbers(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Rows without the machine-dependent columns, NaN made comparable."""
    out = []
    for r in rows:
        out.append(
            {
                k: ("nan" if isinstance(v, float) and math.isnan(v) else v)
                for k, v in r.items()
                if k not in TIMING_FIELDS
            }
        )
    return out


def test_draw_is_per_body_and_adult() -> None:
    bodies = draw_population(40, seed=3)
    assert [b.index for b in bodies] == list(range(40))
    assert draw_population(10, seed=3) == bodies[:10]  # body i does not depend on N
    assert draw_body(3, 17) == bodies[17]
    assert draw_population(5, seed=4) != bodies[:5]
    for b in bodies:
        assert set(b.phenotype) == set(PHENOTYPE_KEYS)
        assert all(0.0 <= v <= 1.0 for v in b.phenotype.values())
        assert b.phenotype["age"] >= ADULT_AGE
        assert b.posture in POSTURES
        assert b.phenotype["gender"] <= 0.2 or b.phenotype["gender"] >= 0.8
        assert b.spec.startswith("anny:gender=") and b.spec.endswith(f"posture={b.posture}")
    assert len({b.seed for b in bodies}) == 40
    assert {b.posture for b in bodies} == set(POSTURES)
    with pytest.raises(InputError):
        draw_population(-1, seed=0)
    with pytest.raises(InputError, match="family"):
        draw_body(0, 0, family="robot")


def test_refused_body_is_a_row_not_a_crash() -> None:
    bad = BodyDraw(0, {}, "seated", 1, "mannequin", {"lean_rad": 1.2})  # leans 69°
    rows = run_task(Task(draw=bad, mode="geometric", runs=(("cubic", ""), ("linear", "")), seed=0))
    assert [r["status"] for r in rows] == ["refused", "refused"]
    assert "lean_rad" in rows[0]["error"]
    assert math.isnan(rows[0]["theta_mean_deg"])


def test_sweep_rows_resume_and_workers(tmp_path: Path) -> None:
    serial = run_sweep(SMALL, tmp_path / "serial", LocalExecutor(1))
    assert serial.tasks_run == 3  # the mannequin and 2 bodies
    rows = serial.rows
    assert len(rows) == 3 * 2
    assert all(r["status"] == "ok" for r in rows)
    man = [r for r in rows if r["body_id"] == "mannequin"]
    assert [r["method"] for r in man] == ["cubic", "linear"]
    # the demo's numbers: the cubic stroke follows the back, the chord does not
    for r in rows:
        if r["method"] == "cubic":
            assert r["theta_mean_deg"] < 1.5 and r["theta_max_deg"] < 4.0
        else:
            assert r["theta_mean_deg"] > 2.0
    for name in ("population.csv", "population.json", "summary.md", "summary.json", "runs.jsonl"):
        assert (tmp_path / "serial" / name).exists()
    assert (tmp_path / "serial" / "theta_mean.png").stat().st_size > 1000
    doc = json.loads((tmp_path / "serial" / "population.json").read_text())
    assert len(doc) == 6 and doc[0]["force_mean_n"] is None

    # two processes: the same numbers
    pooled = run_sweep(SMALL, tmp_path / "pooled", LocalExecutor(2))
    assert numbers(pooled.rows) == numbers(rows)

    # resume: nothing left to do, then a grown sweep only runs the new body
    again = run_sweep(SMALL, tmp_path / "serial", LocalExecutor(1))
    assert again.tasks_run == 0 and numbers(again.rows) == numbers(rows)

    grown = run_sweep(replace(SMALL, bodies=3), tmp_path / "serial", LocalExecutor(1))
    assert grown.tasks_run == 1
    assert numbers(grown.rows[:6]) == numbers(rows)

    # a kill mid-write: a cut line and a missing body are measured again, nothing else
    path = tmp_path / "pooled" / "population.csv"
    lines = path.read_text().splitlines(keepends=True)
    path.write_text("".join(lines[:-2]) + lines[-2][:30])
    store = SweepStore(tmp_path / "pooled", SMALL.seed, SMALL.strokes, SMALL.family)
    store.add([dict(rows[-1], theta_mean_deg=99.0)])  # appended after the cut line
    assert path.read_text().count("\nbody_0001,1,") == 1  # on a line of its own
    resumed = run_sweep(SMALL, tmp_path / "pooled", LocalExecutor(1))
    assert resumed.tasks_run == 1
    assert numbers(resumed.rows)[:-1] == numbers(rows)[:-1]
    assert resumed.rows[-1]["theta_mean_deg"] == 99.0  # a final row is never redone
    with path.open() as f:
        assert len(list(csv.DictReader(f))) == 6

    with pytest.raises(InputError, match="seed"):
        run_sweep(replace(SMALL, seed=6), tmp_path / "serial", LocalExecutor(1))


def test_ray_gives_the_local_numbers(tmp_path: Path) -> None:
    ray = pytest.importorskip("ray")
    local = run_sweep(SMALL, tmp_path / "local", LocalExecutor(1))
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False, configure_logging=False)
    try:
        on_ray = run_sweep(SMALL, tmp_path / "ray", RayExecutor(None))
    finally:
        ray.shutdown()
    assert on_ray.executor == "ray" and on_ray.tasks_run == 3
    assert numbers(on_ray.rows) == numbers(local.rows)


def test_cli(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "cli"
    args = ["population", "--bodies", "1", "--seed", "5", "--geometric", "--family", "mannequin"]
    assert main([*args, "--methods", "cubic", "--workers", "1", "--quiet", "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "| geometric | cubic |" in text and "bodies/min" in text
    with (out / "population.csv").open() as f:
        assert [r["body_id"] for r in csv.DictReader(f)] == ["mannequin", "body_0000"]
    assert main([*args, "--methods", "spline", "--out", str(out)]) == 2
    assert "unknown method 'spline'" in capsys.readouterr().err
    assert main([*args, "--speeds", "fast", "--out", str(out)]) == 2
    assert main([*args, "--seed", "9", "--quiet", "--out", str(out)]) == 2
    assert "seed" in capsys.readouterr().err


def test_default_methods_are_the_builds() -> None:
    assert SweepConfig(bodies=1).methods == METHODS


def test_force_is_recorded_and_checked(tmp_path: Path) -> None:
    # a set point the force loop refuses is refused before any body is drawn
    with pytest.raises(InputError, match="set-point ceiling"):
        SweepConfig(bodies=1, force_n=9.0)
    assert SweepConfig(bodies=1).force_n == 2.0  # the demo's set point
    # geometric rows hold no force, whatever force_n says; physics records it
    assert replace(SMALL, force_n=3.0).session_force_n is None
    assert SweepConfig(bodies=1, force_n=3.0).session_force_n == 3.0
    SweepStore(tmp_path, 0, 1, "anny", 2)  # geometric: no force recorded
    assert "force_n" not in json.loads((tmp_path / "sweep.json").read_text())
    SweepStore(tmp_path, 0, 1, "anny", 2, 2.0, physics=True)  # the first physics rows' force
    assert json.loads((tmp_path / "sweep.json").read_text())["force_n"] == 2.0
    with pytest.raises(InputError, match="force_n = 2.0, not None"):
        SweepStore(tmp_path, 0, 1, "anny", 2, None, physics=True)
    SweepStore(tmp_path, 0, 1, "anny", 2)  # geometric rows beside them are fine
    # physics rows from before the force was recorded held position-only sessions
    old = tmp_path / "old"
    old.mkdir()
    (old / "sweep.json").write_text(json.dumps({"seed": 0, "strokes": 1, "family": "anny"}))
    row = {k: "" for k in ROW_FIELDS} | {"body_id": "mannequin", "index": "-1", "mode": "physics"}
    row |= {"method": "cubic", "speed": "slow", "status": "ok", "seed": "0", "strokes_done": "1"}
    (old / "population.csv").write_text(
        ",".join(ROW_FIELDS) + "\n" + ",".join(row[k] for k in ROW_FIELDS) + "\n"
    )
    SweepStore(old, 0, 1, "anny", 0, None, physics=True)
    with pytest.raises(InputError, match="force_n = None, not 2.0"):
        SweepStore(old, 0, 1, "anny", 0, 2.0, physics=True)


def test_cli_force_flags(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    argv = ["population", "--bodies", "0", "--methods", "linear", "--out", str(tmp_path)]
    assert main([*argv, "--force-n", "7"]) == 2
    assert "set-point ceiling" in capsys.readouterr().err
    assert main([*argv, "--force-n", "-1"]) == 2
    capsys.readouterr()


@pytest.mark.slow
@pytest.mark.parametrize("force_n", [2.0, None])
def test_physics_row_is_the_demo_session(tmp_path: Path, force_n: float | None) -> None:
    from backstroke.population.subjects import force_session
    from backstroke.sim.evaluate import evaluate_session
    from backstroke.sim.scene import SceneConfig
    from backstroke.sim.session import SessionConfig, run_session

    cfg = SweepConfig(bodies=0, seed=0, methods=("cubic",), strokes=1, force_n=force_n)
    rows = run_sweep(cfg, tmp_path, LocalExecutor(1)).rows
    session = SessionConfig(
        method="cubic", strokes=1, seed=0, **force_session(SceneConfig(), force_n)
    )
    m = evaluate_session(run_session(session))
    assert rows[0]["theta_mean_deg"] == m.theta_error_mean_deg
    assert rows[0]["force_max_n"] == m.contact_force_max_n
    assert rows[0]["strokes_done"] == 1 and not rows[0]["stopped"]
    if force_n is not None:  # the demo's loop holds the set point on the mannequin
        assert abs(rows[0]["force_mean_n"] - force_n) < 0.2


def test_shipped_samples_sweep(tmp_path: Path) -> None:
    cfg = SweepConfig(bodies=2, seed=1, geometric=True, family="samples", mannequin=False)
    rows = run_sweep(cfg, tmp_path, LocalExecutor(1)).rows
    assert list(dict.fromkeys(r["body"] for r in rows)) == [
        f"sample:{n}" for n in __import__("backstroke.bodies").bodies.list_samples()[:2]
    ]
    assert all(r["status"] == "ok" and r["family"] == "samples" for r in rows)
    by = {(r["body_id"], r["method"]): r for r in rows}
    for b in ("body_0000", "body_0001"):
        # on a real back the chord is worse than the fitted stroke, as on the mannequin
        assert by[(b, "linear")]["theta_mean_deg"] > by[(b, "cubic")]["theta_mean_deg"]
        assert 0.0 < by[(b, "cubic")]["theta_mean_deg"] < 5.0
        assert 0.0 <= by[(b, "cubic")]["gender"] <= 1.0
    with pytest.raises(InputError, match="shipped sample bodies"):
        run_sweep(SweepConfig(bodies=99, geometric=True, family="samples"), tmp_path / "x")


def test_anny_bodies_and_mesh_cache(tmp_path: Path) -> None:
    import importlib.util

    if importlib.util.find_spec("anny") is None or importlib.util.find_spec("body_models") is None:
        pytest.skip("ANNY's data needs: pip install --no-deps anny (as .ci/run does)")
    cfg = SweepConfig(bodies=1, seed=2, geometric=True, mannequin=False, methods=("cubic",))
    first = run_sweep(cfg, tmp_path / "a", LocalExecutor(1)).rows
    assert first[0]["status"] == "ok", first[0]["error"]
    assert first[0]["body"].startswith("anny:gender=")
    meshes = tmp_path / "a" / "meshes"
    raw, smooth = meshes / "body_0000.npz", meshes / "body_0000.loop2.npz"
    assert raw.exists() and smooth.exists()  # as built, and refined by two Loop levels
    # a second sweep reading the cached smooth mesh measures the same numbers, and a third
    # refining the cached raw one again does too (the refinement is deterministic)
    for name, files in (("b", (raw, smooth)), ("c", (raw,))):
        (tmp_path / name / "meshes").mkdir(parents=True)
        for f in files:
            (tmp_path / name / "meshes" / f.name).write_bytes(f.read_bytes())
        again = run_sweep(cfg, tmp_path / name, LocalExecutor(1)).rows
        assert numbers(again) == numbers(first)
    # a sweep directory keeps its level: resuming it on raw meshes is refused
    with pytest.raises(InputError, match="subdivisions = 2, not 0"):
        run_sweep(replace(cfg, subdivisions=0), tmp_path / "a", LocalExecutor(1))


@pytest.mark.slow
def test_physics_on_a_body_agrees_with_geometric(tmp_path: Path) -> None:
    base = SweepConfig(bodies=1, seed=0, family="samples", methods=("cubic",), strokes=1)

    run_sweep(base, tmp_path, LocalExecutor(1))
    rows = run_sweep(replace(base, geometric=True), tmp_path, LocalExecutor(1)).rows
    by = {(r["body_id"], r["mode"]): r for r in rows}
    for body in ("mannequin", "body_0000"):
        phys, geo = by[(body, "physics")], by[(body, "geometric")]
        assert phys["status"] == "ok" and not phys["stopped"] and phys["strokes_done"] == 1
        assert 1.0 < phys["force_mean_n"] < 10.0
        assert abs(phys["theta_mean_deg"] - geo["theta_mean_deg"]) < 0.5
    assert "Geometric vs full physics" in (tmp_path / "summary.md").read_text()


def test_missing_body_model_is_one_refusal(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    import importlib.util

    real = importlib.util.find_spec
    monkeypatch.setattr(
        importlib.util, "find_spec", lambda name, *a: None if name == "anny" else real(name, *a)
    )
    argv = ["population", "--bodies", "3", "--geometric", "--quiet", "--out", str(tmp_path)]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "pip install --no-deps anny" in err[0]
    assert not (tmp_path / "population.csv").exists()  # nothing ran
