"""Benchmark: round-trip latency of /peakforce_planner/plan_maneuver for the paper's two-link maneuver.

Starts its own planner_node (installed config/planner.yaml), then for each case makes ``--warmup``
calls that are not counted and ``--calls`` sequential calls (explicit start, 5 s), and prints a
table of the round trip measured by the client (p50, p95, p99, max) and the planner's own
planning_time (p50), with the machine's load average. Cases: the paper maneuver with its CM via
(d_obs, h_obs) = (2.82, 1.3), and over the paper's table as a box (the via derived by the planner);
each by a client that only calls the service and by one that also subscribes to the plan topics
(trajectory, wrench profile, markers: it receives, and pays for, every plan twice). The two clients
run in processes of their own, as two users would: in one process the subscriber's deserialisation of
every plan's topics (both clients' plans) would share the interpreter lock with the service-only
client's response and be counted in its round trip. The four rows take turns call by call.
Targets (2-core machine): with the CM via p50 <= 25 ms and p99 <= 75 ms, with the table box
p50 <= 40 ms (the service-only client). With ``--check`` the exit code is 1 when a target is
missed. Needs ROS_DOMAIN_ID (source scripts/env.sh).

``--breakdown`` instead plans the same requests in-process (a PlannerNode of this process, no
service, no hand-offs) and prints the median CPU time (``time.process_time``, which other jobs
inflate less than wall time) of each step a round trip goes through, with the time a full garbage
collection of this process takes before and after ``gc.freeze()`` (the planner's steps run with the
collector set up as in the planner node's process, the client's deserialisation with Python's defaults).
"""

from __future__ import annotations

import argparse
import gc
import json
import os
import subprocess
import sys
import tempfile
import time
from contextlib import contextmanager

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
#: The plan topics the subscribing client receives.
PLAN_TOPICS = ("trajectory", "base_wrench_profile", "markers")


def timed_call(client: PlannerClient, request) -> dict:
    """One service call: round trip (s, perf_counter around the call), planning_time (s), error code and message."""
    started = time.perf_counter()
    response = client.call(request, timeout=30.0)
    elapsed = time.perf_counter() - started
    return {"round_trip": elapsed, "planning_time": response.planning_time, "error_code": response.error_code,
            "message": response.message}


def serve_calls(topics) -> int:
    """The other client process: subscribes to ``topics``, then makes one call per case name read from stdin
    and writes its :func:`timed_call` as one JSON line to stdout (first line: whether the service answered)."""
    requests = {case: make_request() for case, make_request in CASES.items()}
    with PlannerClient("peakforce_latency_subscribed", topics=topics) as client:
        print(json.dumps({"ready": client.wait_for_service(60.0)}), flush=True)
        for line in sys.stdin:
            print(json.dumps(timed_call(client, requests[line.strip()])), flush=True)
    return 0


class ClientProcess:
    """A :func:`serve_calls` client in a process of its own (same interpreter, environment and ROS domain)."""

    def __init__(self, topics):
        self.process = subprocess.Popen(
            [sys.executable, "-m", "peakforce_ros.bench.service", "--serve-calls", ",".join(topics)],
            stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True, env=dict(os.environ),
        )
        if not self._reply().get("ready"):
            raise RuntimeError("the subscribing client saw no /peakforce_planner/plan_maneuver service")

    def _reply(self) -> dict:
        for line in self.process.stdout:
            if line.startswith("{"):
                return json.loads(line)
        raise RuntimeError(f"the subscribing client process ended (exit code {self.process.wait()})")

    def call(self, case: str) -> dict:
        self.process.stdin.write(case + "\n")
        self.process.stdin.flush()
        return self._reply()

    def close(self) -> None:
        if self.process.poll() is None:
            self.process.stdin.close()
            try:
                self.process.wait(10.0)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait(5.0)


def measure(calls: int, warmup: int) -> list[dict]:
    """One row per (case, client): round-trip and planning_time seconds of ``calls`` counted calls.

    The service-only client runs in this process, the subscribing one in a :class:`ClientProcess`.
    The four (case, client) pairs take turns call by call, so a change of machine load hits all alike.
    """
    processes = start_nodes(checker=False, fake_arm=False)
    client = subscribed_client = None
    try:
        if not processes["planner_node"].wait_for_output("ready", timeout=60.0):
            raise RuntimeError(f"planner_node did not start:\n{processes['planner_node'].output()}")
        client = PlannerClient("peakforce_latency", topics=())
        if not client.wait_for_service(60.0):
            raise RuntimeError("no /peakforce_planner/plan_maneuver service")
        subscribed_client = ClientProcess(PLAN_TOPICS)
        requests = {case: make_request() for case, make_request in CASES.items()}
        calls_of = {False: lambda case: timed_call(client, requests[case]), True: subscribed_client.call}
        rows = [{"case": case, "subscribed": subscribed, "round_trips": [], "planning_times": []}
                for subscribed in (False, True) for case in CASES]
        indices = range(warmup + calls)
        if sys.stderr.isatty():  # progress on a terminal only, quiet in pipes and CI
            from tqdm import tqdm

            indices = tqdm(indices, desc="plan_maneuver calls", file=sys.stderr, leave=False)
        for index in indices:
            for row in rows:
                result = calls_of[row["subscribed"]](row["case"])
                if result["error_code"] != PlanManeuver.Response.SUCCESS:
                    raise RuntimeError(f"{row['case']}: call {index} failed ({result['error_code']}): {result['message']}")
                if index >= warmup:
                    row["round_trips"].append(result["round_trip"])
                    row["planning_times"].append(result["planning_time"])
        load = os.getloadavg()
        for row in rows:
            row["round_trips"], row["planning_times"] = np.array(row["round_trips"]), np.array(row["planning_times"])
            row["load"] = load
        return rows
    finally:
        if subscribed_client is not None:
            subscribed_client.close()
        if client is not None:
            client.close()
        stop_nodes(processes)


#: The steps of ``--breakdown``, in the order a round trip goes through them (True: on the critical path).
BREAKDOWN_STEPS = {
    "parse, checks": True, "received log line": True, "plan_maneuver": True, "response messages": True,
    "serialise response": True, "deserialise response": True, "plan log line, display topics": False,
}


@contextmanager
def console_log_to_file():
    """Send this process's standard error (where rcutils writes the in-process node's log lines) to a
    temporary file while the block runs, as ``ros2 run``'s log file would take them, so that the
    breakdown's table is not buried under a few hundred INFO lines; the writes still cost what they cost."""
    sys.stderr.flush()
    saved = os.dup(2)
    with tempfile.TemporaryFile() as log_file:
        os.dup2(log_file.fileno(), 2)
        try:
            yield
        finally:
            sys.stderr.flush()
            os.dup2(saved, 2)
            os.close(saved)


def breakdown(calls: int) -> list[str]:
    """Markdown lines: median CPU ms of each step of a request, planned in-process ``calls`` times per case."""
    import rclpy
    from rclpy.serialization import deserialize_message, serialize_message

    import peakforce_ros.robot
    from peakforce_ros.ros import responses
    from peakforce_ros.ros.log_lines import INFO, log_line
    from peakforce_ros.ros.planner_node import GC_YOUNG_THRESHOLD, PlannerNode, settle_garbage_collector

    steps = {}

    def timed(name, function):
        def run(*args, **kwargs):
            started = time.process_time()
            try:
                return function(*args, **kwargs)
            finally:
                steps.setdefault(name, []).append(time.process_time() - started)
        return run

    context = rclpy.Context()
    rclpy.init(context=context)
    node = PlannerNode(context=context)
    objects = len(gc.get_objects())
    started = time.process_time()
    gc.collect()
    unfrozen = time.process_time() - started
    threshold = gc.get_threshold()
    settle_garbage_collector()  # as the planner node's process does after start-up
    started = time.process_time()
    gc.collect()
    frozen = time.process_time() - started
    originals = peakforce_ros.robot.plan_maneuver, responses.success_response
    peakforce_ros.robot.plan_maneuver = timed("plan_maneuver", originals[0])
    responses.success_response = timed("response messages", originals[1])
    lines = ["`peakforce-bench-service --breakdown`: median CPU ms per step over "
             f"{calls} in-process plans per case (load average {os.getloadavg()[0]:.2f} at start)", "",
             "| case | " + " | ".join(f"{name}{'' if critical else ' (after the answer)'}"
                                   for name, critical in BREAKDOWN_STEPS.items()) + " | sum on the critical path |",
             "|---" * (len(BREAKDOWN_STEPS) + 2) + "|"]
    try:
        for case, make_request in CASES.items():
            request = make_request()
            steps.clear()
            for index in range(calls + 2):  # two warm-up plans
                started = time.process_time()
                response, display = node.plan(request, time.monotonic())
                whole = time.process_time() - started
                if response.error_code != PlanManeuver.Response.SUCCESS:
                    raise RuntimeError(f"{case}: {response.message}")
                steps.setdefault("whole plan()", []).append(whole)
                # the line the node logs when it takes a request from the middleware, before any work (as the node does)
                timed("received log line", log_line)(node.get_logger(), INFO, f"plan_maneuver {index:012d}: received")
                serialised = timed("serialise response", serialize_message)(response)
                gc.set_threshold(*threshold)  # a client's process keeps Python's collector settings
                timed("deserialise response", deserialize_message)(serialised, PlanManeuver.Response)
                settle_garbage_collector()
                started = time.process_time()
                node.log_plan(f"{index:012d}", response)
                display()
                steps.setdefault("plan log line, display topics", []).append(time.process_time() - started)
            medians = {name: 1e3 * float(np.median(values[2:])) for name, values in steps.items()}
            medians["parse, checks"] = medians["whole plan()"] - medians["plan_maneuver"] - medians["response messages"]
            critical = sum(medians[name] for name, on_path in BREAKDOWN_STEPS.items() if on_path)
            lines.append(f"| {case} | " + " | ".join(f"{medians[name]:.2f}" for name in BREAKDOWN_STEPS)
                         + f" | {critical:.2f} |")
    finally:
        gc.unfreeze()
        gc.set_threshold(*threshold)
        peakforce_ros.robot.plan_maneuver, responses.success_response = originals
        node.destroy_node()
        rclpy.try_shutdown(context=context)
    lines += ["", f"A full garbage collection of this process with a planner node ({objects} objects): "
              f"{1e3 * unfrozen:.1f} ms CPU; after gc.freeze(), as the planner node does: {1e3 * frozen:.2f} ms "
              f"(the steps above ran frozen, with the young generation's threshold at {GC_YOUNG_THRESHOLD}, as there)."]
    return lines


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
    parser.add_argument("--breakdown", action="store_true",
                        help="CPU time of each step of a request, planned in-process (no service calls)")
    parser.add_argument("--serve-calls", metavar="TOPICS", help=argparse.SUPPRESS)  # the subscribing client's process
    args = parser.parse_args(argv)
    if args.serve_calls is not None:
        return serve_calls(tuple(topic for topic in args.serve_calls.split(",") if topic))
    if args.calls < 1 or args.warmup < 0:
        print("peakforce-bench-service: --calls must be >= 1 and --warmup >= 0", file=sys.stderr)
        return 2
    if "ROS_DOMAIN_ID" not in os.environ:
        print("peakforce-bench-service: ROS_DOMAIN_ID is not set; source scripts/env.sh first", file=sys.stderr)
        return 2
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    if args.breakdown:
        with console_log_to_file():
            lines = breakdown(args.calls)
        print("\n".join(lines))
        return 0
    lines, met = table(measure(args.calls, args.warmup), args.calls, args.warmup)
    print("\n".join(lines))
    print(f"\ntargets met: {'yes' if met else 'no'}")
    return 1 if args.check and not met else 0


if __name__ == "__main__":
    sys.exit(main())
