"""RealSense input through the real pyrealsense2: recordings written by librealsense's software
device + recorder, played back through a normal pipeline."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pytest

from backstroke import InputError, plan_stroke
from backstroke.cli import main
from backstroke.realsense import (
    D435_COLOR_1280x720,
    PostProcessing,
    RealSenseSource,
    is_recording,
    read_recording_frame,
    write_recording,
)
from backstroke.synthetic import D435_848x480, render_back

pytest.importorskip("pyrealsense2")

START, END = (424.0, 120.0), (424.0, 360.0)


@pytest.fixture(scope="module")
def frames() -> list[np.ndarray]:
    return [render_back(D435_848x480, seed=s) for s in range(4)]


@pytest.fixture(scope="module")
def recording(tmp_path_factory: pytest.TempPathFactory, frames: list[np.ndarray]) -> Path:
    path = tmp_path_factory.mktemp("rec") / "back.db3"
    write_recording(path, frames, D435_848x480, fps=30)
    return path


def test_playback_returns_every_frame_bit_exact_with_the_written_intrinsics(
    recording: Path, frames: list[np.ndarray]
) -> None:
    with RealSenseSource.recording(recording) as src:
        assert src.depth_scale == pytest.approx(0.001, rel=1e-6)
        got = list(src)
    assert len(got) == len(frames)
    for k, (frame, expected) in enumerate(zip(got, frames, strict=True)):
        depth, intrinsics, t_s = frame
        assert depth.dtype == np.uint16
        assert np.array_equal(depth, expected)
        assert intrinsics == D435_848x480
        assert t_s == pytest.approx(k / 30.0, abs=1e-6)
        assert frame.frame_number == k


def test_plan_on_recording_equals_plan_on_array(recording: Path, frames: list[np.ndarray]) -> None:
    frame = read_recording_frame(recording, 2)
    from_rec = plan_stroke(frame.depth_raw, frame.intrinsics, START, END)
    from_arr = plan_stroke(frames[2], D435_848x480, START, END)
    assert from_rec.to_json() == from_arr.to_json()


def test_cli_plan_on_recording_equals_cli_plan_on_npy(
    tmp_path: Path, recording: Path, frames: list[np.ndarray], capsys: pytest.CaptureFixture[str]
) -> None:
    np.save(tmp_path / "d.npy", frames[1])
    D435_848x480.save(tmp_path / "k.json")
    uv = ["--start", "424,120", "--end", "424,360"]
    assert main(["plan", str(recording), "--frame", "1", *uv]) == 0
    rec_out = capsys.readouterr().out
    assert (
        main(["plan", str(tmp_path / "d.npy"), "--intrinsics", str(tmp_path / "k.json"), *uv]) == 0
    )
    assert json.loads(rec_out) == json.loads(capsys.readouterr().out)


def test_cli_plan_refusals_on_recording(
    recording: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    uv = ["--start", "424,120", "--end", "424,360"]
    assert main(["plan", str(recording), "--frame", "9", *uv]) == 2
    assert "has 4 frames; asked for frame 9" in capsys.readouterr().err
    assert main(["plan", str(recording), "--intrinsics", "k.json", *uv]) == 2
    assert "carries its own intrinsics" in capsys.readouterr().err


def test_cli_plan_averages_frames_of_a_recording(
    tmp_path: Path, recording: Path, frames: list[np.ndarray], capsys: pytest.CaptureFixture[str]
) -> None:
    from backstroke.still import plan_depth

    uv = ["--start", "424,120", "--end", "424,360"]
    assert main(["plan", str(recording), "--average", "4", *uv]) == 0
    out = capsys.readouterr()
    doc = json.loads(out.out)
    assert doc["plan_frames"]["frames_used"] == 4 and doc["plan_frames"]["moved"] is False
    assert "frames 0..3: planned on 4 frames averaged" in out.err
    seen = plan_depth(frames, D435_848x480)
    expected = plan_stroke(seen.depth, D435_848x480, START, END).to_json()
    assert doc["waypoints_camera"] == expected["waypoints_camera"]
    # frames 1..3 end at --frame 3; too few frames before --frame, or beyond the recording
    assert main(["plan", str(recording), "--average", "3", "--frame", "3", *uv]) == 0
    assert "frames 1..3" in capsys.readouterr().err
    assert main(["plan", str(recording), "--average", "3", "--frame", "1", *uv]) == 2
    assert "give --frame 2 or more" in capsys.readouterr().err
    assert main(["plan", str(recording), "--average", "5", *uv]) == 2
    assert "has 4 frames" in capsys.readouterr().err
    np.save(tmp_path / "d.npy", frames[0])
    D435_848x480.save(tmp_path / "k.json")
    npy = [str(tmp_path / "d.npy"), "--intrinsics", str(tmp_path / "k.json")]
    assert main(["plan", *npy, "--average", "2", *uv]) == 2
    assert "apply to a RealSense recording" in capsys.readouterr().err


def test_post_processing_fills_holes_and_keeps_the_back(
    recording: Path, frames: list[np.ndarray]
) -> None:
    with RealSenseSource.recording(recording, post=PostProcessing()) as src:
        got = list(src)
    assert len(got) == len(frames)
    holes_before = float(np.mean(frames[-1] == 0))
    holes_after = float(np.mean(got[-1].depth_raw == 0))
    assert holes_before > 0.02 and holes_after < holes_before / 10
    centre = np.s_[200:280, 380:460]
    truth_mm = render_back(D435_848x480, noise=None)[centre] * 1000.0
    err_raw = np.median(np.abs(frames[-1][centre] - truth_mm))
    err_filtered = np.median(np.abs(got[-1].depth_raw[centre] - truth_mm))
    assert err_filtered < err_raw  # smoothing brings the back closer to its true shape


def test_depth_aligned_to_colour_takes_the_colour_intrinsics(tmp_path: Path) -> None:
    k = D435_848x480
    depth = [np.full(k.shape, 800 + i, np.uint16) for i in range(4)]
    c = D435_COLOR_1280x720
    rgb = [np.full((c.height, c.width, 3), 10 * i, np.uint8) for i in range(4)]
    path = write_recording(tmp_path / "rgbd.db3", depth, k, colors=rgb, color_intrinsics=c)
    with RealSenseSource.recording(path, color=True, align_to_color=True) as src:
        got = list(src)
    assert len(got) >= 3  # the playback syncer may hold back the first pair
    for f in got:
        assert f.depth_raw.shape == (c.height, c.width)
        assert (f.intrinsics.fx, f.intrinsics.ppx) == (c.fx, c.ppx)
        assert f.color is not None and f.color.shape == (c.height, c.width, 3)
        assert f.color_intrinsics == c
        inner = f.depth_raw[100:-100, 100:-100]
        assert np.all(inner == 800 + f.frame_number)  # a flat wall stays flat when aligned


def test_recording_paths_and_refusals(tmp_path: Path) -> None:
    assert is_recording("a.db3") and is_recording("a.bag") and not is_recording("a.npy")
    with pytest.raises(InputError, match=r"\.db3"):
        write_recording(tmp_path / "x.bag", [np.zeros((480, 848), np.uint16)], D435_848x480)
    with pytest.raises(InputError, match="expected uint16"):
        write_recording(tmp_path / "x.db3", [np.zeros((480, 848), np.float32)], D435_848x480)
    with pytest.raises(InputError, match="does not exist"):
        read_recording_frame(tmp_path / "missing.db3")


def test_capture_without_a_camera_is_one_clear_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    import pyrealsense2 as rs

    if len(rs.context().query_devices()) > 0:
        pytest.skip("a RealSense camera is connected")
    assert main(["capture", "--out", str(tmp_path / "c.db3"), "--frames", "2"]) == 2
    err = capsys.readouterr().err.strip()
    assert (
        err
        == "backstroke capture: error: no RealSense camera found (connect a D435 to a USB 3 port)"
    )


def test_without_pyrealsense2_commands_say_how_to_install(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.setitem(sys.modules, "pyrealsense2", None)  # makes the import fail
    assert main(["capture", "--out", str(tmp_path / "c.db3")]) == 2
    assert "pip install 'backstroke[realsense]'" in capsys.readouterr().err
    rec = tmp_path / "r.db3"
    rec.write_bytes(b"")
    assert main(["plan", str(rec), "--start", "1,1", "--end", "1,9"]) == 2
    assert "pip install 'backstroke[realsense]'" in capsys.readouterr().err


def test_mujoco_frames_through_a_recording_plan_the_same(tmp_path: Path) -> None:
    """Frames of the simulated D435 (MuJoCo scene) survive a RealSense recording exactly."""
    import mujoco

    from backstroke.sim.depth_camera import D435_NOISE, DepthCamera
    from backstroke.sim.scene import SceneConfig, build_scene
    from backstroke.sim.session import HOME_Q_RAD, SessionConfig, _stroke_start_end

    scene = build_scene(SceneConfig())
    data = mujoco.MjData(scene.model)
    scene.update_back(0.0)
    scene.set_joints(data, np.asarray(HOME_Q_RAD))
    with DepthCamera.of_scene(scene, noise=D435_NOISE) as camera:
        sim_frames = [camera.capture(data, seed=s) for s in range(2)]
    k = sim_frames[0].intrinsics
    path = write_recording(tmp_path / "sim.db3", [f.depth for f in sim_frames], k, fps=30)
    start, end = _stroke_start_end(scene, SessionConfig())
    for i, sim in enumerate(sim_frames):
        rec = read_recording_frame(path, i)
        assert np.array_equal(rec.depth_raw, sim.depth)
        # librealsense stores intrinsics as float32: the same camera to 1e-7.
        for name in ("fx", "fy", "ppx", "ppy"):
            assert getattr(rec.intrinsics, name) == pytest.approx(getattr(k, name), rel=1e-7)
        a = plan_stroke(rec.depth_raw, rec.intrinsics, start, end, band_px=2)
        assert (
            a.to_json() == plan_stroke(sim.depth, rec.intrinsics, start, end, band_px=2).to_json()
        )
        b = plan_stroke(sim.depth, k, start, end, band_px=2)
        np.testing.assert_allclose(a.poses, b.poses, atol=1e-6)
