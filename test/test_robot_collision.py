"""The certified motion check (block certification from coal's distance lower bounds) finds exactly
the contacts a check of every 1 kHz sample finds, on the spatial arms with boxes and self-collision."""

import numpy as np
import pinocchio as pin
import pytest

from peakforce_ros.robot import CollisionChecker, ObstacleBox, RobotModel, quintic_resample

from shipped_robots import shipped_panda


_ARMS = {}


def _arm(name):
    """The UR5 (example-robot-data) or the shipped Panda, loaded once per test run."""
    if name not in _ARMS:
        _ARMS[name] = RobotModel.from_example_robot_data("ur5") if name == "ur5" else shipped_panda()
    return _ARMS[name]


def _min_jerk_motion(q0, q1, duration, rate_hz=100.0):
    """Samples (t, q, qd, qdd) of the min-jerk joint line from q0 to q1 (rest to rest)."""
    t = np.linspace(0.0, duration, int(round(duration * rate_hz)) + 1)
    s = t / duration
    shape = 10 * s**3 - 15 * s**4 + 6 * s**5
    rate = (30 * s**2 - 60 * s**3 + 30 * s**4) / duration
    accel = (60 * s - 180 * s**2 + 120 * s**3) / duration**2
    dq = q1 - q0
    return t, q0 + shape[:, None] * dq, rate[:, None] * dq, accel[:, None] * dq


def _dense_run(checker, q_fine):
    """(first, last) of the first colliding run found by checking every fine sample, or None."""
    hits = np.array([checker.in_collision(q) for q in q_fine])
    if not hits.any():
        return None
    first = int(np.argmax(hits))
    last = first
    while last + 1 < len(hits) and hits[last + 1]:
        last += 1
    return first, last


def _scenes(robot, count, seed):
    """Random motions of ``robot`` with one box near the arm's links in the middle of the motion
    (its centre 8 to 30 cm from a joint), clear at both ends where possible."""
    rng = np.random.default_rng(seed)
    lower, upper = robot.model.lowerPositionLimit, robot.model.upperPositionLimit
    itself = CollisionChecker(robot, [], 0.0)
    data = robot.model.createData()
    scenes = []
    while len(scenes) < count:
        q0 = rng.uniform(lower, upper)
        q1 = np.clip(q0 + rng.uniform(-1.0, 1.0, robot.nq), lower, upper)
        if itself.in_collision(q0) or itself.in_collision(q1):
            continue
        q_mid = 0.5 * (q0 + q1)
        pin.framesForwardKinematics(robot.model, data, q_mid)
        joint = int(rng.integers(2, robot.model.njoints))
        direction = rng.normal(size=3)
        direction /= np.linalg.norm(direction)
        center = data.oMi[joint].translation + direction * rng.uniform(0.08, 0.3)
        box = ObstacleBox(f"b{len(scenes)}", tuple(center), size=(0.1, 0.1, 0.1)).validated(robot)
        scenes.append((q0, q1, box))
    return scenes


@pytest.mark.parametrize("name", ["ur5", "panda"])
def test_certified_motion_check_finds_the_contacts_of_a_check_of_every_sample(name):
    robot = _arm(name)
    verdicts = []
    for q0, q1, box in _scenes(robot, 8, seed=3):
        t, q, qd, qdd = _min_jerk_motion(q0, q1, 1.0)
        checker = CollisionChecker(robot, [box], 0.01)
        run = checker.motion_collision_run(t, q, qd, qdd, 1000.0)
        _, q_fine, _, _ = quintic_resample(t, q, qd, qdd, 1000.0)
        dense = _dense_run(CollisionChecker(robot, [box], 0.01), q_fine)
        assert (None if run is None else (run[2], run[3])) == dense
        span = CollisionChecker(robot, [box], 0.01).first_collision_span(t, q, qd, qdd, 1000.0)
        if run is not None:
            np.testing.assert_array_equal(run[1], q_fine)
            middle = (run[2] + run[3]) // 2
            assert span[:2] == (run[0][run[2]], run[0][run[3]])
            np.testing.assert_array_equal(span[2], q_fine[middle])  # the same numbers, computed for one sample
        else:
            assert span is None
        verdicts.append(run is None)
    assert any(verdicts) and not all(verdicts)  # clear motions and colliding ones


def test_certified_motion_check_follows_a_self_collision_run():
    """A motion that folds the UR5 into itself and out again: the same run as a dense check."""
    clear = np.array([0.3, -1.0, 1.2, -1.5, -1.57, 0.2])
    folded = np.array([0.131234, -2.30196, 2.698879, 0.399815, -2.76411, 1.526836])
    ur5 = _arm("ur5")
    checker = CollisionChecker(ur5, [], 0.01)
    t, q, qd, qdd = _min_jerk_motion(clear, folded, 1.0)
    back = _min_jerk_motion(folded, clear, 1.0)
    t = np.concatenate([t, 1.0 + back[0][1:]])
    q, qd, qdd = (np.vstack([a, b[1:]]) for a, b in zip((q, qd, qdd), back[1:]))
    run = checker.motion_collision_run(t, q, qd, qdd, 1000.0)
    _, q_fine, _, _ = quintic_resample(t, q, qd, qdd, 1000.0)
    assert run is not None
    assert (run[2], run[3]) == _dense_run(CollisionChecker(ur5, [], 0.01), q_fine)
    assert run[3] < len(q_fine) - 1  # the run ends: the arm unfolds


@pytest.mark.parametrize("name", ["ur5", "panda"])
def test_coal_distance_lower_bound_is_below_the_distance_beyond_the_margin(name):
    """What the block certification relies on: after a clear collision query with security margin m,
    coal's ``distance_lower_bound`` is at most the pair's distance minus m."""
    robot = _arm(name)
    for q0, _, box in _scenes(robot, 6, seed=5):
        for margin in (0.0, 0.01, 0.05):
            checker = CollisionChecker(robot, [box], margin, self_margin=margin)
            geometry, data = checker.geometry, checker.geometry_data
            pin.updateGeometryPlacements(robot.model, checker.model_data, geometry, data, q0)
            for pair in range(len(geometry.collisionPairs)):
                if pin.computeCollision(geometry, data, pair):
                    continue
                bound = data.collisionResults[pair].distance_lower_bound
                distance = pin.computeDistance(geometry, data, pair).min_distance
                assert bound <= distance - margin + 1e-6


@pytest.mark.parametrize("name", ["ur5", "panda"])
def test_hull_distance_lower_bound_is_below_the_mesh_distance_beyond_the_margin(name):
    """What the certification from the links' convex hulls relies on: after a clear hull query with
    the pair's margin m, coal's ``distance_lower_bound`` is at most the meshes' distance minus m."""
    robot = _arm(name)
    for q0, _, box in _scenes(robot, 6, seed=5):
        for margin in (0.0, 0.01, 0.05):
            checker = CollisionChecker(robot, [box], margin, self_margin=margin)
            hulls, hull_data, results = checker._hull_geometry()
            geometry, data = checker.geometry, checker.geometry_data
            pin.updateGeometryPlacements(robot.model, checker.model_data, geometry, data, q0)
            pin.updateGeometryPlacements(robot.model, checker.model_data, hulls, hull_data, q0)
            clear = 0
            for pair in range(len(geometry.collisionPairs)):
                if pin.computeCollision(hulls, hull_data, pair):
                    continue
                clear += 1
                distance = pin.computeDistance(geometry, data, pair).min_distance
                assert results[pair].distance_lower_bound <= distance - margin + 1e-6
            assert clear > 0


@pytest.mark.parametrize("name", ["ur5", "panda"])
def test_in_collision_through_the_broad_phase_is_the_check_of_every_pair(name):
    """The broad phase skips only pairs that cannot be within their margin: near a box and near
    contact with itself, ``in_collision`` says what querying every pair says."""
    robot = _arm(name)
    verdicts = []
    for q0, q1, box in _scenes(robot, 6, seed=11):
        for margin in (0.0, 0.01, 0.05):
            checker = CollisionChecker(robot, [box], margin, self_margin=margin)
            geometry, data = checker.geometry, checker.geometry_data
            for s in np.linspace(0.0, 1.0, 15):
                q = q0 + s * (q1 - q0)
                pin.updateGeometryPlacements(robot.model, checker.model_data, geometry, data, q)
                every_pair = any(pin.computeCollision(geometry, data, pair) for pair in range(len(geometry.collisionPairs)))
                assert checker.in_collision(q) == every_pair
                verdicts.append(every_pair)
    assert any(verdicts) and not all(verdicts)


def test_position_hulls_hold_every_point_of_the_interpolated_motion():
    """The per-segment ranges the certification starts from contain the quintic everywhere."""
    from peakforce_ros.robot.interpolation import quintic_position_hulls

    rng = np.random.default_rng(2)
    t = np.cumsum(np.r_[0.0, rng.uniform(0.005, 0.02, 40)])
    q, qd, qdd = rng.normal(size=(41, 3)), rng.normal(size=(41, 3)), rng.normal(0.0, 50.0, size=(41, 3))
    lower, upper = quintic_position_hulls(t, q, qd, qdd)
    t_fine, q_fine, _, _ = quintic_resample(t, q, qd, qdd, 20000.0)
    segment = np.clip(np.searchsorted(t, t_fine, side="right") - 1, 0, len(t) - 2)
    assert np.all(q_fine >= lower[segment] - 1e-12) and np.all(q_fine <= upper[segment] + 1e-12)
    np.testing.assert_array_less(lower, np.minimum(q[:-1], q[1:]) + 1e-15)  # the ends are inside
    np.testing.assert_array_less(np.maximum(q[:-1], q[1:]) - 1e-15, upper)


def test_quintic_positions_by_segment_are_the_numbers_of_quintic_at():
    """The motion check evaluates the controller's quintic from per-segment coefficients: bit for bit
    the positions quintic_at computes per time, in and outside [t0, tN], for 1 and 7 joints."""
    from peakforce_ros.robot.interpolation import quintic_at, quintic_coefficients, quintic_positions

    rng = np.random.default_rng(4)
    for joints in (1, 7):
        t = np.cumsum(rng.uniform(0.005, 0.02, 41))
        q, qd, qdd = (rng.normal(size=(41, joints)) for _ in range(3))
        t_new = np.concatenate([np.linspace(t[0], t[-1], 997), rng.uniform(t[0] - 0.1, t[-1] + 0.1, 50)])
        segment = np.clip(np.searchsorted(t, t_new, side="right") - 1, 0, len(t) - 2)
        expected = quintic_at(t, q, qd, qdd, t_new, derivatives=False)[1]
        np.testing.assert_array_equal(quintic_positions(quintic_coefficients(t, q, qd, qdd), segment, t_new), expected)


def test_quintic_states_from_the_coefficients_are_the_numbers_of_quintic_at():
    """The re-timing's peak search evaluates the controller's quintic from its coefficients: bit for bit the
    positions, velocities and accelerations quintic_at computes, in and outside [t0, tN], for 1 and 7 joints."""
    from peakforce_ros.robot.interpolation import quintic_at, quintic_coefficients, quintic_states

    rng = np.random.default_rng(5)
    for joints in (1, 7):
        t = np.cumsum(rng.uniform(0.005, 0.02, 41))
        q, qd, qdd = (rng.normal(size=(41, joints)) for _ in range(3))
        t_new = np.concatenate([np.linspace(t[0], t[-1], 997), rng.uniform(t[0] - 0.1, t[-1] + 0.1, 50)])
        expected = quintic_at(t, q, qd, qdd, t_new)[1:]
        for got, want in zip(quintic_states(quintic_coefficients(t, q, qd, qdd), t_new), expected):
            np.testing.assert_array_equal(got, want)


@pytest.mark.parametrize("name", ["ur5", "panda"])
def test_the_hull_screened_test_says_what_in_collision_says(name):
    """The sampling's validity test queries the links' convex hulls first (the meshes only where a hull is
    near): near a box and near contact with itself it gives in_collision's answer, and so does
    first_collision; the widened checker (the shortening's) is made once per extra margin."""
    robot = _arm(name)
    verdicts = []
    for q0, q1, box in _scenes(robot, 6, seed=12):
        for margin in (0.0, 0.01, 0.025):
            checker = CollisionChecker(robot, [box], margin)
            test = checker.collision_test()
            assert checker.collision_test() is test
            qs = q0 + np.linspace(0.0, 1.0, 25)[:, None] * (q1 - q0)
            answers = [checker.in_collision(q) for q in qs]
            assert [bool(test(q)) for q in qs] == answers
            assert checker.first_collision(qs) == (answers.index(True) if any(answers) else -1)
            verdicts.extend(answers)
        widened = checker.widened(0.015)
        assert widened is checker.widened(0.015) and widened.margin == pytest.approx(margin + 0.015)
    assert any(verdicts) and not all(verdicts)
