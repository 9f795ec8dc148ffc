#!/usr/bin/env python3
"""Fuzz the PlanManeuver service with random malformed requests for a bounded time.

    source scripts/env.sh && python scripts/fuzz_planner.py --seconds 60 [--seed 1] [--connect]

Without ``--connect`` it starts its own ``planner_node`` (installed config/planner.yaml), in a
ROS domain of its own (reserved with the same lock files as the tests, or ``--domain-id``), with
``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``; with ``--connect`` it calls the planner already
running in the current ``ROS_DOMAIN_ID``.

Each request is the paper's two-link request with one to three random mutations (bad joint
states, goals, obstacle boxes, durations, options, CM vias, or plain garbage values). Every
``--valid-every``-th request is the unmodified paper request and must succeed: the planner keeps
serving. Prints the number of requests, the responses by error code, crashes (the planner process
exited or its service vanished; must be 0) and hangs (no response within planning_timeout +
``--hang-margin`` seconds; must be 0). Exit code 0 when there were no crashes, hangs or failed
valid requests, else 1.
"""

from __future__ import annotations

import argparse
import collections
import math
import os
import random
import sys
import time

from peakforce_ros.ros.node_processes import reserve_domain_id  # no rclpy import: safe before ROS_DOMAIN_ID is set


def configured_planning_timeout() -> float:
    """``planning_timeout`` (s) of config/planner.yaml, the file the started planner reads (the node's
    default, 10 s, if the file leaves it out); a response later than this plus --hang-margin is a hang."""
    import yaml

    from peakforce_ros.data_files import data_file

    with open(data_file("config", "planner.yaml"), encoding="utf-8") as handle:
        parameters = yaml.safe_load(handle)["peakforce_planner"]["ros__parameters"]
    return float(parameters.get("planning_timeout", 10.0))


PLANNING_TIMEOUT_S = configured_planning_timeout()


# ------------------------------------------------------------------------------------------ mutations
# Imported after ROS_DOMAIN_ID is set (rclpy reads it when a context is initialised).

NASTY_FLOATS = (float("nan"), float("inf"), -float("inf"), 0.0, -0.0, 1e308, -1e308, 1e-308, 4.0, -4.0, 3.5, 100.0)
NASTY_INTS = (-(2**31), -2, -1, 0, 1, 2, 3, 4, 63, 64, 65, 1000, 1001, 5000, 5001, 10**6, 10**7, 2**31 - 1)
NASTY_STRINGS = ("", "joint1", "joint2", "joint3", "JOINT1", "joint1 ", "\u00e9", "x" * 1000, "exact", "paper", "lp", "simplex", "world", "base_link")


def _float(rng: random.Random) -> float:
    return rng.choice(NASTY_FLOATS) if rng.random() < 0.6 else rng.uniform(-10.0, 10.0)


def _joint_state_mutation(rng, state):
    choice = rng.randrange(9)
    if choice == 0:
        state.name = [rng.choice(NASTY_STRINGS) for _ in range(rng.randrange(0, 4))]
    elif choice == 1:
        state.name = list(state.name) + [rng.choice(list(state.name) or ["joint1"])]
        state.position = list(state.position) + [0.1]
    elif choice == 2:
        state.position = [_float(rng) for _ in range(rng.randrange(0, 5))]
    elif choice == 3:
        state.position = [_float(rng) if rng.random() < 0.5 else p for p in state.position]
    elif choice == 4:
        state.velocity = [_float(rng) for _ in range(rng.randrange(0, 4))]
    elif choice == 5:
        state.name, state.position = list(reversed(state.name)), list(reversed(state.position))
    elif choice == 6:
        state.effort = [_float(rng) for _ in range(rng.randrange(0, 4))]
    elif choice == 7:
        state.name, state.position, state.velocity = [], [], []
    else:
        state.position = [rng.uniform(-3.3, 3.3) for _ in state.position]


def _box(rng, index):
    from geometry_msgs.msg import Point, Quaternion, Vector3
    from peakforce_interfaces.msg import ObstacleBox

    box = ObstacleBox(id=rng.choice((f"box{index}", "", "dup")))
    box.size = Vector3(x=_float(rng) if rng.random() < 0.3 else rng.uniform(0.01, 3.0),
                       y=rng.uniform(0.01, 3.0), z=_float(rng) if rng.random() < 0.2 else rng.uniform(0.01, 3.0))
    box.pose.position = Point(x=rng.uniform(-10, 10) if rng.random() < 0.8 else _float(rng), y=rng.uniform(-10, 10), z=rng.uniform(-1, 1))
    quaternion = [rng.choice((0.0, 1.0, 0.5, _float(rng))) for _ in range(4)] if rng.random() < 0.4 else [0.0, 0.0, 0.0, 1.0]
    box.pose.orientation = Quaternion(x=quaternion[0], y=quaternion[1], z=quaternion[2], w=quaternion[3])
    if rng.random() < 0.2:
        box.header.frame_id = rng.choice(NASTY_STRINGS)
    return box


def mutate(rng: random.Random, request):
    """Apply one random mutation to ``request`` (in place); returns its name."""
    from builtin_interfaces.msg import Duration
    from geometry_msgs.msg import Point, Vector3
    from peakforce_interfaces.msg import CMViaConstraint

    kind = rng.choice(("start", "goal", "obstacles", "many_boxes", "duration", "minimum_time", "method",
                       "circle_segments", "time_steps", "via_samples", "cm_vias", "no_via"))
    if kind == "start":
        _joint_state_mutation(rng, request.start)
    elif kind == "goal":
        _joint_state_mutation(rng, request.goal)
    elif kind == "obstacles":
        request.obstacles = [_box(rng, k) for k in range(rng.randrange(1, 5))]
    elif kind == "many_boxes":
        request.obstacles = [_box(rng, k) for k in range(rng.randrange(50, 400))]
    elif kind == "duration":
        request.duration = Duration(sec=rng.choice(NASTY_INTS + (0, 1, 5, 20, 200, 201)),
                                    nanosec=rng.choice((0, 1, 999_999_999, 30_000_000, 2**32 - 1)))
    elif kind == "minimum_time":
        request.minimum_time = True
        request.peak_force_limit = _float(rng) if rng.random() < 0.7 else rng.uniform(0.01, 5.0)
    elif kind == "method":
        request.method = rng.choice(NASTY_STRINGS)
    elif kind == "circle_segments":
        request.circle_segments = rng.choice(NASTY_INTS)
    elif kind == "time_steps":
        request.time_steps = rng.choice(NASTY_INTS)
    elif kind == "via_samples":
        request.via_samples = rng.choice(NASTY_INTS)
    elif kind == "cm_vias":
        vias = []
        for _ in range(rng.randrange(0, 6)):
            via = CMViaConstraint(kind=rng.choice((0, 1, 1, 2, 255)))
            via.position = Point(x=_float(rng) if rng.random() < 0.5 else rng.uniform(-4, 4), y=rng.uniform(-4, 4), z=_float(rng) if rng.random() < 0.2 else 0.0)
            via.direction = Vector3(x=_float(rng), y=_float(rng), z=0.0)
            vias.append(via)
        request.cm_vias = vias
    else:
        request.cm_vias = []
    return kind


# ------------------------------------------------------------------------------------------ run


def run(seconds: float, seed: int, valid_every: int, hang_margin: float, planner_process) -> dict:
    from peakforce_interfaces.srv import PlanManeuver

    from peakforce_ros.ros.client import PlannerClient, paper_request

    Response = PlanManeuver.Response
    names = {getattr(Response, n): n for n in dir(Response) if n.isupper() and isinstance(getattr(Response, n), int)}
    rng = random.Random(seed)
    counts = collections.Counter()
    mutations = collections.Counter()
    slowest = (0.0, "")
    report = dict(requests=0, crashes=0, hangs=0, valid_failures=0, unknown_codes=0, empty_messages=0)
    with PlannerClient("peakforce_fuzz", topics=()) as client:
        if not client.wait_for_service(60.0):
            raise RuntimeError("no /peakforce_planner/plan_maneuver service")
        deadline = time.monotonic() + seconds
        index = 0
        while time.monotonic() < deadline:
            index += 1
            request = paper_request()
            valid = valid_every > 0 and index % valid_every == 0
            applied = [] if valid else [mutate(rng, request) for _ in range(rng.randrange(1, 4))]
            mutations.update(applied)
            started = time.monotonic()
            try:
                response = client.call(request, timeout=PLANNING_TIMEOUT_S + hang_margin)
            except TimeoutError:
                report["hangs"] += 1
                print(f"HANG: request {index} ({'+'.join(applied)}) got no response", file=sys.stderr)
                if planner_process is not None and not planner_process.running():
                    report["crashes"] += 1
                    break
                if not client.wait_for_service(5.0):
                    report["crashes"] += 1
                    print("CRASH: the service is gone", file=sys.stderr)
                    break
                continue
            elapsed = time.monotonic() - started
            if elapsed > slowest[0]:
                slowest = (elapsed, "+".join(applied) or "valid")
            report["requests"] += 1
            code = names.get(response.error_code)
            if code is None:
                report["unknown_codes"] += 1
                code = f"unknown({response.error_code})"
            counts[code] += 1
            if not response.message:
                report["empty_messages"] += 1
            if valid and response.error_code != Response.SUCCESS:
                report["valid_failures"] += 1
                print(f"valid request {index} failed: {code}: {response.message}", file=sys.stderr)
            if planner_process is not None and not planner_process.running():
                report["crashes"] += 1
                print(f"CRASH: planner exited after request {index}:\n{planner_process.output()[-2000:]}", file=sys.stderr)
                break
    report["by_code"] = dict(counts.most_common())
    report["mutations"] = dict(mutations.most_common())
    report["slowest_s"], report["slowest_request"] = round(slowest[0], 3), slowest[1]
    if planner_process is not None:
        output = planner_process.output()
        report["tracebacks_in_planner_log"] = output.count("Traceback")
        report["internal_errors_in_planner_log"] = output.count("internal error")
    return report


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, required=True, help="how long to send requests (s)")
    parser.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    parser.add_argument("--connect", action="store_true", help="call a planner already running in ROS_DOMAIN_ID")
    parser.add_argument("--domain-id", type=int, help="ROS_DOMAIN_ID for the planner this script starts")
    parser.add_argument("--valid-every", type=int, default=10, help="every N-th request is the valid paper request (0: never)")
    parser.add_argument("--hang-margin", type=float, default=5.0, help="s beyond planning_timeout before a call counts as a hang")
    args = parser.parse_args(argv)
    if not math.isfinite(args.seconds) or args.seconds <= 0:
        parser.error(f"--seconds must be > 0, got {args.seconds}")
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    if args.connect:
        if "ROS_DOMAIN_ID" not in os.environ:
            parser.error("--connect needs ROS_DOMAIN_ID (source scripts/env.sh)")
    else:
        os.environ["ROS_DOMAIN_ID"] = str(args.domain_id if args.domain_id is not None else reserve_domain_id())

    planner = None
    if not args.connect:
        from peakforce_ros.ros.node_processes import NodeProcess, params_file_arguments

        planner = NodeProcess("planner_node", params_file_arguments("planner.yaml"))
        if not planner.wait_for_output("ready", timeout=60.0):
            print(f"planner_node did not start:\n{planner.output()}", file=sys.stderr)
            planner.stop()
            return 1
    try:
        report = run(args.seconds, args.seed, args.valid_every, args.hang_margin, planner)
    finally:
        if planner is not None:
            exit_code = planner.stop()
    print(f"domain id {os.environ['ROS_DOMAIN_ID']}, {args.seconds:g} s, seed {args.seed}")
    print(f"requests: {report['requests']}")
    print("errors by code: " + ", ".join(f"{code} {count}" for code, count in report["by_code"].items()))
    print("mutations: " + ", ".join(f"{name} {count}" for name, count in report["mutations"].items()))
    print(f"slowest response: {report['slowest_s']} s ({report['slowest_request']})")
    print(f"crashes: {report['crashes']}")
    print(f"hangs: {report['hangs']}")
    print(f"valid requests that failed: {report['valid_failures']}; unknown codes: {report['unknown_codes']}; "
          f"empty messages: {report['empty_messages']}")
    if planner is not None:
        print(f"planner log: {report['tracebacks_in_planner_log']} tracebacks, "
              f"{report['internal_errors_in_planner_log']} internal errors; exit code on SIGINT {exit_code}")
    bad = report["crashes"] or report["hangs"] or report["valid_failures"] or report["unknown_codes"] or report["empty_messages"]
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
