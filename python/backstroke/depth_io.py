"""Reading and writing depth frames: ``.npy`` (uint16 raw units or float metres) and 16-bit PNG."""

from __future__ import annotations

import warnings
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray
from PIL import Image

from ._outfile import StagedOutputs
from .errors import InputError

__all__ = ["DEPTH_SUFFIXES", "MAX_FRAME_PIXELS", "load_depth", "save_depth_png"]

DEPTH_SUFFIXES = (".npy", ".png")

#: Largest depth frame read (pixels): 4096 x 4096, far above any depth camera's (a D435's is
#: 1280 x 720). A file claiming more is refused before anything is allocated for it.
MAX_FRAME_PIXELS = 4096 * 4096

_DTYPES = (np.uint16, np.float32, np.float64)


def _check_size(p: Path, shape: tuple[int, ...]) -> None:
    if len(shape) != 2:
        raise InputError(f"depth file {str(p)!r} holds a {len(shape)}-D array; expected (H, W)")
    h, w = shape
    if h * w == 0:
        raise InputError(f"depth file {str(p)!r} holds no pixels (shape {h}x{w})")
    if h * w > MAX_FRAME_PIXELS:
        raise InputError(
            f"depth file {str(p)!r} claims a {h}x{w} frame; at most {MAX_FRAME_PIXELS} pixels "
            "(4096x4096) are read"
        )


def _load_npy(p: Path) -> NDArray[Any]:
    """The array of a ``.npy`` file, its header checked (2-D, size, dtype) before the data are
    read; big-endian data are converted to native byte order."""
    try:
        with p.open("rb") as f:
            version = np.lib.format.read_magic(f)
            if version == (1, 0):
                shape, fortran, dtype = np.lib.format.read_array_header_1_0(f)
            else:
                shape, fortran, dtype = np.lib.format.read_array_header_2_0(f)
            _check_size(p, shape)
            if dtype.newbyteorder("=") not in _DTYPES:
                raise InputError(
                    f"depth file {str(p)!r} has dtype {dtype}; use uint16 (raw units) or "
                    "float32/float64 (metres)"
                )
            arr = np.fromfile(f, dtype=dtype, count=shape[0] * shape[1])
    except InputError:
        raise
    except (ValueError, OSError, EOFError) as e:
        raise InputError(f"depth file {str(p)!r} is not a readable .npy array: {e}") from None
    if arr.size != shape[0] * shape[1]:
        raise InputError(
            f"depth file {str(p)!r} is not a readable .npy array: it ends after {arr.size} of "
            f"its {shape[0]}x{shape[1]} values"
        )
    arr = arr.reshape(shape, order="F" if fortran else "C")
    return np.ascontiguousarray(arr, dtype=arr.dtype.newbyteorder("="))


def load_depth(path: str | Path) -> NDArray[Any]:
    """A depth frame from ``.npy`` (uint16, float32 or float64; 2-D) or a 16-bit PNG (uint16)."""
    p = Path(path)
    suffix = p.suffix.lower()
    if suffix not in DEPTH_SUFFIXES:
        raise InputError(
            f"depth file {str(p)!r}: unsupported type {suffix or '(none)'}; "
            f"valid: {', '.join(DEPTH_SUFFIXES)}"
        )
    if not p.is_file():
        raise InputError(f"depth file {str(p)!r} does not exist")
    if suffix == ".npy":
        arr = _load_npy(p)
    else:
        try:
            with warnings.catch_warnings():
                # Pillow warns of a possible decompression bomb above 89 Mpx; the frame-size
                # cap below refuses far smaller frames before anything is decoded.
                warnings.simplefilter("ignore", Image.DecompressionBombWarning)
                im = Image.open(p)
            with im:
                _check_size(p, (im.height, im.width))
                mode = im.mode
                if mode not in ("I;16", "I;16B", "I;16L", "I"):
                    raise InputError(
                        f"depth file {str(p)!r} is a {mode} PNG; "
                        "a depth PNG must be 16-bit greyscale"
                    )
                arr = np.array(im)
        except InputError:
            raise
        except (OSError, ValueError, Image.DecompressionBombError) as e:
            raise InputError(f"depth file {str(p)!r} is not a readable PNG: {e}") from None
        if arr.dtype != np.uint16:
            if arr.min(initial=0) < 0 or arr.max(initial=0) > np.iinfo(np.uint16).max:
                raise InputError(f"depth file {str(p)!r} holds values outside 16 bits")
            arr = arr.astype(np.uint16)
    if arr.ndim != 2:
        raise InputError(f"depth file {str(p)!r} holds a {arr.ndim}-D array; expected (H, W)")
    out: NDArray[Any] = arr
    return out


def save_depth_png(path: str | Path, depth_raw: NDArray[np.uint16]) -> None:
    """Writes uint16 raw depth as a 16-bit greyscale PNG."""
    if depth_raw.dtype != np.uint16 or depth_raw.ndim != 2:
        raise InputError("save_depth_png needs a 2-D uint16 array")
    with StagedOutputs() as staged:  # whole or not at all: a failed save keeps the old file
        tmp = staged.path(path, "depth PNG")
        try:
            Image.fromarray(depth_raw).save(tmp)  # its suffix is the target's
        except (OSError, ValueError) as e:
            raise InputError(f"cannot write depth PNG {str(path)!r}: {e}") from None
