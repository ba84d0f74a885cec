"""Output files replaced whole, or not at all: :class:`StagedOutputs`, :func:`write_text`.

A command writes each of its outputs (``--out``, ``--trajectory``, ``--rerun-save``, a
report) to a temporary file beside its target — the same folder, so the rename is atomic —
and renames them onto their targets only when the whole command has succeeded. A refused
command therefore leaves every existing output as it was and creates none: rerun's file
sink used to truncate an existing ``.rrd`` the moment it opened, and a plan refused after that
left it empty; ``--trajectory`` was written before ``--out`` failed, and a failed write left
half a file.
"""

from __future__ import annotations

import os
import stat
import tempfile
from collections.abc import Callable
from pathlib import Path
from types import TracebackType

from .errors import InputError

__all__ = ["StagedOutputs", "check_writable", "write_text"]


def _mode_for(target: Path) -> int:
    """The existing target's permission bits, else a new file's (0o666 less the umask)."""
    try:
        return stat.S_IMODE(target.stat().st_mode)
    except OSError:
        mask = os.umask(0)
        os.umask(mask)
        return 0o666 & ~mask


class StagedOutputs:
    """Temporary files beside their targets, renamed onto them by :meth:`commit` (on leaving
    a ``with`` block normally) or removed by :meth:`discard` (on an exception). ``closing``
    registers what must be closed before either (a writer holding a staged file open)."""

    def __init__(self) -> None:
        self._staged: list[tuple[Path, Path]] = []
        self._closers: list[Callable[[], None]] = []

    def path(self, target: str | Path, what: str = "output") -> Path:
        """A new, empty temporary file beside ``target`` (its suffix kept) to write instead of
        it. Raises :class:`InputError` naming ``what`` when ``target`` cannot be written."""
        real = Path(os.path.realpath(target))  # a symlink's target is what gets replaced
        if real.is_dir():
            raise InputError(f"cannot write {what} {str(target)!r}: it is a folder; give a file")
        folder = real.parent
        if not folder.is_dir():
            raise InputError(
                f"cannot write {what} {str(target)!r}: the folder {str(folder)!r} does not exist"
            )
        try:
            fd, name = tempfile.mkstemp(
                dir=folder, prefix=f".{real.name}.", suffix=f".part{real.suffix}"
            )
        except OSError as e:
            raise InputError(f"cannot write {what} {str(target)!r}: {e.strerror or e}") from None
        os.close(fd)
        tmp = Path(name)
        os.chmod(tmp, _mode_for(real))
        self._staged.append((tmp, real))
        return tmp

    def write_text(self, target: str | Path, text: str, what: str = "output") -> None:
        """Stages ``text`` for ``target``."""
        tmp = self.path(target, what)
        try:
            tmp.write_text(text)
        except OSError as e:
            raise InputError(f"cannot write {what} {str(target)!r}: {e.strerror or e}") from None

    def closing(self, close: Callable[[], None]) -> None:
        """``close()`` runs before the files are committed or discarded."""
        self._closers.append(close)

    def _close(self, quiet: bool = False) -> None:
        closers, self._closers = self._closers, []
        for close in closers:
            if not quiet:
                close()
                continue
            try:
                close()
            except Exception:  # noqa: S110  # discarding after a refusal: that one is reported
                pass

    def commit(self) -> None:
        """Renames every staged file onto its target (in the order staged)."""
        self._close()
        staged, self._staged = self._staged, []
        for i, (tmp, target) in enumerate(staged):
            try:
                os.replace(tmp, target)
            except OSError as e:
                for rest, _ in staged[i:]:
                    rest.unlink(missing_ok=True)
                raise InputError(f"cannot write {str(target)!r}: {e.strerror or e}") from None

    def discard(self) -> None:
        """Removes every staged file; the targets stay as they were."""
        self._close(quiet=True)
        staged, self._staged = self._staged, []
        for tmp, _ in staged:
            tmp.unlink(missing_ok=True)

    def __enter__(self) -> StagedOutputs:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        if exc_type is None:
            self.commit()
        else:
            self.discard()


def write_text(target: str | Path, text: str, what: str = "output") -> None:
    """Writes ``text`` to ``target`` whole or not at all (an existing file stays as it was
    when the write fails)."""
    with StagedOutputs() as out:
        out.write_text(target, text, what)


def check_writable(target: str | Path, what: str = "output") -> None:
    """Refuses (:class:`InputError` naming ``what``) a ``target`` that could not be written —
    its folder missing or read-only, the name a folder — by making and removing the file that
    would stand in for it. ``target`` itself is not touched."""
    staged = StagedOutputs()
    staged.path(target, what)
    staged.discard()
