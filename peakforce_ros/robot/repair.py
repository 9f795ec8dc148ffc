"""Collision repair of a CM-optimal maneuver: null-space way-points and CM vias.

When the joint motion of a CM plan meets a box, :meth:`CollisionRepair.repair` tries, at the
middle of the first colliding run (time t_c, CM c_c):

a. redundant arms first: the free lever, a configuration with the same CM (null-space motion,
   no change in base force) clear of the boxes with an extra clearance; it becomes a way-point
   of the mapping's null-space reference at t_c and the CM plan is kept;
b. otherwise (planar 2-joint arms, or no such configuration), if the collision lies within
   ``STRENGTHEN_WINDOW * T`` of a via derived earlier, that via is pushed further out along its
   direction (two search steps) and the CM is re-planned;
c. else a new CM via is derived: points ``c_c + r d`` for directions d orthogonal to the CM path
   (2-D: both normals; 3-D: eight) and growing r, ordered by how far d points away from the
   colliding box; the first point with a collision-free configuration (extra clearance) gives
   ``ViaConstraint(c_c + r d, kind="at_least", direction=d)`` (the paper's d_obs/h_obs,
   generalised: the CM must cross the ray from that point along d). It is inserted in time
   order; earlier derived vias are frozen at the times the last plan gave them, and the new
   one's time is searched between them (one 1-D via-time search per re-plan).

Given ``cm_vias`` (the caller's, the paper's form), no vias are derived or moved.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from peakforce_ros.cm_planner import ViaConstraint
from peakforce_ros.robot.cm_mapping import RedundantMapping, solve_small

#: Extra clearance (m, added to the margin) demanded of configurations derived for vias and
#: way-points, as a fraction of the robot's size (``RobotModel.reach_scale``).
DERIVED_CLEARANCE = 0.0125
#: Radial step (fraction of the robot's size) and number of steps of the via search in CM space.
VIA_SEARCH_STEP = 0.025
VIA_SEARCH_STEPS = 40
#: A collision within this fraction of the duration of a derived via pushes that via further out
#: (two search steps along its direction) instead of adding another via.
STRENGTHEN_WINDOW = 0.1
#: Null-space search: perturbation sizes (rad) and samples per size.
NULL_SPACE_SCALES = (0.15, 0.3, 0.6, 1.2)
NULL_SPACE_SAMPLES = 8
#: Repulsive null-space walk: step (rad, largest joint) and number of steps.
NULL_SPACE_WALK_STEP = 0.08
NULL_SPACE_WALK_STEPS = 25


@dataclass(frozen=True)
class PlannedVia:
    """A CM via of the maneuver: the constraint (CM coordinates), whether the planner derived it
    (False: given by the caller), and the clear configuration found for it (redundant arms: a
    way-point of the null-space reference at the via's time; else None)."""

    constraint: ViaConstraint
    derived: bool = False
    configuration: np.ndarray | None = None


@dataclass(frozen=True)
class Collision:
    """The first colliding run of a joint motion: its middle (time ``t`` s, output sample index
    ``k``), the CM ``c`` and CM velocity ``cd`` there, the configuration ``q`` at the middle of
    the run, the ids of the boxes involved and a one-line description."""

    t: float
    k: int
    c: np.ndarray
    cd: np.ndarray
    q: np.ndarray
    box_ids: tuple
    description: str


class CollisionRepair:
    """The vias and null-space way-points of one CM-optimal maneuver, and the repairs that add to them.

    ``vias`` (list of :class:`PlannedVia`, in time order) are the CM plan's via constraints;
    ``time_waypoints`` ((fraction of the duration, configuration), ...) the extra way-points of
    the null-space reference. ``derive`` False (the caller gave ``cm_vias``): no via is derived
    or moved.
    """

    def __init__(self, robot, mapping, strict_checker, boxes, branch, budget, user_vias, diagnostics):
        self.robot = robot
        self.mapping = mapping
        self.checker = strict_checker
        self.boxes = tuple(boxes)
        self.branch = branch
        self.budget = budget
        self.derive = user_vias is None
        self.vias = [PlannedVia(via) for via in (user_vias or ())]
        self.time_waypoints = []
        self.diagnostics = diagnostics
        self.redundant = isinstance(mapping, RedundantMapping)

    def constraints(self) -> tuple:
        """The via constraints of the next CM plan (time order)."""
        return tuple(v.constraint for v in self.vias)

    @property
    def derived_count(self) -> int:
        return sum(1 for v in self.vias if v.derived)

    def reference_waypoints(self, total, via_times, q_start, q_goal):
        """Way-points (t, q) of the null-space reference for a motion of ``total`` s whose vias
        are crossed at ``via_times`` (s)."""
        waypoints = [(0.0, q_start), (total, q_goal)]
        waypoints += [(fraction * total, q) for fraction, q in self.time_waypoints]
        for via, t_via in zip(self.vias, via_times):
            if via.configuration is not None and 0.0 < t_via < total:
                waypoints.append((t_via, via.configuration))
        return distinct_waypoints(waypoints)

    def repair(self, collision: Collision, total, via_times, plan_via_times, chord) -> bool:
        """Add a way-point or a via (or push one) that should clear ``collision``; False if none was found.

        ``total``: the motion's duration (s); ``via_times``: the current vias' crossing times
        (output time, s); ``plan_via_times``: the same in the CM plan's time; ``chord``: c_goal -
        c_start (CM coordinates).
        """
        if self.redundant:
            q_free = null_space_configuration(self.mapping, self.checker, collision.c, collision.q, self.budget,
                                              seed=self.diagnostics["iterations"] - 1)
            if q_free is not None:
                self.time_waypoints.append((collision.t / total, q_free))
                self.diagnostics["null_space_waypoints"] += 1
                return True
        if self.derive and self.derived_count and self._strengthen(collision, total, via_times):
            self.diagnostics["strengthened_vias"] += 1
            return True
        if self.derive and self._add_via(collision, via_times, plan_via_times, chord):
            self.diagnostics["derived_vias"] += 1
            return True
        return False

    def _strengthen(self, collision, total, via_times) -> bool:
        """Push the derived via nearest in time (within the window) two search steps further out."""
        gap, index = min((abs(t_via - collision.t), index) for index, (via, t_via) in enumerate(zip(self.vias, via_times))
                         if via.derived)
        if gap >= STRENGTHEN_WINDOW * total:
            return False
        old = self.vias[index].constraint
        step = VIA_SEARCH_STEP * self.robot.reach_scale
        stronger = dataclasses.replace(old, position=old.position + 2.0 * step * old.direction)
        q_via = self.mapping.configuration_for(stronger.position, collision.q, self.branch)
        if q_via is None:
            return False
        self.vias[index] = PlannedVia(stronger, True, q_via if self.redundant else None)
        return True

    def _add_via(self, collision, via_times, plan_via_times, chord) -> bool:
        box_centers = [self.robot.cm_from_base_frame(box.center) for box in self.boxes
                       if not collision.box_ids or box.id in collision.box_ids]
        derived = derive_via(self.robot, self.mapping, self.checker, collision.c, collision.cd, chord, collision.q,
                             self.branch, box_centers, self.budget, self.diagnostics["iterations"] - 1)
        if derived is None:
            return False
        via, q_via = derived
        # Earlier derived vias keep the times the last plan gave them; the new via's time is
        # searched between its neighbours (one 1-D via-time search per re-plan).
        position = sum(1 for t_via in via_times if t_via < collision.t)
        plan_times = [float(x) for x in plan_via_times]
        for index, old in enumerate(self.vias):
            if old.derived:
                frozen = dataclasses.replace(old.constraint, earliest=plan_times[index], latest=plan_times[index])
                self.vias[index] = dataclasses.replace(old, constraint=frozen)
        low = plan_times[position - 1] if position > 0 else None
        high = plan_times[position] if position < len(plan_times) else None
        via = dataclasses.replace(via, earliest=low, latest=high)
        self.vias.insert(position, PlannedVia(via, True, q_via if self.redundant else None))
        return True


def via_key(vias) -> tuple:
    """A value key of a via list (to tell whether the CM must be re-planned)."""
    return tuple(
        (v.position.tobytes(), v.kind, None if v.direction is None else v.direction.tobytes(), v.earliest, v.latest)
        for v in vias
    )


def distinct_waypoints(waypoints, min_gap=1e-6):
    """Way-points sorted by time, those closer than ``min_gap`` s to the previous one dropped; the last kept exactly."""
    waypoints = sorted(waypoints, key=lambda w: w[0])
    kept = [waypoints[0]]
    for w in waypoints[1:]:
        if w[0] - kept[-1][0] > min_gap:
            kept.append(w)
    if kept[-1][0] != waypoints[-1][0]:
        kept[-1] = waypoints[-1]
    return kept


def orthogonal_directions(tangent, count3d=8):
    """Unit directions orthogonal to ``tangent``: both normals in 2-D, ``count3d`` around it in 3-D."""
    tangent = tangent / np.linalg.norm(tangent)
    if tangent.size == 2:
        normal = np.array([-tangent[1], tangent[0]])
        return [normal, -normal]
    least = np.eye(3)[int(np.argmin(np.abs(tangent)))]
    e1 = np.cross(tangent, least)
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(tangent, e1)
    angles = 2 * np.pi * np.arange(count3d) / count3d
    return [np.cos(a) * e1 + np.sin(a) * e2 for a in angles]


def _push_direction(robot, contacts, q):
    """Joint-space direction (nq,) that moves the robot's contact points away from the boxes: minus the sum
    of ``J_p^T n`` over the contacts (base frame), ``J_p = J_v - [l]x J_w`` the Jacobian of the contact point
    at lever ``l`` (m) from its joint, taken as ``J^T (n, l x n)`` with the joint's Jacobian ``J`` (the
    contact normal ``n`` as a unit force at the point, in the joint's frame aligned with the base)."""
    model, data = robot.model, robot.data
    pin.computeJointJacobians(model, data, q)
    placements = data.oMi
    direction = np.zeros(robot.nq)
    for joint, _, point, normal in contacts:
        if joint == 0:
            continue
        jac = pin.getJointJacobian(model, data, joint, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
        lx, ly, lz = point - placements[joint].translation
        nx, ny, nz = normal
        direction -= jac.T @ np.array((nx, ny, nz, ly * nz - lz * ny, lz * nx - lx * nz, lx * ny - ly * nx))
    return direction


def _cm_null_space_projector(robot, q):
    """Projector onto the joint motions at ``q`` that leave the CM where it is (I - J^+ J, with
    J^+ = J^T (J J^T)^-1 for a CM Jacobian of full rank; the SVD's pseudo-inverse otherwise)."""
    _, jac = robot.cm_jacobian(q)
    try:
        return np.eye(robot.nq) - jac.T @ solve_small(jac @ jac.T, jac)
    except np.linalg.LinAlgError:  # rank-deficient: no inverse of J J^T
        return np.eye(robot.nq) - np.linalg.pinv(jac) @ jac


def _projected_step(mapping, cm_target, q, direction, step, shortest):
    """``q`` moved along ``direction`` by ``step`` (rad, largest joint change), clipped to the joint
    limits and projected back onto the CM ``cm_target``; None when ``direction`` is shorter than
    ``shortest`` or the projection misses the CM (by 1e-8 m) or leaves the limits."""
    robot = mapping.robot
    size = float(np.abs(direction).max())
    if size < shortest:
        return None
    seed_q = np.minimum(np.maximum(q + direction * (step / size), robot.lower_limits), robot.upper_limits)
    projected, error = mapping.project(cm_target, seed_q, seed_q)
    if error > 1e-8 or not robot.within_limits(projected):
        return None
    return projected


def null_space_configuration(mapping, checker, cm_target, q_collide, budget, seed, walk_steps=None, random_search=True):
    """A configuration with CM cm_target, within limits, clear of the boxes (checker's margin); or None.

    First a repulsive walk: steps along the contact points' push direction projected into the
    null space of the CM Jacobian, each followed by a projection back onto the CM constraint;
    then random null-space perturbations of growing size.
    """
    robot = mapping.robot
    q = np.array(q_collide, dtype=float)
    for _ in range(NULL_SPACE_WALK_STEPS if walk_steps is None else walk_steps):
        budget.check("moving the links clear of the boxes in the null space")
        contacts = checker.contacts(q)
        if not contacts:
            if checker.in_collision(q):
                break  # with itself: the random search below
            return q
        step = _cm_null_space_projector(robot, q) @ _push_direction(robot, contacts, q)
        q = _projected_step(mapping, cm_target, q, step, NULL_SPACE_WALK_STEP, 1e-9)
        if q is None:
            break
    if not random_search:
        return None
    null = _cm_null_space_projector(robot, q_collide)
    rng = np.random.default_rng(1000 + seed)
    for scale in NULL_SPACE_SCALES:
        budget.check("searching a collision-free configuration in the null space")
        for _ in range(NULL_SPACE_SAMPLES):
            q = _projected_step(mapping, cm_target, q_collide, null @ rng.normal(size=robot.nq), scale, 1e-12)
            if q is not None and not checker.in_collision(q):
                return q
    return None


def derive_via(robot, mapping, checker, c_mid, cd_mid, chord, q_mid, branch, box_centers, budget, iteration):
    """A CM via (at_least) from the first clear configuration beside the colliding one, or None."""
    tangent = cd_mid if np.linalg.norm(cd_mid) > 1e-9 else chord
    if np.linalg.norm(tangent) < 1e-12:
        return None
    directions = orthogonal_directions(np.asarray(tangent, dtype=float))
    if box_centers:
        away = [min(float(d @ (bc - c_mid)) for bc in box_centers) for d in directions]
        directions = [d for _, d in sorted(zip(away, directions), key=lambda pair: pair[0])]
    step = VIA_SEARCH_STEP * robot.reach_scale
    redundant = isinstance(mapping, RedundantMapping)
    for i in range(1, VIA_SEARCH_STEPS + 1):
        budget.check("searching a CM via beside the collision")
        for d in directions:
            candidate = c_mid + i * step * d
            q = mapping.configuration_for(candidate, q_mid, branch)
            if q is None:
                continue
            if checker.in_collision(q):
                if not redundant:
                    continue
                # a short null-space walk only: the thorough search already failed at the colliding CM
                q = null_space_configuration(mapping, checker, candidate, q, budget, seed=iteration * 97 + i,
                                             walk_steps=5, random_search=False)
                if q is None:
                    continue
            return ViaConstraint(candidate, "at_least", direction=d), q
    return None
