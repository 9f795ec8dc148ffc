"""Figures: the paper scenarios render to valid, non-blank PNG files; the robot figures' geometry
and the checked wrench are what they claim to be."""

from pathlib import Path

import matplotlib.image
import numpy as np
import pytest

from peakforce_ros.robot import interpolated_base_wrench
from peakforce_ros.robot.via_curve import VIA_CURVE_SAMPLES, maneuver_via_curve
from peakforce_ros.viz import cm_figures, robot_figures
from peakforce_ros.cli.plan import main as plan_main
from peakforce_ros.cm_planner import PlannerOptions, plan
from peakforce_ros.scenarios.cm import cm_scenario_from_dict
from peakforce_ros.scenarios.files import load_scenario_file
from peakforce_ros.scenarios.robot import RobotScenario

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = ROOT / "config" / "scenarios"
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
ROBOT_FIGURES = ("via_curve", "control_input", "cm_path", "arm_motion", "joint_angles", "base_wrench")


def assert_valid_png(path):
    """A PNG a person can look at: signature, decodes, sensible pixel size, not blank, file 10-200 KB."""
    path = Path(path)
    assert path.read_bytes()[:8] == PNG_SIGNATURE, f"{path.name} is not a PNG"
    assert 10_000 < path.stat().st_size < 200_000, f"{path.name}: {path.stat().st_size} bytes"
    pixels = matplotlib.image.imread(path)
    height, width = pixels.shape[:2]
    assert 300 <= height <= 1200 and 400 <= width <= 1200, f"{path.name}: {width} x {height} pixels"
    rgb = pixels[..., :3].reshape(-1, 3)
    assert float(rgb.var()) > 1e-3, f"{path.name} is blank"
    # drawn in colour: far more than a handful of distinct colours (lines, text, antialiasing)
    packed = (rgb * 255).round().astype(np.int64) @ np.array([65536, 256, 1])
    assert len(np.unique(packed)) > 50, f"{path.name} has almost no content"


@pytest.fixture(scope="module")
def two_link():
    path = SCENARIOS / "paper_two_link.yaml"
    scenario = RobotScenario(load_scenario_file(path), path)
    options = scenario.options()
    return scenario, options, scenario.plan(options)


@pytest.mark.parametrize("name", ["paper_general", "paper_two_link_cm"])
def test_cm_scenarios_write_valid_pngs(tmp_path, name):
    scenario = cm_scenario_from_dict(load_scenario_file(SCENARIOS / f"{name}.yaml"))
    cm_plan = plan(scenario.problem, scenario.options())
    written = cm_figures.write_cm_figures(cm_plan, scenario.problem, tmp_path, prefix=name)
    assert [p.name for p in written] == [f"{name}_via_curve.png", f"{name}_control_input.png", f"{name}_path.png"]
    for path in written:
        assert_valid_png(path)


def test_cm_problem_without_vias_writes_no_via_curve(tmp_path):
    data = load_scenario_file(SCENARIOS / "paper_general.yaml")
    data.pop("vias")
    scenario = cm_scenario_from_dict(data)
    written = cm_figures.write_cm_figures(plan(scenario.problem, PlannerOptions()), scenario.problem, tmp_path)
    assert [p.name for p in written] == ["cm_control_input.png", "cm_path.png"]


def test_robot_scenario_plot_option_writes_every_figure(tmp_path, capsys):
    assert plan_main([str(SCENARIOS / "paper_two_link.yaml"), "--plot", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    expected = [tmp_path / f"paper_two_link_exact_{kind}.png" for kind in ROBOT_FIGURES]
    assert sorted(tmp_path.glob("*.png")) == sorted(expected)
    for path in expected:
        assert f"wrote {path}" in out
        assert_valid_png(path)


def test_checked_wrench_agrees_with_the_planned_samples(two_link):
    scenario, options, result = two_link
    _, checked = interpolated_base_wrench(scenario.robot, result.trajectory, 1000.0, options.gravity)
    assert checked.t[0] == 0.0 and checked.t[-1] == pytest.approx(result.duration)
    assert np.all(np.diff(checked.t) <= 1e-3 + 1e-12)  # 1 kHz
    # the executed wrench follows the planned samples (within linear-interpolation error of 1 ms)
    planned = result.base_wrench
    for checked_values, planned_values in ((checked.force, planned.force), (checked.torque, planned.torque)):
        interpolated = np.column_stack([np.interp(planned.t, checked.t, checked_values[:, j]) for j in range(3)])
        scale = np.linalg.norm(planned_values, axis=1).max()
        assert np.abs(interpolated - planned_values).max() < 0.02 * scale
    np.testing.assert_allclose(checked.force[[0, -1]], planned.force[[0, -1]], atol=1e-9)
    assert checked.peak_force == pytest.approx(planned.peak_force, rel=1e-3)
    # between samples the executed peak stays at the plan's m M (0.1 % slack for interpolation)
    assert checked.peak_force <= 1.001 * result.cm_plan.peak_force


def test_via_curve_has_its_minimum_at_the_chosen_via_time(two_link):
    scenario, options, result = two_link
    curve = maneuver_via_curve(result, scenario.robot, options)
    assert curve is not None
    times, forces, index = curve
    assert len(times) == VIA_CURVE_SAMPLES and np.all(np.diff(times) > 0)
    chosen_time, chosen_force = result.via_times[index], result.cm_plan.peak_force
    assert times[0] < chosen_time < times[-1]
    finite = forces[np.isfinite(forces)]
    assert finite.min() >= chosen_force * (1 - 1e-4)  # no sampled time beats the planner's choice
    nearest = np.argsort(np.abs(times - chosen_time))[:2]
    assert forces[nearest].min() == pytest.approx(chosen_force, rel=0.02)


def test_arm_geometry_is_the_paper_two_link_arm(two_link):
    scenario, _, _ = two_link
    robot = scenario.robot
    segments, joints = robot_figures._chain_segments(robot, np.array([0.0, np.pi / 2]))
    points = [(np.round(a, 9).tolist(), np.round(b, 9).tolist()) for a, b in segments]
    # link 1 along x (4 m), link 2 turned by 90 degrees up to the tip frame
    assert points == [([0.0, 0.0, 0.0], [4.0, 0.0, 0.0]), ([4.0, 0.0, 0.0], [4.0, 4.0, 0.0])]
    projection, labels, note = robot_figures._projection(robot, np.vstack(joints))
    assert labels == ["x (m)", "y (m)"] and "plane" in note
    outline = robot_figures._box_outline(scenario.boxes[0], projection)
    np.testing.assert_allclose(outline.min(axis=0), [6.2, -2.0])
    np.testing.assert_allclose(outline.max(axis=0), [9.0, 0.0])
    assert len(outline) == 4


def test_spatial_projection_uses_the_axes_of_largest_extent(two_link):
    scenario, _, _ = two_link
    spatial = type("Spatial", (), {"cm_dim": 3})()
    points = np.array([[0.0, 0.0, 0.0], [0.1, 2.0, -1.0], [0.05, -1.0, 0.5]])
    projection, labels, note = robot_figures._projection(spatial, points)
    assert labels == ["y (m)", "z (m)"] and note == "y-z projection"
    np.testing.assert_array_equal(points @ projection, points[:, 1:])


def test_demo_draws_the_figures_of_the_returned_plan(tmp_path):
    """The demo's figures come from a PlanManeuver response alone (no re-planning): a response
    built from a plan with the paper's CM via gives every figure, drawn from its numbers."""
    from builtin_interfaces.msg import Time

    from peakforce_ros import demo
    from peakforce_ros.cm_planner import ViaConstraint
    from peakforce_ros.robot import ManeuverOptions, RobotModel, plan_maneuver
    from peakforce_ros.ros.responses import success_response
    from peakforce_ros.scenarios.paper import PAPER_CM_VIA, PAPER_DURATION, PAPER_Q_GOAL, PAPER_Q_START

    robot = RobotModel.paper_two_link()
    options = ManeuverOptions(cm_vias=(ViaConstraint(PAPER_CM_VIA),))
    result = plan_maneuver(robot, np.array(PAPER_Q_START), np.array(PAPER_Q_GOAL), PAPER_DURATION, (), options)
    response, _, _ = success_response(result, robot, "exact", Time(), robot.base_frame, 0.01)
    lines = demo.write_figures(response, tmp_path)
    expected = [tmp_path / f"paper_two_link_{kind}.png" for kind in ROBOT_FIGURES]
    assert sorted(tmp_path.glob("*.png")) == sorted(expected)
    for path in expected:
        assert_valid_png(path)
    assert f"peak {result.peak_base_force:.4f} N" in lines[0]


def test_a_box_in_a_fixed_frame_is_drawn_where_it_is_in_the_root_frame(tmp_path, monkeypatch):
    # The paper's arm on a table: the URDF root is ``world``, a fixed joint puts ``table`` at (1, 2, 0.5),
    # turned 90 degrees about z. A scenario's box in the table frame is drawn where the planner put it.
    from peakforce_ros.cli.plan import write_robot_figures
    from peakforce_ros.scenarios.paper import PAPER_Q_GOAL, PAPER_Q_START
    from test_robot_frames import table_urdf

    urdf = tmp_path / "two_link_on_table.urdf"
    urdf.write_text(table_urdf())
    data = {"robot": {"urdf_path": str(urdf)}, "duration": 5.0,
            "start": [float(q) for q in PAPER_Q_START], "goal": [float(q) for q in PAPER_Q_GOAL],
            "boxes": [{"id": "crate", "center": [1.0, 0.0, 5.0], "size": [0.2, 0.4, 0.6], "frame": "table"}]}
    scenario = RobotScenario(data, tmp_path / "on_table.yaml")
    options = scenario.options()
    result = scenario.plan(options)
    drawn = []
    original = robot_figures._box_outline
    monkeypatch.setattr(robot_figures, "_box_outline", lambda box, projection: drawn.append(box) or original(box, projection))
    write_robot_figures(result, scenario, options, tmp_path)
    (box,) = drawn
    np.testing.assert_allclose(box.center, [1.0, 3.0, 5.5], atol=1e-12)  # the table's x is the world's y
