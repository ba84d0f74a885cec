"""``backstroke plan`` end to end: the JSON contract and one-line errors, through a subprocess
(the installed console script) and in-process for speed."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from backstroke import load_sample, plan_stroke, save_depth_png
from backstroke.cli import main
from backstroke.frames import save_transform

KEYS = {
    "method",
    "frame",
    "coefficients",
    "fit_rms_m",
    "n_points",
    "waypoints_camera",
    "tilt_rad",
    "positions",
    "poses",
}


def run_cli(capsys, *args: str) -> tuple[int, str, str]:  # type: ignore[no-untyped-def]
    code = main(list(args))
    out, err = capsys.readouterr()
    return code, out, err


def test_sample_plan_as_console_script():
    proc = subprocess.run(
        [sys.executable, "-m", "backstroke.cli", "plan", "--sample"],
        capture_output=True,
        text=True,
        check=True,
    )
    doc = json.loads(proc.stdout)
    assert KEYS - {"coefficients"} <= set(doc) and doc["method"] == "surface"
    assert doc["frame"] == "camera"
    n = len(doc["poses"])
    assert n > 200 and np.array(doc["poses"]).shape == (n, 4, 4)
    assert np.array(doc["waypoints_camera"]).shape == (n, 3) and len(doc["tilt_rad"]) == n
    assert np.array(doc["normals"]).shape == (n, 3) and len(doc["roll_rad"]) == n


def test_files_in_files_out_match_the_api(tmp_path, capsys):
    s = load_sample()
    png, npy, npy_m = tmp_path / "d.png", tmp_path / "d.npy", tmp_path / "m.npy"
    save_depth_png(png, s.depth)
    np.save(npy, s.depth)
    np.save(npy_m, s.depth.astype(np.float64) * s.intrinsics.depth_scale)
    cam = tmp_path / "cam.json"
    s.intrinsics.save(cam)
    T = np.eye(4)
    T[:3, 3] = [0.1, 0.2, 0.3]
    ext = tmp_path / "T.json"
    save_transform(ext, T)
    want = plan_stroke(
        s.depth, s.intrinsics, s.start_px, s.end_px, T_robot_camera=T, method="linear", step_m=0.002
    )
    start = ",".join(str(v) for v in s.start_px)
    end = ",".join(str(v) for v in s.end_px)
    for depth in (png, npy):
        out = tmp_path / "plan.json"
        code, _, _ = run_cli(
            capsys,
            "plan",
            str(depth),
            "--intrinsics",
            str(cam),
            "--start",
            start,
            "--end",
            end,
            "--extrinsics",
            str(ext),
            "--method",
            "linear",
            "--step-mm",
            "2",
            "--out",
            str(out),
        )
        assert code == 0
        doc = json.loads(out.read_text())
        assert doc["frame"] == "robot" and "coefficients" not in doc
        np.testing.assert_allclose(doc["poses"], want.poses, atol=1e-12)
    code, out, _ = run_cli(
        capsys, "plan", str(npy_m), "--intrinsics", str(cam), "--start", start, "--end", end
    )
    assert code == 0 and len(json.loads(out)["poses"]) > 200  # float metres work too


@pytest.mark.parametrize(
    ("make", "args", "message"),
    [
        (None, ["missing.npy"], "does not exist"),
        ("bad_dtype", [], "dtype int32"),
        ("bad_shape", [], "3-D array"),
        ("inf", [], "non-finite"),
        ("holes", [], "holds no depth at all"),
        ("good", ["--start", "9000,10"], "outside the 848x480 image"),
        ("good", ["--start", "456,111", "--end", "456,111"], "apart"),
        ("good", ["--intrinsics", "broken.json"], "not valid JSON"),
        ("good", ["--extrinsics", "mirror.json"], "reflection"),
        ("txt", [], "unsupported type .txt"),
    ],
)
def test_bad_input_is_one_line_and_non_zero(tmp_path, capsys, make, args, message):
    s = load_sample()
    cam = tmp_path / "cam.json"
    s.intrinsics.save(cam)
    (tmp_path / "broken.json").write_text("{")
    save_transform_raw = np.diag([1.0, 1.0, -1.0, 1.0]).tolist()
    (tmp_path / "mirror.json").write_text(json.dumps({"T_robot_camera": save_transform_raw}))
    depth = tmp_path / "d.npy"
    arrays = {
        "good": s.depth,
        "bad_dtype": s.depth.astype(np.int32),
        "bad_shape": s.depth[..., None],
        "inf": np.where(s.depth > 0, np.inf, 0).astype(np.float32),
        "holes": np.zeros_like(s.depth),
    }
    if make == "txt":
        depth = tmp_path / "d.txt"
        depth.write_text("0")
    elif make is not None:
        np.save(depth, arrays[make])
    base = {"--intrinsics": str(cam), "--start": "456,111", "--end": "456,315"}
    if make is None:
        depth = tmp_path / args.pop(0)
    it = iter(args)
    for flag in it:
        value = next(it)
        base[flag] = str(tmp_path / value) if value.endswith(".json") else value
    argv = ["plan", str(depth)] + [x for kv in base.items() for x in kv]
    code, out, err = run_cli(capsys, *argv)
    assert code == 2 and out == ""
    assert err.count("\n") == 1 and message in err and "Traceback" not in err


def test_bad_option_values_are_refused_by_the_parser(capsys):
    assert main(["plan", "--sample", "--start", "1;2"]) == 2
    err = capsys.readouterr().err
    assert "expected a pixel as U,V" in err and err.count("\n") == 1
    assert main(["plan", "--sample", "--method", "spline"]) == 2
    assert "invalid choice" in capsys.readouterr().err


def test_max_noise_mm_refuses_a_frame_noisier_than_it_in_one_line(capsys):
    code, out, err = run_cli(capsys, "plan", "--sample", "--max-noise-mm", "0.2")
    assert code == 2 and out == "" and err.count("\n") == 1
    assert "too noisy" in err and "(at most 0.2 mm" in err
    code, out, _ = run_cli(capsys, "plan", "--sample", "--max-noise-mm", "0")
    assert code == 0 and json.loads(out)["method"] == "surface"
    assert main(["plan", "--sample", "--max-noise-mm", "-1"]) == 2
