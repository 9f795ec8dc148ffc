"""Requests, messages, responses, markers and diagnostics of the ROS layer, on plain message objects (no ROS graph)."""

import inspect
import math
from types import SimpleNamespace

import numpy as np
import pytest
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticStatus
from geometry_msgs.msg import Point, Quaternion, Vector3
from peakforce_interfaces.msg import CMViaConstraint
from peakforce_interfaces.msg import ObstacleBox as ObstacleBoxMsg
from peakforce_interfaces.srv import PlanManeuver
from sensor_msgs.msg import JointState
from visualization_msgs.msg import Marker

from peakforce_ros import errors
from peakforce_ros.robot import RobotModel, base_wrench, quintic_resample
from peakforce_ros.ros import diagnostics, error_codes, messages, parameters, requests, responses
from peakforce_ros.ros.markers import plan_markers
from peakforce_ros.ros.client import paper_request
from peakforce_ros.scenarios.paper import PAPER_Q_GOAL, PAPER_Q_START

Response = PlanManeuver.Response


@pytest.fixture(scope="module")
def robot():
    return RobotModel.paper_two_link()


def joint_state(names, positions, velocities=()):
    msg = JointState()
    msg.name = list(names)
    msg.position = [float(p) for p in positions]
    msg.velocity = [float(v) for v in velocities]
    return msg


def box_msg(box_id="table", center=(3.0, 1.0, 0.0), quaternion=(0.0, 0.0, 0.0, 1.0), size=(1.0, 0.5, 0.4), frame=""):
    msg = ObstacleBoxMsg(id=box_id)
    msg.header.frame_id = frame
    msg.pose.position = Point(x=center[0], y=center[1], z=center[2])
    msg.pose.orientation = Quaternion(x=quaternion[0], y=quaternion[1], z=quaternion[2], w=quaternion[3])
    msg.size = Vector3(x=size[0], y=size[1], z=size[2])
    return msg


def code_of(excinfo) -> int:
    return error_codes.error_code(excinfo.value)


# ------------------------------------------------------------------------------------------ time


@pytest.mark.parametrize("seconds, sec, nanosec", [(5.0, 5, 0), (1.25, 1, 250_000_000), (-0.5, -1, 500_000_000), (1e-9, 0, 1)])
def test_duration_round_trip(seconds, sec, nanosec):
    msg = messages.seconds_to_duration(seconds)
    assert (msg.sec, msg.nanosec) == (sec, nanosec)
    assert messages.duration_to_seconds(msg) == pytest.approx(seconds, abs=1e-12)


# ------------------------------------------------------------------------------------------ joint states


def test_joint_state_is_reordered_into_the_robot_joint_order(robot):
    q = requests.joint_state_vector(robot, joint_state(["joint2", "joint1"], [-2.2374, 0.2389]), "start")
    np.testing.assert_allclose(q, [0.2389, -2.2374])


@pytest.mark.parametrize(
    "names, positions, velocities, fragment",
    [
        (["joint1", "elbow"], [0.1, 0.2], [], "elbow"),
        (["joint1"], [0.1], [], "missing"),
        (["joint1", "joint1", "joint2"], [0.1, 0.1, 0.2], [], "more than once"),
        (["joint1", "joint2"], [0.1], [], "positions"),
        (["joint1", "joint2"], [0.1, float("nan")], [], "joint2"),
        (["joint1", "joint2"], [0.1, 4.0], [], "joint2"),
        (["joint1", "joint2"], [0.1, 0.2], [0.0, 0.5], "velocity"),
    ],
)
def test_malformed_joint_states_map_to_invalid_start_and_invalid_goal(robot, names, positions, velocities, fragment):
    for role, code in (("start", Response.INVALID_START), ("goal", Response.INVALID_GOAL)):
        with pytest.raises(errors.PeakforceError) as excinfo:
            requests.joint_state_vector(robot, joint_state(names, positions, velocities), role)
        assert code_of(excinfo) == code
        assert fragment in str(excinfo.value)


def test_joint_states_of_other_joints_are_dropped_for_an_empty_start(robot):
    msg = joint_state(["gripper", "joint2", "joint1"], [0.04, -2.2, 0.2], [0.0, 0.0, 0.0])
    selected = requests.select_robot_joints(msg, robot.joint_names)
    assert list(selected.name) == ["joint2", "joint1"]
    np.testing.assert_allclose(requests.joint_state_vector(robot, selected, "start"), [0.2, -2.2])
    with pytest.raises(errors.InvalidStartError, match="malformed"):
        requests.select_robot_joints(joint_state(["joint1", "joint2"], [0.2]), robot.joint_names)


# ------------------------------------------------------------------------------------------ duration


def test_request_duration_is_validated():
    assert requests.request_duration(paper_request(), 100.0) == pytest.approx(5.0)
    for seconds in (0.0, -1.0):
        request = paper_request(duration=seconds)
        with pytest.raises(errors.InvalidRequestError, match="duration must be > 0") as excinfo:
            requests.request_duration(request, 100.0)
        assert code_of(excinfo) == Response.INVALID_REQUEST
    with pytest.raises(errors.InvalidRequestError, match="trajectory points"):
        requests.request_duration(paper_request(duration=1e6), 100.0)
    with pytest.raises(errors.InvalidRequestError, match="20001 trajectory points"):
        requests.request_duration(paper_request(duration=200.01), 100.0)
    assert requests.request_duration(paper_request(duration=200.0), 100.0) == 200.0


@pytest.mark.parametrize("limit", [0.0, -3.0, float("nan"), float("inf")])
def test_minimum_time_needs_a_positive_force_limit(limit):
    request = paper_request()
    request.minimum_time = True
    request.peak_force_limit = limit
    with pytest.raises(errors.InvalidRequestError, match="peak_force_limit"):
        requests.request_duration(request, 100.0)


@pytest.mark.parametrize("limit", [2.0, -1.0, float("nan")])
def test_a_force_limit_without_minimum_time_is_refused_not_ignored(limit):
    """A fixed-duration plan does not keep peak_force_limit: given alone it is refused, naming the value."""
    request = paper_request()
    request.peak_force_limit = limit
    with pytest.raises(errors.InvalidRequestError, match="peak_force_limit is used only with minimum_time") as excinfo:
        requests.request_duration(request, 100.0)
    assert repr(limit) in str(excinfo.value) and code_of(excinfo) == Response.INVALID_REQUEST


# ------------------------------------------------------------------------------------------ obstacles


def test_obstacle_box_from_message(robot):
    box = requests.obstacle_from_msg(box_msg(frame="base_link"), 0, robot.base_frame, robot)
    assert box.id == "table"
    np.testing.assert_allclose(box.center, [3.0, 1.0, 0.0])
    np.testing.assert_allclose(box.size, [1.0, 0.5, 0.4])
    np.testing.assert_allclose(box.quaternion, [0.0, 0.0, 0.0, 1.0])
    assert requests.obstacle_from_msg(box_msg(box_id=""), 3, robot.base_frame, robot).id == "box_3"


@pytest.mark.parametrize(
    "kwargs, fragment",
    [
        ({"frame": "world"}, "'world'"),
        ({"size": (0.0, 1.0, 1.0)}, "size"),
        ({"size": (1.0, -1.0, 1.0)}, "size"),
        ({"size": (1.0, float("nan"), 1.0)}, "size"),
        ({"quaternion": (0.0, 0.0, 0.0, 0.0)}, "quaternion"),
        ({"quaternion": (0.0, 0.0, 1.0, 1.0)}, "quaternion"),
    ],
)
def test_invalid_obstacle_boxes_are_refused(robot, kwargs, fragment):
    with pytest.raises(errors.InvalidObstacleError) as excinfo:
        requests.obstacle_from_msg(box_msg(**kwargs), 0, robot.base_frame, robot)
    assert code_of(excinfo) == Response.INVALID_OBSTACLE
    assert fragment in str(excinfo.value)


def test_obstacle_ids_must_be_unique(robot):
    request = paper_request()
    request.obstacles = [box_msg(), box_msg(center=(0.0, 5.0, 0.0))]
    with pytest.raises(errors.InvalidObstacleError, match="'table'"):
        requests.obstacle_boxes_from_request(request, robot.base_frame, robot)


# ------------------------------------------------------------------------------------------ vias and options


def test_cm_vias_round_trip(robot):
    equality = CMViaConstraint(kind=CMViaConstraint.EQUALITY, position=Point(x=2.82, y=1.3))
    via = messages.via_from_msg(equality, robot)
    assert via.kind == "equality"
    np.testing.assert_allclose(via.position, [2.82, 1.3])
    back = messages.via_to_msg(via, robot)
    assert (back.kind, back.position.x, back.position.y, back.position.z) == (CMViaConstraint.EQUALITY, 2.82, 1.3, 0.0)

    at_least = CMViaConstraint(kind=CMViaConstraint.AT_LEAST, position=Point(x=2.82, y=1.3), direction=Vector3(y=2.0))
    via = messages.via_from_msg(at_least, robot)
    assert via.kind == "at_least"
    np.testing.assert_allclose(via.direction, [0.0, 1.0])
    back = messages.via_to_msg(via, robot)
    assert (back.kind, back.direction.y) == (CMViaConstraint.AT_LEAST, 1.0)

    with pytest.raises(errors.InvalidRequestError, match="kind"):
        messages.via_from_msg(CMViaConstraint(kind=7), robot, 0)


def test_request_options_default_to_the_node_parameters(robot):
    defaults = parameters.PlannerDefaults(method="paper", circle_segments=3, time_steps=0, via_samples=14,
                                           gravity=(0.0, 0.0, -9.81), output_rate_hz=250.0, collision_margin=0.02,
                                           planning_timeout=4.0, max_iterations=3)
    options = requests.maneuver_options(paper_request(), defaults, robot)
    assert (options.method, options.circle_segments, options.time_steps, options.via_samples) == ("paper", 3, None, 14)
    assert options.gravity == (0.0, 0.0, -9.81)
    assert (options.output_rate_hz, options.collision_margin, options.timeout_s, options.max_iterations) == (250.0, 0.02, 4.0, 3)
    assert len(options.cm_vias) == 1 and options.minimum_time is False and options.peak_force_limit is None

    request = paper_request(cm_via=None)
    request.method, request.circle_segments, request.time_steps, request.via_samples = "lp", 2, 60, 10
    options = requests.maneuver_options(request, defaults, robot)
    assert (options.method, options.circle_segments, options.time_steps, options.via_samples) == ("lp", 2, 60, 10)
    assert options.cm_vias is None
    assert requests.with_timeout(options, 0.5).timeout_s == 0.5


@pytest.mark.parametrize(
    "field, value, fragment",
    [
        ("method", "simplex", "simplex"),
        ("circle_segments", 0, "1..64"),
        ("circle_segments", 10**6, "1..64"),
        ("time_steps", 1, "4..5000"),
        ("time_steps", 10**7, "4..5000"),
        ("via_samples", 0, "1..1000"),
    ],
)
def test_out_of_range_options_are_refused_with_the_allowed_range(robot, field, value, fragment):
    request = paper_request()
    setattr(request, field, value)
    with pytest.raises(errors.InvalidRequestError) as excinfo:
        requests.maneuver_options(request, parameters.PlannerDefaults(), robot)
    assert code_of(excinfo) == Response.INVALID_REQUEST
    assert fragment in str(excinfo.value)


# ------------------------------------------------------------------------------------------ trajectories and wrenches


def rest_to_rest_samples(robot, duration=2.0, rate=50.0):
    """A smooth rest-to-rest joint motion (minimum-jerk in each joint), its samples and base wrench."""
    t = np.linspace(0.0, duration, int(duration * rate) + 1)
    s = t / duration
    shape = 10 * s**3 - 15 * s**4 + 6 * s**5
    shape_d = (30 * s**2 - 60 * s**3 + 30 * s**4) / duration
    shape_dd = (60 * s - 180 * s**2 + 120 * s**3) / duration**2
    q0, q1 = np.array(PAPER_Q_START), np.array(PAPER_Q_GOAL)
    q = q0 + np.outer(shape, q1 - q0)
    qd = np.outer(shape_d, q1 - q0)
    qdd = np.outer(shape_dd, q1 - q0)
    return SimpleNamespace(t=t, positions=q, velocities=qd, accelerations=qdd), base_wrench(robot, t, q, qd, qdd)


def test_trajectory_round_trip(robot):
    samples, _ = rest_to_rest_samples(robot)
    msg = messages.trajectory_to_msg(robot.joint_names, samples, Time(sec=3, nanosec=7), "base_link")
    assert list(msg.joint_names) == ["joint1", "joint2"] and len(msg.points) == len(samples.t)
    assert (msg.header.stamp.sec, msg.header.stamp.nanosec, msg.header.frame_id) == (3, 7, "base_link")
    back = messages.trajectory_from_msg(msg)
    np.testing.assert_allclose(back.t, samples.t, atol=1e-9)
    np.testing.assert_array_equal(back.positions, samples.positions)
    np.testing.assert_array_equal(back.velocities, samples.velocities)
    np.testing.assert_array_equal(back.accelerations, samples.accelerations)
    swapped = messages.reorder_columns(back.positions, back.joint_names, ["joint2", "joint1"])
    np.testing.assert_array_equal(swapped[:, 0], samples.positions[:, 1])


def test_malformed_trajectories_are_refused(robot):
    samples, _ = rest_to_rest_samples(robot)
    msg = messages.trajectory_to_msg(robot.joint_names, samples, Time(), "")
    empty = messages.trajectory_to_msg(robot.joint_names, SimpleNamespace(t=[], positions=[], velocities=[], accelerations=[]), Time(), "")
    with pytest.raises(errors.InvalidRequestError, match="no points"):
        messages.trajectory_from_msg(empty)
    msg.points[3].time_from_start = msg.points[2].time_from_start
    with pytest.raises(errors.InvalidRequestError, match="increase"):
        messages.trajectory_from_msg(msg)
    msg = messages.trajectory_to_msg(robot.joint_names, samples, Time(), "")
    msg.points[4].positions = [0.1]
    with pytest.raises(errors.InvalidRequestError, match="positions"):
        messages.trajectory_from_msg(msg)


def test_wrench_profile_round_trip_and_peaks(robot):
    _, profile = rest_to_rest_samples(robot)
    msg = messages.wrench_profile_to_msg(profile, Time(sec=1), "base_link")
    assert msg.peak_force == pytest.approx(profile.peak_force, rel=1e-12)
    assert msg.peak_torque == pytest.approx(profile.peak_torque, rel=1e-12)
    assert msg.peak_force > 0.0 and msg.header.frame_id == "base_link"
    back = messages.wrench_profile_from_msg(msg)
    np.testing.assert_array_equal(back.force, profile.force)
    np.testing.assert_array_equal(back.torque, profile.torque)
    np.testing.assert_allclose(back.t, profile.t, atol=1e-9)


# ------------------------------------------------------------------------------------------ responses


def test_every_project_error_maps_to_its_response_constant():
    classes = [c for _, c in inspect.getmembers(errors, inspect.isclass) if issubclass(c, errors.PeakforceError)]
    assert len(classes) >= 10
    assert set(classes) == set(error_codes.CODE_NAMES)  # every error type has its own entry
    for error_class in classes:
        response = responses.error_response(error_class("the offending value 42"))
        assert response.error_code == getattr(Response, error_codes.CODE_NAMES[error_class]), error_class
        assert response.message == "the offending value 42"
    # one code per error type, each a PlanManeuver constant
    named = [name for cls, name in error_codes.CODE_NAMES.items() if cls is not errors.PeakforceError]
    assert len(set(named)) == len(named) and "INTERNAL_ERROR" not in named
    assert error_codes.error_code(errors.PlanningTimeoutError("x")) == Response.TIMED_OUT
    # a subclass without an entry of its own takes its base's code
    assert error_codes.error_code(type("Sub", (errors.InvalidObstacleError,), {})("x")) == Response.INVALID_OBSTACLE


def test_cli_failure_codes_are_the_service_codes():
    from peakforce_ros.scenarios.robot import FAILURE_CODES

    for error_class, name in FAILURE_CODES.items():
        assert name == error_codes.code_name(error_class("x"))
    internal = responses.error_response(ZeroDivisionError("float division by zero"))
    assert internal.error_code == Response.INTERNAL_ERROR
    assert "ZeroDivisionError" in internal.message and "float division by zero" in internal.message


def test_success_response_carries_the_result(robot):
    samples, profile = rest_to_rest_samples(robot)
    via = messages.via_from_msg(CMViaConstraint(position=Point(x=2.82, y=1.3)), robot)
    result = SimpleNamespace(
        joint_names=robot.joint_names, trajectory=samples, base_wrench=profile, peak_base_force=profile.peak_force,
        cm_plan=SimpleNamespace(peak_accel=profile.peak_force / robot.total_mass, discretisation="zoh"), via_times=(1.1,),
        via_curve_times=np.array([0.5, 1.0, 1.5]), via_curve_peak_force=np.array([3.0, 2.0, np.inf]),
        cm_vias=(via,), duration=2.0,
    )
    response, trajectory, wrench = responses.success_response(result, robot, "exact", Time(sec=9), "base_link", 0.042)
    assert response.error_code == Response.SUCCESS
    assert response.trajectory is trajectory and response.base_wrench is wrench
    assert response.peak_base_force == profile.peak_force
    assert response.peak_cm_acceleration == pytest.approx(profile.peak_force)  # total mass 1 kg
    assert messages.duration_to_seconds(response.planned_duration) == 2.0
    assert list(response.via_times) == [1.1]
    assert list(response.via_time_samples) == [0.5, 1.0, 1.5]
    assert list(response.via_time_sample_peak_forces)[:2] == [3.0, 2.0]
    assert math.isinf(response.via_time_sample_peak_forces[2])
    assert (response.cm_vias[0].position.x, response.cm_vias[0].position.y) == (2.82, 1.3)
    assert response.method == "exact" and response.planning_time == 0.042
    assert f"{profile.peak_force:.4f} N" in response.message
    assert response.discretisation == "zoh" and "(exact method, zero-order hold)" in response.message


def test_markers_replace_the_previous_plan(robot):
    box = requests.obstacle_from_msg(box_msg(), 0, robot.base_frame, robot)
    path = np.array([[2.5, -0.2, 0.0], [3.0, 0.5, 0.0], [3.45, 1.2, 0.0]])
    markers = plan_markers([box], path, [np.array([2.82, 1.3, 0.0])], "base_link", Time(sec=2)).markers
    assert markers[0].action == Marker.DELETEALL
    assert all(m.header.frame_id == "base_link" for m in markers)
    by_ns = {(m.ns, m.id): m for m in markers[1:]}
    assert set(by_ns) == {("obstacles", 0), ("cm_path", 0), ("cm_vias", 0)}
    cube = by_ns[("obstacles", 0)]
    assert cube.type == Marker.CUBE and (cube.scale.x, cube.scale.y, cube.scale.z) == (1.0, 0.5, 0.4)
    strip = by_ns[("cm_path", 0)]
    assert strip.type == Marker.LINE_STRIP and [(p.x, p.y) for p in strip.points] == [(2.5, -0.2), (3.0, 0.5), (3.45, 1.2)]
    assert (by_ns[("cm_vias", 0)].pose.position.x, by_ns[("cm_vias", 0)].pose.position.y) == (2.82, 1.3)
    assert all(m.lifetime.sec == 0 and m.lifetime.nanosec == 0 for m in markers)
    without_vias = plan_markers([], path, [], "base_link", Time(sec=3)).markers
    assert [(m.ns, m.type) for m in without_vias[1:]] == [("cm_path", Marker.LINE_STRIP)]


def test_diagnostic_status_values():
    status = diagnostics.diagnostic_status("checker", "two_link", DiagnosticStatus.WARN, "WARN: x",
                                           {"relative_error": 0.0123456789, "trajectory_stamp": "1.000000002", "samples": 5001})
    assert status.level == DiagnosticStatus.WARN and status.hardware_id == "two_link"
    assert diagnostics.diagnostic_values(status) == {"relative_error": "0.0123457", "trajectory_stamp": "1.000000002", "samples": "5001"}


def test_quintic_resample_is_what_the_checker_integrates(robot):
    """The checker's measured peak from 1 kHz quintic resampling of exact samples matches the analytic wrench."""
    from peakforce_ros.ros.checker_node import check_planned

    samples, profile = rest_to_rest_samples(robot, rate=20.0)
    trajectory = messages.trajectory_from_msg(messages.trajectory_to_msg(robot.joint_names, samples, Time(), ""))
    planned = messages.wrench_profile_from_msg(messages.wrench_profile_to_msg(profile, Time(), ""))
    check = check_planned(robot, trajectory, planned, 1000.0, (0.0, 0.0, 0.0))
    t_fine, q, qd, qdd = quintic_resample(samples.t, samples.positions, samples.velocities, samples.accelerations, 1000.0)
    assert check.samples == len(t_fine) == 2001
    fine_samples, fine_profile = rest_to_rest_samples(robot, rate=1000.0)
    assert check.measured_peak_force == pytest.approx(fine_profile.peak_force, rel=1e-6)
    assert check.drift < 1e-3


def test_bulk_built_messages_equal_constructor_built_ones(robot, monkeypatch):
    # the slot-by-slot filling of trajectory points, wrenches, durations and points must give the
    # very messages (and the same messages through the wire) that the generated constructors give
    from rclpy.serialization import deserialize_message, serialize_message

    assert messages.BULK_SLOT_FILLING, "the generated message classes changed layout: bulk filling is off"
    samples, profile = rest_to_rest_samples(robot)
    # odd times: nanoseconds rounded, whole seconds carried
    samples.t = samples.t + 0.9999999996
    path = np.column_stack([samples.positions, np.zeros(len(samples.t))])

    def build():
        return (
            messages.trajectory_to_msg(robot.joint_names, samples, Time(sec=3), "base_link"),
            messages.wrench_profile_to_msg(profile, Time(sec=3), "base_link"),
            plan_markers([], path, [path[3, :2]], "base_link", Time(sec=3)),
        )

    bulk = build()
    monkeypatch.setattr(messages, "BULK_SLOT_FILLING", False)
    constructed = build()
    for fast, slow in zip(bulk, constructed):
        assert fast == slow
        # (through the wire both ways: float32 fields such as marker colours do not come back equal)
        wire = [deserialize_message(serialize_message(m), type(slow)) for m in (fast, slow)]
        assert wire[0] == wire[1]
    last, expected = bulk[0].points[-1].time_from_start, messages.seconds_to_duration(samples.t[-1])
    assert (last.sec, last.nanosec) == (expected.sec, expected.nanosec)
    assert len(bulk[1].wrench) == len(profile.t) and bulk[1].wrench[5].force.x == profile.force[5, 0]


@pytest.mark.parametrize("strategy, diagnostics, expected, absent", [
    ("cm_optimal", {}, ["(cm_optimal)", "no CM vias", "(exact method, zero-order hold)"], ["[]"]),
    ("sampled_path", {}, ["(sampled_path: a joint path re-timed for the least peak force)",
                          "lower bound 0.4000 N by the CM-space optimum, exact method, zero-order hold"], ["via times"]),
    ("retimed_path", {"minimum_duration_lower_bound_s": 1.75},
     ["(retimed_path: the shortest timing of a joint path within the force limit; the CM-space minimum is 1.750 s"],
     ["via times", "lower bound"]),
])
def test_the_message_says_how_the_plan_was_made(robot, strategy, diagnostics, expected, absent):
    samples, profile = rest_to_rest_samples(robot)
    result = SimpleNamespace(
        joint_names=robot.joint_names, trajectory=samples, base_wrench=profile, peak_base_force=profile.peak_force,
        cm_plan=SimpleNamespace(peak_accel=profile.peak_force / robot.total_mass, discretisation="zoh"), via_times=(),
        cm_vias=(), duration=2.0, strategy=strategy, peak_force_lower_bound=0.4, diagnostics=diagnostics,
    )
    response, _, _ = responses.success_response(result, robot, "exact", Time(sec=9), "base_link", 0.042)
    for text in expected:
        assert text in response.message
    for text in absent:
        assert text not in response.message
