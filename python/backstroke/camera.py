"""Depth-camera intrinsics (pyrealsense2's field names) and back-projection of depth frames.

Camera frame as RealSense/OpenCV: x right, y down, z forward, metres. Depth is planar Z.
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from . import _core
from ._arrays import real_number, short
from ._jsonfile import read_json
from ._outfile import write_text
from .errors import InputError

__all__ = ["DISTORTION_MODELS", "Intrinsics", "deproject", "fov_intrinsics", "load_intrinsics"]

#: librealsense's distortion model names. Only an identity distortion is implemented: the
#: D435's depth stream is rectified and reports ``brown_conrady`` with all-zero coefficients.
DISTORTION_MODELS = (
    "none",
    "brown_conrady",
    "modified_brown_conrady",
    "inverse_brown_conrady",
    "ftheta",
    "kannala_brandt4",
)
# Models for which zero coefficients mean "no distortion" (ftheta/KB4 are not pinhole then).
_IDENTITY_WHEN_ZERO = ("none", "brown_conrady", "modified_brown_conrady", "inverse_brown_conrady")

#: Default valid depth range (metres): the D435's minimum depth to 10 m.
DEFAULT_MIN_DEPTH_M = 0.1
DEFAULT_MAX_DEPTH_M = 10.0


#: Smallest accepted ``fy / fx`` (and, inverted, the largest): real depth cameras read 1.00.
MIN_PIXEL_ASPECT = 0.5


@dataclass(frozen=True)
class Intrinsics:
    """Pinhole intrinsics of a rectified depth stream.

    ``width``/``height`` in pixels; ``fx``/``fy`` focal lengths and ``ppx``/``ppy`` principal
    point in pixels; ``depth_scale`` in metres per raw depth unit (0.001 on a D435).
    ``model``/``coeffs`` as librealsense reports them: a distortion the code does not
    implement is refused, never ignored.
    """

    width: int
    height: int
    fx: float
    fy: float
    ppx: float
    ppy: float
    depth_scale: float = 0.001
    model: str = "none"
    coeffs: tuple[float, ...] = field(default=(0.0, 0.0, 0.0, 0.0, 0.0))

    def __post_init__(self) -> None:
        for name in ("width", "height"):
            value = getattr(self, name)
            if (
                isinstance(value, bool)
                or not isinstance(value, int | np.integer)
                or not 1 <= value <= 65535
            ):
                raise InputError(
                    f"intrinsics: {name} must be a whole number of pixels in 1..65535, "
                    f"got {short(value)}"
                )
        for name in ("fx", "fy", "depth_scale"):
            value = getattr(self, name)
            if not _is_real(value) or not (math.isfinite(value) and value > 0):
                raise InputError(f"intrinsics: {name} must be finite and > 0, got {short(value)}")
        # A depth camera's pixels are square to a percent or so (the D435's fy/fx is 1.000 to
        # three digits); fy = 10·fx was refused for a false reason ("the back bends too
        # tightly"): the surface sizes its band with one focal length for both axes.
        ratio = float(self.fy) / float(self.fx)
        if not MIN_PIXEL_ASPECT <= ratio <= 1.0 / MIN_PIXEL_ASPECT:
            raise InputError(
                f"intrinsics: fy / fx = {ratio:.3g} (fx {float(self.fx):g} px, fy "
                f"{float(self.fy):g} px): a depth camera's pixels are near square — are the focal "
                "lengths from this stream, in pixels, and not swapped with another field?"
            )
        for name in ("ppx", "ppy"):
            value = getattr(self, name)
            if not _is_real(value) or not math.isfinite(value):
                raise InputError(f"intrinsics: {name} must be a finite number, got {short(value)}")
            # A principal point outside the frame is no camera's: intrinsics of another
            # resolution, or fields mixed up. ppx = -10 planned (every ray 434 px askew) and
            # ppx = 5000 was refused as "the viewing ray … does not meet the surface".
            size = self.width if name == "ppx" else self.height
            if not 0.0 <= value <= size:
                side = "width" if name == "ppx" else "height"
                raise InputError(
                    f"intrinsics: {name} = {value:g} px lies outside the image (0..{size} px, "
                    f"its {side}): are these the intrinsics of this stream's resolution?"
                )
        if self.model not in DISTORTION_MODELS:
            raise InputError(
                f"intrinsics: unknown distortion model {self.model!r}; "
                f"valid: {', '.join(DISTORTION_MODELS)}"
            )
        if isinstance(self.coeffs, str | bytes) or not isinstance(
            self.coeffs, list | tuple | np.ndarray
        ):
            raise InputError(
                f"intrinsics: coeffs must be a sequence of numbers, got {short(self.coeffs)}"
            )
        coeffs = tuple(real_number("intrinsics: coeffs", c) for c in self.coeffs)
        object.__setattr__(self, "coeffs", coeffs)
        if self.model not in _IDENTITY_WHEN_ZERO or any(c != 0.0 for c in coeffs):
            raise InputError(
                f"intrinsics: distortion model {self.model!r} with coefficients {list(coeffs)} "
                "is not implemented; backstroke needs a rectified depth stream "
                "(model 'none', or 'brown_conrady' with all-zero coefficients, as the D435 reports)"
            )
        object.__setattr__(self, "width", int(self.width))
        object.__setattr__(self, "height", int(self.height))
        for name in ("fx", "fy", "ppx", "ppy", "depth_scale"):
            object.__setattr__(self, name, float(getattr(self, name)))

    @property
    def shape(self) -> tuple[int, int]:
        """(rows, columns) of a frame with these intrinsics."""
        return (self.height, self.width)

    @property
    def vertical_fov_rad(self) -> float:
        """Vertical field of view (rad)."""
        return 2.0 * math.atan(self.height / (2.0 * self.fy))

    def as_core(self) -> tuple[int, int, float, float, float, float]:
        """The tuple the Rust core takes."""
        return (self.width, self.height, self.fx, self.fy, self.ppx, self.ppy)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict with pyrealsense2's field names."""
        d = asdict(self)
        d["coeffs"] = list(self.coeffs)
        return d

    @classmethod
    def from_dict(cls, d: dict[str, Any], *, source: str = "intrinsics") -> Intrinsics:
        """From a dict with pyrealsense2's field names; ``depth_scale`` is required."""
        if not isinstance(d, dict):
            raise InputError(f"{source}: expected a JSON object, got {type(d).__name__}")
        required = ("width", "height", "fx", "fy", "ppx", "ppy", "depth_scale")
        missing = [k for k in required if k not in d]
        if missing:
            raise InputError(
                f"{source}: missing {', '.join(missing)} (need {', '.join(required)}; "
                "depth_scale is metres per raw unit, 0.001 on a D435)"
            )
        known = set(required) | {"model", "coeffs"}
        unknown = sorted(set(d) - known)
        if unknown:
            raise InputError(f"{source}: unknown keys {unknown}; valid: {sorted(known)}")
        coeffs = d.get("coeffs", [0.0] * 5)
        if not isinstance(coeffs, list | tuple) or not all(_is_real(c) for c in coeffs):
            raise InputError(f"{source}: coeffs must be a list of numbers, got {coeffs!r}")
        return cls(
            width=d["width"],
            height=d["height"],
            fx=d["fx"],
            fy=d["fy"],
            ppx=d["ppx"],
            ppy=d["ppy"],
            depth_scale=d["depth_scale"],
            model=str(d.get("model", "none")),
            coeffs=tuple(coeffs),
        )

    def save(self, path: str | Path) -> None:
        """Writes the intrinsics as JSON."""
        write_text(path, json.dumps(self.to_dict(), indent=2) + "\n", "intrinsics file")


def fov_intrinsics(width_px: int, height_px: int, fovy_deg: float) -> Intrinsics:
    """Intrinsics of a rendered camera at width × height with vertical FOV ``fovy_deg`` (degrees):
    square pixels, principal point at the image centre (OpenCV pixel-centre convention: pixel
    (0, 0)'s centre is at 0.5 in a rasteriser's continuous coordinates), 1 mm depth units."""
    fy = 0.5 * height_px / math.tan(math.radians(fovy_deg) / 2)
    return Intrinsics(
        width=width_px,
        height=height_px,
        fx=fy,
        fy=fy,
        ppx=width_px / 2 - 0.5,
        ppy=height_px / 2 - 0.5,
        depth_scale=0.001,
    )


def _is_real(value: object) -> bool:
    return isinstance(value, int | float | np.integer | np.floating) and not isinstance(value, bool)


def load_intrinsics(path: str | Path) -> Intrinsics:
    """Reads intrinsics from a JSON file with pyrealsense2's field names."""
    p = Path(path)
    data = read_json(p, "intrinsics file")
    return Intrinsics.from_dict(data, source=f"intrinsics file {str(p)!r}")


def check_intrinsics(intrinsics: object) -> None:
    """An InputError unless ``intrinsics`` is an :class:`Intrinsics` (a dict of
    pyrealsense2's fields goes through ``Intrinsics.from_dict`` first)."""
    if not isinstance(intrinsics, Intrinsics):
        raise InputError(
            f"intrinsics must be a backstroke.Intrinsics, got {type(intrinsics).__name__}"
            + (
                " (Intrinsics.from_dict reads a dict of its fields)"
                if isinstance(intrinsics, dict)
                else ""
            )
        )


def as_depth_array(
    depth: object, intrinsics: Intrinsics
) -> NDArray[np.uint16] | NDArray[np.float32]:
    """A depth frame as the core reads it: uint16 raw units, or float32 metres."""
    check_intrinsics(intrinsics)
    if not isinstance(depth, np.ndarray):
        raise InputError(f"depth must be a numpy array, got {type(depth).__name__}")
    if isinstance(depth, np.ma.MaskedArray):
        # its mask would be dropped silently: the masked pixels (a hand, the arm) planned on
        raise InputError(
            "depth is a masked array; mark the pixels to drop as holes instead "
            "(0 in a uint16 frame, NaN in a float one), e.g. depth.filled(0)"
        )
    if depth.ndim != 2:
        raise InputError(f"depth must be a 2-D (H, W) array, got shape {depth.shape}")
    if depth.shape != intrinsics.shape:
        raise InputError(
            f"depth has shape {depth.shape} but the intrinsics describe "
            f"{intrinsics.height}x{intrinsics.width} (rows x columns)"
        )
    if not depth.dtype.isnative and depth.dtype.newbyteorder("=") in (
        np.uint16,
        np.float32,
        np.float64,
    ):
        depth = depth.astype(depth.dtype.newbyteorder("="))  # big-endian data: same values
    if depth.dtype == np.uint16 or depth.dtype == np.float32:
        return depth
    if depth.dtype == np.float64:
        with np.errstate(over="ignore"):
            out = depth.astype(np.float32)
        overflow = np.isinf(out) & np.isfinite(depth)
        if overflow.any():
            r, c = (int(i) for i in np.argwhere(overflow)[0])
            raise InputError(
                f"depth holds {depth[r, c]:.6g} at row {r}, column {c}: not a depth in metres "
                "(beyond float32's range)"
            )
        return out
    raise InputError(
        f"depth dtype {depth.dtype} is not supported; use uint16 (raw units x depth_scale) "
        "or float32/float64 (metres)"
    )


def deproject(
    depth: NDArray[Any],
    intrinsics: Intrinsics,
    *,
    min_depth_m: float = DEFAULT_MIN_DEPTH_M,
    max_depth_m: float = DEFAULT_MAX_DEPTH_M,
) -> NDArray[np.float32]:
    """Back-projects a depth frame to an (H, W, 3) float32 image of camera-frame points (m).

    ``depth`` is uint16 raw units (times ``intrinsics.depth_scale``) or float metres. Pixels
    with depth 0 (no depth), NaN, or outside ``[min_depth_m, max_depth_m]`` come out as NaN;
    ±inf in a float frame is an error.
    """
    arr = as_depth_array(depth, intrinsics)
    return _core.deproject(
        arr,
        intrinsics.as_core(),
        intrinsics.depth_scale,
        real_number("min_depth_m", min_depth_m),
        real_number("max_depth_m", max_depth_m),
    )
