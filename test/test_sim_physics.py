"""The MuJoCo arm against the Pinocchio model: same mass and mass matrix, same base wrench at the
same state, the planned peak base force measured by the simulated F/T sensor while tracking."""

import dataclasses
import functools

import numpy as np
import pinocchio as pin
import pytest

from peakforce_ros.compare.maneuvers import default_maneuvers
from peakforce_ros.errors import InvalidRequestError
from peakforce_ros.robot import RobotModel, base_wrench, plan_maneuver
from peakforce_ros.sim import BaseMount, EffortController, ForceTorqueSensor, SimulatedArm, moving_mass, track_trajectory
from peakforce_ros.sim.tracking import step_reference
from shipped_robots import shipped_panda

ROBOTS = {
    "two_link": RobotModel.paper_two_link,
    "double_pendulum": lambda: RobotModel.from_example_robot_data("double_pendulum"),
    "double_pendulum_continuous": lambda: RobotModel.from_example_robot_data("double_pendulum_continuous"),
    "ur5": lambda: RobotModel.from_example_robot_data("ur5"),
    "panda": shipped_panda,
}
GRAVITY = {"no gravity": (0.0, 0.0, 0.0), "gravity": (0.0, 0.0, -9.81)}


@functools.lru_cache(maxsize=None)
def robot(name):
    return ROBOTS[name]()


def random_states(model, count, seed=3):
    rng = np.random.default_rng(seed)
    lower = np.where(np.isfinite(model.lower_limits), model.lower_limits, -np.pi)
    upper = np.where(np.isfinite(model.upper_limits), model.upper_limits, np.pi)
    for _ in range(count):
        yield rng.uniform(lower, upper), rng.uniform(-1.5, 1.5, model.nq), rng.uniform(-3.0, 3.0, model.nq)


@pytest.mark.parametrize("name", sorted(ROBOTS))
def test_mujoco_mass_and_mass_matrix_equal_pinocchio(name):
    model = robot(name)
    sim = SimulatedArm(model)
    assert moving_mass(sim.arm) == pytest.approx(model.total_mass, rel=1e-12)
    for q, _, _ in random_states(model, 5):
        sim.reset(q)
        mujoco_matrix = sim.mass_matrix()
        pinocchio_matrix = pin.crba(model.model, model.data, q)
        pinocchio_matrix = np.triu(pinocchio_matrix) + np.triu(pinocchio_matrix, 1).T
        relative = np.abs(mujoco_matrix - pinocchio_matrix).max() / np.abs(pinocchio_matrix).max()
        assert relative < 1e-9, (name, q, relative)


@pytest.mark.parametrize("gravity", sorted(GRAVITY))
@pytest.mark.parametrize("name", sorted(ROBOTS))
def test_sensor_wrench_equals_rnea_at_the_same_state(name, gravity):
    """Zero tracking error: the state is set to q and the Euler velocity half a step before,
    qd - h qdd / 2, the controller asks for qdd; the sensor reads the wrench that RNEA gives on
    (q, qd, qdd), and the sample's joint velocity is qd (the motion at the step's start)."""
    model = robot(name)
    sim = SimulatedArm(model, gravity=GRAVITY[gravity])
    for q, qd, qdd in random_states(model, 4):
        half_step_before = qd - 0.5 * sim.timestep * qdd
        sim.reset(q, half_step_before)
        measured = sim.samples([sim.step(q, half_step_before, qdd)])
        np.testing.assert_allclose(measured.qd[0], qd, rtol=0, atol=1e-9 * max(1.0, np.abs(qd).max()))
        expected = base_wrench(model, [0.0], q[None], qd[None], qdd[None], gravity=GRAVITY[gravity])
        scale = max(1.0, np.abs(expected.force).max(), np.abs(expected.torque).max())
        np.testing.assert_allclose(measured.true_force[0], expected.force[0], rtol=0, atol=1e-9 * scale)
        np.testing.assert_allclose(measured.true_torque[0], expected.torque[0], rtol=0, atol=1e-9 * scale)
        np.testing.assert_array_equal(measured.force, measured.true_force)  # no noise, no bias configured


@functools.lru_cache(maxsize=None)
def planned(maneuver_name, gravity):
    maneuver = next(m for m in default_maneuvers() if m.name == maneuver_name)
    options = dataclasses.replace(maneuver.options, gravity=GRAVITY[gravity])
    return maneuver, plan_maneuver(maneuver.robot, maneuver.q_start, maneuver.q_goal, maneuver.duration,
                                   maneuver.boxes, options)


@pytest.mark.parametrize("gravity", sorted(GRAVITY))
@pytest.mark.parametrize("maneuver_name", ["paper_two_link (1 box)", "ur5_box (1 box)", "panda_box (1 box)"])
def test_tracked_plan_measured_peak_within_one_percent(maneuver_name, gravity):
    maneuver, result = planned(maneuver_name, gravity)
    record = track_trajectory(maneuver.robot, result.trajectory, gravity=GRAVITY[gravity])
    assert record.t[-1] == pytest.approx(maneuver.duration, abs=1.5e-3)
    assert abs(record.peak_force / result.peak_base_force - 1.0) < 0.01, (record.peak_force, result.peak_base_force)
    # the whole profile, not just its peak: the sensor follows the planned wrench at the plan's
    # samples (RMS; at the corners of the acceleration ramps a 1 ms step of constant acceleration
    # differs from the instant's value by up to 1/6 of the step's change, 1.7 % of the peak here)
    at_samples = np.searchsorted(record.t, result.base_wrench.t - result.trajectory.t[0] - 1e-9)
    at_samples = at_samples[at_samples < len(record.t)]
    planned_force = base_wrench(maneuver.robot, record.t[at_samples], record.q_reference[at_samples],
                                *_reference_rates(result, record, at_samples), gravity=GRAVITY[gravity]).force
    error = np.linalg.norm(record.force[at_samples] - planned_force, axis=1)
    assert np.sqrt(np.mean(error**2)) < 0.005 * result.peak_base_force


def test_low_force_panda_move_confirmed_by_the_sensor_check():
    """A random Panda move (4 s, no boxes, planned 0.907 N) whose base force is a small residual of
    large joint motion (joint accelerations up to 15 rad/s^2, CM acceleration 0.054 m/s^2): read at
    the integrator's mixed state the sensor errs by first order in the step (2.69 % at 1 ms, WARN);
    read at the motion's state it agrees to 0.006 %, through the checker's comparison."""
    from peakforce_ros.bench.random_maneuvers import make_scenes
    from peakforce_ros.robot.sensor_check import compare_sensor_wrench

    panda = robot("panda")
    scenes = make_scenes(panda, 3, (1, 3), 7)
    result = plan_maneuver(panda, scenes[1].q_goal, scenes[2].q_start, 4.0)
    planned = result.base_wrench
    record = track_trajectory(panda, result.trajectory)  # the default reading, as sim_arm publishes it
    comparison = compare_sensor_wrench(planned.t, planned.force, record.t, record.force)
    assert comparison.relative_peak_error < 0.001, comparison
    assert comparison.relative_rms_error < 0.005, comparison
    # the scene still has the mechanism: MuJoCo's reading inside mj_step2 errs (2.69 % measured)
    mixed = track_trajectory(panda, result.trajectory, sensor_state="integrator")
    assert compare_sensor_wrench(planned.t, planned.force, mixed.t, mixed.force).relative_peak_error > 0.005


def test_sensor_reads_the_motion_between_the_euler_velocities():
    """After a step from (q, v), the sample holds the motion at the step's start: positions q, velocity
    the mean of the Euler velocities before and after, acceleration their difference over the step;
    the sensor equals RNEA on that motion."""
    model = robot("panda")
    sim = SimulatedArm(model, gravity=GRAVITY["gravity"])
    for q, qd, qdd in random_states(model, 3, seed=5):
        sim.reset(q, qd)
        samples = sim.samples([sim.step(q + 0.01, qd, qdd)])
        after = sim.qd
        velocity, acceleration = 0.5 * (qd + after), (after - qd) / sim.timestep
        np.testing.assert_allclose(samples.qd[0], velocity, rtol=0, atol=1e-12 * max(1.0, np.abs(velocity).max()))
        expected = base_wrench(model, [0.0], q[None], velocity[None], acceleration[None], gravity=GRAVITY["gravity"])
        scale = max(1.0, np.abs(expected.force).max(), np.abs(expected.torque).max())
        np.testing.assert_allclose(samples.true_force[0], expected.force[0], rtol=0, atol=1e-9 * scale)
        np.testing.assert_allclose(samples.true_torque[0], expected.torque[0], rtol=0, atol=1e-9 * scale)


def _reference_rates(result, record, rows):
    resampled = result.trajectory.resample(1000.0)
    index = np.clip(np.searchsorted(resampled.t - resampled.t[0], record.t[rows] - 1e-9), 0, len(resampled.t) - 1)
    return resampled.velocities[index], resampled.accelerations[index]


def test_friction_and_damping_tracked_by_feedback_within_one_percent():
    """Joint damping is compensated by the controller, dry friction is left to the feedback: the
    peak still agrees within 1 % on the paper's plan, and the tracking error is no longer zero."""
    maneuver, result = planned("paper_two_link (1 box)", "no gravity")
    record = track_trajectory(maneuver.robot, result.trajectory, joint_damping=0.5, joint_friction=0.002,
                              controller=EffortController(kp=2500.0, kd=100.0))
    assert 1e-7 < record.peak_tracking_error < 1e-3
    assert abs(record.peak_force / result.peak_base_force - 1.0) < 0.01


def test_step_reference_reproduces_positions_under_semi_implicit_euler():
    h = 1e-3
    t = np.arange(0, 200) * h
    positions = np.column_stack([np.sin(3 * t), t**3])
    velocities, accelerations = step_reference(positions, h)
    q, qd = positions[0].copy(), np.zeros(2)
    for k in range(len(t) - 1):
        qd = qd + h * accelerations[k]
        q = q + h * qd
        np.testing.assert_allclose(q, positions[k + 1], atol=1e-12)
    np.testing.assert_allclose(accelerations[1:-1, 0], -9 * np.sin(3 * t[1:-1]), atol=1e-5)


def test_sensor_noise_and_bias():
    model = robot("two_link")
    bias = (0.5, -0.25, 0.0, 0.0, 0.0, 0.125)
    q = np.array([0.3, -1.0])
    sim = SimulatedArm(model, sensor=ForceTorqueSensor(force_noise=0.01, torque_noise=0.0, bias=bias, seed=7), q_start=q)
    rows = [sim.step(q, np.zeros(2), np.zeros(2)) for _ in range(4000)]
    samples = sim.samples(rows)
    np.testing.assert_allclose(samples.true_force, 0.0, atol=1e-12)
    offset = samples.force - samples.true_force
    np.testing.assert_allclose(offset.mean(axis=0), bias[:3], atol=1e-3)
    np.testing.assert_allclose(offset.std(axis=0), 0.01, rtol=0.05)
    np.testing.assert_allclose(samples.torque - samples.true_torque, np.tile(bias[3:], (4000, 1)), atol=1e-15)


def test_compliant_mount_rests_under_gravity_and_deflects_under_the_maneuver():
    maneuver, result = planned("ur5_box (1 box)", "gravity")
    mount = BaseMount("compliant")
    sim = SimulatedArm(maneuver.robot, mount=mount, gravity=GRAVITY["gravity"], q_start=maneuver.q_start)
    zero = np.zeros(maneuver.robot.nq)
    resting = sim.samples([sim.step(maneuver.q_start, zero, zero) for _ in range(500)])
    assert np.abs(resting.base_position).max() < 1e-9 and np.abs(resting.base_rotation).max() < 1e-9
    record = track_trajectory(maneuver.robot, result.trajectory, mount=mount, gravity=GRAVITY["gravity"], settle_time=2.0)
    # the arm's swing moves its weight over the springs: the base deflects by about F / k
    assert 1e-6 < record.peak_base_deflection < 1e-2
    assert record.residual_vibration() < record.peak_base_deflection


def test_floating_base_keeps_the_system_centre_of_mass():
    """Without gravity nothing external acts on arm + platform: their common CM stays put while
    the platform recoils (the sensor's force accelerates the platform)."""
    import mujoco

    maneuver, result = planned("paper_two_link (1 box)", "no gravity")
    mount = BaseMount("floating", mass=2.0, inertia=(1.0, 1.0, 1.0))
    sim = SimulatedArm(maneuver.robot, mount=mount, q_start=maneuver.q_start)
    record = track_trajectory(maneuver.robot, result.trajectory, mount=mount)
    data = sim.data
    start_cm = data.subtree_com[0].copy()
    q_ref, (v, a) = record.q_reference, step_reference(record.q_reference, sim.timestep)
    for k in range(len(q_ref)):
        sim.step(q_ref[k], v[k], a[k])
    mujoco.mj_forward(sim.model, data)
    assert record.peak_base_deflection > 0.1  # the platform recoils visibly (1 kg arm on 2 kg)
    # the 1 ms steps conserve the common CM to first order in the step
    assert np.linalg.norm(data.subtree_com[0] - start_cm) < 1e-3 * record.peak_base_deflection
    # F on the base = m_platform a_base for the translation (the base rotates little)
    force = np.linalg.norm(record.true_force, axis=1).max()
    assert record.peak_base_acceleration * 2.0 == pytest.approx(force, rel=0.05)


@pytest.mark.parametrize("bad, match", [
    (dict(mount=BaseMount("wobbly")), "wobbly"),
    (dict(mount=BaseMount("compliant", stiffness=(1.0, 1.0, -1.0, 1.0, 1.0, 1.0))), "stiffness"),
    (dict(mount=BaseMount("floating", mass=0.0)), "mass"),
    (dict(controller=EffortController("bang_bang")), "bang_bang"),
    (dict(controller=EffortController(kp=(1.0, 2.0, 3.0))), "kp"),
    (dict(sensor=ForceTorqueSensor(bias=(1.0,))), "bias"),
    (dict(joint_damping=-1.0), "damping"),
    (dict(sensor_state="filtered"), "sensor_state"),
])
def test_bad_simulation_settings_are_refused_by_name(bad, match):
    with pytest.raises(InvalidRequestError, match=match):
        SimulatedArm(robot("two_link"), **bad)
