"""peakforce-bench-service: a short run prints its four rows, the subscribing client's from its own process."""

import re

import pytest

from peakforce_ros.bench.service import main


def test_a_short_run_prints_the_four_rows(capsys):
    assert main(["--calls", "2", "--warmup", "1"]) == 0
    out = capsys.readouterr().out
    rows = [line for line in out.splitlines() if re.match(r"\| (paper CM via|table box) \|", line)]
    assert [tuple(cell.strip() for cell in row.split("|")[1:3]) for row in rows] == [
        ("paper CM via", "service only"), ("table box", "service only"),
        ("paper CM via", "service + plan topics"), ("table box", "service + plan topics"),
    ]
    for row in rows:
        p50, p95, p99, worst, planning = (float(cell) for cell in row.split("|")[3:8])
        assert 0.0 < planning <= p50 <= p95 <= p99 <= worst  # the planner's own time is inside each round trip
    assert re.search(r"targets met: (yes|no)", out)


def test_the_breakdown_prints_each_step_per_case(capfd):
    assert main(["--breakdown", "--calls", "2"]) == 0
    out, err = capfd.readouterr()
    assert "plan_maneuver" not in err  # the in-process node's log lines do not bury the table
    rows = {line.split("|")[1].strip(): [float(cell) for cell in line.split("|")[2:-1]]
            for line in out.splitlines() if re.match(r"\| (paper CM via|table box) \|", line)}
    assert set(rows) == {"paper CM via", "table box"}
    for steps in rows.values():
        assert len(steps) == 8 and all(value > 0.0 for value in steps[1:])
        # the critical path: every step but the plan's log line and display topics, which come after the answer
        assert steps[-1] == pytest.approx(sum(steps[:6]), abs=0.036)  # each printed to 0.01 ms
    assert re.search(r"after gc\.freeze\(\), as the planner node does: [0-9.]+ ms", out)
