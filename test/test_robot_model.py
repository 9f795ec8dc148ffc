"""Robot loading, CM coordinates, joint-vector validation, obstacle validation, base wrench (RNEA)."""

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from peakforce_ros.errors import InvalidGoalError, InvalidObstacleError, InvalidRequestError, InvalidStartError
from peakforce_ros.robot import CollisionChecker, ObstacleBox, RobotModel, base_wrench, quintic_resample
from peakforce_ros.robot.interpolation import quintic_rate_bounds

from shipped_robots import shipped_panda

Q_START = np.array([0.2389, -2.2374])
Q_GOAL = np.array([0.5641, -0.9799])


@pytest.fixture(scope="module")
def two_link():
    return RobotModel.paper_two_link()


@pytest.fixture(scope="module")
def ur5():
    return RobotModel.from_example_robot_data("ur5")


@pytest.fixture(scope="module")
def panda():
    return shipped_panda()


def test_two_link_cm_matches_the_paper(two_link):
    assert two_link.cm_dim == 2
    assert two_link.total_mass == pytest.approx(1.0)
    assert two_link.joint_names == ["joint1", "joint2"]
    assert two_link.base_frame == "base_link"
    np.testing.assert_allclose(two_link.cm_position(Q_START), [2.5, -0.2], atol=1e-3)
    np.testing.assert_allclose(two_link.cm_position(Q_GOAL), [3.45, 1.2], atol=1e-3)
    q = np.array([0.7, -1.1])
    expected = 3 * np.array([np.cos(q[0]), np.sin(q[0])]) + np.array([np.cos(q.sum()), np.sin(q.sum())])
    np.testing.assert_allclose(two_link.cm_position(q), expected, atol=1e-12)


def test_double_pendulum_is_planar_in_its_joint_plane():
    robot = RobotModel.from_example_robot_data("double_pendulum")
    assert robot.cm_dim == 2
    np.testing.assert_allclose(robot.plane_normal, [1.0, 0.0, 0.0])
    # CM coordinates are the base y and z components.
    q = np.array([0.3, -0.4])
    np.testing.assert_allclose(robot.cm_position(q), robot.cm_position_3d(q)[1:], atol=1e-12)
    # limits lower == upper == 0 in its URDF mean unlimited
    assert np.all(np.isinf(robot.lower_limits)) and np.all(np.isinf(robot.upper_limits))


def test_no_joint_is_locked_unless_named():
    """Locking is explicit: the Panda loaded without locked_joints plans all nine joints, fingers
    included; an unknown joint name is refused with the name."""
    free = RobotModel.from_example_robot_data("panda")
    assert free.locked_joint_names == [] and len(free.joint_names) == 9
    assert {"panda_finger_joint1", "panda_finger_joint2"} <= set(free.joint_names)
    with pytest.raises(InvalidRequestError, match="cannot lock joint 'gripper'"):
        RobotModel.from_example_robot_data("panda", locked_joints=["gripper"])
    # a goal for the seven arm joints (MoveIt's panda_arm group) says which joints lack and how to hold them
    arm = [n for n in free.joint_names if "finger" not in n]
    with pytest.raises(InvalidGoalError, match=r"missing joints \['panda_finger_joint1', 'panda_finger_joint2'\].*locked_joints"):
        free.joint_vector(arm, np.zeros(len(arm)), role="goal")


def test_spatial_arms_and_panda_fingers_locked(ur5, panda):
    assert ur5.cm_dim == 3 and len(ur5.joint_names) == 6
    assert panda.cm_dim == 3
    assert panda.joint_names == [f"panda_joint{i}" for i in range(1, 8)]
    assert set(panda.locked_joint_names) == {"panda_finger_joint1", "panda_finger_joint2"}
    # moving-link mass excludes the fixed base link
    assert ur5.total_mass == pytest.approx(16.9939, rel=1e-6)


def test_from_urdf_string_equals_file(two_link):
    with open(Path(__file__).resolve().parents[1] / "config" / "urdf" / "two_link.urdf") as handle:
        robot = RobotModel.from_urdf_string(handle.read())
    np.testing.assert_allclose(robot.cm_position(Q_GOAL), two_link.cm_position(Q_GOAL))
    assert robot.collision_model.ngeoms == two_link.collision_model.ngeoms == 2


def test_joint_vector_orders_by_joint_names(two_link):
    q = two_link.joint_vector(["joint2", "joint1"], [-1.0, 0.5], [0.0, 0.0])
    np.testing.assert_array_equal(q, [0.5, -1.0])


@pytest.mark.parametrize(
    "names, positions, velocities, fragment",
    [
        (["joint1", "jointX"], [0.0, 0.0], [], "jointX"),
        (["joint1"], [0.0], [], "missing"),
        (["joint1", "joint1", "joint2"], [0.0, 0.0, 0.0], [], "more than once"),
        (["joint1", "joint2"], [0.0], [], "positions"),
        (["joint1", "joint2"], [0.0, np.nan], [], "not finite"),
        (["joint1", "joint2"], [0.0, 3.5], [], "[-3.14159, 3.14159]: 3.5"),
        (["joint1", "joint2"], [0.0, 0.0], [0.0, 0.1], "velocity"),
        (["joint1", "joint2"], [0.0, 0.0], [0.0], "velocities"),
    ],
)
def test_joint_vector_rejects_bad_input(two_link, names, positions, velocities, fragment):
    with pytest.raises(InvalidStartError, match=None) as info:
        two_link.joint_vector(names, positions, velocities, role="start")
    assert fragment in str(info.value)
    with pytest.raises(InvalidGoalError):
        two_link.joint_vector(names, positions, velocities, role="goal")


def test_panda_accepts_locked_finger_names(panda):
    names = panda.joint_names + ["panda_finger_joint1"]
    q = panda.joint_vector(names, [0.0, 0.0, 0.0, -1.5, 0.0, 1.5, 0.0, 0.02])
    assert q.shape == (7,)


@pytest.mark.parametrize(
    "box, fragment",
    [
        (ObstacleBox("a", (1, 0, 0), size=(1, 0, 1)), "size"),
        (ObstacleBox("a", (1, 0, 0), size=(1, np.inf, 1)), "size"),
        (ObstacleBox("a", (1, 0, 0), quaternion=(0, 0, 0, 0)), "unit length"),
        (ObstacleBox("a", (1, 0, 0), quaternion=(0, 0, 0.1, 1)), "unit length"),
        (ObstacleBox("a", (1, 0, np.nan)), "center"),
        (ObstacleBox("a", (1, 0, 0), frame="map"), "unknown frame 'map'"),
    ],
)
def test_obstacle_box_validation(two_link, box, fragment):
    with pytest.raises(InvalidObstacleError) as info:
        box.validated(two_link)
    assert fragment in str(info.value)


def test_collision_margin_is_a_distance(two_link):
    # link1 lies along +x (radius 0.05 m); the box top is 0.1 m below the axis: clearance 0.05 m
    box = ObstacleBox("b", (2.0, -0.6, 0.0), size=(1.0, 1.0, 1.0)).validated(two_link)
    assert not CollisionChecker(two_link, [box], 0.045).in_collision(np.zeros(2))
    assert CollisionChecker(two_link, [box], 0.055).in_collision(np.zeros(2))
    rotated = ObstacleBox("r", (2.0, -0.6, 0.0), quaternion=(0, 0, np.sin(np.pi / 8), np.cos(np.pi / 8)),
                          size=(1.0, 1.0, 1.0)).validated(two_link)
    # rotated by 45 deg the corner rises to -0.6 + 0.707 = 0.107 > 0: it meets the link
    assert CollisionChecker(two_link, [rotated], 0.0).in_collision(np.zeros(2))


@pytest.mark.parametrize("name", ["two_link", "ur5", "panda"])
def test_base_wrench_is_minus_mass_times_cm_acceleration(name, two_link, ur5, panda):
    robot = {"two_link": two_link, "ur5": ur5, "panda": panda}[name]
    rng = np.random.default_rng(1)
    q = rng.uniform(-1, 1, (4, robot.nq))
    q = np.clip(q, robot.lower_limits, robot.upper_limits)
    qd, qdd = rng.normal(size=(2, 4, robot.nq))
    gravity = np.array([0.0, 0.0, -9.81])
    zero_g = base_wrench(robot, np.arange(4.0), q, qd, qdd)
    with_g = base_wrench(robot, np.arange(4.0), q, qd, qdd, gravity)
    model = robot.model.copy()
    model.gravity = pin.Motion(np.r_[gravity, 0, 0, 0])
    data = model.createData()
    for k in range(4):
        pin.centerOfMass(robot.model, robot.data, q[k], qd[k], qdd[k])
        np.testing.assert_allclose(zero_g.force[k], -robot.total_mass * robot.data.acom[0], atol=1e-9)
        np.testing.assert_allclose(with_g.force[k], -robot.total_mass * (robot.data.acom[0] - gravity), atol=1e-9)
        # the torque with gravity agrees with Pinocchio's own gravity handling
        pin.rnea(model, data, q[k], qd[k], qdd[k])
        total = sum((data.liMi[j].act(data.f[j]) for j in robot.root_joints), pin.Force.Zero())
        np.testing.assert_allclose(with_g.torque[k], -total.angular, atol=1e-9)
    assert with_g.frame == robot.base_frame
    # the force magnitudes alone, as the peak search evaluates them, are the wrench's
    from peakforce_ros.robot.wrench import base_force_norms
    np.testing.assert_array_equal(base_force_norms(robot, q, qd, qdd), zero_g.force_norm)
    np.testing.assert_allclose(base_force_norms(robot, q, qd, qdd, gravity), with_g.force_norm, rtol=1e-15)


@pytest.mark.parametrize("name", ["two_link", "ur5", "panda"])
def test_batched_cm_jacobians_and_drifts_equal_the_per_configuration_ones(name, two_link, ur5, panda):
    robot = {"two_link": two_link, "ur5": ur5, "panda": panda}[name]
    rng = np.random.default_rng(4)
    qs = rng.uniform(np.maximum(robot.lower_limits, -3.0), np.minimum(robot.upper_limits, 3.0), size=(5, robot.nq))
    qds = rng.normal(size=(5, robot.nq))
    com, jac = robot.cm_jacobians(qs)
    drift = robot.cm_drifts(qs, qds)
    assert com.shape == (5, robot.cm_dim) and jac.shape == (5, robot.cm_dim, robot.nq) and drift.shape == (5, robot.cm_dim)
    for k in range(5):
        expected_com, expected_jac = robot.cm_jacobian(qs[k])
        np.testing.assert_allclose(com[k], expected_com, rtol=0, atol=1e-14)
        np.testing.assert_allclose(jac[k], expected_jac, rtol=0, atol=1e-14)
        np.testing.assert_allclose(drift[k], robot.cm_drift(qs[k], qds[k]), rtol=0, atol=1e-13)
        np.testing.assert_allclose(com[k], robot.cm_position(qs[k]), rtol=0, atol=1e-14)


@pytest.mark.parametrize("name", ["ur5", "panda"])
def test_cm_null_space_projector_is_the_pseudo_inverse_one(name, ur5, panda):
    from peakforce_ros.robot.repair import _cm_null_space_projector

    robot = {"ur5": ur5, "panda": panda}[name]
    rng = np.random.default_rng(11)
    for q in rng.uniform(np.maximum(robot.lower_limits, -3.0), np.minimum(robot.upper_limits, 3.0), size=(5, robot.nq)):
        _, jac = robot.cm_jacobian(q)
        projector = _cm_null_space_projector(robot, q)
        np.testing.assert_allclose(projector, np.eye(robot.nq) - np.linalg.pinv(jac) @ jac, rtol=0, atol=1e-12)
        np.testing.assert_allclose(jac @ projector, 0.0, atol=1e-12)  # moves that leave the CM where it is


def test_quintic_resample_reproduces_a_quintic():
    t = np.array([0.0, 0.13, 0.4, 0.41, 1.0])
    coeffs = np.array([1.0, 2.0, -1.0, 3.0, -1.0, 0.5])
    poly = np.polynomial.Polynomial(coeffs)
    t_new, q, qd, qdd = quintic_resample(t, poly(t), poly.deriv(1)(t), poly.deriv(2)(t), 1000.0)
    assert len(t_new) == 1001 and t_new[-1] == 1.0
    np.testing.assert_allclose(q[:, 0], poly(t_new), atol=1e-12)
    np.testing.assert_allclose(qd[:, 0], poly.deriv(1)(t_new), atol=1e-10)
    np.testing.assert_allclose(qdd[:, 0], poly.deriv(2)(t_new), atol=1e-8)


def test_quintic_at_gives_each_sample_itself_and_the_quintic_between():
    from peakforce_ros.robot.interpolation import quintic_at

    rng = np.random.default_rng(5)
    t = np.cumsum(rng.uniform(0.005, 0.01, 30))
    q, qd, qdd = rng.normal(size=(3, 30, 2))  # samples of no one smooth motion: each segment its own quintic
    _, *at = quintic_at(t, q, qd, qdd, t[::-1])
    for value, sample in zip(at, (q, qd, qdd)):
        np.testing.assert_allclose(value[1:], sample[-2::-1], rtol=1e-12, atol=1e-15)  # as the start of its segment
        # the last one as the end of the last segment, to rounding (acceleration: eps / h^2 of the coefficients)
        np.testing.assert_allclose(value[0], sample[-1], rtol=1e-7)
    t_uniform, *uniform = quintic_resample(t, q, qd, qdd, 1000.0)
    for a, b in zip(quintic_at(t, q, qd, qdd, t_uniform)[1:], uniform):
        np.testing.assert_array_equal(a, b)


def test_quintic_rate_bounds_hold_between_the_samples_and_are_exact_on_a_smooth_motion():
    rng = np.random.default_rng(3)
    t = np.cumsum(rng.uniform(0.01, 0.1, 40))
    q, qd, qdd = rng.normal(size=(3, 40, 3))
    _, _, v, a = quintic_resample(t, q, qd, qdd, 1e5)
    velocity, acceleration = quintic_rate_bounds(t, q, qd, qdd)
    assert np.all(velocity >= np.abs(v).max(axis=0)) and np.all(acceleration >= np.abs(a).max(axis=0))
    # samples of a smooth motion: the bounds are its peaks to the sampling's accuracy
    t = np.linspace(0.0, 3.0, 301)
    w = 2.0 * np.pi / 3.0
    velocity, acceleration = quintic_rate_bounds(t, np.sin(w * t), w * np.cos(w * t), -w * w * np.sin(w * t))
    assert velocity[0] == pytest.approx(w, rel=1e-4) and acceleration[0] == pytest.approx(w * w, rel=1e-3)


@pytest.mark.parametrize("name", ["two_link", "ur5", "panda"])
def test_sweep_radii_bound_the_motion_of_every_collision_geometry(name, two_link, ur5, panda):
    from peakforce_ros.robot.obstacles import geometry_sweep_radii, sweep_radii

    robot = {"two_link": two_link, "ur5": ur5, "panda": panda}[name]
    radii = sweep_radii(robot)
    per_geometry = geometry_sweep_radii(robot)
    assert per_geometry.shape == (len(robot.collision_model.geometryObjects), robot.nq)
    np.testing.assert_array_equal(per_geometry.max(axis=0), radii)
    model = robot.model
    geometry = robot.collision_model
    data, geometry_data = model.createData(), geometry.createData()
    rng = np.random.default_rng(7)
    lower = np.where(np.isfinite(robot.lower_limits), robot.lower_limits, -np.pi)
    upper = np.where(np.isfinite(robot.upper_limits), robot.upper_limits, np.pi)
    corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], dtype=float)

    def points(q):
        pin.updateGeometryPlacements(model, data, geometry, geometry_data, q)
        out = []
        for index, geom in enumerate(geometry.geometryObjects):
            shape = geom.geometry
            shape.computeLocalAABB()
            local = np.array(shape.aabb_local.center()) + corners * 0.5 * (
                np.array(shape.aabb_local.max_) - np.array(shape.aabb_local.min_))
            placement = geometry_data.oMg[index]
            out.append(local @ np.array(placement.rotation).T + np.array(placement.translation))
        return np.array(out)  # (geometries, corners, 3)

    tight = 0
    for _ in range(20):
        q1 = rng.uniform(lower, upper)
        q2 = np.clip(q1 + rng.normal(0.0, 0.05, robot.nq), lower, upper)
        moved = np.linalg.norm(points(q2) - points(q1), axis=2).max(axis=1)  # per geometry
        assert moved.max() <= radii @ np.abs(q2 - q1) + 1e-12
        bounds = per_geometry @ np.abs(q2 - q1)
        assert np.all(moved <= bounds + 1e-12)
        tight += int(np.any(bounds < radii @ np.abs(q2 - q1) - 1e-9))
    assert tight > 0  # the geometries' own bounds are tighter than the robot's for some geometry


def _brute_force_run(checker, q_fine):
    """(first, last) 1 kHz sample of the first colliding run, each sample checked, or None."""
    first = checker.first_collision(q_fine)
    if first < 0:
        return None
    last = first
    while last + 1 < len(q_fine) and checker.in_collision(q_fine[last + 1]):
        last += 1
    return first, last


def _check_runs_against_brute_force(robot, trajectory, boxes, margin=0.01):
    """The certified check's first colliding run against a check of every 1 kHz sample, per box set;
    returns the verdicts (True: clear)."""
    t_fine, q_fine, _, _ = quintic_resample(trajectory.t, trajectory.positions, trajectory.velocities,
                                            trajectory.accelerations, 1000.0)
    verdicts = []
    for box in boxes:
        checker = CollisionChecker(robot, [box.validated(robot)], margin)
        run = checker.motion_collision_run(trajectory.t, trajectory.positions, trajectory.velocities,
                                           trajectory.accelerations, 1000.0)
        brute = _brute_force_run(CollisionChecker(robot, [box.validated(robot)], margin), q_fine)
        assert (run is None) == (brute is None)
        if run is not None:
            assert (run[2], run[3]) == brute  # the same first and last colliding 1 kHz samples
        verdicts.append(run is None)
    return verdicts


def test_certified_motion_check_agrees_with_a_brute_force_1khz_check(two_link):
    from peakforce_ros.robot import plan_maneuver

    result = plan_maneuver(two_link, Q_START, Q_GOAL, 5.0)
    # table tops from well below the sweep to into it
    boxes = [ObstacleBox("t", (7.6, height - 1.0, 0.0), size=(2.8, 2.0, 1.0)) for height in np.linspace(-1.2, 0.2, 15)]
    verdicts = _check_runs_against_brute_force(two_link, result.trajectory, boxes)
    assert any(verdicts) and not all(verdicts)


def test_certified_motion_check_of_a_mesh_robot_agrees_with_a_brute_force_1khz_check(ur5):
    """UR5 (mesh collision geometry): posts moved across its swing, the first colliding run's ends as
    a check of every 1 kHz sample finds them (contact runs are skipped by their contacts' depth)."""
    from peakforce_ros.robot import plan_maneuver

    start, goal = np.array([0.0, -1.2, 1.4, -1.7, -1.57, 0.0]), np.array([1.5, -1.0, 1.0, -1.5, -1.57, 0.0])
    result = plan_maneuver(ur5, start, goal, 3.0)
    boxes = [ObstacleBox("post", (0.36 + dx, 0.33 + dy, 0.2), size=(0.15, 0.15, 0.3))
             for dx, dy in ((0.0, 0.0), (0.05, -0.03), (-0.08, 0.04), (0.15, 0.1), (-0.2, -0.25), (0.3, 0.3))]
    verdicts = _check_runs_against_brute_force(ur5, result.trajectory, boxes)
    assert not all(verdicts)


def test_robot_description_with_package_meshes_loads(ur5):
    from example_robot_data.robots_loader import UR5Loader

    with open(UR5Loader().df_path) as handle:
        robot = RobotModel.from_urdf_string(handle.read())
    assert robot.joint_names == ur5.joint_names
    assert robot.collision_model.ngeoms == ur5.collision_model.ngeoms
    q = np.array([0.3, -1.0, 1.2, -1.5, -1.57, 0.2])
    np.testing.assert_allclose(robot.cm_position(q), ur5.cm_position(q), atol=1e-12)


def test_bad_urdf_is_an_invalid_request():
    from peakforce_ros.errors import InvalidRequestError

    with pytest.raises(InvalidRequestError, match="URDF"):
        RobotModel.from_urdf_string("<robot name='x'><link name='a'/>")


def test_the_planar_mapping_is_made_once_per_robot_and_equals_a_new_one(two_link):
    """make_cm_mapping keeps one TwoJointPlanarMapping per robot (no state besides the robot's constants):
    the kept one has a new one's constants and maps a CM path to the same joints, bit for bit."""
    from peakforce_ros.robot.cm_mapping import TwoJointPlanarMapping, make_cm_mapping

    kept = make_cm_mapping(two_link)
    assert make_cm_mapping(two_link) is kept
    new = TwoJointPlanarMapping(two_link)
    for name in ("o1", "u", "w"):
        np.testing.assert_array_equal(getattr(kept, name), getattr(new, name))
    assert (kept.s1, kept.s2, kept.beta, kept.nu, kept.nw) == (new.s1, new.s2, new.beta, new.nu, new.nw)
    t = np.linspace(0.0, 1.0, 11)
    s = 3 * t**2 - 2 * t**3
    c = two_link.cm_position(Q_START)[None, :] + s[:, None] * (two_link.cm_position(Q_GOAL) - two_link.cm_position(Q_START))[None, :]
    cd, cdd = np.gradient(c, t, axis=0), np.zeros_like(c)
    branch = kept.check_branches(Q_START, Q_GOAL)
    for a, b in zip(kept.joint_trajectory(t, c, cd, cdd, Q_START, Q_GOAL, branch),
                    new.joint_trajectory(t, c, cd, cdd, Q_START, Q_GOAL, branch)):
        np.testing.assert_array_equal(a, b)


def test_redundant_projections_meet_the_cm_and_return_the_jacobians_where_they_stop(ur5, monkeypatch):
    """RedundantMapping: the single projection lands on the target CM (within CM_TOLERANCE) next to where
    a run to full convergence lands; the batched one returns, per sample, the CM error, CM and CM Jacobian
    of the configuration it returns (the joint velocities and accelerations are corrected with them)."""
    from peakforce_ros.robot import cm_mapping
    from peakforce_ros.robot.cm_mapping import CM_TOLERANCE, RedundantMapping

    mapping = RedundantMapping(ur5)
    q0 = np.array([0.3, -1.2, 1.4, -1.5, -1.4, 0.2])
    rng = np.random.default_rng(3)
    cases = [(q0 + rng.normal(scale=0.05, size=6), ur5.cm_position(q0 + rng.normal(scale=0.05, size=6)))
             for _ in range(10)]
    projected = [mapping.project(target, q_seed, q_seed) for q_seed, target in cases]
    monkeypatch.setattr(cm_mapping, "PROJECTION_SETTLED_STEP", 0.0)
    for (q_seed, target), (q, error) in zip(cases, projected):
        assert error <= CM_TOLERANCE
        assert np.linalg.norm(ur5.cm_position(q) - target) <= CM_TOLERANCE
        tight, _ = mapping.project(target, q_seed, q_seed, tolerance=0.0)  # all its iterations
        assert np.abs(q - tight).max() <= 1e-9
    s = np.linspace(0.0, 1.0, 40)[:, None]
    q_ref = q0[None, :] + s * np.array([0.4, 0.2, -0.3, 0.1, 0.3, -0.2])[None, :]
    c = np.array([ur5.cm_position(q) for q in q_ref + 0.01 * np.sin(7 * s)])
    q, errors, com, jac = mapping._project_all(c, q_ref)
    expected_com, expected_jac = ur5.cm_jacobians(q)
    np.testing.assert_allclose(jac, expected_jac, rtol=0, atol=1e-15)
    np.testing.assert_allclose(com, expected_com, rtol=0, atol=1e-15)
    np.testing.assert_allclose(errors, np.linalg.norm(c - expected_com, axis=1), rtol=0, atol=1e-15)
    assert errors.max() <= CM_TOLERANCE
