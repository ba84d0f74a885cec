"""``backstroke run``: execute a planned stroke on a real UR arm over RTDE (or --dry-run)."""

from __future__ import annotations

import argparse
import sys
from typing import TYPE_CHECKING, Any

import numpy as np

from ..errors import InputError
from . import _args
from ._force_args import add_force_args, force_loop_config, force_settings_lines

if TYPE_CHECKING:
    from ..ur.plan_file import JointPlan

#: Longest --ramp-s (s): a ramp is sampled at 500 Hz, and 1e9 s asked for 7 TiB.
MAX_RAMP_S = 60.0


def add_parser(sub: Any) -> None:
    p: argparse.ArgumentParser = sub.add_parser(
        "run",
        help="execute a planned stroke on a UR arm over RTDE",
        description="Time a plan's joint path at a TCP speed with the time law of the MuJoCo "
        "execution, validate the 500 Hz servoJ stream against the URDF's limits and the "
        "speed ceilings, then move to the approach pose and stream it (needs the ur extra). "
        "Untested on hardware in CI.",
    )
    p.add_argument(
        "plan",
        metavar="PLAN.json",
        help="from `backstroke plan --extrinsics T.json --ik` (needs 'joints' and "
        "robot-frame 'positions')",
    )
    p.add_argument(
        "--robot-ip", metavar="IP", help="the controller's address (not needed with --dry-run)"
    )
    p.add_argument(
        "--dry-run",
        action="store_true",
        help="print what would be sent and the validation result; connect to nothing",
    )
    p.add_argument(
        "--speed",
        default="slow",
        metavar="slow|medium|M/S",
        help="TCP speed: slow (2.8 cm/s), medium (8.5 cm/s) or metres per second",
    )
    p.add_argument(
        "--ramp-s",
        type=_args.float_in(0.0, MAX_RAMP_S, "s"),
        default=0.3,
        help="shortest speed ramp at start and end (s), default 0.3 as in the simulation; "
        f"longer when --accel needs it; at most {MAX_RAMP_S:g}",
    )
    p.add_argument(
        "--accel",
        type=_args.positive_float,
        default=None,
        metavar="M/S2",
        help="largest TCP acceleration along the stroke (m/s^2), default the simulated "
        "stroke's (backstroke.sim.timing.STROKE_ACCELERATION_MPS2, 0.25)",
    )
    p.add_argument("--lookahead-s", type=float, default=0.1, help="servoJ lookahead 0.03-0.2 s")
    p.add_argument("--gain", type=float, default=300.0, help="servoJ gain 100-2000")
    p.add_argument(
        "--max-tcp-speed",
        type=_args.positive_float,
        default=0.25,
        metavar="M/S",
        help="TCP speed ceiling (m/s), default 0.25",
    )
    p.add_argument(
        "--max-joint-accel",
        type=_args.positive_float,
        default=4.0,
        metavar="RAD/S2",
        help="joint acceleration ceiling (rad/s^2), default 4",
    )
    p.add_argument("--urdf", metavar="ROBOT.urdf", help="robot model (default: the shipped UR3e)")
    # off by default on the real arm: the force loop is tested in simulation and against the
    # fake, never on hardware (turn it on after checking its sign and gains on a dummy)
    add_force_args(p, default="off")
    p.add_argument(
        "--tcp",
        metavar="T_flange_tcp.json",
        help="the tool the plan was solved for (default: the plan's T_flange_tcp, else the "
        "flange); the plan's positions and poses must be the FK of its joints at this tool, "
        "and the TCP speed ceiling is checked there",
    )
    p.set_defaults(run=run)


def _speed(text: str) -> float:
    from ..export import parse_speed_mps  # imported on use: scipy stays out of CLI start-up

    return parse_speed_mps(text)


def _tcp(args: argparse.Namespace, plan: JointPlan) -> np.ndarray | None:
    """T_flange_tcp from --tcp or the plan; both given must agree."""
    from ..frames import MAX_TCP_OFFSET_M, load_transform

    if args.tcp is None:
        return plan.T_flange_tcp
    tcp = load_transform(args.tcp, name="T_flange_tcp", max_offset_m=MAX_TCP_OFFSET_M)
    if plan.T_flange_tcp is not None and not np.allclose(tcp, plan.T_flange_tcp, atol=1e-9):
        raise InputError(
            f"--tcp {args.tcp!r} is not the T_flange_tcp the plan {args.plan!r} was solved for; "
            "re-plan with this tool or drop --tcp"
        )
    return tcp


def arc_length_m(path: str, positions_m: np.ndarray) -> np.ndarray:
    """(N,) TCP arc length (m) along the plan's positions (N, 3); refuses a standstill."""
    step = np.linalg.norm(np.diff(positions_m, axis=0), axis=1)
    if not (step > 0).all():
        k = int(np.argmin(step > 0)) + 1
        raise InputError(
            f"plan {path!r}: waypoint {k} repeats waypoint {k - 1}'s position; "
            "the path must advance along the stroke"
        )
    return np.concatenate([[0.0], np.cumsum(step)])


def run(args: argparse.Namespace) -> int:
    from ..robot import UR3e, UrArm
    from ..sim.timing import SERVO_RATE_HZ, STROKE_ACCELERATION_MPS2, time_parametrise
    from ..ur import ServoConfig, StreamLimits, execute_trajectory, validate_stream
    from ..ur.path_check import check_follows_path
    from ..ur.plan_file import load_joint_plan

    servo = ServoConfig(lookahead_s=args.lookahead_s, gain=args.gain)
    limits = StreamLimits(
        max_joint_accel_rad_s2=args.max_joint_accel, max_tcp_speed_mps=args.max_tcp_speed
    )
    loop = force_loop_config(args)  # a refused set point stops here, before anything else
    plan = load_joint_plan(args.plan)
    tcp = _tcp(args, plan)
    robot = UrArm.from_urdf(args.urdf, tcp=tcp) if args.urdf else UR3e(tcp=tcp)
    plan.check_fk(robot, args.plan)
    plan.check_steps(args.plan)
    joints, positions = plan.joints_rad, plan.positions_m
    speed = _speed(args.speed)
    traj = time_parametrise(
        joints,
        arc_length_m(args.plan, positions),
        speed,
        acceleration=STROKE_ACCELERATION_MPS2 if args.accel is None else args.accel,
        dt_s=1.0 / SERVO_RATE_HZ,
        limits=limits.joint_limits(robot),
        min_ramp_s=args.ramp_s,
        label="stroke",
    )
    check_follows_path(
        robot,
        traj.q_rad,
        traj.p,
        positions,
        f"plan {args.plan!r}: between its waypoints",
        "they lie too far apart; re-plan with a finer --step-mm",
    )
    force_on = args.force_control == "on"
    if force_on:
        return _run_force(args, robot, traj, limits, servo, loop)
    if args.dry_run:
        check = validate_stream(traj.q_rad, traj.dt_s, robot, limits)
        print("\n".join(force_settings_lines(loop, False)))
        fmt = ", ".join
        print(f"would connect to {args.robot_ip or '(no --robot-ip given)'}")
        print(
            f"0. timed at {traj.tags['cruise_speed']:.4f} m/s ({traj.speed_scale:.0%} of "
            f"{speed} m/s), ramps {traj.tags['ramp_s']:.3f} s, {traj.duration_s:.3f} s in all"
        )
        print(
            f"1. moveJ to the approach pose [{fmt(f'{v:.4f}' for v in traj.q_rad[0])}] rad "
            f"at {servo.approach_speed_rad_s} rad/s, {servo.approach_accel_rad_s2} rad/s^2"
        )
        print(
            f"2. servoJ x {len(traj)} at {SERVO_RATE_HZ:.0f} Hz (t = {traj.dt_s} s, lookahead "
            f"{servo.lookahead_s} s, gain {servo.gain:.0f}), initPeriod/waitPeriod each period, "
            f"ending at [{fmt(f'{v:.4f}' for v in traj.q_rad[-1])}] rad"
        )
        print(f"3. servoStop({servo.servo_stop_decel}), stopScript, disconnect")
        print(f"validation: {check.summary()}")
        return 0 if check.ok else 2
    if not args.robot_ip:
        raise InputError("give --robot-ip (or --dry-run)")
    check = execute_trajectory(args.robot_ip, traj, robot=robot, limits=limits, servo=servo)
    print(f"done: {check.summary()}", file=sys.stderr)
    return 0


def _run_force(
    args: argparse.Namespace, robot: Any, traj: Any, limits: Any, servo: Any, loop: Any
) -> int:
    """The force-controlled stroke: hover, zero, descend, stroke, lift (``ur.force``)."""
    from ..ur import URDriver, validate_stream
    from ..ur.force import ForceStroke, describe_plan, plan_force_stroke

    plan = plan_force_stroke(robot, traj, limits=limits.joint_limits(robot))
    checks = [
        validate_stream(t.q_rad, t.dt_s, robot, limits)
        for t in (plan.descend, plan.stroke, plan.lift)
    ]
    if args.dry_run:
        print(f"would connect to {args.robot_ip or '(no --robot-ip given)'}")
        print(
            f"0. stroke timed at {traj.tags['cruise_speed']:.4f} m/s, {traj.duration_s:.3f} s; "
            f"servoJ lookahead {servo.lookahead_s} s, gain {servo.gain:.0f}"
        )
        print("\n".join(describe_plan(plan)))
        print("\n".join(force_settings_lines(loop, True)))
        for name, c in zip(("descent", "stroke", "lift-off"), checks, strict=True):
            print(f"validation ({name}, before the force offset): {c.summary()}")
        return 0 if all(c.ok for c in checks) else 2
    for c in checks:
        c.raise_if_violated()
    if not args.robot_ip:
        raise InputError("give --robot-ip (or --dry-run)")
    with URDriver(args.robot_ip, servo=servo) as driver:
        ForceStroke(driver, robot, loop).run(plan)
    print("done: force-controlled stroke", file=sys.stderr)
    return 0
