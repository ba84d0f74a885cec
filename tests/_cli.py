"""The CLI's refusal contract, for the tests: exit 2 and the reason on one line."""

from __future__ import annotations

import pytest

from backstroke.cli import main


def refused(
    capsys: pytest.CaptureFixture[str],
    argv: list[str],
    *needles: str,
    after_notices: bool = False,
) -> str:
    """Runs ``backstroke argv``; asserts exit code 2 and stderr of one ``error:`` line holding
    every needle (``after_notices``: progress notices may come before it), no traceback.
    Returns that line."""
    code = main(argv)
    err = capsys.readouterr().err.strip()
    assert code == 2, err
    assert "Traceback" not in err, err
    lines = err.splitlines()
    if after_notices:
        assert sum("error" in line for line in lines) == 1, err
        lines = lines[-1:]
    assert len(lines) == 1 and "error: " in lines[0], err
    for n in needles:
        assert n in lines[0], lines[0]
    return lines[0]
