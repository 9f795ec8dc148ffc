"""A process that only calls the planner (``peakforce_ros.ros.client``) does not load the solvers.

The service round trip's p99 is set by the client process's full garbage collections, whose cost grows
with the objects it holds: scipy, clarabel and highspy doubled them (60k against 32k objects)."""

import os
import subprocess
import sys


def test_the_client_imports_no_solver_and_the_planner_still_finds_them():
    script = (
        "import gc, sys\n"
        "import peakforce_ros.ros.client\n"
        "loaded = [m for m in ('scipy', 'clarabel', 'highspy', 'pinocchio', 'ompl') if m in sys.modules]\n"
        "print(loaded, len(gc.get_objects()))\n"
        "from peakforce_ros.cm_planner import minimum_time, plan\n"
        "print(plan.__module__, minimum_time.__module__, 'scipy' in sys.modules)\n"
    )
    result = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=60,
                            env=dict(os.environ))
    assert result.returncode == 0, result.stderr
    first, second = result.stdout.splitlines()[:2]
    assert first.startswith("[] "), first
    assert second == "peakforce_ros.cm_planner.planner peakforce_ros.cm_planner.planner True"
