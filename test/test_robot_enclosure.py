"""A geometry wholly inside a link's closed collision mesh: refused as in collision, never a scene."""

import numpy as np
import pytest

from peakforce_ros.bench.random_maneuvers import load_robot, make_scenes
from peakforce_ros.errors import GoalInCollisionError, StartInCollisionError
from peakforce_ros.robot import CollisionChecker, plan_maneuver
from peakforce_ros.robot.enclosure import enclosed_pairs, winding_number, _mesh_triangles

# scene 17 of `make_scenes(ur5, 100, (0, 0), 1)` before enclosures were checked: the goal folds the
# flange's ee_link box into the hollow forearm mesh (no triangle touched, so coal reports it clear);
# RRTConnect then searched 5 s in vain, and the refusal blamed the straight line's self-collision
UR5_CLEAR = [2.731903, -2.811496, -2.299418, -5.704905, -4.085636, -3.872608]
UR5_FOLDED = [2.819684, -2.927626, -1.201098, -4.614739, -3.373717, -3.461014]


@pytest.fixture(scope="module")
def ur5():
    return load_robot("ur5")


def test_winding_number_tells_inside_from_outside_of_the_forearm_mesh(ur5):
    forearm = next(g for g in ur5.collision_model.geometryObjects if g.name == "forearm_link_0")
    triangles = _mesh_triangles(forearm)
    assert winding_number(triangles, np.array([0.0, 0.0, 0.2])) == pytest.approx(1.0, abs=1e-6)  # on its axis
    assert winding_number(triangles, np.array([0.2, 0.0, 0.2])) == pytest.approx(0.0, abs=1e-6)  # beside it


def test_the_folded_wrist_is_clear_for_the_surface_check_but_enclosed(ur5):
    checker = CollisionChecker(ur5, [], 0.01)
    assert not checker.in_collision(np.array(UR5_FOLDED))  # what the surface check alone says
    assert enclosed_pairs(checker, UR5_FOLDED) == [("ee_link_0", "forearm_link_0")]
    assert enclosed_pairs(checker, UR5_CLEAR) == []


def test_a_start_or_goal_with_the_wrist_inside_the_forearm_is_refused_as_in_collision(ur5):
    with pytest.raises(GoalInCollisionError, match=r"goal configuration .* 'ee_link_0' is inside 'forearm_link_0'"):
        plan_maneuver(ur5, UR5_CLEAR, UR5_FOLDED, 3.0)
    with pytest.raises(StartInCollisionError, match=r"start configuration .* 'ee_link_0' is inside 'forearm_link_0'"):
        plan_maneuver(ur5, UR5_FOLDED, UR5_CLEAR, 3.0)


def test_random_scenes_never_start_or_end_enclosed(ur5):
    checker = CollisionChecker(ur5, [], 0.0)
    scenes = make_scenes(ur5, 24, (0, 0), 1)  # the old scenes 17 and 23 were enclosed
    assert all(enclosed_pairs(checker, s.q_start) == enclosed_pairs(checker, s.q_goal) == [] for s in scenes)
