"""One robot description for every node, from the /robot_description topic (std_msgs/String, transient local).

The fake arm loads a URDF file that differs from the default arm (renamed robot and joints) and
publishes it as robot_state_publisher does; the planner and the checker are started with
``robot_description_from_topic`` and no robot of their own, in separate processes. They must plan
and check with the published robot.
"""

import pathlib

import pytest
from peakforce_interfaces.msg import CMViaConstraint
from peakforce_interfaces.srv import PlanManeuver
from geometry_msgs.msg import Point

from peakforce_ros.ros import client as paper
from ros_processes import NodeProcess, started_nodes

REPO_ROOT = pathlib.Path(__file__).resolve().parents[1]
JOINTS = ("shoulder", "elbow")


def params(name):
    return ["--params-file", str(REPO_ROOT / "config" / name)]


@pytest.fixture(scope="module")
def renamed_urdf(tmp_path_factory):
    text = (REPO_ROOT / "config" / "urdf" / "two_link.urdf").read_text()
    text = text.replace('<robot name="two_link">', '<robot name="two_link_on_topic">')
    text = text.replace('"joint1"', f'"{JOINTS[0]}"').replace('"joint2"', f'"{JOINTS[1]}"')
    path = tmp_path_factory.mktemp("robot_description") / "two_link_on_topic.urdf"
    path.write_text(text)
    return path


@pytest.fixture(scope="module")
def nodes(renamed_urdf):
    from_topic = ["-p", "robot_description_from_topic:=true"]
    yield from started_nodes({
        "planner_node": ["--ros-args", *params("planner.yaml"), *from_topic],
        "checker_node": ["--ros-args", *params("checker.yaml"), *from_topic],
        "fake_arm": ["--ros-args", *params("fake_arm.yaml"), "-p", f"urdf_path:={renamed_urdf}",
                     "-p", "publish_robot_description:=true"],
    })


def test_planner_and_checker_take_the_published_robot(nodes):
    assert f"robot 'two_link_on_topic' joints {list(JOINTS)}" in nodes["planner_node"].output()
    assert "two_link_on_topic" in nodes["checker_node"].output()
    request = PlanManeuver.Request()
    request.start = paper.joint_state(JOINTS, paper.PAPER_Q_START)
    request.goal = paper.joint_state(JOINTS, paper.PAPER_Q_GOAL)
    request.duration = paper.seconds_to_duration(paper.PAPER_DURATION)
    request.cm_vias = [CMViaConstraint(kind=CMViaConstraint.EQUALITY, position=Point(x=2.82, y=1.3, z=0.0))]
    with paper.PlannerClient("robot_description_client", topics=("trajectory", "diagnostics")) as planner_client:
        assert planner_client.wait_for_service(30.0)
        zero = PlanManeuver.Request(start=request.start, goal=request.start, duration=request.duration)
        assert planner_client.wait_for_checker(zero, "reaction_checker: planned trajectory", 60.0), nodes["checker_node"].output()
        response = planner_client.call(request, timeout=60.0)
        assert response.error_code == PlanManeuver.Response.SUCCESS, response.message
        assert list(response.trajectory.joint_names) == list(JOINTS)
        status = planner_client.wait_for_status("reaction_checker: planned trajectory", timeout=60.0, plan_id=response.plan_id)
    assert status is not None, nodes["checker_node"].output()
    assert status.hardware_id == "two_link_on_topic"
    assert "cannot check" not in status.message, status.message
    for name, process in nodes.items():
        assert process.running(), f"{name} exited:\n{process.output()}"


def test_without_a_description_on_the_topic_the_node_refuses_to_start():
    process = NodeProcess("planner_node", [
        "--ros-args", "-p", "robot_description_from_topic:=true", "-p", "robot_description_timeout:=1.0",
        "-r", "/robot_description:=/nobody/robot_description",
    ])
    try:
        process.process.wait(60)
    finally:
        process.stop()
    assert process.process.returncode == 2, process.output()
    assert "no robot description arrived on /nobody/robot_description within robot_description_timeout 1 s" in process.output()


def test_a_topic_and_a_robot_parameter_together_are_refused():
    process = NodeProcess("checker_node", ["--ros-args", "-p", "robot_description_from_topic:=true", "-p", "robot_name:=ur5"])
    try:
        process.process.wait(60)
    finally:
        process.stop()
    assert process.process.returncode == 2, process.output()
    assert "robot_description_from_topic" in process.output() and "robot_name" in process.output()
