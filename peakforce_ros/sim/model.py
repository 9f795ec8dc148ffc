"""MuJoCo model of a :class:`~peakforce_ros.robot.model.RobotModel`, from the same URDF, on a base mount.

The URDF that built the Pinocchio model (``RobotModel.source``: a file, the ``robot_description``
text, or an example-robot-data robot) is read again by MuJoCo's own parser, so the physics is an
independent reading of the description. Before MuJoCo reads it, :func:`mujoco_urdf` strips every
``<visual>`` and ``<collision>`` (only the inertias matter for the base force), turns the
joints that Pinocchio locks (e.g. the Panda fingers) into fixed joints at their locked values, and
drops the joints' position ranges (no limits are simulated), and adds a
``<mujoco><compiler .../></mujoco>`` element (``discardvisual``, ``fusestatic``,
``balanceinertia="false"``, ``angle="radian"``, ``boundinertia`` so that point masses load).

Base mounts (:class:`BaseMount`):

- ``fixed``: the URDF root link welded to the world (the world frame is the base frame);
- ``compliant``: the root link on a 6-DoF spring-damper (three slides along the world axes, then
  three hinges about them, at the root link's origin), with a platform mass and inertia; the
  springs' rest positions are set so that the start configuration under gravity is at rest;
- ``floating``: the root link is a free body with the platform mass and inertia.

A force and a torque sensor sit on a site at the origin of every body with a joint whose parent
is the root link (the arm's side of the base flange); :class:`SimulatedArm` turns their readings
into the wrench the arm exerts on the base, in the base frame, moment about the base origin.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ElementTree
from dataclasses import dataclass

import mujoco
import numpy as np
from scipy.spatial.transform import Rotation

from peakforce_ros.errors import InvalidRequestError

#: Compiler bound on the inertia of a moving body (kg m^2): point masses (the paper's arm) load,
#: at a relative cost of about 5e-10 in the mass matrix.
BOUND_INERTIA = 1e-9
#: Simulation step (s): 1 kHz, the rate of a joint trajectory controller.
DEFAULT_TIMESTEP = 1e-3
MOUNT_KINDS = ("fixed", "compliant", "floating")
#: Names of the elements added to the model.
BASE_SITE = "peakforce_base"
PLATFORM_BODY = "peakforce_platform"
BASE_JOINT_PREFIX = "peakforce_base_"


@dataclass(frozen=True)
class BaseMount:
    """How the URDF root link is held.

    ``kind``: ``fixed``, ``compliant`` or ``floating``. ``stiffness`` (6,): translational (N/m,
    along world x, y, z) then rotational (N m/rad, about x, y, z) spring constants, ``damping``
    (6,): N s/m then N m s/rad (``compliant`` only). ``mass`` (kg) and ``inertia`` (3,) kg m^2
    (principal, about the base origin, base axes): the platform carried with the root link
    (``compliant`` and ``floating``), added to the root link's own URDF inertia.
    """

    kind: str = "fixed"
    stiffness: tuple = (2.0e4, 2.0e4, 2.0e4, 2.0e4, 2.0e4, 2.0e4)
    damping: tuple = (20.0, 20.0, 20.0, 20.0, 20.0, 20.0)
    mass: float = 10.0
    inertia: tuple = (1.0, 1.0, 1.0)

    def validated(self) -> "BaseMount":
        if self.kind not in MOUNT_KINDS:
            raise InvalidRequestError(f"base mount must be one of {MOUNT_KINDS}, got {self.kind!r}")
        for name, values, size, strict in (("stiffness", self.stiffness, 6, True), ("damping", self.damping, 6, False),
                                           ("inertia", self.inertia, 3, True)):
            array = np.asarray(values, dtype=float).reshape(-1)
            if array.size != size or not np.all(np.isfinite(array)):
                raise InvalidRequestError(f"base mount {name} needs {size} finite values, got {list(values)}")
            if np.any(array <= 0.0) if strict else np.any(array < 0.0):
                raise InvalidRequestError(f"base mount {name} must be {'> 0' if strict else '>= 0'}, got {list(values)}")
        if not (math.isfinite(float(self.mass)) and float(self.mass) > 0.0):
            raise InvalidRequestError(f"base mount mass must be > 0 kg, got {self.mass!r}")
        return self


def _origin(joint) -> tuple[np.ndarray, Rotation]:
    origin = joint.find("origin")
    xyz = np.zeros(3)
    rpy = np.zeros(3)
    if origin is not None:
        xyz = np.array([float(v) for v in origin.get("xyz", "0 0 0").split()])
        rpy = np.array([float(v) for v in origin.get("rpy", "0 0 0").split()])
    return xyz, Rotation.from_euler("xyz", rpy)  # URDF rpy: fixed axes x, y, z


def _lock(joint, value: float) -> None:
    """Turn a revolute or prismatic URDF joint into a fixed one at ``value`` (rad or m)."""
    kind = joint.get("type")
    axis_element = joint.find("axis")
    axis = np.array([float(v) for v in (axis_element.get("xyz", "1 0 0") if axis_element is not None else "1 0 0").split()])
    axis /= np.linalg.norm(axis)
    xyz, rotation = _origin(joint)
    if kind == "prismatic":
        xyz = xyz + rotation.apply(axis * value)
    elif kind in ("revolute", "continuous"):
        rotation = rotation * Rotation.from_rotvec(axis * value)
    else:
        raise InvalidRequestError(f"cannot lock URDF joint {joint.get('name')!r} of type {kind!r}")
    for child in list(joint):
        if child.tag in ("origin", "axis", "limit", "mimic", "dynamics", "calibration", "safety_controller"):
            joint.remove(child)
    joint.set("type", "fixed")
    origin = ElementTree.SubElement(joint, "origin")
    origin.set("xyz", " ".join(repr(float(v)) for v in xyz))
    origin.set("rpy", " ".join(repr(float(v)) for v in rotation.as_euler("xyz")))


def mujoco_urdf(urdf: str, locked_positions=None) -> str:
    """The URDF as MuJoCo should read it: links' inertias and joints only, locked joints fixed.

    ``locked_positions``: joint name -> value (rad or m) for joints to weld at that value.
    """
    try:
        root = ElementTree.fromstring(urdf)
    except ElementTree.ParseError as exc:
        raise InvalidRequestError(f"cannot parse the robot URDF: {exc}") from exc
    locked = dict(locked_positions or {})
    for element in list(root):
        if element.tag not in ("link", "joint"):
            root.remove(element)
    for link in root.findall("link"):
        for child in list(link):
            if child.tag in ("visual", "collision"):
                link.remove(child)
    for joint in root.findall("joint"):
        name = joint.get("name")
        if name in locked:
            _lock(joint, locked.pop(name))
        # The simulator enforces no joint limits (see build_mujoco_arm): drop the position range,
        # which also keeps MuJoCo from warning (into MUJOCO_LOG.TXT) about equal limits.
        for limit in joint.findall("limit"):
            limit.attrib.pop("lower", None)
            limit.attrib.pop("upper", None)
    if locked:
        raise InvalidRequestError(f"locked joints {sorted(locked)} are not joints of the URDF")
    extension = ElementTree.Element("mujoco")
    compiler = ElementTree.SubElement(extension, "compiler")
    compiler.attrib.update({"discardvisual": "true", "fusestatic": "true", "balanceinertia": "false",
                            "angle": "radian", "boundinertia": repr(BOUND_INERTIA), "inertiafromgeom": "false"})
    root.insert(0, extension)
    return ElementTree.tostring(root, encoding="unicode")


def _first_moving_bodies(body) -> list:
    """Bodies with a joint reached from ``body`` through bodies without one (depth first)."""
    found = []
    for child in body.bodies:
        if len(child.joints):
            found.append(child)
        else:
            found.extend(_first_moving_bodies(child))
    return found


@dataclass
class MujocoArm:
    """A compiled MuJoCo model of an arm on its mount, with the indices the simulator needs.

    ``qpos_index`` / ``dof_index`` (nq,): the MuJoCo addresses of ``robot.joint_names`` in order.
    ``base_dofs``: the mount's degrees of freedom (0 fixed, 6 otherwise) at the start of qvel.
    ``base_body``: id of the root link's body (0, the world, when fixed). ``sensor_sites``:
    site ids of the force/torque sensors; ``force_addresses`` / ``torque_addresses``: their
    ``sensordata`` addresses. ``base_site``: the site at the base origin;
    ``base_acceleration_address``: ``sensordata`` address of its linear acceleration (world).
    """

    model: mujoco.MjModel
    mount: BaseMount
    joint_names: list
    qpos_index: np.ndarray
    dof_index: np.ndarray
    base_dofs: int
    base_body: int
    base_site: int
    sensor_sites: list
    force_addresses: list
    torque_addresses: list
    base_acceleration_address: int


def build_mujoco_arm(robot, mount: BaseMount = BaseMount(), gravity=(0.0, 0.0, 0.0), joint_damping=0.0,
                     joint_friction=0.0, timestep: float = DEFAULT_TIMESTEP) -> MujocoArm:
    """Compile the MuJoCo model of ``robot`` on ``mount``.

    ``gravity`` (3,) m/s^2 in the base frame (the world frame at the start). ``joint_damping``
    (N m s/rad) and ``joint_friction`` (N m, dry friction) apply to every arm joint, a number or
    one value per joint in ``robot.joint_names`` order; they replace the URDF's ``<dynamics>``.
    Joint limits are not enforced (the planner keeps its plans inside them) and there are no contacts.
    """
    mount = mount.validated()
    gravity = np.asarray(gravity, dtype=float).reshape(3)
    nq = len(robot.joint_names)
    damping = np.broadcast_to(np.asarray(joint_damping, dtype=float), (nq,))
    friction = np.broadcast_to(np.asarray(joint_friction, dtype=float), (nq,))
    if np.any(~np.isfinite(damping)) or np.any(damping < 0) or np.any(~np.isfinite(friction)) or np.any(friction < 0):
        raise InvalidRequestError(f"joint damping and friction must be finite and >= 0, got {joint_damping!r}, {joint_friction!r}")
    if not (math.isfinite(timestep) and 0.0 < timestep <= 0.01):
        raise InvalidRequestError(f"simulation timestep must be in (0, 0.01] s, got {timestep!r}")
    xml = mujoco_urdf(robot.urdf_text(), robot.source.get("locked_positions"))
    try:
        spec = mujoco.MjSpec.from_string(xml)
    except Exception as exc:  # mujoco raises ValueError with the parser's message
        raise InvalidRequestError(f"MuJoCo cannot read the URDF of robot '{robot.name}': {exc}") from exc
    spec.option.timestep = timestep
    spec.option.gravity = gravity
    spec.option.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
    roots = list(spec.worldbody.bodies)
    if len(roots) != 1:
        raise InvalidRequestError(f"robot '{robot.name}': the URDF needs one root link, MuJoCo found {len(roots)}")
    root = roots[0]
    flange = _first_moving_bodies(root)
    if not flange:
        raise InvalidRequestError(f"robot '{robot.name}': no moving body below the root link")
    for joint in spec.joints:
        joint.limited = mujoco.mjtLimited.mjLIMITED_FALSE
        if joint.name in robot.joint_names:
            k = robot.joint_names.index(joint.name)
            joint.damping = [float(damping[k]), 0.0, 0.0]  # linear coefficient, no polynomial terms
            joint.frictionloss = float(friction[k])
            joint.stiffness = [0.0, 0.0, 0.0]
            joint.armature = 0.0
    if mount.kind != "fixed":
        platform = root.add_body(name=PLATFORM_BODY, mass=float(mount.mass),
                                 inertia=[float(v) for v in mount.inertia], explicitinertial=True)
        platform.pos = [0.0, 0.0, 0.0]
        if mount.kind == "floating":
            root.add_freejoint(name=BASE_JOINT_PREFIX + "free")
        else:
            axes = np.eye(3)
            for k, (kind, label) in enumerate([(mujoco.mjtJoint.mjJNT_SLIDE, "x"), (mujoco.mjtJoint.mjJNT_SLIDE, "y"),
                                               (mujoco.mjtJoint.mjJNT_SLIDE, "z"), (mujoco.mjtJoint.mjJNT_HINGE, "rx"),
                                               (mujoco.mjtJoint.mjJNT_HINGE, "ry"), (mujoco.mjtJoint.mjJNT_HINGE, "rz")]):
                joint = root.add_joint(name=BASE_JOINT_PREFIX + label, type=kind, axis=axes[k % 3])
                joint.stiffness = [float(mount.stiffness[k]), 0.0, 0.0]
                joint.damping = [float(mount.damping[k]), 0.0, 0.0]
                joint.limited = mujoco.mjtLimited.mjLIMITED_FALSE
    # The base frame: the world when fixed, else the root link's body (it moves with the mount).
    (spec.worldbody if mount.kind == "fixed" else root).add_site(name=BASE_SITE, pos=[0.0, 0.0, 0.0])
    spec.add_sensor(name=BASE_SITE + "_acc", type=mujoco.mjtSensor.mjSENS_FRAMELINACC,
                    objtype=mujoco.mjtObj.mjOBJ_SITE, objname=BASE_SITE)
    site_names = []
    for index, body in enumerate(flange):
        name = f"peakforce_flange_{index}"
        body.add_site(name=name, pos=[0.0, 0.0, 0.0])
        site_names.append(name)
        spec.add_sensor(name=name + "_force", type=mujoco.mjtSensor.mjSENS_FORCE,
                        objtype=mujoco.mjtObj.mjOBJ_SITE, objname=name)
        spec.add_sensor(name=name + "_torque", type=mujoco.mjtSensor.mjSENS_TORQUE,
                        objtype=mujoco.mjtObj.mjOBJ_SITE, objname=name)
    try:
        model = spec.compile()
    except Exception as exc:
        raise InvalidRequestError(f"MuJoCo cannot compile robot '{robot.name}': {exc}") from exc
    missing = [n for n in robot.joint_names if mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, n) < 0]
    if missing:
        raise InvalidRequestError(f"robot '{robot.name}': joints {missing} are missing from the MuJoCo model")
    joint_ids = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, n) for n in robot.joint_names]
    base_dofs = 0 if mount.kind == "fixed" else 6
    base_body = 0 if mount.kind == "fixed" else mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, root.name)
    sensor_id = lambda name: mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SENSOR, name)  # noqa: E731
    return MujocoArm(
        model=model,
        mount=mount,
        joint_names=list(robot.joint_names),
        qpos_index=np.array([model.jnt_qposadr[j] for j in joint_ids]),
        dof_index=np.array([model.jnt_dofadr[j] for j in joint_ids]),
        base_dofs=base_dofs,
        base_body=base_body,
        base_site=mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, BASE_SITE),
        sensor_sites=[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, n) for n in site_names],
        force_addresses=[int(model.sensor_adr[sensor_id(n + "_force")]) for n in site_names],
        torque_addresses=[int(model.sensor_adr[sensor_id(n + "_torque")]) for n in site_names],
        base_acceleration_address=int(model.sensor_adr[sensor_id(BASE_SITE + "_acc")]),
    )


def moving_mass(arm: MujocoArm) -> float:
    """Mass (kg) of the arm's moving bodies in the MuJoCo model (the platform excluded)."""
    model = arm.model
    bodies = [b for b in range(1, model.nbody) if b != arm.base_body]
    return float(sum(model.body_mass[b] for b in bodies))


__all__ = ["BaseMount", "MujocoArm", "build_mujoco_arm", "moving_mass", "mujoco_urdf", "MOUNT_KINDS", "DEFAULT_TIMESTEP"]
