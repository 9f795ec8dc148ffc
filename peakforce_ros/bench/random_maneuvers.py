"""``peakforce-bench-random``: the planner on random rest-to-rest maneuvers, against what a user would run.

Scenes (fixed by ``--seed``, the robot and the box count): the start uniform inside the joint
limits, the goal within +-1.2 rad of it per joint (clipped to the limits), ``duration`` 3 s, no
gravity; K boxes (cubes, edge 5-15 % of the robot's size) centred on a link of the straight
joint motion at a random 30-70 % of it; the start and the goal at least 3 cm clear of every
box (boxes drawn again until they are), and neither in self-collision (robots with an SRDF) nor with
a geometry wholly inside a link's collision mesh (which the planner refuses as in collision).

Methods, all rest to rest in the same duration, all measured by one yardstick
(:func:`peakforce_ros.compare.yardstick.measure`: the controller's quintic interpolation at
1 kHz, RNEA base force; every 1 kHz configuration checked against the boxes and, for robots with
an SRDF, against the robot itself, touching counts):

- ``peakforce``: :func:`peakforce_ros.robot.plan_maneuver` with default options;
- ``min-jerk``: quintic on the straight joint line;
- ``toppra``: the force-minimal TOPP-RA timing of the straight joint line
  (:func:`peakforce_ros.robot.retiming.retime_min_peak_force` with ``method="toppra"``, URDF velocity limits);
- ``ompl+toppra``: what a MoveIt user would run: OMPL RRTConnect (5 s budget, seeded per scene)
  with simplification (:func:`peakforce_ros.robot.sampling.sample_collision_free_path`), then
  the same force-minimal re-timing.

A peer counts on a scene only when it produced a motion that is collision-free at 1 kHz. Every
plan of ``peakforce`` is re-checked: its reported peak against RNEA on its own samples (1e-6
relative), collision-free at 1 kHz, joint speeds within the URDF limits at 1 kHz; a plan that
fails the re-check is listed, not counted as planned.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import os
import statistics
import sys
import time
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from peakforce_ros.compare.min_jerk import min_jerk_trajectory
from peakforce_ros.compare.trajectory import PeerTrajectory
from peakforce_ros.compare.yardstick import YARDSTICK_RATE_HZ, measure
from peakforce_ros.bench.planner import machine_description
from peakforce_ros.errors import PeakforceError
from peakforce_ros.robot import (CollisionChecker, ManeuverOptions, ObstacleBox, RobotModel, plan_maneuver,
                                 quintic_resample)
from peakforce_ros.robot.enclosure import enclosed_pairs
from peakforce_ros.robot.obstacles import validate_boxes
from peakforce_ros.robot.retiming import retime_min_peak_force
from peakforce_ros.robot.sampling import sample_collision_free_path
from peakforce_ros.robot.sampling_workers import default_worker_count, workers_for
from peakforce_ros.robot.strategies import SAMPLING_SEEDS
from peakforce_ros.scenarios.robot import shipped_robot

ROBOTS = ("ur5", "panda", "two_link")
OURS = "peakforce"
PEERS = ("min-jerk", "toppra", "ompl+toppra")
DURATION = 3.0
GOAL_SPREAD = 1.2  # rad, per joint
START_GOAL_CLEARANCE = 0.03  # m
BOX_EDGE = (0.05, 0.15)  # fraction of RobotModel.reach_scale
BOX_SPAN = (0.3, 0.7)  # fraction of the straight motion
OMPL_BUDGET_S = 5.0
#: Relative difference below which two peaks count as equal ("above" counts only larger ones).
TIE_TOLERANCE = 1e-3
PEAK_RECHECK_TOLERANCE = 1e-6


def load_robot(name: str) -> RobotModel:
    """The robot as its shipped scenario configures it (the Panda with its fingers locked)."""
    if name not in ROBOTS:
        raise SystemExit(f"unknown robot {name!r}; choose from {', '.join(ROBOTS)}")
    return shipped_robot(name)


def parse_box_counts(text: str) -> tuple[int, int]:
    """``"2"`` -> (2, 2); ``"1-3"`` -> (1, 3)."""
    try:
        low, _, high = text.partition("-")
        low, high = int(low), int(high or low)
    except ValueError:
        raise argparse.ArgumentTypeError(f"box count must be K or K1-K2 (e.g. 0 or 1-3), got {text!r}") from None
    if low < 0 or high < low:
        raise argparse.ArgumentTypeError(f"box count must be K or K1-K2 with 0 <= K1 <= K2, got {text!r}")
    return low, high


@dataclass
class Scene:
    index: int
    q_start: np.ndarray
    q_goal: np.ndarray
    boxes: tuple
    seed: int


def _bones(robot, q):
    """Segments (a, b) in the base frame along the links at q: from each moving geometry's joint
    origin to the centre of the geometry's bounding box."""
    model, data = robot.model, robot.model.createData()
    pin.forwardKinematics(model, data, q)
    bones = []
    for geom in robot.collision_model.geometryObjects:
        if geom.parentJoint == 0:
            continue
        shape = geom.geometry
        shape.computeLocalAABB()
        joint = data.oMi[geom.parentJoint]
        centre = joint.act(geom.placement.act(np.array(shape.aabb_center)))
        bones.append((np.array(joint.translation), np.array(centre)))
    return bones


def _blocked(checker, q) -> bool:
    """True if ``q`` is in collision for ``checker``, or a geometry lies wholly inside a link's
    closed collision mesh there (:mod:`peakforce_ros.robot.enclosure`; the planner refuses such a
    start or goal as in collision)."""
    return checker.in_collision(q) or bool(enclosed_pairs(checker, q))


def make_scenes(robot, count, boxes, seed) -> list[Scene]:
    """``count`` scenes with between ``boxes[0]`` and ``boxes[1]`` boxes (see the module docstring)."""
    rng = np.random.default_rng([seed, ROBOTS.index(robot.name) if robot.name in ROBOTS else 99, *boxes])
    lower, upper = robot.lower_limits, robot.upper_limits
    scenes = []
    while len(scenes) < count:
        q_start = rng.uniform(lower, upper)
        q_goal = np.clip(q_start + rng.uniform(-GOAL_SPREAD, GOAL_SPREAD, robot.nq), lower, upper)
        itself = CollisionChecker(robot, (), 0.0)  # self-collision, for robots with an SRDF
        if _blocked(itself, q_start) or _blocked(itself, q_goal):
            continue
        k = int(rng.integers(boxes[0], boxes[1] + 1))
        placed = []
        for attempt in range(50 * max(k, 1)):
            if len(placed) == k:
                break
            fraction = rng.uniform(*BOX_SPAN)
            bones = _bones(robot, q_start + fraction * (q_goal - q_start))
            a, b = bones[int(rng.integers(len(bones)))]
            centre = a + rng.uniform() * (b - a)
            edge = rng.uniform(*BOX_EDGE) * robot.reach_scale
            box = ObstacleBox(f"box{len(placed)}", tuple(float(x) for x in centre), size=(edge, edge, edge))
            clear = CollisionChecker(robot, validate_boxes([box], robot), START_GOAL_CLEARANCE)
            if _blocked(clear, q_start) or _blocked(clear, q_goal):
                continue
            placed.append(box)
        if len(placed) < k:
            continue  # no box fits this start and goal: draw another scene
        scenes.append(Scene(len(scenes), q_start, q_goal, tuple(placed), int(rng.integers(2**31 - 1))))
    return scenes


@dataclass
class SceneResult:
    """One scene: ``code`` ("SUCCESS", or the refusal's error type, e.g. ``GoalUnreachableError`` for
    the service's GOAL_UNREACHABLE), the planning time (s), and the
    yardstick peak (N) of every method that produced a collision-free motion (None otherwise)."""

    code: str
    planning_s: float
    message: str = ""
    peaks: dict = field(default_factory=dict)
    recheck: str = ""  # empty when the plan passed the re-check
    strategy: str = ""


def measure_motion(robot, trajectory, scene):
    """The yardstick's measurement of a motion, with ``collision_free`` from one check for every
    method: each 1 kHz configuration of the controller's interpolation against the boxes and
    (robots with an SRDF) the robot itself, touching counts."""
    measurement = measure(robot, trajectory, scene.q_start, scene.q_goal, boxes=scene.boxes)
    _, q, _, _ = quintic_resample(trajectory.t, trajectory.positions, trajectory.velocities,
                                  trajectory.accelerations, YARDSTICK_RATE_HZ)
    checker = CollisionChecker(robot, validate_boxes(scene.boxes, robot), 0.0)
    first = checker.first_collision(q)
    if first < 0:
        return dataclasses.replace(measurement, collision_free=True, first_collision_time=None)
    return dataclasses.replace(measurement, collision_free=False,
                               first_collision_time=float(first) / YARDSTICK_RATE_HZ)


def recheck_plan(robot, scene, result, measurement) -> str:
    """'' when a plan of ours is honest, else what is wrong: reported peak vs RNEA on its samples,
    collisions at 1 kHz, joint speeds over the URDF limits at 1 kHz, start/goal."""
    problems = []
    if not math.isclose(result.peak_base_force, measurement.peak_at_samples, rel_tol=PEAK_RECHECK_TOLERANCE):
        problems.append(f"reported peak {result.peak_base_force:.9g} N, RNEA on its samples "
                        f"{measurement.peak_at_samples:.9g} N")
    if not measurement.collision_free:
        problems.append(f"collides at t = {measurement.first_collision_time:.4g} s")
    if measurement.speed_over_limit > 1.0:
        problems.append(f"joint speed {measurement.speed_over_limit:.4g} x its limit")
    if measurement.start_error > 1e-6 or measurement.goal_error > 1e-6 or measurement.end_speed > 1e-6:
        problems.append("does not run from the start to the goal at rest")
    return "; ".join(problems)


def _samples(result, planning_s) -> PeerTrajectory:
    samples = result.trajectory
    return PeerTrajectory(np.asarray(samples.t), np.asarray(samples.positions), np.asarray(samples.velocities),
                          np.asarray(samples.accelerations), planning_s)


def run_scene(robot, scene, duration=DURATION, ompl_budget_s=OMPL_BUDGET_S, options=None) -> SceneResult:
    """Plan one scene with every method and measure each (see the module docstring)."""
    options = options or ManeuverOptions()
    boxes = scene.boxes
    started = time.perf_counter()
    try:
        result = plan_maneuver(robot, scene.q_start, scene.q_goal, duration, boxes=boxes, options=options)
    except PeakforceError as exc:
        outcome = SceneResult(type(exc).__name__, time.perf_counter() - started, str(exc))
    except Exception as exc:  # a crash is a row of the table, not the end of the run
        outcome = SceneResult(f"crash ({type(exc).__name__})", time.perf_counter() - started, str(exc))
    else:
        planning_s = time.perf_counter() - started
        measurement = measure_motion(robot, _samples(result, planning_s), scene)
        outcome = SceneResult("SUCCESS", planning_s, strategy=getattr(result, "strategy", ""))
        outcome.recheck = recheck_plan(robot, scene, result, measurement)
        outcome.peaks[OURS] = measurement.peak_base_force if not outcome.recheck else None
    rate = options.output_rate_hz
    for peer in PEERS:
        try:
            if peer == "min-jerk":
                trajectory = min_jerk_trajectory(robot, scene.q_start, scene.q_goal, duration, sample_rate_hz=rate)
            else:
                if peer == "toppra":
                    path = [scene.q_start, scene.q_goal]
                else:
                    checker = CollisionChecker(robot, validate_boxes(boxes, robot), options.collision_margin)
                    path = sample_collision_free_path(robot, checker, scene.q_start, scene.q_goal,
                                                      budget_s=ompl_budget_s, seed=scene.seed).path
                # the peers re-time as a TOPP-RA user would: under a force polytope, search on its bound
                retimed = retime_min_peak_force(robot, path, duration, output_rate_hz=rate, method="toppra")
                trajectory = _samples(retimed, 0.0)
        except PeakforceError:
            outcome.peaks[peer] = None
            continue
        peer_measurement = measure_motion(robot, trajectory, scene)
        outcome.peaks[peer] = peer_measurement.peak_base_force if peer_measurement.collision_free else None
    return outcome


def _percentile(values, q):
    return float(np.percentile(np.asarray(values), q)) if values else float("nan")


def summarise(robot_name, boxes, results: list[SceneResult]) -> dict:
    """One row of the table from the scenes' results."""
    planned = [r for r in results if r.code == "SUCCESS" and not r.recheck]
    codes = {}
    for r in results:
        if r.code != "SUCCESS":
            codes[r.code] = codes.get(r.code, 0) + 1
    times = [r.planning_s for r in results]
    row = {
        "robot": robot_name,
        "boxes": f"{boxes[0]}" if boxes[0] == boxes[1] else f"{boxes[0]}-{boxes[1]}",
        "scenes": len(results),
        "planned": len(planned),
        "refusals": codes,
        "recheck_failures": [r.recheck for r in results if r.recheck],
        "ompl_solvable_not_planned": sum(1 for r in results if r.peaks.get("ompl+toppra") is not None
                                         and (r.code != "SUCCESS" or r.recheck)),
        "median_ms": 1e3 * statistics.median(times) if times else float("nan"),
        "p95_ms": 1e3 * _percentile(times, 95),
        "median_peak": statistics.median([r.peaks[OURS] for r in planned]) if planned else float("nan"),
        "strategies": {},
        "peers": {},
    }
    for r in planned:
        if r.strategy:
            row["strategies"][r.strategy] = row["strategies"].get(r.strategy, 0) + 1
    for peer in PEERS:
        solved = [r for r in results if r.peaks.get(peer) is not None]
        both = [r for r in planned if r.peaks.get(peer) is not None]
        ratios = [r.peaks[OURS] / r.peaks[peer] for r in both]
        row["peers"][peer] = {
            "solved": len(solved),
            "compared": len(both),
            "median_peak": statistics.median([r.peaks[peer] for r in solved]) if solved else float("nan"),
            "median_ratio": statistics.median(ratios) if ratios else float("nan"),
            "max_ratio": max(ratios) if ratios else float("nan"),
            "above": sum(1 for x in ratios if x > 1.0 + TIE_TOLERANCE),
        }
    return row


def counted(counts: dict, empty: str = "") -> str:
    """``{"a": 2, "b": 1}`` as "a 2, b 1" (sorted by name) for a table cell; ``empty`` when there are none."""
    return ", ".join(f"{name} {n}" for name, n in sorted(counts.items())) or empty


def markdown_table(columns, rows) -> list:
    """The lines of a Markdown table: the header of ``columns`` (names), its rule, then one line per row
    (each a sequence of cell texts)."""
    return ["| " + " | ".join(columns) + " |", "|" + "---|" * len(columns)] + [
        "| " + " | ".join(str(cell) for cell in row) + " |" for row in rows]


def format_tables(rows) -> str:
    """Two Markdown tables: planning (counts, refusals, times), peak base force against the peers."""
    planning = markdown_table(
        ["robot", "boxes", "scenes", "planned", "refusals", "OMPL-solvable, not planned", "median ms", "p95 ms",
         "re-check failures", "strategies"],
        [[row["robot"], row["boxes"], row["scenes"], row["planned"], counted(row["refusals"], "none"),
          row["ompl_solvable_not_planned"], f"{row['median_ms']:.1f}", f"{row['p95_ms']:.1f}",
          len(row["recheck_failures"]), counted(row["strategies"])] for row in rows])
    peers = markdown_table(
        ["robot", "boxes", "peakforce median peak (N)", "peer", "peer solved collision-free", "compared",
         "peer median peak (N)", "median ours/peer", "max ours/peer", "ours above peer"],
        [[row["robot"], row["boxes"], f"{row['median_peak']:.4g}", peer, stats["solved"], stats["compared"],
          f"{stats['median_peak']:.4g}", f"{stats['median_ratio']:.3f}", f"{stats['max_ratio']:.3f}", stats["above"]]
         for row in rows for peer, stats in row["peers"].items()])
    return "\n".join(planning + [""] + peers)


def run(robots, box_counts, scenes, seed, duration=DURATION, ompl_budget_s=OMPL_BUDGET_S, progress=None, only=None,
        sampling_workers=None):
    """Every (robot, box count) row: ``[(row dict, [SceneResult, ...]), ...]``. ``only``: scene
    indices (as ``--verbose`` numbers them) to run, of the ``scenes`` drawn; None: all.
    ``sampling_workers``: the planner's (``ManeuverOptions.sampling_workers``; None: its default)."""
    rows = []
    options = ManeuverOptions(sampling_workers=sampling_workers)
    count = default_worker_count(SAMPLING_SEEDS) if sampling_workers is None else sampling_workers
    for name in robots:
        robot = load_robot(name)
        workers = workers_for(robot, count)
        if workers is not None:  # started before the first plan is timed, as the planner node starts them
            workers.wait_ready()
        for boxes in box_counts:
            results = []
            for scene in make_scenes(robot, scenes, boxes, seed):
                if only is not None and scene.index not in only:
                    continue
                results.append(run_scene(robot, scene, duration, ompl_budget_s, options))
                if progress is not None:
                    progress(name, boxes, scene, results[-1])
            rows.append((summarise(name, boxes, results), results))
    return rows


def add_scene_arguments(parser, scenes: int) -> None:
    """The scene options (``--robot``, ``--scenes`` (default ``scenes``), ``--boxes``, ``--seed``) of the
    benchmarks on these scenes."""
    parser.add_argument("--robot", nargs="+", default=["ur5", "panda"], choices=ROBOTS, help="robots (default ur5 panda)")
    parser.add_argument("--scenes", type=int, default=scenes, help=f"scenes per row (default {scenes})")
    parser.add_argument("--boxes", nargs="+", type=parse_box_counts, default=[(0, 0), (1, 3)],
                        help="box counts, one row each: K or K1-K2 (default: 0 1-3)")
    parser.add_argument("--seed", type=int, default=1, help="scene seed (default 1)")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="peakforce-bench-random", description=__doc__.splitlines()[0])
    add_scene_arguments(parser, 100)
    parser.add_argument("--quick", action="store_true", help="3 scenes per row, 1 s OMPL budget (a smoke run)")
    parser.add_argument("--verbose", action="store_true", help="one line per scene on stderr")
    parser.add_argument("--sampling-workers", type=int, default=None, metavar="N",
                        help="the planner's sampling worker processes (default: one per further core, "
                             f"{default_worker_count(SAMPLING_SEEDS)} here; 0: none)")
    parser.add_argument("--only", nargs="+", type=int, metavar="INDEX",
                        help="run only these scenes (indices as --verbose numbers them) of the --scenes drawn")
    args = parser.parse_args(argv)
    scenes = 3 if args.quick else args.scenes
    budget = 1.0 if args.quick else OMPL_BUDGET_S
    if scenes < 1:
        parser.error(f"--scenes must be >= 1, got {scenes}")

    def progress(name, boxes, scene, result):
        if args.verbose:
            peaks = ", ".join(f"{k} {'-' if v is None else f'{v:.4g}'}" for k, v in result.peaks.items())
            print(f"{name} {boxes} #{scene.index}: {result.code} {result.strategy} {result.planning_s * 1e3:.0f} ms; "
                  f"{peaks} {result.message[:160]} {result.recheck}", file=sys.stderr)

    started = time.time()
    if args.only is not None and not all(0 <= index < scenes for index in args.only):
        parser.error(f"--only: scene indices must lie in 0..{scenes - 1}, got {args.only}")
    only = None if args.only is None else set(args.only)
    if args.sampling_workers is not None and args.sampling_workers < 0:
        parser.error(f"--sampling-workers must be >= 0, got {args.sampling_workers}")
    rows = run(args.robot, args.boxes, scenes, args.seed, ompl_budget_s=budget, progress=progress, only=only,
               sampling_workers=args.sampling_workers)
    workers = default_worker_count(SAMPLING_SEEDS) if args.sampling_workers is None else args.sampling_workers
    load = os.getloadavg() if hasattr(os, "getloadavg") else (float("nan"),) * 3
    print(f"# peakforce-bench-random --robot {' '.join(args.robot)} --scenes {scenes} --boxes "
          f"{' '.join(r[0]['boxes'] for r in rows[:len(args.boxes)])} --seed {args.seed}"
          f"{' --quick' if args.quick else ''}{'' if only is None else ' --only ' + ' '.join(map(str, args.only))}"
          f"{'' if args.sampling_workers is None else f' --sampling-workers {args.sampling_workers}'}")
    print(f"# {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}, {machine_description()}, load average "
          f"{load[0]:.2f} {load[1]:.2f} {load[2]:.2f} at the end, {time.time() - started:.0f} s, "
          f"{workers} sampling worker process(es)")
    print(format_tables([row for row, _ in rows]))
    for row, results in rows:
        for r in results:
            if r.recheck:
                print(f"RE-CHECK FAILED {row['robot']} {row['boxes']}: {r.recheck}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
