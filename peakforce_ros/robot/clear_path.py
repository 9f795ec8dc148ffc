"""A joint path from the start to the goal pushed clear of the boxes and of the robot itself.

Sequential convex programming (TrajOpt-style) over the way-points ``q_0 .. q_K`` of a polyline
in joint space, from a warm start (the straight joint line, or the SCP path of :mod:`.joint_path`):

    minimise    sum_k |q_{k+1} - q_k|^2  +  w  sum_{i, p} max(0, d_safe_p - d_p(q_i))
    subject to  q_0, q_K fixed (start and goal),
                lower + margin <= q_k <= upper - margin   (or as far out as the warm start's q_k),

over the check points ``q_i`` (the way-points and :data:`SEGMENT_CHECKS` points inside every segment,
so the segments come clear too) and the collision pairs ``p`` of a
:class:`.obstacles.CollisionChecker` (robot geometry against box, and the self-collision pairs).
``d_p`` is the signed distance (m; negative in penetration) of the pair's convex hulls
(:func:`.obstacles.hull_geometry`: a hull holds its mesh, so the mesh is at least as far) and
``d_safe_p`` the pair's margin plus ``clearance``.

Each subproblem is a QP in the steps ``dq_k`` with a trust region ``|dq_k|_inf <= rho``: the
distances linearised at the iterate, ``d_p + n^T (J_2 - J_1) dq_i >= d_safe_p - t``, ``t >= 0``
(the contact normal ``n`` from coal, pointing from the robot geometry to the box or the other link,
the witness points' Jacobians from Pinocchio, base frame), the violations ``t`` an exact (L1)
penalty, so every subproblem is feasible. Solved by Clarabel: the length term's Hessian is built
once per shape and kept, the distance rows (only the pairs near at each check point: their number
changes from iterate to iterate) are assembled per subproblem. A step is kept when it lowers the
true merit (the distances recomputed), else the trust region shrinks.

A pair's distance at a check point is queried only when it can matter: the last distance found
there, less how far the pair can have approached since (its geometries' sweep radii times the
joint change, :func:`.obstacles.geometry_sweep_radii`), and the pair's bounding spheres, bound it
from below; above the safe distance plus what a step can change, it adds no row and no penalty.

The objective pulls the path towards the locally shortest one around the boxes, few way-points
(:data:`INTERVALS`) keep the spline through them smooth: a path along which the force-minimal
re-timing needs little CM acceleration. The result is a polyline; whether the motion along it is
clear is for the certified check of the caller (the distances here are the hulls' at the check
points only).
"""

from __future__ import annotations

import functools
import time
from dataclasses import dataclass

import clarabel
import numpy as np
import pinocchio as pin
import scipy.sparse as sp

from peakforce_ros.robot.joint_path import LIMIT_MARGIN, solved_step
from peakforce_ros.robot.obstacles import approach_rate, bounding_spheres, geometry_sweep_radii, hull_geometry

#: Intervals of the polyline (its way-points: INTERVALS + 1, start and goal fixed).
INTERVALS = 8
#: Check points inside each segment (equally spaced), on top of the way-points.
SEGMENT_CHECKS = 3
#: m: the clearance (on top of a pair's margin) the distance rows ask for: the spline through the
#: polyline rounds its corners, and the motion between the check points sweeps.
CLEARANCE = 0.02
#: Weight (per metre below the safe distance) of the distance penalty against the squared joint
#: path length (rad^2).
DISTANCE_WEIGHT = 1000.0
#: A pair gets a distance row at a check point where its distance is within this fraction of the
#: robot's size (``RobotModel.reach_scale``) of its safe distance (a step within the trust region can
#: bring it that close; where a step brings a farther pair closer, the next iterate has its row).
ACTIVATION = 0.05
#: Trust region (rad, largest joint step per way-point): first, largest, smallest.
TRUST_FIRST, TRUST_MAX, TRUST_MIN = 0.2, 0.6, 1e-3
#: The iteration stops once clear and a step gains less than this fraction of the merit.
RELATIVE_GAIN = 1e-2
#: At most this many QP subproblems.
MAX_ITERATIONS = 8


@dataclass(frozen=True)
class ClearJointPath:
    """Way-points ``q`` (K+1, nq; rad) of the polyline from start to goal; ``clearance`` (m): the
    smallest distance above its margin of any pair at any check point (the hulls'; negative: in
    contact there); ``iterations`` (QP subproblems), ``distance_queries`` (coal pair queries) and
    ``solve_s`` (s, wall time)."""

    q: np.ndarray
    clearance: float
    iterations: int
    distance_queries: int
    solve_s: float

    @property
    def clear(self) -> bool:
        """True if every pair keeps its margin at every check point (the hulls' distances)."""
        return self.clearance >= 0.0


class _PairDistances:
    """Signed distances (m) and their gradients (m/rad) of a checker's pairs on the links' convex
    hulls, at a fixed set of check points whose configurations change from iterate to iterate.

    ``at(i, q, reach)``: at check point ``i`` now at ``q``, the pairs that may lie within ``reach``
    (m, per pair) of their safe distance: (pair indices, distances, gradients (n, nq)); the pairs
    left out are farther than that (a lower bound says so)."""

    def __init__(self, robot, checker, clearance, n_checks):
        self.robot = robot
        self.geometry = hull_geometry(robot, checker)
        self.data = self.geometry.createData()
        self.model_data = robot.model.createData()
        objects = self.geometry.geometryObjects
        pairs = self.geometry.collisionPairs
        self.first = np.array([int(p.first) for p in pairs], dtype=int)
        self.second = np.array([int(p.second) for p in pairs], dtype=int)
        self.first_joint = np.array([int(objects[int(a)].parentJoint) for a in self.first], dtype=int)
        self.second_joint = np.array([int(objects[int(b)].parentJoint) for b in self.second], dtype=int)
        self.is_box = np.array([objects[int(b)].name.startswith("box:") for b in self.second], dtype=bool)
        self.margins = np.where(self.is_box, checker.margin, checker.self_margin)
        self.safe = self.margins + float(clearance)
        self.centres, radii = bounding_spheres(self.geometry)
        self.radius = radii[self.first] + radii[self.second]
        carried = geometry_sweep_radii(robot)
        robot_count = self.robot_count = len(carried)  # the robot's geometries come first, then the boxes
        # the boxes' bounding-sphere centres (base frame; they do not move), the links' filled in per query
        self.box_centres = np.zeros((len(objects), 3))
        for g in range(robot_count, len(objects)):
            self.box_centres[g] = objects[g].placement.act(self.centres[g])
        # per pair, how far (m per rad of each joint) its two geometries can approach (boxes do not move)
        self.pair_radii = np.array([carried[a] + (carried[b] if b < robot_count else 0.0)
                                    for a, b in zip(self.first, self.second)]).reshape(len(self.first), robot.nq)
        # per check point, a lower bound (m) on each pair's distance at the configuration ``seen``
        self.known = np.full((n_checks, len(self.first)), -np.inf)
        self.seen = np.zeros((n_checks, robot.nq))
        self.queries = 0

    @property
    def count(self) -> int:
        return len(self.first)

    def at(self, i, q, reach):
        bound = self.known[i] - self.pair_radii @ np.abs(q - self.seen[i])
        due = bound < self.safe + reach
        if not due.any():
            return np.zeros(0, dtype=int), np.zeros(0), np.zeros((0, self.robot.nq))
        model, data, geometry, gdata = self.robot.model, self.model_data, self.geometry, self.data
        pin.forwardKinematics(model, data, q)
        pin.updateGeometryPlacements(model, data, geometry, gdata)
        placements = gdata.oMg
        centres = self.box_centres.copy()  # the boxes' are fixed; the links' where a due pair needs them
        robot_count = self.robot_count
        for g in set(self.first[due].tolist()) | set(self.second[due].tolist()):
            if g < robot_count:
                centres[g] = placements[g].act(self.centres[g])
        spheres = np.linalg.norm(centres[self.first] - centres[self.second], axis=1) - self.radius
        bound = np.where(due, np.maximum(bound, spheres), bound)
        near = np.flatnonzero(bound < self.safe + reach)
        count = near.size
        distances = np.empty(count)
        points = np.empty((count, 2, 3))
        normals = np.empty((count, 3))
        for row, p in enumerate(near.tolist()):
            result = pin.computeDistance(geometry, gdata, p)
            distances[row] = bound[p] = result.min_distance
            # coal's normal points from the first geometry to the second, also in penetration (the
            # witness points' difference turns round there)
            normals[row] = result.normal
            points[row, 0] = result.getNearestPoint1()
            points[row, 1] = result.getNearestPoint2()
        self.queries += count
        self.known[i], self.seen[i] = bound, q
        keep = np.flatnonzero(distances <= self.safe[near] + reach[near])  # the rest: no row, no penalty
        near, distances, points, normals = near[keep], distances[keep], points[keep], normals[keep]
        gradients = np.zeros((near.size, self.robot.nq))
        if near.size:
            pin.computeJointJacobians(model, data, q)
            jacobians = {}
            for end, joints, sign in ((0, self.first_joint, -1.0), (1, self.second_joint, 1.0)):
                of_row = joints[near]
                for joint in set(of_row.tolist()) - {0}:  # joint 0: a box, or a geometry on the base
                    rows = np.flatnonzero(of_row == joint)
                    # d/dq of n . p for the witness point p fixed to the joint
                    gradients[rows] += sign * approach_rate(model, data, jacobians, joint, points[rows, end], normals[rows])
        return near, distances, gradients


def _check_points(n_points):
    """(segment (C,), fraction (C,)) of the check points: the inner way-points and SEGMENT_CHECKS
    points inside every segment (way-point k is segment k at fraction 0)."""
    segments, fractions = [], []
    for k in range(n_points - 1):
        for i in range(SEGMENT_CHECKS + 1):
            if k == 0 and i == 0:
                continue  # the start
            segments.append(k)
            fractions.append(i / (SEGMENT_CHECKS + 1))
    return np.array(segments, dtype=int), np.array(fractions)


def _ends(k, f, m):
    """The free way-points (1 .. m) a check point of segment ``k`` at fraction ``f`` moves with, and
    their weights."""
    return [(point, weight) for point, weight in ((k, 1.0 - f), (k + 1, f)) if 1 <= point <= m and weight > 0.0]


@functools.lru_cache(maxsize=16)
def _length_terms(n_points, nq):
    """The squared length's terms over the inner way-points' steps (start and goal fixed) of a
    polyline with ``n_points`` way-points: the transpose of the first-difference matrix and the
    upper triangle of the Hessian (CSC). Built once per shape and kept (read only)."""
    m = n_points - 2
    rows, cols, vals = [], [], []
    for k in range(n_points - 1):
        for sign, point in ((-1.0, k), (1.0, k + 1)):
            if 1 <= point <= m:
                for j in range(nq):
                    rows.append(k * nq + j)
                    cols.append((point - 1) * nq + j)
                    vals.append(sign)
    difference = sp.csc_matrix((vals, (rows, cols)), shape=((n_points - 1) * nq, m * nq))
    hessian_upper = sp.triu(2.0 * (difference.T @ difference) + 1e-9 * sp.eye(m * nq), format="csc")
    for array in (difference.data, difference.indices, difference.indptr, hessian_upper.data,
                  hessian_upper.indices, hessian_upper.indptr):
        array.flags.writeable = False
    return difference.T.tocsr(), hessian_upper


def _subproblem(hessian_upper, rows, segments, fractions, m, nq):
    """The QP of one iterate (see the module docstring) for Clarabel: (P, A, cones, the distance rows'
    right-hand sides ``d - d_safe``), without the trust region's right-hand sides.

    Variables: steps dq (m nq), then one violation t per distance row. Rows: the distance rows
    ``-g . dq_i - t <= d - d_safe`` (``dq_i`` the check point's step from its segment's free ends),
    ``-t <= 0``, ``dq <= room up``, ``-dq <= room down``; all in one nonnegative cone."""
    n_steps = m * nq
    entry_rows, entry_cols, entry_values, rhs = [], [], [], []
    row = 0
    for (distance, gradient, safe), k, f in zip(rows, segments, fractions):
        count = len(distance)
        if not count:
            continue
        for point, weight in _ends(k, f, m):
            entry_rows.append(np.repeat(np.arange(row, row + count), nq))
            entry_cols.append(np.tile((point - 1) * nq + np.arange(nq), count))
            entry_values.append(-weight * gradient.reshape(-1))
        rhs.append(distance - safe)
        row += count
    n_rows = row
    t = np.arange(n_rows)
    steps = np.arange(n_steps)
    entry_rows += [t, n_rows + t, 2 * n_rows + steps, 2 * n_rows + n_steps + steps]
    entry_cols += [n_steps + t, n_steps + t, steps, steps]
    entry_values += [-np.ones(n_rows), -np.ones(n_rows), np.ones(n_steps), -np.ones(n_steps)]
    shape = (2 * n_rows + 2 * n_steps, n_steps + n_rows)
    A = sp.csc_matrix((np.concatenate(entry_values), (np.concatenate(entry_rows), np.concatenate(entry_cols))),
                      shape=shape)
    P = sp.csc_matrix((hessian_upper.data, hessian_upper.indices,
                       np.concatenate([hessian_upper.indptr, np.full(n_rows, hessian_upper.indptr[-1])])),
                      shape=(shape[1], shape[1]))
    return P, A, [clarabel.NonnegativeConeT(shape[0])], np.concatenate(rhs) if rhs else np.zeros(0)


@dataclass
class _Iterate:
    """A polyline's way-points ``q`` with its merit's terms and what its linearisation needs: per
    check point its near pairs' (distance, gradient, safe distance), and the smallest distance above
    a margin (m)."""

    q: np.ndarray
    length2: float
    violation: float
    rows: list
    worst: float

    @property
    def merit(self) -> float:
        return self.length2 + DISTANCE_WEIGHT * self.violation


def clear_joint_path(robot, checker, q_init, clearance=CLEARANCE, limit_margin=LIMIT_MARGIN,
                     max_iterations=MAX_ITERATIONS, deadline=None) -> ClearJointPath:
    """The SCP joint path (see the module docstring) from the warm start ``q_init`` (K+1, nq; rad,
    its first and last rows the start and the goal, e.g. :func:`.joint_path.straight_joint_line`),
    clear of ``checker``'s boxes and robot pairs (a :class:`.obstacles.CollisionChecker`) by
    ``clearance`` (m) on top of their margins where it can. ``deadline``: ``time.monotonic()``
    value after which the iteration stops with what it has."""
    started = time.perf_counter()
    q = np.array(q_init, dtype=float)
    n_points, nq = q.shape
    # each inner way-point keeps the margin from the limits, or where its warm start is closer to a
    # limit (a start or a goal near one), no less than the warm start keeps: bounds as wide as the
    # ends' (an inner way-point pushed out onto a limit that the goal sits on) let the spline
    # through the way-points overshoot the limit, and then no spline through the path stays inside
    q[1:-1] = np.minimum(np.maximum(q[1:-1], robot.lower_limits), robot.upper_limits)
    lower = np.minimum(robot.lower_limits + limit_margin, q[1:-1])
    upper = np.maximum(robot.upper_limits - limit_margin, q[1:-1])
    segments, fractions = _check_points(n_points)
    distances = _PairDistances(robot, checker, clearance, len(segments))
    if n_points < 3 or distances.count == 0:
        return ClearJointPath(q, np.inf, 0, 0, time.perf_counter() - started)
    m = n_points - 2
    reach = np.minimum(TRUST_MAX * distances.pair_radii.sum(axis=1), ACTIVATION * robot.reach_scale)
    difference_t, hessian_upper = _length_terms(n_points, nq)

    def evaluated(points):
        checks = (1.0 - fractions)[:, None] * points[segments] + fractions[:, None] * points[segments + 1]
        rows, violation, worst = [], 0.0, np.inf
        for i in range(len(segments)):
            near, dist, grad = distances.at(i, checks[i], reach)
            safe = distances.safe[near]
            violation += float(np.maximum(safe - dist, 0.0).sum())
            if near.size:
                worst = min(worst, float((dist - distances.margins[near]).min()))
            rows.append((dist, grad, safe))
        return _Iterate(points, float(np.sum(np.diff(points, axis=0) ** 2)), violation, rows, worst)

    current = evaluated(q)
    rho = TRUST_FIRST
    settings = clarabel.DefaultSettings()
    settings.verbose = False
    settings.iterative_refinement_enable = False  # small, well-scaled subproblems (as in .joint_path)
    iterations = 0
    subproblem = None  # (the iterate it linearises, P, A, cones, distance right-hand sides, linear cost)
    for iterations in range(1, max_iterations + 1):
        if deadline is not None and time.monotonic() > deadline:
            break
        if subproblem is None or subproblem[0] is not current:
            P, A, cones, distance_rhs = _subproblem(hessian_upper, current.rows, segments, fractions, m, nq)
            linear = np.concatenate([2.0 * (difference_t @ np.diff(current.q, axis=0).reshape(-1)),
                                     np.full(len(distance_rhs), DISTANCE_WEIGHT)])
            subproblem = (current, P, A, cones, distance_rhs, linear)
        _, P, A, cones, distance_rhs, linear = subproblem
        b = np.concatenate([distance_rhs, np.zeros(len(distance_rhs)),
                            np.maximum(np.minimum(upper - current.q[1:-1], rho), 0.0).reshape(-1),
                            np.maximum(np.minimum(current.q[1:-1] - lower, rho), 0.0).reshape(-1)])
        step = solved_step(clarabel.DefaultSolver(P, linear, A, b, cones, settings).solve(), (m, nq))
        if step is None:
            rho *= 0.5
            if rho < TRUST_MIN:
                break
            continue
        trial_q = current.q.copy()
        trial_q[1:-1] = np.minimum(np.maximum(current.q[1:-1] + step, lower), upper)
        size = float(np.abs(step).max())
        trial = evaluated(trial_q)
        if trial.merit < current.merit:
            gain = current.merit - trial.merit
            current = trial
            rho = min(TRUST_MAX, 2.0 * rho) if size > 0.9 * rho else rho
            if trial.violation == 0.0 and gain <= RELATIVE_GAIN * trial.merit:
                break
        else:
            rho = 0.5 * min(rho, size)
            if rho < TRUST_MIN:
                break
    return ClearJointPath(current.q, current.worst, iterations, distances.queries, time.perf_counter() - started)
