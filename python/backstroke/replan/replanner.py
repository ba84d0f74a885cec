"""The replanner: one depth frame in, the trajectory to follow (or why not) out.
See :mod:`backstroke.replan`."""

from __future__ import annotations

import gc
import math
import time
from collections import Counter
from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .. import _core
from ..arm_shapes import ArmShapes
from ..camera import DEFAULT_MAX_DEPTH_M, DEFAULT_MIN_DEPTH_M, Intrinsics, as_depth_array
from ..errors import BackstrokeError, FitError, InputError
from ..frames import MAX_CAMERA_DISTANCE_M, check_rigid
from ..plan import StrokePlan, plan_stroke
from ..robot import UrArm
from ..scene import SelfFilter
from ..sim.timing import JointTrajectory, time_parametrise
from .config import ReplanConfig, ReplanEvent, ReplanResult
from .offset_fit import TUKEY_ITERATIONS, TUKEY_MIN_SCALE_M, _Line, _line_pixels
from .path import _PathMixin, merged_short_end
from .splice import splice_part, splice_within_limits

__all__ = ["Replanner"]

F64 = NDArray[np.float64]


def _real(name: str, v: object) -> float:
    """``v`` as a float if it is a real number (not a bool or a string), else InputError."""
    if isinstance(v, bool) or not isinstance(v, int | float | np.integer | np.floating):
        raise InputError(f"{name} must be a number, got {v!r}")
    return float(v)


def _finite(name: str, v: object) -> float:
    x = _real(name, v)
    if not math.isfinite(x):
        raise InputError(f"{name} must be finite, got {v!r}")
    return x


def _joints(name: str, q: object) -> F64:
    """(6,) finite joint angles (rad), or InputError."""
    try:
        arr = np.asarray(q, dtype=np.float64)
    except (TypeError, ValueError):
        raise InputError(f"{name} must be 6 joint angles (rad), got {q!r}") from None
    if arr.shape != (6,) or not np.isfinite(arr).all():
        raise InputError(f"{name} must be 6 finite joint angles (rad), got {arr.tolist()!r}")
    return arr


def _pixel(name: str, px: object) -> tuple[float, float]:
    """A finite (u, v) pixel, or InputError."""
    try:
        arr = np.asarray(px, dtype=np.float64)
    except (TypeError, ValueError):
        raise InputError(f"{name} must be a (u, v) pixel, got {px!r}") from None
    if arr.shape != (2,) or not np.isfinite(arr).all():
        raise InputError(f"{name} must be a finite (u, v) pixel, got {px!r}")
    return float(arr[0]), float(arr[1])


def _across_axis(start: tuple[float, float], end: tuple[float, float]) -> tuple[float, float]:
    """The image axis the guide lines are offset along: u (``(1, 0)``) for a stroke steeper
    than 45° in the image (the paper's image-vertical strokes, unchanged), v (``(0, 1)``) for
    a flatter one — a camera turned about its optical axis (portrait, 90°) sees the stroke
    run along the image's rows, and guides shifted in u would lie on the stroke line itself,
    where the arm hides them."""
    du, dv = end[0] - start[0], end[1] - start[1]
    return (1.0, 0.0) if abs(dv) >= abs(du) else (0.0, 1.0)


def _link_chain(shapes: ArmShapes) -> _core.LinkChain:
    """The core's link chain of ``shapes`` (its steps, axes and root, as
    :meth:`ArmShapes.link_poses` walks them)."""
    steps = shapes._steps
    axes = np.zeros((6, 3))
    for k, axis in shapes._axes.items():
        axes[k] = axis
    return _core.LinkChain(
        [int(p) for p, _, _, _ in steps],
        np.ascontiguousarray(np.array([o for _, o, _, _ in steps], dtype=np.float64)),
        [int(k) for _, _, k, _ in steps],
        [int(r) for _, _, _, r in steps],
        axes,
        np.asarray(shapes._T_base_root, dtype=np.float64),
        len(shapes.link_names),
    )


class Replanner(_PathMixin):
    """Replans the rest of a stroke on every depth frame (see the module doc).

    ``robot``: the arm with its TCP at the pad's face (``UR3e(tcp=T_flange_tcp)``);
    ``arm_shapes``: its shapes for the self-filter (default: the shipped UR3e's with the
    sim's pad); ``start_px``/``end_px``: the stroke's segment in the image.
    """

    def __init__(
        self,
        intrinsics: Intrinsics,
        T_robot_camera: NDArray[np.float64],
        robot: UrArm,
        start_px: Sequence[float],
        end_px: Sequence[float],
        config: ReplanConfig | None = None,
        *,
        arm_shapes: ArmShapes | None = None,
    ) -> None:
        if not isinstance(intrinsics, Intrinsics):
            raise InputError(f"intrinsics must be an Intrinsics, got {type(intrinsics).__name__}")
        if not isinstance(robot, UrArm):
            raise InputError(f"robot must be a UrArm, got {type(robot).__name__}")
        if config is not None and not isinstance(config, ReplanConfig):
            raise InputError(f"config must be a ReplanConfig, got {type(config).__name__}")
        if arm_shapes is not None and not isinstance(arm_shapes, ArmShapes):
            raise InputError(f"arm_shapes must be an ArmShapes, got {type(arm_shapes).__name__}")
        self.intrinsics = intrinsics
        self.T_robot_camera = check_rigid("T_robot_camera", T_robot_camera, MAX_CAMERA_DISTANCE_M)
        self.robot = robot
        self.config = config or ReplanConfig()
        self.start_px = _pixel("start_px", start_px)
        self.end_px = _pixel("end_px", end_px)
        self.shapes = arm_shapes or ArmShapes.from_urdf()
        self._core_shapes = [sh.as_core() for sh in self.shapes.shapes]
        self._chain = _link_chain(self.shapes)
        self._pad_link = self.shapes.pad_link
        self._tool0_link = self.shapes.link_names.index("tool0")
        self.events: list[ReplanEvent] = []
        self.counts: Counter[str] = Counter()
        self.latencies_s: list[float] = []
        """Wall time of every update that had a frame (s)."""
        self.cpu_latencies_s: list[float] = []
        """This thread's CPU time in each of those updates (s): the wall time less the time
        the OS ran something else (on a loaded machine the difference is the machine's)."""
        self._cpu0 = 0.0
        self.plan: StrokePlan | None = None
        """The reference plan (the stroke's shape captured once)."""
        self._surface_path: _core.SurfacePath | None = None
        """The core's per-frame surface path of :attr:`plan` (built on first use)."""
        self._surface_path_of: StrokePlan | None = None
        self.trajectory: JointTrajectory | None = None
        """The trajectory being executed (after :meth:`begin`)."""
        self.coefficients: tuple[float, float, float, float] | None = None
        """The stroke curve of the last good frame (camera frame)."""
        self._lines: list[_Line] = []
        self._line_rows: NDArray[np.int64] = np.empty(0, dtype=np.int64)
        self._line_cols: NDArray[np.int64] = np.empty(0, dtype=np.int64)
        """Rows and columns of every line's pixels, concatenated (the frozen-frame check and
        the raw valid count gather them in one go)."""
        self._good: tuple[float, float, float] | None = None  # (t, a, b) of the last good fit
        self._recent: list[tuple[float, float, float]] = []
        """The good fits before ``_good`` within ``speed_window_s`` of it (oldest first)."""
        self._good_now_s = -math.inf
        """Local time (``now_s``) the last good plan was made: the stale stop's clock (s)."""
        self._last_frame_s = -math.inf
        """Timestamp of the last frame whose timestamp was accepted (s)."""
        self._last_line_px: NDArray[np.generic] | None = None
        """The last frame's profile-line pixels (to recognise a repeated frame)."""
        self._undo: tuple[object, ...] | None = None
        self._tracking = False
        """Inside :meth:`track` (a segment off the stroke following the body)."""
        self._target: JointTrajectory | None = None
        """The last plan spliced in, before its blend (what :attr:`trajectory` converges
        to): the next splice ramps its change on top (:func:`.splice.splice`)."""
        self._aimed: tuple[float, float] = (0.0, 0.0)
        """The shape ``(a_m, b)`` that :attr:`_target` is aimed at: the last fit, or after a
        ``partial`` splice the share of the way to it that was taken."""
        k = intrinsics
        du = (self.end_px[0] - self.start_px[0]) / k.fx
        dv = (self.end_px[1] - self.start_px[1]) / k.fy
        n = math.hypot(du, dv)
        if n == 0:
            raise InputError("start_px and end_px are the same pixel")
        self._s_axis = np.array([du / n, dv / n, 0.0])
        self._w_axis = np.array([dv / n, -du / n, 0.0])

    # --- the reference shape and the initial trajectory ------------------------------------

    def _plan_line(
        self,
        depth: NDArray[np.generic],
        start: tuple[float, float],
        end: tuple[float, float],
        self_filter: SelfFilter | None,
        lenient: bool,
        method: str | None = None,
    ) -> StrokePlan:
        c = self.config
        extra = {"min_points": 5, "max_gap_m": 10.0, "max_extrapolation_m": 10.0} if lenient else {}
        # One penalty rule for every shape the replanner compares: the global one, which each
        # single frame gets anyway (the local penalty acts on averaged frames only); a
        # reference on averaged frames with the local rule differs a little from the frames
        # it is compared with (breathing demo: gap max 0.54 -> 0.55 mm, θ max 0.74 -> 0.76°).
        # The finer detail patches likewise (they act on averaged frames, not single ones).
        return plan_stroke(
            depth,
            self.intrinsics,
            start,
            end,
            method=method or c.method,
            step_m=c.step_m,
            band_px=c.band_px,
            T_robot_camera=self.T_robot_camera,
            press_depth_m=c.press_depth_m,
            self_filter=self_filter,
            local_penalty=False,
            detail_threshold=0.0,
            **extra,  # type: ignore[arg-type]
        )

    def reference(
        self, depth: NDArray[np.generic], t_s: float, q_measured: F64 | None = None
    ) -> StrokePlan:
        """Captures the back's shape from one frame (the arm best out of view; with
        ``q_measured`` it is filtered out): the stroke plan and the guide lines' cubics.
        Raises :class:`FitError` when the stroke line does not support a plan."""
        t_s = _finite("t_s", t_s)
        q = None if q_measured is None else _joints("q_measured", q_measured)
        sf = self._self_filter(q) if q is not None else None
        plan = merged_short_end(
            self._plan_line(depth, self.start_px, self.end_px, sf, lenient=False)
        )
        # The offset fit compares every line's profile with its reference cubic: for a surface
        # plan the stroke line's is the robust profile fit (the cubic method's), as the guides'.
        line_method = "cubic" if self.config.method == "surface" else self.config.method
        ref = (
            plan
            if line_method == self.config.method
            else self._plan_line(depth, self.start_px, self.end_px, sf, False, line_method)
        )
        lines = [self._line(self.start_px, self.end_px, ref.coefficients)]
        across = _across_axis(self.start_px, self.end_px)
        for du in self.config.guide_offsets_px:
            start = (self.start_px[0] + du * across[0], self.start_px[1] + du * across[1])
            end = (self.end_px[0] + du * across[0], self.end_px[1] + du * across[1])
            try:
                g = self._plan_line(depth, start, end, sf, False, line_method)
            except (FitError, InputError) as e:
                self._log(t_s, "spike", f"guide line {du:+g} px unusable: {e}")
                continue
            lines.append(self._line(start, end, g.coefficients))
        self.plan, self._lines = plan, lines
        self._line_rows = np.concatenate([ln.pixels[0] for ln in lines])
        self._line_cols = np.concatenate([ln.pixels[1] for ln in lines])
        self.coefficients = plan.coefficients
        self._good = (t_s, 0.0, 0.0)
        self._recent = []
        self._good_now_s = t_s
        self._last_frame_s = t_s
        return plan

    def _line(
        self, start: tuple[float, float], end: tuple[float, float], coef: tuple[float, ...]
    ) -> _Line:
        c4 = (float(coef[0]), float(coef[1]), float(coef[2]), float(coef[3]))
        return _Line(start, end, c4, _line_pixels(start, end, self.intrinsics))

    @property
    def shape(self) -> tuple[float, float]:
        """The last good fit's displacement from the reference, ``dz = a_m + b·(s − s_mid)``
        along the optical axis (camera frame): ``(a_m, b)``; (0, 0) right after
        :meth:`reference`."""
        if self._good is None:
            raise InputError("shape: capture the reference first (Replanner.reference)")
        return (self._good[1], self._good[2])

    def begin(
        self, t0_s: float, q_start: F64, shape: tuple[float, float] | None = None
    ) -> JointTrajectory:
        """The stroke's trajectory from sim/controller time ``t0_s``, starting at ``q_start``
        (the arm at the stroke's first pose), from the reference plan — or, with ``shape``,
        from the reference displaced by it (:meth:`poses_for`: the shape the descent followed
        to the stroke's start)."""
        if self.plan is None:
            raise InputError("begin: capture the reference first (Replanner.reference)")
        t0_s = _finite("t0_s", t0_s)
        q_start = _joints("q_start", q_start)
        c = self.config
        poses = self.poses_for(shape)
        q = self.robot.ik_path(poses, q_start)
        arc = np.concatenate(
            [[0.0], np.cumsum(np.linalg.norm(np.diff(poses[:, :3, 3], axis=0), axis=1))]
        )
        traj = time_parametrise(
            q,
            arc,
            c.speed_mps,
            acceleration=c.acceleration_mps2,
            dt_s=c.dt_s,
            limits=c.limits,
            label="stroke",
        ).shifted(t0_s)
        self.trajectory = traj
        self._target = traj
        self._aimed = (0.0, 0.0) if shape is None else (float(shape[0]), float(shape[1]))
        self._t0_begin = float(t0_s)
        self._p_begin = float(traj.p[0])
        self._arc0 = arc
        self._pd = np.gradient(traj.p, c.dt_s)
        self._pdd = np.gradient(self._pd, c.dt_s)
        self._vmax = np.asarray(c.limits.velocity_rad_s)
        self._amax = np.asarray(c.limits.acceleration_rad_s2)
        # the stroke starts from a plan made now: the stale stop's clock starts here
        self._good_now_s = max(self._good_now_s, t0_s)
        return traj

    # --- per frame --------------------------------------------------------------------------

    def _profiles(self, arr: NDArray[np.generic], capsules: object) -> list[F64]:
        """(M, 2) profile samples (s, z) of every line, camera frame, arm pixels dropped, in
        one core call (one self-filter for all lines)."""
        k = self.intrinsics
        try:
            return _core.profile_lines(
                arr,
                k.as_core(),
                k.depth_scale,
                [(ln.start_px, ln.end_px) for ln in self._lines],
                band_px=self.config.band_px,
                min_depth_m=DEFAULT_MIN_DEPTH_M,
                max_depth_m=DEFAULT_MAX_DEPTH_M,
                robot_capsules=capsules,  # type: ignore[arg-type]
            )
        except BackstrokeError:  # a frame the core refuses has no samples on any line
            return [np.empty((0, 2)) for _ in self._lines]

    def _offset_fit(
        self, arr: NDArray[np.generic], capsules: object, s_mid: float
    ) -> tuple[int, tuple[float, float, float, float] | None]:
        """The frame's offset fit in one core call (``_core.profile_offset_fit``): every
        line's profile samples (arm pixels dropped), their residuals against the line's
        reference cubic, the robust (Tukey, :func:`.offset_fit._tukey_fit`'s settings) line
        ``dz = a + b·(s − s_mid)`` through them. → (samples, (a_m, b, inlier fraction, inlier
        RMS m)), or (samples, None) with fewer than ``min_points``; a frame the core refuses
        has no samples."""
        k = self.intrinsics
        c = self.config
        try:
            return _core.profile_offset_fit(
                arr,
                k.as_core(),
                k.depth_scale,
                [(ln.start_px, ln.end_px) for ln in self._lines],
                [ln.reference for ln in self._lines],
                s_mid,
                band_px=c.band_px,
                min_depth_m=DEFAULT_MIN_DEPTH_M,
                max_depth_m=DEFAULT_MAX_DEPTH_M,
                min_points=c.min_points,
                iterations=TUKEY_ITERATIONS,
                min_scale_m=TUKEY_MIN_SCALE_M,
                robot_capsules=capsules,  # type: ignore[arg-type]
            )
        except BackstrokeError:
            return 0, None

    def _link_poses(self, q: F64) -> F64:
        """(L, 4, 4) the arm's link poses in the base frame at joints ``q`` (rad), as
        :meth:`ArmShapes.link_poses` (tested equal) but posed in the core."""
        out = self._chain.poses(q)
        out[self._pad_link] = out[self._tool0_link]
        return out

    def _self_filter(self, q: F64) -> SelfFilter:
        return SelfFilter(
            self.shapes.shapes,
            self.shapes.link_poses(np.asarray(q, dtype=np.float64)),
            self.T_robot_camera,
            self.config.self_filter_margin_m,
        )

    def _log(self, t_s: float, kind: str, detail: str = "") -> None:
        self.events.append(ReplanEvent(t_s, kind, detail))
        self.counts[kind] += 1

    def update(
        self,
        depth: NDArray[np.generic] | None,
        timestamp_s: float,
        q_measured: F64,
        now_s: float,
    ) -> ReplanResult:
        """One frame (``None``: the frame did not come) taken at ``timestamp_s`` with the arm
        at ``q_measured`` (rad), handled at local time ``now_s`` — the controller's clock, in
        which a new trajectory takes over (a real loop passes its controller time plus the
        expected latency; ``timestamp_s`` must be in the same clock).

        The frame is refused (``timestamp``, the last plan stays) when ``timestamp_s`` is not
        finite, not after the last frame's, more than ``max_clock_skew_s`` ahead of ``now_s``
        or more than ``max_frame_age_s`` behind it. The stale stop runs on ``now_s``.
        Raises :class:`InputError` for arguments that are not what they must be.
        """
        return self._frame("update", depth, timestamp_s, q_measured, now_s, tracking=False)

    def track(
        self,
        depth: NDArray[np.generic] | None,
        timestamp_s: float,
        q_measured: F64,
        now_s: float,
    ) -> ReplanResult:
        """One frame while the pad is off the stroke — descending onto its start or lifting
        off its end — checked as :meth:`update` checks it, but nothing is spliced: a good
        frame updates :attr:`shape` (→ ``replanned``, ``offset_m`` and ``coefficients`` set)
        for the caller to re-plan its segment by (:meth:`poses_for`); a refused one keeps the
        last shape. The stale stop runs here too: no good frame for ``max_stale_s`` of local
        time → ``stale`` with ``stop`` (the caller retreats)."""
        return self._frame("track", depth, timestamp_s, q_measured, now_s, tracking=True)

    def _frame(
        self,
        who: str,
        depth: NDArray[np.generic] | None,
        timestamp_s: float,
        q_measured: F64,
        now_s: float,
        *,
        tracking: bool,
    ) -> ReplanResult:
        """The arguments of :meth:`update` / :meth:`track` (``who``) checked, then the frame
        decided with the garbage collector held off."""
        now = _finite("now_s", now_s)
        ts = _real("timestamp_s", timestamp_s)  # not finite: refused below, as a frame
        q = _joints("q_measured", q_measured)
        if self.plan is None:
            raise InputError(f"{who}: capture the reference first (Replanner.reference)")
        # a collection mid-frame would cost milliseconds: hold it off for the frame
        gc_was_on = gc.isenabled()
        gc.disable()
        self._tracking = tracking
        try:
            return self._update(depth, ts, q, now)
        finally:
            self._tracking = False
            if gc_was_on:
                gc.enable()

    def resume_clock(self, now_s: float) -> None:
        """Starts the stale stop's clock afresh at local time ``now_s``: a segment that follows
        the body (:meth:`track`) begins from a plan made now."""
        self._good_now_s = max(self._good_now_s, _finite("now_s", now_s))

    def _timestamp_problem(self, ts: float, now: float) -> str:
        """Why a frame's timestamp cannot be believed, or "" (see :meth:`update`)."""
        c = self.config
        if not math.isfinite(ts):
            return f"timestamp {ts!r} is not finite"
        if ts <= self._last_frame_s:
            return (
                f"timestamp {ts:.6f} s is not after the last frame's ({self._last_frame_s:.6f} s)"
            )
        if ts > now + c.max_clock_skew_s:
            return (
                f"timestamp {ts:.6f} s is {(ts - now) * 1000:.1f} ms in the future of the local "
                f"clock (allowed {c.max_clock_skew_s * 1000:.1f} ms)"
            )
        if ts < now - c.max_frame_age_s:
            return (
                f"frame is {(now - ts) * 1000:.0f} ms old (timestamp {ts:.6f} s, local clock "
                f"{now:.6f} s; allowed {c.max_frame_age_s * 1000:.0f} ms)"
            )
        return ""

    def _update(  # noqa: PLR0911 (one return per decision)
        self, depth: NDArray[np.generic] | None, ts: float, q: F64, now: float
    ) -> ReplanResult:
        wall0 = time.perf_counter()
        self._cpu0 = time.thread_time()
        assert self.plan is not None
        self._undo = None
        tracking = self._tracking
        if not tracking and self.trajectory is not None and now > self.trajectory.t_end_s:
            return self._result(now, "finished", "", wall0, record=False)
        if depth is None:
            return self._keep_or_stop(now, "missing", "no depth frame", wall0)
        arr = as_depth_array(depth, self.intrinsics)
        problem = self._timestamp_problem(ts, now)
        if problem:
            return self._keep_or_stop(now, "timestamp", problem, wall0)
        self._last_frame_s = ts
        c = self.config
        # every line's pixels, one gather
        line_px: NDArray[Any] = arr[self._line_rows, self._line_cols]
        last_px, self._last_line_px = self._last_line_px, line_px
        if (
            c.refuse_repeated_frames
            and last_px is not None
            and last_px.dtype == line_px.dtype
            and np.array_equal(last_px, line_px)
        ):
            return self._keep_or_stop(
                now, "frozen", "the profile lines repeat the last frame bit for bit", wall0
            )
        if line_px.dtype == np.uint16:
            z_px = line_px.astype(np.float32) * np.float32(self.intrinsics.depth_scale)
        else:
            z_px = line_px
        # NaN and ±inf compare false: an all-NaN frame has no valid pixel
        raw_valid = int(
            np.count_nonzero((z_px >= DEFAULT_MIN_DEPTH_M) & (z_px <= DEFAULT_MAX_DEPTH_M))
        )
        capsules = (
            self._core_shapes,
            self._link_poses(q),
            self.T_robot_camera,
            c.self_filter_margin_m,
        )
        s_mid = 0.5 * (float(self.plan.s_m[0]) + float(self.plan.s_m[-1]))
        n, fit = self._offset_fit(arr, capsules, s_mid)
        if fit is None:
            if raw_valid >= c.min_points:
                return self._keep_or_stop(now, "occluded", f"{n} samples beside the arm", wall0)
            return self._result(
                now,
                "back_lost",
                f"{raw_valid} valid pixels on the profile lines (need {c.min_points}): "
                "the back left the view; stopping",
                wall0,
                stop=True,
            )
        a, b, frac, rms = fit
        # Written so that a NaN fraction or RMS is refused too.
        if not (frac >= c.min_inlier_fraction and rms <= c.spike_rms_m):
            return self._keep_or_stop(
                now,
                "spike",
                f"fit keeps {frac:.0%} of {n} samples, residual {rms * 1000:.1f} mm",
                wall0,
            )
        half = 0.5 * (float(self.plan.s_m[-1]) - float(self.plan.s_m[0]))
        if not abs(a) + abs(b) * half <= c.max_offset_m:
            return self._keep_or_stop(
                now, "jump", f"surface {abs(a) * 1000:.1f} mm off the reference", wall0
            )
        assert self._good is not None
        # Against the last good fit and every one before it within the window: the noise
        # allowance counts once, so a steady fast drift cannot ride on it frame by frame.
        for t_g, a_g, b_g in (self._good, *reversed(self._recent)):
            moved = abs(a - a_g) + abs(b - b_g) * half
            # timestamps only increase (checked above), so the interval is positive
            allowed = c.max_surface_speed_mps * (ts - t_g) + c.noise_allowance_m
            if not moved <= allowed:
                break
        if not moved <= allowed:
            return self._keep_or_stop(
                now,
                "too_fast",
                f"surface moved {moved * 1000:.1f} mm in {(ts - t_g) * 1000:.0f} ms "
                f"(allowed {allowed * 1000:.1f} mm)",
                wall0,
            )
        ref = self._lines[0].reference
        coef = (ref[0], ref[1], ref[2] + b, ref[3] + a - b * s_mid)
        if tracking or self.trajectory is None:  # off the stroke: remember the shape only
            self._remember_good(ts, a, b)
            self._good_now_s = now
            self.coefficients = coef
            return self._result(now, "replanned", "shape updated", wall0, offset=a, coef=coef)
        try:
            if c.method == "surface":
                new = self._retimed_surface(a, b, now)
            else:
                new = self._retimed(self.stroke_poses(coef), now)
        except BackstrokeError as e:
            return self._keep_or_stop(now, "kinematics", str(e), wall0)
        if new is None:
            return self._keep_or_stop(
                now, "joint_limits", "the new path breaks a joint limit or the TCP ceiling", wall0
            )
        spliced, why = splice_within_limits(
            self.trajectory,
            new,
            c.blend_s,
            c.max_blend_s,
            self.robot,
            c.limits,
            c.max_tcp_speed_mps,
            self._target,
        )
        share, lag = 1.0, 0.0
        if spliced is None:
            part = splice_part(
                self.trajectory,
                new,
                c.max_blend_s,
                self.robot,
                c.limits,
                c.max_tcp_speed_mps,
                self._target,
            )
            if part is not None:
                a_t, b_t = self._aimed
                f = part[2]
                a_t, b_t = a_t + f * (a - a_t), b_t + f * (b - b_t)
                lag = abs(a - a_t) + abs(b - b_t) * half
            # a share of the change moves the pad towards the back, but the plan still lags
            # it: the stale clock goes on until a frame's whole change is taken in, so the
            # follow lag the clearance check allows for (.sim.clearance.follow_lag_s) holds
            if part is None or not now - self._good_now_s <= c.max_stale_s:
                return self._keep_or_stop(now, "joint_limits", why, wall0)
            spliced, new, share = part
        self._undo = (
            self.trajectory,
            self._good,
            tuple(self._recent),
            self._good_now_s,
            self.coefficients,
            self._target,
            self._aimed,
        )
        self.trajectory = spliced
        self._target = new
        self._aimed = (a, b) if share == 1.0 else (a_t, b_t)
        self._remember_good(ts, a, b)
        self.coefficients = coef
        if share < 1.0:
            return self._result(
                now,
                "partial",
                f"took {share:.0%} of the change within the limits, {lag * 1000:.1f} mm left "
                f"({why})",
                wall0,
                offset=a,
                coef=coef,
                trajectory=self.trajectory,
            )
        self._good_now_s = now
        return self._result(
            now, "replanned", "", wall0, offset=a, coef=coef, trajectory=self.trajectory
        )

    def _remember_good(self, ts: float, a: float, b: float) -> None:
        """``(ts, a, b)`` becomes the last good fit; the one before joins the window's."""
        if self._good is not None:
            self._recent.append(self._good)
        horizon = ts - self.config.speed_window_s
        while self._recent and self._recent[0][0] < horizon:
            self._recent.pop(0)
        self._good = (ts, a, b)

    def revert(self, now_s: float, why: str) -> ReplanResult:
        """Takes back the last ``replanned`` result: the caller could not follow it (it came
        after the time it was to take over; ``now_s`` is the local time now), so the executing
        trajectory is still the one before it, and so are the last good fit and the stale
        stop's clock. → ``late`` (keep the plan), or ``stale`` (stop) when that leaves no good
        plan for ``max_stale_s``. Raises :class:`InputError` when there is nothing to take
        back."""
        now = _finite("now_s", now_s)
        if self._undo is None:
            raise InputError("revert: the last update made no trajectory to take back")
        traj, good, recent, good_now, coef, target, aimed = self._undo
        self._target = target  # type: ignore[assignment]
        self._aimed = aimed  # type: ignore[assignment]
        self.trajectory = traj  # type: ignore[assignment]
        self._good = good  # type: ignore[assignment]
        self._recent = list(recent)  # type: ignore[call-overload]
        self._good_now_s = good_now  # type: ignore[assignment]
        self.coefficients = coef  # type: ignore[assignment]
        self._undo = None
        self._cpu0 = time.thread_time()
        return self._keep_or_stop(now, "late", why, time.perf_counter())

    def _keep_or_stop(self, now: float, kind: str, detail: str, wall0: float) -> ReplanResult:
        """The last plan stays — unless there has been no good plan for ``max_stale_s`` of
        local time during the stroke: then stop."""
        waited = now - self._good_now_s
        live = self.trajectory is not None or self._tracking
        if live and not waited <= self.config.max_stale_s:
            self._log(now, kind, detail)
            return self._result(
                now,
                "stale",
                f"stale: no good plan for {waited * 1000:.0f} ms "
                f"(limit {self.config.max_stale_s * 1000:.0f} ms; last: {kind}: {detail}); "
                "stopping",
                wall0,
                stop=True,
            )
        return self._result(now, kind, detail, wall0)

    def _result(
        self,
        t_s: float,
        kind: str,
        detail: str,
        wall0: float,
        *,
        stop: bool = False,
        offset: float | None = None,
        coef: tuple[float, float, float, float] | None = None,
        trajectory: JointTrajectory | None = None,
        record: bool = True,
    ) -> ReplanResult:
        if record:
            self._log(t_s, kind, detail)
        latency = time.perf_counter() - wall0
        cpu = time.thread_time() - self._cpu0
        if kind not in ("missing", "late") and record:
            self.latencies_s.append(latency)
            self.cpu_latencies_s.append(cpu)
        return ReplanResult(kind, trajectory, stop, detail, latency, offset, coef)
