"""The force loop alone (no simulation): settling, bounds, zeroing rules and every stop."""

from __future__ import annotations

import math

import numpy as np
import pytest

from backstroke.errors import InputError
from backstroke.force_loop import (
    UR3E_FT,
    ButterworthLowPass,
    ForceFault,
    ForceLoop,
    ForceLoopConfig,
)

DT = 0.002
DOWN = np.array([0.0, 0.0, -1.0])  # gravity along −z of the sensor


def _zeroed(cfg: ForceLoopConfig | None = None, bias: float = 1.7) -> ForceLoop:
    loop = ForceLoop(cfg or ForceLoopConfig(), DT)
    rng = np.random.default_rng(0)
    w = np.full((250, 6), bias) + rng.normal(0, 1, (250, 6)) * [1, 1, 1, 0.02, 0.02, 0.02]
    w[:, :3] += loop.payload_wrench(DOWN)[:3]
    w[:, 3:] += loop.payload_wrench(DOWN)[3:]
    loop.zero(w, DOWN)
    return loop


def _reading(
    loop: ForceLoop, press_n: float, bias: float, rng: np.random.Generator, sigma: float = 1.0
) -> np.ndarray:
    w = np.full(6, bias) + loop.payload_wrench(DOWN)
    w[2] += press_n
    return w + rng.normal(0, 1, 6) * np.array([1, 1, 1, 0.02, 0.02, 0.02]) * sigma


def test_datasheet_figures() -> None:
    assert (UR3E_FT.force_range_n, UR3E_FT.force_precision_n, UR3E_FT.force_accuracy_n) == (
        30.0,
        1.0,
        3.5,
    )
    assert UR3E_FT.torque_range_nm == 10.0


def test_settles_on_a_spring_contact_and_respects_the_bounds() -> None:
    """A 430 N/m contact whose surface is 3 mm off the plan: δ settles the force at 2 N."""
    loop = _zeroed()
    rng = np.random.default_rng(1)
    k, gap_m = 430.0, -0.003  # the planned press leaves 3 mm less than needed
    forces, offsets = [], []
    loop.begin_phase()
    for i in range(2000):
        press = max(0.0, k * (0.005 + gap_m + loop.offset_m))
        step = loop.update(
            _reading(loop, press, 1.7, rng), DOWN, control="stroke", stroke_time_s=i * DT
        )
        forces.append(press)
        offsets.append(step.offset_m)
    f = np.array(forces[500:])
    # the zero from 250 noisy samples is good to σ ≈ 0.06 N
    assert abs(f.mean() - 2.0) < 0.15 and f.std() < 0.2
    d = np.diff(offsets) / DT
    assert np.abs(d).max() <= loop.config.rate_limit_mps + 1e-12
    assert max(np.abs(offsets)) <= loop.config.offset_limit_m


def test_offset_bounded_when_the_force_never_comes() -> None:
    loop = _zeroed(ForceLoopConfig(contact_timeout_s=10.0))
    rng = np.random.default_rng(2)
    loop.begin_phase()
    for i in range(1000):
        loop.update(
            _reading(loop, 0.0, 1.7, rng, 0.1), DOWN, control="stroke", stroke_time_s=i * DT
        )
    assert loop.offset_m == pytest.approx(loop.config.offset_limit_m)


def test_descend_does_not_wind_up_before_contact() -> None:
    loop = _zeroed()
    rng = np.random.default_rng(3)
    for _ in range(500):
        loop.update(_reading(loop, 0.0, 1.7, rng, 0.1), DOWN, control="descend")
    assert loop.offset_m == 0.0


def test_release_returns_to_zero_at_the_rate_limit() -> None:
    loop = _zeroed()
    loop.offset_m = 0.006
    rng = np.random.default_rng(4)
    n = 0
    while loop.offset_m > 0:
        loop.update(_reading(loop, 0.0, 1.7, rng), DOWN, control="release")
        n += 1
    assert n == pytest.approx(0.006 / loop.config.rate_limit_mps / DT, abs=1)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"setpoint_n": 6.0}, "set-point ceiling"),
        ({"setpoint_n": 4.0, "setpoint_ceiling_n": 3.0}, "set-point ceiling"),
        ({"setpoint_ceiling_n": 12.0}, "force ceiling"),
        ({"contact_floor_n": 2.5}, "contact floor"),
        ({"offset_limit_m": 0.05}, "20 mm"),
        ({"rate_limit_mps": 0.2}, "50 mm/s"),
        ({"damping_n_s_per_m": float("nan")}, "finite"),
        ({"setpoint_n": -1.0}, "finite and > 0"),
    ],
)
def test_bad_settings_are_refused(kwargs: dict[str, float], match: str) -> None:
    with pytest.raises(InputError, match=match):
        ForceLoopConfig(**kwargs)  # type: ignore[arg-type]


def test_no_loop_before_zeroing() -> None:
    loop = ForceLoop(ForceLoopConfig(), DT)
    with pytest.raises(ForceFault, match="not zeroed"):
        loop.update(np.zeros(6), DOWN, control="descend")


def test_zeroing_refused_in_contact_or_on_a_moved_zero() -> None:
    loop = ForceLoop(ForceLoopConfig(), DT)
    rng = np.random.default_rng(5)
    pressed = np.full((60, 6), 0.5) + rng.normal(0, 1, (60, 6)) * 0.01
    pressed[:, 2] += 8.0  # a hand on the pad: beyond the sensor's accuracy band
    with pytest.raises(ForceFault, match="accuracy"):
        loop.zero(pressed, DOWN)
    pushing = np.zeros((60, 6))
    pushing[:, 2] = np.linspace(0, 12, 60)  # not still: a hand pressing on
    with pytest.raises(ForceFault, match="not still"):
        loop.zero(pushing, DOWN)
    loop = _zeroed(bias=1.0)
    moved = np.full((60, 6), 1.0) + loop.payload_wrench(DOWN)
    moved[:, 2] += 2.0
    with pytest.raises(ForceFault, match="zero moved"):
        loop.zero(moved, DOWN)


@pytest.mark.parametrize("fault", ["frozen", "saturated", "nan", "ceiling"])
def test_sensor_faults_stop_without_pushing_further(fault: str) -> None:
    loop = _zeroed()
    rng = np.random.default_rng(6)
    loop.begin_phase()
    for i in range(200):
        loop.update(_reading(loop, 2.0, 1.7, rng), DOWN, control="stroke", stroke_time_s=i * DT)
    before = loop.offset_m
    bad = _reading(loop, 2.0, 1.7, rng)
    with pytest.raises(ForceFault) as err:
        for _ in range(100):
            if fault == "saturated":
                bad = bad.copy()
                bad[2] = 30.0
            elif fault == "nan":
                bad = np.full(6, np.nan)
            elif fault == "ceiling":
                bad = _reading(loop, 14.0, 1.7, rng)
            loop.update(bad, DOWN, control="stroke", stroke_time_s=1.0)
    assert {"frozen": "frozen", "saturated": "saturated", "nan": "invalid", "ceiling": "ceiling"}[
        fault
    ] in str(err.value)
    assert loop.offset_m <= before + loop.config.rate_limit_mps * DT * 30


def test_lost_contact_after_100_ms_and_no_contact_timeout() -> None:
    loop = _zeroed()
    rng = np.random.default_rng(7)
    loop.begin_phase()
    for i in range(100):
        loop.update(_reading(loop, 2.0, 1.7, rng), DOWN, control="stroke", stroke_time_s=i * DT)
    n = 0
    with pytest.raises(ForceFault, match="contact lost"):
        for _ in range(200):
            loop.update(_reading(loop, 0.0, 1.7, rng), DOWN, control="stroke", stroke_time_s=1.0)
            n += 1
    assert 0.1 <= n * DT <= 0.3  # 100 ms in a row under the floor (filtered noise can reset it)
    loop = _zeroed()
    loop.begin_phase()
    with pytest.raises(ForceFault, match="no contact"):
        for i in range(1000):
            loop.update(
                _reading(loop, 0.0, 1.7, rng, 0.5), DOWN, control="stroke", stroke_time_s=i * DT
            )


def test_butterworth_passes_dc_and_cuts_noise() -> None:
    f = ButterworthLowPass(15.0, DT, 1)
    rng = np.random.default_rng(8)
    y = np.array([f(np.array([2.0 + rng.normal()]))[0] for _ in range(5000)])
    assert abs(y[500:].mean() - 2.0) < 0.05
    assert 0.1 < y[500:].std() < 0.35  # σ 1 → ≈ sqrt(π·15/500·…) ≈ 0.25


@pytest.mark.parametrize(
    ("gravity", "match"),
    [
        (np.full(3, np.nan), "not a unit vector"),  # made the offset NaN, past the ceiling
        (np.zeros(3), "not a unit vector"),
        (np.array([0.0, 0.0, -9.81]), "not a unit vector"),  # m/s², not a direction
    ],
)
def test_a_gravity_direction_that_is_not_a_unit_vector_stops_the_loop(
    gravity: np.ndarray, match: str
) -> None:
    loop = _zeroed()
    rng = np.random.default_rng(7)
    loop.begin_phase()
    for i in range(50):
        loop.update(_reading(loop, 2.0, 1.7, rng), DOWN, control="stroke", stroke_time_s=i * DT)
    before = loop.offset_m
    with pytest.raises(ForceFault, match=match):
        loop.update(_reading(loop, 2.0, 1.7, rng), gravity, control="stroke", stroke_time_s=0.1)
    assert loop.offset_m == before and math.isfinite(loop.offset_m)


def test_force_loop_arguments_are_typed_one_line_errors() -> None:
    loop = _zeroed()
    rng = np.random.default_rng(8)
    loop.begin_phase()
    ok = _reading(loop, 2.0, 1.7, rng)
    with pytest.raises(InputError, match="F/T reading must be 6 numbers"):
        loop.update(["a"] * 6, DOWN, control="stroke")  # type: ignore[arg-type]
    with pytest.raises(InputError, match="complex"):
        loop.update(ok + 1j, DOWN, control="stroke")
    with pytest.raises(InputError, match="booleans"):
        loop.update(np.ones(6, dtype=bool), DOWN, control="stroke")
    with pytest.raises(InputError, match="gravity_sensor must have shape"):
        loop.update(ok, np.zeros(2), control="stroke")
    with pytest.raises(InputError, match="stroke_time_s must be finite"):  # NaN: no timeout
        loop.update(ok, DOWN, control="stroke", stroke_time_s=math.nan)
    with pytest.raises(InputError, match="dt_s must be a number"):
        ForceLoop(ForceLoopConfig(), "0.002")  # type: ignore[arg-type]
    with pytest.raises(ForceFault, match="invalid reading"):
        loop.update(np.zeros(5), DOWN, control="stroke")
