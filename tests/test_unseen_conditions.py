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


# --- the replanner on placements nobody had run ----------------------------------------------


def _breathing_reference(scene_cfg: SceneConfig):  # type: ignore[no-untyped-def]
    """The replanning session's start, without the physics: a breathing back, the 8 plan
    frames as the session captures them, its replanner with the reference taken, a camera."""
    import mujoco

    from backstroke.sim.depth_camera import DepthCamera
    from backstroke.sim.plan_frames import capture_plan_frames
    from backstroke.sim.replan_session import BreathingConfig, session_replanner
    from backstroke.sim.session import HOME_Q_RAD, SessionConfig

    cfg = replace(scene_cfg, back=BackSurface(displacement=Breathing()))
    scene = build_scene(cfg)
    scene.update_back(0.0)
    data = mujoco.MjData(scene.model)
    scene.set_joints(data, np.asarray(HOME_Q_RAD))
    cam = DepthCamera.of_scene(scene)
    _, seen = capture_plan_frames(scene, cam, data, 8, 0, fps=30.0, max_motion_m=0.002)
    session = SessionConfig(method="surface", speed_mps=0.085, scene=cfg)
    rp = session_replanner(scene, BreathingConfig(session=session))
    plan = rp.reference(seen.depth, 0.0)
    return scene, data, cam, rp, plan, seen.depth


def test_a_stroke_whose_last_step_is_a_sliver_is_still_followed() -> None:
    """Camera 15 cm to the side: the surface plan of the session's frames ended 0.015 mm after
    its last whole step. Before, the re-timing across that sliver of a knot put wrist 3 at
    1.2× its acceleration limit and every frame of the stroke was refused (``joint_limits``,
    then the stale stop after 0.53 s: the stroke never ran). Now the core shares a remainder
    under half a step with the step before it (two steps of (step + rest) / 2), and the
    stroke is followed frame by frame."""
    from backstroke import plan_stroke

    scene, data, cam, rp, plan, depth = _breathing_reference(SceneConfig(camera_side_m=0.15))
    try:
        raw = plan_stroke(  # the replanner's rule: the global penalty, no detail patches
            depth,
            rp.intrinsics,
            rp.start_px,
            rp.end_px,
            T_robot_camera=rp.T_robot_camera,
            local_penalty=False,
            detail_threshold=0.0,
        )
        w = np.asarray(raw.waypoints_camera)
        steps = np.linalg.norm(np.diff(w, axis=0), axis=1)
        assert steps.min() >= 0.5 * raw.step_m - 1e-5  # no sliver anywhere
        assert steps[-1] < 0.99 * raw.step_m  # the case: a remainder, shared
        assert abs(steps[-1] - steps[-2]) < 1e-5
        wp = np.asarray(plan.waypoints_camera)
        np.testing.assert_array_equal(wp, w)  # nothing left for the replanner to merge
        q0 = rp.robot.ik_path(np.asarray(plan.poses), np.array([0.2, -1.5, 1.5, -1.5, -1.6, 0]))
        tr = rp.begin(0.0, q0[0])
        kinds = []
        for k, t in enumerate(np.arange(0.1, 2.5, 0.4)):
            frame = cam.capture(data, seed=10 + k).depth
            kinds.append(rp.update(frame, t, tr.q_rad[tr.index(t)], t).kind)
        assert kinds == ["replanned"] * len(kinds)
    finally:
        cam.close()


def test_guide_lines_lie_beside_the_stroke_whatever_the_camera_roll() -> None:
    """A camera turned 90° about its optical axis sees the stroke along the image rows. Before,
    the guide lines were shifted ±70 px in u — along the stroke line, where the arm hides them
    (and beyond its ends); the replanned breathing gap was 2× the upright camera's (0.38 vs
    0.18 mm RMS). Now they are shifted across the stroke."""
    from backstroke.replan.replanner import _across_axis

    assert _across_axis((424.7, 158.0), (423.5, 323.5)) == (1.0, 0.0)  # upright: unchanged
    assert _across_axis((342.0, 238.3), (507.5, 239.5)) == (0.0, 1.0)
    _, _, cam, rp, _, _ = _breathing_reference(SceneConfig(camera_roll_rad=math.pi / 2))
    cam.close()
    stroke_v = 0.5 * (rp.start_px[1] + rp.end_px[1])
    rows = [float(np.mean(ln.pixels[0])) for ln in rp._lines]  # noqa: SLF001
    assert len(rows) == 3
    assert sorted(abs(r - stroke_v) for r in rows[1:]) == pytest.approx([70.0, 70.0], abs=2.0)


def test_demo_says_why_a_far_off_calibration_left_nothing_to_measure(
    tmp_path: object, capsys: pytest.CaptureFixture[str]
) -> None:
    """A 10 cm camera → robot error (a valid rigid transform, badly wrong): the pad never meets
    the back, the force loop stops 0.6 s into the stroke and the arm retreats. Before, the
    demo's last line (exit 2) said only "the strokes never touched the back; no force to
    measure"; now it carries the stop and its reason."""
    from backstroke.cli import main

    argv = ["demo", "--method", "surface", "--strokes", "1", "--speed", "medium"]
    argv += ["--calibration-error-mm", "100", "--out", str(tmp_path)]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()[-1]
    assert err.startswith("backstroke demo: error: surface: ")
    assert "no contact" in err and "retreated" in err and "nothing to measure" in err


def test_a_camera_that_cannot_see_the_stroke_is_refused_naming_what_is_in_the_way() -> None:
    """A stroke 100 mm beside the spine of ``male_middle_average_seated`` faces the robot: the
    D435, 0.52 m along the back's normal at the stroke's middle, lands inside the robot's base.
    Before, the session planned on the base's inside and refused with "the stroke's start
    lies 0.158 m beyond the last valid depth sample … move the start pixel onto the back".
    Now it names the robot part in the way, before any frame is taken; the demo's layouts
    still pass (and every shipped sample's, midline and 40 mm beside it, with its home)."""
    import mujoco

    from backstroke.bodies import load_body
    from backstroke.sim.body_scene import body_scene_config
    from backstroke.sim.plan_frames import check_view
    from backstroke.sim.session import HOME_Q_RAD

    def view(cfg: SceneConfig) -> None:
        scene = build_scene(cfg)
        data = mujoco.MjData(scene.model)
        scene.set_joints(data, np.asarray(HOME_Q_RAD))
        check_view(scene, data)

    for cfg in (SceneConfig(), SceneConfig(camera_side_m=0.15, camera_roll_rad=math.pi / 2)):
        view(cfg)
    body = load_body("sample:male_middle_average_seated", subdivisions=0)  # the raw mesh: fast
    with pytest.raises(InputError, match="camera cannot see the stroke: (base|shoulder)_link"):
        view(body_scene_config(body, offset_m=0.10)[0])


# --- whole sessions (slow) --------------------------------------------------------------------


def _one_stroke(**scene: object):  # type: ignore[no-untyped-def]
    from backstroke.force_loop import ForceLoopConfig
    from backstroke.sim.force_control import ForceControlConfig
    from backstroke.sim.session import SessionConfig

    return SessionConfig(
        method="surface",
        speed_mps=0.085,
        strokes=1,
        scene=SceneConfig(**scene),  # type: ignore[arg-type]
        force_control=ForceControlConfig(loop=ForceLoopConfig()),
    )


@pytest.mark.slow
def test_replanned_stroke_from_a_camera_off_to_the_side_is_followed() -> None:
    """Before: stopped after 0.53 s of refused frames (``joint_limits`` → ``stale``), no stroke
    done. Measured after: gap 0.22 / 0.44 mm, θ 0.31 / 0.80°, force ≤ 3 N."""
    from backstroke.sim.breathing_report import breathing_section
    from backstroke.sim.replan_session import BreathingConfig, run_breathing_session

    b = run_breathing_session(BreathingConfig(session=_one_stroke(camera_side_m=0.15)))
    assert not b.result.stopped, b.result.stop_reason
    assert b.result.strokes_done == 1
    d = breathing_section(b)
    assert d["gap_rms_mm"] < 0.5 and d["theta_error_max_deg"] < 2.0
    assert d["contact_force_max_n"] < 5.0 and d["contact_lost_s"] == 0.0


@pytest.mark.slow
def test_a_person_leaning_away_25_mm_mid_stroke_stops_the_stroke_safely() -> None:
    """Before: the height field ran out of room and the session died mid-stroke with an
    InputError ("raise hfield_headroom_m"). Now the replanner refuses the jump (15 mm off the
    reference), the stroke stops and the arm retreats; the force stays under the ceiling."""
    from backstroke.sim.motion_report import motion_outcome
    from backstroke.sim.replan_session import BreathingConfig, run_breathing_session

    shift = PersonMotion("shift", -0.025, start_s=6.5)
    b = run_breathing_session(BreathingConfig(session=_one_stroke(), motion=shift))
    assert b.result.stopped
    assert "replanning stopped the stroke" in b.result.stop_reason
    out = motion_outcome(b)
    assert out["motion_outcome"] == "stopped_and_retreated"
    assert float(np.max(b.result.log.force_n)) < 10.0


def test_an_across_stroke_session_is_refused_saying_why() -> None:
    """Before: ``body_scene_config(direction="across")`` laid the session's markers down the
    torso from the across stroke's points, which collapsed onto one pixel: "start and end
    pixels are 0.01 px apart"."""
    from backstroke.bodies import load_body
    from backstroke.sim.body_scene import body_scene_config

    body = load_body("sample:male_middle_average_seated", subdivisions=0)
    with pytest.raises(InputError, match="'across' stroke cannot be simulated"):
        body_scene_config(body, direction="across", length_m=0.24)


def test_a_quick_small_sway_is_followed_through_the_stroke() -> None:
    """Before: a ±3 mm sway at 0.5 Hz (30 mm/s² of the skin, twice the default sway's) stopped
    the replanned stroke within 0.1 s of its start: the change the descent's last, unfollowed
    stretch had left needed more joint acceleration than the motion's 150 ms blend allows
    (1.14×), every frame was refused (``joint_limits``) and the plan went stale. Now such a
    frame's change is taken in part, as far as the limits allow (``partial``), and the next
    frames take in the rest."""
    from backstroke.sim.breathing_report import breathing_section
    from backstroke.sim.replan_session import BreathingConfig, run_breathing_session

    sway = PersonMotion("sway", 0.003, 0.5)
    b = run_breathing_session(BreathingConfig(session=_one_stroke(), motion=sway))
    assert not b.result.stopped, b.result.stop_reason
    assert b.result.strokes_done == 1
    kinds = [f.kind for f in b.frames]
    assert "stale" not in kinds
    d = breathing_section(b)
    assert d["gap_rms_mm"] < 1.0 and d["theta_error_max_deg"] < 2.0
    assert d["contact_force_max_n"] < 5.0 and d["contact_lost_s"] == 0.0
