"""The reaction checker's computations (no ROS graph): drift, recomputed peaks, executed-motion check, verdicts."""

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticStatus

from peakforce_ros.robot import RobotModel, base_wrench
from peakforce_ros.ros import messages
from peakforce_ros.ros.checker_node import (
    ExecutedCheck, PlannedCheck, check_executed, check_planned, executed_level, integration_drift, planned_level,
    relative_error,
)


@pytest.fixture(scope="module")
def robot():
    return RobotModel.paper_two_link()


def minimum_jerk(t, duration, q0, q1):
    s = np.clip(t / duration, 0.0, 1.0)
    dq = np.asarray(q1) - np.asarray(q0)
    q = np.asarray(q0) + np.outer(10 * s**3 - 15 * s**4 + 6 * s**5, dq)
    qd = np.outer((30 * s**2 - 60 * s**3 + 30 * s**4) / duration, dq)
    qdd = np.outer((60 * s - 180 * s**2 + 120 * s**3) / duration**2, dq)
    return q, qd, qdd


Q0, Q1 = (0.2389, -2.2374), (0.5641, -0.9799)


def arrays(t, q, qd, qdd):
    return messages.TrajectoryArrays(["joint1", "joint2"], t, q, qd, qdd)


def test_drift_is_small_for_a_consistent_trajectory_and_large_for_an_inconsistent_one():
    t = np.linspace(0.0, 5.0, 501)
    q, qd, qdd = minimum_jerk(t, 5.0, Q0, Q1)
    assert integration_drift(arrays(t, q, qd, qdd)) < 1e-9
    # Velocities twice too large: integrated positions overshoot by the whole motion.
    assert integration_drift(arrays(t, q, 2 * qd, qdd)) == pytest.approx(np.max(np.abs(np.subtract(Q1, Q0))), rel=1e-6)


def test_planned_check_recomputes_the_peak_at_1khz(robot):
    t = np.linspace(0.0, 5.0, 101)
    q, qd, qdd = minimum_jerk(t, 5.0, Q0, Q1)
    planned = base_wrench(robot, t, q, qd, qdd)
    planned_arrays = messages.wrench_profile_from_msg(messages.wrench_profile_to_msg(planned, messages.seconds_to_time(0.0)))
    check = check_planned(robot, arrays(t, q, qd, qdd), planned_arrays, 1000.0, (0.0, 0.0, 0.0))
    t_fine = np.linspace(0.0, 5.0, 5001)
    reference = base_wrench(robot, t_fine, *minimum_jerk(t_fine, 5.0, Q0, Q1)).peak_force
    assert check.samples == 5001
    assert check.measured_peak_force == pytest.approx(reference, rel=1e-6)
    assert check.planned_peak_force == pytest.approx(planned.peak_force, rel=1e-12)
    assert check.profile_max_deviation < 1e-6 * reference
    assert planned_level(check, 0.01, 0.05, 1e-3) == DiagnosticStatus.OK
    # A profile that claims 10 % less force than the motion needs is an ERROR.
    scaled = messages.WrenchArrays(planned_arrays.t, 0.9 * planned_arrays.force, planned_arrays.torque, "", 0.0, 0.0)
    bad = check_planned(robot, arrays(t, q, qd, qdd), scaled, 1000.0, (0.0, 0.0, 0.0))
    assert bad.relative_error == pytest.approx(check.measured_peak_force / (0.9 * check.planned_peak_force) - 1, rel=1e-9)
    assert planned_level(bad, 0.01, 0.05, 1e-3) == DiagnosticStatus.ERROR


def _corner_motion(t, peak_time, peak_acceleration):
    """Joint line from Q0 towards Q1 whose path acceleration rises linearly to ``peak_acceleration`` at
    ``peak_time`` s and falls linearly after it (a corner there, as at a spline knot of a re-timed path)."""
    a, tp = peak_acceleration, peak_time
    u = np.maximum(t - tp, 0.0)
    early = t <= tp
    s = np.where(early, a * t**3 / (6 * tp), a * tp**2 / 6 + a * tp * u / 2 + a * (u**2 / 2 - u**3 / (6 * tp)))
    sd = np.where(early, a * t**2 / (2 * tp), a * tp / 2 + a * (u - u**2 / (2 * tp)))
    sdd = np.where(early, a * t / tp, a * (1 - u / tp))
    dq = np.subtract(Q1, Q0)
    return np.asarray(Q0) + np.outer(s, dq), np.outer(sd, dq), np.outer(sdd, dq)


def test_planned_check_reads_a_peak_at_a_sample_between_two_ticks(robot):
    """A plan whose force peaks at a corner on one of its samples, 0.5 ms from the nearest 1 kHz tick:
    the check reads that peak (its recomputed force at the plan's own times), not 0.05 % less."""
    peak_time = 1.0055
    t = np.union1d(np.linspace(0.0, 2.0, 201), [peak_time])
    q, qd, qdd = _corner_motion(t, peak_time, 0.05)
    planned = base_wrench(robot, t, q, qd, qdd)
    assert np.argmax(planned.force_norm) == np.searchsorted(t, peak_time)
    planned_arrays = messages.wrench_profile_from_msg(messages.wrench_profile_to_msg(planned, messages.seconds_to_time(0.0)))
    check = check_planned(robot, arrays(t, q, qd, qdd), planned_arrays, 1000.0, (0.0, 0.0, 0.0))
    assert check.profile.peak_force < planned.peak_force * (1.0 - 1e-4)  # the 1 kHz ticks miss the corner
    assert check.measured_peak_force == pytest.approx(planned.peak_force, rel=1e-9)
    assert check.relative_error < 1e-9
    assert planned_level(check, 0.01, 0.05, 1e-3) == DiagnosticStatus.OK


def test_executed_check_differentiates_joint_states(robot):
    """Positions at 100 Hz with jittered stamps, differentiated twice, give the analytic peak within 0.5 %."""
    rng = np.random.default_rng(3)
    t = np.cumsum(np.r_[0.0, 0.01 + 0.002 * rng.uniform(-1, 1, 599)])
    q, _, _ = minimum_jerk(t - 0.5, 5.0, Q0, Q1)  # 0.5 s at rest before, about 0.5 s after
    t_fine = np.linspace(0.0, 5.0, 5001)
    reference = base_wrench(robot, t_fine, *minimum_jerk(t_fine, 5.0, Q0, Q1)).peak_force
    check = check_executed(robot, t, q, ["joint1", "joint2"], reference, Q1, (0.0, 0.0, 0.0))
    assert check.relative_error < 0.005
    assert check.final_position_error < 1e-12
    assert executed_level(check, 0.05, 0.15, 1e-2) == DiagnosticStatus.OK
    short = check_executed(robot, t, q, ["joint1", "joint2"], 2 * reference, Q1, (0.0, 0.0, 0.0))
    assert executed_level(short, 0.05, 0.15, 1e-2) == DiagnosticStatus.ERROR


def test_verdict_levels():
    def planned(rel, drift):
        return PlannedCheck(1.0, 1.0 + rel, rel, drift, 0.0, 10, None)

    assert planned_level(planned(0.005, 1e-4), 0.01, 0.05, 1e-3) == DiagnosticStatus.OK
    assert planned_level(planned(0.02, 1e-4), 0.01, 0.05, 1e-3) == DiagnosticStatus.WARN
    assert planned_level(planned(0.005, 5e-3), 0.01, 0.05, 1e-3) == DiagnosticStatus.WARN
    assert planned_level(planned(0.08, 1e-4), 0.01, 0.05, 1e-3) == DiagnosticStatus.ERROR
    executed = ExecutedCheck(1.0, 1.1, 0.1, 0.0, 100, None)
    assert executed_level(executed, 0.05, 0.15, 1e-2) == DiagnosticStatus.WARN
    assert relative_error(0.0, 0.0) == 0.0 and relative_error(1.0, 0.0) == float("inf")


def test_every_warn_or_error_verdict_names_the_figure_over_its_limit():
    from peakforce_ros.ros.checker_node import executed_verdict, planned_verdict, verdict_message

    # A paper-method plan: peak within 0.005 %, but the profile deviates by 2.6 % of the peak somewhere.
    deviating = PlannedCheck(1.0, 1.00005, 5e-5, 1e-5, 0.026, 10, None)
    level, reasons = planned_verdict(deviating, 0.01, 0.05, 1e-3)
    assert level == DiagnosticStatus.WARN and reasons == ["profile deviation 2.6 % > warn limit 1 %"]
    message = verdict_message(level, reasons, "measured ...")
    assert message.startswith("WARN: profile deviation 2.6 % > warn limit 1 %; ")
    level, reasons = planned_verdict(PlannedCheck(1.0, 1.08, 0.08, 2e-2, 0.0, 10, None), 0.01, 0.05, 1e-3)
    assert level == DiagnosticStatus.ERROR
    assert reasons == ["peak force error 8 % > error limit 5 %", "profile deviation 8 % > error limit 5 %"] or \
        reasons[0] == "peak force error 8 % > error limit 5 %"
    assert any(r.startswith("drift 0.02 rad > error limit 0.01 rad") for r in reasons)
    ok_level, ok_reasons = planned_verdict(PlannedCheck(1.0, 1.0, 0.0, 0.0, 0.0, 10, None), 0.01, 0.05, 1e-3)
    assert ok_level == DiagnosticStatus.OK and ok_reasons == []
    level, reasons = executed_verdict(ExecutedCheck(1.0, 1.0, 0.0, 0.03, 100, None), 0.05, 0.15, 1e-2)
    assert level == DiagnosticStatus.WARN and reasons == ["final position error 0.03 rad > warn limit 0.01 rad"]


def test_the_executed_check_compares_the_motion_with_the_plan_differentiated_alike():
    """A fast UR5 maneuver replayed exactly (the fake arm's controller at 100 Hz): its twice-differentiated peak
    is 6 % above the plan's, as the plan's own positions at those stamps differentiated alike are, so against
    them the error is the motion's alone; a motion 5 % slower than planned is still seen."""
    from builtin_interfaces.msg import Time as TimeMsg

    from peakforce_ros.control.trajectory_controller import TrajectoryController
    from peakforce_ros.robot import plan_maneuver
    from peakforce_ros.scenarios.robot import shipped_robot

    ur5 = shipped_robot("ur5")
    goal = np.array([0.128394, 1.189201, 0.702389, 0.293230, 1.173504, -0.683259])
    result = plan_maneuver(ur5, np.zeros(6), goal, 3.0)
    msg = messages.trajectory_to_msg(ur5.joint_names, result.trajectory, TimeMsg(), "base_link")
    plan = messages.trajectory_from_msg(msg)

    def replay(delay, slower=1.0):
        controller = TrajectoryController(ur5.joint_names, np.zeros(6), 1.0)
        slowed = messages.TrajectoryArrays(plan.joint_names, plan.t * slower, plan.positions, plan.velocities / slower,
                                           plan.accelerations / slower**2)
        controller.accept(slowed, now=delay)
        stamps = np.arange(0.0, delay + 3.0 * slower + 0.3, 0.01)
        return stamps, np.array([controller.state(t).positions for t in stamps])

    t, q = replay(0.2137)
    blind = check_executed(ur5, t, q, ur5.joint_names, result.peak_base_force, goal, (0.0, 0.0, 0.0))
    assert blind.relative_error > 0.05  # the estimator's own error
    check = check_executed(ur5, t, q, ur5.joint_names, result.peak_base_force, goal, (0.0, 0.0, 0.0),
                           plan=plan.in_joint_order(ur5.joint_names))
    assert check.reference_peak_force == pytest.approx(blind.measured_peak_force, rel=0.01)
    assert check.relative_error < 0.005
    assert executed_level(check, 0.05, 0.15, 1e-2) == DiagnosticStatus.OK
    t, q = replay(0.2137, slower=1.05)  # about 1/1.05^2 of the force
    slow = check_executed(ur5, t, q, ur5.joint_names, result.peak_base_force, goal, (0.0, 0.0, 0.0),
                          plan=plan.in_joint_order(ur5.joint_names))
    assert slow.relative_error > 0.05 and executed_level(slow, 0.05, 0.15, 1e-2) != DiagnosticStatus.OK


def test_planned_check_of_a_minimum_time_plan_finds_no_deviation(robot):
    """A minimum-time plan's force reverses at its switching time, where one of its output samples lies off
    the 1 ms grid of the recomputation: compared at the plan's own sample times, a correct plan deviates
    from its recomputed profile by rounding only (interpolating the 1 kHz profile across the reversal
    read it as several per cent off, a WARN on every minimum-time plan)."""
    from peakforce_ros.robot import ManeuverOptions, plan_maneuver

    result = plan_maneuver(robot, Q0, Q1, None, options=ManeuverOptions(minimum_time=True, peak_force_limit=0.5))
    t = result.trajectory.t
    assert np.any(np.abs(t * 1000.0 - np.round(t * 1000.0)) > 1e-6), "the plan's samples should leave the 1 ms grid"
    trajectory = arrays(t, result.trajectory.positions, result.trajectory.velocities, result.trajectory.accelerations)
    planned = messages.wrench_profile_from_msg(messages.wrench_profile_to_msg(result.base_wrench, messages.seconds_to_time(0.0)))
    check = check_planned(robot, trajectory, planned, 1000.0, (0.0, 0.0, 0.0))
    assert check.planned_peak_force == pytest.approx(0.5, rel=1e-6)
    assert check.relative_error < 1e-3
    assert check.profile_max_deviation < 1e-6 * check.planned_peak_force
    assert planned_level(check, 0.01, 0.05, 1e-3) == DiagnosticStatus.OK
