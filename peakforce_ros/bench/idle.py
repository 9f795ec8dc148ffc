"""Benchmark: CPU cost of the idle nodes while /joint_states flows at 100 Hz.

Starts planner_node, checker_node and fake_arm (installed parameter files; the fake arm publishes
/joint_states at 100 Hz), lets them settle, then reads each process's CPU time (user + system,
/proc/<pid>/stat) over ``--seconds`` (default 30) of wall time with no request: the cost of
receiving /joint_states and of spinning; a node's child processes (the planner's sampling workers)
count with it. Prints each node's share of one core and the load average before and after. Target (issue 12): the idle planner at most 5 % of a core. With ``--check`` the
exit code is 1 when the target is missed. Needs ROS_DOMAIN_ID (source scripts/env.sh). Linux only.
"""

from __future__ import annotations

import argparse
import os
import sys
import time

from peakforce_ros.ros.node_processes import start_nodes, stop_nodes

TARGET_PLANNER_SHARE = 0.05
SETTLE_S = 3.0


def cpu_seconds(pid: int) -> float:
    """User + system CPU time (s) of process ``pid`` so far."""
    with open(f"/proc/{pid}/stat") as stat:
        fields = stat.read().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def child_pids(pid: int) -> list:
    """The ids of process ``pid``'s children (e.g. the planner's sampling workers), from /proc."""
    children = []
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            with open(f"/proc/{entry}/stat") as stat:
                if int(stat.read().rsplit(")", 1)[1].split()[1]) == pid:
                    children.append(int(entry))
        except (FileNotFoundError, ProcessLookupError, ValueError):
            continue
    return children


def tree_cpu_seconds(pid: int, children: list) -> float:
    """:func:`cpu_seconds` of ``pid`` and of its ``children`` still running."""
    total = cpu_seconds(pid)
    for child in children:
        try:
            total += cpu_seconds(child)
        except FileNotFoundError:
            pass
    return total


def measure(seconds: float) -> tuple:
    """(node name -> share of one core (0..1) over ``seconds`` of idle running, its own and its child
    processes'; node name -> how many child processes it has)."""
    processes = start_nodes()
    try:
        for name, process in processes.items():
            if not process.wait_for_output("ready", timeout=60.0):
                raise RuntimeError(f"{name} did not start:\n{process.output()}")
        time.sleep(SETTLE_S)
        children = {name: child_pids(p.process.pid) for name, p in processes.items()}
        before = {name: tree_cpu_seconds(p.process.pid, children[name]) for name, p in processes.items()}
        started = time.monotonic()
        time.sleep(seconds)
        elapsed = time.monotonic() - started
        shares = {name: (tree_cpu_seconds(p.process.pid, children[name]) - before[name]) / elapsed
                  for name, p in processes.items()}
        for name, process in processes.items():
            if not process.running():
                raise RuntimeError(f"{name} exited during the measurement:\n{process.output()}")
        return shares, {name: len(pids) for name, pids in children.items()}
    finally:
        stop_nodes(processes)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seconds", type=float, default=30.0, help="measured wall time (default 30 s)")
    parser.add_argument("--check", action="store_true", help="exit 1 if the idle planner uses more than 5 %% of a core")
    args = parser.parse_args(argv)
    if "ROS_DOMAIN_ID" not in os.environ:
        print("peakforce-bench-idle: ROS_DOMAIN_ID is not set; source scripts/env.sh first", file=sys.stderr)
        return 2
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    load_before = os.getloadavg()[0]
    shares, children = measure(args.seconds)
    load_after = os.getloadavg()[0]
    print(f"idle CPU with /joint_states at 100 Hz, {args.seconds:g} s measured, no requests "
          f"({os.cpu_count()} cores, load average {load_before:.2f} before, {load_after:.2f} after):")
    for name, share in shares.items():
        target = f" (target <= {100 * TARGET_PLANNER_SHARE:.0f} %)" if name == "planner_node" else ""
        with_children = f", with its {children[name]} child process(es)" if children[name] else ""
        print(f"  {name:13s} {100 * share:5.1f} % of one core{with_children}{target}")
    met = shares["planner_node"] <= TARGET_PLANNER_SHARE
    print(f"  target met: {'yes' if met else 'no'}")
    return 1 if args.check and not met else 0


if __name__ == "__main__":
    sys.exit(main())
