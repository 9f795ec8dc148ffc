"""The planner node's service callback, called in-process (no other processes): answers and error codes."""

import threading
import time

import numpy as np
import pytest
import rclpy
from peakforce_interfaces.srv import PlanManeuver
from rclpy.parameter import Parameter

from peakforce_ros.ros import requests
from peakforce_ros.ros.client import joint_state, paper_request
from peakforce_ros.ros.planner_node import PlannerNode
from peakforce_ros.scenarios.paper import PAPER_JOINT_NAMES, PAPER_Q_GOAL, PAPER_Q_START

Response = PlanManeuver.Response


@pytest.fixture(scope="module")
def node(in_process_planner):
    return in_process_planner


def call(node, request):
    return node.respond(request)


def test_paper_maneuver_from_an_explicit_start(node):
    response = call(node, paper_request())
    assert response.error_code == Response.SUCCESS, response.message
    first, last = response.trajectory.points[0], response.trajectory.points[-1]
    np.testing.assert_allclose(first.positions, PAPER_Q_START, atol=1e-9)
    np.testing.assert_allclose(last.positions, PAPER_Q_GOAL, atol=1e-9)
    assert len(response.base_wrench.wrench) == len(response.trajectory.points)
    assert response.peak_base_force == pytest.approx(response.base_wrench.peak_force, rel=1e-9)


def test_empty_start_without_joint_states_is_invalid_start(node):
    response = call(node, paper_request(start=None))
    assert response.error_code == Response.INVALID_START
    assert "no /joint_states" in response.message


def test_empty_start_uses_the_latest_joint_states_unless_stale(node):
    state = joint_state(["joint2", "joint1", "gripper"], [PAPER_Q_START[1], PAPER_Q_START[0], 0.0])
    node._on_joint_state(state)
    response = call(node, paper_request(start=None))
    assert response.error_code == Response.SUCCESS, response.message
    np.testing.assert_allclose(response.trajectory.points[0].positions, PAPER_Q_START, atol=1e-9)
    assert node.set_parameters([Parameter("joint_state_timeout", value=0.01)])[0].successful
    try:
        time.sleep(0.05)
        response = call(node, paper_request(start=None))
        assert response.error_code == Response.INVALID_START
        assert "stale" in response.message and "joint_state_timeout 0.01 s" in response.message
    finally:
        node.set_parameters([Parameter("joint_state_timeout", value=1.0)])


def test_request_errors_map_to_their_codes(node):
    request = paper_request()
    request.method = "simplex"
    assert call(node, request).error_code == Response.INVALID_REQUEST
    request = paper_request(goal=(0.5641, 9.0))
    response = call(node, request)
    assert response.error_code == Response.INVALID_GOAL and "joint2" in response.message
    response = call(node, paper_request(duration=0.0))
    assert response.error_code == Response.INVALID_REQUEST and "duration" in response.message


def test_a_minimum_time_plan_too_long_to_send_is_refused(node):
    request = paper_request()
    request.minimum_time, request.peak_force_limit = True, 1e-4
    response = call(node, request)
    assert response.error_code == Response.INVALID_REQUEST
    assert "raise peak_force_limit" in response.message and "more than 20000" in response.message


def test_an_unexpected_exception_is_answered_internal_error(node, monkeypatch):
    import peakforce_ros.robot

    def broken(*args, **kwargs):
        raise RuntimeError("solver exploded")

    monkeypatch.setattr(peakforce_ros.robot, "plan_maneuver", broken)
    response = call(node, paper_request())
    assert response.error_code == Response.INTERNAL_ERROR
    assert "RuntimeError" in response.message and "solver exploded" in response.message


def test_a_plan_that_overruns_the_timeout_is_answered_timed_out(node, monkeypatch):
    import peakforce_ros.robot

    def slow(*args, **kwargs):
        time.sleep(1.5)
        raise AssertionError("this result must be discarded")

    monkeypatch.setattr(peakforce_ros.robot, "plan_maneuver", slow)
    assert node.set_parameters([Parameter("planning_timeout", value=0.2)])[0].successful
    try:
        response = call(node, paper_request())
    finally:
        node.set_parameters([Parameter("planning_timeout", value=10.0)])
    assert response.error_code == Response.TIMED_OUT
    assert "planning_timeout 0.2 s" in response.message


def test_deadlines_call_each_function_at_its_time_never_when_cancelled_and_survive_a_failing_one():
    """The planner's one deadline thread (its planning_timeout answers): functions run in time order, at or
    after their time; a cancelled one never runs and its arguments are released at once; one that raises
    does not stop the later ones."""
    import weakref

    from peakforce_ros.ros.planner_node import Deadlines

    class Request:  # stands for the request and response a deadline holds
        pass

    deadlines = Deadlines("test-deadlines")
    try:
        calls, done = [], threading.Event()
        start = time.monotonic()

        def record(name):
            calls.append((name, time.monotonic() - start))
            if name == "last":
                done.set()

        def broken():
            raise RuntimeError("a failing deadline")

        held = Request()
        released = weakref.ref(held)
        deadlines.call_at(start + 0.15, record, "last")
        deadlines.call_at(start + 0.05, record, "first")
        deadlines.call_at(start + 0.07, broken)
        cancelled = deadlines.call_at(start + 0.02, record, held)
        cancelled.cancel()
        del held
        assert released() is None  # released at the cancel, not when its time comes
        for _ in range(200):
            deadlines.call_at(start + 0.1, record, "never").cancel()
        assert done.wait(5.0)
        assert [name for name, _ in calls] == ["first", "last"]
        assert calls[0][1] >= 0.05 and calls[1][1] >= 0.15
    finally:
        deadlines.close()


def test_a_real_driver_at_rest_counts_as_rest_and_a_moving_start_is_refused(node):
    """Real /joint_states at rest carry noise: below start_velocity_tolerance (0.01 rad/s) it is rest;
    a position within joint_limit_tolerance (1e-3 rad) past a limit counts as on the limit."""
    request = paper_request()
    request.start.velocity = [0.004, -0.009]
    response = call(node, request)
    assert response.error_code == Response.SUCCESS, response.message
    np.testing.assert_allclose(response.trajectory.points[0].velocities, 0.0, atol=1e-12)
    request.start.velocity = [0.0, 0.02]
    response = call(node, request)
    assert response.error_code == Response.INVALID_START
    assert "'joint2'" in response.message and "within 0.01" in response.message and "0.02" in response.message
    on_limit = requests.joint_state_vector(node.robot, joint_state(PAPER_JOINT_NAMES, (3.14159 + 5e-4, -2.2)),
                                           "start", node.tolerances())
    assert on_limit.tolist() == [3.14159, -2.2]
    response = call(node, paper_request(start=(3.14159 + 5e-3, -2.2)))
    assert response.error_code == Response.INVALID_START and "outside its limit" in response.message


def test_an_execute_without_an_arm_is_refused_start_not_current(node):
    """With execute and no fresh /joint_states the planner cannot know where the arm is: nothing is sent."""
    assert node.set_parameters([Parameter("joint_state_timeout", value=0.01)])[0].successful
    try:
        time.sleep(0.05)
        response = call(node, paper_request(execute=True))
    finally:
        node.set_parameters([Parameter("joint_state_timeout", value=1.0)])
    assert response.error_code == Response.START_NOT_CURRENT and not response.executed
    assert "execution refused" in response.message and "stale" in response.message


def test_an_empty_start_from_a_moving_arm_names_joint_states_and_with_execute_is_start_not_current(node):
    """The caller gave no start: a refusal of the arm's state says it came from /joint_states, and with
    execute a moving arm is START_NOT_CURRENT (the arm moving), as it is for a given start."""
    moving = joint_state(PAPER_JOINT_NAMES, PAPER_Q_START)
    moving.velocity = [0.0, 0.3]
    node._on_joint_state(moving)
    response = call(node, paper_request(start=None))
    assert response.error_code == Response.INVALID_START
    assert "start is empty" in response.message and "/joint_states" in response.message
    assert "'joint2'" in response.message and "0.3" in response.message
    node._on_joint_state(moving)
    response = call(node, paper_request(start=None, execute=True))
    assert response.error_code == Response.START_NOT_CURRENT and not response.executed
    assert "execution refused" in response.message and "the arm is moving" in response.message
    assert "'joint2'" in response.message and "start_velocity_tolerance 0.01" in response.message


def test_a_start_away_from_the_arm_names_which_value_is_the_plan_and_which_the_arm(node):
    node._on_joint_state(joint_state(PAPER_JOINT_NAMES, PAPER_Q_START))
    response = call(node, paper_request(start=(PAPER_Q_START[0] + 0.1, PAPER_Q_START[1]), execute=True))
    assert response.error_code == Response.START_NOT_CURRENT and not response.executed
    assert "'joint1'" in response.message
    assert f"plan start {PAPER_Q_START[0] + 0.1:.6g}, arm {PAPER_Q_START[0]:.6g}" in response.message


def test_requests_in_flight_when_the_node_stops_are_answered_interrupted(monkeypatch):
    import peakforce_ros.robot

    release = threading.Event()

    def slow(*args, **kwargs):
        release.wait(5.0)
        raise AssertionError("this result must be discarded")

    monkeypatch.setattr(peakforce_ros.robot, "plan_maneuver", slow)
    context = rclpy.Context()
    rclpy.init(context=context)
    planner = PlannerNode(context=context)
    try:
        pending = [planner.submit(paper_request()) for _ in range(3)]  # two planning, one waiting its turn
        time.sleep(0.2)
        assert not any(p.done for p in pending)
        assert planner.interrupt_pending() == 3
        for item in pending:
            assert item.done and item.response.error_code == Response.INTERRUPTED
            assert "stopped" in item.response.message and item.response.plan_id == item.plan_id
        late = planner.submit(paper_request())
        assert late.done and late.response.error_code == Response.INTERRUPTED
    finally:
        release.set()
        planner.destroy_node()
        rclpy.try_shutdown(context=context)


def test_the_execution_announcement_is_not_stamped_after_the_command_left(node, monkeypatch):
    """~/execution's stamp is the time the command was sent, on which the checker aligns the sensor's record:
    a controller may start on receipt while ``publish`` still runs (or before the planner's thread runs again
    on a loaded machine), so the stamp must be read before the command is published, never after."""
    from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

    node._on_joint_state(joint_state(PAPER_JOINT_NAMES, PAPER_Q_START))
    entered, announced = [], []
    send = node.controller_publisher.publish

    def slow_send(msg):
        entered.append(node.get_clock().now().nanoseconds)
        time.sleep(0.05)  # the controller has the message and starts; the planner's thread is not back yet
        send(msg)

    monkeypatch.setattr(node.controller_publisher, "publish", slow_send)
    monkeypatch.setattr(node.execution_publisher, "publish", announced.append)
    trajectory = JointTrajectory(joint_names=list(PAPER_JOINT_NAMES), points=[
        JointTrajectoryPoint(positions=list(PAPER_Q_START)), JointTrajectoryPoint(positions=list(PAPER_Q_START))])
    trajectory.points[1].time_from_start.sec = 1
    sent_at = node.execute(trajectory, "probe", PAPER_Q_START)
    stamp = announced[0].header.stamp
    assert stamp.sec * 1_000_000_000 + stamp.nanosec == sent_at
    assert sent_at <= entered[0]
