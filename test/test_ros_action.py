"""The planner's ~/plan_and_execute action over real processes (planner and fake arm): feedback through
planning and execution, cancel while planning (nothing sent) and while executing (a stop, no jump).

Tests run in file order; the arm is where the previous test left it, and each goal starts there (empty start).
"""

import pathlib
import threading
import time

import numpy as np
import pytest
from peakforce_interfaces.action import PlanAndExecute
from peakforce_interfaces.srv import PlanManeuver
from rclpy.action import ActionClient

from peakforce_ros.demo import call_once_the_planner_sees_the_arm
from peakforce_ros.ros.client import PlannerClient, paper_request
from peakforce_ros.ros.fake_arm import REFUSED_STATUS
from peakforce_ros.scenarios.paper import PAPER_DURATION, PAPER_Q_GOAL, PAPER_Q_START
from ros_processes import started_nodes

REPO_ROOT = pathlib.Path(__file__).resolve().parents[1]
Response = PlanManeuver.Response


@pytest.fixture(scope="module")
def nodes():
    config = REPO_ROOT / "config"
    yield from started_nodes({
        "planner_node": ["--ros-args", "--params-file", str(config / "planner.yaml"), "-p", "planning_timeout:=120.0"],
        "fake_arm": ["--ros-args", "--params-file", str(config / "fake_arm.yaml")],
    })


@pytest.fixture(scope="module")
def client(nodes):
    planner_client = PlannerClient("action_client", topics=("joint_states", "controller", "diagnostics"))
    action = ActionClient(planner_client.node, PlanAndExecute, "/peakforce_planner/plan_and_execute")
    try:
        assert planner_client.wait_for_service(30.0)
        assert action.wait_for_server(timeout_sec=30.0)
        assert connected(action, 30.0), "the action server never answered a goal"
        assert planner_client.wait_for("joint_states", timeout=20.0) is not None
        # ... and the planner itself hears the arm (its reader can match the arm's writer after this client's):
        # the goals below start where the arm is (empty start). A zero maneuver, planned and not executed.
        seen = call_once_the_planner_sees_the_arm(planner_client, paper_request(start=None, goal=PAPER_Q_START, cm_via=None), 60.0)
        assert seen.error_code == Response.SUCCESS, seen.message
        assert planner_client.wait_for_subscribers("controller", 2)
        yield planner_client, action
    finally:
        action.destroy()
        planner_client.close()
        for name, process in nodes.items():
            assert process.running(), f"{name} exited:\n{process.output()}"
            assert "Traceback" not in process.output(), f"{name}:\n{process.output()}"


def on_executor(executor, call):
    """``call()`` run on the client's executor thread, its result returned. rclpy's ActionClient files a
    request's future only after sending it: called from another thread, an answer that comes back quickly
    can be taken by the executor before the future is filed, and is then dropped."""
    task = executor.create_task(call)
    return wait(task, 20.0)


def connected(action, timeout):
    """True once a probe goal (zero duration: refused at once, nothing planned or moved) was answered;
    resent each second, as a goal request sent before DDS has matched both ways is lost (see
    PlannerClient.wait_for_service)."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        future = on_executor(action._node.executor, lambda: action.send_goal_async(PlanAndExecute.Goal()))
        done = threading.Event()
        future.add_done_callback(lambda _f: done.set())
        if done.wait(1.0):
            result = wait(on_executor(action._node.executor, future.result().get_result_async), 10.0).result
            return result.error_code == Response.INVALID_REQUEST
    return False


def goal(goal_positions, duration=PAPER_DURATION, **fields):
    request = paper_request(start=None, goal=goal_positions, duration=duration, cm_via=None)
    message = PlanAndExecute.Goal(start=request.start, goal=request.goal, duration=request.duration)
    for name, value in fields.items():
        setattr(message, name, value)
    return message


def wait(future, timeout):
    done = threading.Event()
    future.add_done_callback(lambda _f: done.set())
    assert done.wait(timeout) or future.done(), "no answer in time"
    return future.result()


def send(action, message):
    feedback = []
    handle = wait(on_executor(action._node.executor, lambda: action.send_goal_async(
        message, feedback_callback=lambda f: feedback.append((time.monotonic(), f.feedback)))), 20.0)
    assert handle.accepted
    return handle, feedback


def test_a_goal_is_planned_executed_and_reports_its_phases(client):
    planner_client, action = client
    since = time.monotonic()
    handle, feedback = send(action, goal(PAPER_Q_GOAL))
    result = wait(on_executor(action._node.executor, handle.get_result_async), 60.0).result
    assert result.error_code == Response.SUCCESS and result.executed, result.message
    phases = [f.phase for _, f in feedback]
    assert phases[0] == "planning" and phases[-1] == "executing" and set(phases) == {"planning", "executing"}
    executing = [f for _, f in feedback if f.phase == "executing"]
    assert executing[-1].elapsed >= PAPER_DURATION - 0.5
    assert executing[0].best_peak_force == pytest.approx(result.peak_base_force)
    assert all(b.elapsed >= a.elapsed for a, b in zip([f for _, f in feedback], [f for _, f in feedback][1:]))
    command = planner_client.wait_for("controller", timeout=5.0, since=since)
    assert command is not None and (command.header.stamp.sec, command.header.stamp.nanosec) == (0, 0)
    arm = planner_client.wait_for("joint_states", lambda m: not any(m.velocity), timeout=5.0, since=time.monotonic())
    np.testing.assert_allclose(arm.position, PAPER_Q_GOAL, atol=1e-6)


def test_a_cancel_while_planning_ends_the_goal_at_once_and_sends_nothing(client, nodes):
    planner_client, action = client
    since = time.monotonic()
    heavy = goal(PAPER_Q_START, method="lp", time_steps=500, circle_segments=64, via_samples=1)
    handle, feedback = send(action, heavy)
    deadline = time.monotonic() + 10.0
    while not feedback and time.monotonic() < deadline:
        time.sleep(0.05)
    assert feedback and feedback[-1][1].phase == "planning"
    asked = time.monotonic()
    wait(on_executor(action._node.executor, handle.cancel_goal_async), 10.0)
    outcome = wait(on_executor(action._node.executor, handle.get_result_async), 10.0)
    assert time.monotonic() - asked < 2.0
    assert outcome.result.error_code == Response.INTERRUPTED and not outcome.result.executed
    assert "cancelled while planning" in outcome.result.message
    time.sleep(0.3)
    assert planner_client.received("controller", since) == []
    np.testing.assert_allclose(planner_client.received("joint_states")[-1].position, PAPER_Q_GOAL, atol=1e-6)
    # the worker stops too, inside the CM solve it is in (the solver's interrupt check), rather than planning on for nothing
    planner = nodes["planner_node"]
    assert planner.wait_for_output("ended after its answer: planning was cancelled", timeout=60.0), planner.output()[-3000:]


def test_a_cancel_while_executing_stops_the_arm_smoothly_where_it_is(client):
    planner_client, action = client
    origin = np.asarray(planner_client.received("joint_states")[-1].position)  # where the arm rests before the goal
    since = time.monotonic()
    handle, feedback = send(action, goal(PAPER_Q_START))
    deadline = time.monotonic() + 30.0
    while not (feedback and feedback[-1][1].phase == "executing" and feedback[-1][1].elapsed > 0) and time.monotonic() < deadline:
        time.sleep(0.02)
    # Cancel once the arm is seen well along the plan (moving fast), not after a fixed wait: under load the
    # controller may start the plan late.
    moved = planner_client.wait_for(
        "joint_states", lambda m: np.max(np.abs(np.asarray(m.position) - origin)) > 0.1, timeout=30.0, since=since)
    assert moved is not None, "the arm never moved along the plan"
    wait(on_executor(action._node.executor, handle.cancel_goal_async), 10.0)
    result = wait(on_executor(action._node.executor, handle.get_result_async), 10.0).result
    assert result.error_code == Response.INTERRUPTED and not result.executed, result.message
    assert "cancelled" in result.message and "stop" in result.message
    commands = planner_client.received("controller", since)
    assert len(commands) == 2  # the plan, then the stop
    stop = commands[1]
    # stamp zero (start on receipt), one rest point ahead: joined from where the arm is when it arrives
    assert stop.header.stamp.sec == 0 and stop.header.stamp.nanosec == 0
    assert len(stop.points) == 1 and not any(stop.points[0].velocities)
    assert stop.points[0].time_from_start.sec + 1e-9 * stop.points[0].time_from_start.nanosec > 0.0
    rest = planner_client.wait_for("joint_states", lambda m: not any(m.velocity), timeout=10.0, since=time.monotonic())
    assert rest is not None
    states = planner_client.received("joint_states", since)
    q = np.array([s.position for s in states])
    t = np.array([s.header.stamp.sec + 1e-9 * s.header.stamp.nanosec for s in states])
    # stopped between start and goal, not at the goal, with no jump: between any two states received (the
    # fake arm stamps each with the time its position is for; this client's sensor-data reader may drop some
    # under load) every joint moved no faster than 1.5x the plan's fastest joint speed
    assert not np.allclose(rest.position, PAPER_Q_START, atol=1e-3)
    plan_speed = np.max(np.abs([p.velocities for p in commands[0].points]))
    assert np.all(np.diff(t) > 0.0)
    assert np.max(np.abs(np.diff(q, axis=0)) / np.diff(t)[:, None]) < 1.5 * plan_speed
    assert planner_client.wait_for_status(REFUSED_STATUS, timeout=0.5, since=since) is None
