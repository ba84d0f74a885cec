"""The fourth outsiders' pass on the running simulation: force settings, breathing, shifts,
seeds and bodies nobody had run (README, "Fourth outsiders' pass"). Each test failed before
its fix."""

from __future__ import annotations

from pathlib import Path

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


# --- a set point the loop cannot reach within its offset bound is said, not left silent -----


def test_a_set_point_out_of_the_loops_reach_is_reported() -> None:
    """Before: ``demo --force-n 5 --tissue-n-per-mm 0.2`` ran the whole stroke with the offset at
    its +10 mm bound, holding 2.5 N against the 5 N set point, and said nothing but the error
    figures. Now report.json carries the time at the bound and the demo says why."""
    import backstroke.sim  # noqa: F401  (headless GL before mujoco)
    from backstroke.force_loop import ForceLoopConfig
    from backstroke.sim.force_control import ForceControlConfig
    from backstroke.sim.force_metrics import force_metrics, offset_bound_note
    from backstroke.sim.scene import SceneConfig
    from backstroke.sim.session import SessionConfig, run_session
    from backstroke.sim.timing import SPEEDS_MPS

    r = run_session(
        SessionConfig(
            speed_mps=SPEEDS_MPS["medium"],
            strokes=1,
            force_control=ForceControlConfig(loop=ForceLoopConfig(setpoint_n=5.0)),
            scene=SceneConfig(tissue_stiffness_n_per_m=200.0),
        )
    )
    assert not r.stopped
    m = force_metrics(r, 5.0)
    assert m.force_error_mean_n < -1.5  # far short of the set point: the bound holds δ
    assert m.offset_max_mm == pytest.approx(10.0, abs=0.01)
    assert m.offset_at_bound_s is not None and m.offset_at_bound_s > 2.0
    note = offset_bound_note(r, m)
    assert "offset sat at its +10 mm bound" in note and "against the 5 N set point" in note
    assert "lower the set point" in note


# --- a return the arm's branch cannot follow goes home and back ------------------------------

TURNED_HEAVY_WOMAN = (
    "anny:gender=0,age=1,muscle=0.2,weight=0.9,height=0.3,proportions=0.3,posture=seated"
)


@pytest.mark.slow
def test_a_return_across_a_wrist_singularity_goes_home_and_back(tmp_path: object) -> None:
    """Before: a short, heavy, old woman turned 10° (``--body-yaw-deg 10``) was refused before
    moving, even for one stroke, which makes no return: "return: … wrist_1_joint would turn
    0.11 rad at once". At the stroke's end the arm stands near its wrist singularity (wrist 2
    at −0.17 rad); the hover path back, thinned or whole, and a straight line all cross it.
    The return now goes by the retreat home, turns the wound wrist back there (2π) and takes
    the approach: two strokes, no contact lost."""
    import json
    from pathlib import Path

    out = Path(str(tmp_path))
    argv = ["demo", "--method", "surface", "--speed", "medium", "--strokes", "2"]
    argv += ["--body", TURNED_HEAVY_WOMAN, "--body-yaw-deg", "10", "--out", str(out)]
    assert main(argv) == 0
    r = json.loads((out / "report.json").read_text())["surface"]
    assert r["strokes"] == 2 and not r["stopped"]
    assert r["theta_error_mean_deg"] < 1.0 and r["contact_lost_s"] == 0.0


def test_the_arm_in_front_of_the_band_is_named_not_taken_for_the_backs_edge(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """Before: refused with "the back ends within 0.015 m of it on the image's left side": the
    arm at this stroke's home stands 16 cm from the lens, nearer than the D435 reads, so the
    band beside the path holds holes the planner took for the back's edge."""
    argv = ["demo", "--body", "sample:male_middle_average_seated", "--stroke-length-mm", "350"]
    argv += ["--method", "surface", "--strokes", "1", "--speed", "medium", "--out", str(tmp_path)]
    assert main(argv) == 2
    last = capsys.readouterr().err.strip().splitlines()[-1]
    assert "the camera cannot see the back around the stroke" in last
    assert "the arm at home (upper_arm_link) is in the way of" in last
