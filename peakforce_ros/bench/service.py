"""Benchmark: round-trip latency of /peakforce_planner/plan_maneuver for the paper's two-link maneuver.

Starts its own planner_node (installed config/planner.yaml), makes ``--warmup`` calls that are not
counted, then ``--calls`` sequential calls (explicit start, the paper's CM via, 5 s) and prints
p50/p99/max of the round trip measured by the client, and the planner's own planning_time.
Targets (issue 5, 2-core machine): p50 <= 150 ms, p99 <= 400 ms. With ``--check`` the exit code
is 1 when a target is missed. Needs ROS_DOMAIN_ID (source scripts/env.sh).
"""

from __future__ import annotations

import argparse
import os
import sys
import time

import numpy as np
from peakforce_interfaces.srv import PlanManeuver

from peakforce_ros.ros.client import PlannerClient, paper_request
from peakforce_ros.ros.node_processes import start_nodes, stop_nodes

TARGET_P50_S = 0.150
TARGET_P99_S = 0.400


def measure(calls: int, warmup: int) -> tuple[np.ndarray, np.ndarray]:
    """(round-trip seconds, planner planning_time seconds) of ``calls`` counted calls."""
    processes = start_nodes(checker=False, fake_arm=False)
    try:
        if not processes["planner_node"].wait_for_output("ready", timeout=60.0):
            raise RuntimeError(f"planner_node did not start:\n{processes['planner_node'].output()}")
        with PlannerClient("peakforce_latency") as client:
            if not client.wait_for_service(60.0):
                raise RuntimeError("no /peakforce_planner/plan_maneuver service")
            request = paper_request()
            round_trips, planning_times = [], []
            indices = range(warmup + calls)
            if sys.stderr.isatty():  # progress on a terminal only, quiet in pipes and CI
                from tqdm import tqdm

                indices = tqdm(indices, desc="plan_maneuver calls", file=sys.stderr, leave=False)
            for index in indices:
                started = time.perf_counter()
                response = client.call(request, timeout=30.0)
                elapsed = time.perf_counter() - started
                if response.error_code != PlanManeuver.Response.SUCCESS:
                    raise RuntimeError(f"call {index} failed ({response.error_code}): {response.message}")
                if index >= warmup:
                    round_trips.append(elapsed)
                    planning_times.append(response.planning_time)
            return np.array(round_trips), np.array(planning_times)
    finally:
        stop_nodes(processes)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="peakforce-bench-service", description=__doc__.split("\n\n")[0])
    parser.add_argument("--calls", type=int, default=100, help="counted service calls (default 100)")
    parser.add_argument("--warmup", type=int, default=5, help="calls before measuring, not counted (default 5)")
    parser.add_argument("--check", action="store_true", help="exit 1 if p50 or p99 misses its target")
    args = parser.parse_args(argv)
    if "ROS_DOMAIN_ID" not in os.environ:
        print("peakforce-bench-service: ROS_DOMAIN_ID is not set; source scripts/env.sh first", file=sys.stderr)
        return 2
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    round_trips, planning_times = measure(args.calls, args.warmup)
    p50, p99 = np.percentile(round_trips, [50, 99])
    print(f"plan_maneuver round trip, paper two-link maneuver with CM via, {len(round_trips)} calls "
          f"(after {args.warmup} warm-up calls):")
    print(f"  p50 {1000 * p50:.1f} ms (target <= {1000 * TARGET_P50_S:.0f}), p99 {1000 * p99:.1f} ms "
          f"(target <= {1000 * TARGET_P99_S:.0f}), max {1000 * round_trips.max():.1f} ms, mean {1000 * round_trips.mean():.1f} ms")
    print(f"  planner planning_time: p50 {1000 * np.percentile(planning_times, 50):.1f} ms, "
          f"p99 {1000 * np.percentile(planning_times, 99):.1f} ms")
    met = p50 <= TARGET_P50_S and p99 <= TARGET_P99_S
    print(f"  targets met: {'yes' if met else 'no'}")
    return 1 if args.check and not met else 0


if __name__ == "__main__":
    sys.exit(main())
