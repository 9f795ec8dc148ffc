"""Benchmark: round-trip latency of /peakforce_planner/plan_maneuver for the paper's two-link maneuver.

Starts its own planner_node (installed config/planner.yaml), then for each case makes ``--warmup``
calls that are not counted and ``--calls`` sequential calls (explicit start, 5 s), and prints a
table of the round trip measured by the client (p50, p95, p99, max) and the planner's own
planning_time (p50), with the machine's load average. Cases: the paper maneuver with its CM via
(d_obs, h_obs) = (2.82, 1.3), and over the paper's table as a box (the via derived by the planner);
each by a client that only calls the service and by one that also subscribes to the plan topics
(trajectory, wrench profile, markers: it receives, and pays for, every plan twice). The four take
turns call by call.
Targets (2-core machine): with the CM via p50 <= 25 ms and p99 <= 75 ms, with the table box
p50 <= 40 ms (the service-only client). With ``--check`` the exit code is 1 when a target is
missed. Needs ROS_DOMAIN_ID (source scripts/env.sh).
"""

from __future__ import annotations

import argparse
import os
import sys
import time

import numpy as np
from geometry_msgs.msg import Point, Quaternion, Vector3
from peakforce_interfaces.msg import ObstacleBox
from peakforce_interfaces.srv import PlanManeuver

from peakforce_ros.ros.client import PlannerClient, paper_request
from peakforce_ros.ros.node_processes import start_nodes, stop_nodes

#: case name -> (p50 target s, p99 target s or None), for the service-only client
TARGETS_S = {"paper CM via": (0.025, 0.075), "table box": (0.040, None)}


def table_request() -> PlanManeuver.Request:
    """The paper's maneuver over its table (box in the base frame, the via derived by the planner)."""
    request = paper_request(cm_via=None)
    table = ObstacleBox(id="table", size=Vector3(x=2.8, y=2.0, z=1.0))
    table.pose.position = Point(x=7.6, y=-1.0, z=0.0)
    table.pose.orientation = Quaternion(w=1.0)
    request.obstacles = [table]
    return request


CASES = {"paper CM via": paper_request, "table box": table_request}


def measure(calls: int, warmup: int) -> list[dict]:
    """One row per (case, client): round-trip and planning_time seconds of ``calls`` counted calls.

    The four (case, client) pairs take turns call by call, so a change of machine load hits all alike.
    """
    processes = start_nodes(checker=False, fake_arm=False)
    clients = []
    try:
        if not processes["planner_node"].wait_for_output("ready", timeout=60.0):
            raise RuntimeError(f"planner_node did not start:\n{processes['planner_node'].output()}")
        for subscribed in (False, True):
            topics = ("trajectory", "base_wrench_profile", "markers") if subscribed else ()
            clients.append((subscribed, PlannerClient(f"peakforce_latency{'_subscribed' if subscribed else ''}", topics=topics)))
        for _, client in clients:
            if not client.wait_for_service(60.0):
                raise RuntimeError("no /peakforce_planner/plan_maneuver service")
        rows = [{"case": case, "subscribed": subscribed, "client": client, "request": make_request(),
                 "round_trips": [], "planning_times": []}
                for subscribed, client in clients for case, make_request in CASES.items()]
        indices = range(warmup + calls)
        if sys.stderr.isatty():  # progress on a terminal only, quiet in pipes and CI
            from tqdm import tqdm

            indices = tqdm(indices, desc="plan_maneuver calls", file=sys.stderr, leave=False)
        for index in indices:
            for row in rows:
                started = time.perf_counter()
                response = row["client"].call(row["request"], timeout=30.0)
                elapsed = time.perf_counter() - started
                if response.error_code != PlanManeuver.Response.SUCCESS:
                    raise RuntimeError(f"{row['case']}: call {index} failed ({response.error_code}): {response.message}")
                if index >= warmup:
                    row["round_trips"].append(elapsed)
                    row["planning_times"].append(response.planning_time)
        load = os.getloadavg()
        for row in rows:
            row["round_trips"], row["planning_times"] = np.array(row["round_trips"]), np.array(row["planning_times"])
            row["load"] = load
            del row["client"], row["request"]
        return rows
    finally:
        for _, client in clients:
            client.close()
        stop_nodes(processes)


def table(rows, calls: int, warmup: int) -> tuple[list[str], bool]:
    """Markdown lines of the results and whether every target is met."""
    lines = [
        f"`peakforce-bench-service`: {calls} sequential calls per row after {warmup} warm-up calls, the rows taking "
        "turns call by call; times in ms",
        "",
        "| case | client | round trip p50 | p95 | p99 | max | planning_time p50 | target | load average (1 min) |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    met = True
    for row in rows:
        p50, p95, p99 = 1e3 * np.percentile(row["round_trips"], [50, 95, 99])
        target_text = ""
        if not row["subscribed"] and row["case"] in TARGETS_S:
            p50_target, p99_target = TARGETS_S[row["case"]]
            ok = p50 <= 1e3 * p50_target and (p99_target is None or p99 <= 1e3 * p99_target)
            met &= ok
            target_text = f"p50 <= {1e3 * p50_target:.0f}" + (f", p99 <= {1e3 * p99_target:.0f}" if p99_target else "")
            target_text += " (met)" if ok else " (missed)"
        client = "service + plan topics" if row["subscribed"] else "service only"
        lines.append(
            f"| {row['case']} | {client} | {p50:.1f} | {p95:.1f} | {p99:.1f} | {1e3 * row['round_trips'].max():.1f} | "
            f"{1e3 * np.percentile(row['planning_times'], 50):.1f} | {target_text} | {row['load'][0]:.2f} |"
        )
    return lines, met


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="peakforce-bench-service", description=__doc__.split("\n\n")[0])
    parser.add_argument("--calls", type=int, default=100, help="counted service calls per row (default 100)")
    parser.add_argument("--warmup", type=int, default=5, help="calls before measuring, not counted (default 5)")
    parser.add_argument("--check", action="store_true", help="exit 1 if a target is missed")
    args = parser.parse_args(argv)
    if args.calls < 1 or args.warmup < 0:
        print("peakforce-bench-service: --calls must be >= 1 and --warmup >= 0", file=sys.stderr)
        return 2
    if "ROS_DOMAIN_ID" not in os.environ:
        print("peakforce-bench-service: ROS_DOMAIN_ID is not set; source scripts/env.sh first", file=sys.stderr)
        return 2
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    lines, met = table(measure(args.calls, args.warmup), args.calls, args.warmup)
    print("\n".join(lines))
    print(f"\ntargets met: {'yes' if met else 'no'}")
    return 1 if args.check and not met else 0


if __name__ == "__main__":
    sys.exit(main())
