"""CM trajectory -> joint trajectory.

Two mappings, chosen by :func:`make_cm_mapping`:

- :class:`TwoJointPlanarMapping` (a planar arm with two revolute joints): closed form. In the
  arm's plane ``c - o1 = R(q1) (u + R(q2) w)`` with constant vectors ``u`` and ``w`` read off the
  model, so ``|c - o1|`` fixes ``cos(q2 + beta)`` and the elbow branch picks the sign of
  ``sin(q2 + beta)``. Branch handling: the whole motion stays on the start configuration's
  branch. No CM-optimal motion reaches a goal on the other branch (switching branches means
  passing through the stretched/folded singular boundary, where the CM cannot move radially); the
  re-timed straight joint line plans it (:mod:`.strategies`), and a refusal names the goal with
  the same CM on the start's branch. A start or goal at the singularity itself (e.g. the folded elbow q2 = +-pi at its
  limit) lies on both branches; no CM-optimal motion starts or ends there at rest, so the
  re-timed straight joint line plans it (:mod:`.strategies`). A CM path that leaves the reachable annulus (or gets within
  ``SINGULAR_MARGIN`` of its boundary) or a joint limit raises GoalUnreachableError.
- :class:`RedundantMapping` (more joints than CM coordinates, or square spatial arms): at each
  output sample, q(t) = argmin |q - q_ref(t)|^2 subject to c(q) = c(t) and the joint limits, by
  Gauss-Newton/SQP steps on ``pin.jacobianCenterOfMass`` warm-started from the previous sample.
  The reference ``q_ref`` is a clamped cubic spline through way-points (start, goal, and
  collision-free configurations added by the obstacle loop), so the null-space motion, which
  costs no base force, lands exactly on q_goal and keeps the links clear of the boxes.
  Where the projection does not reach the CM path or does not arrive at the goal, it raises
  InfeasibleError (a local method proves neither the CM path nor the goal unreachable).
  Velocities and accelerations: the task-space part is exact (``J qd = c_dot``,
  ``J qdd + Jdot qd = c_ddot``, so RNEA reproduces ``-m a_cm``); the null-space part comes
  from a spline through the sampled positions.
"""

from __future__ import annotations

import math
import weakref

import numpy as np
import pinocchio as pin
from scipy.linalg import lapack

from peakforce_ros.errors import GoalUnreachableError, InfeasibleError, InvalidRequestError
from peakforce_ros.robot.interpolation import cubic_spline

#: Closest approach (in |cos(q2 + beta)|) to the stretched/folded singularity of a 2-joint arm.
SINGULAR_MARGIN = 1e-6
#: Largest CM error (m) of a redundant-arm configuration accepted as on the CM path.
CM_TOLERANCE = 1e-8
#: rad: the batched projection (:meth:`RedundantMapping._project_all`) stops moving a sample once its
#: Newton step is below this (and its CM error below CM_TOLERANCE): the next step would be about its
#: square, far below what anything downstream resolves (the shipped UR5 and Panda scenarios' samples move
#: by 1e-14 and 1e-11 rad against a bound of 1e-9, their peak forces by 1e-15 relative); the
#: single-configuration projection (:meth:`RedundantMapping.project`) stops after such a step too
PROJECTION_STEP_TOLERANCE = 1e-7
#: rad: a sample of the batched projection that leaves with a step below this does not take it: it keeps
#: the configuration, CM and CM Jacobian of that pass (no further Jacobian for it); one whose step is
#: between this and PROJECTION_STEP_TOLERANCE takes it and gets its CM Jacobian where it lands. The
#: controller's interpolation differentiates the positions twice over a 10 ms sample interval, so a
#: position off by an untaken 1e-7 rad step shows as 0.8 % in the base force of a low-force Panda move
#: (0.9 N from 15 rad/s^2 joint accelerations); below 1e-10 rad nothing moves (0.0055 % either way)
PROJECTION_KEPT_STEP = 1e-10
#: ``any()`` / ``max()`` of an array without the methods' Python wrappers (about 1-2 us a call, a few per
#: projection step); the same values
_any_true, _largest = np.logical_or.reduce, np.maximum.reduce
#: rad: a single-configuration projection (:meth:`RedundantMapping.project`) whose Newton step, taken whole
#: (no limit, no step cap), was shorter than this checks the CM where the step lands and stops there when
#: it is within 1 % of CM_TOLERANCE: the step it saves would be about the square of this one (the walk's
#: projections of the collision repair: 1e-5 rad steps leave the CM 2e-11 m off and would move by 2e-10 rad)
PROJECTION_SETTLED_STEP = 1e-4


def solve_small(matrix, rhs):
    """``matrix^-1 rhs`` for one small square system (a CM Jacobian's Gram matrix): LAPACK's gesv, as
    ``numpy.linalg.solve`` calls it, without numpy's per-call checks (a few microseconds for a 3 x 3
    system, a quarter of numpy's). Raises numpy.linalg.LinAlgError for a singular matrix."""
    _, _, solution, info = lapack.dgesv(matrix, rhs)
    if info > 0:
        raise np.linalg.LinAlgError("Singular matrix")
    return solution


def _rot(angle):
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s], [s, c]])


def _angle(v):
    return float(np.arctan2(v[1], v[0]))


class TwoJointPlanarMapping:
    """Closed-form CM inverse kinematics of a planar arm with two revolute joints."""

    def __init__(self, robot):
        self.robot = robot
        model, data = robot.model, robot.data
        import pinocchio as pin

        pin.forwardKinematics(model, data, pin.neutral(model))
        self.o1 = robot.cm_basis.T @ np.array(data.oMi[1].translation)
        cm = robot.cm_position
        c00, c0pi = cm([0.0, 0.0]), cm([0.0, np.pi])
        self.u = 0.5 * (c00 + c0pi) - self.o1
        self.w = 0.5 * (c00 - c0pi)
        # rotation sense of each joint in the plane's orientation
        self.s2 = 1.0 if np.allclose(self.u + _rot(np.pi / 2) @ self.w, cm([0.0, np.pi / 2]) - self.o1, atol=1e-9) else -1.0
        self.s1 = 1.0 if np.allclose(_rot(np.pi / 2) @ (c00 - self.o1), cm([np.pi / 2, 0.0]) - self.o1, atol=1e-9) else -1.0
        self.nu, self.nw = float(np.linalg.norm(self.u)), float(np.linalg.norm(self.w))
        if self.nu < 1e-9 or self.nw < 1e-9:
            raise InvalidRequestError(f"robot '{robot.name}': the CM does not depend on both joints")
        self.beta = _angle(self.w) - _angle(self.u)
        for q in ([0.3, -1.2], [-2.0, 0.7]):
            if not np.allclose(self.forward(np.array(q)), cm(q), atol=1e-9):
                raise InvalidRequestError(f"robot '{robot.name}': closed-form CM model does not match Pinocchio")
        self.radius_min = abs(self.nu - self.nw)
        self.radius_max = self.nu + self.nw

    def forward(self, q):
        phi1, phi2 = self.s1 * q[0], self.s2 * q[1]
        return self.o1 + _rot(phi1) @ (self.u + _rot(phi2) @ self.w)

    def branch(self, q) -> float:
        """+1 or -1: the sign of sin(q2 + beta) (0 on the singular boundary)."""
        return float(np.sign(np.round(np.sin(self.s2 * q[1] + self.beta), 12)))

    def inverse(self, c, branch, q_near):
        """Joint positions with CM c on ``branch``, the 2 pi-representative nearest q_near; None if unreachable."""
        p = np.asarray(c, dtype=float) - self.o1
        r2 = float(p @ p)
        kappa = (r2 - self.nu**2 - self.nw**2) / (2.0 * self.nu * self.nw)
        if abs(kappa) > 1.0 - SINGULAR_MARGIN:
            return None
        phi2 = branch * np.arccos(kappa) - self.beta
        phi1 = _angle(p) - _angle(self.u + _rot(phi2) @ self.w)
        q = np.array([self.s1 * phi1, self.s2 * phi2])
        return q_near + np.remainder(q - q_near + np.pi, 2 * np.pi) - np.pi

    def other_branch_goal(self, q_goal, branch):
        return self.inverse(self.forward(q_goal), branch, q_goal)

    def singular_ends(self, q_start, q_goal) -> list[tuple[str, np.ndarray, str, float]]:
        """``(role, q, "stretched" | "folded", cos(q2 + beta))`` for the start and the goal when at
        the elbow singularity (within SINGULAR_MARGIN): valid configurations (inside the limits, e.g.
        the folded elbow at q2 = +-pi) from which the CM cannot move radially at rest, so no
        CM-optimal motion starts or ends there (a joint motion, such as the straight joint line, can)."""
        found = []
        for q, role in ((q_start, "start"), (q_goal, "goal")):
            kappa = float(np.cos(self.s2 * q[1] + self.beta))
            if abs(kappa) > 1.0 - SINGULAR_MARGIN:
                found.append((role, np.asarray(q, dtype=float), "stretched" if kappa > 0 else "folded", kappa))
        return found

    def check_branches(self, q_start, q_goal):
        """The branch used for a CM-optimal motion: the start's (the goal's when the start is at the
        singularity, which lies on both; +1 when both are); None when start and goal lie on different
        branches (:meth:`branch_switch` says why no CM-optimal motion joins them)."""
        singular = {role for role, *_ in self.singular_ends(q_start, q_goal)}
        b_start, b_goal = self.branch(q_start), self.branch(q_goal)
        if "goal" in singular or ("start" not in singular and b_start == b_goal):
            return b_start if "start" not in singular else 1.0
        if "start" in singular:
            return b_goal
        return None

    def branch_switch(self, q_start, q_goal) -> str:
        """Why no CM-optimal motion joins a start and a goal on different elbow branches (the CM path
        would cross the singular boundary, where the CM cannot move radially), with the goal of the
        same CM on the start's branch; a joint path (the straight joint line) can cross it."""
        b_start, b_goal = self.branch(q_start), self.branch(q_goal)
        alternative = self.other_branch_goal(q_goal, b_start)
        hint = "" if alternative is None else f"; the goal with the same CM on the start's branch is {np.round(alternative, 6).tolist()} rad"
        return (
            f"start {np.round(q_start, 6).tolist()} and goal {np.round(q_goal, 6).tolist()} rad lie on different "
            f"elbow branches (sign of sin(q2 + {self.beta:.4g}): {b_start:+.0f} vs {b_goal:+.0f}); a CM-optimal "
            f"motion keeps the start's branch (switching requires passing the singular boundary){hint}"
        )

    def joint_trajectory(self, t, c, cd, cdd, q_start, q_goal, branch):
        """(q, qd, qdd) along the CM samples (vectorised closed form); exact start and goal.

        GoalUnreachableError if the path leaves the reachable annulus, nears its singular
        boundary, or needs a joint outside its limits.
        """
        robot = self.robot
        p = np.asarray(c, dtype=float) - self.o1
        r2 = np.einsum("ij,ij->i", p, p)
        kappa = (r2 - self.nu**2 - self.nw**2) / (2.0 * self.nu * self.nw)
        bad = np.flatnonzero(np.abs(kappa) > 1.0 - SINGULAR_MARGIN)
        if bad.size:
            k = int(bad[0])
            raise GoalUnreachableError(
                f"the CM path leaves the reachable annulus {self.radius_min:.6g} < |c| < {self.radius_max:.6g} m "
                f"of robot '{robot.name}' (or meets its singular boundary) at t = {t[k]:.4g} s: "
                f"c = {np.round(c[k], 6).tolist()} m, |c| = {np.sqrt(r2[k]):.6g} m"
            )
        phi2 = branch * np.arccos(kappa) - self.beta
        elbow = self.u[None, :] + np.stack([np.cos(phi2) * self.w[0] - np.sin(phi2) * self.w[1],
                                            np.sin(phi2) * self.w[0] + np.cos(phi2) * self.w[1]], axis=1)
        phi1 = np.arctan2(p[:, 1], p[:, 0]) - np.arctan2(elbow[:, 1], elbow[:, 0])
        q = np.stack([self.s1 * phi1, self.s2 * phi2], axis=1)
        # continuous branch of the angles, starting from q_start
        q = np.unwrap(q, axis=0)
        q += q_start - q[0] + np.remainder(q[0] - q_start + np.pi, 2 * np.pi) - np.pi
        outside = np.flatnonzero(np.any((q < robot.lower_limits - 1e-9) | (q > robot.upper_limits + 1e-9), axis=1))
        if outside.size:
            k = int(outside[0])
            raise GoalUnreachableError(
                f"the CM path needs joint positions {np.round(q[k], 6).tolist()} rad at t = {t[k]:.4g} s, "
                f"outside the limits [{robot.lower_limits.tolist()}, {robot.upper_limits.tolist()}]"
            )
        if np.abs(q[0] - q_start).max() > 1e-6 or np.abs(q[-1] - q_goal).max() > 1e-6:
            raise GoalUnreachableError(
                f"closed-form inverse kinematics does not return to the given configurations: "
                f"start {q[0].tolist()} vs {q_start.tolist()}, goal {q[-1].tolist()} vs {q_goal.tolist()}"
            )
        q[0], q[-1] = q_start, q_goal
        phi1, phi2 = self.s1 * q[:, 0], self.s2 * q[:, 1]
        phi12 = phi1 + phi2
        a = np.stack([np.cos(phi1) * self.u[0] - np.sin(phi1) * self.u[1],
                      np.sin(phi1) * self.u[0] + np.cos(phi1) * self.u[1]], axis=1)  # R(phi1) u
        b = np.stack([np.cos(phi12) * self.w[0] - np.sin(phi12) * self.w[1],
                      np.sin(phi12) * self.w[0] + np.cos(phi12) * self.w[1]], axis=1)  # R(phi1 + phi2) w
        perp = lambda v: np.stack([-v[:, 1], v[:, 0]], axis=1)  # noqa: E731  (rotation by +90 deg)
        # c - o1 = a + b;  dc = S(a + b) dphi1 + S b dphi2
        col1, col2 = perp(a + b), perp(b)
        det = col1[:, 0] * col2[:, 1] - col1[:, 1] * col2[:, 0]

        def solve(rhs):
            x1 = (rhs[:, 0] * col2[:, 1] - rhs[:, 1] * col2[:, 0]) / det
            x2 = (col1[:, 0] * rhs[:, 1] - col1[:, 1] * rhs[:, 0]) / det
            return np.stack([x1, x2], axis=1)

        dphi = solve(np.asarray(cd, dtype=float))
        dphi12 = dphi[:, 0] + dphi[:, 1]
        drift = -a * dphi[:, :1] ** 2 - b * dphi12[:, None] ** 2
        ddphi = solve(np.asarray(cdd, dtype=float) - drift)
        signs = np.array([self.s1, self.s2])
        qd, qdd = dphi * signs, ddphi * signs
        qd[0] = qd[-1] = 0.0
        return q, qd, qdd

    def configuration_for(self, c, q_near, branch):
        """A configuration with CM c near q_near on the branch (None if unreachable or outside limits)."""
        q = self.inverse(c, branch, q_near)
        if q is None or not self.robot.within_limits(q):
            return None
        return q


class RedundantMapping:
    """CM inverse kinematics by projection onto the CM constraint, nearest a reference path."""

    def __init__(self, robot, max_step=0.3, iterations=12):
        self.robot = robot
        self.max_step = max_step
        self.iterations = iterations
        self.lower = robot.lower_limits
        self.upper = robot.upper_limits
        self._last = None  # (t, c, q_ref, q) of the last joint_trajectory call, for warm starts

    def project(self, target, q_init, q_ref, tolerance=PROJECTION_STEP_TOLERANCE, settled_step=PROJECTION_SETTLED_STEP):
        """argmin |q - q_ref| s.t. c(q) = target and the joint limits, from q_init. Returns (q, cm_error).

        SQP steps: the step minimises the distance to q_ref subject to the linearised CM
        constraint; joints that would cross a limit are held at it (active set). The iteration stops
        after a step shorter than ``tolerance`` (rad) taken where the CM was within CM_TOLERANCE, or
        after a whole step shorter than ``settled_step`` (rad; 0: never) that lands within 1 % of
        CM_TOLERANCE (configurations for way-points and vias; the samples of a joint trajectory, whose
        positions the controller's interpolation differentiates, are projected with 0).
        """
        robot = self.robot
        model, data, basis_t = robot.model, robot.data, robot.cm_basis.T
        planar = robot.cm_dim != 3  # spatial arms: the CM basis is the identity
        jacobian, solve = pin.jacobianCenterOfMass, solve_small
        lower, upper, max_step = self.lower, self.upper, self.max_step
        center = data.com[0]  # a view of the arm's CM, updated in place by each Jacobian call
        q = np.array(q_init, dtype=float)
        error = np.inf
        for _ in range(self.iterations):
            jac = jacobian(model, data, q, False)
            com = center
            if planar:
                jac, com = basis_t @ jac, basis_t @ com
            residual = target - com
            error = math.sqrt(residual @ residual)
            toward = q_ref - q
            step = toward + jac.T @ solve(jac @ jac.T, residual - jac @ toward)
            trial = q + step
            if _any_true((trial < lower) | (trial > upper)):
                step = self._limited_step(q, jac, residual, toward)
                trial = None
            norm = float(_largest(np.abs(step)))
            if norm > max_step:
                step *= max_step / norm
                trial = None
            q = q + step if trial is None else trial
            if norm < tolerance and error < CM_TOLERANCE:
                break
            if trial is not None and norm < settled_step:
                # a whole Newton step this short: the CM where it lands (inside the limits) may already do
                com = pin.centerOfMass(model, data, q, False)
                residual = target - (basis_t @ com if planar else com)
                landed = math.sqrt(residual @ residual)
                if landed < 1e-2 * CM_TOLERANCE:
                    return q, landed
        q = np.minimum(np.maximum(q, lower), upper)
        com = pin.centerOfMass(model, data, q, False)
        residual = target - (basis_t @ com if planar else com)
        return q, float(np.sqrt(residual @ residual))

    def _limited_step(self, q, jac, residual, toward):
        lower, upper = self.lower, self.upper
        fixed = np.zeros(len(q), dtype=bool)
        step = toward
        for _ in range(len(q)):
            step = np.zeros(len(q))
            free = ~fixed
            step[fixed] = np.clip(q[fixed], lower[fixed], upper[fixed]) - q[fixed]
            jf = jac[:, free]
            rhs = residual - jac[:, fixed] @ step[fixed] - jf @ toward[free]
            gram = jf @ jf.T + 1e-12 * np.eye(len(residual))
            step[free] = toward[free] + jf.T @ solve_small(gram, rhs)
            trial = q + step
            over = free & ((trial < lower) | (trial > upper))
            if not np.any(over):
                break
            fixed |= over
        return step

    @staticmethod
    def reference(waypoints):
        """Clamped cubic spline q_ref(t) through ((t_i, q_i), ...) (zero velocity at both ends)."""
        times = np.array([w[0] for w in waypoints], dtype=float)
        configs = np.array([w[1] for w in waypoints], dtype=float)
        order = np.argsort(times)
        return cubic_spline(times[order], configs[order], "clamped")

    def _jacobians(self, q):
        """CM (n, d) and CM Jacobians (n, d, nq) at the rows of q."""
        return self.robot.cm_jacobians(q)

    def _project_all(self, c, q_ref, q_init=None):
        """Batched SQP projection of every sample (independent, started at q_init, default q_ref).

        A sample leaves the iteration once its step is below PROJECTION_STEP_TOLERANCE and its CM error
        below CM_TOLERANCE (the iteration converges quadratically: a further step would move it by about
        the square of that); the others go on. One whose step is below PROJECTION_KEPT_STEP stays where
        it is, with the CM and CM Jacobian computed there; the CM and Jacobian of the others are computed
        where their last step took them, in one pass at the end. Returns (q, cm errors, CMs, CM
        Jacobians), the last three at the returned q."""
        lower, upper = self.lower, self.upper
        q = np.minimum(np.maximum(q_ref if q_init is None else q_init, lower), upper)
        count = len(q)
        active = np.arange(count)
        errors = np.empty(count)
        coms = np.empty((count, self.robot.cm_dim))
        jacobians = np.empty((count, self.robot.cm_dim, q.shape[1]))
        stepped = []  # the samples that left with their last step taken
        for _ in range(self.iterations + 8):
            q_active, ref_active = q[active], q_ref[active]
            com, jac = self._jacobians(q_active)
            residual = c[active] - com
            toward = ref_active - q_active
            gram = np.einsum("nik,njk->nij", jac, jac)
            rhs = residual - np.einsum("nik,nk->ni", jac, toward)
            step = toward + np.einsum("nik,ni->nk", jac, np.linalg.solve(gram, rhs[..., None])[..., 0])
            trial = q_active + step
            limited = np.flatnonzero(np.any((trial < lower) | (trial > upper), axis=1))
            for k in limited:
                step[k] = self._limited_step(q_active[k], jac[k], residual[k], toward[k])
            size = _largest(np.abs(step), axis=1)
            error = np.sqrt((residual**2).sum(axis=1))
            going_on = (size >= PROJECTION_STEP_TOLERANCE) | (error >= CM_TOLERANCE)
            done = ~going_on
            kept = done & (size < PROJECTION_KEPT_STEP)
            if kept.any():  # converged where they are: kept there, with their CM and Jacobian
                finished = active[kept]
                errors[finished], coms[finished], jacobians[finished] = error[kept], com[kept], jac[kept]
                step[kept] = 0.0
            scale = np.minimum(1.0, self.max_step / np.maximum(size, 1e-300))
            q[active] = np.minimum(np.maximum(q_active + step * scale[:, None], lower), upper)
            stepped.append(active[done & ~kept])
            active = active[going_on]
            if active.size == 0:
                break
        moved = np.concatenate(stepped + [active])  # their last step taken: CM and Jacobian where it led
        if moved.size:
            com, jac = self._jacobians(q[moved])
            errors[moved], coms[moved], jacobians[moved] = np.sqrt(((c[moved] - com) ** 2).sum(axis=1)), com, jac
        return q, errors, coms, jacobians

    def _project_sequential(self, t, c, q_ref, q_start):
        n = len(t)
        q = np.empty((n, len(q_start)))
        errors = np.zeros(n)
        q[0] = q_start
        for k in range(1, n):
            if k < 2:
                guess = q[k - 1]
            else:
                guess = q[k - 1] + (q[k - 1] - q[k - 2]) * ((t[k] - t[k - 1]) / (t[k - 1] - t[k - 2]))
                guess = np.minimum(np.maximum(guess, self.lower), self.upper)
            q[k], errors[k] = self.project(c[k], guess, q_ref[k], settled_step=0.0)
        return q, errors

    def joint_trajectory(self, t, c, cd, cdd, q_start, q_goal, waypoints):
        """(q, qd, qdd) along the CM samples (see the module docstring); exact start and goal.

        The projection runs for all samples at once from the reference; if that gives a
        discontinuous path (two samples on different solution branches), it is redone
        sample by sample, each warm-started from the previous one.
        """
        robot = self.robot
        reference = self.reference(waypoints)
        q_ref = reference(t)
        q_init = None
        last = self._last
        if last is not None and last[0].shape == t.shape and np.array_equal(last[0], t) and np.array_equal(last[1], c):
            # same CM path, new way-points: start from the last solution, moved with the reference
            q_init = last[3] + (q_ref - last[2])
        q, errors, _, jac = self._project_all(c, q_ref, q_init)
        jumps = np.abs(np.diff(q, axis=0)).max(axis=1)
        expected = np.abs(np.diff(q_ref, axis=0)).max(axis=1)
        if np.any(jumps > 0.05 + 5.0 * expected):
            q, errors = self._project_sequential(t, c, q_ref, q_start)
            jac = None
        bad = np.flatnonzero(errors > CM_TOLERANCE)
        if bad.size:
            k = int(bad[0])
            raise InfeasibleError(
                f"the CM path was not followed by robot '{robot.name}' within its joint limits at t = {t[k]:.4g} s: "
                f"target CM {np.round(c[k], 6).tolist()} m, the closest configuration the projection found (a local "
                f"method) is {errors[k]:.3g} m away"
            )
        if np.abs(q[-1] - q_goal).max() > 1e-6 or np.abs(q[0] - q_start).max() > 1e-6:
            raise InfeasibleError(
                f"the null-space motion of robot '{robot.name}' along the CM path did not arrive at the goal "
                f"configuration: ends at {np.round(q[-1], 6).tolist()} rad, goal {np.round(q_goal, 6).tolist()} rad"
            )
        q[0], q[-1] = q_start, q_goal
        self._last = (t.copy(), np.array(c, copy=True), q_ref, q.copy())
        spline = cubic_spline(t, q, "clamped")
        qd_null = spline(t, 1)
        qdd_null = spline(t, 2)
        if jac is None:
            _, jac = self._jacobians(q)
        else:  # the projection's Jacobians, at the exact start and goal at the ends
            jac[[0, -1]] = self._jacobians(q[[0, -1]])[1]
        gram = np.einsum("nik,njk->nij", jac, jac)

        def range_correction(target, null_part):
            rhs = target - np.einsum("nik,nk->ni", jac, null_part)
            return null_part + np.einsum("nik,ni->nk", jac, np.linalg.solve(gram, rhs[..., None])[..., 0])

        qd = range_correction(np.asarray(cd, dtype=float), qd_null)
        qd[0] = qd[-1] = 0.0
        drift = robot.cm_drifts(q, qd)
        qdd = range_correction(np.asarray(cdd, dtype=float) - drift, qdd_null)
        return q, qd, qdd

    def configuration_for(self, c, q_near, branch=None):
        q, error = self.project(c, q_near, q_near)
        if error > CM_TOLERANCE:
            return None
        return q


#: robot -> its TwoJointPlanarMapping (the closed form's constants are the robot's; the mapping keeps no
#: other state, so every request of the robot shares it)
_PLANAR_MAPPINGS = weakref.WeakKeyDictionary()


def make_cm_mapping(robot):
    """The mapping for this robot (closed form for planar 2-joint arms, made once per robot; a redundant
    arm's is new for every call: it remembers its last projection for the next one's warm start)."""
    if robot.nq < robot.cm_dim:
        raise InvalidRequestError(
            f"robot '{robot.name}' has {robot.nq} joints, fewer than its {robot.cm_dim} CM coordinates"
        )
    if robot.cm_dim == 2 and robot.nq == 2:
        mapping = _PLANAR_MAPPINGS.get(robot)
        if mapping is None:
            mapping = _PLANAR_MAPPINGS[robot] = TwoJointPlanarMapping(robot)
        return mapping
    return RedundantMapping(robot)
