"""`make demo` (python -m peakforce_ros.demo): the summary, the OK verdict, exit codes, and no process left behind."""

import os
import pathlib
import re
import signal
import subprocess
import sys
import time

REPO_ROOT = pathlib.Path(__file__).resolve().parents[1]
NODE_EXECUTABLES = ("lib/peakforce_ros/planner_node", "lib/peakforce_ros/checker_node", "lib/peakforce_ros/fake_arm",
                    "lib/peakforce_ros/sim_arm")


def node_processes_in_our_domain() -> list[int]:
    """PIDs of node executables running with this test run's ROS_DOMAIN_ID."""
    marker = f"ROS_DOMAIN_ID={os.environ['ROS_DOMAIN_ID']}".encode()
    found = []
    for entry in pathlib.Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            cmdline = (entry / "cmdline").read_bytes()
            environ = (entry / "environ").read_bytes()
        except OSError:
            continue
        if any(exe.encode() in cmdline for exe in NODE_EXECUTABLES) and marker in environ.split(b"\0"):
            found.append(int(entry.name))
    return found


def start_demo():
    return subprocess.Popen([sys.executable, "-m", "peakforce_ros.demo"], cwd=REPO_ROOT, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True, env=dict(os.environ))


def test_demo_prints_a_computed_summary_and_ends_with_the_ok_verdict():
    demo = start_demo()
    try:
        output, _ = demo.communicate(timeout=120)
    finally:
        demo.kill()
    lines = output.strip().splitlines()
    assert demo.returncode == 0, output
    assert lines[-2].startswith("checker verdict (executed motion): OK"), output
    last = lines[-1]
    assert last.startswith("sensor verdict (MuJoCo): OK: measured peak base force "), output
    measured, planned = (float(v) for v in re.match(
        r"sensor verdict \(MuJoCo\): OK: measured peak base force ([0-9.]+) N vs planned ([0-9.]+) N", last).groups())
    assert abs(measured / planned - 1.0) < 0.01, last
    text = "\n".join(lines)
    for label in ("robot:            two_link", "duration:         5.000 s", "peak base force:", "via time:", "planning time:"):
        assert label in text, output
    assert node_processes_in_our_domain() == []


def test_demo_stops_every_node_when_it_is_terminated():
    demo = start_demo()
    try:
        deadline = time.monotonic() + 90
        seen = ""
        while time.monotonic() < deadline and "executing on the MuJoCo arm" not in seen:
            line = demo.stdout.readline()
            if not line:
                break
            seen += line
        assert "executing on the MuJoCo arm" in seen, seen
        assert node_processes_in_our_domain(), "the demo's nodes should be running"
        demo.send_signal(signal.SIGTERM)
        rest, _ = demo.communicate(timeout=60)
    finally:
        demo.kill()
    assert demo.returncode != 0
    assert "checker verdict" not in rest
    assert node_processes_in_our_domain() == []
