"""The comparison in physics: every method's motion tracked by the MuJoCo arm on three base mounts.

For each method's joint samples (the same the yardstick measures), :func:`measure_physics` runs
:func:`peakforce_ros.sim.track_trajectory` (computed torque at 1 kHz) three times:

- ``fixed`` mount: the peak |F| that the base F/T sensor reads during the motion (N);
- ``compliant`` mount (:data:`COMPLIANT_MOUNT`): the peak deflection of the base origin (m) and the
  residual vibration amplitude, the largest distance from its rest position over the
  :data:`~peakforce_ros.sim.tracking.RESIDUAL_WINDOW` (2 s) after the motion (m);
- ``floating`` mount (:data:`FLOATING_MOUNT`): the peak linear acceleration of the platform's
  origin (m/s^2).

Ratios are ours over the peer's, as in the kinematic table (< 1: ours lower).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field

import numpy as np

from peakforce_ros.compare.harness import TIE_TOLERANCE
from peakforce_ros.robot.interpolation import JointTrajectorySamples
from peakforce_ros.sim import BaseMount, SimulatedArm, track_trajectory
from peakforce_ros.sim.tracking import RESIDUAL_WINDOW

#: A light stand: 10 kg platform on springs of 2e4 N/m and 2e4 N m/rad, lightly damped (the
#: translational mode of 10 kg + arm rings at about 6-7 Hz with a damping ratio of about 0.02).
COMPLIANT_MOUNT = BaseMount("compliant", stiffness=(2.0e4,) * 6, damping=(20.0,) * 6, mass=10.0, inertia=(1.0, 1.0, 1.0))
#: A small free-floating platform: 10 kg, 1 kg m^2 about each axis.
FLOATING_MOUNT = BaseMount("floating", mass=10.0, inertia=(1.0, 1.0, 1.0))


@dataclass(frozen=True)
class PhysicsMeasurement:
    """What the base felt when the MuJoCo arm tracked one method's motion (see the module docstring)."""

    sensor_peak_force: float
    peak_deflection: float
    residual_vibration: float
    peak_platform_acceleration: float
    records: dict = field(default_factory=dict, compare=False, repr=False)


def measure_physics(maneuver, trajectory, compliant: BaseMount = COMPLIANT_MOUNT,
                    floating: BaseMount = FLOATING_MOUNT, keep_records: bool = False) -> PhysicsMeasurement:
    """Track ``trajectory`` (a PeerTrajectory or JointTrajectorySamples of ``maneuver``) on the three
    mounts; ``keep_records``: keep the three SimulationRecords (``records`` by mount kind)."""
    samples = JointTrajectorySamples(np.asarray(trajectory.t, dtype=float), np.asarray(trajectory.positions, dtype=float),
                                     np.asarray(trajectory.velocities, dtype=float),
                                     np.asarray(trajectory.accelerations, dtype=float))
    robot, gravity = maneuver.robot, maneuver.gravity
    arms = _arms(robot, tuple(float(g) for g in gravity), compliant, floating)
    fixed = track_trajectory(robot, samples, arm=arms[0])
    springy = track_trajectory(robot, samples, settle_time=RESIDUAL_WINDOW, arm=arms[1])
    free = track_trajectory(robot, samples, arm=arms[2])
    return PhysicsMeasurement(
        sensor_peak_force=fixed.peak_force,
        peak_deflection=springy.peak_base_deflection,
        residual_vibration=springy.residual_vibration(),
        peak_platform_acceleration=free.peak_base_acceleration,
        records={"fixed": fixed, "compliant": springy, "floating": free} if keep_records else {},
    )


def mount_figure_series(physics: dict, maneuver: str, methods) -> dict:
    """Per mount kind, ``{method: (t, value)}`` for the figures: |F| from the sensor (fixed, N),
    |deflection| of the base origin (compliant, mm), |acceleration| of the platform (floating, m/s^2)."""
    series = {"fixed": {}, "compliant": {}, "floating": {}}
    for method in methods:
        measured = physics.get((maneuver, method))
        if measured is None or not measured.records:
            continue
        fixed, springy, free = (measured.records[k] for k in ("fixed", "compliant", "floating"))
        series["fixed"][method] = (fixed.t, np.linalg.norm(fixed.force, axis=1))
        series["compliant"][method] = (springy.t, 1e3 * np.linalg.norm(springy.base_position, axis=1))
        series["floating"][method] = (free.t, np.linalg.norm(free.base_linear_acceleration, axis=1))
    return series


@functools.lru_cache(maxsize=8)
def _arms(robot, gravity, compliant, floating) -> tuple:
    """The robot's three simulated arms (fixed, compliant, floating), built once per robot and
    reused by every method's run (each run resets its arm)."""
    return (SimulatedArm(robot, gravity=gravity), SimulatedArm(robot, mount=compliant, gravity=gravity),
            SimulatedArm(robot, mount=floating, gravity=gravity))


FIELDS = (
    ("sensor_peak_force", "sensor peak |F| fixed (N)", 1.0, "{:.4g}"),
    ("peak_deflection", "peak deflection compliant (um)", 1e6, "{:.4g}"),
    ("residual_vibration", "residual vibration compliant (um)", 1e6, "{:.3g}"),
    ("peak_platform_acceleration", "peak platform accel. floating (m/s^2)", 1.0, "{:.4g}"),
)


def physics_rows(results, physics: dict, ours: str) -> tuple[list, list]:
    """(header, rows) of the physics table: per result with a physics measurement, each figure and
    the ratio ours/peer. ``physics``: ``{(maneuver, method): PhysicsMeasurement}``."""
    header = ["maneuver", "method"]
    for _, title, _, _ in FIELDS:
        header += [title, "ours/peer"]
    header.append("collision-free")
    rows = []
    for r in results:
        measured = physics.get((r.maneuver, r.method))
        if measured is None:
            continue
        mine = physics.get((r.maneuver, ours))
        row = [r.maneuver, r.method]
        for name, _, scale, fmt in FIELDS:
            value = getattr(measured, name)
            row.append(fmt.format(scale * value))
            row.append("" if r.method == ours or mine is None or value <= 0.0 else f"{getattr(mine, name) / value:.3f}")
        row.append("yes" if r.measurement is not None and r.measurement.collision_free else "no")
        rows.append(row)
    return header, rows


def physics_verdicts(results, physics: dict, ours: str) -> list[str]:
    """Per maneuver: is ours the lowest sensor peak on the fixed mount among collision-free methods
    (a peer within the kinematic table's tie tolerance counts as tied, named), and (maneuvers
    without boxes) the smallest peak deflection on the compliant mount? Each line names the
    methods below ours, and the peers without a physics run (they failed to give a motion)."""
    lines = []
    for maneuver in dict.fromkeys(r.maneuver for r in results):
        rows = [r for r in results if r.maneuver == maneuver and (maneuver, r.method) in physics]
        mine = physics.get((maneuver, ours))
        if mine is None:
            lines.append(f"{maneuver}: no physics run of {ours}")
            continue
        free = [r for r in rows if r.method != ours and r.measurement is not None and r.measurement.collision_free]
        lower = [r for r in free
                 if physics[(maneuver, r.method)].sensor_peak_force < mine.sensor_peak_force * (1.0 - TIE_TOLERANCE)]
        tied = [r.method for r in free if r not in lower
                and physics[(maneuver, r.method)].sensor_peak_force < mine.sensor_peak_force]
        verdict = "lowest" if not tied else f"lowest (tied within {100 * TIE_TOLERANCE:g} %: {', '.join(tied)})"
        text = f"{maneuver}: fixed mount, sensor peak " + (
            verdict if not lower else "NOT lowest, below ours ({:.4g} N): ".format(mine.sensor_peak_force) + ", ".join(
                f"{r.method} {physics[(maneuver, r.method)].sensor_peak_force:.4g} N" for r in lower))
        boxes = next((r.boxes for r in rows if r.method == ours), 0)
        if boxes == 0:
            smaller = [r for r in rows if r.method != ours and physics[(maneuver, r.method)].peak_deflection < mine.peak_deflection]
            text += "; compliant mount, peak deflection " + (
                "smallest" if not smaller else "NOT smallest, below ours ({:.4g} um): ".format(1e6 * mine.peak_deflection)
                + ", ".join(f"{r.method} {1e6 * physics[(maneuver, r.method)].peak_deflection:.4g} um" for r in smaller))
        failed = [r.method for r in results if r.maneuver == maneuver and r.method != ours
                  and (maneuver, r.method) not in physics]
        if failed:
            text += f"; no motion to track, not compared: {', '.join(failed)}"
        lines.append(text)
    return lines
