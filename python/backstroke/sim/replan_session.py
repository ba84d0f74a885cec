"""A session on a breathing back: the paper's static plan, or replanning on every frame.

Same scene, seed and schedule as :func:`backstroke.sim.session.run_session` (approach, strokes
with lift-off and return, retreat), on a back moving with :class:`~.breathing.Breathing`.
The shape is captured once with the arm at home (the paper's static plan). In ``replan``
mode the simulated D435 then renders at ``camera_fps`` (sim time) with the arm in view while
the controller runs at 500 Hz, and every frame goes through
:meth:`backstroke.replan.Replanner.update`, which splices the rest of the stroke. Lift-off
and the return are planned from where each stroke really ended. A frame can be dropped on
purpose (``drop_every``) to exercise the missing-frame path.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace

import mujoco
import numpy as np
from numpy.typing import NDArray

from ..errors import InputError
from ..force_loop import ForceFault
from ..replan import ReplanConfig, Replanner, ReplanResult
from ..robot import UR3e
from ..still import PlanDepth
from .back import NormalDisplacement
from .breathing import Breathing
from .clearance import arm_shapes, check_clearance, fixture_geoms, follow_lag_s
from .depth_camera import DepthCamera
from .faults import FaultPlan
from .follow import FollowedSegment
from .motion import CombinedDisplacement
from .plan_frames import capture_plan_frames
from .scene import Scene, SceneConfig, build_scene
from .segments import (
    SegmentPlanner,
    approach_from_home,
    interpolate_poses,
    lifted,
    perturb,
    snap_end,
    start_retreat,
)
from .session import (
    SessionConfig,
    SessionLog,
    SessionResult,
    _stroke_start_end,
    control_step,
    step_stop_reason,
)
from .timing import JointTrajectory

__all__ = ["BreathingConfig", "BreathingResult", "FrameRecord", "run_breathing_session"]

F64 = NDArray[np.float64]

CAMERA_FPS = (30.0, 60.0, 90.0)

#: The replanner's limits for a person who moves (``motion``; unless ``replan_config`` is
#: given): the oldest frame it takes, the longest it runs without a good plan before it stops
#: and the longest splice blend. They bound the follow lag the clearance check allows
#: (:func:`.clearance.follow_lag_s`: 1/fps + 20 + 120 + 150 ms = 0.32 s at 30 fps, against
#: 1.13 s with the breathing defaults), so a ±10 mm sway at 0.2 Hz on 4 mm breathing
#: (16 mm/s at most) takes 5.1 mm off the followed segments instead of all 12 mm: the
#: replanner follows closely or stops.
MOTION_FOLLOW_LIMITS = {"max_frame_age_s": 0.02, "max_stale_s": 0.12, "max_blend_s": 0.15}


@dataclass(frozen=True)
class BreathingConfig:
    """A session on a breathing back."""

    session: SessionConfig = field(default_factory=SessionConfig)
    breathing: Breathing = field(default_factory=Breathing)
    replan: bool = True
    """Replan on every frame (False: the paper's static plan)."""
    camera_fps: float = 30.0
    """Depth frame rate in sim time (30, 60 or 90, as the D435 offers at 848×480)."""
    replan_config: ReplanConfig | None = None
    """Replanner settings; None: from the session (method, speed, press depth)."""
    drop_every: int = 0
    """Drop every n-th frame (0: none), to exercise the missing-frame path."""
    motion: NormalDisplacement | None = None
    """A person's motion on top of breathing (:class:`~.motion.PersonMotion`: sway, shift)."""
    follow_body: bool = True
    """Replanning: the descent and the lift follow the body too (:mod:`.follow`: re-aimed on
    every frame; the clearance check then allows them the follow lag, not the skin's whole
    motion). False: they are planned once, from the frame taken at home."""

    def __post_init__(self) -> None:
        if self.camera_fps not in CAMERA_FPS:
            raise InputError(
                f"camera_fps must be one of {', '.join(f'{f:g}' for f in CAMERA_FPS)}, "
                f"got {self.camera_fps!r}"
            )
        if self.drop_every < 0:
            raise InputError(f"drop_every must be >= 0, got {self.drop_every}")


@dataclass(frozen=True)
class FrameRecord:
    """One processed frame."""

    t_s: float
    kind: str
    latency_s: float
    offset_m: float | None
    coefficients: tuple[float, float, float, float] | None


@dataclass
class BreathingResult:
    """A session's record plus the replanner's."""

    result: SessionResult
    config: BreathingConfig
    replanner: Replanner
    frames: list[FrameRecord]
    camera_s: float
    """Wall time spent rendering frames (s)."""
    follow: dict[str, int] = field(default_factory=dict)
    """The descents' and lifts' re-aims at the moving body: ``splices`` taken (``partial``: of
    them, those that took only a share of the change, the limits allowing no more),
    ``refused`` (no blend within the limits, or the segment nearly done)."""
    follow_refusals: list[str] = field(default_factory=list)
    """Why each refused re-aim was refused (sim time first)."""


def _replan_config(cfg: BreathingConfig) -> ReplanConfig:
    s = cfg.session
    base = ReplanConfig(
        method=s.method,
        speed_mps=s.speed_mps,
        acceleration_mps2=s.stroke_acceleration_mps2,
        press_depth_m=s.press_depth_m,
        band_px=s.band_px,
        dt_s=s.scene.timestep_s,
        limits=s.limits,
        # noise-free rendered depth of a still back repeats itself; a real sensor never does
        refuse_repeated_frames=s.noise_model is not None,
    )
    if cfg.replan_config is None:
        if cfg.motion is not None and cfg.follow_body:
            lim = MOTION_FOLLOW_LIMITS
            base = replace(
                base,
                max_frame_age_s=lim["max_frame_age_s"],
                max_stale_s=lim["max_stale_s"],
                max_blend_s=lim["max_blend_s"],
            )
        return base
    return replace(cfg.replan_config, dt_s=s.scene.timestep_s)


def session_replanner(scene: Scene, bc: BreathingConfig) -> Replanner:
    """The session's replanner on ``scene``: the stroke between its markers (or the session's
    pixels), the camera → robot transform with the session's calibration error on the true
    one (as :func:`~.session.run_session` plans with it), the arm's shapes for the
    self-filter."""
    cfg = bc.session
    start_px, end_px = _stroke_start_end(scene, cfg)
    T_used = perturb(
        scene.T_base_camera, cfg.calibration_error_m, cfg.calibration_error_rad, cfg.seed
    )
    return Replanner(
        scene.intrinsics(),
        T_used,
        UR3e(tcp=scene.config.T_flange_tcp),
        start_px,
        end_px,
        _replan_config(bc),
        arm_shapes=arm_shapes(scene),
    )


#: Room kept in the height field beyond the largest excursion of the moving skin (m).
HEADROOM_MARGIN_M = 0.005


def headroom_m(scene: SceneConfig, moving: NormalDisplacement) -> float:
    """The height field's elevation room (m) for a skin moving by ``moving``: the scene's, or
    more when the skin moves further out or in (a deep breath, a sway, a shift away), so the
    motion the session was given is the motion it simulates instead of stopping mid-stroke."""
    reach = max(
        float(getattr(moving, "max_outward_m", 0.0)),
        float(getattr(moving, "max_inward_m", 0.0)),
    )
    return max(scene.hfield_headroom_m, reach + HEADROOM_MARGIN_M)


def run_breathing_session(
    config: BreathingConfig | None = None,
    *,
    progress: Callable[[int, int], None] | None = None,
    on_step: Callable[[Scene, mujoco.MjData], None] | None = None,
    on_frame: Callable[[ReplanResult, Replanner], None] | None = None,
    faults: FaultPlan | None = None,
    on_capture: Callable[[float, NDArray[np.uint16], F64], None] | None = None,
) -> BreathingResult:
    """Runs the session (see the module doc); raises as :func:`run_session` does.
    ``faults``: spoil frames, timestamps, the replanner's latency and the force reading
    (:mod:`.faults`). ``on_capture(t_s, depth, q_rad)`` sees every depth frame rendered for
    the replanner (a view)."""
    wall0 = time.perf_counter()
    bc = config or BreathingConfig()
    cfg = bc.session
    moving = bc.breathing if bc.motion is None else CombinedDisplacement((bc.breathing, bc.motion))
    back = replace(cfg.scene.back, displacement=moving)
    scene = build_scene(
        replace(cfg.scene, back=back, hfield_headroom_m=headroom_m(cfg.scene, moving))
    )
    m = scene.model
    data = mujoco.MjData(m)
    home = np.asarray(cfg.home_q_rad, dtype=np.float64)
    scene.update_back(0.0)
    scene.set_joints(data, home)
    replanner = session_replanner(scene, bc)
    robot = replanner.robot
    camera = DepthCamera.of_scene(scene, noise=cfg.noise_model)
    try:
        frame, seen = capture_plan_frames(
            scene,
            camera,
            data,
            cfg.plan_frames,
            cfg.seed,
            fps=bc.camera_fps,
            max_motion_m=cfg.plan_max_motion_m,
        )
        plan = replanner.reference(seen.depth, 0.0)
        return _execute(
            bc,
            scene,
            data,
            home,
            robot,
            replanner,
            camera,
            frame,
            plan,
            wall0,
            progress,
            on_step,
            on_frame,
            faults or FaultPlan(),
            on_capture,
            seen,
        )
    finally:
        camera.close()


def _execute(  # noqa: PLR0915 (one loop, read top to bottom)
    bc: BreathingConfig,
    scene: Scene,
    data: mujoco.MjData,
    home: F64,
    robot: object,
    replanner: Replanner,
    camera: DepthCamera,
    frame: object,
    plan: object,
    wall0: float,
    progress: Callable[[int, int], None] | None,
    on_step: Callable[[Scene, mujoco.MjData], None] | None,
    on_frame: Callable[[ReplanResult, Replanner], None] | None,
    faults: FaultPlan,
    on_capture: Callable[[float, NDArray[np.uint16], F64], None] | None = None,
    plan_depth: PlanDepth | None = None,
) -> BreathingResult:
    from .kinematics import ArmKinematics

    cfg = bc.session
    kin = ArmKinematics(scene)
    planner = SegmentPlanner(scene, kin, cfg)
    poses = np.asarray(replanner.plan.poses)  # type: ignore[union-attr]
    hover = lifted(poses, cfg.lift_m)
    T_ft = scene.config.T_flange_tcp
    T_home = kin.fk(home) @ T_ft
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
    stroke0 = replanner.begin(0.0, descend.q_rad[-1])
    lift0 = planner.segment(
        interpolate_poses(poses[-1], hover[-1], 0.001),
        stroke0.q_rad[-1],
        cfg.contact_speed_mps,
        0.1,
        "lift",
    )
    ret0 = _return(planner, hover[-1], hover[0], lift0.q_rad[-1], q_hover, cfg)
    retreat0 = planner.segment(
        interpolate_poses(hover[-1], T_home),
        lift0.q_rad[-1],
        cfg.travel_speed_mps,
        0.2,
        "retreat",
    )
    cycle = descend.duration_s + stroke0.duration_s + lift0.duration_s + ret0.duration_s
    n_strokes = cfg.strokes or max(1, int((cfg.duration_s + 1e-9) // cycle))
    # the replanned stroke follows the skin: only what it can move while the plan lags counts
    # (and so do the descent and the lift when they follow the body too)
    follow = bc.replan and bc.follow_body
    lag = follow_lag_s(replanner.config, bc.camera_fps) if bc.replan else None
    followed_labels = ("stroke", "descend", "lift") if follow else ("stroke",)
    min_clear = check_clearance(
        scene,
        [approach, descend, stroke0, lift0, ret0, retreat0],
        cfg.clearance_m,
        followed=None if lag is None else dict.fromkeys(followed_labels, lag),
    )
    dt = scene.config.timestep_s
    total = int(round((approach.duration_s + n_strokes * cycle + retreat0.duration_s) / dt))
    total += int(8.0 / dt)
    log = SessionLog.allocate(total)
    fixtures = fixture_geoms(scene)
    from .controller import JointController
    from .force_control import ForceSupervisor, OffsetController

    fc = cfg.force_control
    ctrl = OffsetController(scene, cfg.gains) if fc else JointController(scene, cfg.gains)
    sup = (
        ForceSupervisor(scene, fc, ctrl, cfg.seed, total)
        if fc and isinstance(ctrl, OffsetController)
        else None
    )
    # the schedule unfolds as it goes: each segment is planned from where the last one ended
    queue: list[tuple[str, int]] = [("approach", -1)]
    for k in range(n_strokes):
        queue += [("descend", k), ("stroke", k), ("lift", k)]
        queue.append(("return", -1) if k < n_strokes - 1 else ("retreat", -1))
    timed: list[JointTrajectory] = []
    frames: list[FrameRecord] = []
    frame_dt = 1.0 / bc.camera_fps
    next_frame_t = math.inf
    n_frame = 0
    camera_s = 0.0
    n, stopped, reason, done = 0, False, "", 0
    abort: JointTrajectory | None = None
    current: JointTrajectory | None = None
    label_k = -1
    pending: tuple[float, ReplanResult] | None = None  # a result still being computed
    seg: FollowedSegment | None = None  # the descent or lift being re-aimed at the body
    stroke_shape: tuple[float, float] | None = None  # the shape the descent landed on
    follow_counts = {"splices": 0, "partial": 0, "refused": 0}
    follow_why: list[str] = []

    def look(t_now: float) -> ReplanResult:
        """One frame rendered now and tracked (:meth:`Replanner.track`), recorded."""
        nonlocal n_frame, camera_s
        n_frame += 1
        q_meas = scene.qpos(data)
        c0 = time.perf_counter()
        scene.update_back(t_now, camera.context)
        seen = camera.capture(data, seed=cfg.seed * 100003 + n_frame).depth
        camera_s += time.perf_counter() - c0
        if on_capture is not None:
            on_capture(t_now, seen, q_meas)
        spoiled, ts = faults.frame(
            t_now, seen, replanner.intrinsics, (replanner.start_px, replanner.end_px)
        )
        res = replanner.track(spoiled, ts, q_meas, t_now)
        frames.append(FrameRecord(t_now, res.kind, res.latency_s, res.offset_m, res.coefficients))
        if on_frame is not None:
            on_frame(res, replanner)
        return res

    def start(label: str, k: int) -> JointTrajectory:
        nonlocal seg, stroke_shape
        t0 = float(data.time)
        q_end = current.q_rad[-1] if current is not None else home
        seg = None
        if label == "approach":
            tr = approach
        elif label == "descend":
            tr = descend
            if follow:
                # aimed at where the back is now (a frame taken as it sets off), re-aimed per
                # frame on the way down
                look(t0)
                shape = replanner.shape
                stroke_shape = None if shape == (0.0, 0.0) else shape
                T_now = kin.fk(q_end) @ T_ft
                target = np.asarray(replanner.poses_for(stroke_shape)[0])
                if stroke_shape is not None or k > 0:
                    tr = planner.segment(
                        interpolate_poses(T_now, target, 0.001),
                        q_end,
                        cfg.contact_speed_mps,
                        0.1,
                        "descend",
                    )
                seg = FollowedSegment("descend", T_now, target, shape, last_ok_s=t0)
                replanner.resume_clock(t0)
        elif label == "stroke":
            faults.stroke_started(k, t0)
            tr0 = replanner.begin(t0, q_end, shape=stroke_shape if follow else None)
            return replace(tr0, tags={"stroke": float(k)})
        elif label == "lift":
            T_end = kin.fk(q_end) @ T_ft
            T_up = lifted(T_end[None], cfg.lift_m)[0]
            tr = planner.segment(
                interpolate_poses(T_end, T_up, 0.001),
                q_end,
                cfg.contact_speed_mps,
                0.1,
                "lift",
            )
            if follow:
                shape = replanner.shape
                ref_end = np.asarray(replanner.poses_for(shape)[-1][:3, 3])
                seg = FollowedSegment("lift", T_end, T_up, shape, ref_end_m=ref_end, last_ok_s=t0)
                replanner.resume_clock(t0)
        elif label == "return":
            tr = _return(planner, kin.fk(q_end) @ T_ft, hover[0], q_end, q_hover, cfg)
        else:
            tr = planner.segment(
                interpolate_poses(kin.fk(q_end) @ T_ft, T_home),
                q_end,
                cfg.travel_speed_mps,
                0.2,
                "retreat",
            )
        return replace(tr.shifted(t0), tags={**tr.tags, "stroke": float(k)})

    while n < total:
        if abort is None and (current is None or data.time > current.t_end_s + 1e-9):
            if current is not None and current.label == "lift":
                done += 1
            if not queue:
                break
            label, label_k = queue.pop(0)
            if pending is not None and pending[1].trajectory is not None:
                replanner.revert(float(data.time), "the stroke ended before the result came")
            pending = None
            if seg is not None:
                follow_counts["splices"] += seg.splices
                follow_counts["partial"] += seg.partial
                follow_counts["refused"] += seg.refused
                follow_why.extend(seg.why)
            current = start(label, label_k)
            timed.append(current)
            ctrl.follow(current)
            if label == "stroke" and bc.replan:
                next_frame_t = float(data.time) + frame_dt
            elif seg is not None:
                # the descent looked at the back as it set off (its aim); the next frame later
                next_frame_t = float(data.time) + frame_dt
        elif abort is not None and data.time > abort.t_end_s + 0.2:
            break
        tr = abort or current
        assert tr is not None
        if n % 5 == 0:
            scene.update_back(float(data.time))
        if pending is not None and abort is None and data.time + 1e-9 >= pending[0]:
            res = pending[1]
            pending = None
            if res.trajectory is not None and res.trajectory.t0_s < data.time - 1e-9:
                # it came after the time it was to take over: following it now would jump
                res = replanner.revert(float(data.time), "the result came after its start")
            tr, stop_reason = _take(res, replanner, ctrl, current, timed, on_frame)
            current = tr if res.trajectory is not None else current
            if stop_reason:
                stopped, reason = True, stop_reason
                if sup is not None:
                    sup.stop()
                abort = start_retreat(planner, scene, data, T_home, cfg, ctrl)
            tr = abort or current
            assert tr is not None
        if (
            seg is not None
            and abort is None
            and tr.label == seg.label
            and data.time + 1e-9 >= next_frame_t
        ):
            next_frame_t += frame_dt
            t_now = float(data.time)
            res = look(t_now)
            if res.stop and seg.label == "lift":
                # The pad is leaving the body (the lifting arm can hide the back from the
                # camera): the lift goes on as last aimed, unfollowed, and the next descent
                # looks afresh — it stops the session if the back is still not seen.
                seg.why.append(f"the lift stopped following the body: {res.reason}")
                next_frame_t = math.inf
            elif res.stop:
                stopped, reason = True, f"replanning stopped the {seg.label}: {res.reason}"
                if sup is not None:
                    sup.stop()
                tr = abort = start_retreat(planner, scene, data, T_home, cfg, ctrl)
            else:
                new = None
                if res.kind == "replanned" and current is not None:
                    shape = replanner.shape
                    new = seg.follow(
                        current,
                        shape,
                        replanner.poses_for(shape),
                        t_now,
                        replanner.robot,
                        replanner.config,
                    )
                if new is not None and current is not None:
                    current = tr = replace(new, tags=dict(current.tags))
                    timed[-1] = current
                    ctrl.follow(current)
                    if seg.label == "descend":
                        stroke_shape = seg.shape
                lagging = seg.lagging_s(t_now, current, replanner.config)
                if lagging > replanner.config.max_stale_s:
                    stopped = True
                    reason = (
                        f"the {seg.label} could not follow the body for {lagging * 1000:.0f} ms "
                        f"(limit {replanner.config.max_stale_s * 1000:.0f} ms; last: "
                        f"{seg.why[-1] if seg.why else res.kind}); stopped and retreated"
                    )
                    if sup is not None:
                        sup.stop()
                    tr = abort = start_retreat(planner, scene, data, T_home, cfg, ctrl)
        if (
            bc.replan
            and abort is None
            and tr.label == "stroke"
            and data.time + 1e-9 >= next_frame_t
        ):
            next_frame_t += frame_dt
            n_frame += 1
            t_now = float(data.time)
            q_meas = scene.qpos(data)
            depth: NDArray[np.uint16] | None = None
            if pending is not None:
                pass  # the replanner is still busy with the last frame: this one is skipped
            elif not (bc.drop_every and n_frame % bc.drop_every == 0):
                c0 = time.perf_counter()
                scene.update_back(t_now, camera.context)
                depth = camera.capture(data, seed=cfg.seed * 100003 + n_frame).depth
                camera_s += time.perf_counter() - c0
                if on_capture is not None:
                    on_capture(t_now, depth, q_meas)
            if pending is None:
                depth, ts = faults.frame(
                    t_now, depth, replanner.intrinsics, (replanner.start_px, replanner.end_px)
                )
                latency, expected = faults.replan_latency(t_now)
                res = replanner.update(depth, ts, q_meas, t_now + (latency if expected else 0.0))
                frames.append(
                    FrameRecord(t_now, res.kind, res.latency_s, res.offset_m, res.coefficients)
                )
                if latency > 0:
                    pending = (t_now + latency, res)
                else:
                    tr, stop_reason = _take(res, replanner, ctrl, current, timed, on_frame)
                    current = tr if res.trajectory is not None else current
                    if stop_reason:
                        stopped, reason = True, stop_reason
                        if sup is not None:
                            sup.stop()
                        abort = start_retreat(planner, scene, data, T_home, cfg, ctrl)
                    tr = abort or current
                    assert tr is not None
        if sup is not None and abort is None:
            try:
                sup.before_step(tr, data)
            except ForceFault as e:
                stopped, reason = True, f"{e} at t = {data.time:.2f} s ({tr.label}); retreated"
                sup.stop()
                tr = abort = start_retreat(planner, scene, data, T_home, cfg, ctrl)
        force = faults.force(float(data.time), control_step(scene, data, ctrl, log, n, tr, on_step))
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
    result = SessionResult(
        config=cfg,
        scene=scene,
        frame=frame,  # type: ignore[arg-type]
        plan=plan,  # type: ignore[arg-type]
        T_base_camera_used=np.asarray(replanner.T_robot_camera, dtype=np.float64),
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
        plan_depth=plan_depth,
    )
    if seg is not None:
        follow_counts["splices"] += seg.splices
        follow_counts["partial"] += seg.partial
        follow_counts["refused"] += seg.refused
        follow_why.extend(seg.why)
    return BreathingResult(result, bc, replanner, frames, camera_s, follow_counts, follow_why)


def _take(
    res: ReplanResult,
    replanner: Replanner,
    ctrl: object,
    current: JointTrajectory | None,
    timed: list[JointTrajectory],
    on_frame: Callable[[ReplanResult, Replanner], None] | None,
) -> tuple[JointTrajectory, str]:
    """Acts on one update's result: follow a new trajectory (→ it), keep the current one, or
    report why to stop (→ the reason; the caller retreats)."""
    assert current is not None
    if on_frame is not None:
        on_frame(res, replanner)
    tr = current
    if res.trajectory is not None:
        tr = replace(res.trajectory, tags=dict(current.tags))
        timed[-1] = tr
        ctrl.follow(tr)  # type: ignore[attr-defined]
    return tr, (f"replanning stopped the stroke: {res.reason}" if res.stop else "")


def _return(
    planner: SegmentPlanner, T_from: F64, T_to: F64, q_from: F64, q_to: F64, cfg: SessionConfig
) -> JointTrajectory:
    """From the lifted end of a stroke back above its start, ending exactly at ``q_to``."""
    tr = planner.segment(
        interpolate_poses(T_from, T_to), q_from, cfg.travel_speed_mps, 0.2, "return"
    )
    return snap_end(tr, q_to)
