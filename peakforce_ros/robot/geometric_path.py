"""The geometric joint paths that the re-timing follows (toppra spline interpolators).

A path ``q(s)`` (rad) of the path parameter ``s`` (rad of joint-space chord length) from the
start to the goal configuration: a natural cubic spline through way-points
(:func:`joint_path`) or through points of a sampled motion (:func:`joint_path_from_samples`).
"""

from __future__ import annotations

import numpy as np
import toppra

from peakforce_ros.errors import InvalidRequestError
from peakforce_ros.robot.joint_limits import JointLimits


def joint_path(waypoints) -> toppra.SplineInterpolator:
    """The C2 path (natural cubic spline) through joint ``waypoints`` (K, nq), K >= 2, rad.

    The path parameter s is the cumulative joint-space chord length (rad) of the waypoints, so
    ``|q'(s)|`` is about 1. Two waypoints give the straight joint line. Repeated waypoints are
    dropped.
    """
    waypoints = np.atleast_2d(np.asarray(waypoints, dtype=float))
    if waypoints.ndim != 2 or len(waypoints) < 2 or not np.all(np.isfinite(waypoints)):
        raise InvalidRequestError(f"a joint path needs at least two finite waypoints (K, nq), got shape {waypoints.shape}")
    steps = np.linalg.norm(np.diff(waypoints, axis=0), axis=1)
    keep = np.concatenate([[True], steps > 1e-12])
    waypoints = waypoints[keep]
    if len(waypoints) < 2:
        raise InvalidRequestError("the joint path has zero length (all waypoints coincide)")
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(waypoints, axis=0), axis=1))])
    if len(waypoints) == 2:
        arc = np.array([0.0, 0.5 * arc[1], arc[1]])
        waypoints = np.vstack([waypoints[0], 0.5 * (waypoints[0] + waypoints[1]), waypoints[1]])
    return toppra.SplineInterpolator(arc, waypoints, bc_type="natural")


def joint_path_from_samples(positions, knots=80) -> toppra.SplineInterpolator:
    """The geometric path of a sampled joint motion (N, nq), through ``knots`` points equally
    spaced in joint arc length (linear interpolation between samples); the timing is discarded."""
    positions = np.asarray(positions, dtype=float)
    steps = np.linalg.norm(np.diff(positions, axis=0), axis=1)
    arc = np.concatenate([[0.0], np.cumsum(steps)])
    if arc[-1] <= 0.0:
        raise InvalidRequestError("the sampled joint path has zero length")
    keep = np.concatenate([[True], steps > 1e-12 * arc[-1]])
    arc, positions = arc[keep], positions[keep]
    s = np.linspace(0.0, arc[-1], knots)
    waypoints = np.column_stack([np.interp(s, arc, positions[:, j]) for j in range(positions.shape[1])])
    return toppra.SplineInterpolator(s, waypoints, bc_type="natural")


def as_joint_path(path):
    """``path`` if it is already a toppra geometric path, else :func:`joint_path` of its waypoints."""
    if hasattr(path, "path_interval") and callable(path):
        return path
    return joint_path(path)



def path_limit_violation(path, limits: JointLimits, samples=2000):
    """None if the path stays inside the position limits, else (joint index, s, value)."""
    s0, s1 = path.path_interval
    s = np.linspace(s0, s1, samples + 1)
    q = path(s)
    below = q < limits.lower[None, :] - 1e-9
    above = q > limits.upper[None, :] + 1e-9
    bad = below | above
    if not bad.any():
        return None
    k, j = np.argwhere(bad)[0]
    return int(j), float(s[k]), float(q[k, j])
