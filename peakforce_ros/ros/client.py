"""A client of the running nodes: calls ``/peakforce_planner/plan_maneuver`` and collects the topics.

Used by ``make demo``, the service-latency benchmark and the integration tests. The client node
lives in an rclpy context of its own and is spun in a background thread, so calls block only the
caller: the spin thread wakes a waiting caller as soon as the executor step that took its response
ends (not one executor round later, through the future's done callbacks). Also builds the paper's
two-link request.
"""

from __future__ import annotations

import collections
import threading
import time

import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Point
from peakforce_interfaces.msg import BaseWrenchProfile, CMViaConstraint, PlanExecution
from peakforce_interfaces.srv import PlanManeuver
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory
from visualization_msgs.msg import MarkerArray

from peakforce_ros.ros.messages import seconds_to_duration
from peakforce_ros.scenarios.paper import PAPER_CM_VIA, PAPER_DURATION, PAPER_JOINT_NAMES, PAPER_Q_GOAL, PAPER_Q_START
from peakforce_ros.ros.parameters import DEFAULT_CONTROLLER_TOPIC

SERVICE = "/peakforce_planner/plan_maneuver"
TOPICS = {
    "trajectory": ("/peakforce_planner/trajectory", JointTrajectory),
    "base_wrench_profile": ("/peakforce_planner/base_wrench_profile", BaseWrenchProfile),
    "markers": ("/peakforce_planner/markers", MarkerArray),
    "diagnostics": ("/diagnostics", DiagnosticArray),
    "measured_profile": ("/reaction_checker/measured_base_wrench_profile", BaseWrenchProfile),
    "joint_states": ("/joint_states", JointState),
    "execution": ("/peakforce_planner/execution", PlanExecution),
    "controller": (DEFAULT_CONTROLLER_TOPIC, JointTrajectory),
}
#: Messages kept per topic.
HISTORY = 2000
#: Messages kept per topic for the topics that carry a whole plan (its trajectory, wrench profile, markers, the
#: command sent to the controller, the checker's measured profile: thousands of Python objects each). Kept
#: HISTORY deep, a client subscribed to the plan topics grew to 1.2 million objects over 220 plans, and each of
#: its process's full garbage collections walked them all (210 ms by then): the p99 of the benchmark's subscribed rows.
PLAN_HISTORY = 32
PLAN_TOPICS = frozenset({"trajectory", "base_wrench_profile", "markers", "controller", "measured_profile"})
#: A connection probe of wait_for_service not answered within this many seconds is resent.
PROBE_RESEND_S = 1.0
#: A plan of wait_for_checker's probe whose verdict has not arrived within this many seconds is followed by another.
CHECKER_RESEND_S = 5.0



def joint_state(names, positions) -> JointState:
    msg = JointState()
    msg.name = list(names)
    msg.position = [float(p) for p in positions]
    return msg


def paper_request(start=PAPER_Q_START, goal=PAPER_Q_GOAL, duration=PAPER_DURATION, cm_via=PAPER_CM_VIA,
                  execute=False) -> PlanManeuver.Request:
    """The paper's two-link maneuver; ``start=None`` leaves the start empty (the latest /joint_states), ``cm_via=None``
    drops the via, ``execute`` asks the planner to send the plan to the controller."""
    request = PlanManeuver.Request(execute=bool(execute))
    if start is not None:
        request.start = joint_state(PAPER_JOINT_NAMES, start)
    request.goal = joint_state(PAPER_JOINT_NAMES, goal)
    request.duration = seconds_to_duration(duration)
    if cm_via is not None:
        request.cm_vias = [CMViaConstraint(kind=CMViaConstraint.EQUALITY, position=Point(x=float(cm_via[0]), y=float(cm_via[1]), z=0.0))]
    return request


class PlannerClient:
    """Client node ``name`` in its own context; ``close()`` it (or use it as a context manager).

    :meth:`wait_for_service` retries a probe request until the planner answers it, so that the first
    real request is not lost to a connection DDS has not finished matching. Of each topic in ``topics`` it
    keeps the latest HISTORY messages (:meth:`received`, :meth:`wait_for`), of the plan topics PLAN_HISTORY.
    """

    def __init__(self, name: str = "peakforce_client", topics=tuple(TOPICS)):
        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node(name, context=self.context)
        self.client = self.node.create_client(PlanManeuver, SERVICE, qos_profile=QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE))
        self._condition = threading.Condition()
        self.messages = {key: collections.deque(maxlen=PLAN_HISTORY if key in PLAN_TOPICS else HISTORY) for key in topics}
        for key in topics:
            topic, msg_type = TOPICS[key]
            qos = qos_profile_sensor_data if key == "joint_states" else QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
            if key == "markers":
                from rclpy.qos import DurabilityPolicy

                # transient local to get the latched last one when joining late; the reader's own depth is
                # the others' (100): with depth 1 a plan's markers, published just after its response, were
                # replaced in the reader's cache by the next plan's before the spin thread took them
                qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
            self.node.create_subscription(msg_type, topic, self._collector(key), qos)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self._closing = False
        self._thread = threading.Thread(target=self._spin, name=f"{name}-spin", daemon=True)
        self._thread.start()

    def _spin(self):
        """Spin until closed; after every executor step, wake the callers waiting for responses (the step
        that took a response has completed its future)."""
        try:
            while not self._closing and self.context.ok():
                self.executor.spin_once()
                with self._condition:
                    self._condition.notify_all()
        except Exception:  # the context was shut down under the executor
            pass

    def _collector(self, key):
        def collect(msg):
            with self._condition:
                self.messages[key].append((time.monotonic(), msg))
                self._condition.notify_all()

        return collect

    def wait_for_service(self, timeout: float = 30.0) -> bool:
        """True once the planner has answered this client, False after ``timeout`` seconds.

        Seeing the service in the graph is not enough: a request sent before DDS has matched this
        client's request writer and response reader to the server is lost without a trace (seen
        right after a planner starts or restarts). So after the graph wait this resends a probe, an
        empty request (zero duration: answered INVALID_REQUEST at once, nothing is planned or moved),
        every PROBE_RESEND_S seconds until one is answered. A request sent after this returns True
        reaches the planner.
        """
        deadline = time.monotonic() + timeout
        if not self.client.wait_for_service(timeout_sec=timeout):
            return False
        while time.monotonic() < deadline:
            future = self.client.call_async(PlanManeuver.Request())
            try:
                self.wait_all([future], min(PROBE_RESEND_S, max(deadline - time.monotonic(), 0.01)))
                return True
            except TimeoutError:
                self.client.remove_pending_request(future)
        return False

    def wait_for_checker(self, probe: PlanManeuver.Request, status_name: str, timeout: float = 30.0) -> bool:
        """True once the checker's verdict ``status_name`` on a plan of ``probe`` has reached this client, False after
        ``timeout`` seconds.

        The verdict travels planner -> checker -> this client over volatile topics: one published before
        both links are matched is lost, and the graph shows an endpoint before the remote side has matched
        it. So this plans ``probe`` (it must not ask to execute) and waits CHECKER_RESEND_S seconds for the
        verdict on any plan id sent so far, then plans it again. Call :meth:`wait_for_service` first."""
        if probe.execute:
            raise ValueError("wait_for_checker: the probe request must not execute (it may be planned several times)")
        deadline = time.monotonic() + timeout
        plan_ids = set()
        found = lambda array: any(  # noqa: E731
            status.name == status_name and any(pair.key == "plan_id" and pair.value in plan_ids for pair in status.values)
            for status in array.status)
        while time.monotonic() < deadline:
            response = self.call(probe, timeout=max(deadline - time.monotonic(), 0.01))
            if response.error_code != PlanManeuver.Response.SUCCESS:
                raise RuntimeError(f"wait_for_checker: the probe was refused ({response.error_code}): {response.message}")
            plan_ids.add(response.plan_id)
            left = min(CHECKER_RESEND_S, deadline - time.monotonic())
            if self.wait_for("diagnostics", found, timeout=max(left, 0.01)) is not None:
                return True
        return False

    def wait_for_subscribers(self, key: str, count: int, timeout: float = 20.0) -> bool:
        """True once the graph shows at least ``count`` subscribers of topic ``key`` (this client's own included)."""
        topic = TOPICS[key][0]
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if self.node.count_subscribers(topic) >= count:
                return True
            time.sleep(0.05)
        return self.node.count_subscribers(topic) >= count

    def call_async(self, request):
        """Send ``request``; returns an rclpy Future."""
        return self.client.call_async(request)

    def call(self, request, timeout: float = 30.0) -> PlanManeuver.Response:
        """Call the service and wait for the response; TimeoutError if none within ``timeout`` seconds.

        Sent once (a plan may move the arm: it is never resent); call :meth:`wait_for_service` first, which
        retries its probe until the connection carries requests both ways."""
        return self.wait_all([self.call_async(request)], timeout)[0]

    def wait_all(self, futures, timeout: float = 60.0) -> list:
        """Results of ``futures`` (of this client's calls) in order; TimeoutError naming how many are missing.

        Woken by the spin thread after each executor step (a future is completed inside one)."""
        deadline = time.monotonic() + timeout
        with self._condition:
            while not all(future.done() for future in futures):
                left = deadline - time.monotonic()
                if left <= 0:
                    missing = sum(1 for f in futures if not f.done())
                    raise TimeoutError(f"{missing} of {len(futures)} plan_maneuver calls got no response within {timeout} s")
                self._condition.wait(left)
        return [future.result() for future in futures]

    def received(self, key: str, since: float = 0.0) -> list:
        """Messages of topic ``key`` received after ``since`` (time.monotonic()), oldest first."""
        with self._condition:
            return [msg for stamp, msg in self.messages[key] if stamp >= since]

    def wait_for(self, key: str, predicate=lambda msg: True, timeout: float = 20.0, since: float = 0.0):
        """The first message of ``key`` received after ``since`` for which ``predicate`` holds, or None after ``timeout``."""
        deadline = time.monotonic() + timeout
        with self._condition:
            while True:
                for stamp, msg in self.messages[key]:
                    if stamp >= since and predicate(msg):
                        return msg
                left = deadline - time.monotonic()
                if left <= 0:
                    return None
                self._condition.wait(min(left, 0.1))

    def wait_for_status(self, name: str, trajectory_stamp: str | None = None, timeout: float = 20.0, since: float = 0.0,
                        plan_id: str | None = None):
        """The first /diagnostics status called ``name`` (for the trajectory with ``trajectory_stamp``, "sec.nanosec",
        and the plan ``plan_id`` when given), or None."""
        found = []

        def matches(array):
            for status in array.status:
                if status.name != name:
                    continue
                values = {pair.key: pair.value for pair in status.values}
                if trajectory_stamp is not None and values.get("trajectory_stamp") != trajectory_stamp:
                    continue
                if plan_id is None or values.get("plan_id") == plan_id:
                    found.append(status)
                    return True
            return False

        return found[0] if self.wait_for("diagnostics", matches, timeout, since) is not None else None

    def close(self) -> None:
        self._closing = True
        self.executor.shutdown(timeout_sec=1.0)
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)
        self._thread.join(timeout=2.0)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
