"""``peakforce-bench-retiming``: the force-minimal re-timing of fixed joint paths, cone program against TOPP-RA.

Paths: for every scene of ``peakforce-bench-random`` (same generator and seed; the boxes are not
used) the straight joint line from the start to the goal, and a bent path through the midpoint
moved by up to +-0.3 rad per joint (kept inside the position limits); 3 s, URDF velocity
limits, without gravity and with gravity -9.81 m/s^2 along the base z axis.

On every path :func:`peakforce_ros.robot.retiming.retime_min_peak_force` runs with
``method="cone"`` (the default, one second-order cone program) and ``method="toppra"`` (TOPP-RA
under a force polytope, secant search on its bound), interleaved, and the CPU time
(``time.process_time``, so that other load on the machine inflates it less than wall time) and
the peak base force (RNEA on the output samples) of each are printed: how many paths each method
timed, the median CPU times, and the median and range of the per-path ratios cone/toppra.
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

import numpy as np

from peakforce_ros.bench.planner import machine_description
from peakforce_ros.bench.random_maneuvers import load_robot, make_scenes
from peakforce_ros.errors import PeakforceError
from peakforce_ros.robot.retiming import METHODS, retime_min_peak_force

DURATION = 3.0
BEND = 0.3  # rad, per joint, of the bent path's midpoint
GRAVITIES = {"none": (0.0, 0.0, 0.0), "-z": (0.0, 0.0, -9.81)}


def bench_paths(robot, scenes, seed):
    """(label, way-points) of the straight and the bent path of every scene."""
    rng = np.random.default_rng(seed)
    paths = []
    for scene in scenes:
        middle = 0.5 * (scene.q_start + scene.q_goal) + rng.uniform(-BEND, BEND, robot.nq)
        middle = np.clip(middle, robot.lower_limits + 0.05, robot.upper_limits - 0.05)
        paths.append((f"#{scene.index} straight", np.vstack([scene.q_start, scene.q_goal])))
        paths.append((f"#{scene.index} bent", np.vstack([scene.q_start, middle, scene.q_goal])))
    return paths


def time_one(robot, waypoints, gravity, method):
    """(CPU s, peak N or the refusal's type name) of one re-timing."""
    started = time.process_time()
    try:
        result = retime_min_peak_force(robot, waypoints, DURATION, gravity=gravity, method=method)
        outcome = result.peak_base_force
    except PeakforceError as exc:
        outcome = type(exc).__name__
    return time.process_time() - started, outcome


def run_rows(robots, scenes, seed, gravities=tuple(GRAVITIES)):
    """One row per (robot, gravity): medians and ratios of cone against toppra."""
    rows = []
    for name in robots:
        robot = load_robot(name)
        paths = bench_paths(robot, make_scenes(robot, scenes, (0, 0), seed), seed)
        for label in gravities:
            gravity = GRAVITIES[label]
            times = {m: [] for m in METHODS}
            peaks = {m: [] for m in METHODS}
            solved_by = {m: 0 for m in METHODS}
            for _, waypoints in paths:
                outcome = {m: time_one(robot, waypoints, gravity, m) for m in METHODS}
                for m in METHODS:
                    times[m].append(outcome[m][0])
                solved = {m: not isinstance(outcome[m][1], str) for m in METHODS}
                for m in METHODS:
                    solved_by[m] += solved[m]
                if all(solved.values()):
                    for m in METHODS:
                        peaks[m].append(outcome[m][1])
            time_ratio = [c / t for c, t in zip(times["cone"], times["toppra"])]
            peak_ratio = [c / t for c, t in zip(peaks["cone"], peaks["toppra"])]
            rows.append({
                "robot": name, "gravity": label, "paths": len(paths), "cone_solved": solved_by["cone"],
                "toppra_solved": solved_by["toppra"], "both": len(peaks["cone"]),
                "cone_ms": 1e3 * statistics.median(times["cone"]),
                "toppra_ms": 1e3 * statistics.median(times["toppra"]),
                "time_ratio": statistics.median(time_ratio),
                "peak_ratio": statistics.median(peak_ratio) if peak_ratio else float("nan"),
                "peak_ratio_min": min(peak_ratio, default=float("nan")),
                "peak_ratio_max": max(peak_ratio, default=float("nan")),
            })
    return rows


#: The table's columns: heading, and the cell of a row.
COLUMNS = (
    ("robot", lambda r: r["robot"]),
    ("gravity", lambda r: r["gravity"]),
    ("paths", lambda r: str(r["paths"])),
    ("cone solved", lambda r: str(r["cone_solved"])),
    ("toppra solved", lambda r: str(r["toppra_solved"])),
    ("both", lambda r: str(r["both"])),
    ("cone CPU ms (median)", lambda r: f"{r['cone_ms']:.1f}"),
    ("toppra CPU ms (median)", lambda r: f"{r['toppra_ms']:.1f}"),
    ("CPU cone/toppra (median)", lambda r: f"{r['time_ratio']:.3f}"),
    ("peak cone/toppra median [min, max] (both solved)",
     lambda r: f"{r['peak_ratio']:.4f} [{r['peak_ratio_min']:.4f}, {r['peak_ratio_max']:.4f}]"),
)


def format_table(rows) -> str:
    """A Markdown table, one line per row of :func:`run_rows`."""
    lines = ["| " + " | ".join(heading for heading, _ in COLUMNS) + " |", "|" + "---|" * len(COLUMNS)]
    lines += ["| " + " | ".join(cell(r) for _, cell in COLUMNS) + " |" for r in rows]
    return "\n".join(lines)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="peakforce-bench-retiming", description=__doc__.splitlines()[0])
    parser.add_argument("--robot", nargs="+", default=["ur5", "panda"], choices=("ur5", "panda", "two_link"),
                        help="robots (default ur5 panda)")
    parser.add_argument("--scenes", type=int, default=20, help="scenes per robot, two paths each (default 20)")
    parser.add_argument("--seed", type=int, default=1, help="scene seed (default 1)")
    parser.add_argument("--gravity", nargs="+", default=list(GRAVITIES), choices=tuple(GRAVITIES),
                        help="gravity rows: none, -z (9.81 m/s^2 down the base z axis); default both")
    args = parser.parse_args(argv)
    if args.scenes < 1:
        parser.error(f"--scenes must be >= 1, got {args.scenes}")
    started = time.time()
    load_before = os.getloadavg()
    rows = run_rows(args.robot, args.scenes, args.seed, args.gravity)
    load = os.getloadavg()
    print(f"# peakforce-bench-retiming --robot {' '.join(args.robot)} --scenes {args.scenes} --seed {args.seed} "
          f"--gravity {' '.join(args.gravity)}")
    print(f"# {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}, {machine_description()}, load average "
          f"{load_before[0]:.2f} at the start, {load[0]:.2f} {load[1]:.2f} {load[2]:.2f} at the end, "
          f"{time.time() - started:.0f} s")
    print(format_table(rows))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
