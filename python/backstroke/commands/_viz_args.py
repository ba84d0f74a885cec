"""The rerun flags shared by ``plan`` and ``demo``: ``--rerun`` (spawn the viewer) and
``--rerun-save FILE.rrd`` (headless). rerun itself is imported only when one is given."""

from __future__ import annotations

import argparse
import os
from pathlib import Path
from typing import Any

from .. import _outfile
from .._outfile import StagedOutputs
from ..errors import InputError
from . import _args


def add(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("rerun 3D view (the viz extra: pip install 'backstroke[viz]')")
    g.add_argument(
        "--rerun",
        action="store_true",
        help="stream the run to a rerun viewer it spawns (needs a display)",
    )
    g.add_argument(
        "--rerun-save",
        metavar="FILE.rrd",
        help="write the rerun recording to FILE.rrd (headless; open it with `rerun FILE.rrd`)",
    )
    g.add_argument(
        "--rerun-hz",
        type=_args.positive_float,
        default=25.0,
        metavar="HZ",
        help="rate of the arm's pose and the TCP in the recording (sim time, default 25; the "
        "force is logged every 2 ms step regardless)",
    )


def display_available() -> bool:
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def open_view(args: argparse.Namespace, command: str, staged: StagedOutputs) -> Any:
    """The :class:`backstroke.viz.RerunView` the flags ask for, or None. Refuses in one line
    before any work: --rerun without a display, a save path that is not .rrd, rerun missing.
    The recording goes to a file ``staged`` renames onto ``--rerun-save`` when the command
    succeeds (rerun's sink truncates the file it opens: a refused command left an existing
    recording empty); ``staged`` also closes the view first."""
    if not (args.rerun or args.rerun_save):
        return None
    if args.rerun and not display_available():
        raise InputError(
            "--rerun spawns a viewer and needs a display (DISPLAY is not set); use "
            "--rerun-save FILE.rrd and open the file where there is one"
        )
    save = None
    if args.rerun_save:
        check_writable(args.rerun_save)
    from ..viz import RerunView

    if args.rerun_save:
        save = str(staged.path(args.rerun_save, "--rerun-save"))
    try:
        view = RerunView(
            f"backstroke_{command}", spawn=args.rerun, save=save, rate_hz=args.rerun_hz
        )
    except RuntimeError as e:  # rerun's file sink, e.g. a file system that refuses it
        raise InputError(f"--rerun-save {args.rerun_save!r}: cannot write it ({e})") from None
    staged.closing(view.close)
    return view


def check_writable(path: str) -> None:
    """Refuses (one line, before any work) a ``--rerun-save`` name that is not ``.rrd``, an
    existing recording that is read-only, or a name that cannot be created (its folder
    missing, not a folder or not writable, or the name a folder: ``_outfile.check_writable``).
    rerun's file sink raised a RuntimeError for these (exit 3, "internal error")."""
    if not str(path).endswith(".rrd"):
        raise InputError(f"--rerun-save needs a .rrd file name, got {path!r}")
    target = Path(path)
    if target.is_file() and not os.access(target, os.W_OK):
        raise InputError(f"--rerun-save {path!r}: not writable here")
    _outfile.check_writable(path, "--rerun-save")
