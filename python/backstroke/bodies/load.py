"""``load_body(spec)``: a body from a mesh file, a shipped sample or an ANNY phenotype.

- a FILE: OBJ, PLY, STL, GLB/GLTF, OFF (through trimesh; every part of a scene merged).
  Metres, z up, the person facing −y so the back faces +y;
- ``sample:NAME``: one of the pre-generated ANNY bodies shipped with the package
  (:func:`list_samples`; no optional dependency needed);
- ``anny:gender=..,age=..,muscle=..,weight=..,height=..,proportions=..[,posture=..]``: an ANNY
  body generated now (extra ``[anny]``); unnamed keys default to 0.5 (age 0.8, posture
  seated); adults only.

``yaw_deg`` turns the body about z (for meshes facing another heading). Every body is checked
(:func:`backstroke.bodies.check.check_body`), then refined by ``subdivisions`` Loop
subdivisions (default :data:`~backstroke.bodies.smooth.SUBDIVISIONS`: the smooth surface the
mesh stands for, which the simulation's camera, height field and truth normals all use;
:mod:`backstroke.bodies.smooth`) before it is returned.
"""

from __future__ import annotations

import json
import math
from functools import lru_cache
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from .._items import comma_items
from ..errors import InputError
from .anny import PHENOTYPE_KEYS, POSTURES, AnnyPhenotype, anny_body
from .check import check_body
from .mesh import BodyMesh
from .smooth import SUBDIVISIONS, check_subdivisions, smooth_body

__all__ = ["list_samples", "load_body", "parse_anny_spec", "sample_index"]

_FILE_SUFFIXES = (".obj", ".ply", ".stl", ".glb", ".gltf", ".off")


def _data_dir() -> Path:
    return Path(str(resources.files("backstroke") / "data" / "bodies"))


@lru_cache(maxsize=1)
def sample_index() -> dict[str, dict[str, Any]]:
    """The shipped samples' index: name → {file, phenotype, description}."""
    path = _data_dir() / "index.json"
    try:
        return dict(json.loads(path.read_text())["samples"])
    except (OSError, ValueError, KeyError) as e:
        raise InputError(f"the shipped body samples' index {path} is unreadable: {e}") from None


def list_samples() -> list[str]:
    """Names of the shipped sample bodies."""
    return sorted(sample_index())


def _load_sample(name: str) -> BodyMesh:
    index = sample_index()
    if name not in index:
        raise InputError(f"no shipped body sample {name!r}; available: {', '.join(sorted(index))}")
    entry = index[name]
    with np.load(_data_dir() / entry["file"]) as z:
        v = z["vertices_m"].astype(np.float64)
        f = z["faces"].astype(np.int64)
    return BodyMesh(v, f, f"sample:{name}", dict(entry["phenotype"]))


def parse_anny_spec(text: str) -> AnnyPhenotype:
    """``gender=1,age=0.8,...[,posture=seated]`` → :class:`AnnyPhenotype` (unknown keys,
    repeated keys, non-numbers and empty items — ``gender=1,,age=0.8`` — refused; ``""`` is
    every default)."""
    values: dict[str, Any] = {}
    for item in comma_items(text, "anny spec"):
        key, sep, value = item.partition("=")
        key = key.strip()
        if not sep:
            raise InputError(f"anny spec item {item!r} must be key=value")
        if key not in (*PHENOTYPE_KEYS, "posture"):
            raise InputError(
                f"unknown anny key {key!r}; valid: {', '.join(PHENOTYPE_KEYS)}, posture "
                f"({'|'.join(POSTURES)})"
            )
        if key in values:
            raise InputError(f"anny key {key!r} given twice")
        if key == "posture":
            values[key] = value.strip()
        else:
            try:
                values[key] = float(value)
            except ValueError:
                raise InputError(f"anny {key} must be a number, got {value!r}") from None
    return AnnyPhenotype(**values)


def _load_file(path: Path) -> BodyMesh:
    if not path.is_file():
        raise InputError(f"body mesh file {str(path)!r} does not exist")
    if path.suffix.lower() not in _FILE_SUFFIXES:
        raise InputError(
            f"body mesh {path.name!r}: unsupported format; use one of {', '.join(_FILE_SUFFIXES)}"
        )
    try:
        import trimesh
    except ImportError as e:
        raise InputError(f"loading mesh files needs trimesh ({e}): pip install trimesh") from None
    try:
        loaded = trimesh.load(str(path), force="mesh", process=False)
    except Exception as e:  # trimesh raises many kinds for a malformed file
        raise InputError(f"body mesh {path.name!r} could not be read: {e}") from None
    if not isinstance(loaded, trimesh.Trimesh) or len(loaded.faces) == 0:
        raise InputError(f"body mesh {path.name!r} holds no triangles")
    # weld exact duplicates (STL stores every triangle's corners separately)
    v, inv = np.unique(np.asarray(loaded.vertices, dtype=np.float64), axis=0, return_inverse=True)
    f = inv.reshape(-1)[np.asarray(loaded.faces, dtype=np.int64)]
    return BodyMesh(v, f, path.name)


def load_body(spec: str, *, yaw_deg: float = 0.0, subdivisions: int = SUBDIVISIONS) -> BodyMesh:
    """The body ``spec`` names (see the module doc), turned by ``yaw_deg`` about z, checked
    and refined by ``subdivisions`` Loop subdivisions (0: the mesh as stored). Raises
    :class:`InputError` with the reason."""
    if not isinstance(spec, str) or not spec.strip():
        raise InputError("a body spec must be a file path, sample:NAME or anny:KEY=VALUE,...")
    if not math.isfinite(yaw_deg):
        raise InputError(f"body yaw must be finite, got {yaw_deg!r}")
    check_subdivisions(subdivisions)
    spec = spec.strip()
    if spec.startswith("sample:"):
        body = _load_sample(spec[len("sample:") :])
    elif spec.startswith("anny:"):
        body = anny_body(parse_anny_spec(spec[len("anny:") :]))
    else:
        body = _load_file(Path(spec))
    if yaw_deg:
        body = body.yawed(math.radians(yaw_deg))
    # checked as given (the refusals name the user's mesh; Loop's scheme keeps a closed,
    # consistently wound region closed and wound alike), then refined
    return smooth_body(check_body(body), subdivisions)
