"""Benchmark of the robot pipeline: median wall time of ``plan_maneuver`` on the shipped scenarios.

``peakforce-bench-pipeline [--repeats N] [SCENARIO.yaml ...]`` prints, per
scenario, the median / min / max time of the whole ``plan_maneuver`` call (CM planning,
mapping to joints, collision checks, repair iterations, RNEA), the stage medians, and the peak
base force, with the load average. Robot loading is done once, outside the timing. Targets
(medians): the two-link paper scenario <= 25 ms, ur5_box <= 40 ms, panda_box <= 30 ms. ``CPU ms``:
the median CPU time of the process (``time.process_time``), which a loaded machine inflates less.
``--profile N`` then profiles the same runs once more (cProfile) and prints, per scenario, the N
functions with the largest own time.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

from peakforce_ros.bench.planner import load_average_text, machine_description, percentile_ms
from peakforce_ros.scenarios.files import load_scenario_file, scenario_folder
from peakforce_ros.scenarios.robot import RobotScenario

DEFAULT_SCENARIOS = ("paper_two_link.yaml", "ur5_box.yaml", "panda_box.yaml")
TARGETS_MS = {"paper_two_link": 25.0, "ur5_box": 40.0, "panda_box": 30.0}


def benchmark_scenario(path, repeats: int = 15, warmup: int = 2) -> dict:
    """Timings (s) and result numbers of ``repeats`` runs of one robot scenario file."""
    data = load_scenario_file(path)
    scenario = RobotScenario(data, path, default_name=Path(path).stem)
    options = scenario.options()
    for _ in range(warmup):
        scenario.plan(options)
    totals, stages, result = [], {}, None
    runs = range(repeats)
    if sys.stderr.isatty():  # progress on a terminal only, quiet in pipes and CI
        from tqdm import tqdm

        runs = tqdm(runs, desc=scenario.name, file=sys.stderr, leave=False)
    cpus = []
    for _ in runs:
        started, cpu_started = time.perf_counter(), time.process_time()
        result = scenario.plan(options)
        totals.append(time.perf_counter() - started)
        cpus.append(time.process_time() - cpu_started)
        for key, value in result.timings.items():
            stages.setdefault(key, []).append(value)
    return {
        "name": scenario.name,
        "median_s": statistics.median(totals),
        "min_s": min(totals),
        "max_s": max(totals),
        "p95_s": percentile_ms(totals, 95) / 1e3,
        "cpu_median_s": statistics.median(cpus),
        "stage_medians_s": {key: statistics.median(values) for key, values in stages.items()},
        "peak_base_force": result.peak_base_force,
        "iterations": result.diagnostics.get("iterations"),
        "vias": len(result.cm_vias),
        "null_space_waypoints": result.diagnostics.get("null_space_waypoints"),
    }


def profile_scenario(path, top: int, repeats: int = 5) -> str:
    """The ``top`` functions by own time (cProfile) over ``repeats`` runs of one robot scenario, as text."""
    import cProfile
    import io
    import pstats

    data = load_scenario_file(path)
    scenario = RobotScenario(data, path, default_name=Path(path).stem)
    options = scenario.options()
    scenario.plan(options)
    profiler = cProfile.Profile()
    profiler.enable()
    for _ in range(repeats):
        scenario.plan(options)
    profiler.disable()
    stream = io.StringIO()
    stats = pstats.Stats(profiler, stream=stream)
    stats.sort_stats("tottime").print_stats(top)
    lines = [line for line in stream.getvalue().splitlines() if line.strip()]
    start = next((i for i, line in enumerate(lines) if line.lstrip().startswith("ncalls")), 0)
    return "\n".join(f"  {line}" for line in lines[start:])


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="peakforce-bench-pipeline", description=__doc__.splitlines()[0])
    parser.add_argument("scenarios", nargs="*", help="robot scenario files (default: the shipped ones)")
    parser.add_argument("--repeats", type=int, default=15, help="timed runs per scenario (default 15)")
    parser.add_argument("--profile", type=int, default=0, metavar="N",
                        help="also print the N functions with the largest own time per scenario (cProfile, 5 runs)")
    args = parser.parse_args(argv)
    if args.repeats < 1 or args.profile < 0:
        parser.error(f"--repeats must be >= 1 and --profile >= 0, got {args.repeats} and {args.profile}")
    paths = args.scenarios or [str(scenario_folder() / name) for name in DEFAULT_SCENARIOS]
    print(f"machine: {machine_description()}; load average {load_average_text()} (1, 5, 15 min); {args.repeats} runs each")
    print(f"{'scenario':16s} {'median ms':>10s} {'p95 ms':>8s} {'min ms':>8s} {'max ms':>8s} {'CPU ms':>8s} {'target ms':>10s} "
          f"{'peak N':>10s} {'iter':>5s} {'vias':>5s} {'null wp':>8s}  stage medians (ms)")
    for path in paths:
        row = benchmark_scenario(path, repeats=args.repeats)
        target = TARGETS_MS.get(row["name"])
        stages = ", ".join(f"{k.removesuffix('_s')} {v * 1e3:.1f}" for k, v in row["stage_medians_s"].items() if k != "total_s")
        print(f"{row['name']:16s} {row['median_s'] * 1e3:10.1f} {row['p95_s'] * 1e3:8.1f} {row['min_s'] * 1e3:8.1f} {row['max_s'] * 1e3:8.1f} "
              f"{row['cpu_median_s'] * 1e3:8.1f} "
              f"{'' if target is None else f'{target:.0f}':>10s} {row['peak_base_force']:10.5f} {row['iterations']:5d} "
              f"{row['vias']:5d} {row['null_space_waypoints']:8d}  {stages}")
    print(f"load average {load_average_text()} (1, 5, 15 min)")
    for path in paths if args.profile else ():
        print(f"{Path(path).stem}: largest own time over 5 runs (cProfile; seconds include its overhead)")
        print(profile_scenario(path, args.profile))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
