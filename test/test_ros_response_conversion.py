"""PlanManeuver responses and BaseWrenchProfile messages deserialise through peakforce_interfaces' bulk converters
(response_conversion.py) into the objects the generated converters make: the same classes, the same field values,
the same field-check flags, for the paper maneuver's response and for messages of any sample count, joint count
and ragged points."""

import array

import numpy as np
import pytest
from builtin_interfaces.msg import Duration
from geometry_msgs.msg import Vector3, Wrench
from peakforce_interfaces.msg import BaseWrenchProfile, CMViaConstraint
from peakforce_interfaces.srv import PlanManeuver
from rclpy.serialization import deserialize_message, serialize_message
from trajectory_msgs.msg import JointTrajectoryPoint

from peakforce_ros.ros.client import paper_request

METACLASS = type(PlanManeuver.Response)


def generated_and_bulk(message):
    """The serialized ``message`` deserialised by the generated converter and by the bulk one."""
    data, cls = serialize_message(message), type(message)
    metaclass = type(cls)
    bulk = metaclass._CONVERT_TO_PY
    metaclass._CONVERT_TO_PY = metaclass._GENERATED_CONVERT_TO_PY
    try:
        generated = deserialize_message(data, cls)
    finally:
        metaclass._CONVERT_TO_PY = bulk
    return generated, deserialize_message(data, cls)


def assert_same_objects(expected, found, path="response"):
    """Equal values, identical classes and check flags, all the way down (lists, arrays, nested messages)."""
    assert type(found) is type(expected), path
    if isinstance(expected, (list, tuple)):
        assert len(found) == len(expected), path
        for index, (a, b) in enumerate(zip(expected, found)):
            assert_same_objects(a, b, f"{path}[{index}]")
    elif isinstance(expected, array.array):
        assert found.typecode == expected.typecode and found == expected, path
    elif hasattr(type(expected), "get_fields_and_field_types"):
        assert found._check_fields == expected._check_fields, path
        for name in type(expected).get_fields_and_field_types():
            assert_same_objects(getattr(expected, name), getattr(found, name), f"{path}.{name}")
    else:
        assert found == expected, path


def test_the_bulk_converters_are_installed_on_import():
    for metaclass in (METACLASS, type(BaseWrenchProfile)):
        assert getattr(metaclass, "_bulk_CONVERT_TO_PY", False)
        assert metaclass._CONVERT_TO_PY is not metaclass._GENERATED_CONVERT_TO_PY


def test_the_paper_maneuvers_response_deserialises_as_the_generated_converter_makes_it(in_process_planner):
    response = in_process_planner.respond(paper_request())
    assert response.error_code == PlanManeuver.Response.SUCCESS, response.message
    generated, bulk = generated_and_bulk(response)
    assert len(bulk.trajectory.points) == 502 and len(bulk.base_wrench.wrench) == 502
    assert bulk == response
    assert_same_objects(generated, bulk)
    generated, bulk = generated_and_bulk(response.base_wrench)
    assert bulk == response.base_wrench
    assert_same_objects(generated, bulk, "profile")


@pytest.mark.parametrize("samples", [0, 1, 2, 7, 502])
@pytest.mark.parametrize("dof", [1, 2, 6, 7])
def test_any_response_deserialises_as_the_generated_converter_makes_it(samples, dof):
    rng = np.random.default_rng(10 * samples + dof)
    response = PlanManeuver.Response(error_code=PlanManeuver.Response.SUCCESS, message="m" * (samples % 5),
                                     plan_id="0123456789ab", method="exact", strategy="cm_optimal")
    response.trajectory.joint_names = [f"joint{index}" for index in range(dof)]
    response.trajectory.header.frame_id = "base_link"
    for index in range(samples):
        point = JointTrajectoryPoint(time_from_start=Duration(sec=index, nanosec=int(rng.integers(0, 10**9))))
        point.positions = rng.normal(size=dof).tolist()
        point.velocities = rng.normal(size=dof if index % 3 else 0).tolist()  # ragged: some points without
        point.accelerations = rng.normal(size=dof if index % 4 else 1).tolist()
        point.effort = rng.normal(size=index % 2).tolist()
        response.trajectory.points.append(point)
        response.base_wrench.time_from_start.append(Duration(sec=-index, nanosec=index))
        force, torque = rng.normal(size=3), rng.normal(size=3)
        response.base_wrench.wrench.append(Wrench(force=Vector3(x=force[0], y=force[1], z=force[2]),
                                                  torque=Vector3(x=torque[0], y=torque[1], z=torque[2])))
    response.base_wrench.plan_id = response.plan_id
    response.via_times = rng.normal(size=samples % 3).tolist()
    response.cm_vias = [CMViaConstraint(kind=CMViaConstraint.AT_LEAST)] * (samples % 2)
    generated, bulk = generated_and_bulk(response)
    assert bulk == response
    assert_same_objects(generated, bulk)
    generated, bulk = generated_and_bulk(response.base_wrench)
    assert bulk == response.base_wrench
    assert_same_objects(generated, bulk, "profile")


@pytest.mark.parametrize("first", ["peakforce_interfaces.srv", "peakforce_interfaces.msg",
                                   "peakforce_interfaces.srv._plan_maneuver", "peakforce_ros.ros.messages"])
def test_whichever_module_is_imported_first_each_converter_wraps_the_generated_one_once(first):
    """Importing .srv imports .msg while the response's type support is being set up, and .msg installs the
    converters too: the response's must still wrap the generated converter, not itself (that recursed until the
    stack ran out, killing the client at its first response)."""
    import subprocess
    import sys

    script = (f"import {first}\n"
              "from peakforce_interfaces.srv import PlanManeuver\n"
              "from peakforce_interfaces.msg import BaseWrenchProfile\n"
              "from rclpy.serialization import deserialize_message, serialize_message\n"
              "response = PlanManeuver.Response(message='x')\n"
              "response.trajectory.points = [__import__('trajectory_msgs.msg').msg.JointTrajectoryPoint()]\n"
              "assert deserialize_message(serialize_message(response), PlanManeuver.Response) == response\n"
              "profile = BaseWrenchProfile(plan_id='y')\n"
              "assert deserialize_message(serialize_message(profile), BaseWrenchProfile) == profile\n"
              "for cls in (PlanManeuver.Response, BaseWrenchProfile):\n"
              "    assert type(cls)._bulk_CONVERT_TO_PY and type(cls)._CONVERT_TO_PY is not type(cls)._GENERATED_CONVERT_TO_PY\n"
              "print('ok')\n")
    run = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120)
    assert run.returncode == 0 and run.stdout.strip().endswith("ok"), (run.returncode, run.stdout, run.stderr)


def test_a_response_is_serialised_as_the_generated_converter_writes_it_also_with_samples_of_other_types():
    """The bulk writer reads the samples' slots; samples it does not know (a list where the generated classes keep
    an array.array, an int where they keep a float, a subclass) leave the response to the generated writer."""
    assert getattr(METACLASS, "_bulk_CONVERT_FROM_PY", False)
    assert METACLASS._CONVERT_FROM_PY is not METACLASS._GENERATED_CONVERT_FROM_PY

    class Point(JointTrajectoryPoint):
        pass

    def response_with(change):
        response = PlanManeuver.Response(plan_id="p", message="m")
        for index in range(4):
            point = JointTrajectoryPoint(positions=[0.5 * index, 1.0], velocities=[index, 2.0])
            response.trajectory.points.append(point)
            response.base_wrench.time_from_start.append(Duration(sec=index, nanosec=7))
            response.base_wrench.wrench.append(Wrench(force=Vector3(x=1.5 * index), torque=Vector3(z=-2.0)))
        change(response)
        return response

    def positions_as_list(response):
        response.trajectory.points[2]._positions = [3.0, 4.0]

    def an_int_force(response):
        response.base_wrench.wrench[1].force._x = 3

    def a_subclass(response):
        response.trajectory.points[3] = Point(positions=[5.0, 6.0])

    for change in (lambda response: None, positions_as_list, an_int_force, a_subclass):
        response = response_with(change)
        written = serialize_message(response)
        bulk = METACLASS._CONVERT_FROM_PY
        METACLASS._CONVERT_FROM_PY = METACLASS._GENERATED_CONVERT_FROM_PY
        try:
            generated = serialize_message(response)
        finally:
            METACLASS._CONVERT_FROM_PY = bulk
        expected = deserialize_message(generated, PlanManeuver.Response)
        assert_same_objects(expected, deserialize_message(written, PlanManeuver.Response))
        assert [list(p.positions) for p in expected.trajectory.points][2:] == [
            list(p.positions) for p in response.trajectory.points][2:]
