"""PlanManeuver responses: the error code of an exception, failure and SUCCESS responses.

Plain message objects only: nothing here needs a running ROS graph.
"""

from __future__ import annotations

import numpy as np
from builtin_interfaces.msg import Time
from peakforce_interfaces.srv import PlanManeuver

from peakforce_ros.errors import PeakforceError
from peakforce_ros.ros.error_codes import error_code
from peakforce_ros.ros.messages import seconds_to_duration, trajectory_to_msg, via_to_msg, wrench_profile_to_msg


#: How the success message names a discretisation of the CM dynamics.
DISCRETISATION_NAMES = {"zoh": "zero-order hold", "euler": "forward Euler"}


def error_response(exc: BaseException) -> PlanManeuver.Response:
    """A fresh failure response for ``exc``: its code and a message naming the problem."""
    response = PlanManeuver.Response()
    response.error_code = error_code(exc)
    if isinstance(exc, PeakforceError):
        response.message = str(exc)
    else:
        response.message = f"internal error ({type(exc).__name__}): {exc}"
    return response


def _floats(values) -> list:
    return [] if values is None else [float(v) for v in np.asarray(values, dtype=float).reshape(-1)]


def success_response(result, robot, method: str, stamp: Time, frame_id: str, planning_time: float, plan_id: str = ""):
    """The SUCCESS response, and the trajectory and profile messages it carries, for a ManeuverResult.

    Returns ``(response, trajectory_msg, profile_msg)``; the same message objects are meant to be
    published, so published and returned data are identical.
    """
    trajectory = trajectory_to_msg(result.joint_names, result.trajectory, stamp, frame_id)
    profile = wrench_profile_to_msg(result.base_wrench, stamp, frame_id, plan_id)
    response = PlanManeuver.Response()
    response.error_code = PlanManeuver.Response.SUCCESS
    response.plan_id = plan_id
    response.trajectory = trajectory
    response.base_wrench = profile
    response.peak_base_force = float(result.peak_base_force)
    cm_plan = getattr(result, "cm_plan", None)
    peak_accel = getattr(result, "peak_cm_acceleration", None)
    response.peak_cm_acceleration = float(getattr(cm_plan, "peak_accel", float("nan")) if peak_accel is None else peak_accel)
    response.planned_duration = seconds_to_duration(result.duration)
    response.via_times = _floats(result.via_times)
    response.via_time_samples = _floats(getattr(result, "via_curve_times", None))
    response.via_time_sample_peak_forces = _floats(getattr(result, "via_curve_peak_force", None))
    response.cm_vias = [via_to_msg(via, robot, frame_id) for via in (result.cm_vias if result.cm_vias is not None else ())]
    response.method = method
    response.discretisation = str(getattr(cm_plan, "discretisation", ""))
    response.strategy = str(getattr(result, "strategy", ""))
    response.peak_force_lower_bound = float(getattr(result, "peak_force_lower_bound", float("nan")))
    response.planning_time = float(planning_time)
    cm_method = f"{method} method, {DISCRETISATION_NAMES.get(response.discretisation, response.discretisation or 'unknown')}"
    via_text = ", ".join(f"{v:.3f}" for v in response.via_times)
    vias = f"via times [{via_text}] s" if via_text else "no CM vias"
    if response.strategy in ("", "cm_optimal"):
        response.message = (
            f"planned {result.duration:.3f} s ({response.strategy or 'cm_optimal'}), peak base force "
            f"{response.peak_base_force:.4f} N (lower bound {response.peak_force_lower_bound:.4f} N), {vias}, "
            f"{planning_time * 1000:.1f} ms ({cm_method})"
        )
    elif "minimum_duration_lower_bound_s" in getattr(result, "diagnostics", {}):  # minimum time along a joint path
        response.message = (
            f"planned {result.duration:.3f} s ({response.strategy}: the shortest timing of a joint path within the "
            f"force limit; the CM-space minimum is {result.diagnostics['minimum_duration_lower_bound_s']:.3f} s, "
            f"{cm_method}), peak base force {response.peak_base_force:.4f} N, {planning_time * 1000:.1f} ms"
        )
    else:  # a fixed joint path re-timed: the CM method computed the lower bound only
        response.message = (
            f"planned {result.duration:.3f} s ({response.strategy}: a joint path re-timed for the least peak force), "
            f"peak base force {response.peak_base_force:.4f} N (lower bound {response.peak_force_lower_bound:.4f} N "
            f"by the CM-space optimum, {cm_method}), {planning_time * 1000:.1f} ms"
        )
    return response, trajectory, profile
