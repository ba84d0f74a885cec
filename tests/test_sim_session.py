"""End to end in MuJoCo: capture, plan, clearance check, strokes, force ceiling, measurement."""

from __future__ import annotations

import numpy as np
import pytest

import backstroke.sim  # noqa: F401  (headless GL before mujoco)
from backstroke.errors import SafetyError
from backstroke.sim.evaluate import evaluate_session
from backstroke.sim.session import SessionConfig, run_session
from backstroke.sim.timing import SPEEDS_MPS


@pytest.fixture(scope="module")
def one_stroke():  # type: ignore[no-untyped-def]
    r = run_session(SessionConfig(method="cubic", speed_mps=SPEEDS_MPS["medium"], strokes=1))
    return r, evaluate_session(r)


def test_one_complete_stroke(one_stroke) -> None:  # type: ignore[no-untyped-def]
    r, m = one_stroke
    assert not r.stopped
    labels = [t.label for t in r.schedule]
    assert labels == ["approach", "descend", "stroke", "lift", "retreat"]
    np.testing.assert_allclose(r.log.q_rad[-1], r.config.home_q_rad, atol=2e-3)  # back home
    assert m.strokes == 1 and len(m.markers_theta_error_deg) == 5
    assert m.theta_error_mean_deg < 2.0 and m.theta_error_max_deg < 4.0
    assert m.tcp_speed_mean_mps == pytest.approx(0.085, rel=0.02)
    assert 1.0 < m.contact_force_mean_n < 10.0  # a gentle press
    assert m.contact_force_max_n < r.config.force_limit_n
    assert m.tracking_error_max_mm < 2.0
    assert r.min_clearance_m >= r.config.clearance_m
    # planned on the default 8 frames of the still mannequin, averaged
    assert r.plan_depth is not None and r.plan_depth.frames_used == 8 and not r.plan_depth.moved


def test_force_ceiling_stops_and_retreats() -> None:
    r = run_session(SessionConfig(speed_mps=SPEEDS_MPS["medium"], strokes=1, force_limit_n=1.0))
    assert r.stopped and "ceiling" in r.stop_reason
    after = r.log.t_s > r.log.t_s[np.argmax(r.log.force_n > 1.0)] + 1.0
    assert after.any() and r.log.force_n[after].max() == 0.0  # lifted off
    np.testing.assert_allclose(r.log.q_rad[-1], r.config.home_q_rad, atol=5e-3)


def test_clearance_violation_is_refused_before_moving() -> None:
    with pytest.raises(SafetyError, match="clearance"):
        run_session(SessionConfig(strokes=1, clearance_m=0.3))


@pytest.mark.slow
@pytest.mark.parametrize("speed", ["slow", "medium"])
def test_full_session_meets_the_targets(speed: str) -> None:
    got = {}
    for method in ("cubic", "linear"):
        got[method] = evaluate_session(
            run_session(
                SessionConfig(method=method, speed_mps=SPEEDS_MPS[speed], strokes=5, seed=0)
            )
        )
    c, lin = got["cubic"], got["linear"]
    assert c.theta_error_mean_deg <= 2.0 and c.theta_error_max_deg <= 4.0
    assert lin.theta_error_mean_deg > 2 * c.theta_error_mean_deg
    assert lin.theta_error_max_deg > c.theta_error_max_deg
    assert c.strokes == 5


@pytest.mark.slow
def test_same_seed_same_numbers() -> None:
    cfg = SessionConfig(speed_mps=SPEEDS_MPS["medium"], strokes=2, seed=3)
    a = evaluate_session(run_session(cfg)).to_json()
    b = evaluate_session(run_session(cfg)).to_json()
    assert a == b
