"""``backstroke plan``: depth frame + two pixels → the stroke's waypoints and tool poses (JSON)."""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any

from .._outfile import StagedOutputs
from ..camera import Intrinsics, load_intrinsics
from ..depth_io import load_depth
from ..errors import InputError
from ..frames import MAX_CAMERA_DISTANCE_M, MAX_TCP_OFFSET_M, load_transform
from ..plan import (
    DEFAULT_EDGE_MARGIN_M,
    DEFAULT_MAX_NOISE_M,
    DEFAULT_MIN_BEND_RADIUS_M,
    DEFAULT_PAD_RADIUS_M,
    LATERAL,
    METHODS,
    StrokePlan,
    plan_stroke,
)
from ..robot import STROKE_SEED_RAD, UR3e, UrArm
from . import _args


def add_parser(sub: Any) -> None:
    p: argparse.ArgumentParser = sub.add_parser(
        "plan",
        help="plan a stroke on a depth frame",
        description="Plan a stroke on a depth frame and print (or write) it as JSON.",
    )
    p.add_argument(
        "depth",
        nargs="?",
        help="depth frame: .npy (uint16 raw or float metres), 16-bit PNG, or a "
        "RealSense recording (.db3/.bag; intrinsics and depth units from it)",
    )
    p.add_argument(
        "--frame",
        type=_args.non_negative_int,
        metavar="K",
        help="with a recording: plan on frame K (0-based, playback order), default 0",
    )
    p.add_argument(
        "--post-process",
        action="store_true",
        help="with a recording: RealSense spatial, temporal and hole-filling filters "
        "(run over frames 0..K so the temporal filter sees its history)",
    )
    p.add_argument(
        "--average",
        type=_args.int_in(1, 120),
        default=1,
        metavar="N",
        help="with a recording: plan on the mean of N frames ending at --frame (default frame "
        "N-1) when the person kept still over them (motion above 2 mm: the latest frame "
        "alone, said on stderr); default 1",
    )
    p.add_argument("--sample", action="store_true", help="use the shipped sample capture")
    p.add_argument(
        "--intrinsics", metavar="CAM.json", help="camera intrinsics (pyrealsense2 names)"
    )
    p.add_argument("--start", type=_args.pixel, metavar="U,V", help="start pixel (upper back)")
    p.add_argument("--end", type=_args.pixel, metavar="U,V", help="end pixel (lower back)")
    p.add_argument(
        "--extrinsics", metavar="T.json", help="T_robot_camera: express poses in the robot frame"
    )
    p.add_argument(
        "--step-mm",
        type=_args.positive_float,
        default=1.0,
        help="waypoint spacing (mm), default 1.0",
    )
    p.add_argument(
        "--method",
        choices=METHODS,
        default="surface",
        help="surface (default: the back as a surface, full 3D normals), cubic (the paper's) "
        "or linear (baseline)",
    )
    p.add_argument(
        "--via",
        type=_args.pixel,
        action="append",
        default=[],
        metavar="U,V",
        help="a pixel the stroke passes through between start and end (repeat for more; "
        "surface only): the path is a smooth curve through them on the back",
    )
    p.add_argument(
        "--pad-mm",
        type=_args.non_negative_float,
        default=DEFAULT_PAD_RADIUS_M * 1000.0,
        help="surface: radius over which the tool's normal is averaged (mm), default "
        f"{DEFAULT_PAD_RADIUS_M * 1000:.0f}",
    )
    p.add_argument(
        "--min-bend-mm",
        type=_args.non_negative_float,
        default=DEFAULT_MIN_BEND_RADIUS_M * 1000.0,
        help="surface: refuse a path along which the back bends more tightly than this radius "
        f"(mm; a fold of the skin the pad cannot follow), default "
        f"{DEFAULT_MIN_BEND_RADIUS_M * 1000:.0f}; 0 accepts any bend (and turns off the check "
        "of the skin beside the path: a fold parallel to it)",
    )
    p.add_argument(
        "--edge-mm",
        type=_args.non_negative_float,
        default=DEFAULT_EDGE_MARGIN_M * 1000.0,
        help="surface: refuse a path nearer than this to the back's edge on either side "
        f"(mm; the pad would overhang the body), default {DEFAULT_EDGE_MARGIN_M * 1000:.0f}; "
        "0 turns the check off, and the one that refuses a path ending on the back's edge",
    )
    p.add_argument(
        "--max-noise-mm",
        type=_args.non_negative_float,
        default=DEFAULT_MAX_NOISE_M * 1000.0,
        help="surface: refuse a frame whose fit leaves a residual scale above this (mm; far "
        f"noisier than a depth camera: sunlight, a failing sensor), default "
        f"{DEFAULT_MAX_NOISE_M * 1000:.0f}; 0 turns the check off",
    )
    p.add_argument(
        "--lateral",
        choices=LATERAL,
        default="constant",
        help="across the stroke: constant (the paper's x) or in_plane (the pixels' line)",
    )
    p.add_argument(
        "--band",
        type=_args.non_negative_int,
        default=0,
        metavar="K",
        help="cubic/linear: median over ±K pixels across the segment (default 0)",
    )
    p.add_argument(
        "--press-mm",
        type=_args.non_negative_float,
        default=0.0,
        help="press depth along the inward normal (mm), default 0",
    )
    p.add_argument(
        "--ik",
        action="store_true",
        help="also solve the UR3e joint path (adds 'joints', N×6 rad); needs --extrinsics "
        "(--sample brings its own, and the demo's TCP)",
    )
    p.add_argument(
        "--seed",
        type=_args.floats(6, "--seed"),
        metavar="Q1,..,Q6",
        help="IK seed (rad) that picks the arm's branch; default: the stroking "
        "configuration backstroke.STROKE_SEED_RAD",
    )
    p.add_argument(
        "--tcp",
        metavar="T.json",
        help="T_flange_tcp: the hand's contact point on the flange (default: the flange)",
    )
    p.add_argument("--out", metavar="plan.json", help="write the JSON here instead of stdout")
    g = p.add_argument_group("trajectory export (trajectory_msgs/JointTrajectory)")
    g.add_argument(
        "--trajectory",
        metavar="traj.yaml|traj.json|traj.csv",
        help="with --ik: time the joint path at --speed, validate it against the URDF's "
        "limits and write it (ROS 2 YAML as `ros2 topic pub` takes it, JSON, or CSV "
        "time_s,q1..q6)",
    )
    g.add_argument(
        "--speed",
        metavar="slow|medium|M/S",
        help="TCP speed of the exported trajectory: slow (2.8 cm/s, default), medium "
        "(8.5 cm/s) or m/s",
    )
    g.add_argument(
        "--trajectory-rate-hz",
        type=_args.positive_float,
        metavar="HZ",
        help="points per second in the export (default 500, the servo rate, also the most; "
        "the nearest rate 500/k is taken and said; 20-50 keeps the YAML small enough for "
        "`ros2 topic pub`)",
    )
    from . import _viz_args

    _viz_args.add(p)
    p.set_defaults(run=run, planner_defaults={d: p.get_default(d) for d in METHOD_FLAGS})


def _inputs(
    args: argparse.Namespace,
) -> tuple[Any, Intrinsics, tuple[float, float], tuple[float, float]]:
    on_recording = args.frame is not None or args.post_process or args.average != 1
    if args.sample:
        if on_recording:
            raise InputError(
                "--frame/--post-process/--average apply to a RealSense recording (.db3/.bag) "
                "only, not --sample"
            )
        if args.depth or args.intrinsics:
            raise InputError(
                "--sample brings its own depth and intrinsics; drop DEPTH/--intrinsics"
            )
        from ..sample import load_sample

        s = load_sample()
        return s.depth, s.intrinsics, args.start or s.start_px, args.end or s.end_px
    if not args.depth:
        raise InputError("give a DEPTH file (or --sample)")
    from ..realsense.source import is_recording

    if is_recording(args.depth):
        return _recording_inputs(args)
    if on_recording:
        raise InputError(
            "--frame/--post-process/--average apply to a RealSense recording (.db3/.bag) only"
        )
    missing = [f"--{n}" for n in ("intrinsics", "start", "end") if getattr(args, n) is None]
    if missing:
        raise InputError(f"missing {', '.join(missing)}")
    return load_depth(args.depth), load_intrinsics(args.intrinsics), args.start, args.end


def _recording_inputs(
    args: argparse.Namespace,
) -> tuple[Any, Intrinsics, tuple[float, float], tuple[float, float]]:
    from ..realsense.source import PostProcessing, read_recording_frame

    if args.intrinsics:
        raise InputError("a recording carries its own intrinsics; drop --intrinsics")
    missing = [f"--{n}" for n in ("start", "end") if getattr(args, n) is None]
    if missing:
        raise InputError(f"missing {', '.join(missing)}")
    post = PostProcessing() if args.post_process else None
    if args.average == 1:
        frame = read_recording_frame(args.depth, args.frame or 0, post=post)
        return frame.depth_raw, frame.intrinsics, args.start, args.end
    from ..still import plan_depth

    last = args.average - 1 if args.frame is None else args.frame
    first = last - args.average + 1
    if first < 0:
        raise InputError(
            f"--average {args.average} needs frames {first}..{last}; "
            f"give --frame {args.average - 1} or more"
        )
    frames = _recording_frames(args.depth, first, last, post)
    intrinsics = frames[-1].intrinsics
    seen = plan_depth([f.depth_raw for f in frames], intrinsics)
    args.plan_frames_doc = seen.to_json()
    print(f"frames {first}..{last}: {seen.note}", file=sys.stderr)
    return seen.depth, intrinsics, args.start, args.end


def _recording_frames(path: str, first: int, last: int, post: Any) -> list[Any]:
    """Frames ``first..last`` (0-based, playback order) of a recording, in one playback."""
    from ..realsense.source import RealSenseSource

    out, count = [], 0
    with RealSenseSource.recording(path, post=post) as src:
        for frame in src:
            if count >= first:
                out.append(frame)
            count += 1
            if count > last:
                return out
    raise InputError(
        f"recording {str(path)!r} has {count} frames; asked for frames {first}..{last} (0-based)"
    )


def _extrinsics(args: argparse.Namespace) -> Any:
    """T_robot_camera: --extrinsics, else the sample's with --sample --ik, else None."""
    if args.extrinsics:
        return load_transform(args.extrinsics, max_offset_m=MAX_CAMERA_DISTANCE_M)
    if args.sample and args.ik:
        from ..sample import load_sample

        return load_sample().T_robot_camera
    return None


#: The flags that set one method's planner only, each with the methods it applies to: a value
#: other than the default with another method had no effect and was not said (``--band 3``
#: with the surface, ``--pad-mm 20`` with the cubic), as ``--via`` with the cubic is refused.
METHOD_FLAGS = {
    "pad_mm": ("surface",),
    "min_bend_mm": ("surface",),
    "edge_mm": ("surface",),
    "max_noise_mm": ("surface",),
    "lateral": ("cubic", "linear"),
    "band": ("cubic", "linear"),
}


def check_method_flags(args: argparse.Namespace, parser_defaults: dict[str, Any]) -> None:
    """Refuses a planner setting changed from its default for a method that does not use it."""
    for dest, methods in METHOD_FLAGS.items():
        if args.method not in methods and getattr(args, dest) != parser_defaults[dest]:
            flag = "--" + dest.replace("_", "-")
            raise InputError(
                f"{flag} applies to --method {'/'.join(methods)} only, not {args.method!r}; "
                f"drop it or choose that method"
            )


def make_plan(args: argparse.Namespace) -> StrokePlan:
    check_method_flags(args, args.planner_defaults)
    depth, intrinsics, start, end = _inputs(args)
    T = _extrinsics(args)
    return plan_stroke(
        depth,
        intrinsics,
        start,
        end,
        method=args.method,
        via=args.via,
        lateral=args.lateral,
        step_m=args.step_mm / 1000.0,
        band_px=args.band,
        T_robot_camera=T,
        press_depth_m=args.press_mm / 1000.0,
        pad_radius_m=args.pad_mm / 1000.0,
        min_bend_radius_m=args.min_bend_mm / 1000.0,
        edge_margin_m=args.edge_mm / 1000.0,
        max_noise_m=args.max_noise_mm / 1000.0,
    )


def write_json(doc: dict[str, Any], out: str | None, staged: StagedOutputs) -> None:
    """The plan JSON to ``out`` (staged in ``staged``: renamed on success), or to stdout."""
    text = json.dumps(doc)
    if out:
        staged.write_text(out, text + "\n", "--out")
    else:
        sys.stdout.write(text + "\n")


def make_arm(args: argparse.Namespace) -> UrArm | None:
    """The UR3e with the requested TCP when ``--ik`` is given (checked before planning)."""
    if not args.ik:
        for flag in ("seed", "tcp", "trajectory", "trajectory_rate_hz"):
            if getattr(args, flag) is not None:
                raise InputError(f"--{flag.replace('_', '-')} only applies with --ik")
        return None
    if not args.extrinsics and not args.sample:
        raise InputError(
            "--ik needs --extrinsics T_robot_camera.json: the joints solve robot-frame poses"
        )
    tcp = (
        load_transform(args.tcp, name="T_flange_tcp", max_offset_m=MAX_TCP_OFFSET_M)
        if args.tcp
        else None
    )
    if tcp is None and args.sample:
        from ..sample import load_sample

        tcp = load_sample().T_flange_tcp
    return UR3e(tcp=tcp)


def run(args: argparse.Namespace) -> int:
    from . import _viz_args

    # every output (--rerun-save, --trajectory, --out) goes to a file beside its target,
    # renamed onto it only when the whole command succeeded: a refusal leaves them as they were
    notes: list[str] = []
    with StagedOutputs() as staged:
        viz = _viz_args.open_view(args, "plan", staged)  # refuses before any work when it cannot
        code = _run(args, viz, staged, notes)
    for note in notes:
        print(note, file=sys.stderr)
    return code


def _run(args: argparse.Namespace, viz: Any, staged: StagedOutputs, notes: list[str]) -> int:
    arm = make_arm(args)
    speed = None
    if args.trajectory:
        from ..export import _format_of, parse_speed_mps

        _format_of(args.trajectory)  # a bad name is refused before planning
        speed = parse_speed_mps(args.speed or "slow")
    elif args.speed is not None:
        raise InputError("--speed only applies with --trajectory")
    plan = make_plan(args)
    doc = plan.to_json()
    if getattr(args, "plan_frames_doc", None) is not None:
        doc["plan_frames"] = args.plan_frames_doc
    joints = None
    if arm is not None:
        seed = args.seed if args.seed is not None else STROKE_SEED_RAD
        # The whole stroke or nothing: ik_path raises naming the first failing waypoint.
        joints = arm.ik_path(plan.poses, seed)
        doc["joints"] = joints.tolist()
        # the tool the joints were solved for: `run` checks the poses against FK at it
        doc["T_flange_tcp"] = arm.T_flange_tcp.tolist()
    if arm is not None and speed is not None:
        from ..export import stroke_trajectory, trajectory_text

        traj = stroke_trajectory(plan, arm, seed, speed, rate_hz=args.trajectory_rate_hz)
        staged.write_text(args.trajectory, trajectory_text(traj, args.trajectory, arm)[1])
        cruise = traj.cruise_speed_mps or speed
        slower = f" (joint limits; {speed * 100:.1f} asked)" if cruise < speed * 0.999 else ""
        rate = ""
        if args.trajectory_rate_hz is not None and len(traj) > 1:
            step_s = float(traj.time_from_start_ns[1] - traj.time_from_start_ns[0]) * 1e-9
            rate = f" ({1.0 / step_s:g} points/s, {step_s * 1e3:g} ms apart)"
        notes.append(
            f"wrote {args.trajectory}: {len(traj)} points{rate} over {traj.duration_s:.3f} s, "
            f"cruising at {cruise * 100:.2f} cm/s{slower}, within the URDF's limits"
        )
    if viz is not None:
        depth, intrinsics, _, _ = _inputs(args)
        viz.log_plan(plan, joints=joints, robot=arm, depth=depth, intrinsics=intrinsics)
        if args.rerun_save:
            notes.append(f"wrote {args.rerun_save}")
    write_json(doc, args.out, staged)
    if args.out:
        notes.append(f"wrote {args.out}")
    return 0
