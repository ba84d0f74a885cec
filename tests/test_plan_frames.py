"""The simulated sessions plan on N frames of the person: averaged when still, else the latest."""

from __future__ import annotations

from dataclasses import replace

import mujoco
import numpy as np
import pytest

import backstroke.sim  # noqa: F401  (headless GL before mujoco)
from backstroke.errors import InputError
from backstroke.sim.breathing import Breathing
from backstroke.sim.depth_camera import D435_NOISE, DepthCamera
from backstroke.sim.motion import PersonMotion
from backstroke.sim.plan_frames import capture_plan_frames
from backstroke.sim.scene import SceneConfig, build_scene
from backstroke.sim.session import HOME_Q_RAD, SessionConfig
from backstroke.temporal import temporal_filter


def _scene(displacement: object = None):  # type: ignore[no-untyped-def]
    cfg = SceneConfig()
    scene = build_scene(replace(cfg, back=replace(cfg.back, displacement=displacement)))
    data = mujoco.MjData(scene.model)
    scene.update_back(0.0)
    scene.set_joints(data, np.asarray(HOME_Q_RAD))
    return scene, data


def test_one_frame_is_the_single_capture_and_eight_still_frames_are_their_mean() -> None:
    scene, data = _scene()
    with DepthCamera.of_scene(scene, noise=D435_NOISE) as camera:
        single = camera.capture(data, seed=3)
        latest, one = capture_plan_frames(scene, camera, data, 1, 3)
        assert np.array_equal(one.depth, single.depth) and one.frames_used == 1
        latest8, eight = capture_plan_frames(scene, camera, data, 8, 3)
        assert np.array_equal(latest8.depth, single.depth)  # the latest frame: the seed's
        assert eight.frames_used == 8 and not eight.moved
        # the mean of the eight frames the camera would give at the seeds used
        from backstroke.still import earlier_frame_seed

        shots = [camera.capture(data, seed=earlier_frame_seed(3, k)).depth for k in range(7, 0, -1)]
        expected = temporal_filter([*shots, single.depth], single.intrinsics)
        assert np.array_equal(eight.depth, expected)
        # nearer the exact depth than one frame, on the back
        z = single.true_depth_m
        on = (z > 0) & (single.depth > 0) & (eight.depth > 0) & (z < 1.0)
        e1 = np.std(single.depth[on] * 1e-3 - z[on])
        e8 = np.std(eight.depth[on] - z[on])
        assert e8 < 0.5 * e1, (e1, e8)


def test_breathing_is_averaged_and_a_sway_falls_back_to_the_latest_frame() -> None:
    for displacement, moved in ((Breathing(), False), (PersonMotion(kind="sway"), True)):
        scene, data = _scene(displacement)
        with DepthCamera.of_scene(scene, noise=D435_NOISE) as camera:
            latest, seen = capture_plan_frames(scene, camera, data, 8, 0)
        assert seen.moved is moved, (displacement, seen.note)
        if moved:
            assert seen.frames_used == 1 and np.array_equal(seen.depth, latest.depth)
            assert seen.motion_m > 3e-3 and "latest frame" in seen.note
        else:
            assert seen.frames_used == 8 and seen.motion_m < 2e-3


def test_session_config_refuses_bad_plan_frames() -> None:
    for kw in (
        {"plan_frames": 0},
        {"plan_frames": 1.5},
        {"plan_fps": 0.0},
        {"plan_max_motion_m": -1},
    ):
        with pytest.raises(InputError, match="plan_"):
            SessionConfig(**kw)  # type: ignore[arg-type]
