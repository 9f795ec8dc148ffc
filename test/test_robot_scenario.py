"""Robot scenarios: the shipped files load and plan; peakforce-plan run_robot() output; CLI dispatch; input errors."""

import argparse
import json
from pathlib import Path

import numpy as np
import pytest
import yaml

from peakforce_ros.errors import InvalidRequestError, InvalidStartError
from peakforce_ros.robot import CollisionChecker, quintic_resample
from peakforce_ros.cli.plan import run_robot as run
from peakforce_ros.scenarios.robot import RobotScenario, load_robot, resolve_urdf_path

ROOT = Path(__file__).resolve().parent.parent
SCENARIOS = ROOT / "config" / "scenarios"


def load(name):
    path = SCENARIOS / name
    return yaml.safe_load(path.read_text()), path


def args_for(path, **overrides):
    values = {"scenario": str(path), "method": None, "circle_segments": None, "time_steps": None,
              "via_samples": None, "json": True, "plot": None}
    values.update(overrides)
    return argparse.Namespace(**values)


def test_shipped_robot_scenarios_exist():
    names = {p.name for p in SCENARIOS.glob("*.yaml")}
    assert "paper_two_link.yaml" in names
    assert any("ur5" in n or "panda" in n for n in names)


def test_paper_two_link_scenario_matches_the_paper_setup():
    data, path = load("paper_two_link.yaml")
    scenario = RobotScenario(data, path)
    np.testing.assert_allclose(scenario.robot.cm_position(scenario.q_start), [2.5, -0.2], atol=1e-3)
    np.testing.assert_allclose(scenario.robot.cm_position(scenario.q_goal), [3.45, 1.2], atol=1e-3)
    assert scenario.duration == 5.0 and len(scenario.boxes) == 1


@pytest.mark.parametrize("name", ["paper_two_link.yaml", "ur5_box.yaml", "panda_box.yaml"])
def test_run_json_output(name, capsys):
    data, path = load(name)
    assert run(data, args_for(path)) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["robot"] == data["robot"]
    assert summary["feasible"] is True
    scenario = RobotScenario(data, path)
    assert summary["joint_names"] == scenario.robot.joint_names
    assert summary["gravity"] == [0.0, 0.0, 0.0]
    trajectory = summary["trajectory"]
    n = len(trajectory["t"])
    for key in ("positions", "velocities", "accelerations"):
        assert np.array(trajectory[key]).shape == (n, scenario.robot.nq)
    np.testing.assert_allclose(trajectory["positions"][0], scenario.q_start, atol=1e-6)
    np.testing.assert_allclose(trajectory["positions"][-1], scenario.q_goal, atol=1e-6)
    assert summary["solve_time_s"] >= summary["timings"]["cm_plan_s"] > 0
    assert summary["peak_base_force"] == pytest.approx(summary["peak_force"], rel=0.01)
    # the printed trajectory is collision-free under the controller's interpolation
    t, q, _, _ = quintic_resample(np.array(trajectory["t"]), np.array(trajectory["positions"]),
                                  np.array(trajectory["velocities"]), np.array(trajectory["accelerations"]), 1000.0)
    checker = CollisionChecker(scenario.robot, [b.validated(scenario.robot) for b in scenario.boxes], 0.01)
    assert checker.first_collision(q) == -1


def test_text_output_and_method_override(capsys):
    data, path = load("paper_two_link.yaml")
    assert run(data, args_for(path, json=False, method="lp", circle_segments=3)) == 0
    out = capsys.readouterr().out
    assert "peak base force" in out and "lp" in out


def test_no_plan_is_exit_code_1(capsys):
    # the caller's CM via (so CM-optimal plans only) does not clear the table, and no repair is allowed
    data, path = load("paper_two_link.yaml")
    data = dict(data, maneuver={"max_iterations": 0}, cm_vias=[{"position": [2.9, 0.4]}])
    assert run(data, args_for(path)) == 1
    summary = json.loads(capsys.readouterr().out)
    assert summary["feasible"] is False and summary["error_code"] == "NO_COLLISION_FREE_PLAN"


def test_cli_dispatches_robot_scenarios(capsys):
    cli = pytest.importorskip("peakforce_ros.cli.plan")
    assert cli.main([str(SCENARIOS / "paper_two_link.yaml"), "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["robot"] == {"urdf_path": "config/urdf/two_link.urdf"}


@pytest.mark.parametrize(
    "change, error, fragment",
    [
        ({"robot": {"urdf_path": "config/urdf/missing.urdf"}}, InvalidRequestError, "not found"),
        ({"robot": {"urdf_path": "x", "name": "ur5"}}, InvalidRequestError, "exactly one"),
        ({"colour": "red"}, InvalidRequestError, "colour"),
        ({"start": {"joint1": 0.2}}, InvalidStartError, "missing"),
        ({"start": [0.1, 0.2, 0.3]}, InvalidStartError, "3 positions"),
        ({"boxes": [{"id": "b", "size": [1, 1, 1]}]}, InvalidRequestError, "center"),
        ({"maneuver": {"rate": 5}}, InvalidRequestError, "rate"),
        ({"robot": {"urdf_path": "config/urdf/two_link.urdf", "locked_joints": "joint2"}}, InvalidRequestError, "locked_joints"),
        ({"robot": {"urdf_path": "config/urdf/two_link.urdf", "locked_joints": ["elbow"]}}, InvalidRequestError, "'elbow'"),
        ({"gravity": "down"}, InvalidRequestError, "'gravity' must be a list of 3 numbers (m/s^2, base frame), got 'down'"),
        ({"gravity": [0.0, "g", 0.0]}, InvalidRequestError, "'gravity' must be a list of 3 numbers"),
        ({"boxes": [{"id": "b", "center": 5, "size": [1, 1, 1]}]}, InvalidRequestError, "'center' must be a list of numbers, got 5"),
        ({"boxes": [{"id": "b", "center": [7.6, -1, 0], "size": "big"}]}, InvalidRequestError, "'size' must be a list of numbers, got 'big'"),
        ({"maneuver": "fast"}, InvalidRequestError, "'maneuver' must be a mapping of ManeuverOptions fields, got 'fast'"),
    ],
)
def test_scenario_errors(change, error, fragment):
    data, path = load("paper_two_link.yaml")
    data = dict(data, **change)
    with pytest.raises(error) as info:
        RobotScenario(data, path)
    assert fragment in str(info.value)


def test_panda_scenario_locks_the_fingers_it_names():
    data, path = load("panda_box.yaml")
    scenario = RobotScenario(data, path)
    assert scenario.robot.locked_joint_names == ["panda_finger_joint1", "panda_finger_joint2"]
    assert scenario.robot.joint_names == [f"panda_joint{i}" for i in range(1, 8)]
    unlocked = load_robot({"name": "panda"})
    assert unlocked.locked_joint_names == [] and len(unlocked.joint_names) == 9


def test_urdf_path_resolves_from_the_package_root():
    assert resolve_urdf_path("config/urdf/two_link.urdf", SCENARIOS / "paper_two_link.yaml") == ROOT / "config/urdf/two_link.urdf"


@pytest.mark.parametrize("name, joints", [("two_link", 2), ("ur5", 6), ("panda", 7)])
def test_shipped_robots_are_configured_as_in_their_scenarios(name, joints):
    from peakforce_ros.scenarios.robot import shipped_robot

    robot = shipped_robot(name)
    assert robot.name == name and len(robot.joint_names) == joints
    with pytest.raises(InvalidRequestError, match="'kuka'"):
        shipped_robot("kuka")
