"""``backstroke demo --body ...``: a body mesh as the person, and ``--motion``."""

from __future__ import annotations

import argparse
import math
from typing import Any

from ..errors import InputError
from . import _args

__all__ = ["add_body_args", "body_doc", "body_scene"]

_BODY_FLAGS = (
    ("--body-yaw-deg", "body_yaw_deg", 0.0),
    ("--stroke-offset-mm", "stroke_offset_mm", 0.0),
    ("--stroke-length-mm", "stroke_length_mm", 200.0),
    ("--body-shift-mm", "body_shift_mm", None),
    ("--body-subdivisions", "body_subdivisions", _args.BODY_SUBDIVISIONS),
)


def add_body_args(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group(
        "a body as the person (issue 11): any mesh, a shipped sample or an ANNY phenotype"
    )
    g.add_argument(
        "--body",
        metavar="SPEC",
        help="FILE (OBJ/PLY/STL/GLB: metres, z up, the person facing −y so the back faces +y), "
        "sample:NAME (shipped: see backstroke.bodies.list_samples()), or "
        "anny:gender=..,age=..,muscle=..,weight=..,height=..,proportions=..[,posture="
        "seated|upright|slouched] (values 0–1, adults only: age >= 0.667; needs "
        "pip install 'backstroke[anny]' and pip install --no-deps anny)",
    )
    g.add_argument(
        "--body-yaw-deg",
        type=float,
        default=0.0,
        metavar="DEG",
        help="turn the body about z first (for a mesh facing another heading; default 0)",
    )
    _args.add_subdivisions(
        g,
        "--body-subdivisions",
        "Loop subdivisions of the body mesh, 0-3 (default 2: the smooth surface the mesh "
        "stands for, which the camera, the height field and the truth normals all use; "
        "0: the mesh as given)",
    )
    g.add_argument(
        "--stroke-offset-mm",
        type=float,
        default=0.0,
        metavar="MM",
        help="lateral offset of the stroke from the back's midline (mm, default 0)",
    )
    g.add_argument(
        "--stroke-length-mm",
        type=_args.positive_float,
        default=200.0,
        metavar="MM",
        help="stroke length on the skin from 5 cm below C7 downwards (mm, default 200)",
    )
    g.add_argument(
        "--body-shift-mm",
        type=_args.floats(3, "--body-shift-mm"),
        default=None,
        metavar="X,Y,Z",
        help="move the body from its default place in the world (mm; default 0,0,0)",
    )
    m = p.add_argument_group("person motion (issue 11): on top of breathing; implies --breathing")
    m.add_argument(
        "--motion",
        choices=("sway", "shift"),
        help="sway: ±--motion-mm (default 10) along the back's normal at --sway-hz; "
        "shift: --motion-mm (default 20) towards the robot in 0.5 s at --shift-at-s",
    )
    m.add_argument("--motion-mm", type=float, default=None, metavar="MM", help="amplitude (mm)")
    m.add_argument(
        "--sway-hz", type=_args.positive_float, default=0.2, metavar="F", help="default 0.2 Hz"
    )
    m.add_argument(
        "--shift-at-s",
        type=_args.non_negative_float,
        default=5.0,
        metavar="S",
        help="sim time the shift starts (s, default 5: during the first stroke)",
    )


def _motion(args: argparse.Namespace) -> Any:
    if args.motion is None:
        if args.motion_mm is not None:
            raise InputError("--motion-mm only applies with --motion")
        return None
    from ..sim.motion import PersonMotion

    default = 10.0 if args.motion == "sway" else 20.0
    amp = (default if args.motion_mm is None else args.motion_mm) / 1000.0
    return PersonMotion(
        kind=args.motion, amplitude_m=amp, frequency_hz=args.sway_hz, start_s=args.shift_at_s
    )


def body_scene(args: argparse.Namespace) -> tuple[Any, Any, Any]:
    """(SceneConfig or None, Placement or None, PersonMotion or None) from the flags; the
    body is loaded, checked and placed, and the stroke's reach checked with the IK before
    anything moves."""
    motion = _motion(args)
    if args.body is None:
        given = [f for f, name, d in _BODY_FLAGS if getattr(args, name) != d]
        if given:
            raise InputError(f"{', '.join(given)} only apply with --body")
        if motion is None:
            return None, None, None
        from ..sim.scene import SceneConfig

        return SceneConfig(hfield_headroom_m=0.01 + motion.max_outward_m + 0.005), None, motion
    if not math.isfinite(args.body_yaw_deg) or not math.isfinite(args.stroke_offset_mm):
        raise InputError("--body-yaw-deg and --stroke-offset-mm must be finite")
    from ..bodies import load_body
    from ..sim.body_scene import body_scene_config, check_reach

    body = load_body(args.body, yaw_deg=args.body_yaw_deg, subdivisions=args.body_subdivisions)
    shift = tuple(v / 1000.0 for v in (args.body_shift_mm or (0.0, 0.0, 0.0)))
    headroom = 0.01 + (abs(motion.amplitude_m) + 0.005 if motion is not None else 0.0)
    cfg, placement = body_scene_config(
        body,
        offset_m=args.stroke_offset_mm / 1000.0,
        length_m=args.stroke_length_mm / 1000.0,
        shift_m=(shift[0], shift[1], shift[2]),
        headroom_m=headroom,
    )
    check_reach(cfg, placement)
    return cfg, placement, motion


def body_home(scene_cfg: Any, placement: Any) -> tuple[float, ...]:
    """The session's home joints (rad): the demo's fixed home for the mannequin, a home on the
    stroke's IK branch out of the camera's view when a body needs one (``sim/body_home.py``)."""
    from ..sim.session import HOME_Q_RAD

    if placement is None:
        return HOME_Q_RAD
    from ..sim.body_home import body_home_q_rad

    return body_home_q_rad(scene_cfg, placement, HOME_Q_RAD)


def body_doc(placement: Any, cfg: Any, motion: Any) -> dict[str, Any]:
    """report.json's ``body`` (and ``motion``) sections."""
    out: dict[str, Any] = {}
    if placement is not None:
        b = placement.body
        out["body"] = {
            "name": b.name,
            "phenotype": b.phenotype,
            "triangles": len(b.faces),
            "subdivisions": b.subdivisions,
            "stroke_offset_mm": placement.stroke.offset_m * 1000,
            "stroke_length_mm": placement.stroke.length_m * 1000,
            "hfield_spacing_mm": cfg.hfield_spacing_m * 1000,
            "markers_world_m": placement.markers_m.tolist(),
            "T_world_body": placement.T_world_body.tolist(),
        }
    if motion is not None:
        out["motion"] = motion.as_dict()
    return out
