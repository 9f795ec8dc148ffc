"""The comparison harness: maneuvers from the scenario files, rows, ratios and verdicts, the CLI."""

import numpy as np
import pytest

from peakforce_ros.cli import compare as compare_cli
from peakforce_ros.compare.harness import OURS, ours_over_peer, run_maneuver, target_verdicts
from peakforce_ros.compare.maneuvers import default_maneuvers, maneuvers_from_scenario
from peakforce_ros.scenarios.files import scenario_folder
from peakforce_ros.scenarios.paper import PAPER_Q_GOAL, PAPER_Q_START


def test_scenarios_give_each_maneuver_with_and_without_its_boxes():
    two_link = maneuvers_from_scenario(scenario_folder() / "paper_two_link.yaml")
    assert [m.name for m in two_link] == ["two_link (no box)", "paper_two_link (1 box)"]
    assert [len(m.boxes) for m in two_link] == [0, 1]
    for m in two_link:
        np.testing.assert_allclose(m.q_start, PAPER_Q_START)
        np.testing.assert_allclose(m.q_goal, PAPER_Q_GOAL)
        assert m.duration == 5.0 and m.gravity == (0.0, 0.0, 0.0)
    names = [m.name for m in default_maneuvers()]
    assert "double_pendulum (no box)" in names
    assert any(name.startswith("ur5") for name in names) and any(name.startswith("panda") for name in names)


def test_paper_arm_without_box_beats_min_jerk_and_matches_toppra_on_its_own_path():
    maneuver = maneuvers_from_scenario(scenario_folder() / "paper_two_link.yaml")[0]
    results = run_maneuver(maneuver, methods=(OURS, "min-jerk", "toppra (own path)"))
    by_method = {r.method: r for r in results}
    assert all(r.measurement is not None for r in results), [r.error for r in results]
    ours = by_method[OURS].measurement
    # The CM optimum rest to rest, straight line: m * 4 |c_goal - c_start| / T^2 = 0.2707 N.
    c_start, c_goal = maneuver.robot.cm_position(maneuver.q_start), maneuver.robot.cm_position(maneuver.q_goal)
    optimum = maneuver.robot.total_mass * 4.0 * np.linalg.norm(c_goal - c_start) / maneuver.duration**2
    assert ours.peak_base_force == pytest.approx(optimum, rel=0.01)
    assert ours.collision_free and ours.goal_error < 1e-6
    ratio = ours_over_peer(results)[(maneuver.name, "min-jerk")]
    assert ratio <= 0.75
    # TOPP-RA re-timing the planner's own path finds (about) the same bound: the planner's timing
    # is time-optimal along its path under its peak.
    assert by_method["toppra (own path)"].info["force_bound"] == pytest.approx(ours.peak_base_force, rel=0.01)
    verdicts = target_verdicts(results)
    assert verdicts[0].startswith(f"{maneuver.name}: lowest") and "meets the 25 % target" in verdicts[0]


def test_a_peer_that_hits_a_box_is_not_counted(capsys):
    maneuver = maneuvers_from_scenario(scenario_folder() / "paper_two_link.yaml")[1]
    results = run_maneuver(maneuver, methods=(OURS, "min-jerk"))
    by_method = {r.method: r for r in results}
    assert by_method[OURS].measurement.collision_free
    assert not by_method["min-jerk"].measurement.collision_free
    (verdict,) = target_verdicts(results)
    assert "colliding, not counted: min-jerk" in verdict and "min-jerk (" not in verdict


def test_cli_lists_maneuvers_and_rejects_unknown_ones(capsys):
    assert compare_cli.main(["--list"]) == 0
    listed = capsys.readouterr().out
    assert "two_link (no box)" in listed and "panda_box (1 box)" in listed
    assert compare_cli.main(["--maneuver", "no such maneuver"]) == 2
    assert "unknown maneuver" in capsys.readouterr().err


class _Terminal:
    """A stand-in stderr that says it is a terminal and keeps what is written."""

    def __init__(self):
        self.text = ""

    def isatty(self):
        return True

    def write(self, text):
        self.text += text
        return len(text)

    def flush(self):
        pass


def test_progress_goes_to_stderr_only_when_it_is_a_terminal(capsys, monkeypatch):
    args = ["--maneuver", "two_link (no box)", "--method", "min-jerk"]
    assert compare_cli.main(args) == 0
    captured = capsys.readouterr()
    assert captured.err == ""
    assert "min-jerk" in captured.out and "45." in captured.out  # ours about 46 % below min-jerk
    terminal = _Terminal()
    monkeypatch.setattr("sys.stderr", terminal)
    assert compare_cli.main(args) == 0
    assert "two_link (no box): peakforce" in terminal.text and "/2 [" in terminal.text


def test_a_peer_that_failed_is_named_in_the_verdicts_not_left_out():
    # TOPP-RA's search on its force bound can fail to match the duration (with gravity near the
    # arm's weight, for instance): its row has no measurement, and a verdict of "lowest" must not
    # read as if ours had beaten it.
    from peakforce_ros.compare.harness import MethodResult
    from peakforce_ros.compare.physics import PhysicsMeasurement, physics_verdicts

    maneuver = maneuvers_from_scenario(scenario_folder() / "paper_two_link.yaml")[0]
    results = run_maneuver(maneuver, methods=(OURS, "min-jerk"))
    error = "InfeasibleError: TOPP-RA did not match the duration 5 s: closest 2.98 s at force bound 9.81 N"
    results.append(MethodResult(maneuver.name, "toppra", None, float("nan"), error))
    (verdict,) = target_verdicts(results)
    assert verdict.startswith(f"{maneuver.name}: lowest of the methods that gave a motion")
    assert f"FAILED, not compared: toppra ({error})" in verdict
    physics = {(maneuver.name, r.method): PhysicsMeasurement(r.measurement.peak_base_force, 1e-5, 1e-6, 0.01)
               for r in results if r.measurement is not None}
    (line,) = physics_verdicts(results, physics, OURS)
    assert line.endswith("not compared: toppra")


@pytest.mark.parametrize("option, value, words", [("--output-rate-hz", "-5", "--output-rate-hz (Hz) must be finite and >= 1, got '-5'"),
                                                  ("--output-rate-hz", "nan", "got 'nan'"),
                                                  ("--jerk-limit", "0", "--jerk-limit (m/s^3) must be finite and > 0, got '0'"),
                                                  ("--jerk-limit", "stiff", "must be a number, got 'stiff'")])
def test_cli_refuses_a_bad_rate_or_jerk_limit_before_planning(capsys, option, value, words):
    with pytest.raises(SystemExit) as exit_info:
        compare_cli.main(["--maneuver", "two_link (no box)", option, value])
    assert exit_info.value.code == 2
    captured = capsys.readouterr()
    assert words in captured.err and captured.out == ""
