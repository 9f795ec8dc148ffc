"""peakforce-bench-pipeline prints its table (with the shipped peak force) and, asked to, the profile."""

import pytest

from peakforce_ros.bench.pipeline import main
from peakforce_ros.scenarios.files import scenario_folder


def test_pipeline_benchmark_prints_the_row_and_the_largest_own_times(capsys):
    assert main(["--repeats", "1", "--profile", "3", str(scenario_folder() / "paper_two_link.yaml")]) == 0
    out = capsys.readouterr().out
    row = next(line for line in out.splitlines() if line.startswith("paper_two_link "))
    assert "0.46843" in row and "cm_plan" in row and "collision" in row
    assert "paper_two_link: largest own time over 5 runs" in out
    profile = out.split("largest own time over 5 runs")[1].splitlines()
    assert profile[1].split()[0] == "ncalls" and len([line for line in profile[2:] if line.strip()]) == 3


def test_pipeline_benchmark_refuses_a_negative_profile_count():
    with pytest.raises(SystemExit):
        main(["--profile", "-1"])
