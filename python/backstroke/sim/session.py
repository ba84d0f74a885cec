"""One session of the paper's experiment: capture, plan, check, then stroke for about 20 s.

Approach from the home pose to a hover point above the stroke's start, then repeated strokes
(descend onto the back, stroke at the chosen speed, lift off, return above the start), then
retreat home. Before anything moves, the whole motion is checked against the mannequin: no
part of the arm but the pad may come closer than ``clearance_m``, and no part of it within
``clearance.FIXTURE_CLEARANCE_M`` of the camera's housing or the stool. While it runs, the
contact force between pad and back is measured every 2 ms step; above ``force_limit_n`` the
motion stops and the arm retreats, as it does when one of those fixtures holds the arm (the
stop reason names the link and the fixture).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field, replace

import mujoco
import numpy as np
from numpy.typing import NDArray

from ..camera import Intrinsics
from ..errors import FitError, InputError
from ..force_loop import ForceFault
from ..plan import DEFAULT_BAND_M, METHODS, StrokePlan, plan_stroke
from ..still import DEFAULT_MAX_MOTION_M, DEFAULT_PLAN_FRAMES, PlanDepth
from ..synthetic import DepthNoise
from .clearance import body_mesh_base, check_clearance, fixture_contact, fixture_geoms
from .controller import ControllerGains, JointController
from .depth_camera import D435_NOISE, DepthCamera, DepthFrame
from .force_control import ForceControlConfig, ForceRecord, ForceSupervisor, OffsetController
from .kinematics import ArmKinematics
from .plan_frames import arm_in_band, capture_plan_frames, validate_plan_frames
from .scene import Scene, SceneConfig, build_scene
from .segments import (
    SegmentPlanner,
    approach_from_home,
    arc_length_m,
    interpolate_poses,
    lifted,
    perturb,
    return_segment,
    snap_end,
    start_retreat,
)
from .timing import (
    SPEEDS_MPS,
    STROKE_ACCELERATION_MPS2,
    JointLimits,
    JointTrajectory,
)

__all__ = [
    "HOME_Q_RAD",
    "SessionConfig",
    "SessionLog",
    "SessionResult",
    "body_mesh_base",
    "check_clearance",
    "contact_force_n",
    "run_session",
]

F64 = NDArray[np.float64]

#: Home pose: arm folded beside the pedestal, out of the camera's view of the back.
HOME_Q_RAD = (0.687, -1.327, -1.4, -3.864, -1.026, 3.312)
#: Segment labels, in the order a stroke cycle uses them.
SEGMENTS = ("approach", "descend", "stroke", "lift", "return", "retreat", "abort")


@dataclass(frozen=True)
class SessionConfig:
    """One experimental condition (method × speed) and how to run it. SI units."""

    method: str = "cubic"
    """``cubic`` (the paper's) or ``linear`` (the conventional baseline)."""
    speed_mps: float = SPEEDS_MPS["slow"]
    """TCP speed along the stroke (m/s): 0.028 slow, 0.085 medium."""
    strokes: int | None = None
    """Number of strokes; None: as many as fit in ``duration_s``."""
    duration_s: float = 20.0
    """Stroking time to fill when ``strokes`` is None (s)."""
    seed: int = 0
    """Seeds the depth noise and the calibration error's direction."""
    force_limit_n: float = 10.0
    """Contact force ceiling (N): above it the motion stops and the arm retreats."""
    press_depth_m: float = 0.005
    """Press depth of the pad into the measured surface (m)."""
    lift_m: float = 0.04
    """Lift-off height above the back between strokes (m)."""
    clearance_m: float = 0.01
    """Minimum distance of every arm part but the pad from the body (m)."""
    calibration_error_m: float = 0.0
    """Translation error of the camera → robot transform used for planning (m)."""
    calibration_error_rad: float = 0.0
    """Rotation error of that transform (rad)."""
    start_px: tuple[float, float] | None = None
    """Stroke start pixel; default the uppermost marker's."""
    end_px: tuple[float, float] | None = None
    """Stroke end pixel; default the lowest marker's."""
    band_px: int = 2
    """Median over ±band_px pixels across the profile."""
    stroke_acceleration_mps2: float = STROKE_ACCELERATION_MPS2
    travel_speed_mps: float = 0.10
    """TCP speed of approach, return and retreat (m/s)."""
    contact_speed_mps: float = 0.02
    """TCP speed of descending onto and lifting off the back (m/s)."""
    home_q_rad: tuple[float, ...] = HOME_Q_RAD
    scene: SceneConfig = field(default_factory=SceneConfig)
    gains: ControllerGains = field(default_factory=ControllerGains)
    limits: JointLimits = field(default_factory=JointLimits)
    depth_noise: bool | DepthNoise = True
    """D435-like artefacts on the captured frame (True: :data:`D435_NOISE`; a
    :class:`~backstroke.synthetic.DepthNoise`: those artefacts, e.g. more holes; False: the
    exact depth, 1 mm units)."""
    force_control: ForceControlConfig | None = None
    """Contact-force control along the normal (``sim.force_control``); None: position only."""
    plan_frames: int = DEFAULT_PLAN_FRAMES
    """Frames the plan is made from (``sim.plan_frames``): their mean when the back kept still
    over them, else the latest alone; 1: one frame."""
    plan_fps: float = 30.0
    """Frame rate of those frames (Hz; a replanning session uses its ``camera_fps``)."""
    plan_max_motion_m: float = DEFAULT_MAX_MOTION_M
    """Largest motion of the back over them that still counts as still (m)."""

    def __post_init__(self) -> None:
        if self.method not in METHODS:
            raise InputError(f"method must be one of {', '.join(METHODS)}, got {self.method!r}")
        if not (0 < self.speed_mps <= 0.25):
            raise InputError(f"speed_mps must be in (0, 0.25] m/s, got {self.speed_mps!r}")
        if self.strokes is not None and self.strokes < 1:
            raise InputError(f"strokes must be at least 1, got {self.strokes}")
        for name in ("duration_s", "force_limit_n", "lift_m", "clearance_m"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise InputError(f"{name} must be finite and > 0, got {value!r}")
        if not 0 <= self.press_depth_m < 0.02:
            raise InputError(f"press_depth_m must be in [0, 0.02) m, got {self.press_depth_m}")
        if self.calibration_error_m < 0 or self.calibration_error_rad < 0:
            raise InputError("calibration errors must be >= 0")
        if len(self.home_q_rad) != 6:
            raise InputError(f"home_q_rad must have 6 joints, got {len(self.home_q_rad)}")
        validate_plan_frames(self.plan_frames, self.plan_fps, self.plan_max_motion_m)
        if not isinstance(self.depth_noise, (bool, DepthNoise)):
            raise InputError(
                f"depth_noise must be a bool or a DepthNoise, got {type(self.depth_noise).__name__}"
            )

    @property
    def noise_model(self) -> DepthNoise | None:
        """The depth camera's artefacts (None: the exact depth)."""
        if isinstance(self.depth_noise, DepthNoise):
            return self.depth_noise
        return D435_NOISE if self.depth_noise else None


@dataclass
class SessionLog:
    """Per-step record of a session (every 2 ms); arrays are (S, …) over steps."""

    t_s: F64
    q_rad: F64
    """(S, 6) measured joints."""
    q_des_rad: F64
    """(S, 6) commanded joints."""
    tcp_m: F64
    """(S, 3) TCP (pad face at rest) position, world frame."""
    tool_z: F64
    """(S, 3) tool z axis (into the back), world frame."""
    pad_face_m: F64
    """(S, 3) centre of the pad's face (with its compression), world frame."""
    force_n: F64
    """(S,) normal contact force pad ↔ back (N)."""
    contact_resultant_n: F64
    """(S, 3) resultant of the pad's contact forces on the back, world frame (N)."""
    segment: NDArray[np.int64]
    """(S,) index into :data:`SEGMENTS`."""
    stroke: NDArray[np.int64]
    """(S,) stroke number during descend/stroke/lift, else −1."""
    cruise: NDArray[np.bool_]
    """(S,) in the constant-speed phase of a stroke."""
    torque_nm: F64
    """(S, 6) commanded joint torques."""

    @classmethod
    def allocate(cls, n: int) -> SessionLog:
        return cls(
            t_s=np.zeros(n),
            q_rad=np.zeros((n, 6)),
            q_des_rad=np.zeros((n, 6)),
            tcp_m=np.zeros((n, 3)),
            tool_z=np.zeros((n, 3)),
            pad_face_m=np.zeros((n, 3)),
            force_n=np.zeros(n),
            contact_resultant_n=np.zeros((n, 3)),
            segment=np.zeros(n, np.int64),
            stroke=np.full(n, -1, np.int64),
            cruise=np.zeros(n, bool),
            torque_nm=np.zeros((n, 6)),
        )

    def truncated(self, n: int) -> SessionLog:
        return SessionLog(**{k: v[:n] for k, v in self.__dict__.items()})

    def in_segment(self, name: str) -> NDArray[np.bool_]:
        return np.asarray(self.segment == SEGMENTS.index(name))


@dataclass
class SessionResult:
    """What a session did: the frame it saw, the plan, the schedule and the per-step log."""

    config: SessionConfig
    scene: Scene
    frame: DepthFrame
    """The latest frame before the plan."""
    plan: StrokePlan
    T_base_camera_used: F64
    """(4, 4) the camera → base transform the planner used (with calibration error)."""
    schedule: list[JointTrajectory]
    log: SessionLog
    strokes_planned: int
    strokes_done: int
    stopped: bool
    """True when the force ceiling stopped the motion."""
    stop_reason: str
    min_clearance_m: float
    """Smallest arm–body distance over the checked motion (pad excluded)."""
    kinematics_backend: str
    wall_time_s: float = 0.0
    data: mujoco.MjData | None = None
    force: ForceRecord | None = None
    """The force loop's per-step record (force-controlled sessions only)."""
    plan_depth: PlanDepth | None = None
    """The depth the plan used: how many frames it averaged, whether the back moved."""


def contact_force_n(scene: Scene, data: mujoco.MjData) -> float:
    """Total normal force between the pad and the back now (N)."""
    return contact_forces(scene, data)[0]


def contact_forces(scene: Scene, data: mujoco.MjData) -> tuple[float, F64]:
    """(sum of the pad–back contacts' normal forces (N), (3,) their resultant on the back,
    world frame (N)): the sum counts every contact point's normal force whatever its
    direction; the resultant is what the body receives in all (normal and friction)."""
    total = 0.0
    res = np.zeros(3)
    f = np.zeros(6)
    pad, back = scene.pad_geom, scene.back_geom
    for i in range(data.ncon):
        c = data.contact[i]
        if {int(c.geom1), int(c.geom2)} == {pad, back}:
            mujoco.mj_contactForce(scene.model, data, i, f)
            total += abs(f[0])
            # f is in the contact frame (rows of c.frame); it acts on geom2 (+) and geom1 (−)
            w = c.frame.reshape(3, 3).T @ f[:3]
            res += w if int(c.geom2) == back else -w
    return total, res


def _stroke_start_end(
    scene: Scene, cfg: SessionConfig
) -> tuple[tuple[float, float], tuple[float, float]]:
    k = scene.intrinsics()
    T = np.linalg.inv(scene.T_world_camera)
    px = []
    for p in scene.markers_world_m[[0, -1]]:
        pc = T[:3, :3] @ p + T[:3, 3]
        px.append((k.fx * pc[0] / pc[2] + k.ppx, k.fy * pc[1] / pc[2] + k.ppy))
    return cfg.start_px or px[0], cfg.end_px or px[1]


def _arm_hides_band(
    scene: Scene,
    data: mujoco.MjData,
    k: Intrinsics,
    start_px: tuple[float, float],
    end_px: tuple[float, float],
    error: FitError,
) -> FitError:
    """``error``, the plan's refusal, or the truer one when the arm at home stands between the
    camera and the band around the stroke: the planner sees only holes there (a link nearer
    than the D435 reads) and takes them for the back's edge or a gap."""
    depth_m = float(np.linalg.norm(scene.T_world_camera[:3, 3] - scene.markers_world_m.mean(0)))
    half_px = DEFAULT_BAND_M * 0.5 * (k.fx + k.fy) / max(depth_m, 1e-3)
    hidden = arm_in_band(scene, data, start_px, end_px, half_px)
    if hidden is None:
        return error
    name, share = hidden
    return FitError(
        f"the camera cannot see the back around the stroke: the arm at home ({name}) is in the "
        f"way of {100 * share:.0f} % of the band the surface is fitted on, and the planner "
        f"refused what was left ({error}) — move the stroke, the body or the arm's home"
    )


def run_session(
    config: SessionConfig | None = None,
    *,
    scene: Scene | None = None,
    progress: Callable[[int, int], None] | None = None,
    on_step: Callable[[Scene, mujoco.MjData], None] | None = None,
) -> SessionResult:
    """Runs one condition end to end in MuJoCo and returns everything it recorded.

    ``progress(done_steps, total_steps)`` is called every 250 steps; ``on_step(scene, data)``
    after every step (video frames, a viewer). Raises :class:`SafetyError` when the motion
    would violate the clearance or a joint limit, :class:`KinematicsError` when the arm cannot
    reach the stroke, :class:`FitError` when the depth frame does not support a plan.
    """
    import time

    wall0 = time.perf_counter()
    cfg = config or SessionConfig()
    scene = scene or build_scene(cfg.scene)
    m = scene.model
    data = mujoco.MjData(m)
    home = np.asarray(cfg.home_q_rad, dtype=np.float64)
    scene.update_back(0.0)
    scene.set_joints(data, home)

    # capture and plan (the arm is at home, out of the camera's view)
    with DepthCamera.of_scene(scene, noise=cfg.noise_model) as camera:
        frame, seen = capture_plan_frames(
            scene,
            camera,
            data,
            cfg.plan_frames,
            cfg.seed,
            fps=cfg.plan_fps,
            max_motion_m=cfg.plan_max_motion_m,
        )
    start_px, end_px = _stroke_start_end(scene, cfg)
    T_used = perturb(
        scene.T_base_camera, cfg.calibration_error_m, cfg.calibration_error_rad, cfg.seed
    )
    try:
        plan = plan_stroke(
            seen.depth,
            frame.intrinsics,
            start_px,
            end_px,
            method=cfg.method,
            step_m=0.001,
            band_px=cfg.band_px,
            T_robot_camera=T_used,
            press_depth_m=cfg.press_depth_m,
        )
    except FitError as e:
        raise _arm_hides_band(scene, data, frame.intrinsics, start_px, end_px, e) from None

    # joint trajectories of one stroke cycle
    kin = ArmKinematics(scene)
    planner = SegmentPlanner(scene, kin, cfg)
    poses = np.asarray(plan.poses)
    hover = lifted(poses, cfg.lift_m)
    T_home = kin.fk(home) @ scene.config.T_flange_tcp
    approach, home = approach_from_home(planner, home, hover[0], cfg.travel_speed_mps)
    scene.set_joints(data, home)  # the same pose (a wrist perhaps wound the other way)
    q_hover = approach.q_rad[-1]
    descend = planner.segment(
        interpolate_poses(hover[0], poses[0], 0.001),
        q_hover,
        cfg.contact_speed_mps,
        0.1,
        "descend",
    )
    arc = arc_length_m(poses)
    stroke = planner.segment(
        poses, descend.q_rad[-1], cfg.speed_mps, cfg.stroke_acceleration_mps2, "stroke", p=arc
    )
    lift = planner.segment(
        interpolate_poses(poses[-1], hover[-1], 0.001),
        stroke.q_rad[-1],
        cfg.contact_speed_mps,
        0.1,
        "lift",
    )
    retreat = planner.segment(
        interpolate_poses(hover[-1], T_home), lift.q_rad[-1], cfg.travel_speed_mps, 0.2, "retreat"
    )
    ret = return_segment(planner, hover, lift.q_rad[-1], cfg.travel_speed_mps, (retreat, approach))
    ret = snap_end(ret, q_hover)

    cycle = descend.duration_s + stroke.duration_s + lift.duration_s
    n_strokes = cfg.strokes or max(1, int((cfg.duration_s + 1e-9) // (cycle + ret.duration_s)) or 1)
    schedule: list[tuple[JointTrajectory, int]] = [(approach, -1)]
    for k in range(n_strokes):
        schedule += [(descend, k), (stroke, k), (lift, k)]
        if k < n_strokes - 1:
            schedule.append((ret, -1))
    schedule.append((retreat, -1))
    min_clear = check_clearance(
        scene, [approach, descend, stroke, lift, ret, retreat], cfg.clearance_m
    )

    # execute
    dt = scene.config.timestep_s
    t = 0.0
    timed: list[JointTrajectory] = []
    for traj, k in schedule:
        timed.append(replace(traj.shifted(t), tags={**traj.tags, "stroke": float(k)}))
        t = timed[-1].t_end_s + dt
    total = int(round(t / dt)) + int(6.0 / dt)  # room for an abort's retreat
    log = SessionLog.allocate(total)
    fc = cfg.force_control
    ctrl = OffsetController(scene, cfg.gains) if fc else JointController(scene, cfg.gains)
    sup = (
        ForceSupervisor(scene, fc, ctrl, cfg.seed, total)
        if fc and isinstance(ctrl, OffsetController)
        else None
    )
    moving_back = scene.back.displacement is not None
    fixtures = fixture_geoms(scene)
    seg_i, n = 0, 0
    ctrl.follow(timed[0])
    stopped, reason, done = False, "", 0
    abort: JointTrajectory | None = None
    while n < total:
        tr = abort or timed[seg_i]
        if abort is None and data.time > tr.t_end_s + 1e-9:
            seg_i += 1
            if seg_i == len(timed):
                break
            tr = timed[seg_i]
            ctrl.follow(tr)
            if tr.label == "lift":
                done += 1
        elif abort is not None and data.time > abort.t_end_s + 0.2:
            break
        if moving_back and n % 5 == 0:
            scene.update_back(float(data.time))
        if sup is not None and abort is None:
            try:
                sup.before_step(tr, data)
            except ForceFault as e:
                stopped, reason = True, f"{e} at t = {data.time:.2f} s ({tr.label}); retreated"
                sup.stop()
                tr = abort = start_retreat(planner, scene, data, T_home, cfg, ctrl)
        force = control_step(scene, data, ctrl, log, n, tr, on_step)
        if sup is not None:
            sup.after_step(data, n)
        n += 1
        if progress is not None and n % 250 == 0:
            progress(n, total)
        why = step_stop_reason(scene, data, fixtures, force, cfg, tr.label) if abort is None else ""
        if why:
            stopped, reason = True, why
            if sup is not None:
                sup.stop()
            abort = start_retreat(planner, scene, data, T_home, cfg, ctrl)
    log = log.truncated(n)
    if not stopped:
        done = n_strokes
    return SessionResult(
        config=cfg,
        scene=scene,
        frame=frame,
        plan=plan,
        T_base_camera_used=T_used,
        schedule=timed,
        log=log,
        strokes_planned=n_strokes,
        strokes_done=done,
        stopped=stopped,
        stop_reason=reason,
        min_clearance_m=min_clear,
        kinematics_backend=kin.backend,
        wall_time_s=time.perf_counter() - wall0,
        data=data,
        force=sup.record.truncated(n) if sup is not None else None,
        plan_depth=seen,
    )


def control_step(
    scene: Scene,
    data: mujoco.MjData,
    ctrl: JointController,
    log: SessionLog,
    n: int,
    tr: JointTrajectory,
    on_step: Callable[[Scene, mujoco.MjData], None] | None,
) -> float:
    """One 2 ms control period: controller, physics, contact force, log row ``n``, the
    ``on_step`` callback. Returns the pad–back contact force (N)."""
    m = scene.model
    mujoco.mj_step1(m, data)
    tau = ctrl.update(m, data)
    q_des = ctrl.desired(float(data.time))[0]
    mujoco.mj_step2(m, data)
    force, resultant = contact_forces(scene, data)
    log.contact_resultant_n[n] = resultant
    _record(log, n, scene, data, q_des, tau, force, tr)
    if on_step is not None:
        on_step(scene, data)
    return force


def force_stop_reason(force_n: float, cfg: SessionConfig, t_s: float, segment: str) -> str:
    """Why the force ceiling stopped the motion, in one line."""
    return (
        f"contact force {force_n:.1f} N above the {cfg.force_limit_n:g} N ceiling "
        f"at t = {t_s:.2f} s ({segment}); stopped and retreated"
    )


def step_stop_reason(
    scene: Scene,
    data: mujoco.MjData,
    fixtures: dict[int, str],
    force_n: float,
    cfg: SessionConfig,
    segment: str,
) -> str:
    """Why the motion must stop after this step, in one line ('' to go on): a fixture the
    clearance check passed (the camera's housing, the stool; ``fixtures`` from
    :func:`.clearance.fixture_geoms`) holds the arm off its path — said now, not later as a
    pad that found no contact — or the contact force is over the ceiling."""
    hit = fixture_contact(scene, data, fixtures)
    if hit is not None:
        return f"the arm's {hit} at t = {data.time:.2f} s ({segment}); stopped and retreated"
    if force_n > cfg.force_limit_n:
        return force_stop_reason(force_n, cfg, float(data.time), segment)
    return ""


def _record(
    log: SessionLog,
    n: int,
    scene: Scene,
    data: mujoco.MjData,
    q_des: F64,
    tau: F64,
    force: float,
    tr: JointTrajectory,
) -> None:
    log.t_s[n] = data.time
    log.q_rad[n] = data.qpos[scene.joint_qpos_adr]
    log.q_des_rad[n] = q_des
    site = scene.tcp_site
    log.tcp_m[n] = data.site_xpos[site]
    log.tool_z[n] = data.site_xmat[site].reshape(3, 3)[:, 2]
    log.pad_face_m[n] = scene.pad_face_world(data)
    log.force_n[n] = force
    log.torque_nm[n] = tau
    log.segment[n] = SEGMENTS.index(tr.label) if tr.label in SEGMENTS else -1
    k = int(tr.tags.get("stroke", -1))
    log.stroke[n] = k if tr.label in ("descend", "stroke", "lift") else -1
    if tr.label == "stroke":
        log.cruise[n] = bool(tr.cruise[tr.index(float(data.time))])
