"""`make demo`: the paper's two-link maneuver through the ROS service, executed by the MuJoCo arm, checked by the checker.

Starts planner_node, checker_node (reading the base F/T sensor too) and sim_arm as processes (with the
installed parameter files), plans the maneuver from the arm's current state (an empty start) with the
paper's CM via and ``execute`` true, so the planner sends it to the arm's controller topic and the
simulated arm tracks it, prints a summary, then the checker's verdict on the executed motion, and ends
with its verdict on what the simulated F/T sensor under the base measured: the line
``sensor verdict (MuJoCo): OK: measured peak base force X N vs planned Y N (...)``. Every number printed
comes from a response or a /diagnostics message. Exit code 0 only when the plan succeeded and the three
checker verdicts are OK; every process started here is stopped on success, failure, Ctrl-C or SIGTERM.
"""

from __future__ import annotations

import os
import pathlib
import signal
import sys
import time

from peakforce_interfaces.srv import PlanManeuver

from peakforce_ros.ros.client import PlannerClient, paper_request
from peakforce_ros.scenarios.paper import PAPER_Q_START
from peakforce_ros.ros.checker_node import EXECUTED_STATUS, PLANNED_STATUS, SENSOR_STATUS, stamp_key
from peakforce_ros.ros.diagnostics import LEVEL_NAMES
from peakforce_ros.ros.messages import duration_to_seconds
from peakforce_ros.ros.node_processes import SIM_WRENCH_BATCH_TOPIC, start_nodes, stop_nodes
from peakforce_ros.ros.parameters import DEFAULT_CONTROLLER_TOPIC

STARTUP_TIMEOUT_S = 60.0
FIGURE_DIRECTORY = pathlib.Path("out") / "demo"
#: Rate (Hz) of the checked base wrench in the figures (the checker node's default check_rate).
CHECK_RATE_HZ = 1000.0


#: The planner's answer while no /joint_states has reached it yet (discovery still under way).
NO_ARM_STATE_YET = "no /joint_states message has arrived yet"


def call_once_the_planner_sees_the_arm(client, request, timeout: float):
    """The planner's response to ``request`` (empty start: the arm's state); while the planner answers
    that no /joint_states has reached it yet, ask again (every 0.2 s, until ``timeout`` s)."""
    deadline = time.monotonic() + timeout
    while True:
        response = client.call(request, timeout=60.0)
        if NO_ARM_STATE_YET not in response.message or time.monotonic() > deadline:
            return response
        time.sleep(0.2)


class DemoFailure(Exception):
    """The demo cannot go on; the message says why."""


def _terminate(signum, frame):
    raise KeyboardInterrupt(f"signal {signum}")


def run(processes) -> int:
    for name, process in processes.items():
        if not process.wait_for_output("ready", timeout=STARTUP_TIMEOUT_S):
            raise DemoFailure(f"{name} did not start:\n{process.output()}")
    with PlannerClient("peakforce_demo") as client:
        if not client.wait_for_service(STARTUP_TIMEOUT_S):
            raise DemoFailure("the service /peakforce_planner/plan_maneuver did not appear")
        if client.wait_for("joint_states", timeout=STARTUP_TIMEOUT_S) is None:
            raise DemoFailure("the MuJoCo arm (sim_arm) publishes no /joint_states")
        missing = wait_for_graph(client.node, STARTUP_TIMEOUT_S)
        if missing:
            raise DemoFailure(f"the nodes did not connect: {missing}")
        # the graph shows an endpoint before the remote side has matched it: a verdict on a zero maneuver
        # (planned, not executed) proves that the plan reaches the checker and its verdict reaches us
        if not client.wait_for_checker(paper_request(goal=PAPER_Q_START, cm_via=None), PLANNED_STATUS, STARTUP_TIMEOUT_S):
            raise DemoFailure("the checker's verdicts do not reach the demo (no verdict on a zero maneuver)")
        request = paper_request(start=None, execute=True)
        response = call_once_the_planner_sees_the_arm(client, request, STARTUP_TIMEOUT_S)
        if response.error_code != PlanManeuver.Response.SUCCESS:
            raise DemoFailure(f"planning failed (error code {response.error_code}): {response.message}")
        key = stamp_key(response.trajectory.header.stamp)
        duration = duration_to_seconds(response.planned_duration)
        planned = client.wait_for_status(PLANNED_STATUS, key, timeout=30.0, plan_id=response.plan_id)
        start = response.trajectory.points[0].positions
        goal = response.trajectory.points[-1].positions
        robot = planned.hardware_id if planned is not None else "(unknown: no checker verdict)"
        print("peakforce_ros demo: the paper's two-link maneuver through /peakforce_planner/plan_maneuver")
        print(f"  robot:            {robot}, joints {list(response.trajectory.joint_names)}")
        print(f"  start -> goal:    {[round(v, 4) for v in start]} -> {[round(v, 4) for v in goal]} rad (start from /joint_states)")
        print(f"  CM via:           ({request.cm_vias[0].position.x:g}, {request.cm_vias[0].position.y:g}) m")
        print(f"  duration:         {duration:.3f} s, method {response.method}, {len(response.trajectory.points)} points")
        print(f"  peak base force:  {response.peak_base_force:.4f} N (peak CM acceleration {response.peak_cm_acceleration:.4f} m/s^2)")
        print(f"  via time:         {', '.join(f'{t:.3f}' for t in response.via_times)} s")
        print(f"  planning time:    {1000.0 * response.planning_time:.1f} ms, plan id {response.plan_id}")
        if planned is None:
            raise DemoFailure("the checker gave no verdict on the planned trajectory")
        print(f"  planned check:    {planned.message}")
        print(f"  executing on the MuJoCo arm, sim_arm ({duration:.1f} s) ...", flush=True)
        executed = client.wait_for_status(EXECUTED_STATUS, timeout=duration + 30.0, plan_id=response.plan_id)
        if executed is None:
            raise DemoFailure("the checker gave no verdict on the executed motion")
        sensor = client.wait_for_status(SENSOR_STATUS, timeout=30.0, plan_id=response.plan_id)
        if sensor is None:
            raise DemoFailure("the checker gave no verdict on the base F/T sensor's record")
        for line in write_figures(response):
            print(line)
        print(f"checker verdict (executed motion): {executed.message}")
        print(f"sensor verdict (MuJoCo): {sensor.message}")
        passed = all(LEVEL_NAMES.get(status.level) == "OK" for status in (planned, executed, sensor))
        return 0 if passed else 1


#: (topic, node, "subscription" or "publisher"): the connections the demo needs before it plans,
#: so that the plan it publishes reaches the checker and sim_arm, the arm's state the planner, the
#: sensor's record the checker, and the verdicts reach us.
CONNECTIONS = (
    ("/peakforce_planner/trajectory", "reaction_checker", "subscription"),
    ("/peakforce_planner/base_wrench_profile", "reaction_checker", "subscription"),
    ("/peakforce_planner/execution", "reaction_checker", "subscription"),
    (DEFAULT_CONTROLLER_TOPIC, "sim_arm", "subscription"),
    (SIM_WRENCH_BATCH_TOPIC, "reaction_checker", "subscription"),
    ("/joint_states", "peakforce_planner", "subscription"),
    ("/diagnostics", "reaction_checker", "publisher"),
)


def wait_for_graph(node, timeout: float) -> list:
    """Wait until ``node`` sees every one of CONNECTIONS in the ROS graph; returns those still
    missing after ``timeout`` seconds (empty when all are there)."""
    import time

    deadline = time.monotonic() + timeout
    while True:
        missing = []
        for topic, name, kind in CONNECTIONS:
            endpoints = (node.get_subscriptions_info_by_topic(topic) if kind == "subscription"
                         else node.get_publishers_info_by_topic(topic))
            if not any(endpoint.node_name == name for endpoint in endpoints):
                missing.append(f"{name} {kind} on {topic}")
        if not missing or time.monotonic() > deadline:
            return missing
        time.sleep(0.05)


def write_figures(response, directory=FIGURE_DIRECTORY) -> list[str]:
    """The paper's figures of the plan the service returned, into ``directory``; returns lines to print.

    Drawn from the response alone: its trajectory, base wrench, CM vias, via times and via-time
    curve (the planner's own samples). The checked wrench is RNEA on the 1 kHz quintic resampling
    of the returned trajectory, what the arm's controller executes. Nothing is planned here.
    """
    import numpy as np

    from peakforce_ros.robot import RobotModel, WrenchProfile, interpolated_base_wrench
    from peakforce_ros.ros.messages import trajectory_from_msg, via_from_msg, wrench_profile_from_msg
    from peakforce_ros.viz.robot_figures import ManeuverFigureData, write_maneuver_figures

    robot = RobotModel.paper_two_link()
    trajectory = trajectory_from_msg(response.trajectory).in_joint_order(robot.joint_names)
    wrench = wrench_profile_from_msg(response.base_wrench)
    planned = WrenchProfile(wrench.t, wrench.force, wrench.torque, wrench.frame)
    _, checked = interpolated_base_wrench(robot, trajectory, CHECK_RATE_HZ)
    vias = tuple(via_from_msg(via, robot, index) for index, via in enumerate(response.cm_vias))
    curve = None
    if vias and len(response.via_time_samples):
        curve = (np.array(response.via_time_samples), np.array(response.via_time_sample_peak_forces), 0)
    data = ManeuverFigureData(robot, trajectory, planned, checked, response.method,
                              robot.total_mass * response.peak_cm_acceleration, tuple(response.via_times), vias,
                              via_curve=curve)
    paths = write_maneuver_figures(data, directory, prefix="paper_two_link")
    return [f"  figures:          {len(paths)} PNG files in {directory}/ "
            f"(of the returned plan: peak {response.peak_base_force:.4f} N)"]


def main() -> int:
    if "ROS_DOMAIN_ID" not in os.environ:
        print("peakforce_ros demo: ROS_DOMAIN_ID is not set; run `source scripts/env.sh` (make demo does)", file=sys.stderr)
        return 2
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    previous = signal.signal(signal.SIGTERM, _terminate)
    processes = {}
    code = 1
    try:
        processes = start_nodes(fake_arm=False, sim_arm=True)
        code = run(processes)
    except DemoFailure as exc:
        print(f"peakforce_ros demo FAILED: {exc}", file=sys.stderr)
        code = 1
    except KeyboardInterrupt:
        print("peakforce_ros demo interrupted", file=sys.stderr)
        code = 130
    except Exception as exc:  # report, then still stop every process
        print(f"peakforce_ros demo FAILED: {type(exc).__name__}: {exc}", file=sys.stderr)
        code = 1
    finally:
        signal.signal(signal.SIGTERM, signal.SIG_IGN)
        stop_nodes(processes)
        signal.signal(signal.SIGTERM, previous)
    return code


if __name__ == "__main__":
    sys.exit(main())
