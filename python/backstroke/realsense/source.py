"""Depth frames from a RealSense camera, live or from a recording, as numpy arrays with the
intrinsics and depth units the device itself reports."""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from types import TracebackType
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .._optional import require
from ..camera import Intrinsics
from ..errors import InputError
from .intrinsics import ColorIntrinsics, color_intrinsics_from_rs, depth_intrinsics_from_rs

__all__ = [
    "DepthFrame",
    "PostProcessing",
    "RealSenseSource",
    "is_recording",
    "read_recording_frame",
]

#: What librealsense writes (ROS 2 ``.db3`` in 2.56 and later) or reads (ROS 1 ``.bag``).
RECORDING_SUFFIXES = (".db3", ".bag")

# Timeouts more to wait for a recording's next frame while its player still runs.
_PLAYBACK_EXTRA_WAITS = 5


def is_recording(path: str | Path) -> bool:
    """Whether ``path`` names a RealSense recording: a ``.db3``/``.bag`` file, or a ROS 2 bag
    directory (``metadata.yaml`` beside a ``.db3``)."""
    p = Path(path)
    if p.suffix.lower() in RECORDING_SUFFIXES:
        return True
    return p.is_dir() and (p / "metadata.yaml").is_file() and any(p.glob("*.db3"))


def _recording_file(path: str | Path) -> Path:
    p = Path(path)
    if p.is_dir():
        files = sorted(p.glob("*.db3"))
        if not files:
            raise InputError(f"recording directory {str(p)!r} holds no .db3 file")
        p = files[0]
    if not p.is_file():
        raise InputError(f"recording {str(p)!r} does not exist")
    return p


@dataclass(frozen=True)
class DepthFrame:
    """One depth frame. Unpacks as ``depth_raw, intrinsics, timestamp_s``.

    ``depth_raw``: (H, W) uint16, metres = value × ``intrinsics.depth_scale``, 0 = no depth.
    With colour alignment the depth is resampled into the colour camera (then ``intrinsics``
    are the colour stream's pinhole with the depth scale). ``color``: (H, W, 3) uint8 RGB or None.
    """

    depth_raw: NDArray[np.uint16]
    intrinsics: Intrinsics
    timestamp_s: float
    """Device timestamp of the frame (s)."""
    frame_number: int
    color: NDArray[np.uint8] | None = None
    color_intrinsics: ColorIntrinsics | None = None

    def __iter__(self) -> Iterator[Any]:
        return iter((self.depth_raw, self.intrinsics, self.timestamp_s))


@dataclass(frozen=True)
class PostProcessing:
    """librealsense's depth post-processing in the order Intel recommends: spatial
    edge-preserving smoothing → temporal smoothing → hole filling.

    ``disparity_domain`` runs the two smoothing filters on disparity (depth → disparity before,
    back after), as Intel's chain does: on raw depth the spatial filter biases a noisy surface
    by several millimetres (measured here: +3.9 mm on the synthetic back at 0.55 m).
    """

    spatial: bool = True
    temporal: bool = True
    hole_filling: bool = True
    disparity_domain: bool = True


class _Filters:
    """The filter objects, created once: the temporal filter keeps history across frames."""

    def __init__(self, rs: Any, post: PostProcessing) -> None:
        smoothing: list[Any] = []
        if post.spatial:
            smoothing.append(rs.spatial_filter())
        if post.temporal:
            smoothing.append(rs.temporal_filter())
        if smoothing and post.disparity_domain:
            smoothing = [rs.disparity_transform(True), *smoothing, rs.disparity_transform(False)]
        self.chain = smoothing
        if post.hole_filling:
            self.chain.append(rs.hole_filling_filter())

    def apply(self, frames: Any) -> Any:
        for f in self.chain:
            frames = f.process(frames)
        return frames.as_frameset()


class RealSenseSource:
    """Iterates :class:`DepthFrame` from a live camera (:meth:`live`) or a recording
    (:meth:`recording`, played back as fast as it is read, never dropping frames).

    Use as a context manager, or call :meth:`close`.
    """

    def __init__(
        self,
        config: Any,
        *,
        playback: bool,
        color: bool,
        align_to_color: bool,
        post: PostProcessing | None,
        timeout_s: float,
        description: str,
    ) -> None:
        self._rs = rs = require("pyrealsense2")
        if align_to_color and not color:
            raise InputError("align_to_color needs the colour stream (color=True)")
        self.description = description
        self._pipeline = rs.pipeline()
        try:
            profile = self._pipeline.start(config)
        except RuntimeError as e:
            raise InputError(f"cannot start {description}: {e}") from None
        device = profile.get_device()
        # The recording's player (None for a live camera).
        self._player = device.as_playback() if playback else None
        if self._player is not None:
            self._player.set_real_time(False)
        self._timeout_ms = int(timeout_s * 1000)
        self._depth_scale = float(device.first_depth_sensor().get_depth_scale())
        streams = {s.stream_type(): s for s in profile.get_streams()}
        if rs.stream.depth not in streams:
            self._pipeline.stop()
            raise InputError(f"{description} has no depth stream")
        if color and rs.stream.color not in streams:
            self._pipeline.stop()
            raise InputError(f"{description} has no colour stream")
        self._color = color
        self._align = rs.align(rs.stream.color) if align_to_color else None
        self._filters = _Filters(rs, post) if post is not None else None
        self._running = True

    @classmethod
    def live(
        cls,
        *,
        width: int = 848,
        height: int = 480,
        fps: int = 30,
        color: bool = False,
        color_size: tuple[int, int] = (1280, 720),
        align_to_color: bool = False,
        post: PostProcessing | None = None,
        serial: str | None = None,
        record_to: str | Path | None = None,
    ) -> RealSenseSource:
        """A connected D435 (the first one, or ``serial``); ``record_to`` also writes a
        recording (``.db3``) of everything streamed."""
        rs = require("pyrealsense2")
        devices = list(rs.context().query_devices())
        if not devices:
            raise InputError("no RealSense camera found (connect a D435 to a USB 3 port)")
        cfg = rs.config()
        if serial:
            cfg.enable_device(serial)
        cfg.enable_stream(rs.stream.depth, width, height, rs.format.z16, fps)
        if color:
            cfg.enable_stream(rs.stream.color, color_size[0], color_size[1], rs.format.rgb8, fps)
        if record_to is not None:
            out = Path(record_to)
            if out.suffix.lower() != ".db3":
                raise InputError(f"recording {str(out)!r}: this librealsense writes .db3 files")
            cfg.enable_record_to_file(str(out))
        return cls(
            cfg,
            playback=False,
            color=color,
            align_to_color=align_to_color,
            post=post,
            timeout_s=5.0,
            description=f"camera {serial or 'D435'}",
        )

    @classmethod
    def recording(
        cls,
        path: str | Path,
        *,
        color: bool = False,
        align_to_color: bool = False,
        post: PostProcessing | None = None,
        timeout_s: float = 2.0,
    ) -> RealSenseSource:
        """A recording, played back once, as fast as frames are read."""
        rs = require("pyrealsense2")
        p = _recording_file(path)
        cfg = rs.config()
        cfg.enable_device_from_file(str(p), repeat_playback=False)
        return cls(
            cfg,
            playback=True,
            color=color,
            align_to_color=align_to_color,
            post=post,
            timeout_s=timeout_s,
            description=f"recording {str(p)!r}",
        )

    @property
    def depth_scale(self) -> float:
        """Metres per raw depth unit, as the device reports it."""
        return self._depth_scale

    def read(self) -> DepthFrame | None:
        """The next frame, or None at the end of a recording."""
        if not self._running:
            return None
        ok, frames = self._pipeline.try_wait_for_frames(self._timeout_ms)
        # A slow reader (a loaded machine) is not the end of a recording: a stopped player is
        # (waited for a few timeouts more at most, should it never report stopping).
        for _ in range(_PLAYBACK_EXTRA_WAITS):
            if ok or self._player is None or self._player_stopped(self._player):
                break
            ok, frames = self._pipeline.try_wait_for_frames(self._timeout_ms)
        if not ok:
            if self._player is not None:
                return None
            raise InputError(f"{self.description}: no frame within {self._timeout_ms} ms")
        if self._filters is not None:
            frames = self._filters.apply(frames)
        if self._align is not None:
            frames = self._align.process(frames)
        depth = frames.get_depth_frame()
        if not depth:
            raise InputError(f"{self.description}: a frame set without depth")
        vsp = depth.get_profile().as_video_stream_profile()
        raw = np.array(np.asanyarray(depth.get_data()), dtype=np.uint16, copy=True)
        color = color_k = None
        if self._color:
            c = frames.get_color_frame()
            if c:
                color = np.array(np.asanyarray(c.get_data()), dtype=np.uint8, copy=True)
                color_k = color_intrinsics_from_rs(
                    c.get_profile().as_video_stream_profile().get_intrinsics()
                )
        return DepthFrame(
            depth_raw=raw,
            intrinsics=depth_intrinsics_from_rs(vsp.get_intrinsics(), self._depth_scale),
            timestamp_s=float(depth.get_timestamp()) / 1000.0,
            frame_number=int(depth.get_frame_number()),
            color=color,
            color_intrinsics=color_k,
        )

    def _player_stopped(self, player: Any) -> bool:
        return bool(player.current_status() == self._rs.playback_status.stopped)

    def __iter__(self) -> Iterator[DepthFrame]:
        while (frame := self.read()) is not None:
            yield frame

    def close(self) -> None:
        if self._running:
            self._running = False
            self._pipeline.stop()

    def __enter__(self) -> RealSenseSource:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()


def read_recording_frame(
    path: str | Path, index: int = 0, *, post: PostProcessing | None = None
) -> DepthFrame:
    """Frame ``index`` (0-based, in playback order) of a recording."""
    if index < 0:
        raise InputError(f"frame index must be >= 0, got {index}")
    count = 0
    with RealSenseSource.recording(path, post=post) as src:
        for frame in src:
            if count == index:
                return frame
            count += 1
    raise InputError(
        f"recording {str(path)!r} has {count} frames; asked for frame {index} (0-based)"
    )
