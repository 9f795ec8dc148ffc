"""The planner never falls over on bad input or load: a real planner_node process, called over the ROS graph.

One planner process for the module (installed config/planner.yaml, joint_state_timeout 0.5 s), no
fake arm: the test client publishes /joint_states itself when a case needs them. Every request
must get a response within the planning timeout, with the right PlanManeuver error code and a
message naming the problem and the offending value; the planner must still be running, without
a traceback in its log, at the end of the module.
"""

import math
import pathlib
import threading
import time

import numpy as np
import pytest
from builtin_interfaces.msg import Duration
from geometry_msgs.msg import Point, Quaternion, Vector3
from peakforce_interfaces.msg import ObstacleBox
from peakforce_interfaces.srv import PlanManeuver
from rcl_interfaces.msg import Parameter as ParameterMsg
from rcl_interfaces.msg import ParameterType, ParameterValue
from rcl_interfaces.srv import GetParameters, SetParameters
from sensor_msgs.msg import JointState

from peakforce_ros.ros.client import PlannerClient, joint_state, paper_request
from peakforce_ros.scenarios.paper import PAPER_Q_GOAL, PAPER_Q_START
from ros_processes import NodeProcess, wait_until

REPO_ROOT = pathlib.Path(__file__).resolve().parents[1]
Response = PlanManeuver.Response
CODE_NAMES = {getattr(Response, n): n for n in dir(Response) if n.isupper() and isinstance(getattr(Response, n), int)}
#: planning_timeout of config/planner.yaml (s): every answer must arrive within it.
PLANNING_TIMEOUT = 10.0
#: Round-trip allowance beyond planning_timeout for the middleware and a loaded 2-core machine (s).
TRANSPORT_MARGIN = 2.0
#: joint_state_timeout given to the planner under test (s).
JOINT_STATE_TIMEOUT = 0.5
#: Paper arm geometry (config/urdf/two_link.urdf): link length (m).
LINK = 4.0


@pytest.fixture(scope="module")
def planner():
    process = NodeProcess(
        "planner_node",
        ["--ros-args", "--params-file", str(REPO_ROOT / "config" / "planner.yaml"), "-p", f"joint_state_timeout:={JOINT_STATE_TIMEOUT}"],
    )
    try:
        assert process.wait_for_output("ready", timeout=60), f"planner_node did not start:\n{process.output()}"
        yield process
    finally:
        process.stop()


@pytest.fixture(scope="module")
def client(planner):
    planner_client = PlannerClient("robustness_client", topics=())
    try:
        assert planner_client.wait_for_service(30.0), "no /peakforce_planner/plan_maneuver"
        yield planner_client
    finally:
        planner_client.close()
        assert planner.running(), f"planner_node exited:\n{planner.output()}"
        assert "Traceback" not in planner.output(), planner.output()
        assert "internal error" not in planner.output(), planner.output()


def answer(client, request) -> PlanManeuver.Response:
    """The response to ``request``; it must arrive within the planning timeout and carry a known code and a message."""
    response = client.call(request, timeout=PLANNING_TIMEOUT + TRANSPORT_MARGIN)
    assert response.error_code in CODE_NAMES, response.error_code
    assert response.message
    return response


def assert_refused(response, code: int, *fragments: str) -> None:
    assert response.error_code == code, (CODE_NAMES[response.error_code], response.message)
    for fragment in fragments:
        assert fragment in response.message, (fragment, response.message)


def vm_kib(pid: int, field: str) -> int:
    """A /proc/<pid>/status memory field (VmRSS, VmHWM) in KiB."""
    for line in pathlib.Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith(field + ":"):
            return int(line.split()[1])
    raise KeyError(field)


def box(box_id="box", size=(0.5, 0.5, 0.5), center=(20.0, 20.0, 0.0), quaternion=(0.0, 0.0, 0.0, 1.0), frame="") -> ObstacleBox:
    msg = ObstacleBox(id=box_id, size=Vector3(x=float(size[0]), y=float(size[1]), z=float(size[2])))
    msg.pose.position = Point(x=float(center[0]), y=float(center[1]), z=float(center[2]))
    msg.pose.orientation = Quaternion(x=float(quaternion[0]), y=float(quaternion[1]), z=float(quaternion[2]), w=float(quaternion[3]))
    msg.header.frame_id = frame
    return msg


def link2_middle(q) -> tuple:
    """Middle of link 2 of the paper arm at configuration q (m, base frame)."""
    q1, q2 = q
    elbow = LINK * np.array([math.cos(q1), math.sin(q1)])
    middle = elbow + 0.5 * LINK * np.array([math.cos(q1 + q2), math.sin(q1 + q2)])
    return float(middle[0]), float(middle[1]), 0.0


# ---------------------------------------------------------------------------------------- joint states


def test_empty_start_when_no_joint_states_ever_arrived(client):
    """Runs first: no node in this domain has published /joint_states yet."""
    assert_refused(answer(client, paper_request(start=None)), Response.INVALID_START, "no /joint_states")


def _state_case(role, names=None, positions=None, velocities=None):
    request = paper_request()
    state = request.start if role == "start" else request.goal
    if names is not None:
        state.name = names
    if positions is not None:
        state.position = positions
    if velocities is not None:
        state.velocity = velocities
    return request


JOINT_STATE_CASES = [
    # (id, names, positions, velocities, fragments the message must contain)
    ("unknown_name", ["joint1", "elbow"], None, None, ["'elbow'", "not a joint"]),
    ("missing_joint", ["joint1"], [0.3], None, ["missing", "'joint2'"]),
    ("duplicated_name", ["joint1", "joint1"], None, None, ["'joint1'", "more than once"]),
    ("fewer_positions", None, [0.3], None, ["2 joint names but 1 positions"]),
    ("more_positions", None, [0.3, -1.0, 0.2], None, ["2 joint names but 3 positions"]),
    ("nan_position", None, [float("nan"), -1.0], None, ["'joint1'", "not finite", "nan"]),
    ("inf_position", None, [0.3, float("inf")], None, ["'joint2'", "not finite", "inf"]),
    ("outside_limits", None, [0.3, -4.0], None, ["'joint2'", "outside its limit", "-4"]),
    ("nonzero_velocity", None, None, [0.0, 0.3], ["'joint2'", "velocity must be zero", "0.3"]),
    ("velocity_length", None, None, [0.0], ["1 velocities"]),
]


@pytest.mark.parametrize("role", ["start", "goal"])
@pytest.mark.parametrize("case_id, names, positions, velocities, fragments", JOINT_STATE_CASES, ids=[c[0] for c in JOINT_STATE_CASES])
def test_malformed_joint_states_are_refused(client, role, case_id, names, positions, velocities, fragments):
    response = answer(client, _state_case(role, names, positions, velocities))
    code = Response.INVALID_START if role == "start" else Response.INVALID_GOAL
    assert_refused(response, code, role, *fragments)


def test_empty_start_uses_fresh_joint_states_and_refuses_stale_ones(client):
    """The client publishes the paper start at 50 Hz: an empty start plans from it. Once publishing stops,
    an empty start is refused as stale after joint_state_timeout, naming the age and the timeout."""
    publisher = client.node.create_publisher(JointState, "/joint_states", 10)
    stop = threading.Event()

    def publish():
        while not stop.is_set():
            publisher.publish(joint_state(["joint2", "joint1"], [PAPER_Q_START[1], PAPER_Q_START[0]]))
            time.sleep(0.02)

    thread = threading.Thread(target=publish, daemon=True)
    thread.start()
    try:
        deadline = time.monotonic() + 10.0
        while True:  # until discovery has connected the publisher to the planner
            response = answer(client, paper_request(start=None))
            if response.error_code == Response.SUCCESS or time.monotonic() > deadline:
                break
            time.sleep(0.1)
        assert response.error_code == Response.SUCCESS, response.message
        np.testing.assert_allclose(response.trajectory.points[0].positions, PAPER_Q_START, atol=1e-9)
    finally:
        stop.set()
        thread.join()
    time.sleep(2 * JOINT_STATE_TIMEOUT)
    response = answer(client, paper_request(start=None))
    assert_refused(response, Response.INVALID_START, "stale", f"joint_state_timeout {JOINT_STATE_TIMEOUT:g} s")
    client.node.destroy_publisher(publisher)


# ---------------------------------------------------------------------------------------- goals


def test_goal_on_the_other_elbow_branch_with_a_cm_via_is_unreachable(client):
    # without CM vias the re-timed joint line plans it; the caller's CM via leaves only the CM-optimal strategy
    goal = (PAPER_Q_GOAL[0], -PAPER_Q_GOAL[1])
    response = answer(client, paper_request(goal=goal))
    assert_refused(response, Response.GOAL_UNREACHABLE, "elbow branches", str(round(goal[1], 6)), "CM vias")


def test_cm_via_outside_the_reach_is_unreachable(client):
    response = answer(client, paper_request(cm_via=(3.9, 1.3)))
    assert_refused(response, Response.GOAL_UNREACHABLE, "reachable annulus", "|c| =")


def test_goal_equal_to_the_start_is_a_zero_maneuver_with_zero_force(client):
    response = answer(client, paper_request(goal=PAPER_Q_START, cm_via=None))
    assert response.error_code == Response.SUCCESS, response.message
    positions = np.array([p.positions for p in response.trajectory.points])
    np.testing.assert_allclose(positions, np.tile(PAPER_Q_START, (len(positions), 1)), atol=1e-12)
    assert response.peak_base_force == 0.0 and response.base_wrench.peak_force == 0.0
    assert len(positions) >= 2


def test_goal_in_collision_is_refused_naming_the_box(client):
    middle = link2_middle(PAPER_Q_GOAL)
    assert math.dist(middle[:2], link2_middle(PAPER_Q_START)[:2]) > 2.0  # the start is clear of it
    request = paper_request(cm_via=None)
    request.obstacles = [box("shelf", (0.3, 0.3, 0.3), middle)]
    assert_refused(answer(client, request), Response.GOAL_IN_COLLISION, "goal configuration", "'shelf'", "0.5641")


# ---------------------------------------------------------------------------------------- obstacles

OBSTACLE_CASES = [
    ("zero_size", dict(size=(0.0, 0.5, 0.5)), ["size", "> 0", "0.0, 0.5, 0.5"]),
    ("negative_size", dict(size=(0.5, -1.0, 0.5)), ["size", "-1.0"]),
    ("nan_size", dict(size=(0.5, 0.5, float("nan"))), ["size", "nan"]),
    ("nan_center", dict(center=(float("nan"), 1.0, 0.0)), ["center", "nan"]),
    ("non_unit_quaternion", dict(quaternion=(0.0, 0.0, 0.0, 2.0)), ["unit length", "norm 2"]),
    ("zero_quaternion", dict(quaternion=(0.0, 0.0, 0.0, 0.0)), ["unit length", "norm 0"]),
    ("nan_quaternion", dict(quaternion=(0.0, 0.0, float("nan"), 1.0)), ["quaternion", "nan"]),
    ("unknown_frame", dict(frame="world"), ["'world'", "unknown", "'base_link'"]),
]


@pytest.mark.parametrize("case_id, fields, fragments", OBSTACLE_CASES, ids=[c[0] for c in OBSTACLE_CASES])
def test_invalid_obstacle_boxes_are_refused(client, case_id, fields, fragments):
    request = paper_request(cm_via=None)
    request.obstacles = [box("good", center=(-20.0, 0.0, 0.0)), box("bad", **fields)]
    assert_refused(answer(client, request), Response.INVALID_OBSTACLE, "'bad'", *fragments)


def test_duplicate_obstacle_ids_are_refused(client):
    request = paper_request(cm_via=None)
    request.obstacles = [box("crate", center=(-20.0, 0.0, 0.0)), box("crate", center=(20.0, 0.0, 0.0))]
    assert_refused(answer(client, request), Response.INVALID_OBSTACLE, "'crate'", "more than once")


def test_hundreds_of_boxes_are_answered_within_the_timeout(client):
    """300 small boxes on a grid far outside the arm's 8 m reach: the plan is the box-free one."""
    request = paper_request(cm_via=None)
    request.obstacles = [box(f"b{k}", (0.2, 0.2, 0.2), (12.0 + k % 20, -10.0 + k // 20, 0.0)) for k in range(300)]
    response = answer(client, request)
    assert response.error_code == Response.SUCCESS, response.message
    assert response.planning_time < PLANNING_TIMEOUT
    free = answer(client, paper_request(cm_via=None))
    assert response.peak_base_force == pytest.approx(free.peak_base_force, rel=1e-9)


def test_a_box_containing_the_base_puts_the_start_in_collision(client):
    request = paper_request(cm_via=None)
    request.obstacles = [box("pedestal", (1.0, 1.0, 1.0), (0.0, 0.0, 0.0))]
    assert_refused(answer(client, request), Response.START_IN_COLLISION, "start configuration", "'pedestal'", "0.2389")


# ---------------------------------------------------------------------------------------- duration

DURATION_CASES = [
    ("zero", Duration(sec=0, nanosec=0), ["duration must be > 0 s", "0.0"]),
    ("negative", Duration(sec=-5, nanosec=0), ["duration must be > 0 s", "-5.0"]),
    ("one_nanosecond", Duration(sec=0, nanosec=1), ["too short", "1e-09 s", "100"]),
    ("68_years", Duration(sec=2**31 - 1, nanosec=0), ["2.14748e+09 s", "more than 20000"]),
]


@pytest.mark.parametrize("case_id, duration, fragments", DURATION_CASES, ids=[c[0] for c in DURATION_CASES])
def test_absurd_durations_are_refused(client, case_id, duration, fragments):
    request = paper_request()
    request.duration = duration
    assert_refused(answer(client, request), Response.INVALID_REQUEST, *fragments)


@pytest.mark.parametrize("limit, text", [(0.0, "0.0"), (-1.0, "-1.0"), (float("nan"), "nan"), (float("inf"), "inf")])
def test_minimum_time_needs_a_positive_force_limit(client, limit, text):
    request = paper_request()
    request.minimum_time, request.peak_force_limit = True, limit
    assert_refused(answer(client, request), Response.INVALID_REQUEST, "peak_force_limit", text)


# ---------------------------------------------------------------------------------------- options

OPTION_CASES = [
    ("method", "simplex", ["method must be one of", "'simplex'"]),
    ("circle_segments", 0, ["circle_segments must be in 1..64", "got 0"]),
    ("circle_segments", 10**6, ["circle_segments must be in 1..64", "got 1000000"]),
    ("time_steps", 1, ["time_steps must be in 4..5000", "got 1"]),
    ("time_steps", 10**7, ["time_steps must be in 4..5000", "got 10000000"]),
    ("via_samples", 10**6, ["via_samples must be in 1..1000", "got 1000000"]),
]


def test_out_of_range_options_are_refused_at_once_without_allocating(client, planner):
    """Each refusal names the allowed range and the value. Planned at 10^7 time steps or 10^6 segments,
    the transcription would need gigabytes: the planner's peak resident memory (VmHWM) must not grow
    by more than 20 MiB over all of them (it is about 170 MiB; one real 10^7-step transcription
    is over 1 GiB), and each refusal comes back in well under the planning timeout."""
    answer(client, paper_request())  # planner warmed up: modules imported, solver set up
    peak_before = vm_kib(planner.process.pid, "VmHWM")
    for field, value, fragments in OPTION_CASES:
        request = paper_request()
        setattr(request, field, value)
        started = time.monotonic()
        response = answer(client, request)
        assert time.monotonic() - started < PLANNING_TIMEOUT / 5, (field, value)
        assert_refused(response, Response.INVALID_REQUEST, *fragments)
    assert vm_kib(planner.process.pid, "VmHWM") - peak_before < 20 * 1024


def test_options_at_their_limits_are_accepted(client):
    """The ranges are not narrower than they say: 1 and 64 segments, 4 time steps and 1 via sample plan."""
    for field, value, method in (("circle_segments", 1, "lp"), ("circle_segments", 64, "lp"), ("time_steps", 4, "exact"), ("via_samples", 1, "exact")):
        request = paper_request()
        request.method = method
        setattr(request, field, value)
        response = answer(client, request)
        assert response.error_code == Response.SUCCESS, (field, value, response.message)


# ---------------------------------------------------------------------------------------- parameters


def _parameter_value(value) -> ParameterValue:
    if isinstance(value, bool):
        return ParameterValue(type=ParameterType.PARAMETER_BOOL, bool_value=value)
    if isinstance(value, int):
        return ParameterValue(type=ParameterType.PARAMETER_INTEGER, integer_value=value)
    if isinstance(value, float):
        return ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=value)
    if isinstance(value, str):
        return ParameterValue(type=ParameterType.PARAMETER_STRING, string_value=value)
    return ParameterValue(type=ParameterType.PARAMETER_DOUBLE_ARRAY, double_array_value=[float(v) for v in value])


def _plain(value: ParameterValue):
    return {
        ParameterType.PARAMETER_BOOL: value.bool_value, ParameterType.PARAMETER_INTEGER: value.integer_value,
        ParameterType.PARAMETER_DOUBLE: value.double_value, ParameterType.PARAMETER_STRING: value.string_value,
        ParameterType.PARAMETER_DOUBLE_ARRAY: list(value.double_array_value),
    }[value.type]


@pytest.fixture(scope="module")
def parameter_clients(client):
    set_client = client.node.create_client(SetParameters, "/peakforce_planner/set_parameters")
    get_client = client.node.create_client(GetParameters, "/peakforce_planner/get_parameters")
    assert set_client.wait_for_service(timeout_sec=20.0) and get_client.wait_for_service(timeout_sec=20.0)
    return set_client, get_client


def _call(ros_client, request, timeout=10.0):
    future = ros_client.call_async(request)
    deadline = time.monotonic() + timeout
    while not future.done():
        assert time.monotonic() < deadline, f"no answer from {ros_client.srv_name}"
        time.sleep(0.01)
    return future.result()


def set_parameter(parameter_clients, name, value):
    result = _call(parameter_clients[0], SetParameters.Request(parameters=[ParameterMsg(name=name, value=_parameter_value(value))]))
    return result.results[0]


def get_parameter(parameter_clients, name):
    return _plain(_call(parameter_clients[1], GetParameters.Request(names=[name])).values[0])


PARAMETER_CASES = [
    ("method", "simplex", ["method", "'simplex'"]),
    ("circle_segments", 0, ["circle_segments", "0"]),
    ("circle_segments", 10**6, ["circle_segments", "1000000"]),
    ("time_steps", 3, ["time_steps", "4..5000", "3"]),
    ("time_steps", 10**7, ["time_steps", "10000000"]),
    ("via_samples", -1, ["via_samples", "-1"]),
    ("planning_timeout", -1.0, ["planning_timeout", "-1.0"]),
    ("planning_timeout", float("nan"), ["planning_timeout", "nan"]),
    ("output_rate", 0.0, ["output_rate", "0.0"]),
    ("collision_margin", float("inf"), ["collision_margin", "inf"]),
    ("gravity", [0.0, -9.81], ["gravity", "3 components", "2"]),
    ("gravity", [0.0, float("nan"), 0.0], ["gravity", "nan"]),
    ("joint_state_timeout", 0.0, ["joint_state_timeout", "0.0"]),
    ("method", 3, []),  # wrong type: refused by rclpy (the declared type is string)
    ("max_concurrent_plans", 4, ["read-only"]),
]


@pytest.mark.parametrize("name, value, fragments", PARAMETER_CASES, ids=[f"{c[0]}={c[1]}" for c in PARAMETER_CASES])
def test_invalid_parameters_are_refused_with_a_reason_and_the_old_value_is_kept(parameter_clients, name, value, fragments):
    before = get_parameter(parameter_clients, name)
    result = set_parameter(parameter_clients, name, value)
    assert not result.successful
    assert result.reason
    for fragment in fragments:
        assert fragment in result.reason, (fragment, result.reason)
    assert get_parameter(parameter_clients, name) == before


def test_a_valid_parameter_change_takes_effect_and_the_planner_still_plans(client, parameter_clients):
    assert set_parameter(parameter_clients, "method", "lp").successful
    try:
        assert get_parameter(parameter_clients, "method") == "lp"
        assert not set_parameter(parameter_clients, "method", "magic").successful
        response = answer(client, paper_request())
        assert response.error_code == Response.SUCCESS and response.method == "lp"
    finally:
        assert set_parameter(parameter_clients, "method", "exact").successful
    response = answer(client, paper_request())
    assert response.error_code == Response.SUCCESS and response.method == "exact"


def test_requests_that_overrun_the_timeout_do_not_block_the_ones_after_them(client, parameter_clients, planner):
    """With planning_timeout 2 s, two lp requests at 500 time steps x 64 segments (one LP of 128000 rows:
    about 11 s of HiGHS alone on this machine) occupy both planning workers. Both are answered TIMED_OUT,
    and the solver gives up too, inside its solve (the planner logs that each abandoned plan ended by its
    deadline or by the cancel that its answer sets, not by a finished solve): a valid request sent after
    them is planned, not TIMED_OUT in turn.

    Proved by events, not by a wall-clock bound: on a loaded machine an abandoned solve may end seconds
    after its limit while still ending by it."""
    assert set_parameter(parameter_clients, "planning_timeout", 2.0).successful
    try:
        heavy = paper_request()
        heavy.method, heavy.time_steps, heavy.circle_segments, heavy.via_samples = "lp", 500, 64, 1
        futures = [client.call_async(heavy) for _ in range(2)]
        heavy_responses = client.wait_all(futures, timeout=2 * (2.0 + TRANSPORT_MARGIN))
        for response in heavy_responses:
            assert_refused(response, Response.TIMED_OUT, "planning_timeout 2 s")
        # sent once both were answered TIMED_OUT: their solves are abandoned, the workers still busy
        light = client.call_async(paper_request())
        light_response = client.wait_all([light], timeout=6 * PLANNING_TIMEOUT)[0]
        assert light_response.error_code == Response.SUCCESS, light_response.message
        # Each abandoned solve is stopped inside its solver call: its plan id's last log line (answered by the
        # planner's timer first, "ended after its answer", or by the worker itself, "refused (TIMED_OUT)") names
        # the CM deadline or the cancel that the timer's answer sets.
        def ended_by_deadline(plan_id):
            return any(f"plan_maneuver {plan_id} " in line and ("CM planning passed its deadline" in line
                                                                or "planning was cancelled (during CM solver call" in line)
                       for line in planner.output().splitlines())

        assert wait_until(lambda: all(ended_by_deadline(r.plan_id) for r in heavy_responses), 6 * PLANNING_TIMEOUT), \
            planner.output()[-3000:]
    finally:
        assert set_parameter(parameter_clients, "planning_timeout", PLANNING_TIMEOUT).successful


# ---------------------------------------------------------------------------------------- load


def test_fifty_requests_from_five_clients_at_once_each_get_their_own_answer(planner, client):
    """Five client processes' worth of nodes (own contexts), 10 requests each, all sent before any answer.
    Every request has its own goal (joint1 in 0.30..0.79 rad) and duration: each response must end at
    its own request's goal and last its own duration."""
    clients = [PlannerClient(f"load_client_{k}", topics=()) for k in range(5)]
    try:
        for load_client in clients:
            assert load_client.wait_for_service(20.0)
            # One answered call each first: wait_for_service sees the server in the graph, not that this
            # client's request writer is matched to it yet (a request sent before that would be lost).
            assert load_client.call(paper_request(), timeout=20.0).error_code == Response.SUCCESS
        sent = []
        for index in range(50):
            load_client = clients[index % 5]
            goal = (0.30 + 0.01 * index, -0.9799)
            duration = 2.0 + 0.02 * index
            sent.append((goal, duration, load_client.call_async(paper_request(goal=goal, duration=duration, cm_via=None))))
        deadline = time.monotonic() + 60.0
        for goal, duration, future in sent:
            while not future.done():
                assert time.monotonic() < deadline, "not every request was answered within 60 s"
                time.sleep(0.01)
        for goal, duration, future in sent:
            response = future.result()
            assert response.error_code == Response.SUCCESS, (goal, response.message)
            points = response.trajectory.points
            np.testing.assert_allclose(points[0].positions, PAPER_Q_START, atol=1e-9)
            np.testing.assert_allclose(points[-1].positions, goal, atol=1e-9)
            assert points[-1].time_from_start.sec + 1e-9 * points[-1].time_from_start.nanosec == pytest.approx(duration)
    finally:
        for load_client in clients:
            load_client.close()
    assert planner.running()


def test_resident_memory_stays_flat_over_a_thousand_requests(planner, client):
    """1000 sequential requests (every 10th a valid 2 s maneuver of 200 points, the others refused) after
    200 warm-up requests; VmRSS of the planner may grow by at most 5 MiB. Measured on this machine: about
    +1.3 MiB over the first 1000 after warm-up (allocator pools settling), +0.2 MiB over each further 1000.
    A leak of one refused request's message (~1 KiB) or of the valid responses (~100 KiB each) would exceed it."""
    valid = paper_request(cm_via=None, duration=2.0)
    refused = paper_request()
    refused.method = "simplex"

    def run(count):
        for index in range(count):
            response = client.call(valid if index % 10 == 0 else refused, timeout=PLANNING_TIMEOUT + TRANSPORT_MARGIN)
            assert response.error_code == (Response.SUCCESS if index % 10 == 0 else Response.INVALID_REQUEST), response.message

    run(200)
    before = vm_kib(planner.process.pid, "VmRSS")
    run(1000)
    after = vm_kib(planner.process.pid, "VmRSS")
    print(f"planner VmRSS before {before} KiB, after 1000 requests {after} KiB (+{after - before} KiB)")
    assert after - before < 5 * 1024, (before, after)
