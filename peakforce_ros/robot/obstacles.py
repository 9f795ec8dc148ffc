"""Obstacle boxes and collision checking of the robot's collision geometry (coal): against the
boxes and, for robots with an SRDF, against itself.

A configuration is "in collision" when some robot geometry comes closer than ``margin`` (m) to
some box (coal's security margin), or, for a robot with ``srdf_path``, when two of its link
geometries that the SRDF does not exempt (``disable_collisions``: adjacent or never-touching
links) come closer than ``self_margin`` (default 0: they touch).
"""

from __future__ import annotations

import weakref
from bisect import bisect_left, bisect_right
from dataclasses import dataclass

import coal
import numpy as np
import pinocchio as pin

from peakforce_ros.errors import InvalidObstacleError

#: Safety factor on the swept-distance bound (the largest joint deviation at the fine samples).
SWEEP_FACTOR = 1.1
#: m: coal's lower bounds on a pair's distance are trusted up to this much (its GJK tolerance is 1e-6 m).
CERTIFICATE_SLACK = 1e-5
#: Up to this many pairs are queried one by one; more in one call (``pin.computeCollisions``).
FEW_PAIRS = 6
#: One clearance certifies at most this many sample intervals ahead (then the pair is queried again).
CERTIFY_WINDOW = 32
#: m: the largest sweep added to a pair's margin in one certifying query.
SWEEP_QUERY_LIMIT = 0.05
#: From this many collision pairs on, ``in_collision`` uses a broad phase.
BROAD_PHASE_PAIRS = 8
#: The fine samples of a motion check are computed this many sample intervals at a time (where needed).
FINE_CHUNK = 16
#: The end-of-contact walk computes the fine samples' positions this many at a time.
RUN_BLOCK = 256
#: m: added to every pair's margin where :meth:`CollisionChecker.collision_test` queries the convex hulls
#: before the meshes (a hull clear by that much leaves its mesh clear beyond coal's GJK tolerance of 1e-6 m,
#: so the answer is the meshes' query's).
HULL_MARGIN = 1e-4


@dataclass(frozen=True)
class ObstacleBox:
    """A box no part of the robot may touch.

    ``center`` (m) and ``quaternion`` (x, y, z, w; unit) give its pose in ``frame`` ("" means
    the robot's root frame, ``RobotModel.base_frame``; else a link fixed to the root); ``size`` (m) are the full edge lengths along its own axes.
    Validation (:meth:`validated`) happens where the box is used, against a robot.
    """

    id: str
    center: tuple
    quaternion: tuple = (0.0, 0.0, 0.0, 1.0)
    size: tuple = (1.0, 1.0, 1.0)
    frame: str = ""

    def validated(self, robot) -> "ObstacleBox":
        """This box with numpy fields, in the robot's root frame (``frame`` ""), or InvalidObstacleError
        naming the bad value. A box in another frame fixed to the root (a ``world`` or ``table`` link,
        ``base_link``: see ``RobotModel.frame_placement``) is transformed; any other frame is refused."""
        label = f"obstacle box {self.id!r}"
        try:
            center = np.array(self.center, dtype=float).reshape(-1)
            quat = np.array(self.quaternion, dtype=float).reshape(-1)
            size = np.array(self.size, dtype=float).reshape(-1)
        except (TypeError, ValueError) as exc:
            raise InvalidObstacleError(f"{label}: center, quaternion and size must be numbers ({exc})") from exc
        if center.size != 3 or not np.all(np.isfinite(center)):
            raise InvalidObstacleError(f"{label}: center must be 3 finite numbers, got {center.tolist()}")
        if size.size != 3 or not np.all(np.isfinite(size)) or np.any(size <= 0.0):
            raise InvalidObstacleError(f"{label}: size must be 3 finite numbers > 0 (m), got {size.tolist()}")
        if quat.size != 4 or not np.all(np.isfinite(quat)):
            raise InvalidObstacleError(f"{label}: quaternion must be 4 finite numbers (x, y, z, w), got {quat.tolist()}")
        norm = float(np.linalg.norm(quat))
        if abs(norm - 1.0) > 1e-3:
            raise InvalidObstacleError(
                f"{label}: quaternion (x, y, z, w) must have unit length (within 1e-3), got norm {norm:.6g}"
            )
        box = ObstacleBox(str(self.id), center, quat / norm, size, "")
        if self.frame == "":
            return box
        placement = robot.frame_placement(str(self.frame), lambda reason: InvalidObstacleError(f"{label}: {reason}"))
        return box.moved(placement, "")

    def moved(self, placement: pin.SE3, frame: str) -> "ObstacleBox":
        """This box with its pose premultiplied by ``placement`` (the pose of its frame in ``frame``)."""
        pose = placement * self.placement()
        x, y, z, w = pin.Quaternion(pose.rotation).coeffs()
        return ObstacleBox(self.id, np.array(pose.translation), np.array([x, y, z, w]), np.array(self.size, dtype=float), frame)

    def placement(self) -> pin.SE3:
        """Pose of the box in its frame (validated boxes: the root frame)."""
        x, y, z, w = (float(v) for v in self.quaternion)
        rotation = pin.Quaternion(w, x, y, z).toRotationMatrix()
        return pin.SE3(rotation, np.array(self.center, dtype=float))


def validate_boxes(boxes, robot) -> tuple:
    """Validate every box against ``robot`` (in its root frame); ids must be unique. Returns the validated boxes."""
    validated = []
    seen = set()
    for box in boxes:
        if not isinstance(box, ObstacleBox):
            raise InvalidObstacleError(f"obstacles must be ObstacleBox, got {type(box).__name__}")
        if box.id in seen:
            raise InvalidObstacleError(f"obstacle box id {box.id!r} is used more than once")
        seen.add(box.id)
        validated.append(box.validated(robot))
    return tuple(validated)


def self_collision_pairs(robot) -> list[tuple[int, int]]:
    """Pairs of indices into ``robot.collision_model`` checked for self-collision: all pairs of
    geometries on different joints except the SRDF's disabled ones; none without ``srdf_path``."""
    srdf_path = getattr(robot, "srdf_path", None)
    if not srdf_path:
        return []
    geometry = robot.collision_model.copy()
    geometry.removeAllCollisionPairs()
    geometry.addAllCollisionPairs()
    pin.removeCollisionPairs(robot.model, geometry, srdf_path)
    return [(pair.first, pair.second) for pair in geometry.collisionPairs]


class CollisionChecker:
    """Robot collision geometry against a set of boxes, with a safety margin (m), and against
    itself (robots with an SRDF; ``self_collision`` False leaves that out).

    ``in_collision(q)`` is one coal collision query per pair (stops at the first hit); with
    :data:`BROAD_PHASE_PAIRS` pairs or more, only on the pairs whose inflated bounding boxes meet.
    ``colliding_pairs(q)`` names the robot/box pairs in contact, ``self_colliding_pairs(q)`` the
    robot/robot ones, ``describe_contacts(q)`` both for a message. Not thread safe: one checker per thread.
    """

    def __init__(self, robot, boxes, margin: float, self_collision: bool = True, self_margin: float = 0.0):
        self.robot = robot
        self.boxes = tuple(boxes)
        self.margin = float(margin)
        self.self_margin = float(self_margin)
        geometry = pin.GeometryModel()
        robot_ids = []
        for geom in robot.collision_model.geometryObjects:
            robot_ids.append(geometry.addGeometryObject(geom.copy()))
        box_ids = []
        for box in self.boxes:
            shape = coal.Box(*[float(s) for s in box.size])
            obj = pin.GeometryObject(f"box:{box.id}", 0, 0, box.placement(), shape)
            box_ids.append(geometry.addGeometryObject(obj))
        for r in robot_ids:
            for b in box_ids:
                geometry.addCollisionPair(pin.CollisionPair(r, b))
        box_pair_count = len(geometry.collisionPairs)
        # per robot/box pair: the robot geometry's joint and the box id (for contacts)
        self._box_pair_ends = [(geom.parentJoint, box.id) for geom in robot.collision_model.geometryObjects
                               for box in self.boxes]
        geometry_radii, self_pairs, self_radii = _collision_geometry_of(robot)
        if self_collision:
            for first, second in self_pairs:
                geometry.addCollisionPair(pin.CollisionPair(robot_ids[first], robot_ids[second]))
        self.geometry = geometry
        self.geometry_data = geometry.createData()
        count = len(geometry.collisionPairs)
        self._is_box_pair = np.arange(count) < box_pair_count
        self._box_pair_count = box_pair_count
        self._base_margins = np.where(self._is_box_pair, self.margin, self.self_margin)
        # per pair, the radii (m/rad) of the joints whose motion can change its distance: for a
        # robot/box pair, the robot geometry's (:func:`geometry_sweep_radii`: the joints that carry
        # it); for two links, those of the joints between them (a motion of their common ancestors
        # moves both rigidly)
        box_radii = np.array([geometry_radii[r] for r in range(len(robot_ids)) for _ in box_ids]).reshape(-1, robot.nq)
        self._pair_radii = np.vstack([box_radii] + ([self_radii] if self_collision else []))
        for request, base in zip(self.geometry_data.collisionRequests, self._base_margins):
            request.security_margin = float(base)
            request.break_distance = 0.0
            request.enable_contact = True
        self.model_data = robot.model.createData()
        self.checks = 0
        # many pairs: a broad phase (Pinocchio's, the objects' bounding boxes inflated by their pairs'
        # margins) skips the pairs whose boxes are apart; a few pairs are cheaper checked directly
        self._broad_phase = (pin.BroadPhaseManager_NaiveCollisionManager(robot.model, geometry, self.geometry_data)
                             if count >= BROAD_PHASE_PAIRS else None)
        self._requests = list(self.geometry_data.collisionRequests)
        self._results = list(self.geometry_data.collisionResults)  # each pair's result, updated in place by coal
        # per pair, SWEEP_FACTOR R_j: its sweep bound per rad of each joint's deviation
        self._sweep_radii = SWEEP_FACTOR * self._pair_radii
        self._sweep_request = coal.CollisionRequest()  # one pair's margin plus a sweep (motion_collision_run)
        self._sweep_request.break_distance = 0.0
        self._reach = np.full(count, 4)  # per pair, intervals its last margin-plus-sweep query certified
        self._test = None  # collision_test's function, once made
        self._hulls = None  # (geometry, data, results) of the links' convex hulls for certifying, once made
        self._widened = {}  # extra margin (m) -> the widened checker

    @property
    def self_pair_count(self) -> int:
        return int(np.count_nonzero(~self._is_box_pair))

    def motion_collision_run(self, t, q, qd, qdd, rate_hz):
        """First run of colliding instants of the interpolated motion, or None.

        The motion is the controller's quintic interpolation of the samples (t, q, qd, qdd),
        evaluated at ``rate_hz`` (fine samples). Pair by pair, a stretch of sample intervals
        [t_k, t_m+1] is certified collision-free when at t_k the pair is clear by its margin plus
        its sweep over the stretch, where ``sweep = 1.1 * sum_j R_j * max |q_j(t) - q_j(t_k)|``
        (max over the whole stretch, from the Bernstein hulls of its quintic segments; the fine
        samples are computed only where needed) bounds how far any point of the robot geometry
        moves from where it was at t_k (``R_j``: that geometry's, see :func:`geometry_sweep_radii`);
        for two links of the robot the sum runs over the joints between them only. The clearance comes from coal's
        lower bound on the pair's distance, a by-product of one collision query at t_k, so one
        query can certify many intervals (block certification); where that bound is too loose
        for even one interval, the pair is queried with its margin plus the one interval's sweep.
        In an interval some pair cannot certify, every fine sample is checked with the plain
        margins, on the uncertified pairs only (the certified ones are clear there). So the
        first colliding fine sample is the one a check of every fine sample finds; so is the run's
        last one (:meth:`_end_of_contact`: stretches where a contact's depth covers the sweep are not
        queried sample by sample). Returns
        ``(t_fine, q_fine, first, last)`` (indices into the fine samples) of the first colliding
        run, or None. (:meth:`first_collision_span`: the same run without every fine sample's positions.)
        """
        found = self._first_run(t, q, qd, qdd, rate_hz)
        if found is None:
            return None
        fine, first, last = found
        return fine.times, fine.positions(), first, last

    def first_collision_span(self, t, q, qd, qdd, rate_hz):
        """The first colliding run of :meth:`motion_collision_run` as ``(t_first, t_last, q_middle)``:
        the times (s) of its first and last fine samples and the positions (rad, (nq,)) at its middle
        fine sample (index ``(first + last) // 2``), or None; the fine samples' positions are computed
        only where the check needs them (not every one, as for ``motion_collision_run``'s ``q_fine``)."""
        found = self._first_run(t, q, qd, qdd, rate_hz)
        if found is None:
            return None
        fine, first, last = found
        middle = (first + last) // 2
        return float(fine.times[first]), float(fine.times[last]), fine.rows(middle, middle + 1)[0]

    def _first_run(self, t, q, qd, qdd, rate_hz):
        """(the fine samples (:class:`_FineSamples`), first, last) of the first colliding run, or None
        (see :meth:`motion_collision_run`)."""
        from peakforce_ros.robot.interpolation import quintic_position_hulls

        if self.empty:
            return None
        t = np.asarray(t, dtype=float)
        q = np.asarray(q, dtype=float)
        intervals = len(t) - 1
        if intervals < 1:
            return None
        # per interval and joint, the range of q over the whole interval (its quintic's Bernstein hull)
        lower, upper = quintic_position_hulls(t, q, qd, qdd)
        fine = _FineSamples(t, q, qd, qdd, rate_hz)  # computed where an interval or a run needs them
        certified_until = np.zeros(len(self._requests), dtype=int)  # pair p is clear on intervals < this
        k, first, hit_pair = 0, -1, None
        due = np.arange(len(self._requests))  # the pairs not certified on interval k
        while True:
            uncertified = self._certify_from(k, due, q[k], upper, lower, certified_until)
            if uncertified:
                begin, block = fine.interval(k)
                hit = self._first_contact_among(block, 0, len(block), uncertified)
                if hit is not None:
                    first, hit_pair = begin + int(hit[0]), hit[1]
                    break
                certified_until[uncertified] = k + 1  # clear at every fine sample of interval k
            k = int(certified_until.min())
            if k >= intervals:
                break
            due = (certified_until == k).nonzero()[0]
        if first < 0:
            return None
        return fine, first, self._end_of_contact(fine, first, hit_pair)

    def _end_of_contact(self, fine, first, pair):
        """Index of the last fine sample of the colliding run that starts at ``first``, where ``pair``
        is in contact: the run ends before the first fine sample at which no pair is in contact
        (plain margins). A pair in contact stays so while its sweep is below its margin minus the
        signed distance of its contact: the signed distance of two convex pieces (coal's contact is
        one between two convex pieces: shapes or mesh triangles) grows by at most the sweep, the
        bound on how far any point moves; so such a stretch is not queried sample by sample. The
        sweep from fine sample i to m is bounded by the sum of the pair's sweeps over the steps
        between them (``1.1 * sum_j R_j |dq_j|`` per step, see :meth:`motion_collision_run`). The fine
        samples' positions from ``first`` on are computed :data:`RUN_BLOCK` at a time, as the walk needs them."""
        model, model_data, geometry, data = self.robot.model, self.model_data, self.geometry, self.geometry_data
        results = self._results
        count = len(fine.times)
        ahead = [fine.rows(first, min(first + RUN_BLOCK, count))]  # positions of fine samples first, first + 1, ...
        steps = [np.abs(np.diff(ahead[0], axis=0))]
        travelled = {}  # pair -> its summed sweep (m) from fine sample `first` to each later one computed

        def extend():
            """One more block of fine samples' positions (and the steps to them)."""
            begin = first + sum(len(rows) for rows in ahead)
            rows = fine.rows(begin, min(begin + RUN_BLOCK, count))
            steps.append(np.abs(np.diff(np.vstack([ahead[-1][-1:], rows]), axis=0)))
            ahead.append(rows)
            ahead[:] = [np.vstack(ahead)]
            steps[:] = [np.vstack(steps)]
            travelled.clear()

        def travel(p):
            """The pair's summed sweeps (m) from fine sample ``first`` on, as a list (searched by bisection)."""
            column = travelled.get(p)
            if column is None:
                column = travelled[p] = np.concatenate(([0.0], np.cumsum(steps[0] @ self._sweep_radii[p]))).tolist()
            return column

        update, collides, margins = pin.updateGeometryPlacements, pin.computeCollision, self._base_margins.tolist()
        update(model, model_data, geometry, data, ahead[0][0])
        if not collides(geometry, data, pair):
            pair = self._colliding_pair(ahead[0][0])
        last = first
        while pair is not None and last + 1 < count:
            result = results[pair]
            if result.numContacts() > 0:
                room = margins[pair] - result.getContact(0).penetration_depth - CERTIFICATE_SLACK
                if room > 0.0:
                    column = travel(pair)
                    # the samples m > last whose summed sweep from `last` is below the room stay in contact
                    bound = column[last - first] + room
                    reach = bisect_left(column, bound)
                    while reach == len(column) and first + len(column) < count:  # past the positions computed
                        extend()
                        column = travel(pair)
                        reach = bisect_left(column, bound)
                    last = max(last, first + reach - 1)
                    if last + 1 >= count:
                        break
            # the next fine sample: the pair in contact so far first, then all pairs (as _colliding_pair)
            self.checks += 1
            if last + 1 - first >= len(ahead[0]):
                extend()
            update(model, model_data, geometry, data, ahead[0][last + 1 - first])
            if not collides(geometry, data, pair):
                pair = self._first_pair_in_contact() if pin.computeCollisions(geometry, data, True) else None
            if pair is not None:
                last += 1
        return last

    def _hull_geometry(self):
        """(geometry model, data, results) of the links' convex hulls (:func:`hull_geometry`) with the
        pairs' plain margins and no contacts, made once per checker: a hull holds its mesh, so a hull
        clear by some distance leaves its mesh clear by at least that much. None for a robot without
        mesh geometries (its shapes are their own hulls)."""
        if self._hulls is None:
            if not any(isinstance(obj.geometry, coal.BVHModelBase) for obj in self.robot.collision_model.geometryObjects):
                self._hulls = ()
                return None
            geometry = hull_geometry(self.robot, self)
            data = geometry.createData()
            for request, base in zip(data.collisionRequests, self._base_margins):
                request.security_margin = float(base)
                request.break_distance = 0.0
                request.enable_contact = False
            self._hulls = (geometry, data, list(data.collisionResults))
        return self._hulls or None

    def _certify_from(self, k, pairs, q_k, upper, lower, certified_until):
        """Certify ``pairs`` (pair indices, ascending) clear from sample interval k on, as far as each
        one's clearance at ``q_k`` covers its sweep; updates ``certified_until`` (see motion_collision_run)
        and returns the pairs (a list, ascending) not certified on interval k.

        Per pair, the convex hulls first (:meth:`_hull_geometry`: a GJK query, cheaper than the mesh's
        and with a tighter lower bound on the distance, which bounds the mesh's from below): a query
        with the plain margin gives coal's lower bound to certify from, and where it certifies nothing,
        a query with the margin plus the sweep over the intervals the pair covered last time (doubled).
        Where the hulls certify nothing, the meshes as before: a query with the plain margin (in
        contact: the interval is checked sample by sample, for this pair and the ones after it), its
        lower bound, and where that is too loose (near contact), a query with the margin plus the
        sweep over the intervals the pair covered last time (doubled), then over this interval only.
        Either way a certified stretch is clear, so the first colliding fine sample found is the same."""
        self.checks += 1
        model, model_data = self.robot.model, self.model_data
        hulls = self._hull_geometry()
        geometry, data = self.geometry, self.geometry_data
        update = pin.updateGeometryPlacements
        if hulls is not None:
            hulls, hull_data, hull_results = hulls
            update(model, model_data, hulls, hull_data, q_k)
        meshes_placed = False
        stop = k + CERTIFY_WINDOW
        # largest deviation of each joint from q_k over intervals k..m (m = k .. stop - 1), from the hulls
        deviation = np.maximum.accumulate(np.maximum(upper[k:stop] - q_k, q_k - lower[k:stop]), axis=0)
        # (pairs, intervals from k), each row nondecreasing; rows as lists, searched by bisection
        sweeps = (self._sweep_radii[pairs] @ deviation.T).tolist()
        results, request, reaches = self._results, self._sweep_request, self._reach
        collides, base_margins = pin.computeCollision, self._base_margins
        pairs = pairs.tolist()
        uncertified = []
        for j, pair in enumerate(pairs):
            column = sweeps[j]
            covered = 0
            if hulls is not None and not collides(hulls, hull_data, pair):
                covered = bisect_left(column, hull_results[pair].distance_lower_bound - CERTIFICATE_SLACK)
                if covered == 0:
                    reach = max(1, min(int(reaches[pair]), bisect_right(column, SWEEP_QUERY_LIMIT)))
                    request.security_margin = float(base_margins[pair] + column[reach - 1] + CERTIFICATE_SLACK)
                    if not collides(hulls, hull_data, pair, request):
                        bound = hull_results[pair].distance_lower_bound + column[reach - 1]
                        covered = max(reach, bisect_left(column, bound))
            if covered == 0:  # the meshes, as without the hulls
                if not meshes_placed:
                    update(model, model_data, geometry, data, q_k)
                    meshes_placed = True
                if collides(geometry, data, pair):
                    return uncertified + pairs[j:]  # in contact at t_k: this interval is checked sample by sample
                covered = bisect_left(column, results[pair].distance_lower_bound - CERTIFICATE_SLACK)
            if covered == 0:
                # the lower bound is too loose (it is, near contact): a query with the margin plus the
                # sweep over as many intervals as the pair covered last time (doubled; sweeps up to
                # SWEEP_QUERY_LIMIT: larger margins make coal's query slow), then over this one only
                reach = max(1, min(int(reaches[pair]), bisect_right(column, SWEEP_QUERY_LIMIT)))
                for attempt in (reach, 1) if reach > 1 else (1,):
                    request.security_margin = float(base_margins[pair] + column[attempt - 1] + CERTIFICATE_SLACK)
                    if not collides(geometry, data, pair, request):
                        # clear by that margin: its lower bound may certify further
                        bound = results[pair].distance_lower_bound + column[attempt - 1]
                        covered = max(attempt, bisect_left(column, bound))
                        break
                else:
                    uncertified.append(pair)
                    reaches[pair] = 1
                    continue
            certified_until[pair] = k + covered
            reaches[pair] = min(2 * covered, CERTIFY_WINDOW)
        return uncertified

    def _first_contact_among(self, q_fine, begin, end, pairs):
        """(index, pair) of the first fine sample in [begin, end) where one of ``pairs`` is in contact
        (plain margins), or None. Pair by pair, a run of fine samples is skipped when the pair is
        clear at its first sample by its margin plus its sweep over the run (as in motion_collision_run),
        and a fine sample when the pair's convex hulls are clear of each other by the margin (plus
        CERTIFICATE_SLACK, beyond coal's tolerance); the meshes are queried where the hulls are not clear."""
        found = None
        request = self._sweep_request
        model, model_data, geometry, data = self.robot.model, self.model_data, self.geometry, self.geometry_data
        hulls = self._hull_geometry()
        screened = hulls is not None  # robots without meshes: the shapes only
        if screened:
            hulls, hull_data, _ = hulls
        update, collides = pin.updateGeometryPlacements, pin.computeCollision
        for pair in pairs:
            radii = self._sweep_radii[pair]
            base = float(self._base_margins[pair])
            i, run = begin, 1
            stop = end if found is None else found[0]
            while i < stop:
                self.checks += 1
                q_i = q_fine[i]
                meshes_placed = False
                if screened:
                    update(model, model_data, hulls, hull_data, q_i)
                if run > 1:
                    block = q_fine[i:min(i + run, stop)]
                    sweep = float(np.abs(block - q_i).max(axis=0) @ radii)
                    request.security_margin = base + sweep + CERTIFICATE_SLACK
                    clear = screened and not collides(hulls, hull_data, pair, request)
                    if not clear:
                        update(model, model_data, geometry, data, q_i)
                        meshes_placed = True
                        clear = not collides(geometry, data, pair, request)
                    if clear:
                        i += len(block)
                        run *= 2
                        continue
                    run = 1
                if screened:
                    request.security_margin = base + CERTIFICATE_SLACK
                    clear = not collides(hulls, hull_data, pair, request)
                else:
                    clear = False
                if not clear:
                    if not meshes_placed:
                        update(model, model_data, geometry, data, q_i)
                    if collides(geometry, data, pair):
                        found = (i, pair)
                        break
                i += 1
                run = 2
        return found

    def _colliding_pair(self, q, pairs=None, likely=None):
        """Index of a pair in contact (plain margins) at q among ``pairs`` (None: all), or None;
        ``likely``, a pair that was in contact just before, is tried first."""
        self.checks += 1
        if pairs is None and likely is None:
            if not pin.computeCollisions(self.robot.model, self.model_data, self.geometry, self.geometry_data, q, True):
                return None
            return self._first_pair_in_contact()
        pin.updateGeometryPlacements(self.robot.model, self.model_data, self.geometry, self.geometry_data, q)
        if likely is not None and pin.computeCollision(self.geometry, self.geometry_data, likely):
            return likely
        if pairs is None or len(pairs) > FEW_PAIRS:
            if not pin.computeCollisions(self.geometry, self.geometry_data, True):
                return None
            return self._first_pair_in_contact()
        for pair in pairs:
            if pin.computeCollision(self.geometry, self.geometry_data, int(pair)):
                return int(pair)
        return None

    def _first_pair_in_contact(self):
        """After a query that stopped at its first contact: that pair (the ones before it were just found clear)."""
        for index, result in enumerate(self._results):
            if result.isCollision():
                return index
        raise AssertionError("a collision query reported a contact that no pair holds")

    @property
    def empty(self) -> bool:
        return len(self.geometry.collisionPairs) == 0

    def in_collision(self, q) -> bool:
        """True if any robot geometry is closer than ``margin`` to any box, or two robot geometries
        closer than ``self_margin`` to each other, at configuration q."""
        if self.empty:
            return False
        self.checks += 1
        if self._broad_phase is not None:
            return bool(pin.computeCollisions(self.robot.model, self.model_data, self._broad_phase, q, True))
        return bool(
            pin.computeCollisions(self.robot.model, self.model_data, self.geometry, self.geometry_data, q, True)
        )

    def collision_test(self):
        """:meth:`hull_screened_test`, made once per checker (its hull geometry and data are kept)."""
        if self._test is None:
            self._test = self.hull_screened_test()
        return self._test

    def widened(self, extra: float) -> "CollisionChecker":
        """A checker of the same boxes and robot pairs with ``extra`` m more margin from the boxes (the
        robot's own pairs keep theirs), made once per ``extra`` and kept with this checker."""
        found = self._widened.get(extra)
        if found is None:
            found = self._widened[extra] = CollisionChecker(self.robot, self.boxes, self.margin + extra,
                                                            self_collision=self.self_pair_count > 0,
                                                            self_margin=self.self_margin)
        return found

    def hull_screened_test(self):
        """``in_collision`` for many queries (a sampling planner's validity checks): a function of q
        (nq,) that is True in collision, the same answer with less Python per call (about 2 us of
        the 5-25 us a query takes on a UR5 or Panda among boxes) and, for a robot with mesh
        geometries, fewer mesh queries: the links' convex hulls (:func:`hull_geometry`) are queried
        first, every pair with :data:`HULL_MARGIN` on top of its margin, and the meshes only where a
        hull pair comes that close (with the broad phase: that pair's meshes, where they are in contact
        the answer is known; where they are clear, the hulls' broad phase again without that pair, and so
        on, in place of the meshes' broad phase: 14 % less CPU per query on UR5 box scenes, 2 % on Panda
        ones). A hull holds its mesh, so hulls clear by that much leave the meshes clear (beyond coal's
        tolerances): the answer is the meshes' query's. About a third less CPU for RRTConnect's and the
        shortcutting's checks on UR5 and Panda box scenes."""
        if self.empty:
            return lambda q: False
        model, data, compute = self.robot.model, self.model_data, pin.computeCollisions
        manager = self._broad_phase
        if manager is None:
            geometry, geometry_data = self.geometry, self.geometry_data

            def meshes(q):
                return compute(model, data, geometry, geometry_data, q, True)
        else:
            def meshes(q):
                return compute(model, data, manager, q, True)
        if not any(isinstance(obj.geometry, coal.BVHModelBase) for obj in self.robot.collision_model.geometryObjects):
            def test(q):
                self.checks += 1
                return meshes(q)
            return test
        hulls = hull_geometry(self.robot, self)
        hull_data = hulls.createData()
        for request, base in zip(hull_data.collisionRequests, self._base_margins):
            request.security_margin = float(base) + HULL_MARGIN
            request.break_distance = 0.0
        hull_model_data = model.createData()
        if manager is None:
            def test(q):
                self.checks += 1
                return compute(model, hull_model_data, hulls, hull_data, q, True) and meshes(q)
        else:
            hull_manager = pin.BroadPhaseManager_NaiveCollisionManager(model, hulls, hull_data)
            # the hull pair found in contact (the broad phase stops at it) is the mesh pair to query first
            found = pin.CollisionCallBackDefault(hulls, hull_data, True)
            geometry, geometry_data = self.geometry, self.geometry_data
            update, one = pin.updateGeometryPlacements, pin.computeCollision

            def test(q):
                self.checks += 1
                if not compute(model, hull_model_data, hull_manager, found, q):
                    return False
                update(model, data, geometry, geometry_data, q)
                pair = found.collisionPairIndex
                if one(geometry, geometry_data, pair):
                    return True
                # that pair's meshes are clear: the hulls' broad phase again without it (its placements
                # are those of q), each pair it finds with its meshes, until one is in contact or none is left
                cleared = [pair]
                hull_data.deactivateCollisionPair(pair)
                try:
                    while compute(hull_manager, found):
                        pair = found.collisionPairIndex
                        if one(geometry, geometry_data, pair):
                            return True
                        hull_data.deactivateCollisionPair(pair)
                        cleared.append(pair)
                    return False
                finally:
                    for pair in cleared:
                        hull_data.activateCollisionPair(pair)
            test.keep = (hulls, hull_data)  # the manager and the callback refer to them
        return test

    def first_collision(self, qs) -> int:
        """Index of the first configuration (rows of qs) in collision, or -1."""
        if self.empty:
            return -1
        test = self.collision_test()  # the same answers as in_collision
        for k, q in enumerate(qs):
            if test(q):
                return k
        return -1

    def colliding_pairs(self, q) -> list[tuple[str, str]]:
        """(robot geometry name, box id) of every robot/box pair closer than the margin at q."""
        return self._pairs_in_contact(q, boxes=True)

    def self_colliding_pairs(self, q) -> list[tuple[str, str]]:
        """(robot geometry name, robot geometry name) of every self-collision pair in contact at q."""
        return self._pairs_in_contact(q, boxes=False)

    def describe_contacts(self, q, limit: int = 3) -> str:
        """What the robot meets at q, for messages: "'<geometry>' with box '<id>'" for the boxes,
        "'<geometry>' with '<geometry>' (self-collision)" for the robot itself, at most ``limit``
        of each, comma-separated ("" when nothing is in contact)."""
        named = [f"'{g}' with box '{b}'" for g, b in self.colliding_pairs(q)[:limit]]
        named += [f"'{a}' with '{b}' (self-collision)" for a, b in self.self_colliding_pairs(q)[:limit]]
        return ", ".join(named)

    def _pairs_in_contact(self, q, boxes):
        pairs = []
        for index in self._contacts_among(q, boxes):
            pair = self.geometry.collisionPairs[index]
            first = self.geometry.geometryObjects[pair.first].name
            second = self.geometry.geometryObjects[pair.second].name
            pairs.append((first, second.removeprefix("box:")))
        return pairs

    def _contacts_among(self, q, boxes):
        """Indices of the robot/box pairs (``boxes`` True) or the self-collision pairs in contact
        at q, in pair order; only those pairs are queried."""
        if self.empty:
            return []
        self.checks += 1
        pin.updateGeometryPlacements(self.robot.model, self.model_data, self.geometry, self.geometry_data, q)
        indices = range(self._box_pair_count) if boxes else range(self._box_pair_count, len(self._requests))
        geometry, data, collides = self.geometry, self.geometry_data, pin.computeCollision
        return [index for index in indices if collides(geometry, data, index)]

    def contacts(self, q) -> list[tuple[int, str, np.ndarray, np.ndarray]]:
        """Robot/box contacts closer than the margin at q: (robot joint id, box id, point (3,), normal (3,)).

        The point lies on the robot geometry's side, the unit normal points from the robot
        towards the box (base frame).
        """
        found = []
        for index in self._contacts_among(q, boxes=True):
            result = self._results[index]
            if result.numContacts() > 0:
                contact = result.getContact(0)
                joint, box = self._box_pair_ends[index]
                found.append((joint, box, np.array(contact.pos), np.array(contact.normal)))
        return found


class _FineSamples:
    """The fine samples of :meth:`CollisionChecker.motion_collision_run`: the quintic interpolation of
    the samples (t, q, qd, qdd) at ``rate_hz`` (:func:`.interpolation.quintic_resample`'s times and
    values), evaluated where the check needs them: :data:`FINE_CHUNK` sample intervals at a time
    (:meth:`interval`), a range of fine samples (:meth:`rows`), or all at once (:meth:`positions`).
    The segments' quintic coefficients are computed once (:func:`.interpolation.quintic_coefficients`)."""

    def __init__(self, t, q, qd, qdd, rate_hz):
        self._arguments = (t, q, qd, qdd, rate_hz)
        self._segments = None
        self._chunks = {}
        self._positions = None

    def _prepare(self):
        from peakforce_ros.robot.interpolation import quintic_coefficients, quintic_sample_times

        if self._segments is None:
            t, q, qd, qdd, rate_hz = self._arguments
            self.times = quintic_sample_times(t, rate_hz)
            intervals = np.arange(len(t) - 1)
            segment = np.clip(np.searchsorted(t, self.times, side="right") - 1, 0, len(t) - 2)
            # fine samples starts[k]:ends[k] lie in sample interval k
            self.starts = np.searchsorted(segment, intervals, side="left")
            self.ends = np.searchsorted(segment, intervals, side="right")
            self._segment = segment
            self._segments = quintic_coefficients(t, q, qd, qdd)
        return self._segments

    def rows(self, begin, end) -> np.ndarray:
        """Positions (rad, (end - begin, nq)) of the fine samples begin .. end - 1."""
        from peakforce_ros.robot.interpolation import quintic_positions

        segments = self._prepare()
        if self._positions is not None:
            return self._positions[begin:end]
        return quintic_positions(segments, self._segment[begin:end], self.times[begin:end])

    def interval(self, k):
        """(index of its first fine sample, its fine positions (m, nq)) of sample interval k."""
        self._prepare()
        begin, end = int(self.starts[k]), int(self.ends[k])
        if self._positions is not None:
            return begin, self._positions[begin:end]
        chunk = k // FINE_CHUNK
        block = self._chunks.get(chunk)
        if block is None:
            low = int(self.starts[chunk * FINE_CHUNK])
            high = int(self.ends[min((chunk + 1) * FINE_CHUNK, len(self.starts)) - 1])
            block = self._chunks[chunk] = (low, self.rows(low, high))
        low, rows = block
        return begin, rows[begin - low:end - low]

    def positions(self) -> np.ndarray:
        """Every fine sample's positions (rad, (M, nq))."""
        if self._positions is None:
            self._prepare()
            self._positions = self.rows(0, len(self.times))
        return self._positions


_COLLISION_GEOMETRY = weakref.WeakKeyDictionary()


def _collision_geometry_of(robot):
    """(per-geometry sweep radii (n_geometries, nq), self-collision pairs, their radii (pairs, nq)) of ``robot``, computed once
    per robot (a checker is made per request; the SRDF and the chains do not change)."""
    cached = _COLLISION_GEOMETRY.get(robot)
    if cached is None:
        per_geometry = geometry_sweep_radii(robot)
        pairs = self_collision_pairs(robot)
        objects = robot.collision_model.geometryObjects
        # a joint between two links moves one of them only (the other is 0 in its row); their common
        # ancestors move both rigidly
        rows = [np.where(_joints_between(robot.model, objects[a].parentJoint, objects[b].parentJoint),
                         per_geometry[a] + per_geometry[b], 0.0) for a, b in pairs]
        cached = (per_geometry, pairs, np.array(rows, dtype=float).reshape(len(pairs), robot.nq))
        _COLLISION_GEOMETRY[robot] = cached
    return cached


def _joints_between(model, joint_a, joint_b) -> np.ndarray:
    """Mask (nq,) of the joints on the chain between joints a and b, below their common ancestors."""
    def chain(joint):
        joints = []
        while joint > 0:
            joints.append(joint)
            joint = model.parents[joint]
        return joints

    up_a, up_b = chain(joint_a), chain(joint_b)
    mask = np.zeros(model.nq, dtype=bool)
    for joint in set(up_a) ^ set(up_b):
        mask[model.joints[joint].idx_q] = True
    return mask


def geometry_sweep_radii(robot) -> np.ndarray:
    """R_gj (n_geometries, nq; m per rad, or 1 for prismatic joints): no point of the robot's collision
    geometry g moves more than ``sum_j R_gj |dq_j|`` when the joints move by dq (a bound for any
    configuration: joint-origin distances are bounded by the sums of the joint offsets along the
    chain, the geometry by its bounding sphere); R_gj is 0 for the joints that do not move g."""
    model = robot.model
    parents = list(model.parents)
    offset = [float(np.linalg.norm(model.jointPlacements[j].translation)) for j in range(model.njoints)]
    objects = robot.collision_model.geometryObjects
    radii = np.zeros((len(objects), robot.nq))
    for row, geom in enumerate(objects):
        shape = geom.geometry
        shape.computeLocalAABB()
        extent = float(np.linalg.norm(geom.placement.translation) + np.linalg.norm(shape.aabb_center) + shape.aabb_radius)
        joint = geom.parentJoint
        distance = 0.0  # bound on |o_ancestor - o_joint| walking up the chain
        while joint > 0:
            index = model.joints[joint].idx_q
            prismatic = model.joints[joint].shortname().startswith("JointModelP")
            radii[row, index] = 1.0 if prismatic else distance + extent
            distance += offset[joint]
            joint = parents[joint]
    return radii


def sweep_radii(robot) -> np.ndarray:
    """R_j (m per rad, or 1 for prismatic joints): no point of the robot's collision geometry
    moves more than ``sum_j R_j |dq_j|`` when the joints move by dq: the largest
    :func:`geometry_sweep_radii` of each joint."""
    per_geometry = geometry_sweep_radii(robot)
    return per_geometry.max(axis=0) if len(per_geometry) else np.zeros(robot.nq)


_HULLS = weakref.WeakKeyDictionary()


def hull_geometry(robot, checker):
    """A geometry model with the checker's objects and pairs, the robot's meshes replaced by their
    convex hulls (computed once per robot, on copies: the robot's own shapes are left as they are).
    A hull holds its mesh, so its distance to anything is at most the mesh's."""
    hulls = _HULLS.get(robot)
    if hulls is None:
        hulls = []
        for obj in robot.collision_model.geometryObjects:
            shape = obj.geometry
            if isinstance(shape, coal.BVHModelBase):
                shape = shape.clone()
                shape.buildConvexHull(False, "Qt")
                shape = shape.convex
            hulls.append(shape)
        _HULLS[robot] = hulls
    geometry = pin.GeometryModel()
    for k, obj in enumerate(checker.geometry.geometryObjects):
        copy = obj.copy()
        if k < len(hulls):
            copy.geometry = hulls[k]
        geometry.addGeometryObject(copy)
    for pair in checker.geometry.collisionPairs:
        geometry.addCollisionPair(pin.CollisionPair(pair.first, pair.second))
    return geometry


def approach_rate(model, data, jacobians, joint, point, direction):
    """(nq,) rate of ``direction . point`` (base frame) for ``point`` fixed to ``joint`` (0: the base):
    ``direction . (v_o + w x r) = direction . v_o + (r x direction) . w`` with the joint's Jacobian
    (``jacobians``: a cache per configuration, after ``pin.computeJointJacobians``). ``point`` and
    ``direction`` may also be (n, 3) rows of points on the same joint: then (n, nq), one rate per row."""
    d = np.asarray(direction)
    if joint == 0:
        return np.zeros(d.shape[:-1] + (model.nv,))
    jac = jacobians.get(joint)
    if jac is None:
        jac = jacobians[joint] = pin.getJointJacobian(model, data, joint, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
    r = point - data.oMi[joint].translation
    moment = np.stack([r[..., 1] * d[..., 2] - r[..., 2] * d[..., 1], r[..., 2] * d[..., 0] - r[..., 0] * d[..., 2],
                       r[..., 0] * d[..., 1] - r[..., 1] * d[..., 0]], axis=-1)
    return d @ jac[:3] + moment @ jac[3:]


def bounding_spheres(geometry):
    """Per geometry object, the centre (its own frame) and radius (m) of a sphere holding it: ((G, 3), (G,))."""
    centres, radii = [], []
    for obj in geometry.geometryObjects:
        shape = obj.geometry
        shape.computeLocalAABB()
        centres.append(np.array(shape.aabb_center))
        radii.append(float(shape.aabb_radius))
    return np.array(centres), np.array(radii)
