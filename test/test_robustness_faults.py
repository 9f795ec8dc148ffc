"""Faults over real processes: vanishing clients, and each node killed (SIGKILL) and restarted while the others run.

The three nodes start once for the module with the installed parameter files (planner with a
0.5 s joint_state_timeout). Nobody is told about a restart: the survivors must recover by
themselves (DDS rediscovery), and every node must be running, without a traceback in its log,
at the end. Tests run in file order.
"""

import os
import pathlib
import re
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticStatus
from peakforce_interfaces.srv import PlanManeuver

from peakforce_ros.demo import call_once_the_planner_sees_the_arm
from peakforce_ros.ros.client import PlannerClient, paper_request
from peakforce_ros.scenarios.paper import PAPER_Q_GOAL, PAPER_Q_START
from peakforce_ros.ros.checker_node import PLANNED_STATUS, stamp_key
from ros_processes import NodeProcess, wait_until

REPO_ROOT = pathlib.Path(__file__).resolve().parents[1]
Response = PlanManeuver.Response
#: planning_timeout of config/planner.yaml (s) and the transport allowance on top of it.
PLANNING_TIMEOUT = 10.0
TRANSPORT_MARGIN = 2.0
JOINT_STATE_TIMEOUT = 0.5
#: A short maneuver (s): the fake arm has executed it soon after it is planned.
SHORT_DURATION = 1.0
ARGUMENTS = {
    "planner_node": ["--params-file", str(REPO_ROOT / "config" / "planner.yaml"), "-p", f"joint_state_timeout:={JOINT_STATE_TIMEOUT}"],
    "checker_node": ["--params-file", str(REPO_ROOT / "config" / "checker.yaml")],
    "fake_arm": ["--params-file", str(REPO_ROOT / "config" / "fake_arm.yaml")],
}
#: Everything each node's process printed, over all its restarts (checked for tracebacks at the end).
LOGS = {}


def start(name) -> NodeProcess:
    process = NodeProcess(name, ["--ros-args", *ARGUMENTS[name]])
    assert process.wait_for_output("ready", timeout=60), f"{name} did not start:\n{process.output()}"
    return process


def kill(process: NodeProcess) -> None:
    """SIGKILL: the node gets no chance to say goodbye to the graph."""
    LOGS.setdefault(process.executable, []).append(process.output())
    os.killpg(process.process.pid, signal.SIGKILL)
    process.process.wait(10)


@pytest.fixture(scope="module")
def nodes():
    processes = {}
    try:
        for name in ARGUMENTS:
            processes[name] = start(name)
        yield processes
    finally:
        for process in processes.values():
            process.stop()


@pytest.fixture(scope="module")
def client(nodes):
    planner_client = PlannerClient("faults_client", topics=("diagnostics", "joint_states"))
    try:
        assert planner_client.wait_for_service(30.0), "no /peakforce_planner/plan_maneuver"
        assert planner_client.wait_for("joint_states", timeout=20.0) is not None, "no /joint_states from the fake arm"
        # The planner itself hears the arm (its reader can match the arm's writer after this client's), so that
        # an arm killed later leaves a stale state, not none: a zero maneuver from where the arm starts plans.
        seen = call_once_the_planner_sees_the_arm(planner_client, short_request(start=None, goal=PAPER_Q_START), 60.0)
        assert seen.error_code == Response.SUCCESS, seen.message
        yield planner_client
    finally:
        planner_client.close()
        for name, process in nodes.items():
            assert process.running(), f"{name} exited:\n{process.output()}"
            for output in LOGS.get(name, []) + [process.output()]:
                assert "Traceback" not in output, f"{name}:\n{output}"


def answer(client, request) -> PlanManeuver.Response:
    return client.call(request, timeout=PLANNING_TIMEOUT + TRANSPORT_MARGIN)


def short_request(start=PAPER_Q_START, goal=PAPER_Q_GOAL):
    return paper_request(start=start, goal=goal, duration=SHORT_DURATION, cm_via=None)


def checked_plan(client, attempts=4):
    """Plan a short maneuver until the checker's planned-trajectory verdict for it arrives (a node that has
    just (re)started may miss the first publication while discovery completes); (response, status)."""
    for _ in range(attempts):
        since = time.monotonic()
        response = answer(client, short_request())
        assert response.error_code == Response.SUCCESS, response.message
        status = client.wait_for_status(PLANNED_STATUS, stamp_key(response.trajectory.header.stamp), timeout=5.0, since=since)
        if status is not None:
            return response, status
    return response, None


def executed(client, request, goal, attempts=3):
    """Plan and execute ``request`` until the fake arm is seen moving along it and then resting at ``goal``;
    that /joint_states message, or None."""
    request.execute = True
    at_rest = lambda msg: np.allclose(msg.position, goal, atol=1e-6) and np.allclose(msg.velocity, 0.0)  # noqa: E731
    for _ in range(attempts):
        since = time.monotonic()
        response = answer(client, request)
        assert response.error_code == Response.SUCCESS, response.message
        moving = client.wait_for("joint_states", lambda msg: np.linalg.norm(msg.velocity) > 1e-3, timeout=3.0, since=since)
        if moving is not None:
            return client.wait_for("joint_states", at_rest, timeout=SHORT_DURATION + 5.0, since=time.monotonic())
    return None


def plans_logged(process) -> int:
    """Requests the planner has finished (planned, or refused such as TIMED_OUT on a loaded machine)."""
    output = process.output()
    return len(re.findall(r"plan_maneuver \w+(: planned| refused)", output))


def received_plan_ids(process) -> list:
    """Plan ids of the requests the planner has taken, in order (its "plan_maneuver <id>: received" lines)."""
    return re.findall(r"plan_maneuver (\w+): received", process.output())


def finished(process, plan_id) -> bool:
    """True once the planner has logged the end of request ``plan_id`` (planned, or refused)."""
    return re.search(rf"plan_maneuver {plan_id}(: planned| refused)", process.output()) is not None


VANISHING_CLIENT = """
import sys
from peakforce_ros.ros.client import PlannerClient, paper_request
from peakforce_ros.scenarios.paper import PAPER_Q_GOAL, PAPER_Q_START
client = PlannerClient("vanishing_client", topics=())
assert client.wait_for_service(30.0)
# One answered call first: wait_for_service sees the server in the graph, not that this client's
# request writer has been matched to it yet (a request sent before that is lost).
assert client.call(paper_request(goal=PAPER_Q_START, cm_via=None), timeout=30.0).error_code == 1
print("connected", flush=True)
sys.stdin.readline()  # the test has seen that call's end in the planner's log
request = paper_request()
request.method, request.time_steps, request.circle_segments, request.via_samples = SLOW_REQUEST
client.call_async(request)
print("sent", flush=True)
sys.stdin.read()
"""
#: (method, time_steps, circle_segments, via_samples) of a slow request: one LP of 38400 rows, 3.5 s of planning at load 6.7.
SLOW_REQUEST = ("lp", 300, 32, 1)


def test_a_client_killed_in_the_middle_of_a_call_does_not_hurt_the_planner(nodes, client):
    """A client process sends a slow request (over a second of planning) and is SIGKILLed once the planner
    has logged its receipt and before it has logged its end. The planner finishes it, cannot deliver the
    answer, and keeps serving."""
    planner = nodes["planner_node"]
    before = set(received_plan_ids(planner))
    vanishing = subprocess.Popen([sys.executable, "-c", f"SLOW_REQUEST = {SLOW_REQUEST!r}\n" + VANISHING_CLIENT],
                                 stdin=subprocess.PIPE, stdout=subprocess.PIPE, env=dict(os.environ), start_new_session=True)
    slow = []
    try:
        assert vanishing.stdout.readline().strip() == b"connected"
        # its connecting call was answered; the planner logs a request's end just after its answer, so wait
        # for that (and any other call of this client) to be logged as ended before the client may send the
        # slow request: then the slow request is the one request taken after that
        assert wait_until(lambda: all(finished(planner, plan_id) for plan_id in received_plan_ids(planner)
                                      if plan_id not in before), PLANNING_TIMEOUT), \
            "the client's connecting call was never logged as ended"
        known = set(received_plan_ids(planner))
        vanishing.stdin.write(b"go\n")
        vanishing.stdin.flush()
        assert vanishing.stdout.readline().strip() == b"sent"
        new = lambda: [plan_id for plan_id in received_plan_ids(planner) if plan_id not in known]  # noqa: E731
        assert wait_until(lambda: bool(new()), PLANNING_TIMEOUT), "the slow request never reached the planner"
        slow = new()
        assert len(slow) == 1 and not finished(planner, slow[0]), f"the slow request should still be planning: {slow}"
    finally:
        os.killpg(vanishing.pid, signal.SIGKILL)
        vanishing.wait(10)
    assert wait_until(lambda: finished(planner, slow[0]), PLANNING_TIMEOUT + TRANSPORT_MARGIN), "the orphaned request was never planned"
    response = answer(client, paper_request())
    assert response.error_code == Response.SUCCESS, response.message
    assert planner.running()


def test_a_client_closed_with_calls_in_flight_does_not_hurt_the_planner(nodes, client):
    """The same from a client node destroyed in-process with ten requests outstanding."""
    planner = nodes["planner_node"]
    leaving = PlannerClient("leaving_client", topics=())
    assert leaving.wait_for_service(20.0)
    assert leaving.call(paper_request(), timeout=20.0).error_code == Response.SUCCESS  # connected (see VANISHING_CLIENT)
    known = set(received_plan_ids(planner))
    new = lambda: [plan_id for plan_id in received_plan_ids(planner) if plan_id not in known]  # noqa: E731
    for index in range(10):
        leaving.call_async(paper_request(duration=3.0 + 0.1 * index))
    # closed once the planner holds all ten (a request still in the client's writer would go with it)
    assert wait_until(lambda: len(new()) == 10, PLANNING_TIMEOUT), planner.output()[-2000:]
    leaving.close()
    assert wait_until(lambda: all(finished(planner, plan_id) for plan_id in new()), PLANNING_TIMEOUT), planner.output()[-2000:]
    response = answer(client, paper_request())
    assert response.error_code == Response.SUCCESS, response.message


def test_checker_killed_and_restarted_while_the_planner_runs(nodes, client):
    _, status = checked_plan(client)
    assert status is not None and status.level == DiagnosticStatus.OK, status
    kill(nodes["checker_node"])
    response = answer(client, short_request())
    assert response.error_code == Response.SUCCESS, response.message  # the planner does not need the checker
    nodes["checker_node"] = start("checker_node")
    response, status = checked_plan(client)
    assert status is not None, "the restarted checker never judged a new plan"
    assert status.level == DiagnosticStatus.OK, status.message
    values = {pair.key: pair.value for pair in status.values}
    assert float(values["measured_peak_force"]) == pytest.approx(response.peak_base_force, rel=0.01)


def test_fake_arm_killed_and_restarted_while_the_planner_runs(nodes, client):
    """Without the arm an empty start is refused as stale (after joint_state_timeout); once it is back,
    an empty start plans from the state it publishes again (its configured initial positions)."""
    kill(nodes["fake_arm"])
    time.sleep(2 * JOINT_STATE_TIMEOUT)
    response = answer(client, short_request(start=None))
    assert response.error_code == Response.INVALID_START, response.message
    assert "stale" in response.message
    assert answer(client, short_request()).error_code == Response.SUCCESS  # explicit starts still plan
    since = time.monotonic()
    nodes["fake_arm"] = start("fake_arm")
    assert client.wait_for("joint_states", timeout=20.0, since=since) is not None
    # The arm is back at its initial positions (the paper start): a zero maneuver from there plans as soon
    # as the planner has rediscovered the arm (the client may have seen it first).
    zero = lambda: answer(client, short_request(start=None, goal=PAPER_Q_START))  # noqa: E731
    assert wait_until(lambda: zero().error_code == Response.SUCCESS, 10.0), "the planner never heard the restarted arm"
    response = zero()
    assert response.error_code == Response.SUCCESS, response.message
    np.testing.assert_allclose(response.trajectory.points[0].positions, client.received("joint_states")[-1].position, atol=1e-6)


def test_planner_killed_and_restarted_while_the_others_run(nodes, client):
    """The client, checker and fake arm keep running through a planner SIGKILL; the restarted planner is
    found by the same client, takes its empty start from the surviving fake arm, the surviving checker
    judges its plan and the surviving fake arm executes it."""
    kill(nodes["planner_node"])
    nodes["planner_node"] = start("planner_node")
    # wait_for_service resends its probe until one is answered: only the restarted planner can answer it, so
    # afterwards the client's requests reach the new server (one call, no resending: resent plans queue up
    # behind each other on a loaded machine and none is answered within a short attempt timeout).
    assert client.wait_for_service(30.0), "the restarted planner never answered a probe"
    assert answer(client, short_request(goal=PAPER_Q_START)).error_code == Response.SUCCESS
    response, status = checked_plan(client)
    assert status is not None, "the checker never judged a plan of the restarted planner"
    assert status.level == DiagnosticStatus.OK, status.message
    # the restarted planner hears the surviving arm (an empty start plans) ...
    zero = lambda: answer(client, short_request(start=None, goal=PAPER_Q_START))  # noqa: E731
    assert wait_until(lambda: zero().error_code == Response.SUCCESS, 10.0), "the restarted planner never heard the arm"
    # ... and the surviving fake arm executes a plan of the restarted planner (it may miss one while rediscovering it)
    arm = executed(client, short_request(start=None, goal=PAPER_Q_GOAL), PAPER_Q_GOAL)
    assert arm is not None, "the fake arm did not execute the restarted planner's plan"
    # ... and the restarted planner takes an empty start from the surviving arm, resting where it stopped
    # (after 10 more /joint_states: the planner's latest sample may lag the client's by one)
    time.sleep(0.1)
    response = answer(client, short_request(start=None, goal=PAPER_Q_START))
    assert response.error_code == Response.SUCCESS, response.message
    np.testing.assert_allclose(response.trajectory.points[0].positions, PAPER_Q_GOAL, atol=1e-6)
    assert nodes["checker_node"].running() and nodes["fake_arm"].running()
