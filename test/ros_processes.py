"""Test support: a DDS domain of our own on loopback, and node processes started as `ros2 run` would.

Every process the tests start (``NodeProcess``, the package's own, as used by ``make demo``) gets
``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` and the domain id reserved by ``reserve_domain_id``
(an exclusive file lock, so concurrent test runs on one machine never share a domain).
"""

from peakforce_ros.ros.node_processes import NodeProcess, executable_path, reserve_domain_id  # noqa: F401
