"""``peakforce-bench``: the paper's LP bisection against the exact cone program, on one machine.

For both paper scenarios (``config/scenarios/paper_general.yaml``, ``paper_two_link_cm.yaml``)
it runs the paper method at the paper's settings (n = 5, 18 intervals, forward Euler) and the
exact method at its defaults, repeatedly, in one process, and prints a Markdown table: M, its
relative distance from the converged optimum (exact method at 800 and 1600 time steps,
Richardson-extrapolated), solver calls, median planner wall time (``CMPlan.solve_time_s``) and
the ratio paper/exact. Then the exact method's median time against the number of time steps
(50 to 2000) on the general problem.
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import sys
from pathlib import Path

SCENARIOS = ("paper_general", "paper_two_link_cm")
SCALING_STEPS = (50, 100, 200, 500, 1000, 2000)


def _progress(iterable, total, description):
    if sys.stderr.isatty():
        from tqdm import tqdm

        return tqdm(iterable, total=total, desc=description, file=sys.stderr, leave=False)
    return iterable


def _timed_runs(problem, options, repeats, description):
    from peakforce_ros.cm_planner import plan

    results = [plan(problem, options) for _ in _progress(range(repeats), repeats, description)]
    return results[-1], statistics.median(r.solve_time_s for r in results)


def _single_solve_time(problem, steps, via_times, repeats) -> float:
    """Median wall time (s) of one exact solve at fixed via times: transcription, setup, solve."""
    import time

    from peakforce_ros.cm_planner.methods import ExactMethod, SolverCalls
    from peakforce_ros.cm_planner.transcription import Transcription

    times = []
    for _ in range(repeats):
        started = time.perf_counter()
        ExactMethod().solve(Transcription(problem, steps, "zoh"), via_times, SolverCalls(None))
        times.append(time.perf_counter() - started)
    return statistics.median(times)


def converged_optimum(problem) -> float:
    """Richardson extrapolation (second order) of the exact method at 800 and 1600 time steps (m/s^2)."""
    from peakforce_ros.cm_planner import PlannerOptions, plan

    coarse = plan(problem, PlannerOptions(time_steps=800)).peak_accel
    fine = plan(problem, PlannerOptions(time_steps=1600)).peak_accel
    return fine - (coarse - fine) / 3.0


def machine_description() -> str:
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return f"{cpu}, {os.cpu_count()} cores, Python {platform.python_version()}, {platform.system()} {platform.release()}"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="peakforce-bench", description=__doc__.splitlines()[0])
    parser.add_argument("--paper-repeats", type=int, default=5, help="runs of the paper method per scenario (default 5)")
    parser.add_argument("--exact-repeats", type=int, default=51, help="runs of the exact method per scenario (default 51)")
    parser.add_argument("--scaling-repeats", type=int, default=7, help="runs per point of the scaling table (default 7)")
    parser.add_argument("--scenario-dir", type=Path, default=None, help="directory holding the paper scenarios")
    args = parser.parse_args(argv)
    if min(args.paper_repeats, args.exact_repeats, args.scaling_repeats) < 1:
        print("peakforce-bench: error: repeats must be >= 1", file=sys.stderr)
        return 2

    from peakforce_ros.cm_planner import PlannerOptions
    from peakforce_ros.errors import PeakforceError
    from peakforce_ros.scenarios.cm import cm_scenario_from_dict
    from peakforce_ros.scenarios.files import load_scenario_file, scenario_folder

    try:
        directory = args.scenario_dir or scenario_folder()
        scenarios = [cm_scenario_from_dict(load_scenario_file(directory / f"{name}.yaml")) for name in SCENARIOS]
    except PeakforceError as exc:
        print(f"peakforce-bench: error: {exc}", file=sys.stderr)
        return 2

    paper_options = PlannerOptions(method="paper", circle_segments=5, via_samples=18)
    exact_options = PlannerOptions(method="exact")
    print(f"machine: {machine_description()}")
    print(f"paper: n = 5, 18 intervals, forward Euler on the via grid, bisection (rel. tol 1e-6) over HiGHS LPs")
    print(
        f"exact: second-order cones (Clarabel), ZOH, {exact_options.resolved_time_steps} time steps, "
        f"coarse pass {exact_options.resolved_coarse_time_steps} steps x {exact_options.resolved_via_samples} intervals, "
        "then secant search on dM/dT_obs"
    )
    print(f"medians over {args.paper_repeats} (paper) and {args.exact_repeats} (exact) runs; time = planner wall time\n")
    print("| scenario | method | M (m/s^2) | vs converged | T_obs (s) | solver calls | median time (ms) | paper/exact |")
    print("|---|---|---|---|---|---|---|---|")
    for scenario in scenarios:
        problem = scenario.problem
        optimum = converged_optimum(problem)
        paper_plan, paper_time = _timed_runs(problem, paper_options, args.paper_repeats, f"{scenario.name} paper")
        exact_plan, exact_time = _timed_runs(problem, exact_options, args.exact_repeats, f"{scenario.name} exact")
        for result, seconds, ratio in ((paper_plan, paper_time, ""), (exact_plan, exact_time, f"{paper_time / exact_time:.0f}x")):
            print(
                f"| {scenario.name} | {result.method} | {result.peak_accel:.5f} | "
                f"{100 * (result.peak_accel / optimum - 1):+.3f} % | {result.via_times[0]:.4f} | "
                f"{result.solver_calls} | {1e3 * seconds:.2f} | {ratio} |"
            )
        print(f"| {scenario.name} | converged (800/1600 steps, extrapolated) | {optimum:.5f} | | | | | |")
    print("\nexact method, general problem: median planner time against time steps")
    print(
        "| time steps | M (m/s^2) | solver calls | median time (ms) | time / (time at 50) "
        "| one solve at fixed T_obs, with setup (ms) | per time step (us) |"
    )
    print("|---|---|---|---|---|---|---|")
    general = scenarios[0].problem
    base = None
    for steps in SCALING_STEPS:
        result, seconds = _timed_runs(general, PlannerOptions(time_steps=steps), args.scaling_repeats, f"K = {steps}")
        single = _single_solve_time(general, steps, result.via_times, args.scaling_repeats)
        base = base or seconds
        print(
            f"| {steps} | {result.peak_accel:.6f} | {result.solver_calls} | {1e3 * seconds:.2f} | "
            f"{seconds / base:.1f} | {1e3 * single:.2f} | {1e6 * single / steps:.1f} |"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
