"""peakforce-bench-minimum-time: minimum-time requests on the random benchmark's scenes, each plan re-checked."""

import pytest

from peakforce_ros.bench.minimum_time import cm_minimum_time, main, run_scene
from peakforce_ros.bench.random_maneuvers import make_scenes
from peakforce_ros.robot import RobotModel


@pytest.fixture(scope="module")
def two_link():
    return RobotModel.paper_two_link()


def test_a_run_prints_the_table_with_every_scene_counted(capsys):
    assert main(["--robot", "two_link", "--scenes", "3", "--boxes", "0", "--seed", "2", "--limit", "1.0"]) == 0
    out = capsys.readouterr().out
    assert "# peakforce-bench-minimum-time --robot two_link --scenes 3 --boxes 0 --seed 2 --limit 1" in out
    assert "| robot | boxes | scenes | planned | refusals | strategies |" in out
    row = next(line for line in out.splitlines() if line.startswith("| two_link | 0 |"))
    cells = [c.strip() for c in row.strip("|").split("|")]
    assert cells[2] == "3" and cells[3] == "3" and cells[4] == "none"  # all three planned
    assert float(cells[9]) <= 1.0 + 1e-6  # no plan above the limit
    assert "RE-CHECK FAILED" not in out


def test_a_plan_is_no_shorter_than_the_cm_space_minimum_and_within_the_limit(two_link):
    scene = make_scenes(two_link, 1, (0, 0), seed=1)[0]
    result = run_scene(two_link, scene, 1.0)
    assert result.code == "SUCCESS" and not result.recheck
    assert result.lower_bound_s == pytest.approx(cm_minimum_time(two_link, scene, 1.0))
    assert result.lower_bound_s <= result.duration and result.peak_ratio <= 1.0 + 1e-6
