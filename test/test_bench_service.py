"""peakforce-bench-service: a short run prints its four rows, the subscribing client's from its own process."""

import re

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
