"""peakforce-bench-retiming prints one row per robot and gravity, both methods solving the same paths."""

from peakforce_ros.bench.retiming import main


def test_bench_retiming_prints_both_methods_on_the_same_paths(capsys):
    assert main(["--robot", "two_link", "--scenes", "1", "--gravity", "none"]) == 0
    out = capsys.readouterr().out
    assert out.startswith("# peakforce-bench-retiming --robot two_link --scenes 1 --seed 1 --gravity none")
    rows = [line for line in out.splitlines() if line.startswith("| two_link |")]
    assert len(rows) == 1
    cells = {row.split("|")[2].strip(): [cell.strip() for cell in row.strip("|").split("|")] for row in rows}
    # without gravity both methods time both paths, the cone program's peak is the search's less its polygon error
    assert cells["none"][2:6] == ["2", "2", "2", "2"]
    assert 0.998 < float(cells["none"][9].split()[0]) <= 1.0001
