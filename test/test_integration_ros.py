"""The three nodes as separate processes (resolved as `ros2 run` does), driven by a client over the ROS graph.

The nodes start once for the module, with the installed parameter files, and are stopped at the
end even when a test fails. The tests run in file order. Nothing moves the arm unless a request
asks for ``execute``: the paper maneuver is planned (the arm stays), then executed from the arm's
state (the arm ends at the goal), and the empty-start request begins where it stopped.
"""

import pathlib
import time

import numpy as np
import pytest
import rclpy
from diagnostic_msgs.msg import DiagnosticStatus
from peakforce_interfaces.srv import PlanManeuver
from visualization_msgs.msg import Marker

from peakforce_ros.cm_planner import CMProblem, PlannerOptions, ViaConstraint, plan
from peakforce_ros.demo import call_once_the_planner_sees_the_arm
from peakforce_ros.robot import RobotModel
from peakforce_ros.ros.client import SERVICE, TOPICS, PlannerClient, paper_request
from peakforce_ros.scenarios.paper import PAPER_CM_VIA, PAPER_DURATION, PAPER_Q_GOAL, PAPER_Q_START
from peakforce_ros.ros.checker_node import EXECUTED_STATUS, PLANNED_STATUS, stamp_key
from peakforce_ros.ros.messages import duration_to_seconds
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from ros_processes import started_nodes

REPO_ROOT = pathlib.Path(__file__).resolve().parents[1]
Response = PlanManeuver.Response
#: The plan's peak may exceed the CM-space optimum of the same problem by this much (joint mapping, 100 Hz output).
PEAK_TOLERANCE = 0.02
#: joint_state_timeout of the planner under test (s).
JOINT_STATE_TIMEOUT = 0.5


def params(name):
    return ["--ros-args", "--params-file", str(REPO_ROOT / "config" / name)]


@pytest.fixture(scope="module")
def nodes():
    # A short joint_state_timeout: an empty start fails unless /joint_states keeps flowing while planning.
    # A generous planning_timeout: the deliberately slow request must finish even on a loaded machine.
    yield from started_nodes({
        "planner_node": params("planner.yaml") + ["-p", f"joint_state_timeout:={JOINT_STATE_TIMEOUT}",
                                                  "-p", "planning_timeout:=120.0"],
        "checker_node": params("checker.yaml"),
        "fake_arm": params("fake_arm.yaml"),
    })


@pytest.fixture(scope="module")
def client(nodes):
    planner_client = PlannerClient("integration_client")
    try:
        assert planner_client.wait_for_service(30.0), "no /peakforce_planner/plan_maneuver"
        assert planner_client.wait_for("joint_states", timeout=20.0) is not None, "no /joint_states from the fake arm"
        # The planner itself hears the arm (its reader can match the arm's writer after this client's): an
        # empty start plans (a zero maneuver to where the arm starts, not executed).
        seen = call_once_the_planner_sees_the_arm(planner_client, paper_request(start=None, goal=PAPER_Q_START, cm_via=None), 60.0)
        assert seen.error_code == Response.SUCCESS, seen.message
        # The checker and the fake arm listen before the first plan is published (volatile topics drop
        # messages sent before a subscriber is discovered): this client and the checker, the fake arm.
        for key in ("trajectory", "base_wrench_profile", "execution", "controller"):
            assert planner_client.wait_for_subscribers(key, 2), f"nobody but this client subscribes {key}"
        # ... and the checker's verdicts reach this client: one on a zero maneuver (the arm stays) has arrived.
        assert planner_client.wait_for_checker(paper_request(goal=PAPER_Q_START, cm_via=None), PLANNED_STATUS, 60.0), \
            "no checker verdict on /diagnostics"
        yield planner_client
    finally:
        planner_client.close()
        for name, process in nodes.items():
            assert process.running(), f"{name} exited:\n{process.output()}"
            assert "Traceback" not in process.output(), f"{name}:\n{process.output()}"


@pytest.fixture(scope="module")
def robot():
    return RobotModel.paper_two_link()


def cm_optimum(robot, q_start, q_goal, duration, cm_via):
    """The CM-space optimum (N) of the same problem, computed directly with the CM planner (its default method)."""
    vias = () if cm_via is None else (ViaConstraint(position=cm_via),)
    problem = CMProblem(start=robot.cm_position(np.array(q_start)), goal=robot.cm_position(np.array(q_goal)),
                        duration=duration, vias=vias, mass=robot.total_mass)
    return plan(problem, PlannerOptions(method="exact")).peak_force


def arrays(trajectory):
    return (np.array([duration_to_seconds(p.time_from_start) for p in trajectory.points]),
            np.array([p.positions for p in trajectory.points]), np.array([p.velocities for p in trajectory.points]),
            np.array([p.accelerations for p in trajectory.points]))


def assert_rest_to_rest(response, q_start, q_goal, duration):
    t, q, qd, _ = arrays(response.trajectory)
    assert t[0] == 0.0 and t[-1] == pytest.approx(duration, abs=1e-9)
    np.testing.assert_allclose(q[0], q_start, atol=1e-6)
    np.testing.assert_allclose(q[-1], q_goal, atol=1e-6)
    np.testing.assert_allclose(qd[0], 0.0, atol=1e-6)
    np.testing.assert_allclose(qd[-1], 0.0, atol=1e-6)


def assert_near_optimum(peak, optimum):
    assert optimum * (1.0 - 1e-3) <= peak <= optimum * (1.0 + PEAK_TOLERANCE), (peak, optimum)


@pytest.fixture(scope="module")
def paper_plan(client):
    """The paper's maneuver from the fake arm's configured start, with the paper's CM via; planned once."""
    since = time.monotonic()
    response = client.call(paper_request(), timeout=30.0)
    return since, response


def test_paper_maneuver_is_planned_near_the_cm_optimum(paper_plan, robot):
    _, response = paper_plan
    assert response.error_code == Response.SUCCESS, response.message
    assert_rest_to_rest(response, PAPER_Q_START, PAPER_Q_GOAL, PAPER_DURATION)
    optimum = cm_optimum(robot, PAPER_Q_START, PAPER_Q_GOAL, PAPER_DURATION, PAPER_CM_VIA)
    assert_near_optimum(response.peak_base_force, optimum)
    assert response.base_wrench.peak_force == pytest.approx(response.peak_base_force, rel=1e-9)
    assert len(response.via_times) == 1 and 0.0 < response.via_times[0] < PAPER_DURATION
    assert (response.cm_vias[0].position.x, response.cm_vias[0].position.y) == PAPER_CM_VIA
    assert response.method == "exact" and response.planning_time > 0.0
    # the paper's via is the caller's: the lower bound is the CM optimum through it for the whole duration
    assert response.strategy == "cm_optimal" and "(cm_optimal)" in response.message
    assert 0.0 < response.peak_force_lower_bound <= response.peak_base_force <= 1.01 * response.peak_force_lower_bound


def test_published_trajectory_and_profile_equal_the_response(client, paper_plan):
    since, response = paper_plan
    stamp = response.trajectory.header.stamp
    trajectory = client.wait_for("trajectory", lambda m: m.header.stamp == stamp, timeout=10.0, since=since)
    profile = client.wait_for("base_wrench_profile", lambda m: m.header.stamp == stamp, timeout=10.0, since=since)
    assert trajectory is not None and profile is not None
    assert trajectory == response.trajectory
    assert profile == response.base_wrench
    assert profile.header.frame_id == "base_link"
    markers = client.wait_for("markers", lambda m: m.markers and m.markers[0].header.stamp == stamp, timeout=10.0)
    assert markers is not None and markers.markers[0].action == Marker.DELETEALL
    namespaces = {m.ns for m in markers.markers[1:]}
    assert namespaces == {"cm_path", "cm_vias"}
    via = [m for m in markers.markers if m.ns == "cm_vias"][0]
    assert (via.pose.position.x, via.pose.position.y) == pytest.approx(PAPER_CM_VIA)


def taken(entity, take, timeout: float):
    """What ``take(entity.handle)`` returns once it has something (not None, nor a None header), or None after
    ``timeout`` s; for entities that no executor serves (their messages wait in the middleware until taken)."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        with entity.handle:
            item = take(entity.handle)
        if item is not None and item[0] is not None:
            return item
        time.sleep(0.005)
    return None


def test_the_response_leaves_the_planner_before_the_plan_topics(client):
    """On the wire, by the planner's own write times (DDS source timestamps, one clock): a plan's response is
    sent before its ~/trajectory, ~/base_wrench_profile and ~/markers messages, so a caller waits for none of them.

    A node of its own, spun by nobody: the response and the topic messages are taken from the middleware
    with their sample info. A request whose response or topics do not arrive (DDS still matching) is sent again."""
    context = rclpy.Context()
    rclpy.init(context=context)
    node = rclpy.create_node("wire_order_client", context=context)
    try:
        service = node.create_client(PlanManeuver, SERVICE)
        reliable = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
        latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
        subscriptions = {key: node.create_subscription(TOPICS[key][1], TOPICS[key][0], lambda msg: None,
                                                       latched if key == "markers" else reliable)
                         for key in ("trajectory", "base_wrench_profile", "markers")}
        stamp_of = {"trajectory": lambda m: m.header.stamp, "base_wrench_profile": lambda m: m.header.stamp,
                    "markers": lambda m: m.markers[0].header.stamp if m.markers else None}
        assert service.wait_for_service(timeout_sec=30.0)
        deadline = time.monotonic() + 60.0
        order = None
        while order is None and time.monotonic() < deadline:
            service.call_async(paper_request())
            answer = taken(service, lambda handle: handle.take_response(Response), 5.0)
            if answer is None:
                continue
            header, response = answer
            assert response.error_code == Response.SUCCESS, response.message
            sent = {}
            for key, subscription in subscriptions.items():
                while key not in sent:
                    message = taken(subscription, lambda handle: handle.take_message(TOPICS[key][1], False), 5.0)
                    if message is None:
                        break
                    if stamp_of[key](message[0]) == response.trajectory.header.stamp:
                        sent[key] = message[1]["source_timestamp"]
            if len(sent) == len(subscriptions):
                order = header.source_timestamp, sent
        assert order is not None, "no response with its three plan topics within 60 s"
        response_sent, topics_sent = order
        assert all(response_sent < stamp for stamp in topics_sent.values()), (response_sent, topics_sent)
    finally:
        node.destroy_node()
        rclpy.try_shutdown(context=context)


def test_checker_finds_the_planned_peak(client, paper_plan):
    since, response = paper_plan
    status = client.wait_for_status(PLANNED_STATUS, stamp_key(response.trajectory.header.stamp), timeout=20.0, since=since,
                                    plan_id=response.plan_id)
    assert status is not None, "no planned-trajectory verdict on /diagnostics"
    assert status.level == DiagnosticStatus.OK, status.message
    assert status.message.startswith("OK")
    values = {pair.key: pair.value for pair in status.values}
    assert float(values["measured_peak_force"]) == pytest.approx(response.peak_base_force, rel=0.01)
    assert float(values["planned_peak_force"]) == pytest.approx(response.peak_base_force, rel=1e-5)
    assert int(values["samples"]) >= 5000  # 1 kHz over 5 s


def test_a_plan_without_execute_moves_nothing(client, paper_plan):
    since, response = paper_plan
    assert response.error_code == Response.SUCCESS and not response.executed
    time.sleep(0.5)
    assert client.received("controller", since) == [] and client.received("execution", since) == []
    latest = client.received("joint_states")[-1]
    np.testing.assert_allclose(latest.position, PAPER_Q_START, atol=1e-12)
    assert not any(latest.velocity)


def test_an_execute_from_another_start_is_refused_and_nothing_moves(client):
    since = time.monotonic()
    response = client.call(paper_request(start=PAPER_Q_GOAL, goal=PAPER_Q_START, execute=True), timeout=30.0)
    assert response.error_code == Response.START_NOT_CURRENT, response.message
    assert not response.executed
    assert "execution refused" in response.message and "start_tolerance 0.01" in response.message and "'joint2'" in response.message
    time.sleep(0.5)
    assert client.received("controller", since) == []
    np.testing.assert_allclose(client.received("joint_states")[-1].position, PAPER_Q_START, atol=1e-12)


def test_the_fake_arm_refuses_a_trajectory_far_from_its_state_and_does_not_jump(client, paper_plan):
    """Sent straight to the controller topic (as any other node could): the arm logs, reports and stays."""
    from trajectory_msgs.msg import JointTrajectory

    from peakforce_ros.ros.fake_arm import REFUSED_STATUS

    _, response = paper_plan
    since = time.monotonic()
    elsewhere = JointTrajectory(joint_names=list(response.trajectory.joint_names), points=list(response.trajectory.points))
    for point in elsewhere.points:
        point.positions = [p + 0.5 for p in point.positions]
    publisher = client.node.create_publisher(JointTrajectory, TOPICS["controller"][0], 10)
    try:
        deadline = time.monotonic() + 10.0
        while publisher.get_subscription_count() < 1 and time.monotonic() < deadline:
            time.sleep(0.05)
        publisher.publish(elsewhere)
        status = client.wait_for_status(REFUSED_STATUS, timeout=10.0, since=since)
    finally:
        client.node.destroy_publisher(publisher)
    assert status is not None and status.level == DiagnosticStatus.ERROR
    assert "0.5 away" in status.message and "start_tolerance 0.01" in status.message
    # The refusal may come within one /joint_states period: the evidence that the arm stayed is every state
    # from the publication until one received half a second after the refusal (a moving arm would show by then).
    settled = time.monotonic() + 0.5
    assert client.wait_for("joint_states", timeout=10.0, since=settled) is not None, "no /joint_states after the refusal"
    states = client.received("joint_states", since)
    assert states and all(np.allclose(s.position, PAPER_Q_START, atol=1e-12) for s in states)


def test_execute_from_the_arm_state_moves_it_and_the_checker_verdict_is_ok(client):
    since = time.monotonic()
    response = client.call(paper_request(start=None, execute=True), timeout=30.0)
    assert response.error_code == Response.SUCCESS and response.executed, response.message
    assert response.plan_id and response.base_wrench.plan_id == response.plan_id
    command = client.wait_for("controller", timeout=10.0, since=since)
    assert command is not None and (command.header.stamp.sec, command.header.stamp.nanosec) == (0, 0)
    assert command.points == response.trajectory.points
    execution = client.wait_for("execution", lambda m: m.plan_id == response.plan_id, timeout=10.0, since=since)
    assert execution is not None and execution.controller_topic == "/joint_trajectory_controller/joint_trajectory"
    planned = client.wait_for_status(PLANNED_STATUS, plan_id=response.plan_id, timeout=20.0, since=since)
    assert planned is not None and planned.level == DiagnosticStatus.OK, planned and planned.message
    status = client.wait_for_status(EXECUTED_STATUS, plan_id=response.plan_id, timeout=PAPER_DURATION + 15.0, since=since)
    assert status is not None, "no executed-motion verdict on /diagnostics"
    assert status.level == DiagnosticStatus.OK, status.message
    values = {pair.key: pair.value for pair in status.values}
    assert float(values["measured_peak_force"]) == pytest.approx(response.peak_base_force, rel=0.05)
    latest = client.received("joint_states")[-1]
    np.testing.assert_allclose(latest.position, PAPER_Q_GOAL, atol=1e-6)
    np.testing.assert_allclose(latest.velocity, 0.0, atol=1e-9)


def test_joint_states_stay_fresh_while_a_long_plan_runs(client):
    """A slow request (paper method, 30 via samples of 200 time steps: seconds) runs while an empty-start request arrives a
    second later; its start is /joint_states from that moment (not older than joint_state_timeout), so
    the subscription kept being served during planning. The arm rests at the goal: a zero maneuver."""
    slow = paper_request()
    slow.method, slow.via_samples, slow.time_steps = "paper", 30, 200
    slow_future = client.call_async(slow)
    time.sleep(2 * JOINT_STATE_TIMEOUT)
    arm = client.received("joint_states")[-1]
    zero = client.call(paper_request(start=None, goal=tuple(arm.position), cm_via=None), timeout=30.0)
    assert not slow_future.done(), f"the slow request should still be planning: {slow_future.result()}"
    assert zero.error_code == Response.SUCCESS, zero.message
    assert_rest_to_rest(zero, arm.position, arm.position, PAPER_DURATION)
    assert zero.peak_base_force < 1e-9
    slow_response = client.wait_all([slow_future], timeout=120.0)[0]
    assert slow_response.error_code == Response.SUCCESS, slow_response.message
    assert slow_response.method == "paper" and slow_response.discretisation == "zoh"


def test_empty_start_is_the_fake_arm_state(client, robot):
    """The arm rests at the paper's goal (only the executed plan moved it): plan back from there without a via."""
    arm = client.received("joint_states")[-1]
    assert not any(arm.velocity)
    np.testing.assert_allclose(arm.position, PAPER_Q_GOAL, atol=1e-6)
    response = client.call(paper_request(start=None, goal=PAPER_Q_START, cm_via=None), timeout=30.0)
    assert response.error_code == Response.SUCCESS, response.message
    assert_rest_to_rest(response, arm.position, PAPER_Q_START, PAPER_DURATION)
    optimum = cm_optimum(robot, arm.position, PAPER_Q_START, PAPER_DURATION, None)
    # Without a via the optimum is known in closed form: 4 m |dc| / T^2.
    dc = robot.cm_position(np.array(PAPER_Q_START)) - robot.cm_position(np.array(arm.position))
    assert optimum == pytest.approx(4 * robot.total_mass * np.linalg.norm(dc) / PAPER_DURATION**2, rel=1e-4)
    assert_near_optimum(response.peak_base_force, optimum)


def test_ten_concurrent_requests_each_get_their_own_answer(client, robot):
    durations = [3.0 + 0.5 * k for k in range(10)]
    futures = [client.call_async(paper_request(duration=d)) for d in durations]
    responses = client.wait_all(futures, timeout=60.0)
    for duration, response in zip(durations, responses):
        assert response.error_code == Response.SUCCESS, (duration, response.message)
        assert duration_to_seconds(response.planned_duration) == pytest.approx(duration)
        assert_rest_to_rest(response, PAPER_Q_START, PAPER_Q_GOAL, duration)
        optimum = cm_optimum(robot, PAPER_Q_START, PAPER_Q_GOAL, duration, PAPER_CM_VIA)
        assert_near_optimum(response.peak_base_force, optimum)


def test_obstacle_box_gives_a_collision_free_plan_near_the_optimum_of_its_vias(client, robot):
    """The paper's table as a box (vias derived by the robot layer instead of the paper's CM via)."""
    from geometry_msgs.msg import Point, Quaternion, Vector3
    from peakforce_interfaces.msg import ObstacleBox as ObstacleBoxMsg

    from peakforce_ros.robot import CollisionChecker, ObstacleBox, quintic_resample
    from peakforce_ros.ros.messages import via_from_msg

    request = paper_request(cm_via=None)
    table = ObstacleBoxMsg(id="table", size=Vector3(x=2.8, y=2.0, z=1.0))
    table.pose.position = Point(x=7.6, y=-1.0, z=0.0)
    table.pose.orientation = Quaternion(w=1.0)
    request.obstacles = [table]
    since = time.monotonic()
    response = client.call(request, timeout=30.0)
    assert response.error_code == Response.SUCCESS, response.message
    assert_rest_to_rest(response, PAPER_Q_START, PAPER_Q_GOAL, PAPER_DURATION)
    assert len(response.cm_vias) >= 1  # derived from the box
    vias = tuple(via_from_msg(v, robot) for v in response.cm_vias)
    problem = CMProblem(start=robot.cm_position(np.array(PAPER_Q_START)), goal=robot.cm_position(np.array(PAPER_Q_GOAL)),
                        duration=PAPER_DURATION, vias=vias, mass=robot.total_mass)
    assert_near_optimum(response.peak_base_force, plan(problem, PlannerOptions(method="exact")).peak_force)
    # Without the box the straight CM motion sweeps link 2 through the table; with it, no sample at 1 kHz touches it.
    box = ObstacleBox("table", (7.6, -1.0, 0.0), (0.0, 0.0, 0.0, 1.0), (2.8, 2.0, 1.0)).validated(robot)
    checker = CollisionChecker(robot, [box], 0.0)
    _, q_fine, _, _ = quintic_resample(*arrays(response.trajectory), 1000.0)
    assert not any(checker.in_collision(q) for q in q_fine)
    unaware = client.call(paper_request(cm_via=None), timeout=30.0)
    assert unaware.error_code == Response.SUCCESS, unaware.message
    _, q_unaware, _, _ = quintic_resample(*arrays(unaware.trajectory), 1000.0)
    assert any(checker.in_collision(q) for q in q_unaware)
    markers = client.wait_for("markers", lambda m: m.markers and m.markers[0].header.stamp == response.trajectory.header.stamp,
                              timeout=10.0, since=since)
    cubes = [m for m in markers.markers if m.ns == "obstacles"]
    assert len(cubes) == 1 and (cubes[0].pose.position.x, cubes[0].scale.x) == (7.6, 2.8)
