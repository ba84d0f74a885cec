"""Hostile input to the command line: every input-caused failure ends with exit 2 and one
line on stderr naming the problem, never exit 3 ("internal error"), a traceback, argparse's
usage block, or an attempt to allocate what the input claims (issue 13, parts 4, 6, 8)."""

from __future__ import annotations

import functools
import sqlite3
from pathlib import Path

import numpy as np
import pytest
from _cli import refused
from PIL import Image

import backstroke
from backstroke.depth_io import MAX_FRAME_PIXELS, load_depth
from backstroke.errors import InputError


@pytest.fixture(scope="module")
def cam(tmp_path_factory: pytest.TempPathFactory) -> Path:
    d = tmp_path_factory.mktemp("cam")
    sample = backstroke.load_sample()
    sample.intrinsics.save(d / "cam.json")
    np.save(d / "depth.npy", sample.depth)
    return d


_refused = functools.partial(refused, after_notices=True)


def _plan(cam: Path, depth: Path | str, *extra: str) -> list[str]:
    return [
        "plan",
        str(depth),
        "--intrinsics",
        str(cam / "cam.json"),
        "--start",
        "456,111",
        "--end",
        "456,315",
        *extra,
    ]


def _npy_header(path: Path, shape: tuple[int, ...], descr: str = "<u2") -> None:
    header = f"{{'descr': '{descr}', 'fortran_order': False, 'shape': {shape}, }}"
    header += " " * (117 - len(header)) + "\n"
    path.write_bytes(b"\x93NUMPY\x01\x00" + len(header).to_bytes(2, "little") + header.encode())


def test_npy_files_that_claim_too_much_or_nothing_are_refused(
    cam: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    _npy_header(tmp_path / "huge.npy", (200000, 200000))
    _refused(capsys, _plan(cam, tmp_path / "huge.npy"), "200000x200000")
    np.save(tmp_path / "empty.npy", np.zeros((0, 0), np.uint16))
    _refused(capsys, _plan(cam, tmp_path / "empty.npy"), "holds no pixels")
    (tmp_path / "zero.npy").write_bytes(b"")
    _refused(capsys, _plan(cam, tmp_path / "zero.npy"), "not a readable .npy")
    _npy_header(tmp_path / "short.npy", (480, 848))
    _refused(capsys, _plan(cam, tmp_path / "short.npy"), "not a readable .npy")


def test_a_png_decompression_bomb_is_refused_before_decoding(
    cam: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    side = int(np.sqrt(MAX_FRAME_PIXELS)) + 64
    Image.new("I;16", (side, side)).save(tmp_path / "bomb.png")
    _refused(capsys, _plan(cam, tmp_path / "bomb.png"), f"{side}x{side}")


def test_big_endian_frames_are_read_by_converting(tmp_path: Path) -> None:
    depth = np.arange(12, dtype=">u2").reshape(3, 4)
    np.save(tmp_path / "be.npy", depth)
    got = load_depth(tmp_path / "be.npy")
    assert got.dtype == np.uint16 and got.dtype.isnative
    np.testing.assert_array_equal(got, depth)
    np.save(tmp_path / "bef.npy", depth.astype(">f4") / 1000)
    assert load_depth(tmp_path / "bef.npy").dtype == np.float32
    np.save(tmp_path / "i4.npy", depth.astype("<i4"))
    with pytest.raises(InputError, match="dtype int32"):
        load_depth(tmp_path / "i4.npy")


def test_deeply_nested_json_is_one_line(
    cam: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    deep = tmp_path / "deep.json"
    deep.write_text("[" * 100000 + "]" * 100000)
    argv = ["plan", str(cam / "depth.npy"), "--intrinsics", str(deep)]
    _refused(capsys, [*argv, "--start", "456,111", "--end", "456,315"], "nested too deeply")
    _refused(capsys, [*_plan(cam, cam / "depth.npy"), "--extrinsics", str(deep)], "too deeply")


@pytest.mark.parametrize(
    ("argv", "match"),
    [
        (["plan", "--sample", "--band", "1e20"], "--band: expected a whole number"),
        (["plan", "--sample", "--band", str(10**20)], "at most 2**63 - 1"),
        (["plan", "--sample", "--bogus"], "unrecognized arguments: --bogus"),
        (["plan", "--sample", "--method", "quintic"], "invalid choice: 'quintic'"),
        (["nosuch"], "invalid choice: 'nosuch'"),
        (["study", "schedule", "--participant", "P1", "--seed", str(2**63)], "--seed"),
        (["study", "schedule", "--seed", "1"], "required: --participant"),
        (["study", "run", "--participant", "P1", "--dry-run", "--port", "70000"], "65535"),
        (["demo", "--calibration-error-mm", "1e9"], "--calibration-error-mm"),
        (["demo", "--calibration-error-deg", "1e9"], "--calibration-error-deg"),
        (["demo", "--breathing", "--breath-amplitude-mm", "40"], "got 40 mm"),
        (["plan", "--sample", "--step-mm", "1e300"], "step_m = 1e297 is invalid"),
        (["demo", "--strokes", "0", "--duration", "1e9"], "--duration: expected a number in (0"),
        (["demo", "--strokes", str(10**9)], "--strokes: expected a whole number in [0, 1000]"),
        (["demo", "--plan-frames", "0"], "--plan-frames: expected a whole number in [1, 120]"),
        (["plan", "--sample", "--average", "2"], "apply to a RealSense recording"),
        (["study", "run", "--participant", "P1", "--dry-run", "--stroke-s", "1e300"], "600"),
    ],
)
def test_bad_flags_are_one_line_exit_2(
    argv: list[str], match: str, capsys: pytest.CaptureFixture[str]
) -> None:
    line = _refused(capsys, argv, match)
    assert len(line) < 240, line


def test_a_negative_pixel_parses_and_is_refused_as_outside(
    cam: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    argv = _plan(cam, cam / "depth.npy")
    argv[argv.index("456,111")] = "-5,0"
    _refused(capsys, argv, "start pixel (-5, 0) lies outside")


def test_a_foreign_sqlite_file_is_refused_by_schedule_and_run(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    db = tmp_path / "foreign.sqlite"
    with sqlite3.connect(db) as con:
        con.execute("CREATE TABLE responses (id INTEGER PRIMARY KEY, what TEXT)")
    schedule = ["study", "schedule", "--participant", "P1", "--seed", "3", "--db", str(db)]
    _refused(capsys, schedule, "not a backstroke study file")
    run = ["study", "run", "--participant", "P1", "--dry-run", "--db", str(db), "--no-browser"]
    _refused(capsys, run, "not a backstroke study file")
    _refused(capsys, ["study", "analyse", str(db), "--out", str(tmp_path / "o")], "not a")


def test_study_files_are_marked_and_newer_or_foreign_ones_left_untouched(tmp_path: Path) -> None:
    from backstroke.study.storage import APPLICATION_ID, SCHEMA_VERSION, StudyStorage

    ours = tmp_path / "ours.sqlite"
    StudyStorage(ours).close()
    with sqlite3.connect(ours) as con:
        assert con.execute("PRAGMA application_id").fetchone()[0] == APPLICATION_ID
        assert con.execute("PRAGMA user_version").fetchone()[0] == SCHEMA_VERSION
        con.execute(f"PRAGMA user_version={SCHEMA_VERSION + 1}")
    with pytest.raises(InputError, match="newer than this backstroke reads"):
        StudyStorage(ours)
    other = tmp_path / "other.sqlite"
    with sqlite3.connect(other) as con:
        con.execute("PRAGMA application_id=1234")
    before = other.read_bytes()
    with pytest.raises(InputError, match="another application"):
        StudyStorage(other)
    assert other.read_bytes() == before  # not switched to WAL, no tables added
    # A file written before the id was set (same tables, meta schema 1) is adopted.
    legacy = tmp_path / "legacy.sqlite"
    StudyStorage(legacy).close()
    with sqlite3.connect(legacy) as con:
        con.execute("PRAGMA application_id=0")
        con.execute("PRAGMA user_version=0")
    StudyStorage(legacy).close()
    with sqlite3.connect(legacy) as con:
        assert con.execute("PRAGMA application_id").fetchone()[0] == APPLICATION_ID


def test_extrinsics_in_millimetres_are_one_line(
    cam: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    T = np.eye(4)
    T[:3, 3] = [300.0, -200.0, 500.0]
    save = tmp_path / "mm.json"
    backstroke.save_transform(save, T)
    argv = [*_plan(cam, cam / "depth.npy"), "--extrinsics", str(save)]
    _refused(capsys, argv, "616.4 m long, more than the 10 m")


def test_a_trajectory_slower_than_1mm_s_is_refused(capsys: pytest.CaptureFixture[str]) -> None:
    # 0.1 mm/s wrote 1.33 million points (a 707 MB JSON) in 81 s
    argv = ["plan", "--sample", "--ik", "--trajectory", "t.json", "--speed", "0.0001"]
    _refused(capsys, argv, "--speed 0.0001 m/s is outside [0.001, 0.25] m/s")


def test_python_dash_m_runs_the_command() -> None:
    import subprocess
    import sys

    out = subprocess.run(
        [sys.executable, "-m", "backstroke", "--version"], capture_output=True, text=True
    )
    assert out.returncode == 0 and out.stdout.startswith("backstroke "), out
