"""The arm and the person as geometry: arm shapes, clearance to the body, the self-filter.

Kinematics stays outside: every function takes link poses in the robot base frame, computed
by the caller's forward kinematics, as (N_configs, N_links, 4, 4) for a motion or
(N_links, 4, 4) for one configuration. Shapes are fixed in their link's frame (metres).

- :class:`Body`: a closed, outward-wound triangle mesh of the torso (robot base frame) and
  its signed-distance and clearance queries (Rust, parry's BVH).
- :class:`SelfFilter`: the arm at one configuration, inflated by a margin, as a test on
  camera-frame depth points; pass it to :func:`backstroke.plan_stroke` to keep the arm out
  of the profile.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from . import _core
from ._arrays import float64_array, real_number, short
from .errors import InputError
from .frames import MAX_CAMERA_DISTANCE_M, check_rigid

__all__ = [
    "Body",
    "Box",
    "Capsule",
    "ClearanceReport",
    "LinkShape",
    "SelfFilter",
    "Sphere",
    "ellipsoid_mesh",
]

_Vec3 = tuple[float, float, float]


def _vec3(owner: str, name: str, value: Sequence[float] | NDArray[np.float64]) -> _Vec3:
    arr = float64_array(value, f"{owner}: {name} must be 3 numbers (m)")
    if arr.shape != (3,):
        raise InputError(f"{owner}: {name} must be 3 numbers (m), got shape {arr.shape}")
    x, y, z = (float(v) for v in arr)
    if not all(math.isfinite(v) for v in (x, y, z)):
        raise InputError(f"{owner}: {name} must be finite, got {short(value)}")
    return (x, y, z)


def _positive(owner: str, name: str, value: float) -> float:
    v = real_number(f"{owner}: {name}", value)
    if not (math.isfinite(v) and v > 0.0):
        raise InputError(f"{owner}: {name} must be finite and > 0, got {short(value)}")
    return v


def _link(owner: str, link: int) -> int:
    if isinstance(link, bool) or not isinstance(link, int | np.integer) or link < 0:
        raise InputError(f"{owner}: link must be a non-negative link index, got {short(link)}")
    return int(link)


@dataclass(frozen=True)
class Capsule:
    """All points within ``radius_m`` of the segment ``a_m``–``b_m`` (link frame, m)."""

    link: int
    """Index of the carrying link along the link-pose arrays' link axis."""
    a_m: _Vec3
    """One end of the core segment, link frame (m)."""
    b_m: _Vec3
    """The other end, link frame (m)."""
    radius_m: float
    """Radius (m)."""
    name: str = "capsule"
    """Name used in messages (e.g. ``"forearm"``)."""

    def __post_init__(self) -> None:
        owner = f"capsule {self.name!r}"
        object.__setattr__(self, "link", _link(owner, self.link))
        object.__setattr__(self, "a_m", _vec3(owner, "a_m", self.a_m))
        object.__setattr__(self, "b_m", _vec3(owner, "b_m", self.b_m))
        object.__setattr__(self, "radius_m", _positive(owner, "radius_m", self.radius_m))

    def as_core(self) -> tuple[str, int, str, list[float]]:
        """The tuple the Rust core takes."""
        return ("capsule", self.link, self.name, [*self.a_m, *self.b_m, self.radius_m])


@dataclass(frozen=True)
class Sphere:
    """All points within ``radius_m`` of ``centre_m`` (link frame, m)."""

    link: int
    """Index of the carrying link."""
    centre_m: _Vec3
    """Centre, link frame (m)."""
    radius_m: float
    """Radius (m)."""
    name: str = "sphere"
    """Name used in messages."""

    def __post_init__(self) -> None:
        owner = f"sphere {self.name!r}"
        object.__setattr__(self, "link", _link(owner, self.link))
        object.__setattr__(self, "centre_m", _vec3(owner, "centre_m", self.centre_m))
        object.__setattr__(self, "radius_m", _positive(owner, "radius_m", self.radius_m))

    def as_core(self) -> tuple[str, int, str, list[float]]:
        """The tuple the Rust core takes."""
        return ("sphere", self.link, self.name, [*self.centre_m, self.radius_m])


@dataclass(frozen=True)
class Box:
    """A box aligned with its link frame's axes (m)."""

    link: int
    """Index of the carrying link."""
    centre_m: _Vec3
    """Centre, link frame (m)."""
    half_extents_m: _Vec3
    """Half the side lengths along the link's x, y, z (m)."""
    name: str = "box"
    """Name used in messages."""

    def __post_init__(self) -> None:
        owner = f"box {self.name!r}"
        object.__setattr__(self, "link", _link(owner, self.link))
        object.__setattr__(self, "centre_m", _vec3(owner, "centre_m", self.centre_m))
        half = _vec3(owner, "half_extents_m", self.half_extents_m)
        for h in half:
            _positive(owner, "half_extents_m", h)
        object.__setattr__(self, "half_extents_m", half)

    def as_core(self) -> tuple[str, int, str, list[float]]:
        """The tuple the Rust core takes."""
        return ("box", self.link, self.name, [*self.centre_m, *self.half_extents_m])


LinkShape = Capsule | Sphere | Box


def _shapes(shapes: Sequence[LinkShape]) -> list[tuple[str, int, str, list[float]]]:
    out = []
    for i, s in enumerate(shapes):
        if not isinstance(s, Capsule | Sphere | Box):
            raise InputError(f"arm shape {i} is a {type(s).__name__}; valid: Capsule, Sphere, Box")
        out.append(s.as_core())
    if not out:
        raise InputError("the arm needs at least one shape")
    return out


def _poses(name: str, poses: object, ndim: int) -> NDArray[np.float64]:
    arr = float64_array(poses, f"{name} must be an array of 4x4 poses")
    if arr.ndim != ndim or arr.shape[-2:] != (4, 4):
        want = "(N_configs, N_links, 4, 4)" if ndim == 4 else "(N_links, 4, 4)"
        raise InputError(f"{name} must have shape {want}, got {arr.shape}")
    return arr


def _touch(touch_allowed: Sequence[int]) -> list[int]:
    if isinstance(touch_allowed, str | bytes) or not isinstance(
        touch_allowed, Sequence | np.ndarray | set | frozenset
    ):
        raise InputError(
            "touch_allowed must be a sequence of link indices, got "
            f"{type(touch_allowed).__name__} {short(touch_allowed)}"
        )
    return [_link("touch_allowed", k) for k in touch_allowed]


@dataclass(frozen=True)
class ClearanceReport:
    """Closest approach to the body of every checked arm shape along a motion."""

    names: tuple[str, ...]
    """Names of the checked shapes (those not on a link allowed to touch), in input order."""
    shape_index: NDArray[np.int64]
    """(S,) index of each checked shape in the shape list passed."""
    link: NDArray[np.int64]
    """(S,) link of each checked shape."""
    min_distance_m: NDArray[np.float64]
    """(S,) smallest signed distance to the body over the motion (m; ≤ 0: touching/inside)."""
    sample: NDArray[np.int64]
    """(S,) configuration index where it occurs."""
    samples: int
    """Configurations in the motion."""
    mesh_queries: int
    """Shape–mesh queries run (the others were bounded away by motion coherence)."""
    tolerance_m: float
    """The true minima lie within this much below ``min_distance_m`` (0: exact)."""

    @property
    def closest(self) -> tuple[str, float, int]:
        """(name, distance_m, sample) of the shape that comes closest."""
        if not self.names:
            raise InputError("no shape was checked: every shape is on a link allowed to touch")
        i = int(np.argmin(self.min_distance_m))
        return (self.names[i], float(self.min_distance_m[i]), int(self.sample[i]))


class Body:
    """A person's body (the torso) as a closed, outward-wound triangle mesh in the robot base
    frame. The mesh is checked (closed, consistently wound, faces pointing outwards; exact
    duplicate vertices are welded) because inside and outside must be defined: penetration
    comes out negative and is refused, never mistaken for distance."""

    def __init__(self, vertices_m: NDArray[np.float64], faces: NDArray[np.integer[Any]]) -> None:
        v = float64_array(vertices_m, "body vertices must be numbers (V, 3) in m")
        f = np.asarray(faces)
        if v.ndim != 2 or v.shape[1] != 3:
            raise InputError(f"body vertices must have shape (V, 3), got {v.shape}")
        if f.ndim != 2 or f.shape[1] != 3 or not np.issubdtype(f.dtype, np.integer):
            raise InputError(f"body faces must be an integer (F, 3) array, got {f.dtype} {f.shape}")
        self._core = _core.Body(v, np.ascontiguousarray(f, dtype=np.int64))

    @property
    def n_triangles(self) -> int:
        """Triangles after welding duplicate vertices."""
        return self._core.n_triangles

    @property
    def volume_m3(self) -> float:
        """Enclosed volume (m³)."""
        return self._core.volume_m3

    def signed_distance(self, points_m: NDArray[np.floating[Any]]) -> NDArray[np.float64]:
        """Signed distances (m) of (N, 3) base-frame points to the surface: negative inside."""
        p = float64_array(points_m, "points must be numbers (N, 3) in m")
        if p.ndim != 2 or p.shape[1] != 3:
            raise InputError(f"points must have shape (N, 3), got {p.shape}")
        return self._core.signed_distance(p)

    def clearance(
        self,
        shapes: Sequence[LinkShape],
        link_poses: NDArray[np.float64],
        *,
        touch_allowed: Sequence[int] = (),
        tolerance_m: float = 0.0,
    ) -> ClearanceReport:
        """Closest approach of each shape not on a ``touch_allowed`` link (the contact pad)
        over a motion; ``link_poses`` is (N_configs, N_links, 4, 4) in the base frame.
        ``tolerance_m`` > 0 trades exactness for speed: each minimum is then at most that
        much above the true one (never below)."""
        tol = real_number("tolerance_m", tolerance_m)
        if not (math.isfinite(tol) and tol >= 0.0):
            raise InputError(f"tolerance_m must be finite and >= 0, got {tolerance_m!r}")
        raw = self._core.clearance(
            _shapes(shapes), _poses("link_poses", link_poses, 4), _touch(touch_allowed), tol
        )
        return ClearanceReport(
            names=tuple(raw["names"]),
            shape_index=np.asarray(raw["shape"], dtype=np.int64),
            link=np.asarray(raw["link"], dtype=np.int64),
            min_distance_m=raw["min_distance_m"],
            sample=np.asarray(raw["sample"], dtype=np.int64),
            samples=raw["samples"],
            mesh_queries=raw["mesh_queries"],
            tolerance_m=tol,
        )

    def check_clearance(
        self,
        shapes: Sequence[LinkShape],
        link_poses: NDArray[np.float64],
        clearance_m: float,
        *,
        touch_allowed: Sequence[int] = (),
    ) -> None:
        """Raises :class:`~backstroke.errors.SafetyError` (with ``waypoint`` = the
        configuration index) if any shape not on a ``touch_allowed`` link comes closer than
        ``clearance_m`` (> 0) to the body anywhere along the motion; exact at the threshold."""
        self._core.check_clearance(
            _shapes(shapes),
            _poses("link_poses", link_poses, 4),
            _touch(touch_allowed),
            real_number("clearance_m", clearance_m),
        )


@dataclass(frozen=True)
class SelfFilter:
    """The arm at one configuration, every shape inflated by ``margin_m``, as a test on
    camera-frame points: depth pixels on it are the robot, not the back."""

    shapes: tuple[LinkShape, ...]
    """The arm's shapes (link frames)."""
    link_poses: NDArray[np.float64]
    """(N_links, 4, 4) link poses in the robot base frame at the measured configuration."""
    T_robot_camera: NDArray[np.float64]
    """(4, 4) maps camera-frame points into the robot base frame."""
    margin_m: float = 0.01
    """How far beyond each shape a point still counts as the robot (m, ≥ 0)."""

    def __post_init__(self) -> None:
        object.__setattr__(self, "shapes", tuple(self.shapes))
        _shapes(self.shapes)
        poses = _poses("link_poses", self.link_poses, 3).copy()
        poses.flags.writeable = False
        object.__setattr__(self, "link_poses", poses)
        T = check_rigid("T_robot_camera", self.T_robot_camera, MAX_CAMERA_DISTANCE_M)
        T.flags.writeable = False
        object.__setattr__(self, "T_robot_camera", T)
        m = real_number("margin_m", self.margin_m)
        if not (math.isfinite(m) and m >= 0.0):
            raise InputError(f"margin_m must be finite and >= 0, got {self.margin_m!r}")
        object.__setattr__(self, "margin_m", m)
        # Validates shapes against the poses (link indices, rigidity) once, up front.
        self.on_robot(np.zeros((0, 3)))

    def as_core(
        self,
    ) -> tuple[
        list[tuple[str, int, str, list[float]]], NDArray[np.float64], NDArray[np.float64], float
    ]:
        """The tuple the Rust core takes (``plan_stroke(robot_capsules=...)``)."""
        return (_shapes(self.shapes), self.link_poses, self.T_robot_camera, self.margin_m)

    def on_robot(self, points_camera: NDArray[np.floating[Any]]) -> NDArray[np.bool_]:
        """For (N, 3) or (H, W, 3) camera-frame points (m; float32 or float64, NaN = hole):
        a mask of shape (N,) or (H, W), true where the point lies on the inflated arm."""
        p = _points(points_camera)
        flat = np.ascontiguousarray(p.reshape(-1, 3))
        mask = _core.self_filter_mask(flat, *self.as_core())
        return mask.reshape(p.shape[:-1])

    def remove(self, points_camera: NDArray[np.floating[Any]]) -> NDArray[np.floating[Any]]:
        """A copy of the points with those on the arm set to NaN (holes stay NaN)."""
        out = _points(points_camera).copy()
        out[self.on_robot(out)] = np.nan
        return out


def _points(points: object) -> NDArray[np.floating[Any]]:
    """Camera-frame points as float32 (kept) or float64 (anything else numeric)."""
    p = points if isinstance(points, np.ndarray) and points.dtype == np.float32 else None
    if p is None:
        p = float64_array(points, "points must be numbers (N, 3) or (H, W, 3) in m")
    if p.ndim not in (2, 3) or p.shape[-1] != 3:
        raise InputError(f"points must have shape (N, 3) or (H, W, 3), got {p.shape}")
    return p


def ellipsoid_mesh(
    centre_m: Sequence[float] | NDArray[np.float64],
    semi_axes_m: Sequence[float] | NDArray[np.float64],
    *,
    n_lat: int = 24,
    n_lon: int = 32,
) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """A closed, outward-wound UV ellipsoid (vertices (V, 3) m, faces (F, 3)): a simple torso
    for tests and benchmarks. ``n_lat`` rings from pole to pole, ``n_lon`` around."""
    c = _vec3("ellipsoid", "centre_m", centre_m)
    ax = _vec3("ellipsoid", "semi_axes_m", semi_axes_m)
    if n_lat < 2 or n_lon < 3:
        raise InputError(f"ellipsoid needs n_lat >= 2 and n_lon >= 3, got {n_lat}, {n_lon}")
    th = np.pi * np.arange(1, n_lat) / n_lat
    ph = 2 * np.pi * np.arange(n_lon) / n_lon
    ring = np.stack(
        [
            np.outer(np.sin(th), np.cos(ph)) * ax[0],
            np.outer(np.sin(th), np.sin(ph)) * ax[1],
            np.repeat(np.cos(th)[:, None], n_lon, axis=1) * ax[2],
        ],
        axis=-1,
    ).reshape(-1, 3)
    v = np.vstack([[0.0, 0.0, ax[2]], ring, [0.0, 0.0, -ax[2]]]) + np.asarray(c)
    bottom = len(v) - 1

    def idx(i: int, j: int) -> int:
        return 1 + (i - 1) * n_lon + j % n_lon

    faces: list[tuple[int, int, int]] = []
    for j in range(n_lon):
        faces.append((0, idx(1, j), idx(1, j + 1)))
        faces.append((bottom, idx(n_lat - 1, j + 1), idx(n_lat - 1, j)))
    for i in range(1, n_lat - 1):
        for j in range(n_lon):
            a, b, cc, d = idx(i, j), idx(i, j + 1), idx(i + 1, j), idx(i + 1, j + 1)
            faces.append((a, cc, d))
            faces.append((a, d, b))
    return v, np.asarray(faces, dtype=np.int64)
