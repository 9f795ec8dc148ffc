"""peakforce-plan: scenario files, overrides, JSON output, figures, bad input, robot dispatch."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

from peakforce_ros.cli import plan as plan_cli
from peakforce_ros.cli.plan import main

ROOT = Path(__file__).resolve().parents[1]
GENERAL = str(ROOT / "config/scenarios/paper_general.yaml")
TWO_LINK = str(ROOT / "config/scenarios/paper_two_link_cm.yaml")
JSON_KEYS = {"method", "peak_accel", "peak_force", "via_times", "feasible", "solve_time_s", "solver_calls"}


def run_json(capsys, *argv):
    code = main([*argv, "--json"])
    out = capsys.readouterr().out
    return code, json.loads(out)


def test_general_scenario_exact_json(capsys):
    code, result = run_json(capsys, GENERAL)
    assert code == 0
    assert JSON_KEYS <= set(result)
    assert result["method"] == "exact" and result["feasible"] is True
    # converged optimum 8.53742 m/s^2 (see test_cm_convergence); mass 1 kg
    assert result["peak_accel"] == pytest.approx(8.5374, rel=1e-3)
    assert result["peak_force"] == pytest.approx(result["peak_accel"])
    assert result["via_times"] == pytest.approx([0.5], abs=2e-3)
    assert 0 < result["solve_time_s"] < 10 and result["solver_calls"] >= 1


def test_method_option_overrides_scenario_and_reproduces_table_1(capsys):
    code, result = run_json(capsys, GENERAL, "--method", "paper", "--circle-segments", "5")
    assert code == 0
    assert result["method"] == "paper" and result["time_steps"] == 18 and result["via_samples"] == 18
    assert result["peak_accel"] == pytest.approx(8.7451, rel=0.02)


def test_resolution_options_override(capsys):
    code, result = run_json(capsys, TWO_LINK, "--method", "lp", "--circle-segments", "2", "--time-steps", "28", "--via-samples", "7")
    assert code == 0
    assert (result["method"], result["circle_segments"], result["time_steps"], result["via_samples"]) == ("lp", 2, 28, 7)


def test_two_link_text_output(capsys):
    assert main([TWO_LINK]) == 0
    out = capsys.readouterr().out
    assert "peak force" in out and "via times" in out


def test_plot_writes_cm_figures(capsys, tmp_path):
    assert main([TWO_LINK, "--plot", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    written = sorted(tmp_path.glob("*.png"))
    assert [p.name for p in written] == [
        "paper_two_link_cm_exact_control_input.png",
        "paper_two_link_cm_exact_path.png",
        "paper_two_link_cm_exact_via_curve.png",
    ]
    assert all(p.stat().st_size > 10_000 for p in written)
    assert all(str(p) in out for p in written)


def write(tmp_path, text):
    path = tmp_path / "scenario.yaml"
    path.write_text(text)
    return str(path)


BASE = "start: {position: [0, 0]}\ngoal: {position: [1, 0]}\n"


@pytest.mark.parametrize(
    "text, words",
    [
        (BASE, "duration"),
        (BASE + "duration: -1\n", "duration"),
        (BASE + "duration: .nan\n", "duration"),
        (BASE + "duration: 1\nmass: 0\n", "mass"),
        (BASE + "duration: 1\ndurations: 2\n", "unknown key 'durations'"),
        (BASE + "duration: 1\nvias: [{position: [0.5, .nan]}]\n", "via 0"),
        (BASE + "duration: 1\nvias: [{position: [0.5, 0.5], latest: 3}]\n", "window"),
        (BASE + "duration: 1\nplanner: {method: simplex}\n", "method"),
        ("start: {position: [0, 0]}\ngoal: {position: [1, 0, 0]}\nduration: 1\n", "goal position"),
        ("start: [0, 0\n", "not valid YAML"),
        ("- 1\n- 2\n", "mapping"),
    ],
)
def test_bad_scenario_exits_2_with_one_line(capsys, tmp_path, text, words):
    assert main([write(tmp_path, text)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("peakforce-plan: error:")
    assert words in err
    assert "\n" not in err


@pytest.mark.parametrize(
    "option, words", [("--time-steps=100000000", "time_steps"), ("--via-samples=0", "via_samples"), ("--circle-segments=99", "circle_segments")]
)
def test_bad_option_exits_2(capsys, option, words):
    assert main([GENERAL, option]) == 2
    assert words in capsys.readouterr().err


def test_bad_argument_exits_2_with_one_line(capsys):
    with pytest.raises(SystemExit) as exit_info:
        main([GENERAL, "--method", "simplex"])
    assert exit_info.value.code == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("peakforce-plan: error:") and "simplex" in err and "\n" not in err


def test_missing_file_exits_2(capsys, tmp_path):
    assert main([str(tmp_path / "none.yaml")]) == 2
    assert "cannot read scenario file" in capsys.readouterr().err


def test_a_file_that_is_not_utf8_exits_2_with_one_line(capsys, tmp_path):
    path = tmp_path / "latin1.yaml"
    path.write_bytes("name: caf\xe9\nduration: 1\n".encode("latin-1"))
    assert main([str(path)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("peakforce-plan: error:") and "is not UTF-8 text" in err and "\n" not in err


def test_infeasible_is_reported_with_exit_1(capsys, tmp_path):
    path = write(tmp_path, BASE + "duration: 1\njerk_limit: 0.001\nvias: [{position: [0.5, 0.5]}]\nplanner: {time_steps: 20, via_samples: 4}\n")
    code, result = run_json(capsys, path)
    assert code == 1
    assert result["feasible"] is False and result["peak_accel"] is None and "jerk" in result["reason"]


def test_minimum_time_scenario(capsys, tmp_path):
    # F = m 4 d / T^2 with d = 1 m, m = 2 kg, F = 2 N  ->  T = 2 s
    path = write(tmp_path, BASE + "duration: 1\nmass: 2\npeak_force_limit: 2.0\n")
    code, result = run_json(capsys, path)
    assert code == 0
    assert result["mode"] == "minimum_time"
    assert result["duration"] == pytest.approx(2.0, rel=1e-5)


def test_robot_scenario_is_dispatched(monkeypatch, tmp_path):
    seen = {}

    def run_robot(scenario, args):
        seen["scenario"], seen["args"] = scenario, args
        return 0

    monkeypatch.setattr(plan_cli, "run_robot", run_robot)
    path = write(tmp_path, "robot: two_link\nduration: 5\n")
    assert main([path, "--method", "paper"]) == 0
    assert seen["scenario"]["robot"] == "two_link" and seen["args"].method == "paper"


def test_module_runs_as_script():
    completed = subprocess.run(
        [sys.executable, "-m", "peakforce_ros.cli.plan", GENERAL, "--json", "--method", "lp"],
        capture_output=True, text=True, cwd=ROOT, timeout=120,
    )
    assert completed.returncode == 0, completed.stderr
    assert json.loads(completed.stdout)["method"] == "lp"
