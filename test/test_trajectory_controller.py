"""The joint trajectory controller semantics without ROS (peakforce_ros.control.trajectory_controller):
start on receipt, replacement, the start tolerance that keeps the arm from jumping, and the stop."""

import numpy as np
import pytest

from peakforce_ros.errors import StartNotCurrentError
from peakforce_ros.control.trajectory_controller import TrajectoryArrays, TrajectoryController, joining_stop, stopping_trajectory

JOINTS = ["joint1", "joint2"]
START = np.array([0.2389, -2.2374])


def minimum_jerk(q0, q1, duration, points=101, names=JOINTS):
    t = np.linspace(0.0, duration, points)
    s = t / duration
    dq = np.asarray(q1, dtype=float) - np.asarray(q0, dtype=float)
    q = np.asarray(q0, dtype=float) + np.outer(10 * s**3 - 15 * s**4 + 6 * s**5, dq)
    qd = np.outer((30 * s**2 - 60 * s**3 + 30 * s**4) / duration, dq)
    qdd = np.outer((60 * s - 180 * s**2 + 120 * s**3) / duration**2, dq)
    return TrajectoryArrays(list(names), t, q, qd, qdd)


def test_a_trajectory_starts_on_receipt_follows_its_points_and_then_holds():
    controller = TrajectoryController(JOINTS, START)
    goal = START + [0.3, 0.5]
    controller.accept(minimum_jerk(START, goal, 2.0), now=10.0)
    np.testing.assert_allclose(controller.state(10.0).positions, START, atol=1e-12)
    middle = controller.state(11.0)
    np.testing.assert_allclose(middle.positions, START + 0.5 * np.array([0.3, 0.5]), atol=1e-9)
    np.testing.assert_allclose(middle.velocities, 1.875 * np.array([0.3, 0.5]) / 2.0, rtol=1e-6)
    assert middle.moving
    done = controller.state(12.5)
    np.testing.assert_allclose(done.positions, goal, atol=1e-12)
    assert not done.moving and not any(done.velocities) and not controller.running


def test_a_future_start_time_waits_and_a_past_one_starts_now():
    controller = TrajectoryController(JOINTS, START)
    controller.accept(minimum_jerk(START, START + 0.2, 1.0), now=0.0, start_time=5.0)
    assert not controller.state(4.0).moving
    np.testing.assert_allclose(controller.state(5.5).positions, START + 0.1, atol=1e-9)
    other = TrajectoryController(JOINTS, START)
    other.accept(minimum_jerk(START, START + 0.2, 1.0), now=10.0, start_time=3.0)
    np.testing.assert_allclose(other.state(10.0).positions, START, atol=1e-12)


def test_a_trajectory_far_from_the_current_state_is_refused_and_nothing_moves():
    controller = TrajectoryController(JOINTS, START, start_tolerance=0.01)
    far = minimum_jerk(START + [0.0, 0.02], START + 0.5, 1.0)
    with pytest.raises(StartNotCurrentError, match=r"0\.02 away .*'joint2'.*start_tolerance 0\.01"):
        controller.accept(far, now=0.0)
    assert not controller.running
    np.testing.assert_allclose(controller.state(0.5).positions, START, atol=1e-12)
    # within the tolerance it is accepted
    controller.accept(minimum_jerk(START + [0.0, 0.009], START + 0.5, 1.0), now=0.0)
    assert controller.running


def test_a_new_trajectory_replaces_the_running_one_from_where_the_arm_is():
    controller = TrajectoryController(JOINTS, START)
    controller.accept(minimum_jerk(START, START + 1.0, 2.0), now=0.0)
    here = controller.state(1.0).positions
    # one from the old start is refused (the arm has moved on): it would jump back
    with pytest.raises(StartNotCurrentError):
        controller.accept(minimum_jerk(START, START - 1.0, 2.0), now=1.0)
    np.testing.assert_allclose(controller.state(1.5).positions, START + 1.0 * (10 * 0.75**3 - 15 * 0.75**4 + 6 * 0.75**5), atol=1e-9)
    # one from the current state replaces it
    here = controller.state(1.5).positions
    controller.accept(minimum_jerk(here, START, 1.0), now=1.5)
    np.testing.assert_allclose(controller.state(1.5).positions, here, atol=1e-12)
    np.testing.assert_allclose(controller.state(3.0).positions, START, atol=1e-12)


def test_joints_the_trajectory_does_not_name_hold_and_unknown_joints_are_refused():
    controller = TrajectoryController(JOINTS, START)
    controller.accept(minimum_jerk([START[1]], [START[1] + 0.4], 1.0, names=["joint2"]), now=0.0)
    np.testing.assert_allclose(controller.state(2.0).positions, [START[0], START[1] + 0.4], atol=1e-12)
    with pytest.raises(StartNotCurrentError, match="'gripper'"):
        controller.accept(minimum_jerk([0.0], [0.1], 1.0, names=["gripper"]), now=2.0)


def test_the_stop_comes_to_rest_where_the_arm_is_without_a_jump_and_within_the_deceleration():
    controller = TrajectoryController(JOINTS, START)
    controller.accept(minimum_jerk(START, START + [1.0, -2.0], 2.0), now=0.0)
    moving = controller.state(0.8)
    stop = stopping_trajectory(JOINTS, moving.positions, moving.velocities, deceleration=2.0)
    controller.accept(stop, now=0.8)
    t = np.linspace(0.8, 0.8 + stop.duration, 2001)
    states = [controller.state(tk) for tk in t]
    q = np.array([s.positions for s in states])
    qd = np.array([s.velocities for s in states])
    np.testing.assert_allclose(q[0], moving.positions, atol=1e-12)
    np.testing.assert_allclose(qd[0], moving.velocities, atol=1e-12)
    np.testing.assert_allclose(qd[-1], 0.0, atol=1e-9)
    # sent on time, the fastest joint's deceleration peaks at 0.8 of the asked 2 rad/s^2 (3/2 v / T with
    # T = 15/8 v / 2): the margin is what a stop joined late uses (see the next test)
    assert np.max(np.abs(np.gradient(qd, t, axis=0))) == pytest.approx(0.8 * 2.0, rel=1e-3)
    # continuous, no jump: no step between samples longer than the starting speed allows
    assert np.max(np.abs(np.diff(q, axis=0))) <= np.max(np.abs(moving.velocities)) * (t[1] - t[0]) * (1 + 1e-6)
    # at rest the stop is the current position, one point
    at_rest = stopping_trajectory(JOINTS, START, [0.0, 0.0])
    assert len(at_rest.t) == 1 and np.allclose(at_rest.positions[0], START)


def test_a_trajectory_stamped_in_the_future_lets_the_running_one_go_on_until_it_starts():
    """The stop of a cancel is stamped a little ahead: the arm keeps moving until then, the stop starts
    from where the running trajectory has brought it (checked against that state), with no jump."""
    controller = TrajectoryController(JOINTS, START)
    controller.accept(minimum_jerk(START, START + 1.0, 2.0), now=0.0)
    ahead = controller.state(0.6)  # what the arm will be commanded at 0.6 s
    stop = stopping_trajectory(JOINTS, ahead.positions, ahead.velocities, deceleration=2.0)
    controller.accept(stop, now=0.5, start_time=0.6)  # compared with the state at 0.6 s, not 0.5 s
    np.testing.assert_allclose(controller.state(0.55).positions, minimum_jerk(START, START + 1.0, 2.0).positions[0] +
                               1.0 * (10 * 0.275**3 - 15 * 0.275**4 + 6 * 0.275**5), atol=1e-9)
    np.testing.assert_allclose(controller.state(0.6).positions, ahead.positions, atol=1e-12)
    np.testing.assert_allclose(controller.state(0.6 + stop.duration + 0.1).velocities, 0.0, atol=0.0)
    # the same stop starting now is refused: the arm is elsewhere at 0.5 s than at 0.6 s
    again = TrajectoryController(JOINTS, START)
    again.accept(minimum_jerk(START, START + 1.0, 2.0), now=0.0)
    with pytest.raises(StartNotCurrentError):
        again.accept(stop, now=0.5)



@pytest.mark.parametrize("late", [0.0, 0.02, 0.05])
def test_a_stop_that_arrives_late_is_joined_from_where_the_arm_is_without_a_jump(late):
    """A cancel's stop (stamp zero: its rest point only) is computed when it is sent; the controller may get
    it late. It is taken all the same, joined from the state the arm is commanded on receipt: position,
    velocity and acceleration go on without a step, the arm comes to rest between start and goal, and the
    deceleration stays near the one asked (2 rad/s^2)."""
    plan = minimum_jerk(START, START + 1.0, 2.0)
    sent = 0.8
    planned = TrajectoryController(JOINTS, START)
    planned.accept(plan, now=0.0)
    now = planned.state(sent)  # what the planner takes the arm to be commanded when it sends the stop
    stop = joining_stop(JOINTS, now.positions, now.velocities, deceleration=2.0)
    assert len(stop.t) == 1 and stop.t[0] > 0.0
    controller = TrajectoryController(JOINTS, START)
    controller.accept(plan, now=0.0)
    received = sent + late
    before = controller.state(received)
    controller.accept(stop, now=received)  # a stop that must start at the arm's state is refused once 10 ms late
    t = np.linspace(received, received + stop.duration, 4001)
    states = [controller.state(tk) for tk in t]
    q = np.array([s.positions for s in states])
    qd = np.array([s.velocities for s in states])
    qdd = np.array([s.accelerations for s in states])
    np.testing.assert_allclose(q[0], before.positions, atol=1e-12)
    np.testing.assert_allclose(qd[0], before.velocities, atol=1e-12)
    np.testing.assert_allclose(qdd[0], before.accelerations, atol=1e-9)
    np.testing.assert_allclose(qd[-1], 0.0, atol=1e-9)
    assert not controller.state(t[-1] + 0.1).moving
    assert np.all(q[-1] > START) and np.all(q[-1] < START + 1.0)  # stopped between start and goal
    assert np.all(qd >= -1e-4)  # never backwards (beyond numerical dust)
    assert np.max(np.abs(qdd)) <= 2.0 * 1.25
    assert np.max(np.abs(np.diff(q, axis=0))) <= np.max(np.abs(plan.velocities)) * (t[1] - t[0]) * 1.01
