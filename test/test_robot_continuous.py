"""Continuous joints: planned in angles as revolute joints without limits, against Pinocchio's cos/sin model."""

import math

import numpy as np
import pinocchio as pin
import pytest

from peakforce_ros.errors import InvalidRequestError, InvalidStartError
from peakforce_ros.robot import CollisionChecker, RobotModel, base_wrench, plan_maneuver
from peakforce_ros.robot.model import angle_configuration, revolute_from_continuous
from peakforce_ros.robot.obstacles import validate_boxes
from peakforce_ros.robot.sampling import sample_collision_free_path

from test_robot_maneuver import assert_rest_to_rest, executed

# A spatial three-joint arm: a continuous waist about z (no <limit>), then a shoulder and an elbow about y.
ARM = """<?xml version="1.0"?>
<robot name="waist_arm">
  <link name="base_link"/>
  <link name="turret">
    <inertial><origin xyz="0 0 0.05"/><mass value="2.0"/><inertia ixx="0.01" iyy="0.01" izz="0.02" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>
  <link name="upper">
    <inertial><origin xyz="0.2 0 0"/><mass value="1.5"/><inertia ixx="0.002" iyy="0.02" izz="0.02" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>
  <link name="fore">
    <inertial><origin xyz="0.15 0 0"/><mass value="1.0"/><inertia ixx="0.001" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>
  <joint name="waist" type="continuous">
    <parent link="base_link"/><child link="turret"/><origin xyz="0 0 0.1"/><axis xyz="0 0 1"/>
  </joint>
  <joint name="shoulder" type="revolute">
    <parent link="turret"/><child link="upper"/><origin xyz="0 0 0.1"/><axis xyz="0 1 0"/>
    <limit lower="-2.0" upper="2.0" effort="50" velocity="3.0"/>
  </joint>
  <joint name="elbow" type="revolute">
    <parent link="upper"/><child link="fore"/><origin xyz="0.4 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-2.5" upper="2.5" effort="30" velocity="3.0"/>
  </joint>
</robot>
"""
START = np.array([0.0, -0.6, 0.9])
GOAL = np.array([4.0, -0.3, 0.5])


@pytest.fixture(scope="module")
def arm():
    return RobotModel.from_urdf_string(ARM)


@pytest.fixture(scope="module")
def original():
    """Pinocchio's own reading of the URDF: the waist as a (cos, sin) joint; no gravity (as the plan)."""
    model = pin.buildModelFromXML(ARM)
    model.gravity = pin.Motion.Zero()
    return model


def cos_sin(original, arm, q):
    """Angle coordinates of ``arm`` as a configuration of ``original``."""
    x = np.empty(original.nq)
    for j in range(1, original.njoints):
        joint = original.joints[j]
        angle = q[arm.joint_names.index(original.names[j])]
        x[joint.idx_q:joint.idx_q + joint.nq] = (math.cos(angle), math.sin(angle)) if joint.nq == 2 else (angle,)
    return x


def test_the_continuous_joint_loads_as_an_unlimited_angle(arm, original):
    assert original.nq == 4 and original.nv == 3  # the refused case before: nq != nv
    assert arm.nq == arm.model.nv == 3
    assert arm.continuous_joints == ["waist"]
    assert arm.joint_names == ["waist", "shoulder", "elbow"]
    np.testing.assert_array_equal(arm.lower_limits, [-np.inf, -2.0, -2.5])
    np.testing.assert_array_equal(arm.upper_limits, [np.inf, 2.0, 2.5])
    assert arm.cm_dim == 3
    assert arm.urdf_text() == ARM  # the description as given: the simulator reads the continuous joint itself
    text, names = revolute_from_continuous(ARM)
    assert names == ["waist"] and 'type="continuous"' not in text
    assert revolute_from_continuous(text) == (text, [])


def test_kinematics_equal_the_cos_sin_model(arm, original):
    data = original.createData()
    rng = np.random.default_rng(4)
    for q in [START, GOAL, np.array([-7.5, 1.2, -2.0]), *rng.uniform(-3.0, 3.0, (4, 3)) * [3.0, 0.6, 0.8]]:
        x = cos_sin(original, arm, q)
        np.testing.assert_allclose(arm.cm_position_3d(q), pin.centerOfMass(original, data, x), atol=1e-12, rtol=0)
        jacobian = pin.jacobianCenterOfMass(original, data, x)
        np.testing.assert_allclose(arm.cm_jacobian(q)[1], jacobian, atol=1e-12, rtol=0)
        back = angle_configuration(original, x, arm.model)
        # the waist comes back as atan2(sin, cos): the same angle up to whole turns
        turns = (back[0] - q[0]) / (2 * math.pi)
        assert abs(back[0]) <= math.pi and abs(turns - round(turns)) < 1e-12
        np.testing.assert_allclose(back[1:], q[1:], atol=0)


def test_plan_turns_the_waist_more_than_pi_and_agrees_with_rnea_on_the_cos_sin_model(arm, original):
    result = plan_maneuver(arm, START, GOAL, 3.0)
    assert_rest_to_rest(result, START, GOAL)  # the goal angle as given: 4 rad, not wrapped to 4 - 2 pi
    # the base force recomputed by RNEA on Pinocchio's own (cos, sin) model equals the one on the angle model
    t, q, qd, qdd = executed(result)
    data = original.createData()
    force = np.empty((len(t), 3))
    for k in range(len(t)):
        pin.rnea(original, data, cos_sin(original, arm, q[k]), qd[k], qdd[k])
        force[k] = -data.liMi[1].act(data.f[1]).linear
    profile = base_wrench(arm, t, q, qd, qdd)
    np.testing.assert_allclose(profile.force, force, atol=1e-9 * np.abs(force).max(), rtol=0)
    assert np.linalg.norm(force, axis=1).max() == pytest.approx(result.peak_base_force, rel=0.01)
    assert q[:, 0].max() - q[:, 0].min() > math.pi
    assert result.peak_base_force >= result.peak_force_lower_bound * (1 - 1e-9)
    # the short way round (the same waist orientation, within pi of the start) is a different, gentler maneuver
    short_goal = GOAL - [2 * math.pi, 0.0, 0.0]
    short = plan_maneuver(arm, START, short_goal, 3.0)
    assert_rest_to_rest(short, START, short_goal)
    np.testing.assert_allclose(arm.cm_position_3d(short_goal), arm.cm_position_3d(GOAL), atol=1e-12, rtol=0)
    assert short.peak_base_force < result.peak_base_force


def test_joint_states_accept_any_waist_angle(arm):
    q = arm.joint_vector(["elbow", "waist", "shoulder"], [0.5, 13.0, -0.3], role="goal")
    np.testing.assert_array_equal(q, [13.0, -0.3, 0.5])
    with pytest.raises(InvalidStartError, match="'shoulder' is outside its limit"):
        arm.joint_vector(["waist", "shoulder", "elbow"], [0.0, 2.5, 0.0])


def test_a_urdf_file_and_example_robot_data_plan_continuous_joints(tmp_path, arm):
    path = tmp_path / "waist_arm.urdf"
    path.write_text(ARM)
    loaded = RobotModel.from_urdf_file(path)
    assert loaded.continuous_joints == ["waist"] and loaded.nq == 3
    np.testing.assert_allclose(loaded.cm_position_3d(GOAL), arm.cm_position_3d(GOAL), atol=1e-15, rtol=0)
    pendulum = RobotModel.from_example_robot_data("double_pendulum_continuous")
    assert pendulum.nq == 2 and len(pendulum.continuous_joints) == 2
    assert np.all(np.isinf(pendulum.lower_limits)) and np.all(np.isinf(pendulum.upper_limits))


def test_a_cos_sin_model_built_directly_is_refused_with_the_way_out(original):
    with pytest.raises(InvalidRequestError, match=r"nq=4 != nv=3.*from_urdf_string"):
        RobotModel(original, pin.GeometryModel(), name="waist_arm")


def test_the_sampler_bounds_the_waist_around_start_and_goal(arm):
    # OMPL's finite bounds for the unlimited waist reach a goal 8 rad (more than 2 pi) from the start
    far_goal = np.array([8.0, -0.3, 0.5])
    checker = CollisionChecker(arm, validate_boxes([], arm), 0.01)
    sampled = sample_collision_free_path(arm, checker, START, far_goal, budget_s=2.0, seed=1)
    np.testing.assert_array_equal(sampled.waypoints, [START, far_goal])
