"""Pose paths → timed joint segments: the pieces a session's schedule is made of.

Straight-line/slerp pose interpolation, lifted copies of a path, the IK-and-timing step that
turns a TCP pose sequence into a :class:`JointTrajectory`, and the abort retreat built from
wherever the arm is.
"""

from __future__ import annotations

import math
from dataclasses import replace
from typing import TYPE_CHECKING

import mujoco
import numpy as np
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation, Slerp

from ..errors import BackstrokeError, SafetyError
from .controller import JointController
from .kinematics import ArmKinematics
from .scene import Scene
from .timing import JointTrajectory, time_parametrise

if TYPE_CHECKING:
    from .session import SessionConfig

F64 = NDArray[np.float64]
#: Joint speed (rad/s, and rad/s² for its ramps) of the turn back at home a return via home
#: may need (:func:`return_segment`).
HOME_TURN_SPEED_RAD_S = 1.0


def perturb(T: F64, err_m: float, err_rad: float, seed: int) -> F64:
    """T with a translation of err_m and a rotation of err_rad about seeded random axes."""
    if err_m == 0 and err_rad == 0:
        return T.copy()
    rng = np.random.default_rng(seed + 7919)
    d, a = rng.normal(size=3), rng.normal(size=3)
    P = np.eye(4)
    P[:3, :3] = Rotation.from_rotvec(a / np.linalg.norm(a) * err_rad).as_matrix()
    P[:3, 3] = d / np.linalg.norm(d) * err_m
    return np.asarray(P @ T, dtype=np.float64)


def interpolate_poses(A: F64, B: F64, step_m: float = 0.002, step_rad: float = 0.01) -> F64:
    """(K, 4, 4) poses from A to B: straight line and slerp, steps no longer than given."""
    dist = float(np.linalg.norm(B[:3, 3] - A[:3, 3]))
    rots = Rotation.from_matrix(np.stack([A[:3, :3], B[:3, :3]]))
    angle = float((rots[0].inv() * rots[1]).magnitude())
    k = max(2, int(math.ceil(max(dist / step_m, angle / step_rad))) + 1)
    s = np.linspace(0.0, 1.0, k)
    out = np.repeat(np.eye(4)[None], k, axis=0)
    out[:, :3, :3] = Slerp([0.0, 1.0], rots)(s).as_matrix()
    out[:, :3, 3] = A[:3, 3] + s[:, None] * (B[:3, 3] - A[:3, 3])
    return out


def arc_length_m(poses: F64) -> F64:
    """(N,) TCP arc length (m) along a pose sequence (N, 4, 4), 0 at the first pose."""
    return np.concatenate(
        [[0.0], np.cumsum(np.linalg.norm(np.diff(poses[:, :3, 3], axis=0), axis=1))]
    )


def path_parameter(poses: F64) -> F64:
    """Path parameter of a pose sequence: TCP arc length plus 5 cm per radian of rotation."""
    dp = np.linalg.norm(np.diff(poses[:, :3, 3], axis=0), axis=1)
    R = Rotation.from_matrix(poses[:, :3, :3])
    da = (R[:-1].inv() * R[1:]).magnitude()
    return np.concatenate([[0.0], np.cumsum(dp + 0.05 * da + 1e-9)])


def lifted(poses: F64, lift_m: float) -> F64:
    out = poses.copy()
    out[:, :3, 3] -= lift_m * poses[:, :3, 2]  # tool z points into the back
    return out


class SegmentPlanner:
    """Turns TCP pose sequences (base frame) into timed joint trajectories."""

    def __init__(self, scene: Scene, kin: ArmKinematics, cfg: SessionConfig) -> None:
        self.scene, self.kin, self.cfg = scene, kin, cfg
        self.T_tcp_flange = np.linalg.inv(scene.config.T_flange_tcp)

    def segment(
        self,
        tcp_poses: F64,
        seed_q: F64,
        speed: float,
        accel: float,
        label: str,
        p: F64 | None = None,
    ) -> JointTrajectory:
        flange = tcp_poses @ self.T_tcp_flange
        q = self.kin.ik_path(flange, seed_q)
        jump = float(np.max(np.abs(q[0] - seed_q)))
        if jump > 1e-3:
            raise SafetyError(
                f"{label}: the joint path starts {jump:.3f} rad away from where the "
                f"arm is (an IK branch change){self._why_not_this_branch(tcp_poses, seed_q)}; "
                "refusing"
            )
        q[0] = seed_q
        if p is None:
            p = path_parameter(tcp_poses)
        return time_parametrise(
            q,
            p,
            speed,
            acceleration=accel,
            dt_s=self.scene.config.timestep_s,
            limits=self.cfg.limits,
            label=label,
        )

    def _why_not_this_branch(self, tcp_poses: F64, seed_q: F64) -> str:
        """Where the branch the arm is on stops following ``tcp_poses`` (N, 4, 4), said for a
        refusal: the pose and the joint that would turn past the IK step bound there."""
        from ..robot import DEFAULT_MAX_STEP_RAD

        arm = self.kin.arm
        q = np.asarray(seed_q, dtype=np.float64)
        along_m = arc_length_m(tcp_poses)
        for i, T in enumerate(tcp_poses @ self.T_tcp_flange):
            try:
                nxt = np.asarray(arm.ik_nearest(T, q), dtype=np.float64)
            except BackstrokeError as e:
                return f": on the arm's branch, {along_m[i] * 1000:.0f} mm along the path, {e}"
            step = np.abs(nxt - q)
            j = int(np.argmax(step))
            if step[j] > DEFAULT_MAX_STEP_RAD:
                return (
                    f": on the arm's branch, {along_m[i] * 1000:.0f} mm along the "
                    f"{along_m[-1] * 1000:.0f} mm path, {arm.joint_names[j]} would turn "
                    f"{step[j]:.2f} rad at once (a singularity or a joint limit on the way) — "
                    "other stroke pixels or another home pose may avoid it"
                )
            q = nxt
        return ""


def approach_from_home(
    planner: SegmentPlanner, home_q_rad: F64, hover_start: F64, speed_mps: float
) -> tuple[JointTrajectory, F64]:
    """The approach from home to the stroke's hover start ``hover_start`` (4, 4), and the home
    joints (rad) it starts from: ``home_q_rad``, or, when the arm's branch cannot follow the
    approach from them, the same home pose with one wrist wound a whole turn the other way
    (±2π, within its limits), the first such winding whose approach passes.

    A stroke whose tool is turned about half a turn from the home's (an upward stroke from
    the mannequin's fixed home, whose wrist 3 sits at 3.31 rad) slerps the tool round by
    nearly π, past wrist 3's +2π limit; wound to 3.31 − 2π the wrist turns the same way within
    it. The pose is the same, so the camera's frame and the plan taken at home hold. Raises
    the first approach's :class:`SafetyError` when no winding passes."""
    T_home = planner.kin.fk(home_q_rad) @ planner.scene.config.T_flange_tcp
    path = interpolate_poses(T_home, hover_start)
    try:
        return planner.segment(path, home_q_rad, speed_mps, 0.2, "approach"), home_q_rad
    except SafetyError as e:
        first = e
    limits = planner.kin.arm.joint_limits_rad
    for j in (5, 4, 3):
        for turn in (-2.0 * math.pi, 2.0 * math.pi):
            q = home_q_rad.copy()
            q[j] += turn
            if not limits[j, 0] <= q[j] <= limits[j, 1]:
                continue
            try:
                return planner.segment(path, q, speed_mps, 0.2, "approach"), q
            except SafetyError:
                continue
    raise first


def return_segment(
    planner: SegmentPlanner,
    hover: F64,
    q_from: F64,
    speed_mps: float,
    via_home: tuple[JointTrajectory, JointTrajectory],
) -> JointTrajectory:
    """The way back from the end of the stroke's hover path ``hover`` (N, 4, 4) to its start,
    from joints ``q_from``, the first of these the arm's branch can follow:

    1. the hover path backwards, thinned to about 100 poses (every body before: unchanged);
    2. the whole hover path (a sharply bent back, where the thinned path's corners need a
       wrist step beyond the IK bound or an acceleration beyond the limits);
    3. one straight line with a slerped orientation (the replanned session's return);
    4. home and back: ``via_home`` = (the retreat from the hover's end to home, the approach
       from home to the hover's start), both already planned and checked for the session.
       Where the arm's branch crosses a wrist singularity between the two hovers (a turned
       body: wrist 2 near 0 at the stroke's end), the first three turn a wrist past the IK's
       step bound; the session was refused for a return that a single stroke never makes.
       Where the way round the stroke wound a joint by a whole turn (the retreat reaches
       the home pose with a wrist 2π from the home joints), it is turned back at home, at
       ``HOME_TURN_SPEED_RAD_S``, before the approach.

    The session's clearance check covers whichever is taken."""
    thinned = hover[::-1][:: max(1, len(hover) // 100)]
    if not np.allclose(thinned[-1], hover[0]):
        thinned = np.concatenate([thinned, hover[:1]])
    for path in (thinned, hover[::-1], interpolate_poses(hover[-1], hover[0])):
        try:
            return planner.segment(path, q_from, speed_mps, 0.2, "return")
        except SafetyError:
            continue
    retreat, approach = via_home
    if float(np.max(np.abs(retreat.q_rad[0] - q_from))) > 1e-3:
        raise SafetyError("return: the retreat does not start where the lift ends; refusing")
    legs = [retreat]
    turn = approach.q_rad[0] - retreat.q_rad[-1]
    if float(np.max(np.abs(turn))) > 1e-3:
        # the way round the stroke wound a joint (a whole turn of a wrist past its
        # singularity): at home, away from the person, turn it back before the approach
        k = max(2, int(math.ceil(float(np.max(np.abs(turn))) / 0.01)) + 1)
        s = np.linspace(0.0, 1.0, k)[:, None]
        q = retreat.q_rad[-1] + s * turn
        p = np.concatenate([[0.0], np.cumsum(np.max(np.abs(np.diff(q, axis=0)), axis=1))])
        legs.append(
            time_parametrise(
                q,
                p,
                HOME_TURN_SPEED_RAD_S,
                acceleration=HOME_TURN_SPEED_RAD_S,
                dt_s=retreat.dt_s,
                limits=planner.cfg.limits,
                label="return",
            )
        )
    legs.append(approach)
    p_parts, end = [legs[0].p], float(legs[0].p[-1])
    for g in legs[1:]:
        p_parts.append(g.p[1:] + end)
        end += float(g.p[-1])
    return JointTrajectory(
        0.0,
        retreat.dt_s,
        np.vstack([legs[0].q_rad, *(g.q_rad[1:] for g in legs[1:])]),
        np.vstack([legs[0].qd_rad_s, *(g.qd_rad_s[1:] for g in legs[1:])]),
        np.vstack([legs[0].qdd_rad_s2, *(g.qdd_rad_s2[1:] for g in legs[1:])]),
        np.concatenate(p_parts),
        np.concatenate([legs[0].cruise, *(g.cruise[1:] for g in legs[1:])]),
        "return",
        min(g.speed_scale for g in legs),
        tags={"via_home": 1.0, "home_turn_rad": float(np.max(np.abs(turn)))},
    )


def snap_end(traj: JointTrajectory, q_end: F64) -> JointTrajectory:
    """Ends ``traj`` exactly at ``q_end`` (the return lands where the next descent starts)."""
    err = q_end - traj.q_rad[-1]
    if np.max(np.abs(err)) > 1e-3:
        raise SafetyError(
            f"{traj.label}: the return path ends {np.max(np.abs(err)):.3f} rad "
            "from the start of the next stroke (an IK branch change); refusing"
        )
    w = np.linspace(0.0, 1.0, len(traj))[:, None]
    q = traj.q_rad + w**3 * (10 - 15 * w + 6 * w**2) * err
    return replace(traj, q_rad=q)


def start_retreat(
    planner: SegmentPlanner,
    scene: Scene,
    data: mujoco.MjData,
    T_home: F64,
    cfg: SessionConfig,
    ctrl: JointController,
) -> JointTrajectory:
    """Abort: from where the arm is now, lift the pad off along the tool axis, then go home;
    timed from now and handed to the controller. Returns that trajectory."""
    abort = abort_trajectory(planner, scene, data, T_home, cfg).shifted(float(data.time))
    ctrl.follow(abort)
    return abort


def abort_trajectory(
    planner: SegmentPlanner, scene: Scene, data: mujoco.MjData, T_home: F64, cfg: SessionConfig
) -> JointTrajectory:
    """From where the arm is now: lift the pad off along the tool axis, then go home (t = 0 at
    its start)."""
    q_now = scene.qpos(data)
    T_now = planner.kin.fk(q_now) @ scene.config.T_flange_tcp
    up = T_now.copy()
    up[:3, 3] -= cfg.lift_m * T_now[:3, 2]
    lift = planner.segment(
        interpolate_poses(T_now, up, 0.001), q_now, cfg.contact_speed_mps * 2, 0.2, "abort"
    )
    home = planner.segment(
        interpolate_poses(up, T_home), lift.q_rad[-1], cfg.travel_speed_mps, 0.2, "abort"
    )
    n = len(lift)
    q = np.vstack([lift.q_rad, home.q_rad])
    qd = np.vstack([lift.qd_rad_s, home.qd_rad_s])
    qdd = np.vstack([lift.qdd_rad_s2, home.qdd_rad_s2])
    p = np.concatenate([lift.p, home.p + lift.p[-1]])
    return JointTrajectory(
        0.0,
        lift.dt_s,
        q,
        qd,
        qdd,
        p,
        np.zeros(len(q), bool),
        "abort",
        tags={"lift_samples": float(n)},
    )
