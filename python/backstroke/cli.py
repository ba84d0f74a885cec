"""The ``backstroke`` command. Each subcommand lives in ``backstroke/commands/<name>.py`` with
``add_parser(subparsers)`` and ``run(args) -> int``; this file only dispatches and turns every
refusal into one line on stderr and a non-zero exit."""

from __future__ import annotations

import argparse
import os
import re
import sys
from collections.abc import Sequence
from importlib import import_module
from typing import Any, NoReturn

from .errors import BackstrokeError

__all__ = ["main"]

#: Subcommands, in the order ``--help`` lists them.
COMMANDS = ("demo", "plan", "population", "study", "capture", "calibrate", "run")

EXIT_REFUSED = 2
EXIT_INTERNAL = 3


class _StoreOnce(argparse._StoreAction):
    """argparse's ``store``, refusing what it would silently resolve: an option given twice
    (argparse keeps the last: ``--start 456,111 --start 400,100`` planned from the second)
    and an empty text value (``--extrinsics ""`` planned in the camera frame, ``--out ""``
    printed to stdout, ``--urdf ""`` took the shipped arm: each flag read as absent)."""

    def __call__(
        self,
        parser: argparse.ArgumentParser,
        namespace: argparse.Namespace,
        values: Any,
        option_string: str | None = None,
    ) -> None:
        name = "/".join(self.option_strings) or self.metavar or self.dest
        if values == "" and self.type is None:
            parser.error(f"argument {name}: expected a value, got an empty string")
        if option_string is not None:
            seen: set[str] = parser.__dict__.setdefault("_options_given", set())
            if self.dest in seen:
                parser.error(f"argument {name}: given more than once; give it once")
            seen.add(self.dest)
        super().__call__(parser, namespace, values, option_string)


class OneLineParser(argparse.ArgumentParser):
    """argparse with every usage error as one line (``backstroke plan: error: …``, exit 2),
    not the usage block, and values starting with ``-`` and a digit (``--start -5,0``) taken
    as values, not as unknown options. An option given twice, or an empty value for a text
    option, is refused (:class:`_StoreOnce`). Subcommand parsers inherit the class."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        # argparse's own test (a bare negative number) misses "-5,0" and "-1e-3,2"; no
        # backstroke option starts with a dash and a digit.
        self._negative_number_matcher = re.compile(r"^-\.?\d")
        self.register("action", None, _StoreOnce)
        self.register("action", "store", _StoreOnce)

    def parse_known_args(  # type: ignore[override]
        self, args: Sequence[str] | None = None, namespace: argparse.Namespace | None = None
    ) -> tuple[argparse.Namespace, list[str]]:
        self.__dict__["_options_given"] = set()  # per parse: the parser may be reused
        return super().parse_known_args(args, namespace)

    def error(self, message: str) -> NoReturn:
        self.exit(EXIT_REFUSED, f"{self.prog}: error: {message}\n")


def build_parser() -> argparse.ArgumentParser:
    parser = OneLineParser(
        prog="backstroke",
        description="Robot strokes that follow the shape of a person's back.",
    )
    from . import __version__

    parser.add_argument("--version", action="version", version=f"backstroke {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for name in COMMANDS:
        import_module(f".commands.{name}", __package__).add_parser(sub)
    return parser


def one_line(message: str) -> str:
    """``message`` on one line: a library's multi-line text (lxml's parse errors, a wrapped
    exception) joined by " / " so the refusal stays the one line a caller greps for."""
    return " / ".join(part.strip() for part in message.splitlines() if part.strip())


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as e:  # --help, --version, or a usage error already printed
        return e.code if isinstance(e.code, int) else EXIT_REFUSED
    try:
        return int(args.run(args) or 0)
    except BackstrokeError as e:
        print(f"backstroke {args.command}: error: {one_line(str(e))}", file=sys.stderr)
        return EXIT_REFUSED
    except KeyboardInterrupt:
        print(f"backstroke {args.command}: interrupted", file=sys.stderr)
        return 130
    except Exception as e:  # a bug, not a refusal: still one line unless asked for more
        if os.environ.get("BACKSTROKE_DEBUG"):
            raise
        print(
            f"backstroke {args.command}: internal error: {type(e).__name__}: {one_line(str(e))} "
            "(set BACKSTROKE_DEBUG=1 for a traceback)",
            file=sys.stderr,
        )
        return EXIT_INTERNAL


if __name__ == "__main__":
    sys.exit(main())
