"""A plain ``colcon build`` (no --symlink-install) of peakforce_ros, as apt users build it, plans with default parameters.

The package is built into a temporary build/install/log base on top of this checkout's install
(which provides peakforce_interfaces). Its planner_node is started from that install's
``lib/peakforce_ros`` in a clean environment that only sources that install's ``setup.bash``,
so its data files (the two-link URDF) must come from ``share/peakforce_ros`` through the ament index.
"""

import os
import pathlib
import shutil
import signal
import subprocess
import time

import pytest
from peakforce_interfaces.srv import PlanManeuver

from peakforce_ros.ros import client as paper

REPO_ROOT = pathlib.Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def install(tmp_path_factory):
    """The install base of a non-symlink colcon build of peakforce_ros in a temporary folder."""
    base = tmp_path_factory.mktemp("plain_install")
    colcon = shutil.which("colcon")
    assert colcon, "colcon is not on PATH (source scripts/env.sh)"
    # --base-paths REPO_ROOT finds only the root package: colcon does not descend into a package folder.
    build = subprocess.run(
        [colcon, "--log-base", str(base / "log"), "build", "--base-paths", str(REPO_ROOT),
         "--build-base", str(base / "build"), "--install-base", str(base / "install"),
         "--event-handlers", "console_cohesion-"],
        cwd=base, capture_output=True, text=True, timeout=600,
    )
    assert build.returncode == 0, build.stdout + build.stderr
    return base / "install"


def clean_environment() -> dict:
    """Only what a shell needs, the ROS isolation variables and the interpreter's folder on PATH."""
    env = {"HOME": os.environ.get("HOME", "/tmp"), "PATH": "/usr/bin:/bin", "LANG": "C.UTF-8"}
    for name in ("ROS_DOMAIN_ID", "ROS_AUTOMATIC_DISCOVERY_RANGE", "TMPDIR"):
        if name in os.environ:
            env[name] = os.environ[name]
    return env


def sourced(install: pathlib.Path, command: str) -> list:
    return ["bash", "-c", f'source "{install}/setup.bash" && {command}']


def test_the_install_is_a_copy_with_the_data_files(install):
    share = install / "peakforce_ros" / "share" / "peakforce_ros"
    for relative in ("config/urdf/two_link.urdf", "config/planner.yaml", "config/scenarios/paper_two_link.yaml",
                     "launch/peakforce.launch.py", "package.xml"):
        assert (share / relative).is_file(), relative
        assert not (share / relative).is_symlink(), relative
    python = install / "peakforce_ros" / "lib" / "python3.11" / "site-packages" / "peakforce_ros"
    if not python.is_dir():
        python = next((install / "peakforce_ros" / "lib").glob("python3*/site-packages/peakforce_ros"))
    assert not (python / "data_files.py").is_symlink()
    # In the clean, sourced environment the package and its data come from this install.
    executable = install / "peakforce_ros" / "lib" / "peakforce_ros" / "planner_node"
    interpreter = executable.read_text().splitlines()[0].removeprefix("#!").strip()
    probe = subprocess.run(
        sourced(install, f'"{interpreter}" -c "import peakforce_ros.data_files as d; print(d.__file__); print(d.share_directory())"'),
        env=clean_environment(), cwd=install.parent, capture_output=True, text=True, timeout=120,
    )
    module, share_found = probe.stdout.split()
    assert module.startswith(str(install)), probe.stdout + probe.stderr
    assert pathlib.Path(share_found) == share


def test_planner_from_the_plain_install_plans_the_paper_maneuver_with_defaults(install):
    executable = install / "peakforce_ros" / "lib" / "peakforce_ros" / "planner_node"
    assert executable.is_file()
    log = install.parent / "planner_node.log"
    with open(log, "w") as output:
        process = subprocess.Popen(sourced(install, f'exec "{executable}"'), env=clean_environment(),
                                   cwd=install.parent,
                                   stdout=output, stderr=subprocess.STDOUT, start_new_session=True)
    try:
        deadline = time.monotonic() + 60.0
        while "ready:" not in log.read_text() and process.poll() is None and time.monotonic() < deadline:
            time.sleep(0.05)
        assert process.poll() is None and "ready:" in log.read_text(), log.read_text()
        with paper.PlannerClient("plain_install_client", topics=()) as planner_client:
            assert planner_client.wait_for_service(30.0), log.read_text()
            response = planner_client.call(paper.paper_request(), timeout=60.0)
        assert response.error_code == PlanManeuver.Response.SUCCESS, (response.message, log.read_text())
        assert response.peak_base_force > 0.0
    finally:
        if process.poll() is None:
            process.send_signal(signal.SIGINT)
            try:
                process.wait(15)
            except subprocess.TimeoutExpired:
                os.killpg(process.pid, signal.SIGKILL)
                process.wait(5)
    assert "Traceback" not in log.read_text(), log.read_text()
