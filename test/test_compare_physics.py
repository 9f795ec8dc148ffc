"""The comparison's physics columns: every method's motion tracked by the MuJoCo arm on three mounts."""

import numpy as np
import pytest

from peakforce_ros.compare.harness import OURS, run_maneuver
from peakforce_ros.compare.maneuvers import double_pendulum
from peakforce_ros.compare.physics import COMPLIANT_MOUNT, measure_physics, physics_rows, physics_verdicts


@pytest.fixture(scope="module")
def measured():
    maneuver = double_pendulum()
    results = run_maneuver(maneuver, methods=(OURS, "min-jerk"))
    physics = {(r.maneuver, r.method): measure_physics(maneuver, r.trajectory, keep_records=True) for r in results}
    return maneuver, results, physics


def test_sensor_peak_on_the_fixed_mount_agrees_with_the_kinematic_yardstick(measured):
    _, results, physics = measured
    for r in results:
        assert physics[(r.maneuver, r.method)].sensor_peak_force == pytest.approx(r.measurement.peak_base_force, rel=0.01)


def test_compliant_mount_deflects_by_the_force_over_the_stiffness_and_rings_after(measured):
    _, results, physics = measured
    for r in results:
        p = physics[(r.maneuver, r.method)]
        quasi_static = p.sensor_peak_force / COMPLIANT_MOUNT.stiffness[0]
        # at least the static deflection under the peak force, at most three times it (a force reversal)
        assert 0.5 * quasi_static < p.peak_deflection < 3.5 * quasi_static
        record = p.records["compliant"]
        assert record.t[-1] == pytest.approx(record.motion_end + 2.0, abs=2e-3)
        assert 0.0 < p.residual_vibration < p.peak_deflection


def test_floating_platform_accelerates_with_the_force_it_feels(measured):
    _, results, physics = measured
    for r in results:
        p = physics[(r.maneuver, r.method)]
        free = p.records["floating"]
        assert p.peak_platform_acceleration == pytest.approx(np.linalg.norm(free.base_linear_acceleration, axis=1).max())
        assert p.peak_platform_acceleration > 0.0


def test_rows_and_verdicts_name_every_method(measured):
    maneuver, results, physics = measured
    header, rows = physics_rows(results, physics, OURS)
    assert [row[1] for row in rows] == [OURS, "min-jerk"]
    assert len(header) == len(rows[0])
    ratio = float(rows[1][3])
    assert ratio == pytest.approx(physics[(maneuver.name, OURS)].sensor_peak_force
                                  / physics[(maneuver.name, "min-jerk")].sensor_peak_force, rel=1e-3)
    lines = physics_verdicts(results, physics, OURS)
    assert len(lines) == 1 and lines[0].startswith(maneuver.name) and "fixed mount, sensor peak lowest" in lines[0]
