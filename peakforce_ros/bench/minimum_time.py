"""``peakforce-bench-minimum-time``: minimum-time requests on the random benchmark's scenes.

The scenes are ``peakforce-bench-random``'s (:func:`.random_maneuvers.make_scenes`: the same robots,
seeds and box counts, no gravity); each is planned with ``minimum_time`` and ``peak_force_limit``
``--limit`` N instead of the 3 s duration. Per robot and box count the table gives the scenes
planned, each refusal, the strategies, the planning time (median, p95), the plan's duration against
the CM-space minimum time without joint constraints (a lower bound of any plan's duration within
the limit: ratio median and max), the largest peak base force against the limit (at most 1), and
re-check failures (the random benchmark's re-check: RNEA peak on the samples, collision-free at
1 kHz, joint speeds within the URDF limits, rest to rest). A plan that fails the re-check or breaks
the limit is listed, not counted as planned.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from dataclasses import dataclass

from peakforce_ros.bench.planner import machine_description
from peakforce_ros.bench.random_maneuvers import (_percentile, _samples, add_scene_arguments, counted, load_robot, make_scenes,
                                                  markdown_table, measure_motion, recheck_plan)
from peakforce_ros.cm_planner import CMProblem, minimum_time
from peakforce_ros.errors import PeakforceError
from peakforce_ros.robot import ManeuverOptions, plan_maneuver

#: Default peak base force limit (N): the random benchmark's 3 s plans need 0.3-5 N on these arms.
DEFAULT_LIMIT = 3.0
#: A peak counts as within the limit up to this relative excess (the CM solver's tolerance).
LIMIT_TOLERANCE = 1e-6


@dataclass
class MinimumTimeResult:
    """One scene: ``code`` ("SUCCESS" or the refusal's error type), planning time (s), and for a plan its
    strategy, duration (s), the CM-space minimum duration (s), peak / limit, and the re-check's findings."""

    code: str
    planning_s: float
    message: str = ""
    strategy: str = ""
    duration: float = float("nan")
    lower_bound_s: float = float("nan")
    peak_ratio: float = float("nan")
    recheck: str = ""


def cm_minimum_time(robot, scene, limit) -> float:
    """The CM-space minimum time (s) from the start's CM to the goal's within ``limit`` N, without joint
    constraints or boxes: no plan within the limit is shorter (computed here, not taken from the planner)."""
    problem = CMProblem(start=robot.cm_position(scene.q_start), goal=robot.cm_position(scene.q_goal), duration=1.0,
                        mass=robot.total_mass)
    return float(minimum_time(problem, limit).duration)


def run_scene(robot, scene, limit) -> MinimumTimeResult:
    options = ManeuverOptions(minimum_time=True, peak_force_limit=limit)
    started = time.perf_counter()
    try:
        result = plan_maneuver(robot, scene.q_start, scene.q_goal, None, boxes=scene.boxes, options=options)
    except PeakforceError as exc:
        return MinimumTimeResult(type(exc).__name__, time.perf_counter() - started, str(exc))
    except Exception as exc:  # a crash is a row of the table, not the end of the run
        return MinimumTimeResult(f"crash ({type(exc).__name__})", time.perf_counter() - started, str(exc))
    planning_s = time.perf_counter() - started
    outcome = MinimumTimeResult("SUCCESS", planning_s, strategy=result.strategy, duration=result.duration,
                                lower_bound_s=cm_minimum_time(robot, scene, limit), peak_ratio=result.peak_base_force / limit)
    outcome.recheck = recheck_plan(robot, scene, result, measure_motion(robot, _samples(result, planning_s), scene))
    if outcome.peak_ratio > 1.0 + LIMIT_TOLERANCE:
        outcome.recheck = "; ".join(filter(None, [outcome.recheck, f"peak {outcome.peak_ratio:.6f} x the limit"]))
    return outcome


def summarise(robot_name, boxes, results) -> dict:
    planned = [r for r in results if r.code == "SUCCESS" and not r.recheck]
    refusals, strategies = {}, {}
    for r in results:
        if r.code != "SUCCESS":
            refusals[r.code] = refusals.get(r.code, 0) + 1
    for r in planned:
        strategies[r.strategy] = strategies.get(r.strategy, 0) + 1
    times = [r.planning_s for r in results]
    ratios = [r.duration / r.lower_bound_s for r in planned]
    return {
        "robot": robot_name, "boxes": f"{boxes[0]}" if boxes[0] == boxes[1] else f"{boxes[0]}-{boxes[1]}",
        "scenes": len(results), "planned": len(planned), "refusals": refusals, "strategies": strategies,
        "median_ms": 1e3 * statistics.median(times) if times else float("nan"), "p95_ms": 1e3 * _percentile(times, 95),
        "median_duration_ratio": statistics.median(ratios) if ratios else float("nan"),
        "max_duration_ratio": max(ratios) if ratios else float("nan"),
        "max_peak_ratio": max((r.peak_ratio for r in planned), default=float("nan")),
        "recheck_failures": [r.recheck for r in results if r.recheck],
    }


def format_table(rows) -> str:
    return "\n".join(markdown_table(
        ["robot", "boxes", "scenes", "planned", "refusals", "strategies", "median ms", "p95 ms",
         "duration / CM-space minimum (median, max)", "max peak / limit", "re-check failures"],
        [[row["robot"], row["boxes"], row["scenes"], row["planned"], counted(row["refusals"], "none"),
          counted(row["strategies"]), f"{row['median_ms']:.1f}", f"{row['p95_ms']:.1f}",
          f"{row['median_duration_ratio']:.3f}, {row['max_duration_ratio']:.3f}", f"{row['max_peak_ratio']:.6f}",
          len(row["recheck_failures"])] for row in rows]))


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="peakforce-bench-minimum-time", description=__doc__.splitlines()[0])
    add_scene_arguments(parser, 30)
    parser.add_argument("--limit", type=float, default=DEFAULT_LIMIT, help=f"peak force limit, N (default {DEFAULT_LIMIT})")
    parser.add_argument("--verbose", action="store_true", help="one line per scene on stderr")
    args = parser.parse_args(argv)
    if args.scenes < 1:
        parser.error(f"--scenes must be >= 1, got {args.scenes}")
    if not args.limit > 0.0:
        parser.error(f"--limit must be > 0 N, got {args.limit}")
    started = time.time()
    rows, failures = [], []
    for name in args.robot:
        robot = load_robot(name)
        for boxes in args.boxes:
            results = []
            for scene in make_scenes(robot, args.scenes, boxes, args.seed):
                results.append(run_scene(robot, scene, args.limit))
                r = results[-1]
                if args.verbose:
                    print(f"{name} {boxes} #{scene.index}: {r.code} {r.strategy} {r.planning_s * 1e3:.0f} ms "
                          f"T {r.duration:.4g} s (CM-space {r.lower_bound_s:.4g} s) {r.message[:160]} {r.recheck}",
                          file=sys.stderr)
            row = summarise(name, boxes, results)
            rows.append(row)
            failures += [f"{name} {row['boxes']}: {text}" for text in row["recheck_failures"]]
    load = os.getloadavg() if hasattr(os, "getloadavg") else (float("nan"),) * 3
    print(f"# peakforce-bench-minimum-time --robot {' '.join(args.robot)} --scenes {args.scenes} --boxes "
          f"{' '.join(r['boxes'] for r in rows[:len(args.boxes)])} --seed {args.seed} --limit {args.limit:g}")
    print(f"# {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}, {machine_description()}, load average "
          f"{load[0]:.2f} {load[1]:.2f} {load[2]:.2f} at the end, {time.time() - started:.0f} s")
    print(format_table(rows))
    for text in failures:
        print(f"RE-CHECK FAILED {text}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
