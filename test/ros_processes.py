"""Test support: a DDS domain of our own on loopback, and node processes started as `ros2 run` would.

Every process the tests start (``NodeProcess``, the package's own, as used by ``make demo``) gets
``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` and the domain id reserved here. The id is reserved with
an exclusive file lock, so concurrent test runs on one machine never share a domain.
"""

from __future__ import annotations

import fcntl
import os
import pathlib
import random
import tempfile

from peakforce_ros.ros.node_processes import NodeProcess, executable_path  # noqa: F401 (re-exported for the tests)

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
