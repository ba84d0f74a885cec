"""The fourth outsiders' pass on the running simulation: force settings, breathing, shifts,
seeds and bodies nobody had run (README, "Fourth outsiders' pass"). Each test failed before
its fix."""

from __future__ import annotations

import pytest

from backstroke.cli import build_parser, main
from backstroke.commands.demo import _force_session
from backstroke.errors import InputError

# --- a lowered stop ceiling alone is not refused for the set-point ceiling's default --------


def _demo_force(argv: list[str]) -> object:
    return _force_session(build_parser().parse_args(["demo", *argv]))["force_control"]


@pytest.mark.parametrize("limit", ["4", "2.5"])
def test_a_lowered_force_limit_is_taken_with_its_share_as_the_set_point_ceiling(
    limit: str,
) -> None:
    """Before: ``demo --force-limit-n 4`` (any stop ceiling ≤ 5 N) was refused: "the set-point
    ceiling (5 N) must stay below the force ceiling that stops the stroke (4 N)" — a flag the
    user never gave. The set-point ceiling now keeps the defaults' share (5 of 10 N) of a
    lowered stop ceiling."""
    fc = _demo_force(["--force-limit-n", limit, "--force-n", "1.2"])
    assert fc is not None
    loop = fc.loop  # type: ignore[attr-defined]
    assert loop.force_ceiling_n == float(limit)
    assert loop.setpoint_ceiling_n == pytest.approx(0.5 * float(limit))
    assert loop.setpoint_n == 1.2


def test_a_set_point_above_the_derived_ceiling_is_refused_naming_where_it_came_from() -> None:
    with pytest.raises(
        InputError,
        match=r"3 N is above the 1.75 N set-point ceiling \(0.5 × the "
        r"3.5 N stop ceiling, --force-limit-n",
    ):
        _demo_force(["--force-limit-n", "3.5", "--force-n", "3"])
    # given explicitly, both ceilings are the user's
    fc = _demo_force(
        ["--force-limit-n", "3.5", "--force-n", "3", "--force-setpoint-ceiling-n", "3.2"]
    )
    assert fc.loop.setpoint_ceiling_n == 3.2  # type: ignore[attr-defined]
    with pytest.raises(InputError, match=r"set-point ceiling \(4 N\) must stay below"):
        _demo_force(["--force-limit-n", "4", "--force-setpoint-ceiling-n", "4"])
    # the default stop ceiling keeps the loop's 5 N
    with pytest.raises(InputError, match="6 N is above the 5 N set-point ceiling; refusing"):
        _demo_force(["--force-n", "6"])


def test_force_control_off_does_not_check_the_loop_it_does_not_run(
    capsys: pytest.CaptureFixture[str],
) -> None:
    """Before: ``demo --force-control off --force-limit-n 3`` was refused for the (unused) force
    loop's set-point ceiling; the session's own contact-force stop is all that flag sets then."""
    assert _demo_force(["--force-control", "off", "--force-limit-n", "3"]) is None
    assert main(["demo", "--force-limit-n", "40", "--strokes", "1", "--out", "/nonexistent/x"]) == 2
    assert "the force ceiling (40 N) must be inside the sensor's ±30 N range" in (
        capsys.readouterr().err
    )
