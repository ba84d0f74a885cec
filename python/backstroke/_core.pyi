# Stubs of the Rust extension backstroke._core (checked by mypy.stubtest).
from typing import Any, final

import numpy as np
from numpy.typing import NDArray

__all__ = [
    "Body",
    "LinkChain",
    "SurfacePath",
    "UrKinematics",
    "__version__",
    "check_rigid",
    "curve_poses",
    "deproject",
    "fit_cubic",
    "fit_robust_line",
    "last_call_s",
    "plan_stroke",
    "plan_surface_stroke",
    "profile_lines",
    "profile_offset_fit",
    "resample_path",
    "resample_within_limits",
    "self_filter_mask",
    "splice_blend",
    "blend_excess",
    "splice_within_limits",
    "surface_path_poses",
    "transform_poses",
]

__version__: str

_IntrinsicsTuple = tuple[int, int, float, float, float, float]
_ShapeTuple = tuple[str, int, str, list[float]]

def deproject(
    depth: NDArray[Any],
    intrinsics: _IntrinsicsTuple,
    depth_scale: float,
    min_depth_m: float,
    max_depth_m: float,
) -> NDArray[np.float32]: ...
def plan_stroke(
    depth: NDArray[Any],
    intrinsics: _IntrinsicsTuple,
    depth_scale: float,
    start_px: tuple[float, float],
    end_px: tuple[float, float],
    method: str,
    lateral: str,
    step_m: float,
    band_px: int,
    min_depth_m: float,
    max_depth_m: float,
    press_depth_m: float,
    min_points: int,
    max_gap_m: float,
    max_extrapolation_m: float,
    robot_capsules: tuple[list[_ShapeTuple], NDArray[np.float64], NDArray[np.float64], float]
    | None = None,
) -> dict[str, Any]: ...
def plan_surface_stroke(
    depth: NDArray[Any],
    intrinsics: _IntrinsicsTuple,
    depth_scale: float,
    pixels: list[tuple[float, float]],
    step_m: float,
    band_m: float,
    margin_m: float,
    knot_m: float,
    pad_radius_m: float,
    min_depth_m: float,
    max_depth_m: float,
    press_depth_m: float,
    min_points: int,
    max_gap_m: float,
    max_extrapolation_m: float,
    stride_px: float = 1.0,
    penalty: float | None = None,
    adaptive_penalty: bool = True,
    local_penalty: bool | None = None,
    min_bend_radius_m: float | None = None,
    edge_margin_m: float | None = None,
    max_noise_m: float | None = None,
    robot_capsules: tuple[list[_ShapeTuple], NDArray[np.float64], NDArray[np.float64], float]
    | None = None,
    transform: NDArray[np.float64] | None = None,
    detail_threshold: float | None = None,
) -> dict[str, Any]: ...
def last_call_s() -> tuple[float, float]: ...
def surface_path_poses(
    points_camera: NDArray[np.float64],
    normals_camera: NDArray[np.float64],
    fallback_tangent: tuple[float, float, float],
    press_depth_m: float,
    transform: NDArray[np.float64],
) -> tuple[NDArray[np.float64], NDArray[np.float64]]: ...
def profile_lines(
    depth: NDArray[Any],
    intrinsics: _IntrinsicsTuple,
    depth_scale: float,
    lines: list[tuple[tuple[float, float], tuple[float, float]]],
    *,
    band_px: int,
    min_depth_m: float,
    max_depth_m: float,
    robot_capsules: tuple[list[_ShapeTuple], NDArray[np.float64], NDArray[np.float64], float]
    | None = None,
) -> list[NDArray[np.float64]]: ...
def profile_offset_fit(
    depth: NDArray[Any],
    intrinsics: _IntrinsicsTuple,
    depth_scale: float,
    lines: list[tuple[tuple[float, float], tuple[float, float]]],
    references: list[tuple[float, float, float, float]],
    s_mid_m: float,
    *,
    band_px: int,
    min_depth_m: float,
    max_depth_m: float,
    min_points: int,
    iterations: int,
    min_scale_m: float,
    robot_capsules: tuple[list[_ShapeTuple], NDArray[np.float64], NDArray[np.float64], float]
    | None = None,
) -> tuple[int, tuple[float, float, float, float] | None]: ...
def curve_poses(
    coefficients: tuple[float, float, float, float],
    method: str,
    s_m: NDArray[np.float64],
    s_axis: tuple[float, ...],
    w_axis: tuple[float, ...],
    w_m: float,
    press_depth_m: float,
    transform: NDArray[np.float64],
) -> NDArray[np.float64]: ...
def fit_cubic(
    s_m: NDArray[np.float64], z_m: NDArray[np.float64], *, min_points: int, max_gap_m: float
) -> dict[str, Any]: ...
def fit_robust_line(
    s_m: NDArray[np.float64], r_m: NDArray[np.float64], iterations: int, min_scale_m: float
) -> tuple[float, float, NDArray[np.bool_], NDArray[np.float64]]: ...
def transform_poses(
    poses: NDArray[np.float64], transform: NDArray[np.float64]
) -> NDArray[np.float64]: ...
def check_rigid(transform: NDArray[np.float64]) -> None: ...

@final
class Body:
    def __new__(cls, vertices: NDArray[np.float64], faces: NDArray[np.int64]) -> Body: ...
    @property
    def n_triangles(self) -> int: ...
    @property
    def volume_m3(self) -> float: ...
    def signed_distance(self, points: NDArray[np.float64]) -> NDArray[np.float64]: ...
    def clearance(
        self,
        shapes: list[_ShapeTuple],
        link_poses: NDArray[np.float64],
        touch_allowed: list[int],
        tolerance_m: float,
    ) -> dict[str, Any]: ...
    def check_clearance(
        self,
        shapes: list[_ShapeTuple],
        link_poses: NDArray[np.float64],
        touch_allowed: list[int],
        clearance_m: float,
    ) -> None: ...

def self_filter_mask(
    points: NDArray[Any],
    shapes: list[_ShapeTuple],
    link_poses: NDArray[np.float64],
    T_robot_camera: NDArray[np.float64],
    margin_m: float,
) -> NDArray[np.bool_]: ...

@final
class LinkChain:
    def __new__(
        cls,
        parents: list[int],
        origins: NDArray[np.float64],
        joints: list[int],
        records: list[int],
        axes: NDArray[np.float64],
        t_base_root: NDArray[np.float64],
        links: int,
    ) -> LinkChain: ...
    def poses(self, q_rad: NDArray[np.float64]) -> NDArray[np.float64]: ...

@final
class SurfacePath:
    def __new__(
        cls,
        points_camera: NDArray[np.float64],
        normals_camera: NDArray[np.float64],
        s_m: NDArray[np.float64],
        s_axis: tuple[float, float, float],
        press_depth_m: float,
        T_robot_camera: NDArray[np.float64],
        kinematics: UrKinematics,
        max_step_rad: NDArray[np.float64],
        weights: NDArray[np.float64],
        velocity_rad_s: NDArray[np.float64],
        acceleration_rad_s2: NDArray[np.float64],
    ) -> SurfacePath: ...
    def __len__(self) -> int: ...
    def poses(self, a_m: float, b: float) -> NDArray[np.float64]: ...
    def retimed(
        self,
        a_m: float,
        b: float,
        seed: NDArray[np.float64],
        p: NDArray[np.float64],
        p_dot: NDArray[np.float64],
        p_ddot: NDArray[np.float64],
        p_begin: float,
        length_m: float,
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]] | None: ...

@final
class UrKinematics:
    def __new__(
        cls,
        names: list[str],
        origins: NDArray[np.float64],
        axes: NDArray[np.float64],
        t_last_flange: NDArray[np.float64],
        lower_rad: NDArray[np.float64],
        upper_rad: NDArray[np.float64],
        velocity_rad_s: NDArray[np.float64],
        t_flange_tcp: NDArray[np.float64],
    ) -> UrKinematics: ...
    @property
    def dh(self) -> tuple[float, float, float, float, float, float]: ...
    def fk(self, q: NDArray[np.float64]) -> NDArray[np.float64]: ...
    def ik(
        self, poses: NDArray[np.float64], strict: bool
    ) -> tuple[NDArray[np.float64], NDArray[np.int64]]: ...
    def ik_nearest(
        self, poses: NDArray[np.float64], seeds: NDArray[np.float64], weights: NDArray[np.float64]
    ) -> NDArray[np.float64]: ...
    def ik_path(
        self,
        poses: NDArray[np.float64],
        seed: NDArray[np.float64],
        max_step_rad: NDArray[np.float64],
        weights: NDArray[np.float64],
    ) -> NDArray[np.float64]: ...

def resample_path(
    knots: NDArray[np.float64],
    q: NDArray[np.float64],
    a: NDArray[np.float64],
    a_dot: NDArray[np.float64],
    a_ddot: NDArray[np.float64],
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]: ...
def resample_within_limits(
    knots: NDArray[np.float64],
    q: NDArray[np.float64],
    p: NDArray[np.float64],
    p_dot: NDArray[np.float64],
    p_ddot: NDArray[np.float64],
    p_begin: float,
    scale: float,
    velocity_rad_s: NDArray[np.float64],
    acceleration_rad_s2: NDArray[np.float64],
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]] | None: ...

_Motion = tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]

def splice_blend(
    old: _Motion,
    new: _Motion,
    target: _Motion | None,
    dt_s: float,
    blend_s: float,
) -> _Motion: ...
def blend_excess(
    spliced: _Motion,
    dt_s: float,
    blend_s: float,
    kinematics: UrKinematics,
    velocity_rad_s: NDArray[np.float64],
    acceleration_rad_s2: NDArray[np.float64],
    max_tcp_speed_mps: float,
) -> tuple[float, float, float]: ...
def splice_within_limits(
    old: _Motion,
    new: _Motion,
    target: _Motion | None,
    dt_s: float,
    blend_s: float,
    max_blend_s: float,
    kinematics: UrKinematics,
    velocity_rad_s: NDArray[np.float64],
    acceleration_rad_s2: NDArray[np.float64],
    max_tcp_speed_mps: float,
) -> tuple[str, _Motion | None, float, tuple[float, float, float]]: ...
