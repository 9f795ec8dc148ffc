"""Geometries wholly inside a closed collision mesh: contact that a surface check cannot see.

coal checks a triangle mesh (``BVHModel``, e.g. a link's collision STL) by its triangles, so a
geometry that lies wholly inside a link's mesh touches none of them and counts as clear: on the
UR5 the flange's ``ee_link`` box folded into the hollow of the forearm mesh is "collision-free"
although the wrist is then inside the forearm. Such a configuration is an island: every motion
into it crosses the mesh surface, which the certified motion check
(:meth:`.obstacles.CollisionChecker.motion_collision_run`) sees, so a sampling planner can never
reach it and a plan can never leave it. The start and the goal are therefore checked once with
:func:`enclosed_pairs` as well (a configuration check per sample would cost too much, and a motion
from a configuration without enclosure cannot reach one without crossing a surface).

A point is inside a closed mesh when its generalised winding number (the solid angle the
triangles subtend at it, over 4 pi) is about 1 (outside: about 0); this is robust to small gaps
in the mesh. When two geometries' surfaces do not meet, one is inside the other exactly when one
point of it is: a vertex of a mesh, the centre of a convex primitive (a box, a sphere, ...).
"""

from __future__ import annotations

import weakref

import numpy as np
import pinocchio as pin

#: Winding number above which a point counts as inside a closed mesh (0 outside, 1 inside).
INSIDE_WINDING = 0.5

_triangles_cache: dict = {}


def _mesh_triangles(geometry_object):
    """The triangles (T, 3, 3) of a geometry object's mesh in the mesh's frame (m), or None when it
    is not a mesh. Cached per mesh file, scale and size (the python wrappers of one coal shape differ)."""
    shape = geometry_object.geometry
    if not hasattr(shape, "tri_indices") or shape.num_tris == 0:
        return None
    key = (geometry_object.meshPath, tuple(np.asarray(geometry_object.meshScale, dtype=float)), shape.num_tris,
           shape.num_vertices, tuple(np.asarray(shape.vertex(0), dtype=float)))
    triangles = _triangles_cache.get(key)
    if triangles is None:
        vertices = np.asarray(shape.vertices(), dtype=float)
        indices = np.array([[t[0], t[1], t[2]] for t in (shape.tri_indices(i) for i in range(shape.num_tris))])
        triangles = _triangles_cache[key] = vertices[indices]
    return triangles


def winding_number(triangles, point) -> float:
    """Generalised winding number of the closed triangle mesh ``triangles`` (T, 3, 3) at ``point`` (3,)
    (same frame): about 1 inside, 0 outside (Van Oosterom and Strackee's solid angle per triangle)."""
    a, b, c = (triangles[:, i, :] - point for i in range(3))
    la, lb, lc = (np.linalg.norm(v, axis=1) for v in (a, b, c))
    numerator = np.einsum("ij,ij->i", a, np.cross(b, c))
    denominator = (la * lb * lc + np.einsum("ij,ij->i", a, b) * lc + np.einsum("ij,ij->i", b, c) * la
                   + np.einsum("ij,ij->i", c, a) * lb)
    return float(np.sum(np.arctan2(numerator, denominator)) / (2.0 * np.pi))


def _inner_point(shape):
    """A point (3,) of the shape's solid in its own frame: a vertex of a mesh, the centre of a primitive."""
    if hasattr(shape, "tri_indices") and shape.num_vertices:
        return np.asarray(shape.vertex(0), dtype=float)
    shape.computeLocalAABB()
    return np.asarray(shape.aabb_center, dtype=float)


def _geometry_sides(robot):
    """Per geometry of ``robot.collision_model``: ``(its mesh's triangles or None, a point of its solid
    (its frame), its mesh's local bounding box min and max or None, its name)``. Computed once per
    robot (a checker is made per request; the robot's geometry does not change)."""
    sides = _GEOMETRY_SIDES.get(robot)
    if sides is None:
        sides = []
        for geometry_object in robot.collision_model.geometryObjects:
            triangles = _mesh_triangles(geometry_object)
            box_min = box_max = None
            if triangles is not None:
                box = geometry_object.geometry.aabb_local  # computed by the mesh's loader
                box_min, box_max = np.array(box.min_, dtype=float), np.array(box.max_, dtype=float)
            sides.append((triangles, _inner_point(geometry_object.geometry), box_min, box_max,
                          geometry_object.name.removeprefix("box:")))
        _GEOMETRY_SIDES[robot] = sides
    return sides


def _mesh_sides(checker):
    """Per checked pair, its (outer, inner) orders whose outer geometry is a mesh: ``(outer index, inner
    index, the outer mesh's triangles, a point of the inner geometry's solid (its frame), the outer
    mesh's local bounding box min and max, inner name, outer name)``. Computed once per checker, from
    the robot's geometries' parts (:func:`_geometry_sides`, once per robot: the checker's first
    geometries are the robot's, in order) and the checker's boxes."""
    sides = _SIDES.get(checker)
    if sides is None:
        robot_sides = _geometry_sides(checker.robot)
        objects = checker.geometry.geometryObjects
        parts = {}

        def part(index):
            if index < len(robot_sides):
                return robot_sides[index]
            found = parts.get(index)
            if found is None:  # a box: convex, coal sees into it itself
                geometry_object = objects[index]
                found = parts[index] = (None, _inner_point(geometry_object.geometry), None, None,
                                        geometry_object.name.removeprefix("box:"))
            return found

        sides = []
        for pair in checker.geometry.collisionPairs:
            found = []
            for outer, inner in ((pair.first, pair.second), (pair.second, pair.first)):
                triangles, _, box_min, box_max, outer_name = part(outer)
                if triangles is None:
                    continue  # coal sees into convex primitives itself
                _, inner_point, _, _, inner_name = part(inner)
                found.append((outer, inner, triangles, inner_point, box_min, box_max, inner_name, outer_name))
            sides.append(found)
        _SIDES[checker] = sides
    return sides


_GEOMETRY_SIDES = weakref.WeakKeyDictionary()
_SIDES = weakref.WeakKeyDictionary()


def _side_arrays(checker):
    """:func:`_mesh_sides` flattened for one vectorised bounding-box screen: ``(sides, pair of each
    side, outer indices, inner indices, inner points (S, 3; the inner geometry's frame), the outer
    meshes' local bounding boxes' min and max (S, 3))``, the sides in pair order. Once per checker."""
    arrays = _SIDE_ARRAYS.get(checker)
    if arrays is None:
        flat = [(pair, side) for pair, sides in enumerate(_mesh_sides(checker)) for side in sides]
        sides = [side for _, side in flat]
        arrays = _SIDE_ARRAYS[checker] = (
            sides, [pair for pair, _ in flat], np.array([side[0] for side in sides], dtype=int),
            np.array([side[1] for side in sides], dtype=int), np.array([side[3] for side in sides]).reshape(-1, 3),
            np.array([side[4] for side in sides]).reshape(-1, 3), np.array([side[5] for side in sides]).reshape(-1, 3))
    return arrays


_SIDE_ARRAYS = weakref.WeakKeyDictionary()


def enclosed_pairs(checker, q) -> list[tuple[str, str]]:
    """(inner, outer) names of the checked geometry pairs of ``checker`` (an
    :class:`.obstacles.CollisionChecker`) where, at configuration ``q`` (rad), one geometry lies
    wholly inside the other's closed mesh (boxes by their id, robot geometries by name).

    The inner geometry's point is brought into every outer mesh's frame at once; only the points
    inside the mesh's bounding box get the winding number."""
    if checker.empty:
        return []
    sides, pair_of, outer, inner, points, box_min, box_max = _side_arrays(checker)
    if not sides:
        return []
    placements = checker.geometry_data.oMg
    pin.updateGeometryPlacements(checker.robot.model, checker.model_data, checker.geometry, checker.geometry_data,
                                 np.asarray(q, dtype=float))
    rotations = np.array([placement.rotation for placement in placements])
    translations = np.array([placement.translation for placement in placements])
    # the inner point in the world frame, then in the outer mesh's frame
    world = np.einsum("sij,sj->si", rotations[inner], points) + translations[inner]
    local = np.einsum("sji,sj->si", rotations[outer], world - translations[outer])
    found, done = [], set()
    for index in np.flatnonzero(((local >= box_min) & (local <= box_max)).all(axis=1)):
        pair = pair_of[index]
        if pair in done:
            continue
        _, _, triangles, _, _, _, inner_name, outer_name = sides[index]
        if winding_number(triangles, local[index]) > INSIDE_WINDING:
            found.append((inner_name, outer_name))
            done.add(pair)
    return found
