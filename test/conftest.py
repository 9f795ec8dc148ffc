"""Pytest set-up shared by all tests: ROS traffic stays on loopback, in a domain of this run's own."""

import os
import pathlib
import sys

sys.path.insert(0, str(pathlib.Path(__file__).parent))

from ros_processes import reserve_domain_id  # noqa: E402

os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ["ROS_DOMAIN_ID"] = str(reserve_domain_id())

REPO_ROOT = pathlib.Path(__file__).resolve().parents[1]
