"""``peakforce-plan SCENARIO.yaml [--method paper|lp|exact] [--circle-segments N] [--time-steps K]
[--via-samples I] [--json] [--plot DIR]``

Plans the scenario and prints the result. Command-line options override the scenario's
``planner`` settings. A scenario with a top-level ``robot`` key is handed to
``run_robot`` (scenario loading in ``peakforce_ros.scenarios.robot``, imported only then);
everything else is a CM-space scenario (``peakforce_ros.scenarios.cm``).

Exit codes: 0 planned, 1 infeasible (a result, printed as such), 2 bad input (one-line error
on stderr naming the problem).

``--json`` prints one JSON object: ``method``, ``peak_accel`` (m/s^2), ``peak_force`` (N),
``via_times`` (s), ``feasible``, ``reason``, ``solve_time_s`` (the planner's own wall time; no
imports or file reading), ``solver_calls``, and the settings used.
"""

from __future__ import annotations

import argparse
import json
import math
import sys

from peakforce_ros.errors import PeakforceError

PROG = "peakforce-plan"
#: Rate (Hz) of the checked base wrench in the figures: what a controller executes, resampled.
CHECK_RATE_HZ = 1000.0


class _OneLineErrors(argparse.ArgumentParser):
    """Usage errors as one line on stderr, exit code 2 (like every other bad input)."""

    def error(self, message):
        self.exit(2, f"{self.prog}: error: {message}\n")


def build_parser() -> argparse.ArgumentParser:
    parser = _OneLineErrors(
        prog=PROG, description="Plan a maneuver that minimises the peak base reaction force."
    )
    parser.add_argument("scenario", help="scenario YAML file (CM space, or a robot scenario with 'robot:')")
    parser.add_argument("--method", choices=["paper", "lp", "exact"], help="planner method (default: the scenario's, else exact)")
    parser.add_argument("--circle-segments", type=int, metavar="N", help="polygon segments per quadrant (paper, lp), 1..64")
    parser.add_argument("--time-steps", type=int, metavar="K", help="time steps of the transcription, 4..5000")
    parser.add_argument("--via-samples", type=int, metavar="I", help="intervals of the via-time grid, 1..1000")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument("--plot", metavar="DIR", help="write figures (PNG) into DIR")
    return parser


def _number(value):
    value = float(value)
    return value if math.isfinite(value) else None


def cm_result_dict(scenario, options, cm_plan) -> dict:
    """The JSON-ready summary of a CM plan."""
    return {
        "scenario": scenario.name,
        "method": cm_plan.method,
        "feasible": bool(cm_plan.feasible),
        "reason": cm_plan.reason,
        "peak_accel": _number(cm_plan.peak_accel),
        "peak_force": _number(cm_plan.peak_force),
        "via_times": [float(t) for t in cm_plan.via_times],
        "duration": float(cm_plan.duration),
        "mass": float(cm_plan.mass),
        "solve_time_s": float(cm_plan.solve_time_s),
        "solver_calls": int(cm_plan.solver_calls),
        "time_steps": int(cm_plan.time_steps),
        "via_samples": int(options.resolved_via_samples),
        "circle_segments": cm_plan.circle_segments,
        "discretisation": cm_plan.discretisation,
        "mode": "minimum_time" if scenario.peak_force_limit is not None else "fixed_duration",
    }


def _print_text(summary: dict) -> None:
    print(f"scenario:     {summary['scenario']}")
    print(f"method:       {summary['method']} ({summary['discretisation']}, {summary['time_steps']} time steps"
          + (f", n = {summary['circle_segments']}" if summary["circle_segments"] else "") + ")")
    if not summary["feasible"]:
        print(f"infeasible:   {summary['reason']}")
        return
    print(f"duration:     {summary['duration']:.6g} s")
    print(f"peak accel:   {summary['peak_accel']:.6f} m/s^2")
    print(f"peak force:   {summary['peak_force']:.6f} N  (mass {summary['mass']:g} kg)")
    if summary["via_times"]:
        print("via times:    " + ", ".join(f"{t:.5f}" for t in summary["via_times"]) + " s")
    print(f"solve time:   {summary['solve_time_s'] * 1e3:.2f} ms, {summary['solver_calls']} solver calls")


def run_cm(data: dict, args) -> int:
    """Plan a CM-space scenario (already parsed) with the command-line overrides in ``args``."""
    import numpy as np

    from peakforce_ros.cm_planner import minimum_time, plan, via_time_curve
    from peakforce_ros.scenarios.cm import cm_scenario_from_dict

    scenario = cm_scenario_from_dict(data, default_name=str(args.scenario))
    options = scenario.options(
        method=args.method, circle_segments=args.circle_segments, time_steps=args.time_steps, via_samples=args.via_samples
    )
    if scenario.peak_force_limit is not None:
        cm_plan = minimum_time(scenario.problem, scenario.peak_force_limit, options)
    else:
        cm_plan = plan(scenario.problem, options)
    summary = cm_result_dict(scenario, options, cm_plan)
    if args.json:
        print(json.dumps(summary))
    else:
        _print_text(summary)
    if args.plot and cm_plan.feasible:
        from peakforce_ros.viz.cm_figures import write_cm_figures

        problem = scenario.problem
        if scenario.peak_force_limit is not None:
            from peakforce_ros.cm_planner.planner import rescaled_problem

            problem = rescaled_problem(problem, cm_plan.duration)
        via_curve = None
        if problem.vias and options.method == "exact":
            # the exact method samples its curve on a coarse grid; draw it at full resolution
            low, high = problem.vias[0].window(problem.duration)
            times = np.linspace(low, high, 41)[1:-1]
            via_curve = (times, via_time_curve(problem, options, times, cm_plan.via_times[1:]))
        for path in write_cm_figures(cm_plan, problem, args.plot, prefix=f"{scenario.name}_{cm_plan.method}", via_curve=via_curve):
            print(f"wrote {path}", file=sys.stderr if args.json else sys.stdout)
    return 0 if cm_plan.feasible else 1


def _print_robot_text(summary: dict) -> None:
    import numpy as np

    print(f"scenario:        {summary['scenario']}  (robot {summary['robot']})")
    print(f"method:          {summary['method']}"
          + (f" ({summary['discretisation']})" if summary.get("discretisation") else ""))
    if not summary["feasible"]:
        print(f"no plan:         {summary['reason']}")
        return
    print(f"duration:        {summary['duration']:.6g} s, {len(summary['trajectory']['t'])} samples")
    print(f"peak base force: {summary['peak_base_force']:.6f} N  (CM plan {summary['peak_force']:.6f} N, "
          f"mass {summary['mass']:.6g} kg)")
    print(f"peak base torque:{summary['peak_base_torque']:10.6f} N m")
    if summary["via_times"]:
        print("via times:       " + ", ".join(f"{t:.4f}" for t in summary["via_times"]) + " s")
        for via in summary["cm_vias"]:
            print(f"  via {via['kind']:8s} {np.round(via['position'], 4).tolist()}"
                  + (f" along {np.round(via['direction'], 4).tolist()}" if via["direction"] else ""))
    print(f"iterations:      {summary['iterations']}, {summary['collision_checks']} collision checks")
    print(f"solve time:      {summary['solve_time_s'] * 1e3:.1f} ms (whole pipeline)")


def run_robot(data: dict, args) -> int:
    """Plan a robot scenario for ``peakforce-plan``; returns the exit code (0 planned, 1 no plan).

    Input errors raise (the CLI prints them, exit 2); an infeasible CM problem, no collision-free
    plan or a timeout is a result: printed, exit code 1.
    """
    import time
    from pathlib import Path

    from peakforce_ros.errors import InfeasibleError, NoCollisionFreePlanError, PlanningTimeoutError
    from peakforce_ros.scenarios.robot import RobotScenario, failure_dict, result_dict

    path = getattr(args, "scenario", None)
    scenario = RobotScenario(data, path, default_name=Path(str(path)).stem if path else "scenario")
    options = scenario.options(
        method=getattr(args, "method", None), circle_segments=getattr(args, "circle_segments", None),
        time_steps=getattr(args, "time_steps", None), via_samples=getattr(args, "via_samples", None),
    )
    started = time.perf_counter()
    try:
        result = scenario.plan(options)
    except (InfeasibleError, NoCollisionFreePlanError, PlanningTimeoutError) as error:
        summary = failure_dict(scenario, options, error, time.perf_counter() - started)
        if getattr(args, "json", False):
            print(json.dumps(summary))
        else:
            _print_robot_text(summary)
        return 1
    summary = result_dict(scenario, options, result, time.perf_counter() - started)
    if getattr(args, "json", False):
        print(json.dumps(summary))
    else:
        _print_robot_text(summary)
    if getattr(args, "plot", None):
        for figure in write_robot_figures(result, scenario, options, args.plot):  # after planning: not in solve_time_s
            print(f"wrote {figure}", file=sys.stderr if getattr(args, "json", False) else sys.stdout)
    return 0


def write_robot_figures(result, scenario, options, directory) -> list:
    """The figures of a planned robot scenario: the checked wrench (RNEA on the 1 kHz quintic
    resampling), the via curve on a fine grid and the boxes in the root frame (a box given in a frame
    fixed to the root, ``frame: table``, where the planner placed it) are computed here, then drawn."""
    from peakforce_ros.robot import interpolated_base_wrench
    from peakforce_ros.robot.obstacles import validate_boxes
    from peakforce_ros.robot.via_curve import maneuver_via_curve
    from peakforce_ros.viz.robot_figures import ManeuverFigureData, write_maneuver_figures

    _, checked = interpolated_base_wrench(scenario.robot, result.trajectory, CHECK_RATE_HZ, options.gravity)
    data = ManeuverFigureData.from_result(result, scenario.robot, checked, validate_boxes(scenario.boxes, scenario.robot),
                                          options.gravity,
                                          maneuver_via_curve(result, scenario.robot, options))
    return write_maneuver_figures(data, directory, prefix=f"{scenario.name}_{options.method}")


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        from peakforce_ros.scenarios.files import is_robot_scenario, load_scenario_file

        data = load_scenario_file(args.scenario)
        if is_robot_scenario(data):
            return run_robot(data, args)
        return run_cm(data, args)
    except PeakforceError as exc:
        message = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        print(f"{PROG}: error: {message}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
