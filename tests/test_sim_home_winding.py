"""The approach from home when the stroke's tool is turned half a turn from the home's (an
upward stroke from the mannequin's fixed home): the same home pose, a wrist wound the other
way, instead of a refusal."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import backstroke.sim  # noqa: F401  (headless GL before mujoco)
from backstroke.errors import SafetyError
from backstroke.sim.kinematics import ArmKinematics
from backstroke.sim.scene import SceneConfig, build_scene
from backstroke.sim.segments import SegmentPlanner, approach_from_home, interpolate_poses
from backstroke.sim.session import HOME_Q_RAD, SessionConfig


@pytest.fixture(scope="module")
def planner() -> SegmentPlanner:
    scene = build_scene(SceneConfig())
    return SegmentPlanner(scene, ArmKinematics(scene), SessionConfig())


def _hover(planner: SegmentPlanner, turn_rad: float) -> np.ndarray:
    """A hover pose 12 cm in front of home along the tool axis, the tool turned about it."""
    home = np.asarray(HOME_Q_RAD)
    T = planner.kin.fk(home) @ planner.scene.config.T_flange_tcp
    out = T.copy()
    out[:3, 3] += 0.12 * T[:3, 2]
    out[:3, :3] = T[:3, :3] @ Rotation.from_rotvec([0.0, 0.0, turn_rad]).as_matrix()
    return out


def test_a_tool_turned_half_a_turn_winds_the_wrist_the_other_way(
    planner: SegmentPlanner,
) -> None:
    home = np.asarray(HOME_Q_RAD)
    hover = _hover(planner, 3.1)
    T_home = planner.kin.fk(home) @ planner.scene.config.T_flange_tcp
    with pytest.raises(SafetyError, match="branch change"):
        planner.segment(interpolate_poses(T_home, hover), home, 0.1, 0.2, "approach")
    approach, q0 = approach_from_home(planner, home, hover, 0.1)
    # the same pose, wrist 3 a whole turn the other way, within its limits
    np.testing.assert_allclose(planner.kin.fk(q0), planner.kin.fk(home), atol=1e-9)
    assert q0[5] == pytest.approx(home[5] - 2 * np.pi)
    np.testing.assert_array_equal(q0[:5], home[:5])
    np.testing.assert_allclose(approach.q_rad[0], q0, atol=1e-9)
    T_end = planner.kin.fk(approach.q_rad[-1]) @ planner.scene.config.T_flange_tcp
    np.testing.assert_allclose(T_end, hover, atol=1e-6)
    assert float(np.abs(np.diff(approach.q_rad, axis=0)).max()) < 0.05


def test_an_approach_the_home_can_take_keeps_the_home(planner: SegmentPlanner) -> None:
    home = np.asarray(HOME_Q_RAD)
    approach, q0 = approach_from_home(planner, home, _hover(planner, 0.3), 0.1)
    assert q0 is home
    np.testing.assert_allclose(approach.q_rad[0], home)
