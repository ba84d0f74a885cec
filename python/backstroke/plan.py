"""``plan_stroke``: depth frame + start/via/end pixels → the stroke, as a StrokePlan.

``method="surface"`` (the default) fits the back around the path as one smooth surface and
follows the path on it with full 3D normals (``rust/core/src/surface``); ``"cubic"`` is the
paper's section II (one cubic of one image line), ``"linear"`` the straight baseline.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, Literal, cast

import numpy as np
from numpy.typing import NDArray

from . import _core
from ._arrays import float64_array
from ._plan_args import count, filter_args, flag, number, pixel, via_pixels
from .camera import (
    DEFAULT_MAX_DEPTH_M,
    DEFAULT_MIN_DEPTH_M,
    Intrinsics,
    as_depth_array,
    check_intrinsics,
)
from .errors import InputError
from .frames import MAX_CAMERA_DISTANCE_M, check_offset, check_rigid
from .scene import SelfFilter
from .stroke_plan import StrokePlan

__all__ = ["LATERAL", "METHODS", "StrokePlan", "plan_stroke"]

Method = Literal["surface", "cubic", "linear"]
#: Every planning method; the first is the default.
METHODS: tuple[str, ...] = ("surface", "cubic", "linear")
#: Radius (m) over which the surface's normal is averaged for the tool. Measured on ANNY
#: backs (README, "The back as a surface"): 5 mm keeps the tool on the normal under the pad's
#: centre; the whole 4 cm pad (0.02) departs from it by 0.8° mean on a curved back.
DEFAULT_PAD_RADIUS_M = 0.005
#: Half-width of the band of depth pixels the surface is fitted to, on the back (m).
DEFAULT_BAND_M = 0.04
#: Extra length beyond each end of the path the surface is fitted over, where there is data (m).
DEFAULT_MARGIN_M = 0.03
#: Knot spacing of the surface's B-spline (m). 1 cm follows the shoulder-blade edges and the
#: spine's groove; the noise-scaled penalty keeps it stiff on a noisy frame (README).
DEFAULT_KNOT_M = 0.01
#: Relative weight of the surface's third-difference penalty at a residual scale of 1 mm
#: (one D435 frame at 0.55 m); refits scale it with the squared residual scale unless
#: ``adaptive_penalty=False``.
DEFAULT_PENALTY = 0.05
#: Whether the surface's last robust refit lowers its penalty (to a quarter at most) where
#: the previous fit's residuals show local structure beyond the noise, on averaged frames
#: (residual scale below 0.75 mm; a single D435 frame keeps the global penalty) (README,
#: "Unseen bodies"); the core's ``SurfaceConfig::local_penalty``.
DEFAULT_LOCAL_PENALTY = True
#: Where a 3 × 3 window of the fit's bins (half a knot square) holds standardised mean
#: residuals whose sum of squares exceeds this, the surface adds a patch on knots half as far
#: apart, fitted to the residuals there: a bump narrower than a knot span (a thin back's
#: spinous processes) that no noise explains. Noise alone makes the sum a χ² with 9 degrees
#: of freedom (beyond 40 in one window of 130,000); the window's residuals must also cohere
#: (neighbouring bins of one sign: README, "Detail only where the residuals cohere"), which the
#: tails of noise seldom do. On averaged frames only (residual scale
#: 0.1–0.75 mm, as the local penalty, and not a frame rounded to its depth unit with less
#: noise than a third of the unit, whose residuals are the rounding's steps); 0 turns it off
#: (README, "Detail where the knots cannot follow"); the core's
#: ``SurfaceConfig::detail_threshold``.
DEFAULT_DETAIL_THRESHOLD = 40.0
#: The tightest bend of the back along the path the pad follows (m): a surface plan whose
#: tool normal — or the normal of the depth pixels within 1 cm of its waypoints, which a noisy
#: frame's stiff fit cannot smooth — turns faster than a bend of this radius (19° within
#: 10 mm of path) is refused with a FitError naming where — a fold or crease of the skin. The
#: sharpest bend on the shipped and drawn ANNY backs turns about 9° per cm, a heavy body's
#: skin fold 27° and more (README, "Folds"). 0 accepts any bend.
DEFAULT_MIN_BEND_RADIUS_M = 0.03
#: How far across the path, on both sides, the back must hold inlier depth (m): nearer the
#: body's edge (the flank seen at grazing incidence, the wall beyond) the pad overhangs it and
#: the normal is untrustworthy (5–11° off on the analytic back within 1.3 cm of its
#: silhouette), so a surface plan that stays nearer than this for more than ``max_gap_m`` is
#: refused with a FitError naming where and on which side. 0 turns the check off.
DEFAULT_EDGE_MARGIN_M = 0.015
#: The largest residual scale of the surface fit (m; the MAD of its residuals) whose frame is
#: trusted: one D435 frame at 848×480 reads about 1 mm at 0.55 m and 4 mm at 1 m; a frame
#: several times noisier than that (sunlight, a dark or glossy back, a failing camera) is
#: refused with a FitError saying so. At 4× a D435's noise at 0.55 m (4.5 mm) the surface's
#: normal is still 1.0° / 1.8° (mean / max) from the exact one on the analytic back, at 8×
#: 2.2° / 3.5° (README, "Noisy frames"). 0 turns the check off.
DEFAULT_MAX_NOISE_M = 0.005
#: Across-stroke placement: ``constant`` holds it (the paper's x = const), ``in_plane`` keeps
#: the waypoints on the stroke plane through the optical centre (the pixels' own line).
LATERAL: tuple[str, ...] = ("constant", "in_plane")


def _readonly(a: NDArray[Any]) -> NDArray[Any]:
    a.setflags(write=False)  # a third of `a.flags.writeable = False`'s cost
    return a


_IDENTITY = _readonly(np.eye(4))
_CONSTANT_ROLL: dict[int, NDArray[np.float64]] = {}


def plan_stroke(
    depth: NDArray[Any],
    intrinsics: Intrinsics,
    start: Sequence[float],
    end: Sequence[float],
    *,
    method: str = "surface",
    via: Sequence[Sequence[float]] = (),
    lateral: str = "constant",
    step_m: float = 0.001,
    band_px: int = 0,
    T_robot_camera: NDArray[np.float64] | None = None,
    press_depth_m: float = 0.0,
    min_depth_m: float = DEFAULT_MIN_DEPTH_M,
    max_depth_m: float = DEFAULT_MAX_DEPTH_M,
    min_points: int | None = None,
    max_gap_m: float = 0.03,
    max_extrapolation_m: float = 0.01,
    self_filter: SelfFilter | None = None,
    pad_radius_m: float = DEFAULT_PAD_RADIUS_M,
    band_m: float = DEFAULT_BAND_M,
    margin_m: float = DEFAULT_MARGIN_M,
    knot_m: float = DEFAULT_KNOT_M,
    penalty: float = DEFAULT_PENALTY,
    adaptive_penalty: bool = True,
    local_penalty: bool = DEFAULT_LOCAL_PENALTY,
    min_bend_radius_m: float = DEFAULT_MIN_BEND_RADIUS_M,
    edge_margin_m: float = DEFAULT_EDGE_MARGIN_M,
    max_noise_m: float = DEFAULT_MAX_NOISE_M,
    detail_threshold: float = DEFAULT_DETAIL_THRESHOLD,
) -> StrokePlan:
    """Plans a stroke from pixel ``start`` to pixel ``end`` (each (u, v)) on a depth frame.

    ``depth``: (H, W) uint16 raw units (× ``intrinsics.depth_scale``) or float metres; 0 and NaN
    are holes. ``method``: ``"surface"`` (default) fits the back within ``band_m`` across the
    path and ``margin_m`` beyond its ends as one smooth surface (B-spline, knots ``knot_m``
    apart, third-difference ``penalty`` at a 1 mm residual scale, scaled with the squared
    residual scale of each refit when ``adaptive_penalty``, lowered where the residuals show
    the back's local detail when ``local_penalty``, with a finer patch added where a bump
    narrower than a knot span leaves residuals beyond ``detail_threshold`` (0: none); robust to
    holes, flying pixels, the wall, a hand or the arm) and places waypoints
    every ``step_m`` of arc length along the path on it, the tool's z along the inward normal
    averaged over the pad (``pad_radius_m``), y along the path; ``via`` pixels make the path a
    smooth curve through them; a path along which the back bends more tightly than a radius
    of ``min_bend_radius_m`` (a fold of the skin) is refused, as is one beside which the skin
    folds across the path that tightly and, a centimetre to either side, lies more than 6° off
    the tool's normal (a fold parallel to the path the pad would rest across; checked while
    ``min_bend_radius_m`` > 0), and one that runs nearer than ``edge_margin_m`` to the back's
    edge on either side (the pad would overhang it) or ends on it or before a hole (the back
    seen, unbroken, for less than the pad's radius beyond an end: ``pad_radius_m``, and 5 mm
    at least; checked while ``edge_margin_m`` > 0, when ``pad_radius_m`` may not exceed
    ``margin_m``), and a frame whose fit leaves a residual scale above ``max_noise_m`` (far
    noisier than a depth camera).
    ``"cubic"`` follows the robust cubic fit of the profile (the paper); ``"linear"`` is the
    straight chord between the same end points at one orientation (``lateral`` and ``band_px``
    apply to these two only; no ``via``). ``lateral``: ``"constant"`` holds the across-stroke
    coordinate (the paper's x) constant; ``"in_plane"`` keeps the waypoints on the stroke plane
    through the camera centre. ``max_gap_m`` bounds a stretch without data along the path,
    ``max_extrapolation_m`` how far an end pixel may lie beyond the data (for the surface, with
    ``edge_margin_m`` > 0, the back must also go on past each end as above); ``min_points``
    (default 20 samples for a profile, 50 for a surface) the data needed. ``T_robot_camera``
    (4×4), when given, expresses ``positions``/``poses``/``normals`` in the robot base frame.
    ``self_filter`` (the arm at its measured configuration) drops depth pixels on the arm
    inside the same Rust call. Raises :class:`InputError` for malformed input (naming the
    argument) and :class:`FitError` when the depth data cannot support the fit.
    """
    # The common case — a native frame of the right shape, pixel tuples of floats, float
    # settings, no via, transform or filter — by identity and type tests alone, the core called
    # by position: on a cache the 2 ms core call has just flushed, every Python line and every
    # keyword matched costs. Anything else takes the checked paths below.
    common = (
        type(start) is tuple
        and type(end) is tuple
        and len(start) == 2
        and len(end) == 2
        and type(start[0]) is type(start[1]) is type(end[0]) is type(end[1]) is float
        and type(depth) is np.ndarray
        and (depth.dtype is _U16 or depth.dtype is _F32)
        and type(via) is tuple
        and len(via) == 0
        and T_robot_camera is None
        and self_filter is None
        and min_points is None
        and type(band_px) is int
        and 0 <= band_px <= 50
        and type(lateral) is str
        and (lateral == "constant" or lateral == "in_plane")
        and type(step_m) is type(press_depth_m) is type(min_depth_m) is float
        and type(max_depth_m) is type(max_gap_m) is type(max_extrapolation_m) is float
        and type(intrinsics) is Intrinsics
        and depth.shape == (intrinsics.height, intrinsics.width)
    )
    if method == "surface":
        if (
            common
            and type(adaptive_penalty) is type(local_penalty) is bool
            and type(pad_radius_m) is type(band_m) is type(margin_m) is type(knot_m) is float
            and type(penalty) is type(min_bend_radius_m) is type(edge_margin_m) is float
            and type(max_noise_m) is type(detail_threshold) is float
        ):
            raw = _core.plan_surface_stroke(
                depth,
                intrinsics.as_core(),
                intrinsics.depth_scale,
                [start, end],  # type: ignore[list-item]  # tuples of floats: `common`
                step_m,
                band_m,
                margin_m,
                knot_m,
                pad_radius_m,
                min_depth_m,
                max_depth_m,
                press_depth_m,
                50,
                max_gap_m,
                max_extrapolation_m,
                1.0,
                penalty,
                adaptive_penalty,
                local_penalty,
                min_bend_radius_m,
                edge_margin_m,
                max_noise_m,
                None,
                None,
                detail_threshold,
            )
            return _stroke_plan(
                raw,
                "camera",
                _IDENTITY,
                start,  # type: ignore[arg-type]  # tuples of floats: `common`
                end,  # type: ignore[arg-type]
                press_depth_m,
                step_m,
                (),
                pad_radius_m,
            )
        return _plan_surface(
            depth,
            intrinsics,
            start,
            end,
            via,
            lateral,
            band_px,
            step_m,
            press_depth_m,
            T_robot_camera,
            (
                min_depth_m,
                max_depth_m,
                min_points,
                max_gap_m,
                max_extrapolation_m,
                pad_radius_m,
                band_m,
                margin_m,
                knot_m,
                penalty,
                min_bend_radius_m,
                edge_margin_m,
                max_noise_m,
                detail_threshold,
            ),
            self_filter,
            adaptive_penalty,
            local_penalty,
        )
    if method not in METHODS:
        raise InputError(f"method must be one of {', '.join(METHODS)}, got {method!r}")
    if common:
        raw = _core.plan_stroke(
            depth,
            intrinsics.as_core(),
            intrinsics.depth_scale,
            start,  # type: ignore[arg-type]  # a tuple of floats: `common`
            end,  # type: ignore[arg-type]
            method,
            lateral,
            step_m,
            band_px,
            min_depth_m,
            max_depth_m,
            press_depth_m,
            20,
            max_gap_m,
            max_extrapolation_m,
        )
        return _profile_plan(raw, lateral, start, end, press_depth_m, step_m, None)  # type: ignore[arg-type]
    start_px, end_px = pixel("start", start), pixel("end", end)
    arr = as_depth_array(depth, intrinsics)
    capsules = None if self_filter is None else filter_args(self_filter)
    step = number("step_m", step_m)
    press = number("press_depth_m", press_depth_m)
    if lateral not in LATERAL:
        raise InputError(f"lateral must be one of {', '.join(LATERAL)}, got {lateral!r}")
    if via_pixels(via):
        raise InputError(f"via pixels need method='surface'; {method!r} follows one image line")
    raw = _core.plan_stroke(
        arr,
        intrinsics.as_core(),
        intrinsics.depth_scale,
        start_px,
        end_px,
        method=method,
        lateral=lateral,
        step_m=step,
        band_px=count("band_px", band_px, 0, 50),
        min_depth_m=number("min_depth_m", min_depth_m),
        max_depth_m=number("max_depth_m", max_depth_m),
        press_depth_m=press,
        min_points=20 if min_points is None else count("min_points", min_points, 0, 1_000_000),
        max_gap_m=number("max_gap_m", max_gap_m),
        max_extrapolation_m=number("max_extrapolation_m", max_extrapolation_m),
        robot_capsules=capsules,
    )
    T = (
        None
        if T_robot_camera is None
        else check_rigid("T_robot_camera", T_robot_camera, MAX_CAMERA_DISTANCE_M)
    )
    return _profile_plan(raw, lateral, start_px, end_px, press, step, T)


def _profile_plan(
    raw: dict[str, Any],
    lateral: str,
    start_px: tuple[float, float],
    end_px: tuple[float, float],
    press_depth_m: float,
    step_m: float,
    T_robot_camera: NDArray[np.float64] | None,
) -> StrokePlan:
    """The cubic/linear plan from the core's dict (its fields' names, camera frame, arrays
    read-only): the lateral tilt added, and everything moved into the robot frame when
    ``T_robot_camera`` (checked rigid) is given."""
    poses_camera: NDArray[np.float64] = raw["poses"]
    n = poses_camera.shape[0]
    if lateral == "constant":
        roll = _CONSTANT_ROLL.get(n)
        if roll is None:
            roll = _CONSTANT_ROLL.setdefault(n, _readonly(np.zeros(n)))
    else:
        roll = _readonly(_roll(poses_camera[:, :3, 1], raw["normals_camera"]))
    raw["roll_rad"] = roll
    raw["arc_m"] = None
    if T_robot_camera is None:
        frame, T = "camera", _IDENTITY
    else:
        frame, T = "robot", _readonly(T_robot_camera)
        poses = _core.transform_poses(poses_camera, T)
        raw["poses"] = _readonly(poses)
        raw["normals"] = _readonly(raw["normals_camera"] @ T[:3, :3].T)
        raw["positions"] = _readonly(np.ascontiguousarray(poses[:, :3, 3]))
    return _stroke_plan(raw, frame, T, start_px, end_px, press_depth_m, step_m, (), 0.0)


def _stroke_plan(
    raw: dict[str, Any],
    frame: str,
    T_frame_camera: NDArray[np.float64],
    start_px: tuple[float, float],
    end_px: tuple[float, float],
    press_depth_m: float,
    step_m: float,
    via_px: tuple[tuple[float, float], ...],
    pad_radius_m: float,
) -> StrokePlan:
    """The plan whose fields are the core's dict ``raw`` (its other fields under their names,
    arrays read-only) and the ones Python knows, set here: without the frozen dataclass's
    per-field ``object.__setattr__`` (it validates nothing)."""
    raw["frame"] = frame
    raw["T_frame_camera"] = T_frame_camera
    raw["start_px"] = start_px
    raw["end_px"] = end_px
    raw["press_depth_m"] = press_depth_m
    raw["step_m"] = step_m
    raw["via_px"] = via_px
    raw["pad_radius_m"] = pad_radius_m
    plan = object.__new__(StrokePlan)
    object.__setattr__(plan, "__dict__", raw)
    return plan


def _roll(tangent: NDArray[np.float64], normal: NDArray[np.float64]) -> NDArray[np.float64]:
    """atan2(n·b, −n·z), b = unit(t × z) (see ``StrokePlan.roll_rad``)."""
    b = np.stack([tangent[:, 1], -tangent[:, 0], np.zeros(len(tangent))], axis=1)
    norm = np.linalg.norm(b, axis=1, keepdims=True)
    b = np.divide(b, norm, out=np.zeros_like(b), where=norm > 1e-9)
    return np.asarray(np.arctan2(np.sum(normal * b, axis=1), -normal[:, 2]), dtype=np.float64)


#: The names of ``_plan_surface``'s ``numbers``, in order.
_SURFACE_NUMBERS = (
    "min_depth_m",
    "max_depth_m",
    "min_points",
    "max_gap_m",
    "max_extrapolation_m",
    "pad_radius_m",
    "band_m",
    "margin_m",
    "knot_m",
    "penalty",
    "min_bend_radius_m",
    "edge_margin_m",
    "max_noise_m",
    "detail_threshold",
)
_U16, _F32 = np.dtype(np.uint16), np.dtype(np.float32)


def _plan_surface(
    depth: object,
    intrinsics: Intrinsics,
    start: object,
    end: object,
    via: Sequence[Sequence[float]],
    lateral: str,
    band_px: object,
    step_m: object,
    press_depth_m: object,
    T_robot_camera: object,
    numbers: tuple[object, ...],
    self_filter: SelfFilter | None,
    adaptive_penalty: object,
    local_penalty: object = DEFAULT_LOCAL_PENALTY,
) -> StrokePlan:
    """``plan_stroke(method="surface")`` off its common case: every argument checked (named
    in an InputError when malformed), the core's dict made the plan's."""
    check_intrinsics(intrinsics)
    if type(start) is tuple and len(start) == 2 and type(start[0]) is type(start[1]) is float:
        start_px = cast("tuple[float, float]", start)
    else:
        start_px = pixel("start", start)
    if type(end) is tuple and len(end) == 2 and type(end[0]) is type(end[1]) is float:
        end_px = cast("tuple[float, float]", end)
    else:
        end_px = pixel("end", end)
    if (
        type(depth) is np.ndarray
        and (depth.dtype is _U16 or depth.dtype is _F32)
        and depth.shape == (intrinsics.height, intrinsics.width)
    ):
        arr: NDArray[Any] = depth
    else:
        arr = as_depth_array(depth, intrinsics)
    capsules = None if self_filter is None else filter_args(self_filter)
    step = step_m if type(step_m) is float else number("step_m", step_m)
    press = (
        press_depth_m if type(press_depth_m) is float else number("press_depth_m", press_depth_m)
    )
    checked = [
        v if type(v) is float else number(name, v)
        for name, v in zip(_SURFACE_NUMBERS, numbers, strict=True)
        if name != "min_points"
    ]
    min_d, max_d, max_gap, max_extra, pad, band, margin, knot, penalty, min_bend, edge = checked[
        :11
    ]
    max_noise, detail = checked[11], checked[12]
    min_points = numbers[2]
    points = 50 if min_points is None else count("min_points", min_points, 0, 1_000_000)
    adaptive = (
        adaptive_penalty
        if type(adaptive_penalty) is bool
        else flag("adaptive_penalty", adaptive_penalty)
    )
    local = local_penalty if type(local_penalty) is bool else flag("local_penalty", local_penalty)
    # lateral and band_px shape the cubic/linear profile only (the surface's band is band_m),
    # but they are still checked, so a typo is refused whatever the method.
    if lateral not in LATERAL:
        raise InputError(f"lateral must be one of {', '.join(LATERAL)}, got {lateral!r}")
    if not (type(band_px) is int and 0 <= band_px <= 50):
        count("band_px", band_px, 0, 50)
    if type(via) is tuple and len(via) == 0:
        via_px: tuple[tuple[float, float], ...] = ()
    else:
        via_px = via_pixels(via)
    if T_robot_camera is None:
        frame, T = "camera", _IDENTITY
        transform = None
    else:
        frame = "robot"
        # the core checks rigidity; the numbers are checked here (no bool, complex, text)
        T = _readonly(
            float64_array(T_robot_camera, "T_robot_camera must be a 4x4 matrix of numbers").copy()
        )
        if T.shape != (4, 4):
            raise InputError(f"T_robot_camera must be a 4x4 matrix, got shape {T.shape}")
        if np.isfinite(T).all():
            check_offset("T_robot_camera", T, MAX_CAMERA_DISTANCE_M)
        transform = T
    raw = _core.plan_surface_stroke(
        arr,
        intrinsics.as_core(),
        intrinsics.depth_scale,
        [start_px, *via_px, end_px],
        step_m=step,
        band_m=band,
        margin_m=margin,
        knot_m=knot,
        pad_radius_m=pad,
        min_depth_m=min_d,
        max_depth_m=max_d,
        press_depth_m=press,
        min_points=points,
        max_gap_m=max_gap,
        max_extrapolation_m=max_extra,
        penalty=penalty,
        adaptive_penalty=adaptive,
        local_penalty=local,
        min_bend_radius_m=min_bend,
        edge_margin_m=edge,
        max_noise_m=max_noise,
        robot_capsules=capsules,
        transform=transform,
        detail_threshold=detail,
    )
    return _stroke_plan(raw, frame, T, start_px, end_px, press, step, via_px, pad)
