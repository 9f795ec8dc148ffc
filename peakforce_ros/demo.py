"""`make demo`: the paper's two-link maneuver through the ROS service, executed by the fake arm, checked by the checker.

Starts planner_node, checker_node and fake_arm as processes (with the installed parameter files),
plans the maneuver from the fake arm's current state (an empty start) with the paper's CM via,
lets the fake arm execute it, prints a summary and ends with the checker's verdict on the
executed motion. Every number printed comes from a response or a /diagnostics message.
Exit code 0 only when the plan succeeded and both checker verdicts are OK; every process started
here is stopped on success, failure, Ctrl-C or SIGTERM.
"""

from __future__ import annotations

import os
import pathlib
import signal
import sys

from peakforce_interfaces.srv import PlanManeuver

from peakforce_ros.ros import client as paper
from peakforce_ros.ros.checker_node import EXECUTED_STATUS, PLANNED_STATUS, stamp_key
from peakforce_ros.ros.diagnostics import LEVEL_NAMES
from peakforce_ros.ros.messages import duration_to_seconds
from peakforce_ros.ros.node_processes import start_nodes, stop_nodes

STARTUP_TIMEOUT_S = 60.0
FIGURE_DIRECTORY = pathlib.Path("out") / "demo"


class DemoFailure(Exception):
    """The demo cannot go on; the message says why."""


def _terminate(signum, frame):
    raise KeyboardInterrupt(f"signal {signum}")


def run(processes) -> int:
    for name, process in processes.items():
        if not process.wait_for_output("ready", timeout=STARTUP_TIMEOUT_S):
            raise DemoFailure(f"{name} did not start:\n{process.output()}")
    with paper.PlannerClient("peakforce_demo") as client:
        if not client.wait_for_service(STARTUP_TIMEOUT_S):
            raise DemoFailure("the service /peakforce_planner/plan_maneuver did not appear")
        if client.wait_for("joint_states", timeout=STARTUP_TIMEOUT_S) is None:
            raise DemoFailure("the fake arm publishes no /joint_states")
        request = paper.paper_request(start=None)
        response = client.call(request, timeout=60.0)
        if response.error_code != PlanManeuver.Response.SUCCESS:
            raise DemoFailure(f"planning failed (error code {response.error_code}): {response.message}")
        key = stamp_key(response.trajectory.header.stamp)
        duration = duration_to_seconds(response.planned_duration)
        planned = client.wait_for_status(PLANNED_STATUS, key, timeout=30.0)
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
        print(f"  planning time:    {1000.0 * response.planning_time:.1f} ms")
        if planned is None:
            raise DemoFailure("the checker gave no verdict on the planned trajectory")
        print(f"  planned check:    {planned.message}")
        print(f"  executing on the fake arm ({duration:.1f} s) ...", flush=True)
        executed = client.wait_for_status(EXECUTED_STATUS, key, timeout=duration + 30.0)
        if executed is None:
            raise DemoFailure("the checker gave no verdict on the executed motion")
        for line in write_figures(request, response):
            print(line)
        print(f"checker verdict (executed motion): {executed.message}")
        passed = LEVEL_NAMES.get(planned.level) == "OK" and LEVEL_NAMES.get(executed.level) == "OK"
        return 0 if passed else 1


def write_figures(request, response) -> list[str]:
    """The paper's figures for the demo's plan, under FIGURE_DIRECTORY; returns lines to print.

    The service response carries no CM plan, so the same maneuver (start and goal as planned,
    the request's via, default options) is planned again in this process; its peak base force
    is printed beside the service's so that a mismatch shows.
    """
    import numpy as np

    from peakforce_ros.figures import write_maneuver_figures
    from peakforce_ros.robot import ManeuverOptions, RobotModel, plan_maneuver
    from peakforce_ros.ros.messages import via_from_msg

    robot = RobotModel.paper_two_link()
    vias = tuple(via_from_msg(via, robot, index) for index, via in enumerate(request.cm_vias))
    options = ManeuverOptions(method=response.method, cm_vias=vias or None)
    result = plan_maneuver(robot, np.array(response.trajectory.points[0].positions),
                           np.array(response.trajectory.points[-1].positions),
                           duration_to_seconds(response.planned_duration), (), options)
    paths = write_maneuver_figures(result, robot, (), FIGURE_DIRECTORY, prefix="paper_two_link", options=options)
    return [f"  figures:          {len(paths)} PNG files in {FIGURE_DIRECTORY}/ "
            f"(re-planned in-process: peak {result.peak_base_force:.4f} N)"]


def main() -> int:
    if "ROS_DOMAIN_ID" not in os.environ:
        print("peakforce_ros demo: ROS_DOMAIN_ID is not set; run `source scripts/env.sh` (make demo does)", file=sys.stderr)
        return 2
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    previous = signal.signal(signal.SIGTERM, _terminate)
    processes = {}
    code = 1
    try:
        processes = start_nodes()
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
