"""The workspace: the interfaces build and import, the executables resolve as `ros2 run` does and stop on SIGINT."""

import os
import pathlib
import signal
import subprocess
import time

import pytest
import rclpy

from ros_processes import NodeProcess, executable_path

REPO_ROOT = pathlib.Path(__file__).resolve().parents[1]

NODES = {"planner_node": "peakforce_planner", "checker_node": "reaction_checker", "fake_arm": "fake_arm"}


def test_interfaces_import_after_sourcing_install_setup():
    """A fresh shell that sources install/setup.bash imports the generated types and their constants."""
    script = (
        "from peakforce_interfaces.srv import PlanManeuver\n"
        "from peakforce_interfaces.msg import ObstacleBox, BaseWrenchProfile, CMViaConstraint\n"
        "r = PlanManeuver.Response\n"
        "print(r.SUCCESS, r.INVALID_REQUEST, r.TIMED_OUT, r.INTERNAL_ERROR)\n"
        "q = PlanManeuver.Request()\n"
        "print(q.method == '', q.circle_segments, q.time_steps, q.via_samples)\n"
        "b = ObstacleBox(); print(type(b.size).__name__, type(b.pose).__name__)\n"
        "w = BaseWrenchProfile(); print(w.peak_force)\n"
    )
    env = {"HOME": os.environ.get("HOME", "/root"), "PATH": "/usr/bin:/bin",
           "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST", "ROS_DOMAIN_ID": os.environ["ROS_DOMAIN_ID"]}
    result = subprocess.run(
        ["bash", "-c", f"source install/setup.bash && .venv/bin/python -c \"{script}\""],
        cwd=REPO_ROOT, env=env, capture_output=True, text=True, timeout=60,
    )
    assert result.returncode == 0, result.stderr
    assert result.stdout.split("\n")[:4] == ["1 -1 -10 -99", "True -1 -1 -1", "Vector3 Pose", "0.0"]


@pytest.mark.parametrize("executable", sorted(NODES))
def test_executable_resolves_like_ros2_run(executable):
    path = executable_path(executable)
    assert path.is_file() and os.access(path, os.X_OK), path


@pytest.mark.parametrize("executable", sorted(NODES))
def test_node_starts_joins_graph_and_stops_on_sigint(executable):
    """The node appears in the ROS graph under its name, then exits with 0 on SIGINT, quietly (no
    traceback, no leak report of a library's bindings at the interpreter's exit)."""
    process = NodeProcess(executable)
    rclpy.init()
    observer = rclpy.create_node("foundation_observer")
    try:
        deadline = time.monotonic() + 30.0
        seen = False
        while time.monotonic() < deadline and not seen:
            rclpy.spin_once(observer, timeout_sec=0.1)
            seen = NODES[executable] in observer.get_node_names()
            assert process.process.poll() is None, process.output()
        assert seen, f"node {NODES[executable]} never joined the graph:\n{process.output()}"
        process.process.send_signal(signal.SIGINT)
        assert process.process.wait(15) == 0, process.output()
        assert "Traceback" not in process.output(), process.output()
        assert "leaked" not in process.output(), process.output()
    finally:
        process.stop()
        observer.destroy_node()
        rclpy.try_shutdown()
