"""RRTConnect seeds drawn in worker processes: the same plans, a dead worker replaced, no CPU while
idle, a cancel that stops them, and no trace of the caller's script in a worker."""

import os
import subprocess
import sys
import textwrap
import threading
import time

import numpy as np
import pytest

from peakforce_ros.errors import PlanningInterruptedError
from peakforce_ros.robot import ObstacleBox, RobotModel, plan_maneuver
from peakforce_ros.robot.joint_limits import JointLimits
from peakforce_ros.robot.maneuver import ManeuverOptions
from peakforce_ros.robot.obstacles import CollisionChecker, validate_boxes
from peakforce_ros.robot.sampling_workers import SamplingWorkers, default_worker_count, workers_for
from peakforce_ros.robot.strategies import SAMPLING_SEEDS

DURATION = 3.0


@pytest.fixture(scope="module")
def ur5_scene():
    """UR5 box scene 5 of peakforce-bench-random (seed 1): planned by the sampled strategy."""
    from peakforce_ros.bench.random_maneuvers import load_robot, make_scenes

    robot = load_robot("ur5")
    return robot, make_scenes(robot, 6, (1, 3), 1)[5]


def _plan(robot, scene, workers):
    return plan_maneuver(robot, scene.q_start, scene.q_goal, DURATION, boxes=scene.boxes,
                         options=ManeuverOptions(sampling_workers=workers))


def _cpu_ticks(pid):
    with open(f"/proc/{pid}/stat") as handle:
        fields = handle.read().rsplit(")", 1)[1].split()
    return int(fields[11]) + int(fields[12])  # utime + stime


def test_default_worker_count_is_one_per_further_core_and_at_most_one_per_further_seed():
    assert default_worker_count(SAMPLING_SEEDS) == max(0, min(SAMPLING_SEEDS - 1, (os.cpu_count() or 1) - 1))
    assert default_worker_count(1) == 0
    assert workers_for(object(), 0) is None


def test_seeds_drawn_in_workers_give_the_plan_drawn_one_after_the_other(ur5_scene):
    robot, scene = ur5_scene
    alone = _plan(robot, scene, 0)
    assert alone.strategy == "sampled_path"
    assert alone.diagnostics.get("sampling_worker_seeds", 0) == 0
    assert workers_for(robot, 1).wait_ready(60.0)
    beside = _plan(robot, scene, 1)
    assert beside.diagnostics["sampling_workers"] == 1
    assert beside.diagnostics["sampling_worker_seeds"] >= 1  # the worker drew some of the five seeds
    assert beside.diagnostics["sampled_seeds"] == alone.diagnostics["sampled_seeds"] == SAMPLING_SEEDS
    assert beside.diagnostics["sampled_peaks"] == alone.diagnostics["sampled_peaks"]
    assert beside.strategy == alone.strategy
    assert beside.peak_base_force == alone.peak_base_force
    np.testing.assert_array_equal(beside.trajectory.positions, alone.trajectory.positions)


def test_a_worker_that_died_is_replaced_and_the_plan_stays_the_same(ur5_scene):
    robot, scene = ur5_scene
    workers = workers_for(robot, 1)
    assert workers.wait_ready(60.0)
    expected = _plan(robot, scene, 1)
    (pid,) = workers.pids
    os.kill(pid, 9)
    time.sleep(0.2)
    after = _plan(robot, scene, 1)  # the dead worker's seeds are drawn here
    np.testing.assert_array_equal(after.trajectory.positions, expected.trajectory.positions)
    (new_pid,) = workers.pids
    assert new_pid != pid
    assert workers.wait_ready(60.0)
    again = _plan(robot, scene, 1)
    assert again.diagnostics["sampling_worker_seeds"] >= 1
    np.testing.assert_array_equal(again.trajectory.positions, expected.trajectory.positions)


def test_idle_workers_use_no_cpu(ur5_scene):
    robot, scene = ur5_scene
    workers = workers_for(robot, 1)
    assert workers.wait_ready(60.0)
    _plan(robot, scene, 1)
    time.sleep(0.3)  # the worker's last draw is handed back before the plan ends; then it waits on its pipes
    before = {pid: _cpu_ticks(pid) for pid in workers.pids}
    time.sleep(1.0)
    assert {pid: _cpu_ticks(pid) for pid in workers.pids} == before


def test_a_cancel_stops_the_draws_here_and_in_the_workers():
    robot = RobotModel.paper_two_link()
    # a wall across the whole sweep of the arm between start and goal: RRTConnect would use its whole budget
    wall = ObstacleBox("wall", (0.0, 4.5, 0.0), size=(0.2, 7.0, 1.0))
    checker = CollisionChecker(robot, validate_boxes([wall], robot), 0.01)
    workers = SamplingWorkers(robot, 1)
    try:
        assert workers.wait_ready(60.0)
        cancelled = threading.Event()
        threading.Timer(0.3, cancelled.set).start()
        start, goal = np.array([0.3, 0.5]), np.array([2.8, 0.5])
        tick = time.monotonic()
        with pytest.raises(PlanningInterruptedError):
            workers.draw(robot, checker, start, goal, range(3), 30.0, 0.5, JointLimits.from_robot(robot), 0.0,
                         time.monotonic() + 60.0, cancelled)
        assert time.monotonic() - tick < 2.3  # a cancel 0.3 s in, not the 30 s budget
        (pid,) = workers.pids
        time.sleep(0.3)
        ticks = _cpu_ticks(pid)
        time.sleep(0.5)
        assert _cpu_ticks(pid) == ticks  # its draw stopped too
    finally:
        workers.shutdown()


def test_a_script_without_a_main_guard_runs_once(tmp_path):
    script = tmp_path / "plan_once.py"
    script.write_text(textwrap.dedent("""
        from peakforce_ros.bench.random_maneuvers import load_robot, make_scenes
        from peakforce_ros.robot import plan_maneuver
        from peakforce_ros.robot.maneuver import ManeuverOptions
        from peakforce_ros.robot.sampling_workers import workers_for

        robot = load_robot("ur5")
        scene = make_scenes(robot, 6, (1, 3), 1)[5]
        assert workers_for(robot, 1).wait_ready(60.0)
        result = plan_maneuver(robot, scene.q_start, scene.q_goal, 3.0, boxes=scene.boxes,
                               options=ManeuverOptions(sampling_workers=1))
        print("planned", result.strategy, result.diagnostics["sampling_worker_seeds"])
    """))
    run = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stderr
    lines = [line for line in run.stdout.splitlines() if line.startswith("planned")]
    assert len(lines) == 1  # the workers do not run the script again
    strategy, worker_seeds = lines[0].split()[1:]
    assert strategy == "sampled_path" and int(worker_seeds) >= 1


def test_draws_begun_before_the_strategies_stop_when_the_cm_optimal_plan_wins(ur5_scene):
    from peakforce_ros.bench.random_maneuvers import make_scenes

    robot, sampled_scene = ur5_scene
    workers = workers_for(robot, 1)
    assert workers.wait_ready(60.0)
    scene = make_scenes(robot, 9, (1, 3), 1)[8]  # planned CM-optimal around its boxes
    first = _plan(robot, scene, 1)
    assert first.strategy == "cm_optimal"
    assert "sampling_worker_seeds" not in first.diagnostics  # the sampled strategy did not run
    time.sleep(0.3)  # the worker's draw for it stops at RRTConnect's next iteration
    (pid,) = workers.pids
    ticks = _cpu_ticks(pid)
    time.sleep(0.5)
    assert _cpu_ticks(pid) == ticks
    after = _plan(robot, sampled_scene, 1)  # the workers are free for the next request
    assert after.strategy == "sampled_path" and after.diagnostics["sampling_worker_seeds"] >= 1
    np.testing.assert_array_equal(_plan(robot, scene, 0).trajectory.positions, first.trajectory.positions)


def test_workers_exit_when_their_planning_process_is_killed():
    code = textwrap.dedent("""
        import sys
        from peakforce_ros.robot import RobotModel
        from peakforce_ros.robot.sampling_workers import workers_for
        robot = RobotModel.paper_two_link()  # its workers live as long as it does
        workers = workers_for(robot, 1)
        assert workers.wait_ready(60.0)
        print(*workers.pids, flush=True)
        sys.stdin.read()  # until killed
    """)
    parent = subprocess.Popen([sys.executable, "-c", code], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    try:
        (pid,) = [int(word) for word in parent.stdout.readline().split()]
        assert os.path.exists(f"/proc/{pid}")
        parent.kill()  # no clean-up in the parent: the worker sees its pipe close
        parent.wait(10.0)
        deadline = time.monotonic() + 10.0
        while _alive(pid) and time.monotonic() < deadline:
            time.sleep(0.05)
        assert not _alive(pid)
    finally:
        parent.kill()


def _alive(pid):
    try:
        with open(f"/proc/{pid}/stat") as handle:
            return handle.read().rsplit(")", 1)[1].split()[0] != "Z"  # a zombie waits for init to reap it
    except FileNotFoundError:
        return False


def test_a_motion_checked_in_a_worker_gets_the_answer_of_a_check_here():
    robot = RobotModel.paper_two_link()
    table = ObstacleBox("table", (7.6, -1.0, 0.0), size=(2.8, 2.0, 1.0))  # the paper scenario's table
    checker = CollisionChecker(robot, validate_boxes([table], robot), 0.01)
    start, goal = np.array([0.2389, -2.2374]), np.array([0.5641, -0.9799])
    t = np.linspace(0.0, 2.0, 201)
    s = t / 2.0
    blend, rate, bend = 10 * s**3 - 15 * s**4 + 6 * s**5, (30 * s**2 - 60 * s**3 + 30 * s**4) / 2.0, \
        (60 * s - 180 * s**2 + 120 * s**3) / 4.0
    motions = {}
    for name, goal_q in (("through the table", goal), ("clear", start + 0.05 * (goal - start))):
        step = goal_q - start
        motions[name] = (t, start + blend[:, None] * step, rate[:, None] * step, bend[:, None] * step)
    assert checker.first_collision_span(*motions["through the table"], 1000.0) is not None
    workers = SamplingWorkers(robot, 1)
    try:
        assert workers.wait_ready(60.0)
        checks = workers.motion_checks()
        assert checks is not None
        assert workers.motion_checks() is None  # held until closed
        keys = {name: checks.submit(checker, *motion, 1000.0) for name, motion in motions.items()}
        for name, motion in motions.items():
            found, run = checks.answer(keys[name])
            here = checker.first_collision_span(*motion, 1000.0)
            assert found
            if here is None:
                assert run is None and name == "clear"
            else:
                assert name == "through the table"
                assert run[:2] == here[:2]
                np.testing.assert_array_equal(run[2], here[2])
        checks.close()
        assert workers.motion_checks() is not None
    finally:
        workers.shutdown()


def test_workers_that_cannot_start_are_given_up_with_a_warning(ur5_scene, monkeypatch, caplog):
    import peakforce_ros.robot.sampling_workers as sampling_workers

    robot, scene = ur5_scene
    monkeypatch.setattr(sampling_workers, "WORKER_PROGRAM", "import sys; sys.exit(3)  # {fds}")
    workers = SamplingWorkers(robot, 1)
    try:
        checker = CollisionChecker(robot, validate_boxes(scene.boxes, robot), 0.01)
        for attempt in range(sampling_workers.MAX_EARLY_DEATHS + 1):
            while workers._workers and workers._workers[0].alive():  # the broken worker exits at once
                time.sleep(0.01)
            draws = workers.draw(robot, checker, scene.q_start, scene.q_goal, range(2), 5.0, 0.5,
                                 JointLimits.from_robot(robot), 0.3, time.monotonic() + 30.0)
            assert draws is None or not any(draw.in_worker for draw in draws)  # drawn here
        assert workers.disabled is not None and "exited before they were ready" in workers.disabled
        assert "sampling workers disabled" in caplog.text
        assert workers.draw(robot, checker, scene.q_start, scene.q_goal, range(2), 5.0, 0.5,
                            JointLimits.from_robot(robot), 0.3, time.monotonic() + 30.0) is None
        assert workers.motion_checks() is None
    finally:
        workers.shutdown()


def test_a_path_retimed_in_a_worker_gets_the_timing_made_here(ur5_scene):
    from peakforce_ros.errors import InfeasibleError
    from peakforce_ros.robot.retiming import joint_path, retime_min_peak_force

    robot, scene = ur5_scene
    waypoints = np.array([scene.q_start, 0.5 * (scene.q_start + scene.q_goal) + 0.1, scene.q_goal])
    limits = JointLimits.from_robot(robot)
    workers = SamplingWorkers(robot, 1)
    try:
        assert workers.wait_ready(60.0)
        checks = workers.motion_checks()
        fitting = checks.submit_retiming(waypoints, DURATION, np.zeros(3), limits, 100.0)
        too_short = checks.submit_retiming(waypoints, 0.05, np.zeros(3), limits, 100.0)
        found, there = checks.answer(fitting)
        here = retime_min_peak_force(robot, joint_path(waypoints), DURATION, np.zeros(3), limits, 100.0)
        assert found and there.peak_base_force == here.peak_base_force
        for field in ("t", "positions", "velocities", "accelerations"):
            np.testing.assert_array_equal(getattr(there.trajectory, field), getattr(here.trajectory, field))
        found, refusal = checks.answer(too_short)
        assert found and isinstance(refusal, InfeasibleError) and "too short" in str(refusal)
        checks.close()
    finally:
        workers.shutdown()


# --------------------------------------------------------------------------- races and failures
def _scenes(robot):
    """UR5 box scenes 5 (sampled strategy) and 8 (CM-optimal) of peakforce-bench-random (seed 1)."""
    from peakforce_ros.bench.random_maneuvers import make_scenes

    scenes = make_scenes(robot, 9, (1, 3), 1)
    return scenes[5], scenes[8]


def _plan_with(robot, scene, **options):
    return plan_maneuver(robot, scene.q_start, scene.q_goal, DURATION, boxes=scene.boxes,
                         options=ManeuverOptions(**options))


@pytest.fixture(scope="module")
def serial_plans(ur5_scene):
    """The two scenes' plans with the seeds drawn one after the other here (no workers)."""
    robot, _ = ur5_scene
    sampled, optimal = _scenes(robot)
    return {"sampled": _plan(robot, sampled, 0), "optimal": _plan(robot, optimal, 0)}


def _same_plan(result, expected):
    assert result.strategy == expected.strategy
    assert result.peak_base_force == expected.peak_base_force
    np.testing.assert_array_equal(result.trajectory.positions, expected.trajectory.positions)


def _bytes_waiting(fd):
    import fcntl
    import struct
    import termios

    return struct.unpack("i", fcntl.ioctl(fd, termios.FIONREAD, struct.pack("i", 0)))[0]


def _ready_workers(robot):
    workers = workers_for(robot, 1)
    assert workers.wait_ready(60.0)
    return workers


def _child_pids():
    found = set()
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                with open(f"/proc/{entry}/stat") as handle:
                    fields = handle.read().rsplit(")", 1)[1].split()
            except (FileNotFoundError, ProcessLookupError):
                continue
            if int(fields[1]) == os.getpid() and fields[0] != "Z":
                found.add(int(entry))
    return found


def test_box_requests_planned_cm_optimal_in_a_row_leave_no_answers_piling_up_in_the_workers_pipe(ur5_scene,
                                                                                                 serial_plans):
    # every such request begins the sampled strategy's draws, which the CM-optimal plan then gives
    # up; the worker's answers for them must not pile up until its pipe is full (then the worker
    # blocks writing, stops reading its requests, and a later request blocks sending one: a hang)
    robot, _ = ur5_scene
    _, optimal = _scenes(robot)
    workers = _ready_workers(robot)
    (worker,) = workers._workers
    waiting = []
    for _ in range(8):
        _same_plan(_plan(robot, optimal, 1), serial_plans["optimal"])
        waiting.append(_bytes_waiting(worker.draws.fileno()))
    assert max(waiting) < 16384, waiting  # one request's answers at most (a pipe holds 65536 bytes)
    assert workers._workers[0] is worker and worker.alive()


def _run_in_thread(function, *args, **kwargs):
    """Start ``function`` in a thread; a callable that joins it (30 s at most: a hang fails) and gives
    its result or raises its exception."""
    outcome = {}

    def run():
        try:
            outcome["result"] = function(*args, **kwargs)
        except BaseException as exc:  # handed to the test's thread
            outcome["error"] = exc

    thread = threading.Thread(target=run, daemon=True)
    thread.start()

    def joined():
        thread.join(30.0)
        assert not thread.is_alive(), "the plan did not arrive"
        if "error" in outcome:
            raise outcome["error"]
        return outcome["result"]

    return joined


def test_two_plans_at_once_on_one_robot_are_both_right_and_the_workers_are_free_after(ur5_scene, serial_plans):
    robot, _ = ur5_scene
    sampled, optimal = _scenes(robot)
    workers = _ready_workers(robot)
    held = workers.motion_checks()  # the workers busy with another request's checks
    assert held is not None
    try:
        alone = _plan(robot, sampled, 1)  # draws its own seeds
    finally:
        held.close()
    _same_plan(alone, serial_plans["sampled"])
    assert alone.diagnostics.get("sampling_worker_seeds", 0) == 0
    start = threading.Barrier(2)

    def planned(scene):
        start.wait(10.0)
        return _plan(robot, scene, 1)

    # two sampled plans at once: each is the serial plan (a process draws one seed at a time, OMPL's
    # random seeding being one for the whole process; the second plan's draws here wait for the first's)
    both = [_run_in_thread(planned, scene) for scene in (sampled, sampled)]
    for joined in both:
        _same_plan(joined(), serial_plans["sampled"])
    # with one plan drawing here at a time (the CM-optimal one draws nowhere), both are the serial plans
    mixed = [_run_in_thread(planned, scene) for scene in (sampled, optimal)]
    _same_plan(mixed[0](), serial_plans["sampled"])
    _same_plan(mixed[1](), serial_plans["optimal"])
    checks = workers.motion_checks()  # both plans gave the workers back
    assert checks is not None
    checks.close()
    after = _plan(robot, sampled, 1)
    assert after.diagnostics["sampling_worker_seeds"] >= 1
    _same_plan(after, serial_plans["sampled"])


def _worker_holding_a_seed(workers):
    """Wait until the (one) worker has taken a ticket of the request begun (the planning process takes
    none while it draws the first seed): the worker is drawing then."""
    deadline = time.monotonic() + 10.0
    while _bytes_waiting(workers._ticket_read) == SAMPLING_SEEDS * 8:  # a ticket per seed, 0 included
        assert time.monotonic() < deadline, "the worker took no ticket"
        time.sleep(0.001)


def test_a_worker_killed_while_it_draws_a_seed_leaves_the_plan_the_same(ur5_scene, serial_plans, monkeypatch):
    from peakforce_ros.robot import sampling_workers

    robot, _ = ur5_scene
    sampled, _ = _scenes(robot)
    workers = _ready_workers(robot)
    (pid,) = workers.pids
    begin = sampling_workers.SamplingWorkers.begin

    def begin_then_kill(self, *args, **kwargs):
        draws = begin(self, *args, **kwargs)
        if draws is not None:
            _worker_holding_a_seed(workers)  # its first ticket taken: it draws that seed now
            os.kill(pid, 9)
        return draws

    monkeypatch.setattr(sampling_workers.SamplingWorkers, "begin", begin_then_kill)
    killed = _plan(robot, sampled, 1)
    monkeypatch.undo()
    _same_plan(killed, serial_plans["sampled"])  # the seed it held drawn here
    assert killed.diagnostics.get("sampling_worker_seeds", 0) == 0
    _replaced_and_serving_again(robot, workers, pid, sampled, serial_plans["sampled"])


def _replaced_and_serving_again(robot, workers, pid, scene, expected):
    """The next plan replaces the killed worker ``pid`` (still starting, it draws nothing yet), and once the
    new one is ready it draws again: both plans are ``expected``."""
    nxt = _plan(robot, scene, 1)
    assert workers.pids != [pid]
    _same_plan(nxt, expected)
    assert workers.wait_ready(60.0)
    again = _plan(robot, scene, 1)
    assert again.diagnostics["sampling_worker_seeds"] >= 1
    _same_plan(again, expected)


def test_a_worker_killed_while_it_checks_a_motion_leaves_the_plan_the_same(ur5_scene, serial_plans, monkeypatch):
    from peakforce_ros.robot.sampling_workers import MotionChecks

    robot, _ = ur5_scene
    sampled, _ = _scenes(robot)
    workers = _ready_workers(robot)
    (pid,) = workers.pids
    submit = MotionChecks.submit
    submitted = []

    def submit_then_kill(self, *args, **kwargs):
        key = submit(self, *args, **kwargs)
        submitted.append(key)
        if len(submitted) == 1:
            os.kill(pid, 9)  # the check just sent (6-46 ms of work) is not answered
        return key

    monkeypatch.setattr(MotionChecks, "submit", submit_then_kill)
    killed = _plan(robot, sampled, 1)
    monkeypatch.undo()
    assert submitted[0] is not None
    _same_plan(killed, serial_plans["sampled"])  # the checks made here
    _replaced_and_serving_again(robot, workers, pid, sampled, serial_plans["sampled"])


def _next_request_is_served_right(robot, workers, scene, expected):
    checks = workers.motion_checks()  # the workers are free again
    assert checks is not None
    checks.close()
    nxt = _plan(robot, scene, 1)  # no answer of the cancelled request mixed in
    assert nxt.diagnostics["sampling_worker_seeds"] >= 1
    _same_plan(nxt, expected)


def test_a_request_cancelled_during_its_draws_stops_and_the_next_is_served_right(ur5_scene, serial_plans,
                                                                                monkeypatch):
    from peakforce_ros.robot.sampling_workers import SeedDraws

    robot, _ = ur5_scene
    sampled, _ = _scenes(robot)
    workers = _ready_workers(robot)
    cancelled = threading.Event()
    cancelled_at = []
    finish = SeedDraws.finish

    def cancel_then_finish(self, *args, **kwargs):
        _worker_holding_a_seed(workers)
        cancelled.set()
        cancelled_at.append(time.monotonic())
        return finish(self, *args, **kwargs)

    monkeypatch.setattr(SeedDraws, "finish", cancel_then_finish)
    with pytest.raises(PlanningInterruptedError):
        _plan_with(robot, sampled, sampling_workers=1, cancelled=cancelled)
    assert time.monotonic() - cancelled_at[0] < 0.5
    monkeypatch.undo()
    _next_request_is_served_right(robot, workers, sampled, serial_plans["sampled"])


def test_a_request_cancelled_during_its_smoothing_ends_as_without_workers_and_the_next_is_served_right(
        ur5_scene, serial_plans, monkeypatch):
    # the smoothing stops at a cancel, and the call ends with PlanningInterruptedError, with workers (the
    # certified check of the step accepted just before the cancel is still out in the worker) or without
    from peakforce_ros.robot import strategies

    robot, _ = ur5_scene
    sampled, _ = _scenes(robot)
    workers = _ready_workers(robot)
    smooth = strategies.smooth_for_peak_force

    def cancelled_run(count):
        cancelled = threading.Event()
        cancelled_at = []

        def smooth_then_cancel(robot, checker, path, plan, peak, gravity, limits, evaluate, **kwargs):
            def evaluated(path, below):
                found = evaluate(path, below)
                if found is not None and not cancelled.is_set():  # the first accepted step
                    cancelled.set()
                    cancelled_at.append(time.monotonic())
                return found

            return smooth(robot, checker, path, plan, peak, gravity, limits, evaluated, **kwargs)

        monkeypatch.setattr(strategies, "smooth_for_peak_force", smooth_then_cancel)
        try:
            outcome = _plan_with(robot, sampled, sampling_workers=count, cancelled=cancelled)
        except PlanningInterruptedError as exc:
            outcome = exc
        finally:
            monkeypatch.undo()
        assert cancelled_at and time.monotonic() - cancelled_at[0] < 0.5
        return outcome

    alone, beside = cancelled_run(0), cancelled_run(1)
    assert isinstance(alone, PlanningInterruptedError) and isinstance(beside, PlanningInterruptedError)
    assert "cancelled" in str(alone) and "cancelled" in str(beside)
    _next_request_is_served_right(robot, workers, sampled, serial_plans["sampled"])


def test_a_planning_timeout_during_the_draws_is_answered_in_time_and_the_next_is_served_right(ur5_scene,
                                                                                              serial_plans):
    from peakforce_ros.errors import PlanningTimeoutError

    robot, _ = ur5_scene
    sampled, _ = _scenes(robot)
    workers = _ready_workers(robot)
    for timeout_s in (0.05, 0.2, 0.4):
        tick = time.monotonic()
        try:
            outcome = _plan_with(robot, sampled, sampling_workers=1, timeout_s=timeout_s)
        except PlanningTimeoutError as exc:
            outcome = exc
        seconds = time.monotonic() - tick
        assert seconds < timeout_s + 0.5, (timeout_s, seconds)
        try:
            alone = _plan_with(robot, sampled, sampling_workers=0, timeout_s=timeout_s)
        except PlanningTimeoutError as exc:
            alone = exc
        if isinstance(outcome, PlanningTimeoutError) or isinstance(alone, PlanningTimeoutError):
            continue  # (how far each got in its time differs)
        assert outcome.strategy == alone.strategy
    _next_request_is_served_right(robot, workers, sampled, serial_plans["sampled"])


def _pipes_and_files():
    """How many of this process's file descriptors are pipes or unlinked files (what the workers use;
    other tests' threads may open and close sockets meanwhile)."""
    count = 0
    for fd in os.listdir("/proc/self/fd"):
        try:
            target = os.readlink(f"/proc/self/fd/{fd}")
        except OSError:
            continue
        count += target.startswith("pipe:") or target.endswith("(deleted)")
    return count


def test_many_requests_in_a_row_leak_no_file_descriptor_or_process(ur5_scene, serial_plans):
    robot, _ = ur5_scene
    sampled, optimal = _scenes(robot)
    workers = _ready_workers(robot)
    _plan(robot, sampled, 1)
    fds, children, pids = _pipes_and_files(), _child_pids(), workers.pids
    assert set(pids) <= children
    for index in range(12):
        name, scene = ("sampled", sampled) if index % 2 else ("optimal", optimal)
        result = _plan(robot, scene, 1)
        _same_plan(result, serial_plans[name])
        if name == "sampled":
            assert result.diagnostics["sampling_worker_seeds"] >= 1
    assert _pipes_and_files() == fds
    assert not _child_pids() - children and workers.pids == pids  # (other tests' children may end meanwhile)


def test_the_workers_of_a_robot_garbage_collected_exit():
    import gc

    robot = RobotModel.paper_two_link()
    workers = workers_for(robot, 1)
    assert workers.wait_ready(60.0)
    (pid,) = workers.pids
    del robot, workers
    gc.collect()  # the robot's finalizer shuts its workers down (and waits for them)
    assert not _alive(pid)


def test_workers_shut_down_while_a_request_holds_them_let_it_end_cleanly_then_close_everything():
    # the planner node shuts its workers down when it is destroyed, perhaps while a plan holds them:
    # that plan's draws and checks still end as they would (no error from a pipe closed under them),
    # and the workers' pipes and files are closed once it lets them go
    robot = RobotModel.paper_two_link()
    table = ObstacleBox("table", (7.6, -1.0, 0.0), size=(2.8, 2.0, 1.0))
    checker = CollisionChecker(robot, validate_boxes([table], robot), 0.01)
    start, goal = np.array([0.2389, -2.2374]), np.array([0.5641, -0.9799])
    t = np.linspace(0.0, 2.0, 201)
    q = start + (t / 2.0)[:, None] * (goal - start)
    fds = _pipes_and_files()
    for holder in ("checks", "draws"):
        workers = SamplingWorkers(robot, 1)
        assert workers.wait_ready(60.0)
        (pid,) = workers.pids
        if holder == "checks":
            checks = workers.motion_checks()
            workers.shutdown()
            key = checks.submit(checker, t, q, np.zeros_like(q), np.zeros_like(q), 1000.0)  # (the smoothing goes on)
            found, run = checks.answer(key)
            if found:  # not a check skipped as given up, taken for a clear motion
                here = checker.first_collision_span(t, q, np.zeros_like(q), np.zeros_like(q), 1000.0)
                assert here is not None and run is not None and run[:2] == here[:2]
            checks.close()
        else:
            draws = workers.begin(checker, start, goal, range(3), 1.0, 0.05, JointLimits.from_robot(robot), 0.0,
                                  time.monotonic() + 10.0)
            workers.shutdown()
            try:
                drawn = draws.finish(robot, checker)
                assert [draw.seed for draw in drawn] == [0, 1, 2]
            except PlanningInterruptedError:
                pass
        assert not _alive(pid)
        assert workers.begin(checker, start, goal, range(3), 1.0, 0.05, JointLimits.from_robot(robot), 0.0,
                             time.monotonic() + 10.0) is None
        assert workers.motion_checks() is None and not workers.wait_ready(1.0)
        assert _pipes_and_files() == fds, holder


def test_two_threads_drawing_at_once_without_workers_get_the_serial_plans(ur5_scene, serial_plans):
    # OMPL seeds its generators from one process-wide sequence: one draw at a time per process keeps
    # each plan its own (without that, 3 of 24 such pairs differed from the serial plan)
    robot, _ = ur5_scene
    sampled, _ = _scenes(robot)
    for _ in range(3):
        start = threading.Barrier(2)

        def planned():
            start.wait(10.0)
            return _plan(robot, sampled, 0)

        for joined in [_run_in_thread(planned) for _ in range(2)]:
            _same_plan(joined(), serial_plans["sampled"])
