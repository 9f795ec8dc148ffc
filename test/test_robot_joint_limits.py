"""MoveIt-style joint_limits.yaml: URDF limits overridden per joint, clear errors for bad files."""

from pathlib import Path

import numpy as np
import pytest

from peakforce_ros.errors import InvalidRequestError
from peakforce_ros.robot import RobotModel
from peakforce_ros.robot.joint_limits import JointLimits
from shipped_robots import shipped_panda

REPO_ROOT = Path(__file__).resolve().parents[1]

UR5_LIMITS = """
default_velocity_scaling_factor: 0.1
joint_limits:
  shoulder_pan_joint:
    has_velocity_limits: true
    max_velocity: 2.0
    has_acceleration_limits: true
    max_acceleration: 5.0
    has_jerk_limits: false
  elbow_joint:
    has_acceleration_limits: true
    max_acceleration: 3.5
    has_position_limits: true
    min_position: -2.5
    max_position: 2.5
  wrist_3_joint:
    has_velocity_limits: false
    max_velocity: 0.1
"""


@pytest.fixture(scope="module")
def ur5():
    return RobotModel.from_example_robot_data("ur5")


def test_urdf_limits_without_a_file(ur5):
    limits = JointLimits.from_robot(ur5)
    assert limits.joint_names == tuple(ur5.joint_names)
    np.testing.assert_array_equal(limits.velocity, ur5.velocity_limits)
    np.testing.assert_array_equal(limits.lower, ur5.lower_limits)
    assert not limits.has_acceleration_limits


def test_moveit_file_overrides_the_named_joints(ur5, tmp_path):
    path = tmp_path / "joint_limits.yaml"
    path.write_text(UR5_LIMITS)
    limits = JointLimits.from_yaml_file(ur5, path)
    pan, elbow, wrist3 = (ur5.joint_names.index(n) for n in ("shoulder_pan_joint", "elbow_joint", "wrist_3_joint"))
    assert limits.velocity[pan] == 2.0 and limits.acceleration[pan] == 5.0
    assert limits.acceleration[elbow] == 3.5 and (limits.lower[elbow], limits.upper[elbow]) == (-2.5, 2.5)
    assert limits.velocity[elbow] == ur5.velocity_limits[elbow]  # no has_velocity_limits: the URDF's
    assert limits.velocity[wrist3] == ur5.velocity_limits[wrist3]  # has_velocity_limits false: the URDF's
    others = [k for k in range(6) if k not in (pan, elbow)]
    assert np.all(np.isinf(limits.acceleration[others]))
    assert limits.has_acceleration_limits


def test_panda_fingers_in_the_file_are_ignored():
    panda = shipped_panda()  # fingers locked: not planning joints
    document = {"joint_limits": {"panda_finger_joint1": {"has_velocity_limits": True, "max_velocity": 0.3},
                                 "panda_joint1": {"has_acceleration_limits": True, "max_acceleration": 15.0}}}
    limits = JointLimits.from_mapping(panda, document)
    assert limits.acceleration[0] == 15.0 and len(limits.acceleration) == 7


@pytest.mark.parametrize("document, message", [
    ({"joint_limits": {"elbow": {"has_velocity_limits": True, "max_velocity": 1.0}}}, "joint 'elbow' is not a joint"),
    ({"joint_limits": {"elbow_joint": {"has_acceleration_limits": True, "max_acceleration": -1.0}}},
     r"joint 'elbow_joint' max_acceleration must be a finite number > 0, got -1.0"),
    ({"joint_limits": {"elbow_joint": {"has_acceleration_limits": True}}}, "gives no max_acceleration"),
    ({"joint_limits": {"elbow_joint": {"has_acceleration_limits": "yes", "max_acceleration": 1.0}}},
     "has_acceleration_limits must be true or false, got 'yes'"),
    ({"joint_limits": {"elbow_joint": {"max_acceleraton": 1.0}}}, r"unknown keys \['max_acceleraton'\]"),
    ({"joint_limits": {"elbow_joint": {"has_position_limits": True, "min_position": 1.0, "max_position": 0.5}}},
     "min_position 1.0 must be below max_position 0.5"),
    ({"limits": {}}, "'joint_limits' mapping"),
])
def test_bad_files_name_the_joint_and_value(ur5, document, message):
    with pytest.raises(InvalidRequestError, match=message):
        JointLimits.from_mapping(ur5, document, source="test.yaml")


def test_unreadable_file_is_named(ur5, tmp_path):
    with pytest.raises(InvalidRequestError, match="cannot read the joint limits file .*missing.yaml"):
        JointLimits.from_yaml_file(ur5, tmp_path / "missing.yaml")
    bad = tmp_path / "bad.yaml"
    bad.write_text("joint_limits: [unclosed")
    with pytest.raises(InvalidRequestError, match="not valid YAML"):
        JointLimits.from_yaml_file(ur5, bad)


def test_the_shipped_ur5_file_loads(ur5):
    limits = JointLimits.from_yaml_file(ur5, REPO_ROOT / "config" / "joint_limits" / "ur5.yaml")
    np.testing.assert_array_equal(limits.acceleration, [5.0, 5.0, 5.0, 8.0, 8.0, 8.0])
    np.testing.assert_array_equal(limits.velocity, ur5.velocity_limits)


def test_a_scenario_gives_joint_limits_by_file_or_inline(tmp_path):
    from peakforce_ros.scenarios.files import load_scenario_file
    from peakforce_ros.scenarios.robot import RobotScenario

    path = REPO_ROOT / "config" / "scenarios" / "ur5_box.yaml"
    data = load_scenario_file(path)
    data["joint_limits"] = "config/joint_limits/ur5.yaml"
    options = RobotScenario(data, path).options()
    assert options.joint_limits.acceleration[0] == 5.0
    data["joint_limits"] = {"elbow_joint": {"has_acceleration_limits": True, "max_acceleration": 2.5}}
    options = RobotScenario(data, path).options()
    assert options.joint_limits.acceleration[2] == 2.5 and np.isinf(options.joint_limits.acceleration[0])
    data["joint_limits"] = "no/such/limits.yaml"
    with pytest.raises(InvalidRequestError, match="joint_limits file 'no/such/limits.yaml' not found"):
        RobotScenario(data, path)
    data["joint_limits"] = {"elbow_joint": {"has_acceleration_limits": True, "max_acceleration": 0}}
    with pytest.raises(InvalidRequestError, match="scenario's joint_limits: joint 'elbow_joint' max_acceleration"):
        RobotScenario(data, path)


def test_the_planner_parameter_reads_the_file(ur5):
    from peakforce_ros.ros.parameters import PLANNER_PARAMETERS, load_joint_limits

    assert "joint_limits_file" in {spec.name for spec in PLANNER_PARAMETERS}
    assert load_joint_limits(ur5, "") is None
    limits = load_joint_limits(ur5, str(REPO_ROOT / "config" / "joint_limits" / "ur5.yaml"))
    assert limits.acceleration[3] == 8.0
    with pytest.raises(InvalidRequestError, match="cannot read the joint limits file"):
        load_joint_limits(ur5, "/nonexistent/joint_limits.yaml")
