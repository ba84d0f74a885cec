"""The running system under conditions nobody had run: other camera placements, motions,
noise and transforms (the "Outsiders' inputs" audit of the simulation and the loop).

Each test failed before its fix (or pins a behaviour the audit measured); the sessions are one
stroke at the medium speed to keep the default suite short, the longer ones ``slow``.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

import backstroke.sim  # noqa: F401  (headless GL before mujoco)
from backstroke.errors import InputError
from backstroke.sim.back import BackSurface
from backstroke.sim.breathing import Breathing
from backstroke.sim.motion import CombinedDisplacement, PersonMotion
from backstroke.sim.replan_session import headroom_m
from backstroke.sim.scene import SceneConfig, build_scene

# --- the height field's room for the motion it is given ------------------------------------


@pytest.mark.parametrize(
    ("motion", "t_s"),
    [
        (PersonMotion("shift", -0.025, start_s=1.0), 2.0),  # the person leans away 25 mm
        (PersonMotion("sway", 0.02, 0.3), 1.0 / (4 * 0.3)),  # ±20 mm sway, at its crest
        (PersonMotion("sway", 0.02, 0.3), 3.0 / (4 * 0.3)),  # and its trough
    ],
)
def test_the_scene_has_room_for_the_motion_it_simulates(motion: PersonMotion, t_s: float) -> None:
    """Before: a 25 mm shift away (or a ±20 mm sway) outran the height field's headroom and the
    session died mid-stroke with "raise hfield_headroom_m" (the CLI gave the mannequin room for
    the outward part only)."""
    moving = CombinedDisplacement((Breathing(amplitude_m=0.008, rate_bpm=25), motion))
    base = SceneConfig(hfield_headroom_m=0.015)  # what `demo --motion shift` gave the mannequin
    with pytest.raises(InputError, match="headroom"):
        build_scene(replace(base, back=BackSurface(displacement=moving))).elevation(t_s)
    room = headroom_m(base, moving)
    assert room >= max(moving.max_outward_m, moving.max_inward_m)
    scene = build_scene(
        replace(base, back=BackSurface(displacement=moving), hfield_headroom_m=room)
    )
    e = scene.elevation(t_s)
    assert 0.0 < e.min() and e.max() < 1.0


def test_headroom_keeps_the_default_scene_unchanged() -> None:
    """The default breathing (4 mm) fits the scene's 10 mm: no figure of a default run moves."""
    cfg = SceneConfig()
    assert headroom_m(cfg, Breathing()) == cfg.hfield_headroom_m
    assert PersonMotion("shift", 0.02).max_inward_m == 0.0
    assert PersonMotion("shift", -0.02).max_inward_m == pytest.approx(0.02)
    assert Breathing(amplitude_m=0.008).max_inward_m == pytest.approx(0.004)


# --- camera placements ----------------------------------------------------------------------


@pytest.mark.parametrize("roll", [0.0, math.pi / 6, math.pi / 2, -math.pi / 2, math.pi])
@pytest.mark.parametrize("side", [0.0, 0.15])
def test_camera_placements_look_at_the_marker_line(roll: float, side: float) -> None:
    """A camera rotated about its optical axis or set off to the side is still a rigid pose
    looking at the middle of the marker line from the same distance."""
    cfg = SceneConfig(camera_roll_rad=roll, camera_side_m=side, camera_drop_m=0.1)
    T = cfg.T_world_camera()
    R = T[:3, :3]
    np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-12)
    assert np.linalg.det(R) == pytest.approx(1.0)
    back = cfg.back
    v_mid = float(cfg.marker_v_m.mean())
    p = back.point_m(np.array(cfg.marker_u_m), np.array(v_mid))
    ray = p - T[:3, 3]
    np.testing.assert_allclose(ray / np.linalg.norm(ray), R[:, 2], atol=1e-12)
    up = SceneConfig(camera_side_m=side, camera_drop_m=0.1).T_world_camera()[:3, :3]
    np.testing.assert_allclose(R[:, 0], up[:, 0] * math.cos(roll) + up[:, 1] * math.sin(roll))


@pytest.mark.parametrize("name", ["camera_roll_rad", "camera_side_m", "camera_drop_m"])
def test_camera_placement_fields_are_validated(name: str) -> None:
    for bad in (math.nan, math.inf, 1e6):
        with pytest.raises(InputError, match=name):
            SceneConfig(**{name: bad})


# --- a calibration error in a breathing session -----------------------------------------------


def test_breathing_session_plans_with_the_calibration_error_it_is_given() -> None:
    """Before: ``run_breathing_session`` (and ``demo --breathing --calibration-error-mm``)
    silently used the true camera → robot transform: the calibration error asked for was never
    applied. Now its replanner gets the perturbed transform, as ``run_session``'s planner."""
    from backstroke.sim.replan_session import BreathingConfig, session_replanner
    from backstroke.sim.segments import perturb
    from backstroke.sim.session import SessionConfig

    err_m, err_rad = 0.005, math.radians(2.0)
    session = SessionConfig(
        method="surface", strokes=1, calibration_error_m=err_m, calibration_error_rad=err_rad
    )
    scene = build_scene(session.scene)
    truth = scene.T_base_camera
    used = session_replanner(scene, BreathingConfig(session=session)).T_robot_camera
    np.testing.assert_allclose(used, perturb(truth, err_m, err_rad, session.seed), atol=1e-12)
    assert np.linalg.norm(used[:3, 3] - truth[:3, 3]) > err_m / 2  # rotation moves it too
    exact = session_replanner(
        scene,
        BreathingConfig(
            session=replace(session, calibration_error_m=0.0, calibration_error_rad=0.0)
        ),
    )
    np.testing.assert_array_equal(exact.T_robot_camera, truth)
