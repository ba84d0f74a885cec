"""The fifth outsiders' pass on the command line and the simulation's runs: each case here
failed before its fix (an empty list item skipped, a frame with no depth refused without a
hint, a Ray address that hung, workers outliving a killed sweep, an output file truncated by
a refused command) and is now one line, exit 2, or the behaviour a user expects."""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from _cli import refused as _refused

import backstroke
from backstroke.bodies import parse_anny_spec
from backstroke.cli import main
from backstroke.errors import FitError, InputError
from backstroke.frames import save_transform
from backstroke.population.ray_address import check_ray_address, ray_endpoint
from backstroke.population.sweep import methods_arg, speeds_arg

# --- 1. an empty item in a comma list ------------------------------------------------------


@pytest.mark.parametrize(
    ("text", "position"),
    [("gender=1,,age=0.8", "item 2 of 3"), ("gender=1,", "item 2 of 2"), (",age=0.9", "item 1")],
)
def test_anny_spec_empty_item_refused(text: str, position: str) -> None:
    with pytest.raises(InputError, match=f"{position} of|{position} is empty"):
        parse_anny_spec(text)


def test_anny_spec_empty_is_every_default() -> None:
    assert parse_anny_spec("") == parse_anny_spec("age=0.8")


def test_empty_list_items_refused_on_the_cli(capsys: pytest.CaptureFixture[str]) -> None:
    _refused(capsys, ["demo", "--body", "anny:a,,b"], "item 2 of 3 is empty")
    _refused(
        capsys,
        ["population", "--bodies", "1", "--methods", "surface,,cubic", "--out", "unused"],
        "--methods 'surface,,cubic': item 2 of 3 is empty",
    )
    with pytest.raises(InputError, match="--speeds"):
        speeds_arg("slow,")
    assert methods_arg("surface, cubic") == ("surface", "cubic")


# --- 2. a frame with no depth at all ------------------------------------------------------


@pytest.fixture(scope="module")
def sample() -> backstroke.Sample:
    return backstroke.load_sample()


@pytest.mark.parametrize("method", ["surface", "cubic"])
@pytest.mark.parametrize(
    ("kind", "hint"),
    [("uint16", "cast to uint16"), ("nan", "0, NaN or negative"), ("negative", "NaN or negative")],
)
def test_a_frame_without_any_depth_is_named_with_a_hint(
    sample: backstroke.Sample, method: str, kind: str, hint: str
) -> None:
    frame = {
        "uint16": np.zeros_like(sample.depth),
        "nan": np.full(sample.depth.shape, np.nan, np.float32),
        "negative": np.full(sample.depth.shape, -0.5, np.float32),
    }[kind]
    with pytest.raises(FitError, match="holds no depth at all") as e:
        backstroke.plan_stroke(
            frame, sample.intrinsics, sample.start_px, sample.end_px, method=method
        )
    assert hint in str(e.value) and "depth stream" in str(e.value) and "lens" in str(e.value)


def test_holes_on_the_path_alone_stay_a_fit_error(sample: backstroke.Sample) -> None:
    depth = sample.depth.copy()
    depth[:, 400:520] = 0  # the stroke's column is a hole, the rest of the frame reads
    with pytest.raises(FitError, match="valid depth samples"):
        backstroke.plan_stroke(depth, sample.intrinsics, sample.start_px, sample.end_px)


def test_no_depth_and_wrong_units_on_the_cli(
    tmp_path: Path, sample: backstroke.Sample, capsys: pytest.CaptureFixture[str]
) -> None:
    cam = tmp_path / "cam.json"
    sample.intrinsics.save(cam)
    metres = sample.depth.astype(np.float32) * np.float32(sample.intrinsics.depth_scale)
    frames = {
        "zero.png": (None, "holds no depth at all"),
        "mm.npy": (metres * 1000, "is it in millimetres?"),
        "m_u16.npy": (np.round(metres).astype(np.uint16), "is depth_scale right?"),
    }
    for name, (arr, match) in frames.items():
        path = tmp_path / name
        if arr is None:
            backstroke.save_depth_png(path, np.zeros_like(sample.depth))
        else:
            np.save(path, arr)
        argv = ["plan", str(path), "--intrinsics", str(cam), "--start", "456,111"]
        _refused(capsys, [*argv, "--end", "456,315"], match)


# --- 3. a Ray address nothing answers at ---------------------------------------------------


def _cli(*argv: str, timeout_s: float = 40.0) -> tuple[int, str, float]:
    """``backstroke ARGV`` in a fresh process: (exit code, stderr, seconds)."""
    t0 = time.monotonic()
    out = subprocess.run(
        [sys.executable, "-m", "backstroke", *argv],
        capture_output=True,
        text=True,
        timeout=timeout_s,
    )
    return out.returncode, out.stderr.strip(), time.monotonic() - t0


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@pytest.mark.parametrize(
    ("address", "match"),
    [("bogus:1234", "the host 'bogus' does not resolve"), ("127.0.0.1:PORT", "refused")],
)
def test_an_unreachable_ray_address_fails_fast_naming_it(
    tmp_path: Path, address: str, match: str
) -> None:
    address = address.replace("PORT", str(_free_port()))
    out = tmp_path / "out"
    argv = ["population", "--bodies", "1", "--geometric", "--family", "samples"]
    code, err, took_s = _cli(*argv, "--ray", address, "--out", str(out))
    assert code == 2, err
    assert err.count("\n") == 0 and f"cannot connect to Ray at '{address}'" in err, err
    assert match in err, err
    assert took_s < 20.0  # Ray's own retries took minutes; the check answers in milliseconds
    assert not out.exists()  # refused before anything was written


def _serve_once(reply: bytes | None) -> tuple[int, threading.Thread]:
    """A one-connection TCP server on localhost answering ``reply`` (None: nothing, ever)."""
    srv = socket.socket()
    srv.bind(("127.0.0.1", 0))
    srv.listen(1)

    def serve() -> None:
        conn, _ = srv.accept()
        with conn:
            conn.recv(64)
            if reply is not None:
                conn.sendall(reply)
            else:
                time.sleep(1.0)
        srv.close()

    t = threading.Thread(target=serve, daemon=True)
    t.start()
    return int(srv.getsockname()[1]), t


def test_a_port_that_is_no_grpc_server_is_refused() -> None:
    port, t = _serve_once(b"HTTP/1.1 400 Bad Request\r\n\r\n")
    with pytest.raises(InputError, match="not a gRPC server"):
        check_ray_address(f"127.0.0.1:{port}")
    t.join()
    port, t = _serve_once(None)  # accepts and never answers (what a black-holing proxy does)
    with pytest.raises(InputError, match="no answer within 0.3 s"):
        check_ray_address(f"127.0.0.1:{port}", timeout_s=0.3)
    t.join()
    assert ray_endpoint("ray://head") == ("head", 10001)
    assert ray_endpoint("[::1]:6379") == ("::1", 6379) and ray_endpoint("auto") is None
    with pytest.raises(InputError, match="port 'x' is not a number"):
        ray_endpoint("head:x")


def test_a_live_ray_gcs_passes_the_check() -> None:
    ray = pytest.importorskip("ray")
    assert not ray.is_initialized()
    ray.init(num_cpus=1, include_dashboard=False, log_to_driver=False, configure_logging=False)
    try:
        check_ray_address(ray.get_runtime_context().gcs_address)
    finally:
        ray.shutdown()


# --- 4. a SIGKILLed sweep leaves no worker behind ------------------------------------------


def _children(pid: int) -> list[int]:
    kids = []
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                stat = Path(f"/proc/{entry}/stat").read_text()
            except OSError:
                continue
            if int(stat.rsplit(")", 1)[1].split()[1]) == pid:
                kids.append(int(entry))
    return kids


def _alive(pid: int) -> bool:
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return False
    return stat.rsplit(")", 1)[1].split()[0] != "Z"  # a zombie has exited


def _cmdline(pid: int) -> str:
    try:
        return Path(f"/proc/{pid}/cmdline").read_text().replace("\0", " ")
    except OSError:
        return ""


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="reads /proc")
def test_a_killed_population_run_leaves_no_worker_running(tmp_path: Path) -> None:
    argv = ["population", "--bodies", "4", "--family", "samples", "--geometric"]
    argv += ["--no-mannequin", "--workers", "2", "--quiet", "--out", str(tmp_path / "out")]
    sweep = subprocess.Popen(
        [sys.executable, "-m", "backstroke", *argv],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )
    workers: list[int] = []
    try:
        deadline = time.monotonic() + 30.0
        while len(workers) < 2 and time.monotonic() < deadline:
            time.sleep(0.1)
            workers = [k for k in _children(sweep.pid) if "spawn_main" in _cmdline(k)]
        assert len(workers) == 2, "the sweep started no workers"
        time.sleep(1.0)  # the workers have imported backstroke and taken a body each
        descendants = _children(sweep.pid)  # the workers and multiprocessing's tracker
        sweep.send_signal(signal.SIGKILL)
        sweep.wait(5)
        deadline = time.monotonic() + 5.0
        while any(_alive(p) for p in descendants) and time.monotonic() < deadline:
            time.sleep(0.05)
        left = [p for p in descendants if _alive(p)]
        assert not left, f"still running 5 s after the sweep was killed: {left}"
    finally:
        for pid in [sweep.pid, *workers]:
            if _alive(pid):
                os.kill(pid, signal.SIGKILL)


# --- 5. a refused command leaves existing outputs as they were ------------------------------


def _leftovers(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir() if ".part" in p.name)


def test_a_refused_plan_leaves_every_existing_output_as_it_was(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    pytest.importorskip("rerun")
    rrd, out, traj = tmp_path / "view.rrd", tmp_path / "plan.json", tmp_path / "t.yaml"
    for path in (rrd, out, traj):
        path.write_text(f"the {path.suffix} from before")
    # refused at planning (start = end), after rerun had opened its recording
    argv = ["plan", "--sample", "--ik", "--rerun-save", str(rrd), "--out", str(out)]
    _refused(capsys, [*argv, "--trajectory", str(traj), "--end", "456,111"], "apart")
    # refused at the last output, after the trajectory had been written
    argv = ["plan", "--sample", "--ik", "--trajectory", str(traj)]
    _refused(capsys, [*argv, "--out", str(tmp_path / "missing" / "p.json")], "does not exist")
    for path in (rrd, out, traj):
        assert path.read_text() == f"the {path.suffix} from before", path.name
    assert _leftovers(tmp_path) == []


def test_a_planned_command_replaces_its_outputs_keeping_their_mode(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out, traj = tmp_path / "plan.json", tmp_path / "t.csv"
    out.write_text("old")
    out.chmod(0o640)
    argv = ["plan", "--sample", "--ik", "--out", str(out), "--trajectory", str(traj)]
    assert main(argv) == 0, capsys.readouterr().err
    err = capsys.readouterr().err
    assert f"wrote {out}" in err and f"wrote {traj}" in err
    assert json.loads(out.read_text())["frame"] == "robot" and out.stat().st_mode & 0o777 == 0o640
    assert traj.read_text().startswith("time_s,q1")
    assert _leftovers(tmp_path) == []


def test_api_writes_are_whole_or_nothing(tmp_path: Path, sample: backstroke.Sample) -> None:
    cam = tmp_path / "cam.json"
    cam.write_text("before")
    (tmp_path / "folder.json").mkdir()
    with pytest.raises(InputError, match="is a folder"):
        sample.intrinsics.save(tmp_path / "folder.json")
    sample.intrinsics.save(cam)
    assert backstroke.load_intrinsics(cam) == sample.intrinsics
    with pytest.raises(InputError, match="reflection"):
        save_transform(cam, np.diag([1.0, 1.0, -1.0, 1.0]))
    assert backstroke.load_intrinsics(cam) == sample.intrinsics  # the refused one wrote nothing
    png = tmp_path / "d.png"
    backstroke.save_depth_png(png, sample.depth)
    with pytest.raises(InputError, match="unknown file extension"):
        backstroke.save_depth_png(tmp_path / "d.foo", sample.depth)
    np.testing.assert_array_equal(backstroke.load_depth(png), sample.depth)
    assert _leftovers(tmp_path) == []


def test_calibrate_keeps_no_poses_when_its_out_cannot_be_written(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    poses = tmp_path / "poses.json"
    argv = ["calibrate", "--sim", "--poses", "6", "--save-poses", str(poses)]
    _refused(capsys, [*argv, "--out", str(tmp_path / "no" / "c.json")], "does not exist")
    assert not poses.exists() and _leftovers(tmp_path) == []
    argv = ["calibrate", "--sim", "--poses", "6", "--save-poses", "/no/such/folder/p.json"]
    _refused(capsys, argv, "'/no/such/folder/p.json': the folder '/no/such/folder' does not")
