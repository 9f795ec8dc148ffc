"""peakforce-bench-physics's random-maneuver section: the checker's verdict rule, and one scene per row."""

import pytest

from peakforce_ros.bench.physics import checker_tolerances, format_random_rows, random_sensor_agreement, sensor_verdict
from peakforce_ros.robot.sensor_check import SensorComparison


def comparison(measured_peak, rms):
    return SensorComparison(planned_peak_force=1.0, measured_peak_force=measured_peak, peak_error=0.0, rms_error=rms,
                            shift=0.0, coverage=1.0, samples=100)


@pytest.mark.parametrize("measured, rms, verdict", [
    (1.019, 0.049, "OK"), (1.021, 0.0, "WARN"), (0.98, 0.051, "WARN"), (1.11, 0.0, "ERROR"), (1.0, 0.151, "ERROR"),
])
def test_sensor_verdict_follows_the_checker_defaults(measured, rms, verdict):
    tolerances = checker_tolerances()
    assert (tolerances["sensor_warn_tolerance"], tolerances["sensor_error_tolerance"],
            tolerances["sensor_rms_tolerance"]) == (0.02, 0.1, 0.05)
    assert sensor_verdict(comparison(measured, rms), tolerances) == verdict


def test_one_random_scene_per_row_is_confirmed_by_the_sensor():
    rows = random_sensor_agreement(1, 1)
    assert [(r["robot"], r["boxes"], r["state"]) for r in rows] == [
        (robot, boxes, state) for robot in ("ur5", "panda") for boxes in ("0", "1-3") for state in ("motion", "integrator")]
    for row in rows:
        assert row["planned"] + row["refused"] == 1
        if row["state"] == "motion":
            assert row["verdicts_of_passed"]["WARN"] + row["verdicts_of_passed"]["ERROR"] == 0
            assert row["simulation_max"] < 1e-3
    assert len(format_random_rows(rows)) == 2 + len(rows)
