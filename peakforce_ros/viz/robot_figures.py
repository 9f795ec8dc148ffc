"""Robot figures of a maneuver (matplotlib PNG files), from a :class:`ManeuverFigureData`: the
joint trajectory, the planned and the checked base wrench, vias, boxes, and the CM plan when known.

- :func:`plot_arm_motion`: links drawn at several instants with the obstacle boxes (Fig 9), in
  the arm's plane for planar arms, else projected onto the two base axes of largest extent;
- :func:`plot_joint_angles`: joint positions over time (Fig 10);
- :func:`plot_base_wrench`: base force and moment over time, planned (RNEA at the output
  samples) against checked (RNEA on the 1 kHz quintic resampling of the samples, what a joint
  trajectory controller executes; ``robot.interpolated_base_wrench`` computes it).

:func:`write_maneuver_figures` writes these and the CM figures of the maneuver and returns the
paths written. The figures plan nothing and recompute no wrench: they draw what they are given
(from a planning result or a service response). Call them after planning, outside its timing.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from peakforce_ros.viz.canvas import AXIS_NAMES, figure, legend_outside, pyplot, save
from peakforce_ros.viz.cm_figures import cm_path_figure, control_input_figure, plot_control_input, via_curve_figure

#: Number of instants at which the arm is drawn in :func:`plot_arm_motion`.
ARM_INSTANTS = 8


def _chain_segments(robot, q, data=None):
    """(segments, joint origins) of the arm at ``q`` (m, base frame): segments (p0, p1) from each
    joint origin to its child joints' origins, and from each leaf joint to its farthest attached
    frame (the link's tip). ``data``: a ``pin.Data`` of ``robot.model`` to reuse."""
    import pinocchio as pin

    model = robot.model
    data = model.createData() if data is None else data
    pin.forwardKinematics(model, data, np.asarray(q, dtype=float))
    pin.updateFramePlacements(model, data)
    origins = [np.array(data.oMi[j].translation) for j in range(model.njoints)]
    segments = []
    children = {j: [] for j in range(model.njoints)}
    for j in range(1, model.njoints):
        children[model.parents[j]].append(j)
        segments.append((origins[model.parents[j]], origins[j]))
    for j in range(1, model.njoints):
        if children[j]:
            continue
        ends = [np.array(data.oMf[f].translation) for f, frame in enumerate(model.frames) if frame.parentJoint == j]
        if ends:
            far = max(ends, key=lambda p: float(np.linalg.norm(p - origins[j])))
            segments.append((origins[j], far))
    return [(a, b) for a, b in segments if np.linalg.norm(b - a) > 1e-9], origins[1:]


def _projection(robot, points):
    """(3 x 2 matrix P, axis labels, note): coordinates ``points @ P`` in the drawing plane.

    Planar arms: the arm's plane (``robot.cm_basis``). Spatial arms: the two base axes along which
    ``points`` (N, 3) spread the most.
    """
    if robot.cm_dim == 2:
        basis = np.asarray(robot.cm_basis, dtype=float)
        labels = []
        for k in range(2):
            axis = int(np.argmax(np.abs(basis[:, k])))
            unit = abs(abs(basis[axis, k]) - 1.0) < 1e-9
            sign = "-" if basis[axis, k] < 0 else ""
            labels.append(f"{sign}{AXIS_NAMES[axis]} (m)" if unit else f"plane axis e{k + 1} (m)")
        return basis, labels, "in the arm's plane"
    extent = np.ptp(np.asarray(points, dtype=float), axis=0)
    axes = sorted(np.argsort(extent)[-2:])
    projection = np.eye(3)[:, axes]
    return projection, [f"{AXIS_NAMES[a]} (m)" for a in axes], f"{AXIS_NAMES[axes[0]]}-{AXIS_NAMES[axes[1]]} projection"


def _box_outline(box, projection):
    """Projected outline (M, 2) of an ObstacleBox: the convex hull of its 8 corners."""
    from scipy.spatial import ConvexHull

    placement = box.placement()
    half = 0.5 * np.asarray(box.size, dtype=float)
    signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], dtype=float)
    corners = (np.array(placement.rotation) @ (signs * half).T).T + np.array(placement.translation)
    flat = corners @ projection
    try:
        hull = ConvexHull(flat)
        return flat[hull.vertices]
    except Exception:  # degenerate (seen edge-on): draw the corners' bounding segment
        order = np.argsort(flat[:, 0] + 1e-3 * flat[:, 1])
        return flat[order[[0, -1]]]


def plot_arm_motion(robot, trajectory, boxes, path, instants=ARM_INSTANTS, cm_vias=(), title=None) -> Path:
    """The arm's links (m, base frame) at ``instants`` evenly spaced times, coloured by time, with
    the obstacle boxes, the CM path and the tip path (Fig 9). Planar arms are drawn in their plane,
    spatial arms projected onto the two base axes of largest extent. ``boxes`` in the root frame (as
    ``validate_boxes`` gives them; a box's own ``frame`` is not applied here)."""
    plt = pyplot()
    from matplotlib.patches import Polygon

    positions = np.asarray(trajectory.positions, dtype=float)
    t = np.asarray(trajectory.t, dtype=float)
    rows = np.unique(np.linspace(0, len(t) - 1, max(2, int(instants))).round().astype(int))
    dense = np.unique(np.linspace(0, len(t) - 1, min(len(t), 200)).round().astype(int))
    data = robot.model.createData()
    drawn = {k: _chain_segments(robot, positions[k], data) for k in rows}
    tips = np.array([_chain_segments(robot, positions[k], data)[0][-1][1] for k in dense])
    cm_path = np.array([robot.cm_position_3d(positions[k]) for k in dense])
    everything = np.vstack([np.vstack([np.vstack(s) for s in segs]) for segs, _ in drawn.values()] + [tips])
    projection, labels, note = _projection(robot, everything)

    fig, ax = figure(6.5, 5.0)
    for index, box in enumerate(boxes):
        outline = _box_outline(box, projection)
        ax.add_patch(Polygon(outline, closed=True, facecolor="tab:red", edgecolor="darkred", alpha=0.35,
                             label="obstacle box" if index == 0 else None))
        centre = outline.mean(axis=0)
        ax.text(centre[0], centre[1], str(box.id), ha="center", va="center", fontsize=8, color="darkred")
    colours = plt.get_cmap("viridis")
    duration = float(t[-1] - t[0]) or 1.0
    for k, (segments, joints) in drawn.items():
        colour = colours((t[k] - t[0]) / duration)
        for a, b in segments:
            (xa, ya), (xb, yb) = a @ projection, b @ projection
            ax.plot([xa, xb], [ya, yb], "-", color=colour, lw=2.2, solid_capstyle="round")
        flat = np.array(joints) @ projection
        ax.plot(flat[:, 0], flat[:, 1], "o", color=colour, ms=3)
    tip_flat = tips @ projection
    ax.plot(tip_flat[:, 0], tip_flat[:, 1], ":", color="grey", lw=1.0, label="tip path")
    cm_flat = cm_path @ projection
    ax.plot(cm_flat[:, 0], cm_flat[:, 1], "-", color="tab:blue", lw=1.2, label="CM path")
    ax.plot(*cm_flat[0], "gs", ms=6, label="CM start")
    ax.plot(*cm_flat[-1], "bs", ms=6, label="CM goal")
    for index, via in enumerate(cm_vias or ()):
        point = robot.to_base_frame(via.position, positions[0]) @ projection
        ax.plot(*point, "rx", ms=9, mew=2, label="CM via" if index == 0 else None)
    ax.plot([0.0], [0.0], "k^", ms=8, label="base")
    mappable = plt.cm.ScalarMappable(cmap=colours, norm=plt.Normalize(t[0], t[-1]))
    fig.colorbar(mappable, ax=ax, label="time (s)")
    ax.set_xlabel(labels[0])
    ax.set_ylabel(labels[1])
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_title(title or f"Arm motion of '{robot.name}' ({note}), {len(rows)} instants")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7, loc="best")
    return save(fig, path)


def plot_joint_angles(trajectory, joint_names, path, via_times=(), title=None) -> Path:
    """Joint positions (rad) over time (s), via times marked (Fig 10)."""
    plt = pyplot()
    fig, ax = figure(7.5, 4.0, legend_width=1.9)
    positions = np.asarray(trajectory.positions, dtype=float)
    for j, name in enumerate(joint_names):
        ax.plot(trajectory.t, positions[:, j], label=name)
    for index, t in enumerate(via_times):
        ax.axvline(t, color="grey", ls=":", lw=1, label="via time" if index == 0 else None)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("joint position (rad)")
    ax.set_title(title or "Joint angles")
    ax.grid(True, alpha=0.3)
    legend_outside(ax, fontsize=8)
    return save(fig, path)


def plot_base_wrench(planned, checked, path, force_bound=None, title=None) -> Path:
    """Base force (N) and moment (N m) over time (s): planned (RNEA at the output samples) as
    solid lines, checked (RNEA at 1 kHz on the quintic resampling) dashed; ``force_bound`` (N,
    the CM plan's m M) as a red line. Components that stay zero are left out."""
    plt = pyplot()
    fig, (ax_f, ax_m) = figure(8.5, 6.0, rows=2, legend_width=2.5, sharex=True)
    colours = ("tab:blue", "tab:green", "tab:purple")
    for ax, planned_values, checked_values, name, unit in (
        (ax_f, planned.force, checked.force, "F", "N"),
        (ax_m, planned.torque, checked.torque, "M", "N m"),
    ):
        scale = max(float(np.abs(checked_values).max(initial=0.0)), 1e-12)
        for j in range(3):
            if np.abs(checked_values[:, j]).max(initial=0.0) <= 1e-9 * max(scale, 1.0):
                continue
            ax.plot(planned.t, planned_values[:, j], "-", color=colours[j], lw=1.2, label=f"{name}_{AXIS_NAMES[j]} planned")
            ax.plot(checked.t, checked_values[:, j], "--", color=colours[j], lw=0.9, alpha=0.8,
                    label=f"{name}_{AXIS_NAMES[j]} checked")
        planned_norm = np.linalg.norm(planned_values, axis=1)
        checked_norm = np.linalg.norm(checked_values, axis=1)
        ax.plot(planned.t, planned_norm, "-", color="k", lw=2.0,
                label=f"|{name}| planned (peak {planned_norm.max(initial=0.0):.4f} {unit})")
        ax.plot(checked.t, checked_norm, "--", color="tab:orange", lw=1.2,
                label=f"|{name}| checked, 1 kHz (peak {checked_norm.max(initial=0.0):.4f} {unit})")
        ax.set_ylabel(f"base {'force' if name == 'F' else 'moment'} ({unit})")
        ax.grid(True, alpha=0.3)
        if name == "F" and force_bound is not None:
            ax.axhline(force_bound, color="r", ls=":", lw=1.0, label=f"CM plan m M = {force_bound:.4f} N")
        legend_outside(ax)
    ax_m.set_xlabel("time (s)")
    ax_f.set_title(title or f"Wrench on the base (frame '{planned.frame}'), planned vs checked")
    return save(fig, path)


@dataclass(frozen=True)
class ManeuverFigureData:
    """What the robot figures of one maneuver draw; the figures compute none of it.

    ``robot`` (RobotModel); ``trajectory`` (``t`` s, ``positions``/``velocities``/``accelerations``
    in ``robot.joint_names`` order); ``planned_wrench`` and ``checked_wrench`` (``t``, ``force`` N,
    ``torque`` N m, ``frame``, base frame): RNEA at the output samples and on the controller's
    quintic resampling; ``method``; ``peak_force`` (N, the CM plan's m M); ``via_times`` (s,
    output time); ``cm_vias`` (ViaConstraint, CM coordinates); ``boxes`` (ObstacleBox, base
    frame); ``gravity`` (3,) m/s^2 base frame; ``via_curve``: ``(times (s, output time), minimal
    peak force (N), via index)`` or None; ``cm_plan``: the CM plan (on its own clock, which starts
    ``plan_offset`` s after the output's), or None when only the joint trajectory is known (a
    service response): then the control input is the planned wrench's ``-F/m`` and the CM path
    that of the joint trajectory.
    """

    robot: object
    trajectory: object
    planned_wrench: object
    checked_wrench: object
    method: str
    peak_force: float
    via_times: tuple = ()
    cm_vias: tuple = ()
    boxes: tuple = ()
    gravity: tuple = (0.0, 0.0, 0.0)
    via_curve: tuple | None = None
    cm_plan: object = None
    plan_offset: float = 0.0

    @classmethod
    def from_result(cls, result, robot, checked_wrench, boxes=(), gravity=(0.0, 0.0, 0.0), via_curve=None):
        """The figure data of a ManeuverResult of ``plan_maneuver(robot, ..., boxes, options)``."""
        plan = result.cm_plan
        offset = float(result.via_times[0] - plan.via_times[0]) if plan.via_times else 0.5 * (result.duration - plan.duration)
        return cls(robot, result.trajectory, result.base_wrench, checked_wrench, plan.method, float(plan.peak_force),
                   tuple(result.via_times), tuple(result.cm_vias or ()), tuple(boxes), tuple(gravity), via_curve,
                   plan, offset)


def write_maneuver_figures(figure_data: ManeuverFigureData, directory=".", prefix="maneuver") -> list:
    """Write every figure of a robot maneuver into ``directory`` (created if needed).

    Writes ``{prefix}_via_curve.png`` (when ``figure_data.via_curve`` is given), ``_control_input``,
    ``_cm_path``, ``_arm_motion``, ``_joint_angles``, ``_base_wrench`` and returns their paths.
    """
    data = figure_data
    robot = data.robot
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    gravity = np.asarray(data.gravity, dtype=float)
    plan = data.cm_plan
    written = []
    if data.via_curve is not None:
        times, forces, index = data.via_curve
        written.append(via_curve_figure(
            times, forces, float(data.via_times[index]), data.peak_force, directory / f"{prefix}_via_curve.png",
            f"Peak base force over the time of via {index + 1} of {len(data.cm_vias)} ({data.method})",
        ))
    basis = np.asarray(robot.cm_basis, dtype=float)
    gravity_cm = basis.T @ gravity if np.any(gravity != 0.0) else None
    checked = data.checked_wrench
    # executed a - g = -F / m (the wrench on the base), in CM coordinates
    executed = (checked.t - data.plan_offset, -(checked.force @ basis) / robot.total_mass)
    cm_executed = np.array([robot.cm_position(q) for q in data.trajectory.positions])
    if plan is not None:
        written.append(plot_control_input(
            plan, directory / f"{prefix}_control_input.png", gravity_cm, executed=executed,
            title=f"Control input ({data.method}, plan time), peak force {data.peak_force:.4f} N",
        ))
        samples, _, _ = plan.sample(np.linspace(0.0, plan.duration, 400))
        start, goal = plan.positions[0], plan.positions[-1]
        reached = plan.sample(np.array(plan.via_times))[0] if data.cm_vias else None
        shown_executed = cm_executed
    else:
        planned = data.planned_wrench
        written.append(control_input_figure(
            planned.t, -(planned.force @ basis) / robot.total_mass, False, data.peak_force / robot.total_mass,
            data.via_times, gravity_cm, executed, directory / f"{prefix}_control_input.png",
            f"Control input ({data.method}, from the planned base wrench), peak force {data.peak_force:.4f} N",
        ))
        samples, start, goal = cm_executed, cm_executed[0], cm_executed[-1]
        t = np.asarray(data.trajectory.t, dtype=float)
        reached = (np.column_stack([np.interp(data.via_times, t, cm_executed[:, j]) for j in range(cm_executed.shape[1])])
                   if data.cm_vias else None)
        shown_executed = None
    written.append(cm_path_figure(
        samples, start, goal, data.cm_vias, reached, directory / f"{prefix}_cm_path.png",
        f"CM path of '{robot.name}' ({data.method}){' (x-y projection)' if robot.cm_dim == 3 else ''}",
        executed=shown_executed,
    ))
    written.append(plot_arm_motion(robot, data.trajectory, data.boxes, directory / f"{prefix}_arm_motion.png",
                                   cm_vias=data.cm_vias))
    written.append(plot_joint_angles(data.trajectory, robot.joint_names, directory / f"{prefix}_joint_angles.png",
                                     data.via_times, title=f"Joint angles of '{robot.name}'"))
    written.append(plot_base_wrench(data.planned_wrench, checked, directory / f"{prefix}_base_wrench.png",
                                    force_bound=data.peak_force))
    return written
