"""Test support: a DDS domain of our own on loopback, and node processes started as `ros2 run` would.

Every process the tests start (``NodeProcess``, the package's own, as used by ``make demo``) gets
``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` and the domain id reserved by ``reserve_domain_id``
(an exclusive file lock, so concurrent test runs on one machine never share a domain).
"""

import time

from peakforce_ros.ros.node_processes import NodeProcess, executable_path, reserve_domain_id  # noqa: F401


def wait_until(predicate, timeout: float) -> bool:
    """Poll ``predicate`` every 50 ms until it holds (True) or ``timeout`` seconds have passed (its last value)."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(0.05)
    return predicate()


def started_nodes(arguments: dict):
    """Start ``executable -> argument list`` as NodeProcesses, wait until each is ready, yield them
    (name -> NodeProcess) and stop them all afterwards, also when a start or a test fails. For fixtures."""
    processes = {}
    try:
        for name, args in arguments.items():
            processes[name] = NodeProcess(name, args)
        for name, process in processes.items():
            assert process.wait_for_output("ready", timeout=60), f"{name} did not start:\n{process.output()}"
        yield processes
    finally:
        for process in processes.values():
            process.stop()
