"""Node parameters: specs, validation reasons, the YAML files, and the nodes' set-parameters callbacks."""

import math
import pathlib

import pytest
import rclpy
import yaml
from rcl_interfaces.msg import ParameterType
from rclpy.parameter import Parameter

from peakforce_ros import errors
from peakforce_ros.ros.parameters import (
    CHECKER_PARAMETERS, FAKE_ARM_PARAMETERS, PLANNER_PARAMETERS, check_value, load_robot, spec_by_name,
)

REPO_ROOT = pathlib.Path(__file__).resolve().parents[1]
PLANNER = spec_by_name(PLANNER_PARAMETERS)
FILES = {"planner.yaml": ("peakforce_planner", PLANNER_PARAMETERS), "checker.yaml": ("reaction_checker", CHECKER_PARAMETERS),
         "fake_arm.yaml": ("fake_arm", FAKE_ARM_PARAMETERS)}


@pytest.mark.parametrize(
    "name, value, fragment",
    [
        ("method", "simplex", "simplex"),
        ("circle_segments", 0, "circle_segments must be in 1..64, got 0"),
        ("circle_segments", 10**6, "circle_segments must be in 1..64, got 1000000"),
        ("time_steps", 2, "time_steps must be in 4..5000 (or 0 for the method's default), got 2"),
        ("time_steps", 10**7, "5000"),
        ("via_samples", -1, "1000"),
        ("gravity", [0.0, -9.81], "3 components"),
        ("gravity", [0.0, math.nan, 0.0], "finite"),
        ("output_rate", 0.0, "output_rate"),
        ("output_rate", math.inf, "finite"),
        ("planning_timeout", -1.0, "planning_timeout"),
        ("collision_margin", math.nan, "finite"),
        ("joint_state_timeout", 0.0, "joint_state_timeout"),
        ("circle_segments", True, "integer"),
    ],
)
def test_invalid_planner_values_are_refused_with_a_reason(name, value, fragment):
    reason = check_value(PLANNER[name], value)
    assert reason is not None and fragment in reason and name in reason


@pytest.mark.parametrize("name, value", [("method", "paper"), ("time_steps", 0), ("time_steps", 4), ("via_samples", 14),
                                         ("gravity", [0.0, 0.0, -9.81]), ("output_rate", 1000.0), ("circle_segments", 64)])
def test_valid_planner_values_pass(name, value):
    assert check_value(PLANNER[name], value) is None


def test_descriptors_carry_ranges_and_read_only():
    descriptor = PLANNER["circle_segments"].descriptor()
    assert (descriptor.integer_range[0].from_value, descriptor.integer_range[0].to_value) == (1, 64)
    descriptor = PLANNER["planning_timeout"].descriptor()
    assert descriptor.type == ParameterType.PARAMETER_DOUBLE and descriptor.floating_point_range[0].to_value == 300.0
    assert PLANNER["robot_description"].descriptor().read_only
    assert not PLANNER["method"].descriptor().read_only
    assert all(spec.description for spec in PLANNER_PARAMETERS + CHECKER_PARAMETERS + FAKE_ARM_PARAMETERS)


@pytest.mark.parametrize("filename", sorted(FILES))
def test_parameter_files_name_only_declared_parameters_with_valid_values(filename):
    node_name, specs = FILES[filename]
    content = yaml.safe_load((REPO_ROOT / "config" / filename).read_text())
    assert list(content) == [node_name]
    values = content[node_name]["ros__parameters"]
    by_name = spec_by_name(specs)
    assert set(values) <= set(by_name)
    for name, value in values.items():
        assert check_value(by_name[name], value) is None, (name, value)
    if filename == "planner.yaml":
        # every planner parameter, except those declared by type only (unset: no value to write)
        assert set(values) == {name for name, spec in by_name.items() if spec.default is not None}, \
            "planner.yaml lists every planner parameter"
        text = (REPO_ROOT / "config" / filename).read_text()
        assert all(f"# {name}:" in text for name, spec in by_name.items() if spec.default is None)


def test_robot_selection():
    assert load_robot().name == "two_link"
    with pytest.raises(errors.InvalidRequestError, match="only one"):
        load_robot(robot_name="ur5", urdf_path="/tmp/x.urdf")
    with pytest.raises(errors.InvalidRequestError, match="not found"):
        load_robot(urdf_path="/nonexistent/robot.urdf")
    panda = load_robot(robot_name="panda", locked_joints=["panda_finger_joint1", "panda_finger_joint2"])
    assert panda.locked_joint_names == ["panda_finger_joint1", "panda_finger_joint2"] and len(panda.joint_names) == 7
    assert len(load_robot(robot_name="panda").joint_names) == 9  # nothing locked unless named
    with pytest.raises(errors.InvalidRequestError, match="without a robot"):
        load_robot(locked_joints=["joint2"])


@pytest.fixture
def ros_context():
    context = rclpy.Context()
    rclpy.init(context=context)
    yield context
    rclpy.try_shutdown(context=context)


def test_planner_node_rejects_invalid_values_at_run_time_and_keeps_the_old_one(ros_context):
    from peakforce_ros.ros.planner_node import PlannerNode

    node = PlannerNode(context=ros_context)
    try:
        for name, value, fragment in [("method", "simplex", "simplex"), ("time_steps", 2, "4..5000"),
                                      ("gravity", [0.0, 1.0], "3 components"), ("circle_segments", 0, "")]:
            before = node.get_parameter(name).value
            result = node.set_parameters([Parameter(name, value=value)])[0]
            assert not result.successful and fragment in result.reason, (name, result.reason)
            assert node.get_parameter(name).value == before
        result = node.set_parameters([Parameter("method", value="paper")])[0]
        assert result.successful and node.defaults().method == "paper"
        result = node.set_parameters([Parameter("robot_name", value="ur5")])[0]
        assert not result.successful  # read-only
    finally:
        node.destroy_node()
