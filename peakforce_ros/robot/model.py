"""The robot description: Pinocchio kinematic/dynamic model, collision geometry, CM coordinates.

A :class:`RobotModel` is immutable after construction (do not modify ``model`` or
``collision_model``); per-call scratch space (``pin.Data``) is kept per thread.
All positions are in metres in the robot's base frame (the URDF root link, which
Pinocchio calls the universe frame), angles in radians.

CM coordinates: planar arms (every joint revolute, all axes parallel) plan in 2-D, in the plane
spanned by ``cm_basis`` (3 x 2, orthonormal columns in the base frame; the base x and y axes
when the joint axes are along base z). Spatial arms plan in 3-D with ``cm_basis`` the identity.
"""

from __future__ import annotations

import math
import os
import threading
import xml.etree.ElementTree as ElementTree

import numpy as np
import pinocchio as pin

from peakforce_ros.data_files import data_file
from peakforce_ros.errors import InvalidGoalError, InvalidRequestError, InvalidStartError

#: Velocities with a magnitude above this (rad/s or m/s) are "not at rest".
REST_VELOCITY_TOLERANCE = 1e-6
#: Positions may exceed a joint limit by this much (rad or m) and still count as inside.
LIMIT_TOLERANCE = 1e-9

def default_package_dirs() -> list[str]:
    """Folders searched for ``package://`` mesh URIs: ROS_PACKAGE_PATH, the ``share`` folders of
    AMENT_PREFIX_PATH, and the one holding example-robot-data's ``example-robot-data`` package."""
    dirs = []
    for entry in os.environ.get("ROS_PACKAGE_PATH", "").split(os.pathsep):
        if entry:
            dirs.append(entry)
    for prefix in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep):
        if prefix:
            dirs.append(os.path.join(prefix, "share"))
    try:
        from example_robot_data.robots_loader import getModelPath

        robots = getModelPath("ur_description")  # .../share/example-robot-data/robots
        dirs.append(os.path.dirname(os.path.dirname(os.path.abspath(robots))))
    except Exception:  # example-robot-data absent or laid out differently: not needed then
        pass
    return [d for d in dict.fromkeys(dirs) if os.path.isdir(d)]


def revolute_from_continuous(xml: str) -> tuple[str, list[str]]:
    """A URDF document with every ``type="continuous"`` joint made ``type="revolute"`` without a
    position range, and the names of those joints (document order).

    A continuous joint is kinematically a revolute joint without position limits. Pinocchio would
    model it with two configuration coordinates (cos, sin; ``nq != nv``); as a revolute joint it has
    one angle (rad), the coordinate ``/joint_states`` gives. Its ``<limit>`` keeps the URDF's
    ``effort`` and ``velocity`` and drops ``lower``/``upper`` (a joint without ``<limit>`` gets
    one), so Pinocchio reads the range as 0..0, which :class:`RobotModel` reads as unlimited.
    A document without continuous joints is returned unchanged (same text).
    """
    try:
        root = ElementTree.fromstring(xml)
    except ElementTree.ParseError as exc:
        raise InvalidRequestError(f"cannot parse the robot URDF: {exc}") from exc
    joints = [joint for joint in root.iter("joint") if joint.get("type") == "continuous"]
    if not joints:
        return xml, []
    for joint in joints:
        joint.set("type", "revolute")
        limit = joint.find("limit")
        if limit is None:
            limit = ElementTree.SubElement(joint, "limit", {"effort": "0", "velocity": "0"})
        limit.attrib.pop("lower", None)
        limit.attrib.pop("upper", None)
    return ElementTree.tostring(root, encoding="unicode"), [joint.get("name") for joint in joints]


def angle_configuration(source_model, q_source, model) -> np.ndarray:
    """A configuration of ``source_model`` (Pinocchio's own reading of a URDF: a continuous joint as
    (cos, sin)) in the angle coordinates of ``model`` (its joints matched by name; rad or m)."""
    q_source = np.asarray(q_source, dtype=float)
    q = np.array(pin.neutral(model), dtype=float)
    for j in range(1, model.njoints):
        source = source_model.joints[source_model.getJointId(model.names[j])]
        value = q_source[source.idx_q:source.idx_q + source.nq]
        q[model.joints[j].idx_q] = math.atan2(value[1], value[0]) if source.nq == 2 else value[0]
    return q


def _revolute_axis_local(joint) -> np.ndarray | None:
    """Unit rotation axis of a 1-DoF revolute joint in its own frame, or None if not revolute."""
    short = joint.shortname()
    if short in ("JointModelRX", "JointModelRY", "JointModelRZ", "JointModelRevoluteUnaligned"):
        if short == "JointModelRX":
            return np.array([1.0, 0.0, 0.0])
        if short == "JointModelRY":
            return np.array([0.0, 1.0, 0.0])
        if short == "JointModelRZ":
            return np.array([0.0, 0.0, 1.0])
        return np.array(joint.axis, dtype=float)
    return None


class RobotModel:
    """An arm fixed to its base: kinematics, dynamics, collision geometry and CM coordinates.

    Attributes: ``name``; ``model`` (``pin.Model``, gravity set to zero: gravity is passed to
    the functions that need it); ``collision_model`` (``pin.GeometryModel``); ``joint_names``
    (planning joints, in configuration order); ``lower_limits`` / ``upper_limits`` (rad or m;
    a URDF limit pair lower == upper, as in example-robot-data's double_pendulum, means
    unlimited and becomes -inf/+inf); ``total_mass`` (kg, of the moving links, excluding the
    base link); ``cm_dim`` (2 planar, 3 spatial); ``cm_basis`` (3 x cm_dim); ``plane_normal``
    (planar arms: the joint axis, else None); ``base_frame`` (the root link name);
    ``locked_joint_names`` (joints fixed by ``pin.buildReducedModel``, e.g. the Panda fingers; only
    the joints named by the caller are locked, never by a rule on the names);
    ``source`` (where the description came from: ``urdf_path``, ``urdf_string`` (the URDF text) or
    ``name`` (example-robot-data), and ``locked_positions``, joint name -> the locked value, rad or m);
    ``srdf_path`` (the SRDF whose ``disable_collisions`` pairs are exempt from the self-collision
    check, or None: no self-collision check);
    ``fixed_frames`` (links fixed to the root, see :meth:`frame_placement`);
    ``continuous_joints`` (the URDF's ``type="continuous"`` joints, planned as revolute joints
    without position limits, see :func:`revolute_from_continuous`: one angle each, limits -inf/+inf;
    a goal angle is taken as given, never wrapped, so a caller who wants the short way round gives
    the goal within pi of the start).
    """

    def __init__(self, model, collision_model, name=None, base_frame=None, locked_joint_names=(), source=None,
                 srdf_path=None, continuous_joints=()):
        if model.nq != model.nv:
            raise InvalidRequestError(
                f"robot '{name or model.name}': the model has nq={model.nq} != nv={model.nv} (a continuous joint "
                "as Pinocchio's cos/sin joint); load the URDF with RobotModel.from_urdf_string, from_urdf_file or "
                "from_example_robot_data, which plan continuous joints as revolute joints without limits"
            )
        if model.nv == 0:
            raise InvalidRequestError(f"robot '{name or model.name}' has no movable joint")
        for j in range(1, model.njoints):
            if model.joints[j].nv != 1:
                raise InvalidRequestError(
                    f"robot '{name or model.name}': joint '{model.names[j]}' has {model.joints[j].nv} "
                    "degrees of freedom; only 1-DoF joints are supported"
                )
        model.gravity = pin.Motion.Zero()
        if srdf_path is not None and not os.path.isfile(os.fspath(srdf_path)):
            raise InvalidRequestError(f"SRDF file not found: {srdf_path}")
        self.srdf_path = None if srdf_path is None else os.fspath(srdf_path)
        self.model = model
        self.collision_model = collision_model
        self.name = name or model.name
        self.source = source or {}
        self.joint_names = [model.names[j] for j in range(1, model.njoints)]
        self.locked_joint_names = list(locked_joint_names)
        lower = np.array(model.lowerPositionLimit, dtype=float)
        upper = np.array(model.upperPositionLimit, dtype=float)
        unlimited = ~(upper > lower)
        self.continuous_joints = [joint for joint in continuous_joints if joint in self.joint_names]
        unlimited |= np.isin(self.joint_names, self.continuous_joints)
        lower[unlimited] = -np.inf
        upper[unlimited] = np.inf
        self.lower_limits = lower
        self.upper_limits = upper
        velocity = np.array(model.velocityLimit, dtype=float)
        velocity[~(velocity > 0.0)] = np.inf  # a zero or missing URDF velocity limit: unlimited
        #: URDF velocity limits (rad/s, or m/s for prismatic joints), joint_names order; inf where the
        #: URDF gives none. The one reading of them: the planner's check, the yardstick and the peers use it.
        self.velocity_limits = velocity
        self.total_mass = float(sum(model.inertias[j].mass for j in range(1, model.njoints)))
        if not self.total_mass > 0.0:
            raise InvalidRequestError(f"robot '{self.name}': the moving links have no mass")
        if base_frame is None:
            base_frame = "universe"
            for frame in model.frames:
                if frame.parentJoint == 0 and frame.type == pin.FrameType.BODY:
                    base_frame = frame.name
                    break
        self.base_frame = base_frame
        # Links fixed to the root (parent joint: the universe), placements composed up to the root by Pinocchio.
        self._fixed_frames = {
            frame.name: pin.SE3(frame.placement) for frame in model.frames
            if frame.parentJoint == 0 and frame.type == pin.FrameType.BODY
        }
        self.root_joints = [j for j in range(1, model.njoints) if model.parents[j] == 0]
        self._local = threading.local()
        self.plane_normal = self._planar_axis()
        if self.plane_normal is None:
            self.cm_dim = 3
            self.cm_basis = np.eye(3)
        else:
            self.cm_dim = 2
            self.cm_basis = self._plane_basis(self.plane_normal)
        # Size of the robot (m): a scale for search steps in CM space.
        data = self.data
        pin.forwardKinematics(model, data, pin.neutral(model))
        reach = max(np.linalg.norm(data.oMi[j].translation) for j in range(1, model.njoints))
        self.reach_scale = float(max(reach, 0.1))

    def __reduce__(self):
        """Pickled as its Pinocchio models and what the constructor was given (the sampling's worker
        processes, :mod:`.sampling_workers`, get the robot this way); the rest is derived again."""
        return (RobotModel, (self.model, self.collision_model, self.name, self.base_frame, self.locked_joint_names,
                             self.source, self.srdf_path, self.continuous_joints))

    # ----------------------------------------------------------------- constructors
    @classmethod
    def from_urdf_string(cls, xml: str, name=None, package_dirs=None, locked_joints=()):
        """From a URDF document (the ROS ``robot_description``).

        ``package://`` meshes resolve via ``package_dirs`` (default :func:`default_package_dirs`).
        """
        model, collision, continuous = cls._build_from_text(xml, package_dirs)
        return cls._finish(model, collision, name, locked_joints, {"urdf_string": xml}, continuous=continuous)

    @staticmethod
    def _build_from_text(xml: str, package_dirs=None):
        """(Pinocchio model, collision model, continuous joint names) of a URDF document, its
        continuous joints as revolute ones (:func:`revolute_from_continuous`)."""
        planned, continuous = revolute_from_continuous(xml)
        try:
            model = pin.buildModelFromXML(planned)
        except Exception as exc:  # pinocchio raises ValueError/RuntimeError on bad XML
            raise InvalidRequestError(f"cannot parse the robot URDF: {exc}") from exc
        dirs = default_package_dirs() if package_dirs is None else list(package_dirs)
        try:
            collision = pin.buildGeomFromUrdfString(model, planned, pin.GeometryType.COLLISION, package_dirs=dirs)
        except Exception as exc:
            raise InvalidRequestError(f"cannot load the robot's collision geometry: {exc} (searched {dirs})") from exc
        return model, collision, continuous

    @classmethod
    def from_urdf_file(cls, path, name=None, package_dirs=None, locked_joints=(), srdf_path=None):
        """From a URDF file; meshes resolve relative to ``package_dirs`` (default: two folders up);
        ``srdf_path``: optional SRDF for the self-collision check."""
        path = os.fspath(path)
        if not os.path.isfile(path):
            raise InvalidRequestError(f"URDF file not found: {path}")
        if package_dirs is None:
            package_dirs = [os.path.dirname(os.path.dirname(os.path.abspath(path)))] + default_package_dirs()
        try:
            model = pin.buildModelFromUrdf(path)
        except Exception as exc:
            raise InvalidRequestError(f"cannot parse the robot URDF {path}: {exc}") from exc
        if model.nq != model.nv:  # continuous joints: plan them in angles, from the rewritten text
            with open(path, encoding="utf-8") as handle:
                model, collision, continuous = cls._build_from_text(handle.read(), package_dirs)
            return cls._finish(model, collision, name, locked_joints, {"urdf_path": path}, srdf_path=srdf_path,
                               continuous=continuous)
        try:
            collision = pin.buildGeomFromUrdf(model, path, pin.GeometryType.COLLISION, package_dirs=list(package_dirs))
        except Exception as exc:
            raise InvalidRequestError(
                f"cannot load the collision geometry of {path}: {exc} (searched {list(package_dirs)})"
            ) from exc
        return cls._finish(model, collision, name, locked_joints, {"urdf_path": path}, srdf_path=srdf_path)

    @classmethod
    def from_example_robot_data(cls, name: str, locked_joints=()):
        """From example-robot-data (``example_robot_data.robots_loader.load_full(name)``), with its
        SRDF for the self-collision check when it ships one (ur5, panda); ``locked_joints`` are held
        at the robot's reference configuration ``q0`` (for the Panda arm alone: its two finger joints)."""
        from example_robot_data.robots_loader import load_full

        try:
            wrapper, _, _, srdf_path = load_full(name)
        except Exception as exc:
            raise InvalidRequestError(f"unknown example-robot-data robot {name!r}: {exc}") from exc
        q_ref = np.array(getattr(wrapper, "q0", pin.neutral(wrapper.model)), dtype=float)
        srdf_path = srdf_path if srdf_path and os.path.isfile(srdf_path) else None
        model, collision, continuous = wrapper.model, wrapper.collision_model, []
        if model.nq != model.nv:  # continuous joints: plan them in angles, from the rewritten URDF text
            with open(cls._example_robot_urdf_path(name), encoding="utf-8") as handle:
                model, collision, continuous = cls._build_from_text(handle.read())
            q_ref = angle_configuration(wrapper.model, q_ref, model)
        return cls._finish(model, collision, name, locked_joints, {"name": name}, q_ref,
                           srdf_path=srdf_path, continuous=continuous)

    @staticmethod
    def _example_robot_urdf_path(name: str):
        """The URDF file of example-robot-data's robot ``name``, found without building it (that takes a
        second), or None."""
        from example_robot_data.robots_loader import ROBOTS, getModelPath

        loader = ROBOTS.get(name)
        if loader is None or not loader.urdf_filename:
            return None
        relative = os.path.join(loader.path, loader.urdf_subpath, loader.urdf_filename)
        folder = loader.model_path if loader.model_path is not None else getModelPath(relative)
        return os.path.join(folder, relative)

    @classmethod
    def paper_two_link(cls):
        """The paper's planar two-link arm (``config/urdf/two_link.urdf``, found by :func:`data_file`)."""
        return cls.from_urdf_file(data_file("config", "urdf", "two_link.urdf"), name="two_link")

    @classmethod
    def _finish(cls, model, collision, name, locked_joints, source, q_ref=None, srdf_path=None, continuous=()):
        locked_joints = list(locked_joints or ())
        if locked_joints:
            ids = []
            for joint in locked_joints:
                if not model.existJointName(joint):
                    raise InvalidRequestError(f"cannot lock joint {joint!r}: the robot has no such joint")
                ids.append(model.getJointId(joint))
            if q_ref is None:
                q_ref = pin.neutral(model)
            limited = np.array(model.upperPositionLimit) > np.array(model.lowerPositionLimit)  # 0..0: unlimited
            q_ref = np.where(limited, np.clip(q_ref, model.lowerPositionLimit, model.upperPositionLimit), q_ref)
            source = dict(source, locked_positions={
                joint: float(q_ref[model.joints[model.getJointId(joint)].idx_q]) for joint in locked_joints})
            model, collision = pin.buildReducedModel(model, collision, ids, q_ref)
        return cls(model, collision, name=name or model.name, locked_joint_names=locked_joints, source=source,
                   srdf_path=srdf_path, continuous_joints=continuous)

    def urdf_text(self) -> str:
        """The URDF document that built this model (from ``source``, as written: continuous joints are
        still continuous); InvalidRequestError if unknown."""
        source = self.source
        if isinstance(source.get("urdf_string"), str):
            return source["urdf_string"]
        if source.get("urdf_path"):
            with open(source["urdf_path"], encoding="utf-8") as handle:
                return handle.read()
        if source.get("name"):
            path = self._example_robot_urdf_path(source["name"])
            if path is not None:
                with open(path, encoding="utf-8") as handle:
                    return handle.read()
        raise InvalidRequestError(f"robot '{self.name}': its URDF is unknown (source {source})")

    # ----------------------------------------------------------------- fixed frames
    @property
    def fixed_frames(self) -> list[str]:
        """Names of the frames fixed relative to the root: the URDF links attached to the root link
        through fixed joints only (a ``world`` link, ``base_link``, a fixed ``table`` link ...)."""
        return list(self._fixed_frames)

    def frame_placement(self, frame: str, error=InvalidRequestError) -> pin.SE3:
        """Placement of ``frame`` in the root frame (``base_frame``; m): the model's fixed frame
        placement, the fixed joints' origins composed up to the root. "" is the root frame itself.

        A frame that is not a link of the robot, or a link that moves with a joint, raises ``error``
        naming the frame and the known ones.
        """
        if frame == "":
            return pin.SE3.Identity()
        placement = self._fixed_frames.get(frame)
        if placement is None:
            reason = "a link that moves with the robot's joints" if self.model.existFrame(frame) else f"not a frame of robot '{self.name}'"
            raise error(f"unknown frame {frame!r} ({reason}); frames fixed to the root: {self.fixed_frames}")
        return pin.SE3(placement)

    def points_in_frame(self, points, frame: str) -> np.ndarray:
        """Root-frame points ((N, 3) or (3,), m) expressed in the fixed ``frame``."""
        placement = self.frame_placement(frame)
        return (np.asarray(points, dtype=float) - placement.translation) @ placement.rotation

    def points_from_frame(self, points, frame: str) -> np.ndarray:
        """Points ((N, 3) or (3,), m) given in the fixed ``frame``, expressed in the root frame."""
        placement = self.frame_placement(frame)
        return np.asarray(points, dtype=float) @ placement.rotation.T + placement.translation

    def vectors_in_frame(self, vectors, frame: str) -> np.ndarray:
        """Root-frame free vectors ((N, 3) or (3,): directions, accelerations) rotated into the fixed ``frame``."""
        return np.asarray(vectors, dtype=float) @ self.frame_placement(frame).rotation

    def vectors_from_frame(self, vectors, frame: str) -> np.ndarray:
        """Free vectors ((N, 3) or (3,): directions, gravity) given in the fixed ``frame``, rotated into the root frame."""
        return np.asarray(vectors, dtype=float) @ self.frame_placement(frame).rotation.T

    # ----------------------------------------------------------------- scratch space
    @property
    def data(self) -> pin.Data:
        """This thread's ``pin.Data`` for ``model``."""
        data = getattr(self._local, "data", None)
        if data is None:
            data = self.model.createData()
            self._local.data = data
        return data

    @property
    def nq(self) -> int:
        return self.model.nq

    # ----------------------------------------------------------------- planar detection
    def _planar_axis(self):
        model = self.model
        data = model.createData()
        pin.forwardKinematics(model, data, pin.neutral(model))
        axis0 = None
        for j in range(1, model.njoints):
            local = _revolute_axis_local(model.joints[j])
            if local is None:
                return None
            axis = data.oMi[j].rotation @ local
            axis /= np.linalg.norm(axis)
            if axis0 is None:
                axis0 = axis
            elif abs(abs(float(axis @ axis0)) - 1.0) > 1e-9:
                return None
        dominant = int(np.argmax(np.abs(axis0)))
        return axis0 if axis0[dominant] > 0 else -axis0

    @staticmethod
    def _plane_basis(normal):
        candidates = np.eye(3)
        for e in candidates:
            e1 = e - (e @ normal) * normal
            if np.linalg.norm(e1) > 1e-6:
                e1 /= np.linalg.norm(e1)
                break
        e2 = np.cross(normal, e1)
        return np.column_stack([e1, e2])

    # ----------------------------------------------------------------- joint vectors
    def joint_vector(self, names, positions, velocities=(), role="start", velocity_tolerance=REST_VELOCITY_TOLERANCE,
                     limit_tolerance=LIMIT_TOLERANCE) -> np.ndarray:
        """Positions as a vector in ``joint_names`` order, validated (rad or m).

        ``names`` and ``positions`` are parallel sequences (as in ``sensor_msgs/JointState``);
        names of locked joints are accepted and ignored. ``velocities`` (empty or parallel) must
        be zero within ``velocity_tolerance`` (rad/s or m/s; such a state counts as rest). A position
        up to ``limit_tolerance`` (rad or m) outside its limit counts as on the limit and is clipped to it. Raises InvalidStartError (role "start") or InvalidGoalError (role
        "goal") for unknown, missing or duplicated names, a length mismatch, non-finite values,
        a position outside the joint limits, or a nonzero velocity.
        """
        if role not in ("start", "goal"):
            raise InvalidRequestError(f"role must be 'start' or 'goal', got {role!r}")
        error = InvalidStartError if role == "start" else InvalidGoalError
        names = list(names)
        try:
            positions = np.array(positions, dtype=float).reshape(-1)
            velocities = np.array(velocities, dtype=float).reshape(-1)
        except (TypeError, ValueError) as exc:
            raise error(f"{role} joint positions/velocities must be numbers: {exc}") from exc
        if len(positions) != len(names):
            raise error(f"{role} has {len(names)} joint names but {len(positions)} positions")
        if len(velocities) not in (0, len(names)):
            raise error(f"{role} has {len(names)} joint names but {len(velocities)} velocities")
        seen = set()
        for name in names:
            if name in seen:
                raise error(f"{role} joint {name!r} is given more than once")
            seen.add(name)
            if name not in self.joint_names and name not in self.locked_joint_names:
                raise error(f"{role} joint {name!r} is not a joint of robot '{self.name}' (joints: {self.joint_names})")
        missing = [n for n in self.joint_names if n not in seen]
        if missing:
            raise error(f"{role} is missing joints {missing} of robot '{self.name}' (joints the maneuver must not "
                        f"move, e.g. a gripper's, can be held fixed with locked_joints)")
        index = {name: i for i, name in enumerate(names)}
        q = np.empty(len(self.joint_names))
        for k, name in enumerate(self.joint_names):
            value = positions[index[name]]
            if not math.isfinite(value):
                raise error(f"{role} joint {name!r} position is not finite: {value}")
            lo, hi = self.lower_limits[k], self.upper_limits[k]
            if value < lo - limit_tolerance or value > hi + limit_tolerance:
                raise error(f"{role} joint {name!r} is outside its limit [{lo:.6g}, {hi:.6g}]: {value:.6g}")
            q[k] = min(max(value, lo), hi)
            if len(velocities):
                speed = velocities[index[name]]
                if not math.isfinite(speed) or abs(speed) > velocity_tolerance:
                    raise error(
                        f"{role} joint {name!r} velocity must be zero within {velocity_tolerance:g} "
                        f"(rest-to-rest maneuvers), got {speed:.6g}"
                    )
        return q

    def within_limits(self, q) -> bool:
        return bool(((q >= self.lower_limits - LIMIT_TOLERANCE) & (q <= self.upper_limits + LIMIT_TOLERANCE)).all())

    # ----------------------------------------------------------------- CM functions
    def cm_position_3d(self, q) -> np.ndarray:
        """CM of the moving links (m, base frame, 3-D)."""
        return np.array(pin.centerOfMass(self.model, self.data, np.asarray(q, dtype=float), False))

    def cm_position(self, q) -> np.ndarray:
        """CM in CM coordinates (``cm_dim``; m)."""
        return self.cm_basis.T @ self.cm_position_3d(q)

    def cm_jacobian(self, q) -> tuple[np.ndarray, np.ndarray]:
        """(CM in CM coordinates, its Jacobian ``cm_dim x nq``)."""
        jac = pin.jacobianCenterOfMass(self.model, self.data, np.asarray(q, dtype=float), False)
        if self.cm_dim == 3:  # the basis is the identity
            return np.array(self.data.com[0]), jac
        return self.cm_basis.T @ np.array(self.data.com[0]), self.cm_basis.T @ jac

    def cm_jacobians(self, qs) -> tuple[np.ndarray, np.ndarray]:
        """(CMs (n, cm_dim), their Jacobians (n, cm_dim, nq)) at the rows of ``qs`` (n, nq), in CM
        coordinates: :meth:`cm_jacobian` for many configurations, one Pinocchio call per row."""
        model, data, jacobian = self.model, self.data, pin.jacobianCenterOfMass
        qs = np.asarray(qs, dtype=float)
        n = len(qs)
        com, jac = np.empty((n, 3)), np.empty((n, 3, self.nq))
        # a view of the whole arm's CM, which each call updates in place (taking the view costs about a
        # microsecond, as much as the Jacobian call: once, not per row)
        center = data.com[0]
        for k, q in enumerate(qs):
            jac[k] = jacobian(model, data, q, False)
            com[k] = center
        if self.cm_dim == 3:  # the basis is the identity
            return com, jac
        basis_t = self.cm_basis.T
        return com @ basis_t.T, np.einsum("ij,njk->nik", basis_t, jac)

    def cm_drifts(self, qs, qds) -> np.ndarray:
        """:meth:`cm_drift` at the rows of ``qs`` and ``qds`` (n, nq): (n, cm_dim), m/s^2."""
        model, data, center_of_mass = self.model, self.data, pin.centerOfMass
        qs, qds = np.asarray(qs, dtype=float), np.asarray(qds, dtype=float)
        zero = np.zeros(self.model.nv)
        drift = np.empty((len(qs), 3))
        acceleration = data.acom[0]  # a view of the arm's CM acceleration, updated in place by each call
        for k, (q, qd) in enumerate(zip(qs, qds)):
            center_of_mass(model, data, q, qd, zero, False)
            drift[k] = acceleration
        return drift if self.cm_dim == 3 else drift @ self.cm_basis

    def cm_drift(self, q, qd) -> np.ndarray:
        """``Jdot(q, qd) qd`` in CM coordinates (m/s^2): the CM acceleration at zero joint acceleration."""
        zero = np.zeros(self.model.nv)
        pin.centerOfMass(self.model, self.data, np.asarray(q, dtype=float), np.asarray(qd, dtype=float), zero, False)
        return self.cm_basis.T @ np.array(self.data.acom[0])

    def to_base_frame(self, cm, q_reference=None) -> np.ndarray:
        """CM coordinates back to a 3-D point in the root frame (``base_frame``; m; planar: plus the
        constant out-of-plane part). :meth:`points_in_frame` takes it on to another fixed frame."""
        cm = np.asarray(cm, dtype=float)
        if self.cm_dim == 3:
            return cm.copy()
        q0 = pin.neutral(self.model) if q_reference is None else q_reference
        offset = float(self.plane_normal @ self.cm_position_3d(q0))
        return self.cm_basis @ cm + offset * self.plane_normal

    def cm_from_base_frame(self, point) -> np.ndarray:
        """A root-frame point (3,; ``base_frame``, m) or CM coordinates (cm_dim,) as CM coordinates (planar:
        projected onto the CM plane). :meth:`points_from_frame` brings a point from another fixed frame first."""
        point = np.asarray(point, dtype=float).reshape(-1)
        if point.size == self.cm_dim:
            return point.copy()
        if point.size == 3:
            return self.cm_basis.T @ point
        raise InvalidRequestError(f"a CM point needs {self.cm_dim} or 3 components, got {point.size}")

    def __repr__(self):
        return f"RobotModel({self.name!r}, joints={self.joint_names}, cm_dim={self.cm_dim}, mass={self.total_mass:.4g} kg)"
