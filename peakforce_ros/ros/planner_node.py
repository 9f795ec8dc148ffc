"""Node `peakforce_planner` (executable `planner_node`): the PlanManeuver service; plans, and executes on request.

Service ``~/plan_maneuver`` (peakforce_interfaces/srv/PlanManeuver). Every successful plan is
published on ``~/trajectory`` (trajectory_msgs/JointTrajectory, stamped with the planning time),
``~/base_wrench_profile`` (peakforce_interfaces/msg/BaseWrenchProfile, same stamp, with the plan id)
and ``~/markers`` (visualization_msgs/MarkerArray), all in the base frame: display and checking only,
nothing moves. A request with ``execute`` true is also sent, with a zero stamp (start on receipt), to
the controller's command topic (parameter ``controller_topic``, by default the one ros2_control's
JointTrajectoryController listens on), after checking that the plan starts at the arm's current
state (/joint_states, within ``start_tolerance`` and at rest within ``start_velocity_tolerance``);
otherwise the answer is START_NOT_CURRENT and nothing is sent. Each execution is announced on
``~/execution`` (peakforce_interfaces/msg/PlanExecution) with its plan id. Subscribes
``/joint_states`` (an empty request start means its latest message). Parameters: see
:data:`peakforce_ros.ros.parameters.PLANNER_PARAMETERS` and config/planner.yaml.

Threading: one single-threaded executor serves /joint_states, the service and the parameters (a
multi-threaded executor costs 5x the CPU per message when idle). Requests are planned in a pool
of ``max_concurrent_plans`` worker threads; the service callback is a coroutine that waits for its
worker without holding the executor, so a request that overruns ``planning_timeout`` is answered
TIMED_OUT on time (by one deadline thread for all requests, :class:`Deadlines`). The answer goes first: a
plan's log line and its display topics (``~/trajectory``, ``~/base_wrench_profile``, ``~/markers``) are
built and published by its worker once the service has sent the response (a plan sent to the controller
is sent before the answer, as before; the "received" line is logged before any work). After start-up
the node's objects are frozen out of the garbage collector (``gc.freeze``), so that a full collection
walks only what the requests created (under a millisecond) instead of the ~120k objects of the loaded
libraries, and the young generation's threshold is raised (:func:`settle_garbage_collector`). Every request gets a response: project errors map to their code, anything else to
INTERNAL_ERROR (logged with its traceback), and a node stopped by SIGINT or SIGTERM answers the
requests still planning INTERRUPTED before it exits.
"""

from __future__ import annotations

import concurrent.futures
import dataclasses
import gc
import heapq
import itertools
import os
import sys
import threading
import time
import traceback
import uuid

import numpy as np
from peakforce_interfaces.msg import BaseWrenchProfile, PlanExecution
from peakforce_interfaces.action import PlanAndExecute
from peakforce_interfaces.srv import PlanManeuver
from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.callback_groups import CallbackGroup, ReentrantCallbackGroup
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.task import Future
from rclpy.time import Time
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory
from visualization_msgs.msg import MarkerArray

from peakforce_ros.errors import (
    InvalidStartError,
    PeakforceError,
    PlanningInterruptedError,
    PlanningTimeoutError,
    StartNotCurrentError,
)
from peakforce_ros.control.trajectory_controller import TrajectoryController, joining_stop, time_along
from peakforce_ros.ros import messages, requests, responses, serialized
from peakforce_ros.ros.error_codes import code_name
from peakforce_ros.ros.log_lines import INFO, WARN, log_line
from peakforce_ros.ros.markers import plan_markers
from peakforce_ros.ros.parameters import (
    PLANNER_PARAMETERS,
    PlannerDefaults,
    declare_parameters,
    load_joint_limits,
    load_robot_from_node,
    validate_initial,
)
from peakforce_ros.ros.spinning import run_node

#: Extra wall time (s) granted to a worker that honours the timeout itself before the node answers TIMED_OUT.
TIMEOUT_GRACE_S = 0.05
#: CM path points drawn in RViz.
MARKER_PATH_POINTS = 200
#: Period of the action's feedback (s).
FEEDBACK_PERIOD_S = 0.1
#: After answering requests INTERRUPTED, a stopping planner keeps its service this long (s) for DDS to deliver them.
STOP_LINGER_S = 0.5
#: Longest time (s) a stopping planner spends sending the INTERRUPTED answers.
STOP_ANSWER_TIMEOUT_S = 2.0
#: Longest wait (s) of a plan's display topics for the service to send its response (an executor busy or stopping).
DISPLAY_AFTER_ANSWER_WAIT_S = 1.0


#: /joint_states as the planner needs it: only the latest sample, kept by the middleware until taken.
LATEST_JOINT_STATE_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT, history=HistoryPolicy.KEEP_LAST)


class TakenOnDemand(CallbackGroup):
    """A callback group the executor never serves (never in its wait set, never woken by it): its
    subscription's messages wait in the middleware until the node takes them itself."""

    def can_execute(self, entity) -> bool:
        return False

    def beginning_execution(self, entity) -> bool:
        return False

    def ending_execution(self, entity) -> None:
        pass


class Deadlines:
    """One thread that calls each scheduled function at its time (``time.monotonic``) unless it is cancelled
    first: the requests' ``planning_timeout`` answers, without starting a thread per request (a
    ``threading.Timer`` per request cost its worker a thread start, about 2 ms of wall time on a loaded
    machine, before it could plan)."""

    def __init__(self, name: str = "deadlines"):
        self._condition = threading.Condition()
        self._heap: list = []  # (when, sequence, Deadline)
        self._sequence = itertools.count()
        self._prune_at = 64  # heap size at which cancelled deadlines are dropped (doubles with the live ones)
        self._closed = False
        self._thread = threading.Thread(target=self._run, name=name, daemon=True)
        self._thread.start()

    def call_at(self, when: float, function, *args) -> "Deadline":
        """Call ``function(*args)`` in this object's thread at ``when`` (time.monotonic() s) unless cancelled."""
        deadline = Deadline(function, args)
        with self._condition:
            if len(self._heap) >= self._prune_at:
                self._heap = [entry for entry in self._heap if not entry[2].cancelled]
                heapq.heapify(self._heap)
                self._prune_at = max(64, 2 * len(self._heap))
            heapq.heappush(self._heap, (when, next(self._sequence), deadline))
            if self._heap[0][2] is deadline:
                self._condition.notify()
        return deadline

    def close(self) -> None:
        """Stop the thread; deadlines not yet due are dropped."""
        with self._condition:
            self._closed = True
            self._heap.clear()
            self._condition.notify()

    def _run(self) -> None:
        while True:
            with self._condition:
                while not self._closed:
                    while self._heap and self._heap[0][2].cancelled:
                        heapq.heappop(self._heap)
                    wait = self._heap[0][0] - time.monotonic() if self._heap else None
                    if wait is not None and wait <= 0.0:
                        break
                    self._condition.wait(wait)
                if self._closed:
                    return
                due = heapq.heappop(self._heap)[2]
            try:
                due.run()
            except Exception:  # one failing function must not end the deadlines of the others
                traceback.print_exc()


class Deadline:
    """A function scheduled on :class:`Deadlines`; :meth:`cancel` before it is due and it is never called."""

    __slots__ = ("cancelled", "_function", "_args")

    def __init__(self, function, args):
        self.cancelled = False
        self._function = function
        self._args = args

    def cancel(self) -> None:
        """Never call the function; its arguments (a request and its response) are released at once."""
        self.cancelled = True
        self._function = self._args = None

    def run(self) -> None:
        function, args = self._function, self._args
        if not self.cancelled and function is not None:
            function(*args)


def _is_empty(joint_state: JointState) -> bool:
    return not joint_state.name and not joint_state.position and not joint_state.velocity


class PendingRequest:
    """One request in flight: answered exactly once, by its worker, its deadline or a stop (first wins).

    ``answered`` is a threading.Event for blocking callers; ``future`` an rclpy Future for the service
    coroutine, and answering wakes ``executor`` (the node's) to resume it. ``delivered`` is set once
    the answer has left: at once for an in-process caller or the action, and for a service request once
    the service has sent the response (``over_service``). ``displayed`` is set once nothing more is
    published for the request: its display topics published after the answer, or none to publish.
    """

    def __init__(self, plan_id: str, executor=None, over_service: bool = False):
        self.plan_id = plan_id
        self.answered = threading.Event()
        self.delivered = threading.Event()
        if not over_service:
            self.delivered.set()
        self.displayed = threading.Event()
        self.future = Future(executor=executor)
        self._executor = executor
        self.response: PlanManeuver.Response | None = None
        #: publishes the plan's display topics (None: nothing to publish)
        self.display = None
        #: ROS time (ns) when the plan was sent to the controller (None: not sent)
        self.sent_at: int | None = None
        self._lock = threading.Lock()

    @property
    def done(self) -> bool:
        return self.answered.is_set()

    def answer(self, response: PlanManeuver.Response, display=None) -> bool:
        """Record ``response`` unless an answer came first; True if this one is the answer. ``display``
        (a callable publishing the plan's display topics) is for whoever answered to call afterwards
        (:meth:`PlannerNode.publish_display`); without it the request is done once answered."""
        with self._lock:
            if self.answered.is_set():
                return False
            response.plan_id = self.plan_id
            self.response = response
            self.display = display
            self.answered.set()
        if display is None:
            self.displayed.set()
        self.future.set_result(response)
        if self._executor is not None:
            self._executor.wake()  # its next step resumes the service coroutine (no done-callback task in between)
        return True


class PlannerNode(Node):
    """Thin adapter: request message -> domain objects -> plan_maneuver -> response, topics, controller."""

    def __init__(self, context=None):
        super().__init__("peakforce_planner", context=context)
        declare_parameters(self, PLANNER_PARAMETERS)
        validate_initial(self, PLANNER_PARAMETERS)
        self.robot = load_robot_from_node(self)
        self.joint_limits = load_joint_limits(self.robot, self.get_parameter("joint_limits_file").value)
        self.base_frame = self.get_parameter("base_frame").value or self.robot.base_frame
        self.base_placement = self.robot.frame_placement(self.base_frame)  # base_frame in the root frame
        self.max_concurrent_plans = int(self.get_parameter("max_concurrent_plans").value)
        self.controller_topic = self.get_parameter("controller_topic").value
        # the sampled strategy's worker processes, started now (each is ready about a second later; until
        # then this process draws the seeds itself)
        from peakforce_ros.robot.sampling_workers import default_worker_count, workers_for
        from peakforce_ros.robot.strategies import SAMPLING_SEEDS

        workers = int(self.get_parameter("sampling_workers").value)
        self.sampling_workers = default_worker_count(SAMPLING_SEEDS) if workers < 0 else workers
        self._sampling_workers = workers_for(self.robot, self.sampling_workers)

        self._joint_state_lock = threading.Lock()
        self._latest_joint_state: JointState | None = None
        self._latest_joint_state_time = 0.0
        self._publish_lock = threading.Lock()
        self._pending: dict[str, PendingRequest] = {}
        self._pending_lock = threading.Lock()
        self._stopping = False
        self._planning_pool = concurrent.futures.ThreadPoolExecutor(self.max_concurrent_plans, thread_name_prefix="planning")
        self._deadlines = Deadlines("plan-deadlines")
        # Plans go out in the serialized form written from their arrays only if this middleware reads it back
        # as the same messages (checked once, here); else as the messages themselves.
        self.publishes_serialized = serialized.agrees_with_middleware()
        if not self.publishes_serialized:
            self.get_logger().warning(
                "this middleware does not read peakforce_ros.ros.serialized's CDR as the plan messages: "
                "plans are published as messages (about 3 ms more CPU per plan)")

        # /joint_states is read when a request needs it, never by the executor: 100 Hz cost no wake-up.
        self._joint_state_subscription = self.create_subscription(
            JointState, "/joint_states", self._on_joint_state, LATEST_JOINT_STATE_QOS, callback_group=TakenOnDemand(),
        )
        reliable = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
        latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self.trajectory_publisher = self.create_publisher(JointTrajectory, "~/trajectory", reliable)
        self.profile_publisher = self.create_publisher(BaseWrenchProfile, "~/base_wrench_profile", reliable)
        self.marker_publisher = self.create_publisher(MarkerArray, "~/markers", latched)
        self.controller_publisher = self.create_publisher(JointTrajectory, self.controller_topic, reliable)
        self.execution_publisher = self.create_publisher(PlanExecution, "~/execution", reliable)
        # Deep request queue: requests wait in the middleware, none dropped.
        self.service = self.create_service(
            PlanManeuver, "~/plan_maneuver", self._on_plan_maneuver,
            qos_profile=QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE),
            callback_group=ReentrantCallbackGroup(),  # many requests wait for their workers at once
        )
        self.action_server = ActionServer(
            self, PlanAndExecute, "~/plan_and_execute", self._execute_goal,
            goal_callback=lambda goal: GoalResponse.ACCEPT, cancel_callback=lambda goal_handle: CancelResponse.ACCEPT,
            callback_group=ReentrantCallbackGroup(),
        )
        self.get_logger().info(
            f"ready: robot '{self.robot.name}' joints {self.robot.joint_names}, base frame '{self.base_frame}', "
            f"service {self.resolve_service_name('~/plan_maneuver')}, executes on {self.controller_topic}, "
            f"{self.sampling_workers} sampling worker process(es)"
        )

    def value(self, name: str):
        return self.get_parameter(name).value

    # ------------------------------------------------------------------------------ inputs
    def _on_joint_state(self, msg: JointState, received: float | None = None) -> None:
        """Keep ``msg`` as the arm's latest state, received at ``received`` (time.monotonic(); default now)."""
        with self._joint_state_lock:
            self._latest_joint_state = msg
            self._latest_joint_state_time = time.monotonic() if received is None else received

    def _take_joint_states(self) -> None:
        """Take what /joint_states has queued (at most the latest message) from the middleware."""
        subscription = self._joint_state_subscription
        with self._joint_state_lock:
            try:
                with subscription.handle:
                    taken = subscription.handle.take_message(JointState, False)
            except Exception:  # the node is being destroyed
                return
        if taken is None:
            return
        msg, info = taken
        # the message's age from its reception time (system clock, ns), on the monotonic clock
        age = max(time.time_ns() - int(info.get("received_timestamp", time.time_ns())), 0) * 1e-9
        self._on_joint_state(msg, time.monotonic() - age)

    def arm_state(self) -> JointState:
        """The latest /joint_states restricted to the robot's joints; InvalidStartError if none or stale."""
        timeout = float(self.value("joint_state_timeout"))
        self._take_joint_states()
        with self._joint_state_lock:
            msg, received = self._latest_joint_state, self._latest_joint_state_time
        if msg is None:
            raise InvalidStartError("no /joint_states message has arrived yet")
        age = time.monotonic() - received
        if age > timeout:
            raise InvalidStartError(
                f"the latest /joint_states is stale: {age:.3f} s old, more than joint_state_timeout {timeout:g} s"
            )
        return requests.select_robot_joints(msg, self.robot.joint_names)

    def latest_start(self) -> JointState:
        """The start of a request with an empty start: the arm's current state (see :meth:`arm_state`)."""
        try:
            return self.arm_state()
        except InvalidStartError as exc:
            raise InvalidStartError(f"the request's start is empty and {exc}") from None

    def defaults(self) -> PlannerDefaults:
        """The current values of the parameters a request may override."""
        value = self.value
        return PlannerDefaults(
            method=value("method"), circle_segments=value("circle_segments"), time_steps=value("time_steps"),
            via_samples=value("via_samples"), gravity=tuple(value("gravity")), output_rate_hz=value("output_rate"),
            collision_margin=value("collision_margin"), planning_timeout=value("planning_timeout"),
            max_iterations=value("max_iterations"), joint_limits=self.joint_limits,
            sampling_workers=self.sampling_workers,
        )

    def tolerances(self) -> requests.StartTolerances:
        return requests.StartTolerances(
            velocity=float(self.value("start_velocity_tolerance")), joint_limit=float(self.value("joint_limit_tolerance")),
        )

    # ------------------------------------------------------------------------------ requests
    def submit(self, request, executor=None, execute: bool | None = None, progress=None,
               over_service: bool = False) -> PendingRequest:
        """Queue ``request`` for the worker pool; the returned PendingRequest is answered within
        ``planning_timeout`` of a worker taking it up (TIMED_OUT), or at a stop (INTERRUPTED), whatever
        the worker does. Requests beyond ``max_concurrent_plans`` wait their turn, their clock not running.
        ``execute`` overrides the request's field; ``progress`` is passed to the robot layer (ManeuverOptions);
        ``over_service``: the answer goes out through the service, and the display topics wait for it."""
        pending = PendingRequest(uuid.uuid4().hex[:12], executor, over_service)
        with self._pending_lock:
            if self._stopping:
                pending.answer(responses.error_response(PlanningInterruptedError("the planner is stopping")))
                return pending
            self._pending[pending.plan_id] = pending
        # One line per request taken from the middleware, before any work: proof of receipt for whoever reads the log
        # (through log_line: rclpy's logger.info spends 0.2-0.4 ms finding its caller's source file, before the plan).
        log_line(self.get_logger(), INFO, f"plan_maneuver {pending.plan_id}: received")

        def job():
            started = time.monotonic()
            timeout = float(self.value("planning_timeout"))
            deadline = self._deadlines.call_at(started + timeout + TIMEOUT_GRACE_S, self._time_out, pending, timeout)
            display = None
            try:
                response, display = self.plan(request, started, pending, execute, progress)
            except Exception as exc:  # every request gets an answer, whatever went wrong
                response = responses.error_response(exc)
                if pending.done:  # answered TIMED_OUT or INTERRUPTED before the worker gave up
                    self.get_logger().info(f"plan_maneuver {pending.plan_id} ended after its answer: {exc}")
                elif isinstance(exc, PeakforceError):
                    self.get_logger().warning(f"plan_maneuver {pending.plan_id} refused ({code_name(exc)}): {exc}")
                else:
                    self.get_logger().error(
                        f"plan_maneuver {pending.plan_id} failed with an internal error:\n{traceback.format_exc()}"
                    )
            finally:
                deadline.cancel()
            if self._finish(pending, response, display) and display is not None:
                self.publish_display(pending)

        try:
            self._planning_pool.submit(job)
        except RuntimeError as exc:  # the pool was shut down: the node is stopping
            self._finish(pending, responses.error_response(PlanningInterruptedError(f"the planner is stopping ({exc})")))
        return pending

    def _finish(self, pending: PendingRequest, response, display=None) -> bool:
        """Answer ``pending`` with ``response`` unless it is answered already; True if this was the answer."""
        answered = pending.answer(response, display)
        with self._pending_lock:
            self._pending.pop(pending.plan_id, None)
        return answered

    def _time_out(self, pending: PendingRequest, timeout: float) -> None:
        exc = PlanningTimeoutError(f"planning did not finish within planning_timeout {timeout:g} s")
        if self._finish(pending, responses.error_response(exc)):
            self.get_logger().warning(f"plan_maneuver {pending.plan_id} refused ({code_name(exc)}): {exc}")

    def publish_display(self, pending: PendingRequest) -> None:
        """Once the answer of a plan has left (see :class:`PendingRequest`), log the plan's line and publish its
        display topics, then set ``displayed``. Called by the thread that answered, never by the executor.

        The line is logged after the answer, not before: rclpy's logger takes about 0.3 ms of Python a line
        (it looks up its caller's source file), and before the answer it delayed every response by that much.
        """
        try:
            if not pending.delivered.wait(DISPLAY_AFTER_ANSWER_WAIT_S):
                self.get_logger().warning(
                    f"plan_maneuver {pending.plan_id}: the response was not sent within {DISPLAY_AFTER_ANSWER_WAIT_S:g} s; "
                    "publishing the plan's topics anyway")
            self.log_plan(pending.plan_id, pending.response)
            pending.display()
        except Exception as exc:  # the node is going away: the answer stands
            self.get_logger().error(f"plan_maneuver {pending.plan_id}: publishing the plan's topics failed: {exc}")
        finally:
            pending.displayed.set()

    def respond(self, request) -> PlanManeuver.Response:
        """Plan ``request`` and return its response once the plan's topics are published (blocking; for
        in-process callers and tests)."""
        pending = self.submit(request)
        pending.answered.wait()
        pending.displayed.wait()
        return pending.response

    async def _on_plan_maneuver(self, request, response):
        pending = self.submit(request, self.executor, over_service=True)
        answer = await pending.future
        # rclpy sends the returned response in this same executor step, right after this coroutine returns;
        # a task created now runs in a later step, so it marks the response as sent for the display topics.
        self.executor.create_task(pending.delivered.set)
        return answer

    def interrupt_pending(self) -> int:
        """Answer every request still planning INTERRUPTED and refuse new ones; returns how many were answered."""
        with self._pending_lock:
            self._stopping = True
            pending = list(self._pending.values())
        for item in pending:
            self._finish(item, responses.error_response(
                PlanningInterruptedError("the planner was stopped (SIGINT or shutdown) before this plan finished")))
        self._planning_pool.shutdown(wait=False, cancel_futures=True)
        return len(pending)

    def stop(self, executor) -> None:
        """Before the node goes: answer the requests in flight and give the executor time to send the answers."""
        count = self.interrupt_pending()
        if count:
            self.get_logger().warning(f"stopping: {count} request(s) still planning answered INTERRUPTED")
        deadline = time.monotonic() + STOP_ANSWER_TIMEOUT_S
        while time.monotonic() < deadline and any(
            not task.done() for task, entity, _ in list(getattr(executor, "_tasks", [])) if entity is self.service
        ):
            executor.spin_once(timeout_sec=0.05)
        # A reliable response still in flight is lost when its writer is destroyed: give DDS a moment to deliver.
        linger = time.monotonic() + (STOP_LINGER_S if count else 0.0)
        while time.monotonic() < linger:
            executor.spin_once(timeout_sec=0.05)

    # ------------------------------------------------------------------------------ planning
    def plan(self, request, received: float, pending: PendingRequest | None = None, execute: bool | None = None,
             progress=None):
        """Validate ``request``, plan within the planning timeout, execute if asked; returns the response and
        a callable that publishes the plan's display topics (None: nothing to publish), for after the answer."""
        from peakforce_ros.robot import plan_maneuver

        defaults = self.defaults()
        tolerances = self.tolerances()
        deadline = received + defaults.planning_timeout
        duration = requests.request_duration(request, defaults.output_rate_hz)
        execute = bool(getattr(request, "execute", False)) if execute is None else bool(execute)
        if _is_empty(request.start):
            q_start = self.start_from_arm(tolerances, execute)
        else:
            q_start = requests.joint_state_vector(self.robot, request.start, "start", tolerances)
        q_goal = requests.joint_state_vector(self.robot, request.goal, "goal", tolerances)
        boxes = requests.obstacle_boxes_from_request(request, self.base_frame, self.robot)
        options = requests.maneuver_options(request, defaults, self.robot, base_frame=self.base_frame)
        if progress is not None:
            options = dataclasses.replace(options, progress=progress)
        if pending is not None:  # answered by anyone else (cancel, timeout, stop): the worker stops at its next check
            options = dataclasses.replace(options, cancelled=pending.answered)
        if execute:
            try:
                self.check_start_is_current(q_start)
            except StartNotCurrentError as exc:
                raise StartNotCurrentError(f"execution refused, nothing planned: {exc}") from None
        remaining = deadline - time.monotonic()
        if remaining <= 0.0:
            raise PlanningTimeoutError(f"planning_timeout {defaults.planning_timeout:g} s passed while the request was checked")
        try:
            result = plan_maneuver(self.robot, q_start, q_goal, duration, boxes, requests.with_timeout(options, remaining))
        except PlanningTimeoutError as exc:
            # The robot layer's deadline is this request's planning_timeout: name the parameter whichever layer hit it.
            raise PlanningTimeoutError(
                f"planning did not finish within planning_timeout {defaults.planning_timeout:g} s ({exc})"
            ) from exc
        requests.check_result_size(result, request, defaults.output_rate_hz)
        if pending is not None and pending.done:  # answered TIMED_OUT or INTERRUPTED meanwhile: nothing to publish
            return pending.response, None
        planning_time = time.monotonic() - received
        stamp = self.get_clock().now().to_msg()
        plan_id = pending.plan_id if pending is not None else ""
        framed = self.in_base_frame(result)
        response, trajectory, profile = responses.success_response(
            framed, self.robot, options.method, stamp, self.base_frame, planning_time, plan_id
        )

        def display() -> None:
            self.publish_plan(trajectory, profile, boxes, result, stamp, framed)

        if execute:
            try:
                command = None
                if self.publishes_serialized:
                    command = serialized.trajectory_bytes(trajectory.joint_names, framed.trajectory, Time().to_msg(),
                                                          trajectory.header.frame_id)
                sent_at = self.execute(trajectory, plan_id, q_start, command)
                if pending is not None:
                    pending.sent_at = sent_at
                response.executed = True
                response.message += f"; executing on {self.controller_topic}"
            except StartNotCurrentError as exc:
                response.error_code = PlanManeuver.Response.START_NOT_CURRENT
                response.message = f"execution refused: {exc} (the plan: {response.message})"
        return response, display

    def log_plan(self, plan_id: str, response) -> None:
        """The log line of a plan its worker answered: the plan's message (info), or its refused execution (warning)."""
        severity = INFO if response.error_code == PlanManeuver.Response.SUCCESS else WARN
        log_line(self.get_logger(), severity, f"plan_maneuver {plan_id}: {response.message}")

    def publish_plan(self, trajectory: JointTrajectory, profile: BaseWrenchProfile, boxes, result, stamp,
                     framed=None) -> None:
        """Publish a plan on ``~/trajectory`` and ``~/base_wrench_profile`` (the response's own messages) and its
        RViz markers (boxes, CM path, CM vias in the base frame) on ``~/markers``.

        With ``framed`` (the result in the base frame that the two messages were built from) the messages go out
        in their serialized form, written from its arrays (:mod:`peakforce_ros.ros.serialized`: the same messages
        on the wire, about 0.2 ms instead of 3 ms of CPU for the paper maneuver's 502 samples)."""
        to_base = self.base_placement.inverse()
        markers = plan_markers(
            [box.moved(to_base, self.base_frame) for box in boxes],
            self.robot.points_in_frame(self.cm_path(result), self.base_frame),
            [self.robot.points_in_frame(self.robot.to_base_frame(v.position), self.base_frame) for v in (result.cm_vias or ())],
            self.base_frame, stamp,
        )
        trajectory_out, profile_out = trajectory, profile
        if framed is not None and self.publishes_serialized:
            trajectory_out = serialized.trajectory_bytes(trajectory.joint_names, framed.trajectory, trajectory.header.stamp,
                                                         trajectory.header.frame_id)
            profile_out = serialized.wrench_profile_bytes(framed.base_wrench, profile.header.stamp, profile.header.frame_id,
                                                          profile.plan_id)
        with self._publish_lock:
            self.trajectory_publisher.publish(trajectory_out)
            self.profile_publisher.publish(profile_out)
            self.marker_publisher.publish(markers)

    def in_base_frame(self, result):
        """``result`` (robot layer: root frame) with its base wrench expressed in ``base_frame``."""
        return dataclasses.replace(result, base_wrench=result.base_wrench.expressed_in(self.base_placement, self.base_frame))

    def start_from_arm(self, tolerances, execute: bool) -> np.ndarray:
        """The start of a request with an empty start: the arm's latest /joint_states, validated (rad or m).

        An arm that moves is START_NOT_CURRENT when the request executes (as for a given start), else
        INVALID_START; either message says that the start came from /joint_states."""
        start = self.latest_start()
        if execute:
            try:
                self.check_start_is_current(requests.positions_by_name(start, self.robot.joint_names))
            except StartNotCurrentError as exc:
                raise StartNotCurrentError(f"execution refused, nothing planned: {exc}") from None
        try:
            return requests.joint_state_vector(self.robot, start, "start", tolerances)
        except InvalidStartError as exc:
            raise InvalidStartError(f"the request's start is empty and the arm's latest /joint_states is no valid start: {exc}") from None

    def check_start_is_current(self, q_start) -> None:
        """StartNotCurrentError unless the arm (/joint_states) is at ``q_start`` within ``start_tolerance``
        and at rest within ``start_velocity_tolerance``."""
        try:
            arm = self.arm_state()
        except InvalidStartError as exc:
            raise StartNotCurrentError(f"the arm's current state is unknown: {exc}") from None
        q_arm = requests.positions_by_name(arm, self.robot.joint_names)
        tolerance = float(self.value("start_tolerance"))
        offsets = np.abs(np.asarray(q_start, dtype=float) - q_arm)
        worst = int(np.argmax(offsets))
        if offsets[worst] > tolerance:
            name = self.robot.joint_names[worst]
            raise StartNotCurrentError(
                f"the plan starts {offsets[worst]:.4g} rad from the arm's current state at joint {name!r} "
                f"(plan start {q_start[worst]:.6g}, arm {q_arm[worst]:.6g}), more than start_tolerance {tolerance:g}"
            )
        speeds = np.abs(requests.velocities_by_name(arm, self.robot.joint_names))
        velocity_tolerance = float(self.value("start_velocity_tolerance"))
        if speeds.size and float(np.max(speeds)) > velocity_tolerance:
            name = self.robot.joint_names[int(np.argmax(speeds))]
            raise StartNotCurrentError(
                f"the arm is moving: joint {name!r} at {float(np.max(speeds)):.4g} rad/s, more than "
                f"start_velocity_tolerance {velocity_tolerance:g}"
            )

    def execute(self, trajectory: JointTrajectory, plan_id: str, q_start, command_bytes: bytes | None = None) -> int:
        """Send ``trajectory`` to the controller with a zero stamp (start on receipt) once the arm is at
        its start; announce it on ~/execution; returns the ROS time (ns) of sending. StartNotCurrentError
        (nothing sent) otherwise. ``command_bytes``: that command already serialized
        (:func:`peakforce_ros.ros.serialized.trajectory_bytes`), sent as it is (on an execute request's path
        before its answer: about 0.15 ms instead of 1.3 ms for the paper maneuver).

        The time of sending is read before the command is published: the controller can receive it (and
        start) while ``publish`` still runs, or before this thread runs again on a loaded machine, so a
        time read afterwards can be later than the start it announces; read before, it never is."""
        self.check_start_is_current(q_start)
        command = command_bytes
        if command is None:
            command = JointTrajectory(joint_names=list(trajectory.joint_names), points=trajectory.points)
            command.header.frame_id = trajectory.header.frame_id
        points = trajectory.points
        duration = points[-1].time_from_start if points else messages.seconds_to_duration(0.0)
        with self._publish_lock:
            sent_at = self.get_clock().now().nanoseconds
            self.controller_publisher.publish(command)
            sent = PlanExecution(plan_id=plan_id, controller_topic=self.controller_topic, duration=duration)
            sent.header.stamp = Time(nanoseconds=sent_at).to_msg()
            sent.header.frame_id = self.base_frame
            self.execution_publisher.publish(sent)
        return sent_at

    def cm_path(self, result) -> np.ndarray:
        """The CM path of the planned joint trajectory (m, base frame), at most MARKER_PATH_POINTS points."""
        positions = np.asarray(result.trajectory.positions)
        step = max(1, int(np.ceil(len(positions) / MARKER_PATH_POINTS)))
        rows = list(range(0, len(positions), step))
        if rows and rows[-1] != len(positions) - 1:
            rows.append(len(positions) - 1)
        return np.array([self.robot.cm_position_3d(positions[k]) for k in rows]).reshape(-1, 3)

    # ------------------------------------------------------------------------------ action
    async def _sleep(self, seconds: float) -> None:
        """Let the executor serve other callbacks for ``seconds`` (a coroutine's sleep on an rclpy executor)."""
        done = Future(executor=self.executor)
        done.add_done_callback(lambda _future: None)
        timer = threading.Timer(seconds, done.set_result, (None,))
        timer.daemon = True
        timer.start()
        await done

    async def _execute_goal(self, goal_handle):
        """``~/plan_and_execute``: plan (feedback: repair iteration, best peak force), send to the controller
        as an ``execute`` request does, follow the execution (feedback: time); a cancel while planning ends the
        goal at once with nothing sent, a cancel while executing sends the controller a stop from where the
        commanded arm is (:func:`~peakforce_ros.control.trajectory_controller.stopping_trajectory`)."""
        started = time.monotonic()
        progress = {"iteration": 0, "best_peak_force": float("nan")}

        def on_progress(iteration: int, peak_force: float) -> None:
            progress["iteration"] = iteration
            best = progress["best_peak_force"]
            progress["best_peak_force"] = peak_force if not best <= peak_force else best

        def feedback(phase: str) -> None:
            goal_handle.publish_feedback(PlanAndExecute.Feedback(
                phase=phase, repair_iteration=int(progress["iteration"]), best_peak_force=float(progress["best_peak_force"]),
                elapsed=time.monotonic() - started,
            ))

        pending = self.submit(goal_handle.request, self.executor, execute=True, progress=on_progress)
        while not pending.done:
            if goal_handle.is_cancel_requested:
                self._finish(pending, responses.error_response(
                    PlanningInterruptedError("cancelled while planning: nothing was sent to the controller")))
                break
            feedback("planning")
            await self._sleep(FEEDBACK_PERIOD_S)
        response = pending.response
        result = PlanAndExecute.Result(error_code=response.error_code, message=response.message, plan_id=response.plan_id,
                                       trajectory=response.trajectory, peak_base_force=response.peak_base_force)
        if not response.executed:
            (goal_handle.canceled if goal_handle.is_cancel_requested else goal_handle.abort)()
            return result
        progress["best_peak_force"] = float(response.peak_base_force)
        plan = messages.trajectory_from_msg(response.trajectory)
        duration = messages.duration_to_seconds(response.planned_duration)
        while (self.get_clock().now().nanoseconds - pending.sent_at) * 1e-9 < duration:
            if goal_handle.is_cancel_requested or self._stopping:
                stop = self.send_stop(plan, pending.sent_at)
                deceleration = float(self.value("stop_deceleration"))
                result.error_code = PlanManeuver.Response.INTERRUPTED
                result.message = (f"{'cancelled' if goal_handle.is_cancel_requested else 'the planner stopped'} "
                                  f"{(self.get_clock().now().nanoseconds - pending.sent_at) * 1e-9:.2f} s into the "
                                  f"execution: the controller was sent a stop of {stop.duration:.3f} s at about "
                                  f"{deceleration:g} rad/s^2, joined from where the arm is when it arrives")
                self.get_logger().warning(f"plan_and_execute {response.plan_id}: {result.message}")
                (goal_handle.canceled if goal_handle.is_cancel_requested else goal_handle.abort)()
                return result
            feedback("executing")
            await self._sleep(FEEDBACK_PERIOD_S)
        result.executed = True
        goal_handle.succeed()
        return result

    def send_stop(self, plan, sent_at: int):
        """Send the controller a stop of the executing ``plan`` (sent at ROS time ``sent_at`` ns), stamp zero
        (start on receipt): the rest point of a stop at ``stop_deceleration`` from the plan's state now, which
        the controller joins from where the arm is on receipt
        (:func:`~peakforce_ros.control.trajectory_controller.joining_stop`), so a stop that arrives late is
        taken all the same, with no jump.

        Where the arm is along the plan comes from the latest /joint_states (its stamp and positions),
        so the time the controller took to receive the plan does not matter; without a fresh
        /joint_states, from the time the plan was sent. Returns the stop trajectory.
        """
        start_ns = sent_at
        try:
            arm = self.arm_state()
            stamp_ns = Time.from_msg(arm.header.stamp).nanoseconds
            if stamp_ns > 0:
                q_arm = requests.positions_by_name(arm, plan.joint_names)
                along = time_along(plan, q_arm, (stamp_ns - sent_at) * 1e-9)
                start_ns = stamp_ns - int(round(along * 1e9))
        except PeakforceError:
            pass  # no fresh /joint_states: the plan started when it was sent
        stop_at = self.get_clock().now().nanoseconds
        commanded = TrajectoryController(plan.joint_names, plan.positions[0], float("inf"))
        commanded.accept(plan, now=0.0)
        state = commanded.state((stop_at - start_ns) * 1e-9)
        stop = joining_stop(plan.joint_names, state.positions, state.velocities, float(self.value("stop_deceleration")))
        with self._publish_lock:
            self.controller_publisher.publish(messages.trajectory_to_msg(
                plan.joint_names, stop, Time(nanoseconds=0).to_msg(), self.base_frame))
        return stop

    def destroy_node(self):
        self.interrupt_pending()
        if self._sampling_workers is not None:
            self._sampling_workers.shutdown()
        self._deadlines.close()
        self.action_server.destroy()
        return super().destroy_node()


#: Threshold of the garbage collector's youngest generation in the planner's process (Python's default: 700).
GC_YOUNG_THRESHOLD = 20_000


def settle_garbage_collector() -> None:
    """Set the planner process's garbage collector up for serving requests, once its node is built.

    - Freeze the start-up objects (``gc.freeze``): the loaded libraries (Pinocchio, coal, OMPL, SciPy,
      rclpy, the robot model) leave ~120k objects that a full collection walks in 40-120 ms; a plan's
      messages promote enough objects for one every ~10-20 requests, which was the service's p99.
      Frozen, a full collection takes well under 1 ms.
    - Raise the youngest generation's threshold from 700 to GC_YOUNG_THRESHOLD tracked objects: a request
      leaves no reference cycles (measured: none found after 20 paper or table-box requests), reference
      counting frees its objects, yet the default threshold ran about 10 collections per request (0.33 ms
      of CPU for the paper maneuver's plan, response and display topics), walking the response's
      messages while they were still alive. Cycles, if any, are still collected, after 20k objects.
    """
    gc.freeze()
    gc.set_threshold(GC_YOUNG_THRESHOLD, *gc.get_threshold()[1:])


def started_planner() -> PlannerNode:
    """The planner node, then its process's garbage collector set up (:func:`settle_garbage_collector`)."""
    node = PlannerNode()
    settle_garbage_collector()
    return node


def main(args=None):
    code = run_node("peakforce_planner", started_planner, args=args)
    # Give the frozen start-up objects back to the collector, so the interpreter's shutdown frees them:
    # left frozen, OMPL's bindings (nanobind) find their module objects alive at exit and print ~30
    # lines of "leaked instances/types/functions" after every Ctrl-C.
    gc.unfreeze()
    if any(thread.is_alive() for thread in threading.enumerate() if thread.name.startswith("planning")):
        # A plan still computing after the node answered it INTERRUPTED: do not wait for it.
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(code)
    return code


if __name__ == "__main__":
    sys.exit(main())
