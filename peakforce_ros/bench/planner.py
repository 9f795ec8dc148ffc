"""``peakforce-bench``: the paper's LP bisection, the same polygon as one LP, and the exact cone program.

For both paper scenarios (``config/scenarios/paper_general.yaml``, ``paper_two_link_cm.yaml``)
it runs the paper method at the paper's settings (n = 5, 18 intervals, forward Euler), the lp
method on the same polygon and via grid (one LP per via time, zero-order hold) and the exact
method at its defaults, interleaved (one run of each in turn, so a change of machine load hits
all three alike), in one process, and prints a Markdown table: M, its relative distance from the
converged optimum (exact method at 800 and 1600 time steps, Richardson-extrapolated), solver
calls, median and 95th-percentile planner wall time (``CMPlan.solve_time_s``) and how many times
the exact method is faster (median over median). Then the exact method's median time against the
number of time steps (50 to 2000) on the general problem. The load average is printed before and after.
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

    from peakforce_ros.cm_planner.methods import ExactMethod, SolverCallBudget
    from peakforce_ros.cm_planner.transcription import Transcription

    times = []
    for _ in range(repeats):
        started = time.perf_counter()
        ExactMethod().solve(Transcription(problem, steps, "zoh"), via_times, SolverCallBudget(None))
        times.append(time.perf_counter() - started)
    return statistics.median(times)


def converged_optimum(problem) -> float:
    """Richardson extrapolation (second order) of the exact method at 800 and 1600 time steps (m/s^2)."""
    from peakforce_ros.cm_planner import PlannerOptions, plan

    coarse = plan(problem, PlannerOptions(time_steps=800)).peak_accel
    fine = plan(problem, PlannerOptions(time_steps=1600)).peak_accel
    return fine - (coarse - fine) / 3.0


def load_average_text() -> str:
    """The machine's load averages over 1, 5 and 15 minutes, e.g. ``"0.52, 0.61, 0.70"``."""
    try:
        return ", ".join(f"{value:.2f}" for value in os.getloadavg())
    except OSError:
        return "unknown"


def percentile_ms(seconds, q: float) -> float:
    """The ``q``-th percentile (0..100) of ``seconds``, in milliseconds."""
    import numpy as np

    return 1e3 * float(np.percentile(np.asarray(seconds, dtype=float), q))


def _interleaved_runs(problem, methods: dict, repeats: dict, description: str) -> dict:
    """``{name: (last plan, [solve_time_s, ...], [CPU s, ...])}``: one run of every method in turn until
    each has its repeats. CPU time (``time.process_time``) is this process's alone: on a loaded
    machine it grows far less than the wall time."""
    import time

    from peakforce_ros.cm_planner import plan

    results = {name: (None, [], []) for name in methods}
    rounds = max(repeats.values())
    for index in _progress(range(rounds), rounds, description):
        for name, options in methods.items():
            if index < repeats[name]:
                started = time.process_time()
                result = plan(problem, options)
                cpu = time.process_time() - started
                _, walls, cpus = results[name]
                results[name] = (result, walls + [result.solve_time_s], cpus + [cpu])
    return results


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
    parser.add_argument("--paper-repeats", type=int, default=21, help="runs of the paper and lp methods per scenario (default 21)")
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

    methods = {
        "paper": PlannerOptions(method="paper", circle_segments=5, via_samples=18),
        "lp": PlannerOptions(method="lp", circle_segments=5, via_samples=18),
        "exact": PlannerOptions(method="exact"),
    }
    repeats = {"paper": args.paper_repeats, "lp": args.paper_repeats, "exact": args.exact_repeats}
    exact_options = methods["exact"]
    print(f"machine: {machine_description()}; load average {load_average_text()} (1, 5, 15 min)")
    print("paper: n = 5, 18 intervals, forward Euler on the via grid, bisection (rel. tol 1e-6) over HiGHS LPs"
          " (highspy; each via time's LP loaded once, warm-started)")
    print("lp: the same polygon and via grid, M an LP variable (one HiGHS LP per via time), zero-order hold")
    print(
        f"exact: second-order cones (Clarabel), ZOH, {exact_options.resolved_time_steps} time steps, "
        f"coarse pass {exact_options.resolved_coarse_time_steps} steps x {exact_options.resolved_via_samples} intervals, "
        "then secant search on dM/dT_obs"
    )
    print(f"{args.paper_repeats} runs of paper and lp, {args.exact_repeats} of exact, interleaved; "
          "time = planner wall time\n")
    print("| scenario | method | M (m/s^2) | vs converged | T_obs (s) | solver calls | median (ms) | p95 (ms) "
          "| exact faster by | median CPU (ms) | exact faster by (CPU) |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for scenario in scenarios:
        problem = scenario.problem
        optimum = converged_optimum(problem)
        results = _interleaved_runs(problem, methods, repeats, scenario.name)
        exact_median = statistics.median(results["exact"][1])
        exact_cpu = statistics.median(results["exact"][2])
        for name, (result, seconds, cpus) in results.items():
            median, cpu = statistics.median(seconds), statistics.median(cpus)
            ratio = "" if name == "exact" else f"{median / exact_median:.1f}x"
            cpu_ratio = "" if name == "exact" else f"{cpu / exact_cpu:.1f}x"
            print(
                f"| {scenario.name} | {result.method} | {result.peak_accel:.5f} | "
                f"{100 * (result.peak_accel / optimum - 1):+.3f} % | {result.via_times[0]:.4f} | "
                f"{result.solver_calls} | {1e3 * median:.2f} | {percentile_ms(seconds, 95):.2f} | {ratio} | "
                f"{1e3 * cpu:.2f} | {cpu_ratio} |"
            )
        print(f"| {scenario.name} | converged (800/1600 steps, extrapolated) | {optimum:.5f} | | | | | | | | |")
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
    print(f"\nload average {load_average_text()} (1, 5, 15 min)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
