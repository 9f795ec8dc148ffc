"""Benchmark of the physics layer: simulation speed, and ``sim_arm`` against the wall clock.

``peakforce-bench-physics [--repeats N] [--no-drift] [--drift-duration S]`` prints

- per robot scenario (the paper's two-link maneuver, ur5_box, panda_box, no gravity): the median
  wall time of tracking the plan in MuJoCo at 1 kHz (computed torque, fixed mount, the F/T sensor
  read every step, the records turned into base-frame samples; model building timed apart) and
  the ratio simulated time / wall time, and the same in the process's CPU time (what a loaded
  machine inflates far less). The exit code is 0 when the wall-time ratios and the drift meet the targets.
  Targets: >= 20x real time for the two-link arm, >= 5x for UR5 and Panda;
- ``sim_arm`` executing a ``--drift-duration`` s maneuver (default 10 s) while the planner plans
  beside it (:mod:`peakforce_ros.ros.sim_clock`): the growth of the simulation's lag behind the
  wall clock over the maneuver, relative to its duration. Target: < 1 %. Needs the ROS set-up
  (``source scripts/env.sh``).
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time

from peakforce_ros.scenarios.files import load_scenario_file, scenario_folder
from peakforce_ros.scenarios.robot import RobotScenario

SCENARIOS = ("paper_two_link.yaml", "ur5_box.yaml", "panda_box.yaml")
TARGETS = {"paper_two_link": 20.0, "ur5_box": 5.0, "panda_box": 5.0}
DRIFT_TARGET = 0.01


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


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="peakforce-bench-physics", description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=7, help="runs per scenario (median), default %(default)s")
    parser.add_argument("--no-drift", action="store_true", help="skip the sim_arm real-time measurement (no ROS)")
    parser.add_argument("--drift-duration", type=float, default=10.0, help="maneuver of the drift run (s)")
    args = parser.parse_args(argv)
    if args.repeats < 1 or not args.drift_duration > 1.0:
        print(f"peakforce-bench-physics: --repeats must be >= 1 and --drift-duration > 1 s, got {args.repeats}, "
              f"{args.drift_duration}", file=sys.stderr)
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
    print(f"# load average at end: {' '.join(f'{v:.2f}' for v in os.getloadavg())}")
    return 0 if met else 1


if __name__ == "__main__":
    sys.exit(main())
