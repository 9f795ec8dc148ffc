"""peakforce-bench-random: scenes as specified, the table's structure, every counted plan re-checked."""

import dataclasses

import numpy as np
import pytest

from peakforce_ros.bench.random_maneuvers import (OURS, PEERS, START_GOAL_CLEARANCE, main, make_scenes,
                                                  recheck_plan, run)
from peakforce_ros.compare.yardstick import measure
from peakforce_ros.robot import CollisionChecker, RobotModel, plan_maneuver
from peakforce_ros.robot.obstacles import validate_boxes


@pytest.fixture(scope="module")
def two_link():
    return RobotModel.paper_two_link()


def test_scenes_follow_the_generator_rules(two_link):
    scenes = make_scenes(two_link, 4, (1, 3), seed=5)
    again = make_scenes(two_link, 4, (1, 3), seed=5)
    for scene, same in zip(scenes, again):
        np.testing.assert_array_equal(scene.q_start, same.q_start)
        assert scene.boxes == same.boxes
        assert two_link.within_limits(scene.q_start) and two_link.within_limits(scene.q_goal)
        assert np.all(np.abs(scene.q_goal - scene.q_start) <= 1.2 + 1e-12)
        assert 1 <= len(scene.boxes) <= 3
        clear = CollisionChecker(two_link, validate_boxes(scene.boxes, two_link), START_GOAL_CLEARANCE)
        assert not clear.in_collision(scene.q_start) and not clear.in_collision(scene.q_goal)
        # every box sits on the straight motion somewhere between 30 % and 70 % of it
        line = scene.q_start + np.linspace(0.3, 0.7, 81)[:, None] * (scene.q_goal - scene.q_start)
        for box in scene.boxes:
            assert CollisionChecker(two_link, validate_boxes([box], two_link), 0.0).first_collision(line) >= 0


def test_a_quick_run_prints_both_tables(capsys):
    assert main(["--robot", "two_link", "--scenes", "2", "--boxes", "0", "--seed", "3", "--quick"]) == 0
    out = capsys.readouterr().out
    assert "| robot | boxes | scenes | planned | refusals |" in out
    assert "| two_link | 0 | 3 |" in out  # --quick: 3 scenes per row
    for peer in PEERS:
        assert f"| {peer} |" in out
    assert "RE-CHECK FAILED" not in out


def test_rows_count_every_scene_and_compare_only_collision_free_peers(two_link):
    (row, results), = run(["two_link"], [(0, 1)], 3, seed=2, ompl_budget_s=0.5)
    assert row["scenes"] == 3
    assert row["planned"] + sum(row["refusals"].values()) + len(row["recheck_failures"]) == 3
    for peer in PEERS:
        stats = row["peers"][peer]
        counted = [r for r in results if r.peaks.get(OURS) is not None and r.peaks.get(peer) is not None]
        assert stats["compared"] == len(counted)
        assert stats["above"] == sum(1 for r in counted if r.peaks[OURS] > r.peaks[peer] * (1 + 1e-3))


def test_recheck_catches_a_dishonest_plan(two_link):
    scene = make_scenes(two_link, 1, (0, 0), seed=1)[0]
    result = plan_maneuver(two_link, scene.q_start, scene.q_goal, 3.0)
    samples = result.trajectory
    from peakforce_ros.compare.trajectory import PeerTrajectory

    trajectory = PeerTrajectory(samples.t, samples.positions, samples.velocities, samples.accelerations, 0.0)
    measurement = measure(two_link, trajectory, scene.q_start, scene.q_goal)
    assert recheck_plan(two_link, scene, result, measurement) == ""
    tampered = dataclasses.replace(result, peak_base_force=result.peak_base_force * (1 - 1e-5))
    assert "reported peak" in recheck_plan(two_link, scene, tampered, measurement)
    slow = dataclasses.replace(measurement, speed_over_limit=1.01, collision_free=False, first_collision_time=1.0)
    problems = recheck_plan(two_link, scene, result, slow)
    assert "collides" in problems and "joint speed" in problems



def test_the_sampling_workers_are_an_option_and_the_header_says_how_many(capsys):
    assert main(["--robot", "two_link", "--boxes", "0", "--quick", "--sampling-workers", "0"]) == 0
    out = capsys.readouterr().out
    assert "--sampling-workers 0" in out and ", 0 sampling worker process(es)" in out
    with pytest.raises(SystemExit):
        main(["--robot", "two_link", "--quick", "--sampling-workers", "-1"])
