"""Start the package's nodes as separate processes, resolved as `ros2 run peakforce_ros <exe>` resolves them.

For `make demo`, the service-latency benchmark, the fuzz script and the tests. Every process runs with ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST and the
caller's ROS_DOMAIN_ID, in its own session, with its output in a log file.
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

from peakforce_ros.data_files import data_file

PACKAGE = "peakforce_ros"
DOMAIN_LOCK_DIR = pathlib.Path(tempfile.gettempdir()) / "peakforce_ros_domains"
_held_domain_locks: list = []


def reserve_domain_id() -> int:
    """Reserve a ROS_DOMAIN_ID in 1..100 for the life of this process and return it.

    The id is held with an exclusive file lock under DOMAIN_LOCK_DIR, so concurrent test runs,
    fuzz runs and benchmarks on one machine never share a DDS domain.
    """
    DOMAIN_LOCK_DIR.mkdir(exist_ok=True)
    candidates = list(range(1, 101))
    random.Random(os.getpid()).shuffle(candidates)
    for domain_id in candidates:
        handle = open(DOMAIN_LOCK_DIR / f"{domain_id}.lock", "w")
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            handle.close()
            continue
        _held_domain_locks.append(handle)
        return domain_id
    raise RuntimeError(f"no free ROS_DOMAIN_ID in 1..100 (locks under {DOMAIN_LOCK_DIR})")


def executable_path(executable: str) -> pathlib.Path:
    """``<prefix>/lib/peakforce_ros/<executable>`` of the package's ament prefix."""
    return pathlib.Path(get_package_prefix(PACKAGE)) / "lib" / PACKAGE / executable


def config_path(name: str) -> pathlib.Path:
    """A node parameter file, e.g. ``config_path("planner.yaml")`` (see :func:`peakforce_ros.data_files.share_directory`)."""
    return data_file("config", name)


def params_file_arguments(*names: str) -> list[str]:
    """``--ros-args --params-file <share>/config/<name> ...`` for the given parameter files."""
    arguments = ["--ros-args"]
    for name in names:
        arguments += ["--params-file", str(config_path(name))]
    return arguments


class NodeProcess:
    """A node executable running as its own process; ``stop()`` sends SIGINT, then SIGKILL."""

    def __init__(self, executable: str, arguments=None):
        self.executable = executable
        self.log = tempfile.NamedTemporaryFile(prefix=f"{executable}-", suffix=".log", delete=False)
        env = dict(os.environ)
        env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
        if "ROS_DOMAIN_ID" not in env:
            raise RuntimeError("ROS_DOMAIN_ID is not set: source scripts/env.sh first")
        env["PYTHONUNBUFFERED"] = "1"
        self.process = subprocess.Popen(
            [str(executable_path(executable)), *(arguments or [])],
            stdout=self.log, stderr=subprocess.STDOUT, env=env, start_new_session=True,
        )

    def output(self) -> str:
        return pathlib.Path(self.log.name).read_text(errors="replace")

    def running(self) -> bool:
        return self.process.poll() is None

    def wait_for_output(self, text: str, timeout: float = 30.0) -> bool:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if text in self.output():
                return True
            if not self.running():
                return text in self.output()
            time.sleep(0.05)
        return False

    def stop(self, timeout: float = 10.0) -> int:
        if self.process.poll() is None:
            self.process.send_signal(signal.SIGINT)
            try:
                self.process.wait(timeout)
            except subprocess.TimeoutExpired:
                os.killpg(self.process.pid, signal.SIGKILL)
                self.process.wait(5)
        return self.process.returncode


#: The base F/T sensor topic of ``sim_arm`` (config/sim_arm.yaml).
SIM_WRENCH_TOPIC = "/base_ft_sensor/wrench"
#: sim_arm's batches of the same sensor samples (one BaseWrenchProfile per 10 ms tick), what the checker reads.
SIM_WRENCH_BATCH_TOPIC = "/base_ft_sensor/wrench_batch"


def start_nodes(*, planner=True, checker=True, fake_arm=True, sim_arm=False) -> dict:
    """Start the requested nodes with their installed parameter files; returns name -> NodeProcess.

    ``sim_arm``: also the MuJoCo arm, and the checker then reads its F/T sensor too (``wrench_topic``, taken
    from the batches on ``wrench_batch_topic``)."""
    processes = {}
    try:
        if planner:
            processes["planner_node"] = NodeProcess("planner_node", params_file_arguments("planner.yaml"))
        if checker:
            arguments = params_file_arguments("checker.yaml")
            if sim_arm:
                arguments += ["-p", f"wrench_topic:={SIM_WRENCH_TOPIC}", "-p", f"wrench_batch_topic:={SIM_WRENCH_BATCH_TOPIC}"]
            processes["checker_node"] = NodeProcess("checker_node", arguments)
        if fake_arm:
            processes["fake_arm"] = NodeProcess("fake_arm", params_file_arguments("fake_arm.yaml"))
        if sim_arm:
            processes["sim_arm"] = NodeProcess("sim_arm", params_file_arguments("sim_arm.yaml"))
    except BaseException:
        stop_nodes(processes)
        raise
    return processes


def stop_nodes(processes: dict) -> dict:
    """Stop every process (each one even if another fails to stop); returns name -> exit code."""
    codes = {}
    for name, process in processes.items():
        try:
            codes[name] = process.stop()
        except Exception as exc:  # keep stopping the others
            codes[name] = f"stop failed: {exc}"
    return codes
