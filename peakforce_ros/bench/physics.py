"""Benchmark of the physics layer: simulation speed, and ``sim_arm`` against the wall clock.

``peakforce-bench-physics [--repeats N] [--no-drift] [--drift-duration S] [--random N [--seed S]]`` prints

- per robot scenario (the paper's two-link maneuver, ur5_box, panda_box, no gravity): the median
  wall time of tracking the plan in MuJoCo at 1 kHz (computed torque, fixed mount, the F/T sensor
  read every step, the records turned into base-frame samples; model building timed apart) and
  the ratio simulated time / wall time, and the same in the process's CPU time (what a loaded
  machine inflates far less). The exit code is 0 when the wall-time ratios, the drift and (with
  ``--random``) the random maneuvers' sensor verdicts meet the targets.
  Targets: >= 20x real time for the two-link arm, >= 5x for UR5 and Panda;
- ``sim_arm`` executing a ``--drift-duration`` s maneuver (default 10 s) while the planner plans
  beside it (:mod:`peakforce_ros.ros.sim_clock`): the growth of the simulation's lag behind the
  wall clock over the maneuver, relative to its duration. Target: < 1 %. Needs the ROS set-up
  (``source scripts/env.sh``);
- with ``--random N``: the simulated sensor against the plan on random maneuvers, N scenes per robot
  (UR5, Panda) and box count (none, 1-3), drawn by the random benchmark's scene generator
  (:func:`peakforce_ros.bench.random_maneuvers.make_scenes`, ``--seed``, default 1; 3 s rest to rest,
  no gravity) and planned with the default options. Each plan is tracked at 1 kHz (fixed mount,
  computed torque) twice, with the sensor read at the simulated motion's state at each step (what
  ``sim_arm`` publishes) and at the integrator's state inside ``mj_step2`` (MuJoCo's own reading,
  first order in the step; :data:`peakforce_ros.sim.arm.SENSOR_STATES`), and compared with the planned
  profile by the checker's function (:func:`peakforce_ros.robot.sensor_check.compare_sensor_wrench`)
  and verdict rule at its default tolerances (from the checker's parameters): the distribution of the
  relative peak error (median, p95, max), the largest RMS error, and the OK / WARN / ERROR counts.
  The simulation's error is told from the plan's by the checker's planned check
  (:func:`peakforce_ros.ros.checker_node.check_planned`, :func:`~peakforce_ros.ros.checker_node.planned_verdict`):
  RNEA on the motion the controller executes (the plan's quintic interpolation at 1 kHz) against the plan's
  profile, within ``warn_tolerance`` (1 %). The table gives the sensor's peak against that motion's, the
  largest planned-check error, how many plans the planned check flags (a profile that misses its own
  motion's peak; the sensor then measures the motion, not the profile), and the sensor WARN and ERROR
  verdicts on the plans it passes. Target: none of those with the motion's state.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time

import numpy as np

from peakforce_ros.scenarios.files import load_scenario_file, scenario_folder
from peakforce_ros.scenarios.robot import RobotScenario

SCENARIOS = ("paper_two_link.yaml", "ur5_box.yaml", "panda_box.yaml")
TARGETS = {"paper_two_link": 20.0, "ur5_box": 5.0, "panda_box": 5.0}
DRIFT_TARGET = 0.01
RANDOM_ROBOTS = ("ur5", "panda")
RANDOM_BOXES = ((0, 0), (1, 3))
VERDICTS = ("OK", "WARN", "ERROR")


def simulation_speed(path, repeats: int) -> dict:
    """Median build and tracking times (s) and the real-time factor of one scenario's plan."""
    from peakforce_ros.sim import SimulatedArm, track_trajectory

    scenario = RobotScenario(load_scenario_file(path), path, default_name=os.path.basename(path))
    result = scenario.plan()
    builds, runs, cpu = [], [], []
    for _ in range(repeats):
        started = time.perf_counter()
        arm = SimulatedArm(scenario.robot, q_start=scenario.q_start)
        builds.append(time.perf_counter() - started)
        started, started_cpu = time.perf_counter(), time.process_time()
        record = track_trajectory(scenario.robot, result.trajectory, arm=arm)
        runs.append(time.perf_counter() - started)
        cpu.append(time.process_time() - started_cpu)
    build = statistics.median(builds)
    tracking = statistics.median(runs)
    tracking_cpu = statistics.median(cpu)
    simulated = float(record.t[-1] + record.t[1] - record.t[0])
    return {"name": scenario.name, "simulated": simulated, "steps": len(record.t), "build": build,
            "tracking": tracking, "factor": simulated / tracking, "tracking_cpu": tracking_cpu,
            "cpu_factor": simulated / tracking_cpu, "peak": record.peak_force,
            "planned": result.peak_base_force}


def checker_tolerances() -> dict:
    """The checker's default tolerances (relative) from its parameter declarations: ``sensor_warn_tolerance``,
    ``sensor_error_tolerance``, ``sensor_rms_tolerance`` (the sensor check), ``warn_tolerance``,
    ``error_tolerance``, ``drift_tolerance`` and ``check_rate`` (Hz; the planned check)."""
    from peakforce_ros.ros.parameters import CHECKER_PARAMETERS

    names = ("sensor_warn_tolerance", "sensor_error_tolerance", "sensor_rms_tolerance", "warn_tolerance",
             "error_tolerance", "drift_tolerance", "check_rate")
    return {spec.name: float(spec.default) for spec in CHECKER_PARAMETERS if spec.name in names}


def sensor_verdict(comparison, tolerances: dict) -> str:
    """``OK``, ``WARN`` or ``ERROR`` for a :class:`~peakforce_ros.robot.sensor_check.SensorComparison`, by
    the checker's rule (:func:`peakforce_ros.ros.checker_node.sensor_verdict`) at ``tolerances``
    (:func:`checker_tolerances`)."""
    from peakforce_ros.ros.checker_node import sensor_verdict as checker_sensor_verdict
    from peakforce_ros.ros.diagnostics import LEVEL_NAMES

    level, _ = checker_sensor_verdict(comparison, tolerances["sensor_warn_tolerance"],
                                      tolerances["sensor_error_tolerance"], tolerances["sensor_rms_tolerance"])
    return LEVEL_NAMES[level]


def random_sensor_agreement(scenes: int, seed: int, progress=None) -> list:
    """The random-maneuver section (see the module docstring): one row per robot, box count and
    sensor state, with the scenes' relative peak errors and verdicts."""
    from peakforce_ros.bench.random_maneuvers import DURATION, load_robot, make_scenes
    from peakforce_ros.errors import PeakforceError
    from peakforce_ros.robot import plan_maneuver
    from peakforce_ros.ros import messages
    from peakforce_ros.ros.checker_node import check_planned, planned_verdict
    from peakforce_ros.robot.sensor_check import compare_sensor_wrench
    from peakforce_ros.sim import SimulatedArm, track_trajectory
    from peakforce_ros.sim.arm import SENSOR_STATES

    tolerances = checker_tolerances()
    rows = []
    for name in RANDOM_ROBOTS:
        robot = load_robot(name)
        arms = {state: SimulatedArm(robot, sensor_state=state) for state in SENSOR_STATES}
        for boxes in RANDOM_BOXES:
            found = {state: {"errors": [], "rms": [], "verdicts": [], "worst": None, "simulation": []}
                     for state in SENSOR_STATES}
            refused, interpolation, flagged = 0, [], []
            for scene in make_scenes(robot, scenes, boxes, seed):
                try:
                    result = plan_maneuver(robot, scene.q_start, scene.q_goal, DURATION, boxes=scene.boxes)
                except PeakforceError:
                    refused += 1
                    continue
                planned = result.base_wrench
                # The checker's planned check: the motion the controller executes (the samples' quintic
                # interpolation at 1 kHz) against the plan's profile.
                samples = result.trajectory
                check = check_planned(robot, messages.TrajectoryArrays(list(robot.joint_names), samples.t, samples.positions,
                                                                       samples.velocities, samples.accelerations),
                                      planned, tolerances["check_rate"], (0.0, 0.0, 0.0))
                executed_peak = check.measured_peak_force
                interpolation.append(check.relative_error)
                flagged.append(bool(planned_verdict(check, tolerances["warn_tolerance"], tolerances["error_tolerance"],
                                                    tolerances["drift_tolerance"])[1]))
                for state in SENSOR_STATES:
                    record = track_trajectory(robot, result.trajectory, arm=arms[state])
                    comparison = compare_sensor_wrench(planned.t, planned.force, record.t, record.force)
                    figures = found[state]
                    figures["errors"].append(comparison.relative_peak_error)
                    figures["rms"].append(comparison.relative_rms_error)
                    figures["verdicts"].append(sensor_verdict(comparison, tolerances))
                    figures["simulation"].append(abs(comparison.measured_peak_force - executed_peak) / executed_peak)
                    if figures["worst"] is None or comparison.relative_peak_error > figures["worst"][1]:
                        figures["worst"] = (scene.index, comparison.relative_peak_error, comparison.planned_peak_force)
                if progress is not None:
                    progress(name, boxes, scene, {state: found[state]["errors"][-1] for state in SENSOR_STATES})
            for state in SENSOR_STATES:
                figures = found[state]
                errors = np.asarray(figures["errors"])
                rows.append({
                    "robot": name, "boxes": f"{boxes[0]}" if boxes[0] == boxes[1] else f"{boxes[0]}-{boxes[1]}",
                    "scenes": scenes, "planned": len(errors), "refused": refused, "state": state,
                    "median": float(np.median(errors)) if len(errors) else float("nan"),
                    "p95": float(np.percentile(errors, 95)) if len(errors) else float("nan"),
                    "max": float(errors.max()) if len(errors) else float("nan"),
                    "rms_max": float(max(figures["rms"])) if figures["rms"] else float("nan"),
                    "simulation_max": float(max(figures["simulation"])) if figures["simulation"] else float("nan"),
                    "interpolation_max": float(max(interpolation)) if interpolation else float("nan"),
                    "planned_flagged": sum(flagged),
                    "verdicts_of_passed": {v: sum(1 for verdict, bad in zip(figures["verdicts"], flagged)
                                                  if verdict == v and not bad) for v in VERDICTS},
                    "verdicts": {v: figures["verdicts"].count(v) for v in VERDICTS},
                    "worst": figures["worst"],
                })
    return rows


def format_random_rows(rows) -> list:
    """Markdown lines of the random-maneuver section's table."""
    lines = ["| robot | boxes | planned / scenes | sensor read at | relative peak error: median | p95 | max "
             "| largest RMS error | OK | WARN | ERROR | worst scene (planned peak) | sensor vs the executed motion's "
             "RNEA peak: max | planned check: plan's 1 kHz peak vs its profile, max | plans the planned check flags "
             "| sensor WARN + ERROR on the other plans |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for row in rows:
        worst = row["worst"]
        worst_text = "-" if worst is None else f"#{worst[0]} ({worst[2]:.4g} N)"
        lines.append(
            f"| {row['robot']} | {row['boxes']} | {row['planned']} / {row['scenes']} | {row['state']} | "
            f"{100 * row['median']:.4f} % | {100 * row['p95']:.4f} % | {100 * row['max']:.4f} % | "
            f"{100 * row['rms_max']:.4f} % | {row['verdicts']['OK']} | {row['verdicts']['WARN']} | "
            f"{row['verdicts']['ERROR']} | {worst_text} | {100 * row['simulation_max']:.4f} % | "
            f"{100 * row['interpolation_max']:.3f} % | {row['planned_flagged']} | "
            f"{row['verdicts_of_passed']['WARN'] + row['verdicts_of_passed']['ERROR']} |")
    return lines


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="peakforce-bench-physics", description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=7, help="runs per scenario (median), default %(default)s")
    parser.add_argument("--no-drift", action="store_true", help="skip the sim_arm real-time measurement (no ROS)")
    parser.add_argument("--drift-duration", type=float, default=10.0, help="maneuver of the drift run (s)")
    parser.add_argument("--random", type=int, default=0, metavar="N",
                        help="also the sensor against the plan on N random scenes per robot and box count (default 0: none)")
    parser.add_argument("--seed", type=int, default=1, help="seed of the random scenes (default %(default)s)")
    parser.add_argument("--verbose", action="store_true", help="one line per random scene on stderr")
    args = parser.parse_args(argv)
    if args.repeats < 1 or not args.drift_duration > 1.0 or args.random < 0:
        print(f"peakforce-bench-physics: --repeats must be >= 1, --drift-duration > 1 s and --random >= 0, got "
              f"{args.repeats}, {args.drift_duration}, {args.random}", file=sys.stderr)
        return 2
    print(f"# peakforce-bench-physics {' '.join(sys.argv[1:] if argv is None else argv)}")
    print(f"# load average at start: {' '.join(f'{v:.2f}' for v in os.getloadavg())}")
    print("| scenario | simulated (s) | steps | model build (ms) | tracking, wall (ms) | sim / wall time | "
          "tracking, CPU (ms) | sim / CPU time | target | sensor peak (N) | planned peak (N) |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    met = True
    for name in SCENARIOS:
        row = simulation_speed(str(scenario_folder() / name), args.repeats)
        target = TARGETS.get(row["name"], 1.0)
        met &= row["factor"] >= target
        print(f"| {row['name']} | {row['simulated']:.3f} | {row['steps']} | {1e3 * row['build']:.1f} | "
              f"{1e3 * row['tracking']:.1f} | {row['factor']:.1f}x | {1e3 * row['tracking_cpu']:.1f} | "
              f"{row['cpu_factor']:.1f}x | >= {target:g}x | {row['peak']:.5g} | {row['planned']:.5g} |")
    if not args.no_drift:
        from peakforce_ros.ros.sim_clock import measure_sim_arm_drift

        drift = measure_sim_arm_drift(args.drift_duration)
        met &= abs(drift.drift) < DRIFT_TARGET
        print()
        print(f"sim_arm, {drift.duration:g} s maneuver while the planner answered {drift.plans} requests: "
              f"{drift.messages} of {drift.expected} sensor messages; lag behind the wall clock "
              f"(smallest) {1e3 * drift.lag_start:.1f} ms in the first 0.5 s, {1e3 * drift.lag_end:.1f} ms in the last "
              f"(max {1e3 * drift.max_lag:.1f} ms): drift {100 * drift.drift:.3f} % (target < {100 * DRIFT_TARGET:g} %); "
              f"with the median lag, delivery to this process included: {100 * drift.median_drift:.3f} %")
    if args.random:
        def progress(name, boxes, scene, errors):
            if args.verbose:
                text = ", ".join(f"{state} {100 * error:.4f} %" for state, error in errors.items())
                print(f"{name} {boxes} #{scene.index}: {text}", file=sys.stderr)

        started, started_cpu = time.perf_counter(), time.process_time()
        rows = random_sensor_agreement(args.random, args.seed, progress)
        met &= all(row["verdicts_of_passed"]["OK"] == row["planned"] - row["planned_flagged"]
                   for row in rows if row["state"] == "motion")
        print()
        print(f"Sensor vs plan on random maneuvers (--random {args.random} --seed {args.seed}; 3 s, no gravity, 1 kHz, "
              f"fixed mount), {time.perf_counter() - started:.0f} s wall, {time.process_time() - started_cpu:.0f} s CPU:")
        print("\n".join(format_random_rows(rows)))
    print(f"# load average at end: {' '.join(f'{v:.2f}' for v in os.getloadavg())}")
    return 0 if met else 1


if __name__ == "__main__":
    sys.exit(main())
