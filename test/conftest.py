"""Pytest set-up shared by all tests: ROS traffic stays on loopback, in a domain of this run's own."""

import os
import pathlib
import sys

import pytest

sys.path.insert(0, str(pathlib.Path(__file__).parent))

from ros_processes import reserve_domain_id  # noqa: E402

os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ["ROS_DOMAIN_ID"] = str(reserve_domain_id())

REPO_ROOT = pathlib.Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def in_process_planner():
    """A PlannerNode with its default parameters (the paper's two-link arm) in an rclpy context of its own,
    shared by a module's tests; nothing spins it (tests call its methods)."""
    import rclpy

    from peakforce_ros.ros.planner_node import PlannerNode

    context = rclpy.Context()
    rclpy.init(context=context)
    planner = PlannerNode(context=context)
    yield planner
    planner.destroy_node()
    rclpy.try_shutdown(context=context)
