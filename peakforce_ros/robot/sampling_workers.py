"""RRTConnect seeds drawn in worker processes, beside the planning process's own draws.

The sampled strategy (:class:`.strategies.SampledPathRetimed`) draws :data:`.strategies.SAMPLING_SEEDS`
collision-free joint paths, one per OMPL seed, and keeps the one that re-times lowest. The draws
are independent (each seeds OMPL's generators itself, :func:`.sampling.sample_collision_free_path`)
and they are most of a sampled plan's CPU time; Python's interpreter lock keeps threads from
running them side by side (OMPL calls back into Python for every validity test), so they run in
processes.

:class:`SamplingWorkers` keeps worker processes for one robot: each is this module run as a
program (``python -c``, so nothing of the caller's script runs in it, and nothing is forked from a
process that may have ROS threads), gets the robot pickled once, and then waits on its pipes
(no CPU while idle). For a request, the planning process sends the request (boxes, margins, start,
goal, budget) to every worker and puts one ticket per further seed into a pipe shared by all; the
workers take tickets (a pipe read of one ticket is atomic) and draw those seeds, while the
planning process draws seed 0 and then takes tickets itself until none are left, and waits for
the rest. The draws are handed back in seed order: the same paths as drawn one after the other in
one process, as long as no draw runs out of its time (RRTConnect's budget, the shortening's
limit; see :mod:`.sampling`). A worker still starting up takes no ticket, so the first request
never waits for one. A draw no longer needed (the call ended, was cancelled or timed out) stops at
RRTConnect's next iteration: the workers read the newest abandoned request from a shared page. A
worker that dies is started again on the next request; the seeds it held are drawn here.
"""

from __future__ import annotations

import dataclasses
import errno
import logging
import mmap
import os
import pickle
import select
import struct
import subprocess
import sys
import tempfile
import threading
import time
import weakref
from multiprocessing.connection import Connection, wait

from peakforce_ros.errors import PeakforceError, PlanningInterruptedError

#: Seconds between looks at the planning call's cancellation while it waits for the workers' draws.
WAIT_POLL_S = 0.02
#: s: how long after the sampling budget's end the planning process still waits for a worker's draw;
#: then (a stopped worker) the seeds it holds are looked at here (skipped: their budget is spent).
FINISH_GRACE_S = 1.0
#: After this many worker processes died before they were ready (a broken environment), no more are
#: started: the planning process draws and checks everything itself (one warning says why).
MAX_EARLY_DEATHS = 3

#: What a worker process runs (``python -c``), with its file descriptors.
WORKER_PROGRAM = "from peakforce_ros.robot.sampling_workers import _serve; _serve{fds}"

_LOG = logging.getLogger(__name__)
#: A ticket: the request's generation and the seed (two unsigned 32-bit integers).
_TICKET = struct.Struct("=II")
#: The shared page: the newest abandoned generation (a signed 64-bit integer at offset 0).
_ABANDONED = struct.Struct("=q")


def default_worker_count(seeds: int) -> int:
    """Worker processes for ``seeds`` draws on this machine: one per further core, at most one per
    seed beyond the planning process's own (0 on a single core)."""
    return max(0, min(int(seeds) - 1, (os.cpu_count() or 1) - 1))


@dataclasses.dataclass(frozen=True)
class SeedDraw:
    """One seed's draw: ``sampled`` (a :class:`.sampling.SampledPath`; from a worker with ``path``
    None, the caller joins its way-points, :func:`.retiming.joint_path`) or ``error`` (the
    PeakforceError it raised), ``seconds`` (wall time of the draw), ``share`` (s, the budget it was
    given), ``skipped`` (True: less than the minimum share was left when it came up, nothing was drawn),
    ``in_worker`` (drawn in a worker process)."""

    seed: int
    sampled: object = None
    error: BaseException | None = None
    seconds: float = 0.0
    share: float = 0.0
    skipped: bool = False
    in_worker: bool = False


@dataclasses.dataclass(frozen=True)
class _Request:
    """What a worker needs for one request's draws (sent to every worker)."""

    generation: int
    boxes: tuple
    margin: float
    self_collision: bool
    self_margin: float
    q_start: object
    q_goal: object
    end: float  # time.monotonic() at which the sampling budget ends
    min_share: float
    limits: object
    shorten_s: float
    first_seed: int  # drawn with whatever is left of the budget (as the first of one after the other)


@dataclasses.dataclass(frozen=True)
class _MotionCheck:
    """A certified collision check of a timed motion (:meth:`.obstacles.CollisionChecker.first_collision_span`)
    for a worker: the checker's boxes and margins, the samples (s, rad, rad/s, rad/s^2) and the check rate (Hz)."""

    generation: int
    key: int
    boxes: tuple
    margin: float
    self_collision: bool
    self_margin: float
    t: object
    q: object
    qd: object
    qdd: object
    rate_hz: float


@dataclasses.dataclass(frozen=True)
class _Retiming:
    """A force-minimal re-timing (:func:`.retiming.retime_min_peak_force`) of the joint path through
    ``waypoints`` (K, nq; rad, joined by :func:`.retiming.joint_path`) in ``duration`` s, for a worker."""

    generation: int
    key: int
    waypoints: object
    duration: float
    gravity: object
    limits: object
    output_rate_hz: float


def _checker_spec(checker):
    """What a worker needs to make ``checker`` again: (boxes, margin, self_collision, self_margin)."""
    return tuple(checker.boxes), float(checker.margin), checker.self_pair_count > 0, float(checker.self_margin)


class _Abandoned:
    """``is_set()`` once the request ``generation`` is given up (the shared page holds the newest one
    given up), or once ``cancelled`` (the planning call's, may be None) is set."""

    def __init__(self, page, generation, cancelled=None):
        self.page, self.generation, self.cancelled = page, generation, cancelled

    def is_set(self) -> bool:
        if self.cancelled is not None and self.cancelled.is_set():
            return True
        return _ABANDONED.unpack_from(self.page, 0)[0] >= self.generation


def _draw(robot, checker, request, seed, cancelled, keep_path=True, first=False) -> SeedDraw:
    """One seed's draw for ``request`` (a :class:`_Request`), with what is left of its budget (the
    ``first`` seed is drawn with whatever is left, as when the seeds are drawn one after the other)."""
    from peakforce_ros.robot.sampling import sample_collision_free_path

    share = request.end - time.monotonic()
    if first:
        share = max(share, 0.0)
    elif share < request.min_share:
        return SeedDraw(seed, share=share, skipped=True)
    tick = time.perf_counter()
    try:
        sampled = sample_collision_free_path(robot, checker, request.q_start, request.q_goal, share, seed=seed,
                                             limits=request.limits, shorten_s=request.shorten_s, certify=False,
                                             cancelled=cancelled, straight_blocked=True)
    except PeakforceError as exc:
        return SeedDraw(seed, error=exc, seconds=time.perf_counter() - tick, share=share)
    if not keep_path:
        sampled = dataclasses.replace(sampled, path=None)
    return SeedDraw(seed, sampled=sampled, seconds=time.perf_counter() - tick, share=share, in_worker=not keep_path)


def _read_ticket(fd):
    """(generation, seed) of a ticket taken from the shared pipe ``fd`` (non-blocking), or None."""
    try:
        data = os.read(fd, _TICKET.size)
    except BlockingIOError:
        return None
    except OSError as exc:
        if exc.errno in (errno.EAGAIN, errno.EWOULDBLOCK):
            return None
        raise
    if len(data) != _TICKET.size:  # the pipe's writers are gone
        return None
    return _TICKET.unpack(data)


# --------------------------------------------------------------------------- the planning process side
class _Worker:
    """One worker process and its two pipes (requests to it, draws from it)."""

    def __init__(self, robot_fd, ticket_fd, page_fd):
        requests_read, requests_write = os.pipe()
        draws_read, draws_write = os.pipe()
        path = [entry for entry in sys.path if entry]
        environment = dict(os.environ, PYTHONPATH=os.pathsep.join(path))
        for threads in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
            environment.setdefault(threads, "1")  # one of several processes on the cores: no thread pools of its own
        fds = (requests_read, draws_write, ticket_fd, page_fd, robot_fd)
        try:
            self.process = subprocess.Popen(
                [sys.executable, "-c", WORKER_PROGRAM.format(fds=fds)],
                stdin=subprocess.DEVNULL, pass_fds=fds, env=environment)
        finally:
            os.close(requests_read)
            os.close(draws_write)
        self.requests = Connection(requests_write, readable=False)
        self.draws = Connection(draws_read, writable=False)
        self.ready = False  # it said so (after loading the robot)

    def alive(self) -> bool:
        return self.process.poll() is None

    def look_ready(self) -> bool:
        """Whether it has said it is ready. Every message waiting is read and dropped: call only while
        no request's draws or checks are out (what waits then answers requests given up; left there,
        such answers would fill the pipe, the worker would block writing and stop reading its requests)."""
        while self.draws.poll(0.0):
            try:
                kind, _, _ = pickle.loads(self.draws.recv_bytes())
            except (EOFError, OSError, pickle.UnpicklingError):
                return False
            self.ready = self.ready or kind == "ready"
        return self.ready

    def close(self):
        for connection in (self.requests, self.draws):
            try:
                connection.close()
            except OSError:
                pass
        try:
            self.process.wait(timeout=2.0)
        except subprocess.TimeoutExpired:
            self.process.kill()


class SamplingWorkers:
    """``processes`` worker processes that draw RRTConnect seeds for requests on ``robot`` (a
    :class:`.model.RobotModel`, pickled to each worker once). Made by :func:`workers_for`."""

    def __init__(self, robot, processes: int):
        self.processes = int(processes)
        self._robot_file = tempfile.TemporaryFile()  # the robot, pickled once, read by every worker it starts
        pickle.dump(robot, self._robot_file)
        self._robot_file.flush()
        ticket_read, self._ticket_write = os.pipe()
        self._ticket_read = ticket_read
        os.set_blocking(ticket_read, False)  # the pipe's file status: every reader's reads are non-blocking
        self._page_file = tempfile.TemporaryFile()
        self._page_file.write(bytes(mmap.PAGESIZE))
        self._page_file.flush()
        self._page = mmap.mmap(self._page_file.fileno(), mmap.PAGESIZE)
        self._generation = 0
        self._lock = threading.Lock()  # one request's draws at a time
        self._closed = False  # shut down: no further request takes them
        self._released = False  # their processes stopped, pipes and files closed
        self.disabled = None  # why no worker is started any more, or None
        self._early_deaths = 0
        self._workers = []
        try:
            self._workers = [self._start() for _ in range(self.processes)]
        except OSError as exc:
            self._disable(f"a worker process could not be started: {exc}")

    def _disable(self, reason):
        """No worker from now on (each is stopped); the planning process draws and checks itself."""
        if self.disabled is None:
            self.disabled = reason
            _LOG.warning("sampling workers disabled, the planning process draws its seeds itself: %s", reason)
        for worker in self._workers:
            worker.close()
        self._workers = []

    def wait_ready(self, timeout_s: float = 30.0) -> bool:
        """Wait until every worker has started (imported the planner and loaded the robot: about a
        second); True when all have, False at the timeout. Not needed: a worker still starting takes
        no ticket, the planning process then draws the seeds itself."""
        end = time.monotonic() + float(timeout_s)
        self._lock.acquire()
        try:
            if self._closed:
                return False
            for worker in self._workers:
                while not worker.ready:
                    left = end - time.monotonic()
                    if left <= 0.0 or not worker.draws.poll(left):
                        return False
                    try:
                        kind, _, _ = pickle.loads(worker.draws.recv_bytes())
                    except (EOFError, OSError):
                        return False
                    worker.ready = worker.ready or kind == "ready"
        finally:
            self._release()
        return True

    @property
    def pids(self) -> list:
        """The worker processes' ids."""
        return [worker.process.pid for worker in self._workers]

    def _start(self) -> _Worker:
        return _Worker(self._robot_file.fileno(), self._ticket_read, self._page_file.fileno())

    def shutdown(self):
        """Stop the worker processes (their draws abandoned). While a request's draws or checks hold
        them, that request ends as it would (its draws still running stop; what is missing is drawn or
        checked there), and the processes are stopped when it lets them go."""
        if self._closed:
            return
        self._closed = True
        _ABANDONED.pack_into(self._page, 0, self._generation + 1)
        if self._lock.acquire(blocking=False):
            try:
                self._stop()
            finally:
                self._lock.release()

    def _hold(self) -> bool:
        """Take the workers for one request's draws or checks (False: another request holds them, or
        they are shut down); :meth:`_release` lets them go."""
        if self._closed or self.disabled or not self._lock.acquire(blocking=False):
            return False
        if self._closed or self.disabled:  # shut down or disabled meanwhile
            self._release()
            return False
        return True

    def _release(self):
        """Let the workers go; shut down meanwhile, they are stopped now."""
        self._lock.release()
        if self._closed and self._lock.acquire(blocking=False):
            try:
                self._stop()
            finally:
                self._lock.release()

    def _stop(self):
        """Stop the processes and close the pipes and files (once shut down and not held)."""
        if self._released:
            return
        self._released = True
        for worker in self._workers:
            worker.close()
        for fd in (self._ticket_read, self._ticket_write):
            os.close(fd)
        self._robot_file.close()
        self._page.close()
        self._page_file.close()

    def begin(self, checker, q_start, q_goal, seeds, budget_s, min_share, limits, shorten_s, deadline):
        """Start drawing ``seeds`` (ints, in order) for one request in the workers: a :class:`SeedDraws`
        whose :meth:`SeedDraws.finish` draws the seeds no worker has taken and collects the rest, or
        None while another request's draws hold the workers (the caller then draws its own).
        ``budget_s``: the sampling budget from now, shared by all seeds (a draw gets what is left of
        it when it starts, at most what is left until ``deadline``, a ``time.monotonic()`` value; with
        less than ``min_share`` s left it is skipped, bar the first seed, drawn with what is left).
        ``checker``: the request's :class:`.obstacles.CollisionChecker` (the workers make their own of
        its boxes and margins)."""
        seeds = [int(seed) for seed in seeds]
        if not seeds or not self._hold():
            return None
        try:
            self._generation += 1
            request = _Request(self._generation, *_checker_spec(checker), q_start, q_goal,
                               min(time.monotonic() + float(budget_s), float(deadline)), min_share, limits, shorten_s,
                               seeds[0])
            self._workers = [worker if worker.alive() else self._replaced(worker) for worker in self._workers]
            self._workers = [worker for worker in self._workers if worker is not None]
            message = pickle.dumps(request)
            live = []
            for worker in self._workers:
                worker.look_ready()  # the answers to requests given up are dropped
                try:
                    worker.requests.send_bytes(message)
                    live.append(worker)
                except OSError:
                    pass
            if live:
                os.write(self._ticket_write, b"".join(_TICKET.pack(request.generation, seed) for seed in seeds))
            return SeedDraws(self, request, seeds, live)
        except BaseException:
            self._release()
            raise

    def draw(self, robot, checker, q_start, q_goal, seeds, budget_s, min_share, limits, shorten_s, deadline,
             cancelled=None):
        """:meth:`begin`, then :meth:`SeedDraws.finish`: the :class:`SeedDraw` of every seed, in seed
        order, or None while another request's draws hold the workers."""
        draws = self.begin(checker, q_start, q_goal, seeds, budget_s, min_share, limits, shorten_s, deadline)
        return None if draws is None else draws.finish(robot, checker, cancelled)

    def motion_checks(self):
        """:class:`MotionChecks` on a worker that is ready, holding the workers until it is closed, or None
        (none ready, or another request's draws or checks hold them: the caller checks here)."""
        if not self._hold():
            return None
        try:
            ready = [worker for worker in self._workers if worker.alive() and worker.look_ready()]
            if not ready:
                self._release()
                return None
            self._generation += 1
            return MotionChecks(self, ready[0], self._generation)
        except BaseException:
            self._release()
            raise

    def _replaced(self, worker):
        """A new worker for one that died (None once the workers are disabled)."""
        worker.look_ready()  # (a "ready" it sent before it died is still in its pipe)
        worker.close()
        if not worker.ready:
            self._early_deaths += 1
            if self._early_deaths >= MAX_EARLY_DEATHS:
                self._disable(f"{self._early_deaths} worker processes exited before they were ready "
                              f"(exit status {worker.process.returncode}; see their error output above)")
                return None
        try:
            return self._start()
        except OSError as exc:
            self._disable(f"a worker process could not be started: {exc}")
            return None


class SeedDraws:
    """One request's draws, begun by :meth:`SamplingWorkers.begin`: the workers take the seeds' tickets
    until :meth:`finish` (the planning process takes the rest and collects the workers' draws) or
    :meth:`close` (given up: every draw still running for it stops)."""

    def __init__(self, workers, request, seeds, live):
        self._workers, self.request, self.seeds, self._live = workers, request, seeds, list(live)
        self.workers = len(self._live)  # worker processes the tickets went to
        self._closed = False

    def finish(self, robot, checker, cancelled=None) -> list:
        """The :class:`SeedDraw` of every seed, in seed order: the seeds no worker has taken are drawn
        here (``robot``, ``checker``: the request's), then the workers' draws are collected.
        ``cancelled``: the planning call's (``is_set()``), or None: PlanningInterruptedError once set."""
        request, seeds, live = self.request, self.seeds, self._live
        generation = request.generation
        stop = _Abandoned(self._workers._page, generation, cancelled)

        def here(seed):
            draw = _draw(robot, checker, request, seed, stop, first=seed == request.first_seed)
            if cancelled is not None and cancelled.is_set():
                raise PlanningInterruptedError("planning was cancelled (while sampling collision-free joint paths)")
            return draw

        try:
            draws = {}
            if not live:
                for seed in seeds:
                    draws[seed] = here(seed)
                return [draws[seed] for seed in seeds]
            while True:  # the tickets no worker has taken
                ticket = _read_ticket(self._workers._ticket_read)
                if ticket is None:
                    break
                if ticket[0] == generation:
                    draws[ticket[1]] = here(ticket[1])
            missing = set(seeds) - set(draws)
            held = {id(worker): set() for worker in live}  # the seeds each worker took and has not handed back
            lost = False  # a worker died during this request
            while missing:
                ready = wait([worker.draws for worker in live], timeout=WAIT_POLL_S)
                if cancelled is not None and cancelled.is_set():
                    raise PlanningInterruptedError("planning was cancelled (while sampling collision-free joint paths)")
                if not ready and time.monotonic() > request.end + FINISH_GRACE_S:
                    live = []  # a worker stopped (or starved) past the budget: what it held is looked at here
                    held = {}
                for connection in ready:
                    worker = next(w for w in live if w.draws is connection)
                    try:
                        kind, drawn_generation, content = pickle.loads(connection.recv_bytes())
                    except (EOFError, OSError, pickle.UnpicklingError):
                        live.remove(worker)  # it died: what it held is drawn here
                        for seed in sorted(held.pop(id(worker)) & missing):
                            draws[seed] = here(seed)
                            missing.discard(seed)
                        lost = True
                        continue
                    if kind == "ready":
                        worker.ready = True
                    if drawn_generation != generation:
                        continue  # from a request given up, or "ready"
                    if kind == "took":
                        held[id(worker)].add(content)
                    elif content.seed in missing:
                        held[id(worker)].discard(content.seed)
                        draws[content.seed] = content
                        missing.discard(content.seed)
                if missing and (not live or (lost and not any(held.values()))):
                    for seed in sorted(missing):  # taken by a worker that died before it said so
                        draws[seed] = here(seed)
                    missing.clear()
            return [draws[seed] for seed in seeds]
        finally:
            self.close()

    def close(self):
        """Give the draws up (after :meth:`finish` too): whatever still runs for them stops at
        RRTConnect's next iteration, the tickets nobody took are dropped, the workers are free."""
        if self._closed:
            return
        self._closed = True
        workers = self._workers
        try:
            _ABANDONED.pack_into(workers._page, 0, self.request.generation)
            while _read_ticket(workers._ticket_read) is not None:
                pass
        finally:
            workers._release()


class MotionChecks:
    """Certified collision checks of timed motions, and force-minimal re-timings of joint paths, made in
    one worker process while the planning process goes on (the smoothing's accepted steps, checked lazily
    at its end: their answers are then waiting; the candidate pool's next re-timing). Made by
    :meth:`SamplingWorkers.motion_checks`; :meth:`close` frees the workers."""

    def __init__(self, workers, worker, generation):
        self._workers, self._worker, self.generation = workers, worker, generation
        self._answers = {}  # key -> the check's answer
        self._skipped = set()  # the keys of checks the worker skipped (given up: shut down)
        self._next = 0
        self._broken = False
        self._closed = False

    def submit(self, checker, t, q, qd, qdd, rate_hz):
        """Send the check of the motion (samples ``t`` s, ``q``, ``qd``, ``qdd``) at ``rate_hz`` against
        ``checker``'s boxes and margins; its key for :meth:`answer`, or None (the worker is gone)."""
        return self._send(lambda key: _MotionCheck(self.generation, key, *_checker_spec(checker), t, q, qd, qdd,
                                                   float(rate_hz)))

    def submit_retiming(self, waypoints, duration, gravity, limits, output_rate_hz):
        """Send the re-timing of the joint path through ``waypoints`` (see :class:`_Retiming`); its key for
        :meth:`answer` (whose answer is the :class:`.retiming.Retiming`, or the PeakforceError it raised),
        or None (the worker is gone)."""
        return self._send(lambda key: _Retiming(self.generation, key, waypoints, float(duration), gravity, limits,
                                                float(output_rate_hz)))

    def _send(self, task_of):
        """Send the task ``task_of(key)`` to the worker under the next key: the key, or None (gone)."""
        if self._broken or self._closed:
            return None
        key = self._next
        self._next += 1
        try:
            self._worker.requests.send_bytes(pickle.dumps(task_of(key)))
        except OSError:
            self._broken = True
            return None
        return key

    def answer(self, key, cancelled=None, patience_s=None):
        """``(True, answer)``: a check's (None: clear, else ``(t_first, t_last, q_middle)`` as
        :meth:`.obstacles.CollisionChecker.first_collision_span` gives it) or a re-timing's; or
        ``(False, None)`` when the worker cannot give it (gone), or not within ``patience_s`` (None:
        no limit; a worker that gets no core, on a busy machine, does not hold the planning up): the
        caller then makes it here. PlanningInterruptedError once ``cancelled`` (``is_set()``) is set."""
        end = None if patience_s is None else time.monotonic() + float(patience_s)
        while key not in self._answers:
            if self._broken or key is None or key in self._skipped:
                return False, None
            left = WAIT_POLL_S if end is None else min(WAIT_POLL_S, end - time.monotonic())
            if end is not None and left <= 0.0:
                return False, None
            connection = self._worker.draws
            if not connection.poll(left):
                if cancelled is not None and cancelled.is_set():
                    raise PlanningInterruptedError("planning was cancelled (while checking a motion for collisions)")
                if not self._worker.alive():
                    self._broken = True
                continue
            try:
                kind, generation, content = pickle.loads(connection.recv_bytes())
            except (EOFError, OSError, pickle.UnpicklingError):
                self._broken = True
                continue
            if kind == "ready":
                self._worker.ready = True
            elif kind in ("checked", "retimed") and generation == self.generation:
                self._answers[content[0]] = content[1]
            elif kind == "skipped" and generation == self.generation:
                self._skipped.add(content[0])  # the workers were shut down meanwhile
        return True, self._answers[key]

    def close(self):
        """Free the workers; checks still queued for this session are skipped."""
        if self._closed:
            return
        self._closed = True
        try:
            _ABANDONED.pack_into(self._workers._page, 0, self.generation)
            if not self._broken and self._next > len(self._answers) + len(self._skipped):  # still to come
                self._drain()
        finally:
            self._workers._release()

    def _drain(self):
        """Read this session's remaining answers (the worker skips the checks of an abandoned session
        quickly), so that none is left in the pipe for the next request."""
        deadline = time.monotonic() + 5.0
        while self._next > len(self._answers) + len(self._skipped) and time.monotonic() < deadline:
            connection = self._worker.draws
            if not connection.poll(WAIT_POLL_S):
                if not self._worker.alive():
                    return
                continue
            try:
                kind, generation, content = pickle.loads(connection.recv_bytes())
            except (EOFError, OSError, pickle.UnpicklingError):
                return
            if kind in ("checked", "retimed") and generation == self.generation:
                self._answers[content[0]] = content[1]
            elif kind == "skipped" and generation == self.generation:
                self._skipped.add(content[0])


_WORKERS = weakref.WeakKeyDictionary()  # robot -> SamplingWorkers
_WORKERS_LOCK = threading.Lock()


def workers_for(robot, processes: int) -> SamplingWorkers | None:
    """The :class:`SamplingWorkers` of ``robot`` with ``processes`` workers (started on first use, kept
    while the robot lives; a different count replaces them), or None for 0 processes."""
    if processes <= 0:
        return None
    with _WORKERS_LOCK:
        found = _WORKERS.get(robot)
        if found is not None and found.processes == processes and not found._closed:
            return None if found.disabled else found
        if found is not None:
            found.shutdown()
        found = _WORKERS[robot] = SamplingWorkers(robot, processes)
        weakref.finalize(robot, found.shutdown)
        return found


# --------------------------------------------------------------------------- the worker process side
def _serve(requests_fd, draws_fd, ticket_fd, page_fd, robot_fd):
    """A worker's life (the program a worker process runs): the robot (pickled in the file ``robot_fd``),
    then for every request the tickets it can take, until the planning process closes its pipe."""
    from peakforce_ros.robot.obstacles import CollisionChecker
    from peakforce_ros.robot.retiming import joint_path, retime_min_peak_force

    requests = Connection(requests_fd, writable=False)
    draws = Connection(draws_fd, readable=False)
    page = mmap.mmap(page_fd, mmap.PAGESIZE, access=mmap.ACCESS_READ)
    with os.fdopen(robot_fd, "rb") as handle:
        robot = pickle.loads(os.pread(handle.fileno(), os.fstat(handle.fileno()).st_size, 0))
    try:
        draws.send_bytes(pickle.dumps(("ready", 0, None)))
    except OSError:
        return
    checkers = {}  # pickled (boxes, margins) -> CollisionChecker, the last two requests'
    request = None

    def checker_of(boxes, margin, self_collision, self_margin):
        key = pickle.dumps((boxes, margin, self_collision, self_margin))
        found = checkers.get(key)
        if found is None:
            if len(checkers) >= 2:
                checkers.pop(next(iter(checkers)))
            found = checkers[key] = CollisionChecker(robot, boxes, margin, self_collision=self_collision,
                                                     self_margin=self_margin)
        return found

    def newest(wanted=None):
        """The newest request received (blocking until ``wanted``'s generation has come); motion checks
        received on the way are answered at once (skipped once their session is given up)."""
        nonlocal request
        while requests.poll(0.0) or (wanted is not None and (request is None or request.generation < wanted)):
            message = pickle.loads(requests.recv_bytes())
            if isinstance(message, _MotionCheck):
                if _ABANDONED.unpack_from(page, 0)[0] >= message.generation:  # given up: no answer, not "clear"
                    draws.send_bytes(pickle.dumps(("skipped", message.generation, (message.key, None))))
                    continue
                checker = checker_of(message.boxes, message.margin, message.self_collision, message.self_margin)
                run = checker.first_collision_span(message.t, message.q, message.qd, message.qdd, message.rate_hz)
                draws.send_bytes(pickle.dumps(("checked", message.generation, (message.key, run))))
            elif isinstance(message, _Retiming):
                retimed = None
                if _ABANDONED.unpack_from(page, 0)[0] < message.generation:
                    try:
                        retimed = retime_min_peak_force(robot, joint_path(message.waypoints), message.duration,
                                                        message.gravity, message.limits, message.output_rate_hz)
                    except PeakforceError as exc:
                        retimed = exc
                draws.send_bytes(pickle.dumps(("retimed", message.generation, (message.key, retimed))))
            else:
                request = message
        return request

    while True:
        readable, _, _ = select.select([requests_fd, ticket_fd], [], [])
        try:
            newest()
        except (EOFError, OSError):
            return
        if ticket_fd not in readable:
            continue
        ticket = _read_ticket(ticket_fd)
        if ticket is None:
            continue
        generation, seed = ticket
        try:
            current = newest(wanted=generation)
        except (EOFError, OSError):
            return
        if current.generation != generation:
            continue  # a ticket of a request given up
        checker = checker_of(current.boxes, current.margin, current.self_collision, current.self_margin)
        try:
            draws.send_bytes(pickle.dumps(("took", generation, seed)))
            draw = _draw(robot, checker, current, seed, _Abandoned(page, generation), keep_path=False,
                     first=seed == current.first_seed)
            draws.send_bytes(pickle.dumps(("drew", generation, draw)))
        except OSError:
            return

