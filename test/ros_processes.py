"""Test support: a DDS domain of our own on loopback, and node processes started as `ros2 run` would.

Every process the tests start gets ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` and the domain id
reserved here. The id is reserved with an exclusive file lock, so concurrent test runs on one
machine never share a domain.
"""

from __future__ import annotations

import fcntl
import os
import pathlib
import random
import signal
import subprocess
import tempfile
import time

from ament_index_python.packages import get_package_prefix

PACKAGE = "peakforce_ros"
_LOCK_DIR = pathlib.Path(tempfile.gettempdir()) / "peakforce_ros_domains"
_held_locks: list = []


def reserve_domain_id() -> int:
    """Reserve a ROS_DOMAIN_ID in 1..100 for the life of this process and return it."""
    _LOCK_DIR.mkdir(exist_ok=True)
    candidates = list(range(1, 101))
    random.Random(os.getpid()).shuffle(candidates)
    for domain_id in candidates:
        handle = open(_LOCK_DIR / f"{domain_id}.lock", "w")
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            handle.close()
            continue
        _held_locks.append(handle)
        return domain_id
    raise RuntimeError(f"no free ROS_DOMAIN_ID in 1..100 (locks under {_LOCK_DIR})")


def executable_path(executable: str) -> pathlib.Path:
    """Resolve an executable the way `ros2 run peakforce_ros <executable>` does."""
    return pathlib.Path(get_package_prefix(PACKAGE)) / "lib" / PACKAGE / executable


class NodeProcess:
    """A node executable running as its own process, with its output captured to a file."""

    def __init__(self, executable: str, arguments: list[str] | None = None, env: dict | None = None):
        self.executable = executable
        self.log = tempfile.NamedTemporaryFile(prefix=f"{executable}-", suffix=".log", delete=False)
        process_env = dict(os.environ if env is None else env)
        process_env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
        process_env.setdefault("ROS_DOMAIN_ID", os.environ["ROS_DOMAIN_ID"])
        process_env["PYTHONUNBUFFERED"] = "1"
        self.process = subprocess.Popen(
            [str(executable_path(executable)), *(arguments or [])],
            stdout=self.log,
            stderr=subprocess.STDOUT,
            env=process_env,
            start_new_session=True,
        )

    def output(self) -> str:
        """Everything the process printed so far."""
        return pathlib.Path(self.log.name).read_text(errors="replace")

    def running(self) -> bool:
        """True while the process has not exited."""
        return self.process.poll() is None

    def wait_for_output(self, text: str, timeout: float = 20.0) -> bool:
        """Wait until the process printed ``text``; False on timeout or exit."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if text in self.output():
                return True
            if self.process.poll() is not None:
                return text in self.output()
            time.sleep(0.05)
        return False

    def stop(self, timeout: float = 10.0) -> int:
        """SIGINT, then SIGKILL after ``timeout`` seconds; return the exit code."""
        if self.process.poll() is None:
            self.process.send_signal(signal.SIGINT)
            try:
                self.process.wait(timeout)
            except subprocess.TimeoutExpired:
                os.killpg(self.process.pid, signal.SIGKILL)
                self.process.wait(5)
        return self.process.returncode
